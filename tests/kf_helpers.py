"""Shared helpers for the estimator tests: working directories with the guide's example files
and true errors of the estimator against the simulator's truth (data/results/sim)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from navlab.sensors import files as sensor_files

from legacy_fixtures import legacy_workdir, set_key  # noqa: F401  (set_key: for the tests)


def example_workdir(tmp: Path, trajrate: str | None = None) -> Path:
    """The guide's example working directory: the 2003 legacy working directory of
    tests/data/legacy/workdir-2003 (Appendix E values, the compass keys the guide lost,
    Trajrate.m); ``trajrate`` replaces its Trajrate.m."""
    return legacy_workdir(tmp, trajrate=trajrate)


def truth_at(sim, t):
    """Truth from the simulator store at times t (nearest simulator step; the KF times are IMU
    times, which are simulator times): n_E (N,3), z, R_EB (N,3,3), v_EB_E (N,3), index."""
    ts = np.asarray(sim["t"])
    i = np.clip(np.searchsorted(ts, t - 1e-9), 0, ts.size - 1)
    assert np.abs(ts[i] - t).max() < 1e-6
    R_EL = np.asarray(sim["R_EL"])[i]
    R_EB = R_EL @ np.asarray(sim["R_LB"])[i]
    v_E = np.einsum("nij,nj->ni", R_EL, np.asarray(sim["v_EB_L"])[i])
    return np.asarray(sim["n_EB_E"])[i], np.asarray(sim["z"])[i], R_EB, v_E, i


def imu_bias_truth(sim, t):
    """True gyro and accelerometer biases (N,3)x2 at KF times t (the IMU sample ending at t;
    the first IMU sample for t before it)."""
    tv = np.asarray(sim["IMU_tv"])
    i = np.clip(np.searchsorted(tv, t - 1e-9), 0, tv.size - 1)
    return np.asarray(sim["sav_Domg_gyro_bias"])[i], np.asarray(sim["sav_Df_acc_bias"])[i]


#: simulator store name of each aiding sensor's Markov bias (docs/simulator.md)
SIM_BIAS = {"posm": "sav_Dp_posm_bias", "depthm": "sav_Dz_depthm_bias",
            "DVL": "sav_Dv_DVL_bias", "cmps": "sav_Dyaw_cmps_bias"}


def sim_data(result, data_dir: Path) -> dict:
    """The D.2 data of a :class:`navlab.simulator.run.SimResult` as in-memory
    :class:`navlab.core.datafiles.SensorData` (what ``read_sensor`` returns after the simulator wrote
    the files; nominal file paths in ``data_dir``), for ``read_inputs(workdir, data=...)``."""
    from navlab.core import datafiles
    out = {}
    for s, o in result.sensors.items():
        tv_name, meas = sensor_files.registry.get(s).files
        files = {Path(tv_name).stem: Path(data_dir) / tv_name}
        values = {}
        for name, k in meas:
            stem = Path(name).stem
            a = np.asarray(o.measurements[stem], dtype=float)
            values[stem] = a.reshape(a.shape[0], k) if k > 1 else a.reshape(-1)
            files[stem] = Path(data_dir) / name
        out[s] = datafiles.SensorData(s, np.asarray(o.tv, dtype=float), values, files)
    return out


def sim_store(result) -> dict:
    """The truth and true-error histories of a SimResult under the names of the simulator's
    results store data/results/sim (the subset the estimator tests use)."""
    tr = result.truth
    v = {"t": tr.t, "n_EB_E": tr.n_EB_E, "z": tr.z, "R_EL": tr.R_EL, "R_LB": tr.R_LB,
         "v_EB_L": tr.v_EB_L}
    imu = result.sensors["IMU"]
    e = imu.errors
    v.update(IMU_tv=imu.tv, sav_Domg_gyro_bias=e.sav_Domg_gyro_bias,
             sav_Df_acc_bias=e.sav_Df_acc_bias, Domg_gyro_sf=e.Domg_gyro_sf,
             Df_acc_sf=e.Df_acc_sf, gyro_misalign=e.gyro_misalign, acc_misalign=e.acc_misalign)
    for s, name in SIM_BIAS.items():
        if s in result.sensors:
            o = result.sensors[s]
            b = o.errors.bias
            v[f"{s}_tv"] = o.tv
            v[name] = b[:, 0] if b.shape[1] == 1 else b
    return v


def bias_truth(sim, layout, t):
    """True value (N, n - 9) of every bias state of ``layout`` at KF times t, state order: the
    IMU biases (:func:`imu_bias_truth`), the IMU's optional blocks (the simulator's constant
    draws: ``Domg_gyro_sf``, ``Df_acc_sf``, ``gyro_misalign``, ``acc_misalign``), the aiding
    sensors' (:func:`aiding_bias_truth`)."""
    g, a = imu_bias_truth(sim, t)
    cols = []
    for blk in layout.bias_blocks:
        if blk.coupling == "rate":
            cols.append(g)
        elif blk.coupling == "force":
            cols.append(a)
        elif blk.coupling != "none":
            cols.append(np.tile(np.asarray(sim[blk.bias.state], dtype=float), (len(t), 1)))
        else:
            cols.append(aiding_bias_truth(sim, blk.name, t))
    return np.hstack(cols)


def aiding_bias_truth(sim, sensor: str, t):
    """True Markov bias (M, d) of an aiding sensor at KF times t; every t must be one of the
    sensor's measurement times (they are simulator times)."""
    tv = np.asarray(sim[f"{sensor}_tv"])
    b = np.asarray(sim[SIM_BIAS[sensor]]).reshape(tv.size, -1)
    i = np.clip(np.searchsorted(tv, t - 1e-9), 0, tv.size - 1)
    assert np.abs(tv[i] - t).max() < 1e-9, f"{sensor}: KF step without a measurement"
    return b[i]
