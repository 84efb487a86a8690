"""The estimated trajectory that export writes, taken from the estimator's results store.

One :class:`Solution` holds a trajectory from one source: ``smooth`` (RTS smoother), ``KF_u`` (real-time
Kalman filter) or ``naveq_c`` (navigation equations alone, when ``naveq_only = 1``), with absolute time
(``start_time`` + the source's time vector) and, where the estimator saved them, standard deviations.
Conventions as everywhere in navlab: radians, metres, ``z`` depth positive down, yaw relative north in
(-pi, pi], ``v_EB_B`` velocity relative to E decomposed in B, ``wander_azimuth`` alpha = angle from
north to L's x axis, positive about down.

Store names read (navlab.estimator.run, docs/results.md): ``KF_tv`` / ``naveq_tv``;
``sav_{n_E,z,roll,pitch,yaw,v_EB_B,wander_azimuth}_<src>``; std devs
``sav_std_{north,east,z,roll,pitch,yaw,v_EB_B,dv_L}_<src>`` (and ``sav_std_v_EB_N_<src>`` when saved).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from navlab.core.datafiles import read_start_time
from navlab.core.errors import ConfigError, warn
from navlab.export.gpstime import check_time_system, to_gps_seconds, to_unix_utc
from navlab.core.nvector import n_E2lat_long
from navlab.core.results import load_results, results_exist
from navlab.core.workdir import data_dir

#: Std-dev groups of a Solution: (N, 3) each, SI units.
STD_GROUPS = {
    "position": "north, east, down [m]",
    "attitude": "roll, pitch, yaw relative north [rad]",
    "velocity_B": "v_EB_B x, y, z [m/s]",
    "velocity_N": "v_EB north, east, down [m/s]",
}


@dataclass
class Solution:
    """A trajectory to export (time along axis 0).

    t: (N,) s after start_time.  t_abs: (N,) start_time + t, s, in ``time_system`` ('utc': UNIX time;
    'gpst': GPST read as UNIX-style calendar seconds).  lat, long: (N,) geodetic, rad.  z: (N,)
    depth, m, positive down.  roll, pitch, yaw: (N,) rad, yaw relative north.  v_EB_B: (N,3) m/s.
    wander_azimuth: (N,) rad (zeros when the store has none: L = N).  std: group -> (N,3), see
    :data:`STD_GROUPS`.  source: 'smooth', 'KF_u' or 'naveq_c'.
    """
    source: str
    t: np.ndarray
    t_abs: np.ndarray
    start_time: float
    lat: np.ndarray
    long: np.ndarray
    z: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    v_EB_B: np.ndarray
    wander_azimuth: np.ndarray
    std: dict = field(default_factory=dict)
    time_system: str = "utc"

    @property
    def t_unix(self) -> np.ndarray:
        """(N,) UNIX time (UTC) [s]."""
        return to_unix_utc(self.t_abs, self.time_system)

    @property
    def gps_seconds(self) -> np.ndarray:
        """(N,) continuous GPS seconds since 1980-01-06 00:00:00 UTC."""
        return to_gps_seconds(self.t_abs, self.time_system)

    def select(self, idx) -> "Solution":
        """The rows ``idx`` (boolean mask or integer indices)."""
        pick = lambda a: np.asarray(a)[idx]  # noqa: E731
        return replace(self, t=pick(self.t), t_abs=pick(self.t_abs), lat=pick(self.lat),
                       long=pick(self.long), z=pick(self.z), roll=pick(self.roll),
                       pitch=pick(self.pitch), yaw=pick(self.yaw), v_EB_B=pick(self.v_EB_B),
                       wander_azimuth=pick(self.wander_azimuth),
                       std={k: pick(v) for k, v in self.std.items()})

    def __len__(self) -> int:
        return len(self.t)


def solution_source(realtime: bool, names) -> str:
    """Which source to export: the smoother, else (``realtime``) the KF, or naveq when naveq_only."""
    if not realtime:
        if "sav_n_E_smooth" not in names:
            raise ConfigError("no smoothed estimates in the results (make_smoothed_estimates = 0 or "
                              "naveq_only = 1): export with --realtime", key="make_smoothed_estimates")
        return "smooth"
    if "sav_n_E_KF_u" in names:
        return "KF_u"
    if "sav_n_E_naveq_c" in names:
        return "naveq_c"
    raise ConfigError("the results hold neither Kalman filter nor navigation-equation estimates")


def _rotate_horizontal_std(std_L: np.ndarray, wa: np.ndarray) -> np.ndarray:
    """Std (N,3) along L x, y, z -> north, east, down, from the diagonal only (L = Rz(wa) N).

    ``var_N = c^2 var_x + s^2 var_y``, ``var_E = s^2 var_x + c^2 var_y`` (cross covariance not in the
    store, taken as 0): exact for wa = 0 and for equal x/y variances; the horizontal RMS
    ``sqrt(var_N + var_E)`` is always exact.
    """
    c2, s2 = np.cos(wa) ** 2, np.sin(wa) ** 2
    vx, vy = std_L[:, 0] ** 2, std_L[:, 1] ** 2
    return np.column_stack([np.sqrt(c2 * vx + s2 * vy), np.sqrt(s2 * vx + c2 * vy), std_L[:, 2]])


def read_stds(res, src: str, wa: np.ndarray) -> dict:
    """The std groups (:data:`STD_GROUPS`) of ``src`` that the store ``res`` holds, (N, 3) each."""
    g = lambda k: (np.asarray(res[f"sav_std_{k}_{src}"], dtype=float)  # noqa: E731
                   if f"sav_std_{k}_{src}" in res else None)
    std = {}
    north, east, z = g("north"), g("east"), g("z")
    if north is not None and east is not None and z is not None:
        std["position"] = np.column_stack([north, east, z])
    roll, pitch, yaw = g("roll"), g("pitch"), g("yaw")
    if roll is not None and pitch is not None and yaw is not None:
        std["attitude"] = np.column_stack([roll, pitch, yaw])
    if g("v_EB_B") is not None:
        std["velocity_B"] = g("v_EB_B").reshape(-1, 3)
    if g("v_EB_N") is not None:
        std["velocity_N"] = g("v_EB_N").reshape(-1, 3)
    elif g("dv_L") is not None:
        std["velocity_N"] = _rotate_horizontal_std(g("dv_L").reshape(-1, 3), wa)
    return std


def load_solution(workdir: str | Path, realtime: bool = False,
                  interval: tuple[float, float] | None = None, time_system: str = "utc") -> Solution:
    """Read the estimator's results store of ``workdir`` into a :class:`Solution`.

    ``realtime`` selects the Kalman filter (or, with ``naveq_only = 1``, the navigation equations)
    instead of the smoother; ``interval`` = (t0, t1) in s after start_time keeps that part only;
    ``time_system`` says what data/start_time.txt counts: 'utc' (UNIX time, navlab's convention) or
    'gpst' (GPST as UNIX-style seconds, as RTKLIB writes and the rtk-drive data set uses).
    """
    time_system = check_time_system(time_system)
    if not results_exist(workdir, "est"):
        raise ConfigError(f"no estimation results in {Path(workdir) / 'data' / 'results' / 'est'}: "
                          "run navlab-est first")
    res = load_results(workdir, store="est")
    src = solution_source(realtime, res.keys())
    tv_name = "naveq_tv" if src == "naveq_c" else "KF_tv"
    t = np.asarray(res[tv_name], dtype=float).reshape(-1)
    start_time, found = read_start_time(data_dir(workdir))
    if not found:
        warn("data/start_time.txt is absent: exported times are seconds after t = 0, not UNIX time",
             file=data_dir(workdir) / "start_time.txt")
    n_E = np.asarray(res[f"sav_n_E_{src}"], dtype=float)
    lat, long = n_E2lat_long(n_E)
    wa_name = f"sav_wander_azimuth_{src}"
    wa = (np.asarray(res[wa_name], dtype=float).reshape(-1) if wa_name in res
          else np.zeros_like(t))
    get = lambda k: np.asarray(res[f"sav_{k}_{src}"], dtype=float)  # noqa: E731
    sol = Solution(source=src, t=t, t_abs=start_time + t, start_time=start_time,
                   lat=np.asarray(lat), long=np.asarray(long), z=get("z").reshape(-1),
                   roll=get("roll").reshape(-1), pitch=get("pitch").reshape(-1),
                   yaw=get("yaw").reshape(-1), v_EB_B=get("v_EB_B").reshape(-1, 3),
                   wander_azimuth=wa, std=read_stds(res, src, wa), time_system=time_system)
    check_finite(sol, tv_name, src)
    if interval is not None:
        t0, t1 = (float(v) for v in interval)
        if t1 <= t0:
            raise ConfigError(f"interval end {t1} is not after its start {t0}", key="--interval")
        mask = (sol.t >= t0) & (sol.t <= t1)
        if not mask.any():
            raise ConfigError(f"no estimates between {t0} and {t1} s (the results cover "
                              f"{sol.t[0]:.3f} to {sol.t[-1]:.3f} s)", key="--interval")
        sol = sol.select(mask)
    return sol


def check_finite(sol: Solution, tv_name: str, src: str) -> None:
    """ConfigError naming the store variable and the first epoch where the solution is NaN or
    infinite: no export format may hold ``nan`` (a diverged estimation; see estimator_log.txt)."""
    fields = [(tv_name, sol.t), (f"sav_n_E_{src}", np.column_stack([sol.lat, sol.long])),
              (f"sav_z_{src}", sol.z), (f"sav_roll_{src}", sol.roll),
              (f"sav_pitch_{src}", sol.pitch), (f"sav_yaw_{src}", sol.yaw),
              (f"sav_v_EB_B_{src}", sol.v_EB_B), (f"sav_wander_azimuth_{src}", sol.wander_azimuth),
              ("data/start_time.txt", np.asarray([sol.start_time]))]
    fields += [(f"the {g} std devs of {src}", a) for g, a in sol.std.items()]
    for name, a in fields:
        a = np.asarray(a, dtype=float)
        bad = ~np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1) if a.size else np.zeros(0, bool)
        if bad.any():
            k = int(np.argmax(bad))
            at = f"t = {sol.t[k]:.6f} s, " if name != tv_name and k < sol.t.size \
                and np.isfinite(sol.t[k]) else ""
            raise ConfigError(f"{name} is NaN or infinite from epoch {k} ({at}{int(bad.sum())} of "
                              f"{bad.size} epochs): the estimate is not valid there and nothing "
                              "is exported (see estimator_log.txt; run navlab-est again after "
                              "fixing the input)")


def every_s_indices(t: np.ndarray, every: float | None) -> np.ndarray:
    """Indices of the first epoch in each ``every``-second bin from ``t[0]``, plus the last epoch.

    ``every`` None or 0: all epochs.  t : (N,) increasing, s.
    """
    t = np.asarray(t, dtype=float)
    if every is None or every <= 0 or t.size == 0:
        return np.arange(t.size)
    b = np.floor((t - t[0]) / every + 1e-9)
    idx = np.flatnonzero(np.concatenate([[True], np.diff(b) > 0]))
    if idx[-1] != t.size - 1:
        idx = np.append(idx, t.size - 1)
    return idx
