"""navlab-init: initial values from the sensor measurements (guide C.2 step 1a, C.2.2).

At the estimation start time (or a given t) the measurements are interpolated linearly (n-vector
of posm, then normalised; depth; compass yaw unwrapped; DVL v_EB_B; the GNSS velocity velm in
north-east-down, rotated into B with the initial attitude found below); outside a sensor's time
span its nearest measurement is used and the line says so.  Roll and pitch come from the mean
specific force over 1.5 s of IMU data from t when the vehicle is near-stationary (on a swaying
base, or when the Hausman test below finds sway, from the inertial-frame alignment)
(``|mean f| - gamma`` below 0.05 m/s^2 and the std of the 0.1-s means of the force below
0.05 m/s^2, so that engine vibration does not count as motion): then
``roll = atan2(-f_y, -f_z)``, ``pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))``; otherwise the
estimator.ini values stay.

Heading, when there is no compass, from the IMU (docs/alignment.md): when the IMU is
still at t and a static interval is found (the ZUPT_intervals.txt interval holding t, or the
static start detected from the IMU), both the body-frame gyrocompass
(navlab.estimator.gyrocompass) and the inertial-frame coarse alignment
(navlab.estimator.coarse_align) run over it and the Hausman test chooses (the body-frame
average when rest is confirmed, it is the more precise); when it is not still (a moored vessel,
a parked car with its engine running) the inertial-frame alignment runs over the interval from t
(up to 600 s, ``align_window_s``), cut where the vehicle turns or moves, and gives roll, pitch
and heading at t, unless the aiding sensors show more than 1 m/s at t (a straight motion
the specific force cannot show).  The claimed heading std (sensor models and the residual
motion seen) and the method are printed; above ``max_gyrocompass_std_deg`` (10 deg) the gyros are declared not good
enough, and a turning or moving vehicle or a short interval is refused with the reason.
``align_method = "body"``: the body-frame gyrocompass only, at rest only.  Otherwise (refused)
the yaw navlab-preproc suggested from the GNSS course (``data/initial_yaw.txt``) is used when it
refers to t.  Printed in estimator.ini syntax; ``write=True`` changes only the value texts of
those keys in estimator.ini (comments and layout survive), keeping a ``.bak``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from navlab.core import datafiles
from navlab.core.errors import DataFileError, NavlabError, num
from navlab.estimator import coarse_align as CA
from navlab.estimator import gyrocompass as GC
from navlab.estimator import naveq
from navlab.core.kernels import normal_gravity_jit
from navlab.core.workdir import data_dir, find_file_ci
from navlab.sensors import configs, files as sensor_files, registry

STATIONARY_WINDOW_S = 1.5
STATIONARY_TOL = 0.05      # m/s^2
STILL_BLOCK_S = 0.1        # s: block length of the means in the stillness test
YAW_FILE = datafiles.INITIAL_YAW_FILE
ALIGN_METHODS = ("inertial", "body")
VEL_KEYS = ("v_EB_B_x", "v_EB_B_y", "v_EB_B_z")


def _fmt(key, value, unit, note):
    return f"{key} = {value:.10g}   % {unit}, {note}"


def sensor_values_for_init(workdir, t=None,
                           max_gyrocompass_std_deg: float = GC.MAX_STD_DEG,
                           align_method: str = "inertial", align_window_s: float | None = None
                           ) -> tuple[dict, dict, float]:
    """(values {key: value in ini units}, notes {key: text}, t) at time t (module docstring);
    ``notes["_comments"]``: extra lines (alignment figures and verdict).  align_method:
    "inertial" (:mod:`navlab.estimator.coarse_align`, default) or "body" (today's body-frame
    averaging, static intervals only); align_window_s: longest alignment interval [s] (None: a
    static interval to its end, a swaying one :data:`coarse_align.ALIGN_WINDOW_S`)."""
    if align_method not in ALIGN_METHODS:
        raise NavlabError(f"unknown alignment method {align_method!r}: "
                          f"{' or '.join(ALIGN_METHODS)}")
    if align_window_s is not None and not align_window_s > 0:
        raise NavlabError(f"the alignment window must be positive, not {num(align_window_s)} s")
    workdir = Path(workdir)
    cfg = configs.load_estimator_config(workdir)
    d = data_dir(workdir)
    imu = sensor_files.read_sensor(d, registry.imu().name)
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

    later = []                  # sensors whose value needs the initial attitude (velm)
    for sensor in registry.aiding_sensors():
        sd = sensor_files.read_sensor(d, sensor.name)
        if sd is None:
            continue
        if sensor.init_needs_attitude:
            later.append((sensor, sd))
            continue
        got, inside = sensor.init_values(sd.tv, sd.values[sensor.value_stem], t)
        for key, value in got.items():
            vals[key] = value
            notes[key] = note(inside, sensor.name)
    if imu is not None:
        sel = (imu.tv > t) & (imu.tv <= t + STATIONARY_WINDOW_S)
        if sel.sum() >= 2:
            tv = imu.tv
            dt = np.diff(tv, prepend=2 * tv[0] - tv[1])
            f = np.asarray(imu.values[registry.imu().acc_stem])[sel] / dt[sel, None]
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
            else:
                _comment(notes, _why_not_level(fm, g, float(fb.std(axis=0).max())))
            _imu_heading(workdir, cfg, imu, t, vals, notes, still, max_gyrocompass_std_deg,
                         align_method, align_window_s, _aided_speed(vals, later, t))
    if "yaw_deg" not in vals:
        _course_yaw(d, imu, t, vals, notes)
    att = [math.radians(vals.get(k, getattr(cfg, k))) for k in ("roll_deg", "pitch_deg",
                                                                  "yaw_deg")]
    for sensor, sd in later:
        got, inside = sensor.init_values_with_attitude(sd.tv, sd.values[sensor.value_stem], t,
                                                       *att)
        for key, value in got.items():
            vals[key] = value
            notes[key] = note(inside, sensor.name) + " (rotated with the initial attitude)"
    return vals, notes, t


def _aided_speed(vals, later, t) -> float:
    """Speed [m/s] at t from the aiding sensors' initial velocity values (DVL's v_EB_B; the
    norm of those needing the attitude, e.g. velm, with any attitude); 0 when none."""
    v = [vals.get(k, 0.0) for k in VEL_KEYS]
    speed = math.sqrt(sum(x * x for x in v))
    for sensor, sd in later:
        got, _ = sensor.init_values_with_attitude(sd.tv, sd.values[sensor.value_stem], t,
                                                  0.0, 0.0, 0.0)
        w = [got.get(k, 0.0) for k in VEL_KEYS]
        speed = max(speed, math.sqrt(sum(x * x for x in w)))
    return speed


def _imu_heading(workdir, cfg, imu, t, vals, notes, still, max_std_deg, method,
                 window_s, speed=0.0) -> None:
    """Heading (and, on a swaying base, roll and pitch) from the IMU at t: the inertial-frame
    coarse alignment (or the body-frame gyrocompass, ``method = "body"``, at rest only) over the
    static interval from t, else over the moored / parked interval from t; a compass yaw is not
    replaced.  Comment lines go to notes["_comments"]."""
    zpath = find_file_ci(workdir, datafiles.ZUPT_FILE)
    zupt = datafiles.read_intervals(zpath) if zpath is not None else None
    dth = np.asarray(imu.values[registry.imu().gyro_stem])
    dvv = np.asarray(imu.values[registry.imu().acc_stem])
    iv = GC.static_interval(imu.tv, dth, dvv, t, zupt) if still else None
    lat = math.radians(vals.get("Latitude_deg", cfg.Latitude_deg))
    z = vals.get("z", cfg.z)
    if method == "body":
        if iv is None:
            _comment(notes, f"no gyrocompass: the IMU is not at rest for {GC.MIN_STATIC_S:g} s "
                     "from t")
            return
        r = GC.gyrocompass(cfg, imu.tv, dth, dvv, iv[0], _end(iv[1], t, window_s), lat, iv[2],
                           z=z, max_std_deg=max_std_deg)
    elif speed > CA.MAX_AIDED_SPEED and iv is None:
        _comment(notes, f"no alignment from the IMU: the aiding sensors show the vehicle moving "
                 f"at t ({num(speed)} m/s > {CA.MAX_AIDED_SPEED:g} m/s): not a moored or "
                 "parked vehicle")
        return
    elif speed > CA.MAX_AIDED_SPEED:
        r = GC.gyrocompass(cfg, imu.tv, dth, dvv, iv[0], _end(iv[1], t, window_s), lat, iv[2],
                           z=z, max_std_deg=max_std_deg)
        _comment(notes, f"the aiding sensors show {num(speed)} m/s at t: a straight motion the "
                 "specific force cannot show; the body-frame gyrocompass only")
    else:
        min_s = GC.MIN_STATIC_S if iv is not None else CA.MIN_ALIGN_S
        static = iv is not None
        if not static:
            iv = _moored_interval(imu.tv, t, zupt)
        t1 = _end(iv[1], t, window_s, None if static else CA.ALIGN_WINDOW_S)
        r = CA.inertial_align(cfg, imu.tv, dth, dvv, iv[0], t1, lat, iv[2], z=z,
                              max_std_deg=max_std_deg, min_s=min_s)
        if static:
            rb = GC.gyrocompass(cfg, imu.tv, dth, dvv, iv[0], t1, lat, iv[2], z=z,
                                max_std_deg=max_std_deg)
            for line in rb.lines()[:1]:
                _comment(notes, line)
            r, why = CA.hausman_choice(rb, r)
            _comment(notes, why)
    for line in r.lines():
        _comment(notes, line)
    if not r.accepted:
        return
    what = (f"{r.method} over {r.t1 - r.t0:.4g} s")
    if r.method == CA.METHOD:
        vals["roll_deg"], vals["pitch_deg"] = math.degrees(r.roll), math.degrees(r.pitch)
        notes["roll_deg"] = notes["pitch_deg"] = f"{what}, at t"
    if "yaw_deg" not in vals:
        vals["yaw_deg"] = math.degrees(r.yaw)
        notes["yaw_deg"] = f"{what}, expected std {math.degrees(r.std):.3g} deg"


def _end(t1, t, window_s, default=None) -> float:
    w = window_s if window_s is not None else default
    return t1 if w is None else min(t1, t + w)


def _moored_interval(tv, t, zupt) -> tuple[float, float, str]:
    """The interval of a swaying base from t: the ZUPT interval holding t, else t to the end of
    the IMU data (cut by the alignment where the vehicle turns or moves)."""
    if zupt is not None:
        for a, b in np.asarray(zupt, float).reshape(-1, 2):
            if a - 1.0 <= t < b:
                return max(a, t), b, "ZUPT_intervals.txt"
    return t, float(tv[-1]), "moored / parked interval from t, IMU not still"


def _course_yaw(d, imu, t, vals, notes) -> None:
    """The yaw navlab-preproc suggested from the GNSS course (data/initial_yaw.txt: ``t yaw
    std``), when it holds the yaw at t (within one IMU step) and is not older than the IMU
    files."""
    path = find_file_ci(d, YAW_FILE)
    if path is None or imu is None:
        return
    row = datafiles.read_matrix(path).reshape(-1)
    if row.size < 2:
        return
    step = float(np.median(np.diff(imu.tv))) if imu.tv.size > 1 else 0.0
    tv_file = find_file_ci(d, registry.imu().tv_file)
    if tv_file is not None and path.stat().st_mtime < tv_file.stat().st_mtime - 2.0:
        _comment(notes, f"data/{YAW_FILE} is older than the IMU data: not used")
        return
    if abs(row[0] - t) > max(step, 1e-9):
        _comment(notes, f"data/{YAW_FILE} holds the yaw at t = {row[0]:.6g} s, not at "
                 f"t = {t:.6g} s: not used")
        return
    vals["yaw_deg"] = math.degrees(math.remainder(float(row[1]), 2 * math.pi))
    std = f", std {math.degrees(row[2]):.2g} deg" if row.size > 2 else ""
    notes["yaw_deg"] = f"GNSS course at the start (navlab-preproc, data/{YAW_FILE}{std})"


def _why_not_level(f_B, g: float, block_std: float) -> str:
    """The comment line saying why roll and pitch were not levelled from the mean specific
    force ``f_B`` (3,) [m/s^2] at normal gravity ``g`` [m/s^2]; with a magnitude error, the
    constant accelerometer error along the axis that carries gravity, in preproc.ini's mg."""
    head = (f"roll_deg, pitch_deg not levelled from the {STATIONARY_WINDOW_S:g} s of IMU data "
            "at t: ")
    excess = float(np.linalg.norm(f_B)) - g
    if abs(excess) < STATIONARY_TOL:
        return head + (f"the 0.1-s means of the specific force vary by {block_std:.3g} m/s^2 "
                       f"(> {STATIONARY_TOL:g}): the vehicle moves; start at rest or give "
                       "roll_deg and pitch_deg")
    k = int(np.argmax(np.abs(f_B)))
    mg = excess * math.copysign(1.0, float(f_B[k])) / 9.80665 * 1000.0
    return head + (f"|mean f| = {np.linalg.norm(f_B):.4f} m/s^2 but normal gravity is {g:.4f} "
                   f"m/s^2 here (differ by more than {STATIONARY_TOL:g}): if the accelerometers "
                   f"have a constant error, it is about {mg:+.1f} mg along B {'xyz'[k]}: put "
                   f"preproc.ini Df_acc_constant_mg_{'xyz'[k]} = {mg:.1f} and import "
                   "again (or check latitude and height)")


def _comment(notes, line: str) -> None:
    notes["_comments"] = (notes.get("_comments", "") + "\n" + line).lstrip("\n")


UNITS = {"Latitude_deg": "deg", "Longitude_deg": "deg", "z": "m", "roll_deg": "deg",
         "pitch_deg": "deg", "yaw_deg": "deg", "v_EB_B_x": "m/s", "v_EB_B_y": "m/s",
         "v_EB_B_z": "m/s"}


def get_sensor_values_for_init(workdir, t=None, write=False,
                               max_gyrocompass_std_deg: float = GC.MAX_STD_DEG,
                               align_method: str = "inertial",
                               align_window_s: float | None = None) -> str:
    """Initial values at t (default: the estimation start time) in estimator.ini syntax.

    write: put them into estimator.ini (value texts only, a copy in estimator.ini.bak).
    max_gyrocompass_std_deg: no IMU heading when its expected std is larger [deg].
    align_method, align_window_s: as :func:`sensor_values_for_init`."""
    vals, notes, t = sensor_values_for_init(workdir, t, max_gyrocompass_std_deg, align_method,
                                            align_window_s)
    lines = [f"% initial values at t = {t:.9g} s (navlab-init)"]
    lines += [f"% {c}" for c in notes.get("_comments", "").splitlines()]
    for key in UNITS:
        if key in vals:
            lines.append(_fmt(key, vals[key], UNITS[key], notes[key]))
        else:
            lines.append(f"% {key}: no sensor value, keep the estimator.ini value")
    text = "\n".join(lines)
    if write and vals:
        from navlab.core.ini import update_values
        path = find_file_ci(workdir, configs.estimator_config().FILENAME)
        update_values(path, {key: f"{v:.10g}" for key, v in vals.items()}, backup=True,
                      append_note={key: f"{UNITS[key]} (navlab-init)" for key in vals})
    return text
