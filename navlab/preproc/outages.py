"""The standard test of a real data set (dataset README, docs/real-data.md): GNSS outages.

:func:`make_outage_workdir` copies a working directory with the GNSS blanked in given windows
(posm, depthm and velm rows, their quality rows and the parts of ZUPT intervals inside: those come
from the GNSS speed too); :func:`peer_windows` gives the peer program's windows;
:func:`score_outages` compares an estimated track with the un-blanked RTK fixes (Q = 1) inside the
windows (horizontal error in metres, at the fix times: the estimate at the nearest KF step moved by
its own velocity over the time difference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.core import datafiles as D
from navlab.core import nvector
from navlab.core.rotation import zyx2R
from navlab.core.workdir import data_dir
from navlab.preproc.importer import Q_FILE, VELOCITY
from navlab.sensors import files as sensor_files, registry

__all__ = ["make_outage_workdir", "OutageScore", "score_outages", "horizontal_errors_at_fixes",
           "innovation_rms", "peer_windows", "PEER_WALK"]


# ------------------------------------------------------------------- the standard test ----
_INI_COPY = ("estimator.ini", "cov_matrix.ini", "preproc.ini")
#: the GNSS sensors the standard test blanks (with their quality rows)
_BLANKED = ("posm", "depthm", VELOCITY)


#: the peer program's outage test (rtklibexplorer/GNSS_IMU, drive_config.py): first outage this
#: long after the first GNSS epoch, none later than this before the last one, outages of L
#: seconds every PEER_PERIOD L seconds
PEER_START_S = 40.0
PEER_END_S = 30.0
PEER_PERIOD = 3
#: the same test in the peer's walk configuration (walk_config.py start_coast, end_coast,
#: imu_t_off): keyword arguments of :func:`peer_windows`
PEER_WALK = {"start": 25.0, "end": 45.0, "imu_lag": 0.0}


def peer_windows(t_first: float, t_last: float, length: float, imu_lag: float = 0.0,
                 start: float = PEER_START_S, end: float = PEER_END_S) -> np.ndarray:
    """(W, 2) GNSS outage windows [s] of the peer program's standard test for outages of
    ``length`` seconds: they start ``start`` seconds after the first GNSS epoch ``t_first``
    (any quality, the .pos file's first line) and every ``PEER_PERIOD * length`` seconds after,
    and end at the latest ``end`` seconds before the last epoch ``t_last`` (the last one cut
    there).  The peer marks them on the IMU's own time stamps, which lag the true time by
    ``imu_lag`` (its ``imu_t_off``, 0.125 s for rtk-drive): in true time they come that much
    earlier.  The defaults are the peer's drive configuration (drive_config.py: 40 s, 30 s; for
    rtk-drive 11 windows of 15 s, 6 of 30 s (the last 29 s), 3 of 60 s); its walk
    (walk_config.py) has ``start`` 25 s, ``end`` 45 s and no IMU lag (:data:`PEER_WALK`)."""
    s, e = t_first + start - imu_lag, t_last - end - imu_lag
    out = []
    a = s
    while a < e:
        out.append((a, min(a + length, e)))
        a += PEER_PERIOD * length
    return np.array(out, float).reshape(-1, 2)


def _in_windows(t, windows) -> np.ndarray:
    t = np.asarray(t, float)
    m = np.zeros(t.shape, bool)
    for a, b in np.asarray(windows, float).reshape(-1, 2):
        m |= (t >= a) & (t <= b)
    return m


def _cut_intervals(intervals, windows) -> np.ndarray:
    """Intervals (M, 2) minus the windows (W, 2): the pieces outside every window."""
    out = [tuple(iv) for iv in np.asarray(intervals, float).reshape(-1, 2)]
    for a, b in np.asarray(windows, float).reshape(-1, 2):
        nxt = []
        for c, d in out:
            if d <= a or c >= b:
                nxt.append((c, d))
                continue
            if c < a:
                nxt.append((c, a))
            if d > b:
                nxt.append((b, d))
        out = nxt
    return np.array(out, float).reshape(-1, 2)


def make_outage_workdir(src, dst, windows) -> dict:
    """Copy working directory ``src`` (ini files, quality, ZUPT, D.2 files, start_time) to
    ``dst`` with the GNSS blanked in ``windows`` (W, 2) [s after start_time]: posm and depthm rows
    and their quality rows removed, ZUPT intervals cut.  Returns {sensor: rows removed}."""
    src, dst = Path(src), Path(dst)
    sd, dd = data_dir(src), data_dir(dst)
    dd.mkdir(parents=True, exist_ok=True)
    items = []
    for name in _INI_COPY:
        p = src / name
        if p.exists():
            items.append((dst / name, p.read_bytes()))
    t0, _ = D.read_start_time(sd)
    items.append((dd / D.START_TIME_FILE, np.array([t0])))
    removed = {}
    for sensor in (registry.imu().name,) + _BLANKED:
        data = sensor_files.read_sensor(sd, sensor)
        if data is None:
            continue
        keep = ~_in_windows(data.tv, windows) if sensor in _BLANKED else \
            np.ones(data.tv.size, bool)
        removed[sensor] = int((~keep).sum())
        tv_name, meas = registry.get(sensor).files
        items.append((dd / tv_name, data.tv[keep]))
        items.extend((dd / name, np.asarray(data.values[Path(name).stem])[keep])
                     for name, _ in meas)
        q = src / D.est_quality_name(sensor)
        if q.exists():
            items.append((dst / q.name, D.read_matrix(q)[keep]))
        if sensor == "posm":
            qf = sd / Q_FILE
            if qf.exists():
                items.append((dd / Q_FILE, D.read_matrix(qf)[keep]))
    z = src / D.ZUPT_FILE
    if z.exists():
        cut = _cut_intervals(D.read_intervals(z), windows)
        if len(cut):
            items.append((dst / D.ZUPT_FILE, cut))
    D.write_many(items)
    return removed


@dataclass
class OutageScore:
    """Horizontal error [m] against the RTK fixes inside the windows: rms, max, n epochs, and
    per window (W, 3) rows of rms, max, n."""
    rms: float
    max: float
    n: int
    per_window: np.ndarray


def horizontal_errors_at_fixes(res, src: str, t_ref, n_ref) -> np.ndarray:
    """North/east error (M, 2) [m] of the estimate ``src`` (``smooth`` or ``KF_u``) of a results
    mapping ``res`` relative to reference n-vectors n_ref (M, 3) at times t_ref (M,): the
    estimate at the nearest KF step, moved by its own velocity (R_NB v_EB_B) to t_ref."""
    tv = np.asarray(res["KF_tv"])
    k = np.clip(np.searchsorted(tv, t_ref), 1, tv.size - 1)
    k = np.where(np.abs(tv[k - 1] - t_ref) < np.abs(tv[k] - t_ref), k - 1, k)
    R_NB = zyx2R(np.asarray(res[f"sav_yaw_{src}"])[k], np.asarray(res[f"sav_pitch_{src}"])[k],
                 np.asarray(res[f"sav_roll_{src}"])[k])
    v_N = np.einsum("kij,kj->ki", R_NB, np.asarray(res[f"sav_v_EB_B_{src}"])[k])
    p = nvector.n_EA_E_and_n_EB_E2p_AB_N(np.asarray(n_ref, float),
                                         np.asarray(res[f"sav_n_E_{src}"])[k])
    return p[:, :2] + v_N[:, :2] * (np.asarray(t_ref) - tv[k])[:, None]


def score_outages(res, ref_workdir, windows, src: str = "smooth") -> OutageScore:
    """Score the estimate ``src`` of results ``res`` against the un-blanked posm of
    ``ref_workdir`` (already at the IMU) with RTKLIB Q = 1 inside ``windows`` (W, 2) [s]."""
    dd = data_dir(ref_workdir)
    posm = sensor_files.read_sensor(dd, "posm")
    Q = D.read_matrix(dd / Q_FILE)[:, 0] if (dd / Q_FILE).exists() else np.ones(posm.tv.size)
    rows = []
    all_e = []
    for a, b in np.asarray(windows, float).reshape(-1, 2):
        m = (posm.tv >= a) & (posm.tv <= b) & (Q == 1)
        if not m.any():
            rows.append((np.nan, np.nan, 0))
            continue
        e = np.hypot(*horizontal_errors_at_fixes(res, src, posm.tv[m],
                                        np.asarray(posm.values["sav_n_E_posm_m"])[m]).T)
        all_e.append(e)
        rows.append((float(np.sqrt(np.mean(e ** 2))), float(e.max()), int(e.size)))
    e = np.concatenate(all_e) if all_e else np.zeros(0)
    return OutageScore(float(np.sqrt(np.mean(e ** 2))) if e.size else math.nan,
                       float(e.max()) if e.size else math.nan, int(e.size), np.array(rows))


def innovation_rms(res) -> dict:
    """RMS of the standardized innovations per sensor (all components): ~1 when consistent."""
    out = {}
    for s in (m.name for m in registry.measurements()):
        name = f"sav_innov_std_{s}"
        if name in res:
            x = np.asarray(res[name], float)
            out[s] = float(np.sqrt(np.mean(x ** 2))) if x.size else math.nan
    return out
