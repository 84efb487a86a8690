"""Shared helpers for the estimator tests: working directories with the guide's example files
and true errors of the estimator against the simulator's truth (data/results/sim)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np

SHARED = Path(__file__).parents[1] / ".." / "shared"
LEGACY = SHARED / "legacy-ini"

TRAJRATE_M = """omg_LB_B_a_deg = [0 , 7*sin(0.17*2*pi*t) , 0 ]'; % oscillate in pitch
v_EB_B_d_a = [0,0,0]';
if t >= 100 & t < 110, v_EB_B_d_a = [0.21,0,0]'; end; % accelerate
% Converts the angular rate in deg/s to radians/s
omg_LB_B_a=rad(omg_LB_B_a_deg);
"""


def set_key(path: Path, key: str, value) -> None:
    """Replace the value text of ``key = value`` in an ini file (first occurrence)."""
    text = path.read_text()
    new, n = re.subn(rf"(?m)^(\s*{re.escape(key)}\s*=\s*)([^%\s;]+)", rf"\g<1>{value}", text,
                     count=1)
    if n == 0:
        new = text + f"\n{key} = {value}\n"
    path.write_text(new)


def example_workdir(tmp: Path, trajrate: str = TRAJRATE_M) -> Path:
    """The guide's example working directory (legacy ini files + compass keys + Trajrate.m)."""
    wd = Path(tmp)
    wd.mkdir(parents=True, exist_ok=True)
    for f in LEGACY.glob("*.ini"):
        shutil.copy(f, wd / f.name)
    with open(wd / "cmps_sim.ini", "a") as fh:
        fh.write("\nstd_w_cmps_deg = 0.01\nstd_Dyaw_cmps_bias_deg = 0.9\nT_Dyaw_cmps_bias = 600\n")
    (wd / "Trajrate.m").write_text(trajrate)
    return wd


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
