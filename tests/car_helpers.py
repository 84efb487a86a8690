"""A simulated car for the land-vehicle tests: the trajectory of tests/data/car/trajrate.py, a
consumer MEMS IMU at 100 Hz and GNSS position + height + velocity at 1 Hz, the estimator models
equal to the simulated ones (so the filter is consistent), ZUPT intervals at the three stops.

:func:`make_car` simulates a working directory; :func:`blank` removes the GNSS (posm, depthm,
velm) inside windows; :func:`set_keys` edits ini values; :func:`horizontal_error` gives the
estimate's horizontal error against the simulator's truth at the KF steps.
"""

from __future__ import annotations

import importlib.util
import re
import shutil
from pathlib import Path

import numpy as np

from navlab.core import datafiles as D
from navlab.core import nvector
from navlab.core.results import load_results
from navlab.sensors import files as sensor_files
from navlab.templates import new_workdir

CAR = Path(__file__).parent / "data" / "car"
GNSS = ("posm", "depthm", "velm")

#: the same error model in the simulator and the estimator (SI, the ini files' units)
IMU_MODEL = {"pd_mn_gyro": 6.6e-5, "std_Domg_gyro_bias": 2.4e-4, "T_Domg_gyro_bias": 300,
             "pd_mn_acc": 6.9e-4, "std_Df_acc_bias": 0.02, "T_Df_acc_bias": 300}
SIM = {
    "simulator.ini": {"sim_stoptime": 280, "h": 0.01, "DVL_available": 0, "cmps_available": 0,
                      "velm_available": 1, "z": -150, "yaw_deg": 30, "v_EB_B_x": 0,
                      "Latitude_deg": 59.9, "skip_simulation_plot": 1},
    "IMU_sim.ini": {"h_IMU": 0.01, **{f"{k}_{a}": v for k, v in IMU_MODEL.items() for a in "xyz"},
                    **{f"std_{p}_sf_{a}": 0 for p in ("Domg_gyro", "Df_acc") for a in "xyz"}},
    "posm_sim.ini": {"h_posm": 1, "std_w_posm_dp_x": 0.02, "std_w_posm_dp_y": 0.02,
                     "std_Dp_posm_bias_x": 0.02, "std_Dp_posm_bias_y": 0.02},
    "depthm_sim.ini": {"h_depthm": 1, "std_w_depthm": 0.03, "std_Dz_depthm_bias": 0.03,
                       "T_Dz_depthm_bias": 60},
    "velm_sim.ini": {"h_velm": 1},
}
EST = {
    "estimator.ini": {**{f"{k}_{a}": v for k, v in IMU_MODEL.items() for a in "xyz"},
                      "z": -150, "yaw_deg": 30, "v_EB_B_x": 0, "Latitude_deg": 59.9,
                      "n_of_k_KF_per_reset": 1, "max_KF_interval_s": 0.1,
                      "skip_estimation_plot": 1, "std_w_posm_dp_x": 0.02,
                      "std_w_posm_dp_y": 0.02, "std_Dp_posm_bias_x": 0.02,
                      "std_Dp_posm_bias_y": 0.02, "std_w_depthm": 0.03,
                      "std_Dz_depthm_bias": 0.03, "T_Dz_depthm_bias": 60,
                      "std_w_velm_x": 0.03, "std_w_velm_y": 0.03, "std_w_velm_z": 0.05,
                      "std_Dv_velm_bias_x": 0.005, "std_Dv_velm_bias_y": 0.005,
                      "std_Dv_velm_bias_z": 0.01, "std_w_ZUPT": 0.005},
    "cov_matrix.ini": {"std_e_LB_L_x_deg": 0.5, "std_e_LB_L_y_deg": 0.5, "std_e_LB_L_z_deg": 3,
                       **{f"std_dv_EB_B_{a}": 0.05 for a in "xyz"},
                       **{f"std_dp_L_{a}": 0.05 for a in "xyz"},
                       "posm_was_used_for_init": 0, "depthm_was_used_for_init": 0},
}


def set_keys(path: Path, **values) -> None:
    """Set ``key = value`` lines of an ini file (each key must exist once; the comment stays)."""
    s = path.read_text()
    for k, v in values.items():
        s, n = re.subn(rf"(?m)^({re.escape(k)}\s*=\s*)(\S+)", lambda m, v=v: m.group(1) + str(v),
                       s)
        assert n == 1, (path.name, k)
    path.write_text(s)


def stops():
    spec = importlib.util.spec_from_file_location("car_trajrate", CAR / "trajrate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return np.array(mod.STOPS, float)


def make_car(wd: Path, seed: int = 1, **sim_keys) -> Path:
    """Simulate the car into a new working directory ``wd`` (module docstring)."""
    from navlab.simulator.run import run_simulator
    new_workdir("sim", wd)
    shutil.copy(CAR / "trajrate.py", wd / "trajrate.py")
    for name, keys in SIM.items():
        set_keys(wd / name, **keys)
    set_keys(wd / "simulator.ini", random_seed=seed, **sim_keys)
    for name, keys in EST.items():
        set_keys(wd / name, **keys)
    D.write_intervals(wd / D.ZUPT_FILE, stops())
    run_simulator(wd, quiet=True, plot=False)
    return wd


def copy_workdir(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def blank(wd: Path, windows) -> dict:
    """Remove the GNSS rows (posm, depthm, velm) inside ``windows`` [(t0, t1), ...] [s] from the
    D.2 files of ``wd``; returns {sensor: rows removed}."""
    d = wd / "data"
    out = {}
    for s in GNSS:
        sd = sensor_files.read_sensor(d, s)
        if sd is None:
            continue
        m = np.zeros(sd.tv.size, bool)
        for a, b in windows:
            m |= (sd.tv >= a) & (sd.tv <= b)
        out[s] = int(m.sum())
        sensor_files.write_sensor(d, s, sd.tv[~m],
                                  **{k: np.asarray(v)[~m] for k, v in sd.values.items()})
    return out


def estimate(wd: Path, **est_keys):
    """Set estimator.ini keys, run the estimator; (summary, results, sim results)."""
    from navlab.estimator.run import run_estimator
    if est_keys:
        set_keys(wd / "estimator.ini", **est_keys)
    r = run_estimator(wd, quiet=True, plot=False)
    return r.summary, load_results(wd), load_results(wd, store="sim")


def horizontal_error(res, sim, src: str = "KF_u"):
    """(KF times (N,), horizontal error (N,) [m]) of ``sav_n_E_<src>`` against the truth."""
    t = np.asarray(res["KF_tv"])
    ts = np.asarray(sim["t"])
    i = np.clip(np.searchsorted(ts, t - 1e-9), 0, ts.size - 1)
    assert np.abs(ts[i] - t).max() < 1e-6
    p = nvector.n_EA_E_and_n_EB_E2p_AB_N(np.asarray(sim["n_EB_E"])[i],
                                         np.asarray(res[f"sav_n_E_{src}"]))
    return t, np.hypot(p[:, 0], p[:, 1])
