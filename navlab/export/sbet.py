"""Applanix SBET trajectory (``sbet_<kind>.out``) and its accuracy file (``smrmsg_<kind>.out``).

SBET: no header, one record per epoch of 17 little-endian float64 (:data:`SBET_DTYPE`; PFM ABE
``FilePOSOutput.h``, PDAL ``readers.sbet``).  navlab writes (docs/export.md has the derivations):

* ``gps_time``: GPS seconds of week (``navlab.export.gpstime``).
* ``latitude``, ``longitude`` [rad]; ``altitude`` [m] = -z, height above the WGS-84 ellipsoid.
* ``x/y/z_velocity`` [m/s]: v_EB along the wander frame L = navlab's L (x, y level, z DOWN):
  ``v_EB_L = R_LB v_EB_B``.
* ``roll``, ``pitch`` [rad] as navlab's (zyx Euler angles of R_NB).
* ``wander_angle`` = -alpha (alpha: navlab's angle from north to L's x axis about down) and
  ``platform_heading`` = yaw_north - alpha = yaw relative L, both wrapped to (-pi, pi], so that the
  header's ``true_heading = platform_heading - wander_angle`` is yaw relative north (mod 2 pi).
* ``x/y/z_body_accel`` [m/s^2]: acceleration of B relative to E in B, ``R_BE d(v_EB_E)/dt``
  (gravity-free, zero at rest); ``x/y/z_body_ang_rate`` [rad/s]: ``omg_IB_B`` (what a bias-free gyro
  reads).  Both from the exported trajectory by second-order finite differences over its epochs.

smrmsg: 10 little-endian float64 per record (:data:`SMRMSG_DTYPE`; PFM ABE ``FileRMSOutput.h``,
PDAL ``readers.smrmsg``): gps_time (s of week), north/east/down position RMS [m], north/east/down
velocity RMS [m/s], roll/pitch/heading RMS [arc minutes], from the estimator's std devs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navlab.core.datafiles import write_many
from navlab.core.earth import omg_IE_E
from navlab.core.errors import DataFileError, warn
from navlab.export.gpstime import check_gps_epoch, check_leap_table, gps_week_and_seconds
from navlab.export.solution import Solution
from navlab.core.nvector import lat_long2n_E, n_E2R_EN
from navlab.core.rotation import R2rotvec, wrap_pi, zyx2R

SBET_FIELDS = ("gps_time", "latitude", "longitude", "altitude", "x_velocity", "y_velocity",
               "z_velocity", "roll", "pitch", "platform_heading", "wander_angle", "x_body_accel",
               "y_body_accel", "z_body_accel", "x_body_ang_rate", "y_body_ang_rate",
               "z_body_ang_rate")
SBET_DTYPE = np.dtype([(f, "<f8") for f in SBET_FIELDS])
SMRMSG_FIELDS = ("gps_time", "north_position_rms", "east_position_rms", "down_position_rms",
                 "north_velocity_rms", "east_velocity_rms", "down_velocity_rms", "roll_rms",
                 "pitch_rms", "heading_rms")
SMRMSG_DTYPE = np.dtype([(f, "<f8") for f in SMRMSG_FIELDS])
RAD2ARCMIN = 60.0 * 180.0 / np.pi


def _derivative(t: np.ndarray, x: np.ndarray, interval_rate: np.ndarray | None = None) -> np.ndarray:
    """d x / d t at the epochs t (N,) of x (N, k): slopes of the neighbouring intervals weighted
    ``(h_r s_l + h_l s_r) / (h_l + h_r)`` (second order on uneven spacing), one-sided at the ends.
    ``interval_rate`` (N-1, k) replaces the interval slopes (x unused then)."""
    n = t.size
    if n < 2:
        return np.zeros((n, (x if interval_rate is None else interval_rate).shape[-1]))
    h = np.diff(t)
    if interval_rate is None:
        s = np.diff(x, axis=0) / np.where(h > 0, h, np.inf)[:, None]
    else:
        s = interval_rate
    out = np.empty((n, s.shape[1]))
    out[0], out[-1] = s[0], s[-1]
    hl, hr = h[:-1, None], h[1:, None]
    out[1:-1] = (hr * s[:-1] + hl * s[1:]) / np.where(hl + hr > 0, hl + hr, np.inf)
    return out


def body_rates_and_accelerations(sol: Solution) -> tuple[np.ndarray, np.ndarray]:
    """(a_EB_B, omg_IB_B), (N, 3) each [m/s^2, rad/s], from the trajectory of ``sol``.

    ``R_EB = R_EN(lat, long) zyx2R(yaw, pitch, roll)``; ``omg_EB_B`` from the rotation vector of
    ``R_EB_k^T R_EB_k+1`` per interval, ``omg_IB_B = R_BE omg_IE_E + omg_EB_B``;
    ``a_EB_B = R_BE d(R_EB v_EB_B)/dt``; derivatives as in :func:`_derivative`.
    """
    R_EB = n_E2R_EN(lat_long2n_E(sol.lat, sol.long)) @ zyx2R(sol.yaw, sol.pitch, sol.roll)
    t = np.asarray(sol.t, dtype=float)
    R_BE = np.swapaxes(R_EB, -1, -2)
    if t.size >= 2:
        h = np.diff(t)
        phi = R2rotvec(R_BE[:-1] @ R_EB[1:])
        rate = phi / np.where(h > 0, h, np.inf)[:, None]
        omg_EB_B = _derivative(t, None, rate)
    else:
        omg_EB_B = np.zeros((t.size, 3))
    omg_IB_B = np.einsum("nij,j->ni", R_BE, omg_IE_E) + omg_EB_B
    v_E = np.einsum("nij,nj->ni", R_EB, sol.v_EB_B)
    a_EB_B = np.einsum("nij,nj->ni", R_BE, _derivative(t, v_E))
    return a_EB_B, omg_IB_B


def sow(sol: Solution) -> np.ndarray:
    """GPS seconds of week of the epochs of ``sol`` (warns when the run spans a week boundary)."""
    check_leap_table(sol.t_unix)
    week, s = gps_week_and_seconds(sol.gps_seconds)
    if week.size and week[-1] != week[0]:
        warn(f"the export spans GPS weeks {week[0]} to {week[-1]}: SBET seconds of week restart at "
             "0 at the week boundary", key="gps_time")
    return s


def sbet_records(sol: Solution) -> np.ndarray:
    """The SBET records (N,) of :data:`SBET_DTYPE` for ``sol`` (module docstring for each field)."""
    alpha = np.asarray(sol.wander_azimuth, dtype=float)
    yaw_L = sol.yaw - alpha
    R_LB = zyx2R(yaw_L, sol.pitch, sol.roll)
    v_L = np.einsum("nij,nj->ni", R_LB, sol.v_EB_B)
    a_B, w_B = body_rates_and_accelerations(sol)
    rec = np.empty(len(sol), dtype=SBET_DTYPE)
    rec["gps_time"] = sow(sol)
    rec["latitude"], rec["longitude"], rec["altitude"] = sol.lat, sol.long, -np.asarray(sol.z)
    rec["x_velocity"], rec["y_velocity"], rec["z_velocity"] = v_L.T
    rec["roll"], rec["pitch"] = sol.roll, sol.pitch
    rec["platform_heading"] = wrap_pi(yaw_L)
    rec["wander_angle"] = wrap_pi(-alpha)
    rec["x_body_accel"], rec["y_body_accel"], rec["z_body_accel"] = a_B.T
    rec["x_body_ang_rate"], rec["y_body_ang_rate"], rec["z_body_ang_rate"] = w_B.T
    return rec


def smrmsg_records(sol: Solution) -> np.ndarray | None:
    """The smrmsg records (N,) of :data:`SMRMSG_DTYPE`, or None when ``sol`` lacks the position,
    velocity (north-east-down) or attitude std devs."""
    need = ("position", "velocity_N", "attitude")
    if any(g not in sol.std for g in need):
        return None
    rec = np.empty(len(sol), dtype=SMRMSG_DTYPE)
    rec["gps_time"] = sow(sol)
    for i, ax in enumerate(("north", "east", "down")):
        rec[f"{ax}_position_rms"] = sol.std["position"][:, i]
        rec[f"{ax}_velocity_rms"] = sol.std["velocity_N"][:, i]
    for i, ax in enumerate(("roll", "pitch", "heading")):
        rec[f"{ax}_rms"] = sol.std["attitude"][:, i] * RAD2ARCMIN
    return rec


def write_sbet(workdir: str | Path, sol: Solution, kind: str) -> list[Path]:
    """Write ``sbet_<kind>.out`` and (when the std devs exist) ``smrmsg_<kind>.out`` into
    ``workdir`` atomically; returns the paths written."""
    wd = Path(workdir)
    check_gps_epoch(sol.t_unix)
    items = [(wd / f"sbet_{kind}.out", sbet_records(sol).tobytes())]
    rms = smrmsg_records(sol)
    if rms is None:
        warn(f"no standard deviations for {sol.source} in the results: smrmsg_{kind}.out not "
             "written", key="smrmsg")
    else:
        items.append((wd / f"smrmsg_{kind}.out", rms.tobytes()))
    return write_many(items)


def read_records(path: str | Path, dtype: np.dtype) -> np.ndarray:
    """Records of ``dtype`` from a headerless binary file (DataFileError if the size is not a
    whole number of records)."""
    path = Path(path)
    data = path.read_bytes()
    if len(data) % dtype.itemsize:
        raise DataFileError(f"size {len(data)} bytes is not a multiple of the {dtype.itemsize}-byte "
                            "record", file=path)
    return np.frombuffer(data, dtype=dtype)


def read_sbet(path: str | Path) -> np.ndarray:
    """SBET records (:data:`SBET_DTYPE`) of ``path``."""
    return read_records(path, SBET_DTYPE)


def read_smrmsg(path: str | Path) -> np.ndarray:
    """smrmsg records (:data:`SMRMSG_DTYPE`) of ``path``."""
    return read_records(path, SMRMSG_DTYPE)
