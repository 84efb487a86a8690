"""navlab-init: initial values from the sensor measurements (guide C.2 step 1a, C.2.2).

At the estimation start time (or a given t) the measurements are interpolated linearly (n-vector
of posm, then normalised; depth; compass yaw unwrapped; DVL v_EB_B); outside a sensor's time
span its nearest measurement is used and the line says so.  Roll and pitch come from the mean
specific force over 1.5 s of IMU data from t when the vehicle is near-stationary
(``|mean f| - gamma`` below 0.05 m/s^2 and the std of the 0.1-s means of the force below
0.05 m/s^2, so that engine vibration does not count as motion): then
``roll = atan2(-f_y, -f_z)``, ``pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))``; otherwise the
estimator.ini values stay.  Printed in estimator.ini syntax; ``write=True`` changes only the
value texts of those keys in estimator.ini (comments and layout survive), keeping a ``.bak``.
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np

from navlab.core import datafiles
from navlab.core.config import EstimatorConfig, load_config
from navlab.core.errors import DataFileError
from navlab.core.ini import decode_ini_bytes
from navlab.estimator import naveq
from navlab.core.kernels import normal_gravity_jit
from navlab.core.workdir import data_dir, find_file_ci

STATIONARY_WINDOW_S = 1.5
STATIONARY_TOL = 0.05      # m/s^2
STILL_BLOCK_S = 0.1        # s: block length of the means in the stillness test


def _interp(tv, vals, t):
    """Linear interpolation of (N, k) vals at t, clipped at the ends; also 'inside' flag."""
    vals = np.asarray(vals, dtype=float).reshape(tv.size, -1)
    out = np.array([np.interp(t, tv, vals[:, j]) for j in range(vals.shape[1])])
    return out, bool(tv[0] <= t <= tv[-1])


def _fmt(key, value, unit, note):
    return f"{key} = {value:.10g}   % {unit}, {note}"


def sensor_values_for_init(workdir, t=None) -> tuple[dict, dict, float]:
    """(values {key: value in ini units}, notes {key: text}, t) at time t (module docstring)."""
    workdir = Path(workdir)
    cfg = load_config(EstimatorConfig, workdir)
    d = data_dir(workdir)
    imu = datafiles.read_sensor(d, "IMU")
    if t is None:
        if imu is None:
            raise DataFileError("IMU measurements must be present to define the start time; "
                                "give t explicitly", file=d / "IMU_tv.txt")
        t = (naveq.first_interval_start(imu.tv) if cfg.use_entire_IMU_interval
             else float(cfg.est_starttime_desired))
    t = float(t)
    vals, notes = {}, {}

    def note(inside, sensor):
        return f"{sensor} interpolated at t = {t:.6g} s" if inside else \
            f"{sensor}: t = {t:.6g} s outside its data, nearest measurement used"

    posm = datafiles.read_sensor(d, "posm")
    if posm is not None:
        n, inside = _interp(posm.tv, posm.values["sav_n_E_posm_m"], t)
        n = n / np.linalg.norm(n)
        lat = math.atan2(n[0], math.hypot(n[1], n[2]))
        lon = math.atan2(n[1], -n[2])
        vals["Latitude_deg"], vals["Longitude_deg"] = math.degrees(lat), math.degrees(lon)
        notes["Latitude_deg"] = notes["Longitude_deg"] = note(inside, "posm")
    dep = datafiles.read_sensor(d, "depthm")
    if dep is not None:
        z, inside = _interp(dep.tv, dep.values["sav_z_depthm_m"], t)
        vals["z"] = float(z[0])
        notes["z"] = note(inside, "depthm")
    cm = datafiles.read_sensor(d, "cmps")
    if cm is not None:
        yaw = np.unwrap(np.asarray(cm.values["sav_yaw_north_cmps_m"], dtype=float).reshape(-1))
        y, inside = _interp(cm.tv, yaw, t)
        vals["yaw_deg"] = math.degrees(math.remainder(float(y[0]), 2 * math.pi))
        notes["yaw_deg"] = note(inside, "cmps")
    dvl = datafiles.read_sensor(d, "DVL")
    if dvl is not None:
        v, inside = _interp(dvl.tv, dvl.values["sav_v_EB_B_DVL_m"], t)
        for a, val in zip("xyz", v):
            vals[f"v_EB_B_{a}"] = float(val)
            notes[f"v_EB_B_{a}"] = note(inside, "DVL")
    if imu is not None:
        sel = (imu.tv > t) & (imu.tv <= t + STATIONARY_WINDOW_S)
        if sel.sum() >= 2:
            tv = imu.tv
            dt = np.diff(tv, prepend=2 * tv[0] - tv[1])
            f = np.asarray(imu.values["sav_delta_v_acc_m"])[sel] / dt[sel, None]
            fm = f.mean(axis=0)
            lat_r = math.radians(vals.get("Latitude_deg", cfg.Latitude_deg))
            g = normal_gravity_jit(math.sin(lat_r) ** 2, vals.get("z", cfg.z))
            # stillness from the std of 0.1-s means: vibration (an idling car engine, tens of
            # Hz, 0.1-0.3 m/s^2 rms at 100 Hz) averages out there, motion does not
            nb = max(1, int(round(STILL_BLOCK_S / float(np.median(dt[sel])))))
            m = (len(f) // nb) * nb
            fb = f[:m].reshape(-1, nb, 3).mean(axis=1) if m >= 2 * nb else f
            still = (abs(np.linalg.norm(fm) - g) < STATIONARY_TOL
                     and fb.std(axis=0).max() < STATIONARY_TOL)
            if still:
                vals["roll_deg"] = math.degrees(math.atan2(-fm[1], -fm[2]))
                vals["pitch_deg"] = math.degrees(math.atan2(fm[0], math.hypot(fm[1], fm[2])))
                notes["roll_deg"] = notes["pitch_deg"] = (
                    f"from the mean specific force over {STATIONARY_WINDOW_S:g} s of IMU data "
                    "(near-stationary)")
    return vals, notes, t


UNITS = {"Latitude_deg": "deg", "Longitude_deg": "deg", "z": "m", "roll_deg": "deg",
         "pitch_deg": "deg", "yaw_deg": "deg", "v_EB_B_x": "m/s", "v_EB_B_y": "m/s",
         "v_EB_B_z": "m/s"}


def get_sensor_values_for_init(workdir, t=None, write=False) -> str:
    """Initial values at t (default: the estimation start time) in estimator.ini syntax.

    write: put them into estimator.ini (value texts only, a copy in estimator.ini.bak)."""
    vals, notes, t = sensor_values_for_init(workdir, t)
    lines = [f"% initial values at t = {t:.9g} s (navlab-init)"]
    for key in UNITS:
        if key in vals:
            lines.append(_fmt(key, vals[key], UNITS[key], notes[key]))
        else:
            lines.append(f"% {key}: no sensor value, keep the estimator.ini value")
    text = "\n".join(lines)
    if write and vals:
        path = find_file_ci(workdir, EstimatorConfig.FILENAME)
        shutil.copy2(path, path.with_name(path.name + ".bak"))
        raw = path.read_bytes()
        enc = decode_ini_bytes(raw, path)[1]
        utf16 = enc.startswith("utf-16")          # written back in its own encoding, with a BOM
        src = raw.decode(enc) if utf16 else raw.decode("utf-8", errors="surrogateescape")
        for key, v in vals.items():
            src, n = re.subn(rf"(?m)^(\s*{re.escape(key)}\s*=\s*)([^%#;\s]+)",
                             lambda m: m.group(1) + f"{v:.10g}", src, count=1)
            if n == 0:
                src += f"\n{key} = {v:.10g}   % {UNITS[key]} (navlab-init)\n"
        out = ("\ufeff" + src.lstrip("\ufeff")).encode(enc) if utf16 else \
            src.encode("utf-8", errors="surrogateescape")
        datafiles.write_text_atomic(path, out)
    return text
