"""Synthetic working directories for the plot tests and the plot benchmark.

Writes, with the core writers (``navlab.sensors.files.write_sensor``, ``write_matrix``,
``navlab.core.results.save_results``), what the simulator and the estimator write, using their names:
truth files, D.2 measurements, the sim store (true biases) and the est store (naveq, KF, smoother,
std devs, timing, innovations, models in meta).  The numbers are random but statistically
controlled (known bias RMS, known error std) so that tests can check what the figures compute.
This is *not* a navigation simulation: the estimates are truth plus noise of chosen size.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core.earth import WGS84_A, WGS84_E2
from navlab.core.nvector import lat_long2n_E
from navlab.core.stochastic import simulate_markov

KINDS = ("sim", "sim+est", "real", "naveq_only")

#: KF sensor models written to the est meta (estimator.ini keys, guide E.2 values)
MODELS = {
    "pd_mn_gyro_x": 2.91e-5, "pd_mn_gyro_y": 2.91e-5, "pd_mn_gyro_z": 2.91e-5,
    "std_Domg_gyro_bias_x": 4.85e-6, "std_Domg_gyro_bias_y": 4.85e-6, "std_Domg_gyro_bias_z": 4.85e-6,
    "pd_mn_acc_x": 9.81e-5, "pd_mn_acc_y": 9.81e-5, "pd_mn_acc_z": 9.81e-5,
    "std_Df_acc_bias_x": 1.1e-2, "std_Df_acc_bias_y": 1.1e-2, "std_Df_acc_bias_z": 1.1e-2,
    "std_w_posm_dp_x": 1.5, "std_w_posm_dp_y": 1.5, "std_posm_bias_is_depth_dependent": 0,
    "std_Dp_posm_bias_angle_deg": 0.3, "std_Dp_posm_bias_x": 2.0, "std_Dp_posm_bias_y": 2.0,
    "std_w_depthm": 0.02, "std_Dz_depthm_bias": 0.15,
    "std_w_DVL_x": 6e-3, "std_w_DVL_y": 6e-3, "std_w_DVL_z": 6e-3,
    "std_Dv_DVL_bias_x": 3e-3, "std_Dv_DVL_bias_y": 3e-3, "std_Dv_DVL_bias_z": 3e-3,
    "std_w_cmps_deg": 0.01, "std_Dyaw_cmps_bias_deg": 0.9,
}


def estimator_models() -> dict:
    """:data:`MODELS` in the form the estimator writes to the est meta (navlab/estimator/run.py
    ``_models_meta``): per bias state ``{"std": [...], "T": [...]}`` and ``std_w_<sensor>``, SI."""
    d = np.deg2rad(1.0)
    return {
        "pd_mn_gyro": [MODELS[f"pd_mn_gyro_{a}"] for a in "xyz"],
        "pd_mn_acc": [MODELS[f"pd_mn_acc_{a}"] for a in "xyz"],
        "Domg_gyro_bias": {"std": [MODELS[f"std_Domg_gyro_bias_{a}"] for a in "xyz"], "T": [600.0] * 3},
        "Df_acc_bias": {"std": [MODELS[f"std_Df_acc_bias_{a}"] for a in "xyz"], "T": [600.0] * 3},
        "Dp_posm_bias": {"std": [MODELS["std_Dp_posm_bias_x"], MODELS["std_Dp_posm_bias_y"]],
                         "T": [60.0, 60.0]},
        "Dz_depthm_bias": {"std": [MODELS["std_Dz_depthm_bias"]], "T": [100.0]},
        "Dv_DVL_bias": {"std": [MODELS[f"std_Dv_DVL_bias_{a}"] for a in "xyz"], "T": [800.0] * 3},
        "Dyaw_cmps_bias": {"std": [MODELS["std_Dyaw_cmps_bias_deg"] * d], "T": [600.0]},
        "std_w_posm": [MODELS["std_w_posm_dp_x"], MODELS["std_w_posm_dp_y"]],
        "std_w_depthm": [MODELS["std_w_depthm"]],
        "std_w_DVL": [MODELS[f"std_w_DVL_{a}"] for a in "xyz"],
        "std_w_cmps": [MODELS["std_w_cmps_deg"] * d],
    }


@dataclass
class Synthetic:
    """What :func:`make_synthetic_workdir` wrote: the path and the true bias histories (SI)."""

    workdir: Path
    kind: str
    true_bias: dict = field(default_factory=dict)
    est_bias: dict = field(default_factory=dict)


def _truth(duration, h, lat0, lon0, z0):
    t = np.arange(0.0, duration + h / 2, h)
    yaw = np.deg2rad(90.0) + np.deg2rad(30.0) * np.sin(2 * np.pi * t / 300.0)
    speed = 2.0
    north = np.concatenate([[0.0], np.cumsum(speed * np.cos(yaw[:-1]) * h)])
    east = np.concatenate([[0.0], np.cumsum(speed * np.sin(yaw[:-1]) * h)])
    s2 = np.sin(lat0) ** 2
    R_M = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
    R_N = WGS84_A / np.sqrt(1 - WGS84_E2 * s2)
    lat = lat0 + north / (R_M - z0)
    lon = lon0 + east / ((R_N - z0) * np.cos(lat0))
    z = z0 + 2.0 * np.sin(2 * np.pi * t / 200.0)
    roll = np.deg2rad(2.0) * np.sin(2 * np.pi * t / 7.0)
    pitch = np.deg2rad(1.0) * np.sin(2 * np.pi * t / 11.0)
    v = np.column_stack([np.full_like(t, speed), np.zeros_like(t), np.zeros_like(t)])
    return t, lat, lon, z, roll, pitch, yaw, v


def make_synthetic_workdir(path, kind: str = "sim+est", *, duration: float = 300.0, h: float = 0.1,
                           kf_dt: float = 1.0, seed: int = 1, dvl_bias_rms: float = 3e-3,
                           write_truth_files: bool = True,
                           truth_in_store: bool = True) -> Synthetic:
    """Write a synthetic working directory of ``kind`` (``sim``, ``sim+est``, ``real``,
    ``naveq_only``) into ``path``: ``duration`` s of truth at step ``h`` [s], aiding sensors and
    KF at ``kf_dt`` [s].  The smoothed DVL bias estimate has RMS ``dvl_bias_rms`` [m/s] on each
    axis exactly (the summary's red rule compares it with the model 3e-3 m/s).  The truth goes to
    the truth files (``write_truth_files``) and, as the simulator writes it, to the sim store
    (``truth_in_store``: ``t``, ``n_EB_E``, ``z``, ``roll``, ``pitch``, ``yaw_north``,
    ``v_EB_B``)."""
    from navlab.core import datafiles, results
    from navlab.sensors.files import write_sensor
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}")
    rng = np.random.default_rng(seed)
    workdir = Path(path)
    ddir = workdir / "data"
    ddir.mkdir(parents=True, exist_ok=True)
    lat0, lon0, z0 = np.deg2rad(60.0), np.deg2rad(10.0), 50.0
    t, lat, lon, z, roll, pitch, yaw, v = _truth(duration, h, lat0, lon0, z0)
    syn = Synthetic(workdir, kind)
    truth_here = kind in ("sim", "sim+est", "naveq_only")
    if truth_here and write_truth_files:
        datafiles.write_matrix(ddir / "true_position.txt", np.column_stack([t, lat, lon, z]))
        datafiles.write_matrix(ddir / "true_attitude.txt", np.column_stack([t, roll, pitch, yaw]))
        datafiles.write_matrix(ddir / "true_velocity.txt", np.column_stack([t, v]))

    # IMU increments (rough: rates of the truth + Earth rate, specific force = -g down)
    imu_tv = t[1:]
    yaw_rate = np.gradient(np.unwrap(yaw), t)[1:]
    dth = np.column_stack([np.gradient(roll, t)[1:], np.gradient(pitch, t)[1:], yaw_rate]) * h
    dvv = np.tile([0.0, 0.0, -9.82 * h], (len(imu_tv), 1))
    b_gyro = simulate_markov(np.full(3, 4.85e-6), np.full(3, 600.0), h, rng, len(imu_tv))
    b_acc = simulate_markov(np.full(3, 1.1e-2), np.full(3, 600.0), h, rng, len(imu_tv))
    write_sensor(ddir, "IMU", imu_tv, sav_delta_theta_gyro_m=dth + b_gyro * h,
                           sav_delta_v_acc_m=dvv + b_acc * h)

    # aiding sensors at kf_dt
    step = int(round(kf_dt / h))
    k = np.arange(step, len(t), step)
    ta = t[k]
    na = len(ta)
    b = {
        "posm": simulate_markov(np.full(2, 2.0), np.full(2, 60.0), kf_dt, rng, na),
        "depthm": simulate_markov(np.array([0.15]), np.array([100.0]), kf_dt, rng, na),
        "DVL": simulate_markov(np.full(3, 3e-3), np.full(3, 800.0), kf_dt, rng, na),
        "cmps": simulate_markov(np.array([np.deg2rad(0.9)]), np.array([600.0]), kf_dt, rng, na),
    }
    s2 = np.sin(lat0) ** 2
    R_M = WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
    R_N = WGS84_A / np.sqrt(1 - WGS84_E2 * s2)
    dp = b["posm"] + rng.normal(0, 1.5, (na, 2))
    n_posm = lat_long2n_E(lat[k] + dp[:, 0] / R_M, lon[k] + dp[:, 1] / (R_N * np.cos(lat0)))
    write_sensor(ddir, "posm", ta, sav_n_E_posm_m=n_posm)
    write_sensor(ddir, "depthm", ta,
                           sav_z_depthm_m=z[k] + b["depthm"][:, 0] + rng.normal(0, 0.02, na))
    write_sensor(ddir, "DVL", ta, sav_v_EB_B_DVL_m=v[k] + b["DVL"] + rng.normal(0, 6e-3, (na, 3)))
    yaw_m = np.mod(yaw[k] + b["cmps"][:, 0] + rng.normal(0, np.deg2rad(0.01), na), 2 * np.pi)
    write_sensor(ddir, "cmps", ta, sav_yaw_north_cmps_m=yaw_m)
    syn.true_bias = {"gyro": b_gyro, "acc": b_acc, **b}

    if truth_here:
        sim = {"sav_Domg_gyro_bias": b_gyro, "sav_Df_acc_bias": b_acc, "IMU_tv": imu_tv,
               "sav_Dp_posm_bias": b["posm"], "sav_Dz_depthm_bias": b["depthm"][:, 0],
               "sav_Dv_DVL_bias": b["DVL"], "sav_Dyaw_cmps_bias": b["cmps"][:, 0],
               "posm_tv": ta, "depthm_tv": ta, "DVL_tv": ta, "cmps_tv": ta}
        if truth_in_store:
            sim.update(t=t, n_EB_E=lat_long2n_E(lat, lon), z=z, roll=roll, pitch=pitch,
                       yaw_north=np.mod(yaw, 2 * np.pi), v_EB_B=v)
        results.save_results(workdir, sim, store="sim")
    if kind == "sim":
        return syn

    est: dict = {}
    # navigation equations: truth + a drift growing between resets every 5 s
    nav_tv = imu_tv
    drift = np.mod(nav_tv, 5.0)[:, None] * np.array([0.02, -0.01]) / R_M
    est["naveq_tv"] = nav_tv
    est["sav_n_E_naveq_c"] = lat_long2n_E(lat[1:] + drift[:, 0], lon[1:] + drift[:, 1])
    est["sav_z_naveq_c"] = z[1:] + 0.01 * np.mod(nav_tv, 5.0)
    if kind != "naveq_only":
        kf_tv = ta
        n = len(kf_tv)
        for src, e_pos, frac in (("KF_u", 1.0, 1.0), ("smooth", 0.3, 0.6)):
            ep = rng.normal(0, e_pos, (n, 3))
            est[f"sav_n_E_{src}"] = lat_long2n_E(lat[k] + ep[:, 0] / R_M,
                                                 lon[k] + ep[:, 1] / (R_N * np.cos(lat0)))
            est[f"sav_z_{src}"] = z[k] + ep[:, 2] * 0.1
            ea = rng.normal(0, np.deg2rad(0.05) * frac, (n, 3))
            est[f"sav_roll_{src}"] = roll[k] + ea[:, 0]
            est[f"sav_pitch_{src}"] = pitch[k] + ea[:, 1]
            est[f"sav_yaw_{src}"] = yaw[k] + ea[:, 2]
            est[f"sav_v_EB_B_{src}"] = v[k] + rng.normal(0, 0.01 * frac, (n, 3))
            est[f"sav_std_north_{src}"] = np.full(n, e_pos)
            est[f"sav_std_east_{src}"] = np.full(n, e_pos)
            est[f"sav_std_z_{src}"] = np.full(n, 0.1 * e_pos)
            for a in ("roll", "pitch", "yaw"):
                est[f"sav_std_{a}_{src}"] = np.full(n, np.deg2rad(0.05) * frac)
            est[f"sav_std_v_EB_B_{src}"] = np.full((n, 3), 0.01 * frac)
            for sensor, state, tb in (("gyro", "Domg_gyro_bias", b_gyro[k - 1]),
                                      ("acc", "Df_acc_bias", b_acc[k - 1]),
                                      ("posm", "Dp_posm_bias", b["posm"]),
                                      ("depthm", "Dz_depthm_bias", b["depthm"]),
                                      ("DVL", "Dv_DVL_bias", b["DVL"]),
                                      ("cmps", "Dyaw_cmps_bias", b["cmps"])):
                e = tb + rng.normal(0, 0.1, tb.shape) * tb.std(axis=0)
                if sensor == "DVL":
                    e = e / np.sqrt(np.mean(e ** 2, axis=0)) * dvl_bias_rms
                key = next(k for k in MODELS if k.startswith(f"std_{state}"))
                scale = np.deg2rad(1.0) if key.endswith("_deg") else 1.0
                std = np.full(e.shape, 0.3 * MODELS[key] * scale)
                one = e.shape[1] == 1
                est[f"sav_{state}_{src}"] = e[:, 0] if one else e
                est[f"sav_std_{state}_{src}"] = std[:, 0] if one else std
                syn.est_bias[(sensor, src)] = e
        est["KF_tv"] = kf_tv
        n_meas = np.full(n, 4.0)
        n_meas[::10] = 0.0
        n_meas[5::10] = 1.0
        est["sav_KF_n_meas"] = n_meas
        est["sav_KF_no_meas"] = (n_meas == 0).astype(float)
        for sensor, dim, s in (("posm", 2, 2.5), ("depthm", 1, 0.15), ("DVL", 3, 7e-3),
                               ("cmps", 1, np.deg2rad(0.9))):
            est[f"{sensor}_innov_tv"] = ta
            est[f"sav_innov_{sensor}"] = rng.normal(0, s, (na, dim))
            est[f"sav_innov_std_{sensor}"] = np.full((na, dim), s)
    from navlab.core.lineage import LINEAGE_KEY, data_lineage
    meta = {"summary": {"naveq_only": kind == "naveq_only"}, LINEAGE_KEY: data_lineage(workdir)}
    if kind != "naveq_only":
        meta["models"] = estimator_models()
    results.save_results(workdir, est, meta=meta, store="est")
    return syn
