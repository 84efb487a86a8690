"""A synthetic estimator results store, for the export tests and benchmarks (no estimator run).

The trajectory is analytic: a circle of ``radius`` m at ``speed`` m/s around (lat0, long0), heading
along the circle, small roll/pitch oscillations, depth oscillating about ``depth0``, and a wander
azimuth that drifts through +-pi (so every angle wrap is exercised).  Saved under the estimator's
names (navlab.estimator.run): ``KF_tv``, ``sav_{n_E,z,roll,pitch,yaw,v_EB_B,wander_azimuth}_<src>``
and std devs ``sav_std_{north,east,z,roll,pitch,yaw,v_EB_B,dv_L}_<src>`` for src smooth and KF_u;
``naveq_tv`` / ``sav_*_naveq_c`` too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navlab.core.datafiles import write_start_time
from navlab.core.earth import WGS84_E2, radii_of_curvature
from navlab.core.nvector import lat_long2n_E
from navlab.core.results import save_results
from navlab.core.rotation import wrap_pi, zyx2R
from navlab.core.workdir import data_dir


def synthetic_track(t: np.ndarray, lat0: float = np.radians(59.9), long0: float = np.radians(10.7),
                    radius: float = 400.0, speed: float = 2.0, depth0: float = 50.0) -> dict:
    """Analytic track at times t (N,) [s]: lat, long, z, roll, pitch, yaw, v_EB_B, wander_azimuth."""
    R_M, R_N = radii_of_curvature(np.sin(lat0) ** 2)
    w = speed / radius
    psi = w * t
    north, east = radius * np.sin(psi), radius * (1.0 - np.cos(psi))
    lat = lat0 + north / R_M
    long = long0 + east / (R_N * np.cos(lat0))
    z = depth0 + 3.0 * np.sin(2 * np.pi * t / 300.0)
    z_d = 3.0 * 2 * np.pi / 300.0 * np.cos(2 * np.pi * t / 300.0)
    yaw = wrap_pi(psi)
    roll = np.radians(2.0) * np.sin(2 * np.pi * t / 17.0)
    pitch = np.radians(1.5) * np.cos(2 * np.pi * t / 23.0)
    v_N = np.column_stack([speed * np.cos(psi), speed * np.sin(psi), z_d])
    R_NB = zyx2R(yaw, pitch, roll)
    v_B = np.einsum("nji,nj->ni", R_NB, v_N)
    wa = wrap_pi(3.0 + 2e-3 * t)
    return dict(lat=lat, long=long, z=z, roll=roll, pitch=pitch, yaw=yaw, v_EB_B=v_B,
                wander_azimuth=wa)


def make_synthetic_est_store(workdir: str | Path, duration: float = 600.0, rate_hz: float = 4.0,
                             start_time: float = 1.7e9 + 0.25, seed: int = 1,
                             naveq_only: bool = False, **track) -> dict:
    """Save a synthetic est store (module docstring) and data/start_time.txt into ``workdir``;
    returns the variables saved."""
    rng = np.random.default_rng(seed)
    n = int(round(duration * rate_hz)) + 1
    t = np.arange(n) / rate_hz + rng.uniform(0, 0.2 / rate_hz, n) * (np.arange(n) > 0)
    V = {"naveq_tv": t}
    srcs = ("naveq_c",) if naveq_only else ("naveq_c", "KF_u", "smooth")
    if not naveq_only:
        V["KF_tv"] = t
    for k, src in enumerate(srcs):
        tr = synthetic_track(t, **track)
        jitter = 1e-7 * k
        V[f"sav_n_E_{src}"] = lat_long2n_E(tr["lat"] + jitter, tr["long"])
        for name in ("z", "roll", "pitch", "yaw", "v_EB_B", "wander_azimuth"):
            V[f"sav_{name}_{src}"] = tr[name]
        if src == "naveq_c":
            continue
        s = 1.0 if src == "KF_u" else 0.5
        grow = 1.0 + 0.5 * np.sin(t / 50.0) ** 2
        V[f"sav_std_north_{src}"] = s * 0.8 * grow
        V[f"sav_std_east_{src}"] = s * 0.6 * grow
        V[f"sav_std_z_{src}"] = s * 0.05 * grow
        V[f"sav_std_roll_{src}"] = s * np.radians(0.02) * grow
        V[f"sav_std_pitch_{src}"] = s * np.radians(0.03) * grow
        V[f"sav_std_yaw_{src}"] = s * np.radians(0.1) * grow
        V[f"sav_std_v_EB_B_{src}"] = s * np.column_stack([0.01 * grow, 0.02 * grow, 0.005 * grow])
        V[f"sav_std_dv_L_{src}"] = s * np.column_stack([0.015 * grow, 0.012 * grow, 0.005 * grow])
    from navlab.core.lineage import LINEAGE_KEY, data_lineage
    write_start_time(data_dir(workdir), start_time)
    save_results(workdir, V, meta={"synthetic": True, "e2": WGS84_E2,
                                   LINEAGE_KEY: data_lineage(workdir)}, store="est")
    return V
