"""Read back every export format into one shape (:class:`Exported`), for plot_exported_results.

``find_exports(folder)`` looks for the files that navlab-export writes (any format, smooth and
realtime, case-insensitive names) and returns one :class:`Exported` per trajectory found.  Velocity
is turned into north-east-down everywhere (``v_EB_N = R_NB v_EB_B``; for SBET ``Rz(alpha) v_EB_L``
with alpha = -wander_angle), so that exports of different formats compare directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.io

from navlab.core.errors import DataFileError
from navlab.export.csv import read_csv
from navlab.export.geojson import read_geojson
from navlab.export.gpstime import (SECONDS_PER_WEEK, gps_seconds_to_unix_utc, parse_iso_utc,
                                   sow_to_gps_seconds, to_gps_seconds)
from navlab.export.kml import read_kml
from navlab.export.mat import MAT_FILE
from navlab.export.sbet import RAD2ARCMIN, read_sbet, read_smrmsg
from navlab.export.txt import KINDS, read_d1
from navlab.core.nvector import n_E2lat_long
from navlab.core.rotation import wrap_pi, zyx2R
from navlab.core.workdir import find_file_ci


@dataclass
class Exported:
    """One exported trajectory: ``label`` (file name), ``t`` (N,) s (UNIX UTC when
    ``time_label == 'unix'``, else GPS seconds of week), lat, long [rad], z [m down], roll, pitch,
    yaw [rad] (None when the format has no attitude), v_EB_N (N,3) [m/s] or None, ``std``:
    'position' (N,3) N/E/D m, 'attitude' (N,3) rad; ``files``: group ('position', 'attitude',
    'velocity') -> the file it came from, where that is not ``label`` (the D.1 files)."""
    label: str
    t: np.ndarray
    time_label: str
    lat: np.ndarray
    long: np.ndarray
    z: np.ndarray
    roll: np.ndarray | None = None
    pitch: np.ndarray | None = None
    yaw: np.ndarray | None = None
    v_EB_N: np.ndarray | None = None
    std: dict = field(default_factory=dict)
    files: dict = field(default_factory=dict)

    def label_for(self, group: str) -> str:
        """The legend label of this export in a figure of ``group`` (the file of that group)."""
        return self.files.get(group, self.label)


def _v_N(roll, pitch, yaw, v_B):
    return np.einsum("nij,nj->ni", zyx2R(yaw, pitch, roll), v_B)


def _on(t_to, t_from, y):
    """y given at t_from, at the times t_to (identity when the times agree)."""
    if t_from.shape == t_to.shape and np.array_equal(t_from, t_to):
        return y
    y = np.asarray(y, dtype=float)
    cols = y.reshape(len(t_from), -1)
    out = np.column_stack([np.interp(t_to, t_from, c) for c in cols.T])
    return out.reshape((len(t_to),) + y.shape[1:])


def read_d1_export(folder, kind) -> Exported | None:
    """The D.1 text files of ``kind`` (position required)."""
    tabs = read_d1(folder, kind)
    if "position" not in tabs:
        return None
    p = tabs["position"]
    ex = Exported(f"position_{kind}.txt", p[:, 0], "unix", p[:, 1], p[:, 2], p[:, 3])
    ex.files = {g: f"{g}_{kind}.txt" for g in tabs}
    if "attitude" in tabs:
        a = tabs["attitude"]
        ex.roll, ex.pitch = _on(ex.t, a[:, 0], a[:, 1]), _on(ex.t, a[:, 0], a[:, 2])
        ex.yaw = wrap_pi(_on(ex.t, a[:, 0], np.unwrap(a[:, 3])))
        if "velocity" in tabs:
            v = tabs["velocity"]
            ex.v_EB_N = _v_N(ex.roll, ex.pitch, ex.yaw, _on(ex.t, v[:, 0], v[:, 1:4]))
    return ex


def read_sbet_export(folder, kind) -> Exported | None:
    """``sbet_<kind>.out`` (+ ``smrmsg_<kind>.out``); times in GPS seconds of week."""
    path = find_file_ci(folder, f"sbet_{kind}.out")
    if path is None:
        return None
    r = read_sbet(path)
    alpha = -r["wander_angle"]
    v_L = np.column_stack([r["x_velocity"], r["y_velocity"], r["z_velocity"]])
    c, s = np.cos(alpha), np.sin(alpha)
    v_N = np.column_stack([c * v_L[:, 0] - s * v_L[:, 1], s * v_L[:, 0] + c * v_L[:, 1], v_L[:, 2]])
    ex = Exported(path.name, r["gps_time"].copy(), "gps_sow", r["latitude"], r["longitude"],
                  -r["altitude"], r["roll"], r["pitch"],
                  wrap_pi(r["platform_heading"] - r["wander_angle"]), v_N)
    rms_path = find_file_ci(folder, f"smrmsg_{kind}.out")
    if rms_path is not None:
        m = read_smrmsg(rms_path)
        if len(m) == len(r):
            ex.std["position"] = np.column_stack([m["north_position_rms"], m["east_position_rms"],
                                                  m["down_position_rms"]])
            ex.std["attitude"] = np.column_stack([m["roll_rms"], m["pitch_rms"],
                                                  m["heading_rms"]]) / RAD2ARCMIN
    return ex


def _from_table(label, d, t) -> Exported:
    r = np.radians
    ex = Exported(label, t, "unix", r(d["lat_deg"]), r(d["long_deg"]),
                  d["depth_m"] if "depth_m" in d else -d["height_m"])
    if "roll_deg" in d:
        ex.roll, ex.pitch, ex.yaw = r(d["roll_deg"]), r(d["pitch_deg"]), wrap_pi(r(d["heading_deg"]))
        if "v_EB_B_x_mps" in d:
            v_B = np.column_stack([d[f"v_EB_B_{a}_mps"] for a in "xyz"])
            ex.v_EB_N = _v_N(ex.roll, ex.pitch, ex.yaw, v_B)
    if "std_north_m" in d:
        ex.std["position"] = np.column_stack([d["std_north_m"], d["std_east_m"], d["std_down_m"]])
        ex.std["attitude"] = r(np.column_stack([d["std_roll_deg"], d["std_pitch_deg"],
                                                d["std_heading_deg"]]))
    return ex


def read_csv_export(folder, kind) -> Exported | None:
    path = find_file_ci(folder, f"navigation_{kind}.csv")
    if path is None:
        return None
    d = read_csv(path)
    return _from_table(path.name, d, d["t_unix"])


def read_geojson_export(folder, kind) -> Exported | None:
    path = find_file_ci(folder, f"track_{kind}.geojson")
    if path is None:
        return None
    d = read_geojson(path)
    return _from_table(path.name, d, d["t_unix"] if "t_unix" in d else parse_iso_utc(d["time_utc"]))


def read_kml_export(folder, kind) -> Exported | None:
    path = find_file_ci(folder, f"track_{kind}.kml")
    if path is None:
        return None
    d = read_kml(path)
    return Exported(path.name, d["t_unix"], "unix", np.radians(d["lat_deg"]),
                    np.radians(d["lon_deg"]), -d["height_m"])


def read_mat_exports(folder) -> list[Exported]:
    """The smooth and KF_u (or naveq_c) trajectories in ``matlab.mat``."""
    path = find_file_ci(folder, MAT_FILE)
    if path is None:
        return []
    m = scipy.io.loadmat(path)
    t0 = float(np.ravel(m.get("start_time", [[0.0]]))[0])
    out = []
    for src, tv in (("smooth", "KF_tv"), ("KF_u", "KF_tv"), ("naveq_c", "naveq_tv")):
        if f"sav_n_E_{src}" not in m or tv not in m:
            continue
        if src == "naveq_c" and out:
            continue
        g = lambda n: np.asarray(m[f"sav_{n}_{src}"], dtype=float)  # noqa: E731
        lat, long = n_E2lat_long(g("n_E").T)
        roll, pitch, yaw = g("roll").ravel(), g("pitch").ravel(), g("yaw").ravel()
        ex = Exported(f"{path.name} {src}", t0 + np.ravel(m[tv]).astype(float), "unix", lat, long,
                      g("z").ravel(), roll, pitch, yaw, _v_N(roll, pitch, yaw, g("v_EB_B").T))
        if all(f"sav_std_{k}_{src}" in m for k in ("north", "east", "z", "roll", "pitch", "yaw")):
            ex.std["position"] = np.column_stack([g(f"std_{k}").ravel() for k in ("north", "east",
                                                                                  "z")])
            ex.std["attitude"] = np.column_stack([g(f"std_{k}").ravel() for k in ("roll", "pitch",
                                                                                  "yaw")])
        out.append(ex)
    return out


READERS = (read_d1_export, read_sbet_export, read_csv_export, read_geojson_export, read_kml_export)


def align_gps_week(exports: list[Exported]) -> None:
    """Put SBET times (GPS seconds of week) on UNIX time, using the GPS week of a UNIX-timed export
    in the same list (the week that brings the first epochs closest); unchanged when there is none."""
    ref = next((e for e in exports if e.time_label == "unix" and e.t.size), None)
    if ref is None:
        return
    g_ref = float(to_gps_seconds(ref.t[0]))
    for e in exports:
        if e.time_label != "gps_sow" or not e.t.size:
            continue
        w0 = np.floor(g_ref / SECONDS_PER_WEEK)
        weeks = np.array([w0 - 1, w0, w0 + 1])
        best = weeks[np.argmin(np.abs(sow_to_gps_seconds(e.t[0], weeks) - g_ref))]
        g = sow_to_gps_seconds(e.t, best)
        wrap = np.concatenate([[0.0], np.cumsum(np.diff(e.t) < -SECONDS_PER_WEEK / 2)])
        e.t = gps_seconds_to_unix_utc(g + wrap * SECONDS_PER_WEEK)
        e.time_label = "unix"


def find_exports(folder: str | Path) -> list[Exported]:
    """Every exported trajectory in ``folder`` (module docstring); SBET times aligned to UNIX time
    when another export gives the GPS week.  DataFileError names a file that cannot be read."""
    folder = Path(folder)
    out: list[Exported] = []
    for kind in KINDS:
        for reader in READERS:
            try:
                ex = reader(folder, kind)
            except (ValueError, KeyError, IndexError) as exc:
                raise DataFileError(f"cannot read the {kind} export: {exc}", file=folder) from None
            if ex is not None and ex.t.size:
                out.append(ex)
    out += read_mat_exports(folder)
    align_gps_week(out)
    return out
