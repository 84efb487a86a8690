"""Simulated land-vehicle working directories for the IMU-state and alignment tests: the
template working directory (navlab-new sim) with the car trajectory of
tests/data/trajrate_car.py (or a walk), GNSS-like position fixes (posm) and height (depthm),
no DVL and no compass, and a MEMS-class IMU with scale-factor errors."""

from __future__ import annotations

import shutil
from pathlib import Path

from legacy_fixtures import set_key

DATA = Path(__file__).parent / "data"

#: IMU_sim.ini and estimator.ini values of the IMU (the estimator's model = the simulator's)
IMU_MODEL = {
    "h_IMU": 0.02,
    **{f"pd_mn_gyro_{a}": 8.7e-5 for a in "xyz"},          # 0.3 deg/sqrt(h)
    **{f"std_Domg_gyro_bias_{a}": 4.85e-5 for a in "xyz"},  # 10 deg/h
    **{f"T_Domg_gyro_bias_{a}": 600 for a in "xyz"},
    **{f"pd_mn_acc_{a}": 1e-3 for a in "xyz"},              # 0.06 m/s/sqrt(h)
    **{f"std_Df_acc_bias_{a}": 1e-2 for a in "xyz"},        # 1 mg
    **{f"T_Df_acc_bias_{a}": 600 for a in "xyz"},
}
#: scale-factor std of the simulation and of the estimator's model [-]
SF_STD = {"gyro": 5e-3, "acc": 5e-3}
#: GNSS-like position (posm) and height (depthm): 1 Hz, 0.5 m white noise, slow 0.3 m bias
GNSS = {"posm": {"h_posm": 1.0, "std_w_posm_dp_x": 0.5, "std_w_posm_dp_y": 0.5,
                 "std_Dp_posm_bias_x": 0.3, "std_Dp_posm_bias_y": 0.3,
                 "T_Dp_posm_bias_x": 300, "T_Dp_posm_bias_y": 300},
        "depthm": {"h_depthm": 1.0, "std_w_depthm": 1.0, "std_Dz_depthm_bias": 0.5,
                   "T_Dz_depthm_bias": 300}}


def land_workdir(tmp: Path, trajrate: Path | None = None, *, t_end: float = 420.0,
                 speed: float = 0.0, yaw_deg: float = 30.0, seed: int = 1,
                 scale_factors: bool = True, misalign_deg: float = 0.0) -> Path:
    """A simulation working directory (module docstring) at ``tmp``: ``trajrate`` (default the
    car), ``t_end`` [s], initial forward speed [m/s] and yaw [deg]; ``scale_factors``: simulate
    them (SF_STD) and estimate them; ``misalign_deg``: simulate and estimate triad misalignments
    of this std (0: neither).  The estimator starts at the true initial state with
    cov_matrix.ini's uncertainty."""
    from navlab.templates import new_workdir
    wd = Path(tmp)
    new_workdir("sim", wd)
    shutil.copy(trajrate or DATA / "trajrate_car.py", wd / "trajrate.py")
    shutil.copy(DATA / "trajrate_segments.py", wd / "trajrate_segments.py")   # its helper
    sim = wd / "simulator.ini"
    for k, v in {"sim_stoptime": t_end, "h": 0.02, "DVL_available": 0, "cmps_available": 0,
                 "random_seed": seed, "skip_simulation_plot": 1, "z": 0,
                 "v_EB_B_x": speed, "yaw_deg": yaw_deg}.items():
        set_key(sim, k, v)
    est = wd / "estimator.ini"
    for k, v in {"z": 0, "v_EB_B_x": speed, "yaw_deg": yaw_deg, "skip_estimation_plot": 1,
                 "n_of_k_KF_per_reset": 1, "std_w_posm_dp_x": 0.5, "std_w_posm_dp_y": 0.5,
                 "std_Dp_posm_bias_x": 0.3, "std_Dp_posm_bias_y": 0.3,
                 "T_Dp_posm_bias_x": 300, "T_Dp_posm_bias_y": 300, "std_w_depthm": 1.0,
                 "std_Dz_depthm_bias": 0.5, "T_Dz_depthm_bias": 300}.items():
        set_key(est, k, v)
    for k, v in IMU_MODEL.items():
        set_key(wd / "IMU_sim.ini", k, v)
        if k != "h_IMU":
            set_key(est, k, v)
    for s, keys in GNSS.items():
        for k, v in keys.items():
            set_key(wd / f"{s}_sim.ini", k, v)
    for a in "xyz":
        for part, name in (("gyro", "Domg_gyro_sf"), ("acc", "Df_acc_sf")):
            std = SF_STD[part] if scale_factors else 0.0
            set_key(wd / "IMU_sim.ini", f"std_{name}_{a}", std)
            set_key(est, f"std_{name}_{a}", SF_STD[part])
    set_key(est, "estimate_IMU_scale_factors", int(scale_factors))
    if misalign_deg > 0:
        for a in "xyz":
            for name in (f"std_gyro_misalign_deg_{a}", f"std_acc_misalign_deg_{a}"):
                set_key(wd / "IMU_sim.ini", name, misalign_deg)
                set_key(est, name, misalign_deg)
        set_key(est, "estimate_IMU_misalignment", 1)
    cov = wd / "cov_matrix.ini"
    for k, v in {"std_e_LB_L_z_deg": 2, "std_dp_L_x": 0.5, "std_dp_L_y": 0.5,
                 "std_dp_L_z": 1.0, "posm_was_used_for_init": 0,
                 "depthm_was_used_for_init": 0}.items():
        set_key(cov, k, v)
    return wd
