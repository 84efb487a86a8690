"""``navlab-preproc``: real sensor logs to the Estimator's input (guide 2.1.4, C.1, C.1.1, E.3).

Steps, in the guide's order (docs/preproc.md has the details):

1. merge each sensor's sequential files (navlab.preproc.merge), later written as
   ``data/raw_<sensor>.txt``;
2. select the interval (``use_entire_interval_first_time``);
3. decimate depth and compass (``decimate_depthm``/``decimate_cmps``, 2 = ask);
4. compensate lever arms, misalignment and known constant IMU errors (navlab.preproc.leverarms);
   compute the per-measurement position quality (navlab.preproc.quality);
5. plot every sensor (navlab.preproc.figures) and select the interval again
   (``use_entire_interval_second_time``);
6. position wild points: the edit menu, or (batch / ``skip_wildpoint_edit = 1``) the automatic
   procedure: remove poor quality, then detect (navlab.preproc.wildpoints);
7. write the D.2 files, ``data/start_time.txt``, ``posm_est_quality.txt`` and
   ``data/posm_wildpoints.txt``, all at once at the very end (nothing in data/ is replaced unless
   the whole run succeeded).  All text output also goes to ``preproc_log.txt``.
"""

from __future__ import annotations

import collections
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core import datafiles as D
from navlab.core import nvector
from navlab.core.errors import NavlabError
from navlab.core.log import RunLog
from navlab.core.staging import drop_marker
from navlab.preproc import leverarms as LA
from navlab.preproc.figures import SensorPanels, plot_all
from navlab.preproc.interactive import (Prompter, WildpointEditor, edit_in_terminal,
                                        edit_in_window, is_batch)
from navlab.preproc.merge import load_all_logs, sequential_folder
from navlab.preproc.rawlog_ini import apply_rawlog_preproc
from navlab.preproc.quality import SOURCE_NAMES, posm_quality
from navlab.preproc.rawlogs import RAW_FORMATS, format_raw_table
from navlab.preproc.wildpoints import local_north_east
from navlab.core.workdir import data_dir, find_file_ci
from navlab.sensors import files as sensor_files, registry
from navlab.sensors.configs import load_preproc_config
from navlab.sensors.instances import INSTANCES_FILE, bottom_track_dvls, further_dvls

__all__ = ["run_preproc", "PreprocResult", "LOG_NAME", "WILDPOINT_FILE", "decimate_mask"]

LOG_NAME = "preproc_log.txt"
WILDPOINT_FILE = "posm_wildpoints.txt"     # data/: status of every position in the interval
MAX_LISTED = 20                            # issues listed per sensor and kind
_DEG = np.pi / 180.0
_KIND_TEXT = {"columns": "line(s) with a wrong number of values (skipped)",
              "truncated": "last line(s) without a line break, possibly cut off (skipped)",
              "garbage": "line(s) that are not numbers (skipped)",
              "duplicate": "duplicated line(s) or time stamp(s) (dropped)",
              "backwards": "time stamp(s) out of order (dropped)",
              "repaired": "time stamp(s) repaired", "empty": "empty file(s)",
              "gap": "gap(s) in the data"}


@dataclass
class PreprocResult:
    """What a run did: ``start_time`` (UNIX s of t = 0; GPST calendar s when ``time_system`` is
    'gpst'), measurement counts written per sensor, the files written, and per position in the
    interval its time [s], total wild-point status and whether it was removed; for a CSV import
    the ZUPT intervals written [s] and the suggested initial yaw [deg] (NaN: none)."""
    start_time: float
    counts: dict
    paths: list
    posm_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    posm_status: np.ndarray = field(default_factory=lambda: np.zeros(0))
    posm_removed: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    time_system: str = "utc"
    zupt_intervals: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    initial_yaw_deg: float = float("nan")


# --------------------------------------------------------------------------- small helpers ----
def _report_log(log, name, mlog, system: str = "UNIX") -> None:
    tb = mlog.table
    if mlog.origin == "none":
        log.info(f"{name}: no data")
        return
    span = f"{tb.t_unix()[0]:.3f}..{tb.t_unix()[-1]:.3f}" if len(tb) else "-"
    log.info(f"{name}: {len(tb)} rows from {len(mlog.files)} file(s) ({mlog.origin}), "
             f"{system} time {span}")
    by_kind = collections.defaultdict(list)
    for iss in mlog.issues:
        by_kind[iss.kind].append(iss)
    for kind, items in by_kind.items():
        log.warning(f"{name}: {len(items)} {_KIND_TEXT.get(kind, kind)}")
        for iss in items[:MAX_LISTED]:
            log.info(f"  {iss}")
        if len(items) > MAX_LISTED:
            log.info(f"  ... and {len(items) - MAX_LISTED} more")


def decimate_mask(t, rate: float) -> np.ndarray:
    """Keep the first sample in each interval of length 1/rate [Hz] (K,) bool."""
    t = np.asarray(t, float)
    if t.size == 0:
        return np.zeros(0, bool)
    b = np.floor((t - t[0]) * rate + 1e-9).astype(np.int64)
    keep = np.ones(t.size, bool)
    keep[1:] = b[1:] != b[:-1]
    return keep


def _rate(t) -> float:
    return 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 0.0


def _select(d: dict, mask) -> dict:
    return {k: (v[mask] if isinstance(v, np.ndarray) and v.shape[:1] == mask.shape else v)
            for k, v in d.items()}


def _in(t, a, b) -> np.ndarray:
    return (t >= a) & (t <= b)


def _start_second(imu) -> int:
    """start_time: the whole UNIX second at or before the start of the first IMU interval."""
    t = imu.t_after(int(imu.sec[0]))
    dt = float(np.median(np.diff(t)))
    return int(imu.sec[0]) + int(np.floor(t[0] - dt + 1e-9))


# ---------------------------------------------------------------------------- conversions ----
def _convert_dvl(cfg, tb, start: int, log, name: str, wt, seabed, s: dict) -> None:
    """The DVL ``name``'s rows of ``tb`` (raw_DVL layout) into ``s[name]`` (bottom lock) and,
    with ``<name>_water_track = 1``, ``s[wt]`` (its water track ``wt``); ``seabed``
    (navlab.preproc.seabed.SeabedLock or None): rows without bottom lock by the seabed depth
    file, besides the rows' own flag."""
    valid = tb.values[:, 3] == 1
    free = tb.values[:, 3] == 0                  # no bottom lock
    high = seabed.high & valid if seabed is not None else np.zeros(len(tb), bool)
    on = wt is not None and getattr(cfg, f"{name}_water_track") == 1
    if free.any():
        log.info(f"{name}: {int(free.sum())} rows without bottom lock (valid = 0) "
                 + (f"written as water track ({wt}, {name}_water_track = 1)" if on else
                    "dropped"))
    valid, free = valid & ~high, free | high     # bottom lock only if every source says so
    if valid.any():
        s[name] = {"t": tb.t_after(start)[valid], "v_raw": tb.values[valid, :3].copy()}
    if on and free.any():                        # the water track (docs/marine.md)
        s[wt] = {"t": tb.t_after(start)[free], "v_raw": tb.values[free, :3].copy()}


def _convert(cfg, logs, start: int, log, seabed=None) -> dict:
    """SI arrays of every sensor (before compensation: the ``*_raw`` entries); ``seabed``
    ({DVL name: navlab.preproc.seabed.SeabedLock or None} or None): each DVL's rows without
    bottom lock by the seabed depth file, besides the rows' own flag."""
    s = {}
    imu = logs["IMU"].table
    s["IMU"] = {"t": imu.t_after(start), "dtheta_raw": imu.values[:, :3].copy(),
                "dv_raw": imu.values[:, 3:6].copy()}
    if len(logs["cmps"]):
        tb = logs["cmps"].table
        s["cmps"] = {"t": tb.t_after(start), "heading_deg": tb.values[:, 0].copy(),
                     "roll_deg": tb.values[:, 1].copy(), "pitch_deg": tb.values[:, 2].copy()}
    if len(logs["depthm"]):
        tb = logs["depthm"].table
        s["depthm"] = {"t": tb.t_after(start), "z_raw": tb.values[:, 0].copy()}
    for name, wt in bottom_track_dvls():
        if name in logs and len(logs[name]):
            _convert_dvl(cfg, logs[name].table, start, log, name, wt,
                         (seabed or {}).get(name), s)
    if len(logs["posm"]):
        tb = logs["posm"].table
        v = tb.values
        s["posm"] = {"t": tb.t_after(start), "t_unix": tb.t_unix(),
                     "n_raw": nvector.lat_long2n_E(v[:, 0] * _DEG, v[:, 1] * _DEG),
                     "source": v[:, 2].astype(int), "qlty1": v[:, 3].copy(),
                     "qlty2": v[:, 4].copy()}
    return s


def _compensate(cfg, s: dict, log, fallback_att=None) -> None:
    """Lever arms, misalignment, known constant errors (navlab.preproc.leverarms), in place.
    ``fallback_att`` (t, R_NB): the attitude for the lever arms when there is no compass."""
    imu = s["IMU"]
    Domg, Df = LA.imu_constant_errors(cfg)
    imu["dtheta"], imu["dv"] = LA.compensate_IMU(imu["t"], imu["dtheta_raw"], imu["dv_raw"],
                                                 Domg, Df)
    att = None
    if "cmps" in s:
        c = s["cmps"]
        c["R_NB"] = LA.compass_R_NB(c["heading_deg"], c["roll_deg"], c["pitch_deg"],
                                    LA.misalignment_R_BS(cfg, "cmps"))
        c["yaw"] = LA.R_NB2yaw_north(c["R_NB"])
        att = (c["t"], c["R_NB"])
    elif fallback_att is not None and len(fallback_att[0]):
        att = fallback_att
    R_at = (lambda t: LA.interpolate_R(att[0], att[1], t)) if att is not None else None
    lat = 0.0
    if "posm" in s:
        lat = float(np.median(nvector.n_E2lat_long(s["posm"]["n_raw"])[0]))
    if "depthm" in s:
        d = s["depthm"]
        if R_at is not None:
            d["z"] = LA.compensate_depthm(d["z_raw"], R_at(d["t"]), LA.lever_arm(cfg, "depthm"))
        else:
            d["z"] = d["z_raw"].copy()
            log.warning("depthm: no compass attitude, lever arm not compensated")
    for name, wt in bottom_track_dvls():             # each DVL with its own lever arm ...
        for key in (name, wt):                       # water track: the same instrument
            if key not in s:
                continue
            v = s[key]
            R_NB = (R_at(v["t"]) if R_at is not None
                    else np.broadcast_to(np.eye(3), (len(v["t"]), 3, 3)))
            omg = LA.gyro_rate_at(imu["t"], imu["dtheta"], v["t"]) - LA.earth_rate_B(R_NB, lat)
            v["v"] = LA.compensate_DVL(v["v_raw"], LA.misalignment_R_BS(cfg, name), omg,
                                       LA.lever_arm(cfg, name), LA.dvl_scale_factor(cfg, name))
    if "posm" in s:
        p = s["posm"]
        if R_at is not None:
            z = (np.interp(p["t"], s["depthm"]["t"], s["depthm"]["z"]) if "depthm" in s
                 else None)
            p["n"] = LA.compensate_posm(p["n_raw"], R_at(p["t"]), LA.lever_arm(cfg, "posm"), z)
        else:
            p["n"] = p["n_raw"].copy()
            log.warning("posm: no compass attitude, lever arm not compensated")


def _posm_quality(cfg, s: dict, log) -> None:
    p = s["posm"]
    if "depthm" in s and len(s["depthm"]["t"]):
        depth = np.interp(p["t"], s["depthm"]["t"], s["depthm"]["z"])
    else:
        depth = np.zeros(len(p["t"]))
        if (p["source"] == 1).any():
            log.info("posm: no depth measurements; depth part of the DGPS-HiPAP quality is 0")
    p["std_w"], p["std_b"], p["T"] = posm_quality(cfg, p["source"], p["qlty1"], p["qlty2"],
                                                  depth)
    counts = ", ".join(f"{SOURCE_NAMES[k]} {int((p['source'] == k).sum())}" for k in (1, 2, 3)
                       if (p["source"] == k).any())
    log.info(f"posm sources: {counts}; white std {np.median(p['std_w']):.3g} m, bias std "
             f"{np.median(p['std_b']):.3g} m (medians)")


# --------------------------------------------------------------------------------- figures ----
def _series(s: dict) -> list:
    out = []
    imu = s["IMU"]
    dt = np.diff(imu["t"], prepend=imu["t"][0] - np.median(np.diff(imu["t"])))[:, None]
    out.append(SensorPanels("IMU", imu["t"], {"omg_IB_B": imu["dtheta"] / dt / _DEG,
                                              "f_IB_B": imu["dv"] / dt},
                            {"omg_IB_B": "deg/s", "f_IB_B": "m/s^2"},
                            {"omg_IB_B": list("xyz"), "f_IB_B": list("xyz")}))
    if "depthm" in s:
        d = s["depthm"]
        out.append(SensorPanels("depthm", d["t"], {"depth": d["z"]}, {"depth": "m"},
                                raw={"depth": d["z_raw"]}))
    for name, wt in bottom_track_dvls():
        for key, what in ((name, "v_EB_B"), (wt, "v_WB_B")):
            if key in s:
                v = s[key]
                out.append(SensorPanels(key, v["t"], {what: v["v"]}, {what: "m/s"},
                                        {what: list("xyz")}, raw={what: v["v_raw"]}))
    if "cmps" in s:
        c = s["cmps"]
        out.append(SensorPanels("cmps", c["t"], {"yaw": c["yaw"] / _DEG, "roll, pitch":
                                                 np.column_stack([c["roll_deg"], c["pitch_deg"]])},
                                {"yaw": "deg", "roll, pitch": "deg"},
                                {"roll, pitch": ["roll", "pitch"]},
                                raw={"yaw": c["heading_deg"]}))
    if "posm" in s:
        p = s["posm"]
        ne = local_north_east(np.vstack([p["n"], p["n_raw"]]))
        k = len(p["t"])
        out.append(SensorPanels("posm", p["t"], {"north, east": ne[:k],
                                                 "quality std": np.column_stack([p["std_w"][:, 0],
                                                                                 p["std_b"][:, 0]])},
                                {"north, east": "m", "quality std": "m"},
                                {"north, east": ["north", "east"],
                                 "quality std": ["white", "bias"]},
                                raw={"north, east": ne[k:]}))
    return out


# ------------------------------------------------------------------------------ the steps ----
def _ask_decimation(prompter, cfg, s, sensor, log) -> None:
    if sensor not in s:
        return
    flag = getattr(cfg, f"decimate_{sensor}")
    desired = getattr(cfg, f"desired_{sensor}_rate")
    t = s[sensor]["t"]
    now = _rate(t)
    if flag == 0:
        return
    if flag == 2:
        if not prompter.ask_yes_no(f"Decimate {sensor} (now {now:.3g} Hz)?", False):
            return
        desired = prompter.ask_float(f"  desired {sensor} rate [Hz]", desired, 1e-6, None)
    if desired >= now:
        log.info(f"{sensor}: rate {now:.3g} Hz is not above {desired:g} Hz; not decimated")
        return
    keep = decimate_mask(t, desired)
    s[sensor] = _select(s[sensor], keep)
    log.info(f"{sensor}: decimated from {now:.3g} Hz to {desired:g} Hz ({int(keep.sum())} of "
             f"{keep.size} kept)")


def _apply_interval(s: dict, a: float, b: float) -> dict:
    return {k: _select(d, _in(d["t"], a, b)) for k, d in s.items()}


def _interval(prompter, s, flag, what, log) -> dict:
    t = s["IMU"]["t"]
    if flag == 1:
        return s
    a, b = prompter.ask_interval(what, float(t[0]), float(t[-1]))
    if (a, b) == (float(t[0]), float(t[-1])):
        return s
    log.info(f"interval selected: {a:.3f}..{b:.3f} s after start_time")
    s = _apply_interval(s, a, b)
    return {k: d for k, d in s.items() if len(d["t"]) > (1 if k == "IMU" else 0)}


def _wildpoints(workdir, cfg, s, batch, prompter, show, input_fn, log) -> WildpointEditor:
    p = s["posm"]

    def tuning():
        c = load_preproc_config(workdir)
        return c.wp_posm_velocity_limit, c.wp_posm_n_of_consecutive_wp_limit

    ne_all = local_north_east(np.vstack([p["n"], p["n_raw"]]))
    k = len(p["t"])
    ed = WildpointEditor(p["t"], ne_all[:k], p["source"], p["qlty1"], p["qlty2"], tuning, log)
    raw_ne = ne_all[k:]
    if batch or cfg.skip_wildpoint_edit == 1:
        why = "batch" if batch else "skip_wildpoint_edit = 1"
        log.info(f"wild points ({why}, no edit menu): automatic removal of poor quality, then "
                 "detection")
        ed.remove_poor_quality()
        ed.detect()
    elif show:
        from navlab.preproc.figures import FIG_DIR, draw_positions, plot_positions
        edit_in_window(ed, lambda ax, e: draw_positions(ax, e, raw_ne),
                       lambda: plot_positions(Path(workdir) / FIG_DIR, ed, raw_ne))
    else:
        from navlab.preproc.figures import FIG_DIR, plot_positions
        edit_in_terminal(ed, input_fn or input,
                         lambda: plot_positions(Path(workdir) / FIG_DIR, ed, raw_ne))
    ed.raw_ne = raw_ne
    return ed


def _outputs(workdir, cfg, logs, ship_backup, s, start, ed, posm_quality=True) -> list:
    """(path, content) of every file to write (``posm_quality``: also posm_est_quality.txt)."""
    ddir = data_dir(workdir)
    items = []
    merged = dict(logs, **logs["posm"].parts)
    for key, mlog in merged.items():
        if mlog.origin == "sequential" or (key == "posm" and mlog.origin == "vehicle"):
            name = RAW_FORMATS["ship" if key == "posm" else key].merged
            items.append((ddir / name, format_raw_table(mlog.table)))
    if ship_backup is not None:
        backup = ddir / "raw_posm_ship.txt"
        if find_file_ci(ddir, backup.name) is None:
            items.append((backup, ship_backup.files[0].read_bytes()))
    arrays = {"IMU": ("dtheta", "dv"), "posm": ("n",), "depthm": ("z",),
              **{k: ("v",) for pair in bottom_track_dvls() for k in pair if k is not None},
              "cmps": ("yaw",)}
    for sensor, keys in arrays.items():
        if sensor not in s or len(s[sensor]["t"]) == 0:
            continue
        d = s[sensor]
        keep = ed.kept if sensor == "posm" else np.ones(len(d["t"]), bool)
        if not keep.any():
            continue
        tv_name, meas = registry.get(sensor).files
        items.append((ddir / tv_name, d["t"][keep]))
        for (name, _), k in zip(meas, keys):
            items.append((ddir / name, d[k][keep]))
        if sensor == "posm" and posm_quality:
            q = np.hstack([d["std_w"], d["std_b"], d["T"]])[keep]
            items.append((Path(workdir) / D.est_quality_name("posm"), q))
    if "posm" in s and len(s["posm"]["t"]):
        r = ed.result
        nan = np.full(len(ed.t), np.nan)
        items.append((ddir / WILDPOINT_FILE, np.column_stack([
            s["posm"]["t_unix"], nan if r is None else r.forward, nan if r is None else r.backward,
            nan if r is None else r.total, ed.reason])))
    items.append((ddir / D.START_TIME_FILE, np.array([float(start)])))
    return items


def _warn_stale(workdir, s, written, log) -> None:
    for sensor, _ in sensor_files.stale_sensors(data_dir(workdir), written):
        log.warning(f"{sensor}: not in this run but data/ still holds its files from "
                    "earlier; the Estimator will use them (guide 4.1.2): delete them")
    if "posm" not in written and find_file_ci(workdir, D.est_quality_name("posm")) is not None:
        log.warning("posm_est_quality.txt exists but no positions were written: delete it")


def _warn_undeclared(cfg, log) -> None:
    """A lever arm ``p_Bref_B<name>_Bx`` in preproc.ini of a sensor that is not registered: a
    further DVL whose ``sensors.ini`` declaration is missing (its keys are then ignored)."""
    if cfg.source is None:
        return
    from navlab.core.ini import read_ini
    known = set(registry.sensor_names()) | {"IMU"}
    for key, entry in read_ini(cfg.source).entries.items():
        m = re.fullmatch(r"p_Bref_B(\w+)_Bx", key)
        if m and m.group(1) not in known:
            log.warning(f"{cfg.source}:{entry.line}: {key}: a lever arm of {m.group(1)!r}, "
                        f"which is not declared: its keys are ignored (a further DVL: "
                        f"further_DVLs = {m.group(1)} in {INSTANCES_FILE}, docs/marine.md)")


def _load_logs(workdir, cfg, import_format, log):
    """(logs, ship backup, CsvImport or None, time system name) of HUGIN's sequential logs or
    (``import_format = "csv"``) the CSV logs, each sensor's reported in the log.  HUGIN's logs
    hold one DVL: a further DVL the working directory declares is warned about."""
    imp = None
    _warn_undeclared(cfg, log)
    if import_format == "csv":
        from navlab.preproc.csv_logs import load_csv_logs
        imp = load_csv_logs(workdir, cfg, log)
        logs, ship_backup = imp.logs, None
    else:
        for key in further_dvls():
            log.warning(f"{key}: declared in {INSTANCES_FILE} but not imported: HUGIN's "
                        "sequential logs hold one DVL; import a further DVL with --import "
                        "csv (docs/marine.md)")
        logs, ship_backup = load_all_logs(workdir, cfg)
    system = "GPST calendar" if imp is not None and imp.time_system == "gpst" else "UNIX"
    dvls = [n for n, _ in bottom_track_dvls()]
    for key in ("IMU", "depthm", *dvls, "cmps", "posm"):
        if key in logs:
            _report_log(log, key, logs[key], system)
    return logs, ship_backup, imp, system


def run_preproc(workdir, *, batch: bool = False, quiet: bool = False,
                input_fn=None, import_format: str | None = None, imu_file=None, pos_file=None,
                tag_file=None, plot: bool | None = None):
    """Run preproc in ``workdir`` (module docstring; docs/preproc.md).

    batch: never ask (also when stdin is no terminal or ``CI`` is set): the automation values of
    preproc.ini or the defaults are used.  quiet: no output except warnings.  input_fn: reads
    answers (default ``input``); when given, ``batch`` is taken as passed (no terminal or CI
    detection), for tests.  plot: False never opens a figure window (``--no-plot``; the
    questions, if any, are asked in the terminal and the figures are only saved under
    preproc_figures/); None opens them where a display and an interactive backend exist.
    User errors raise navlab.core.errors.NavlabError.

    import_format ``"rtklib"``: instead of HUGIN's sequential logs, import a CSV IMU log
    ``imu_file`` (``tag_file``: its RTKLIB .tag, default imu_file + ".tag") and an RTKLIB
    solution ``pos_file`` with navlab.preproc.importer.run_import (docs/real-data.md); returns
    its ImportResult.  Nothing is asked in that mode.  ``"csv"``: the sensor CSV logs of
    preproc.ini's column map (``csv_*`` keys, navlab.preproc.csv_logs) instead of the
    sequential logs; the rest of preproc is the same.
    """
    workdir = Path(workdir)
    # ---- import branch (navlab-preproc --import rtklib): separate from the path below
    if import_format not in (None, "csv"):
        if imu_file is None or pos_file is None:
            raise NavlabError(f"--import {import_format} needs --imu FILE and --pos FILE")
        from navlab.preproc.importer import run_import
        return run_import(workdir, imu_file, pos_file, fmt=import_format, tag_file=tag_file,
                          quiet=quiet)
    # ---- HUGIN sequential logs, or CSV logs (--import csv)
    title = "navlab-preproc" + (" --import csv" if import_format else "")
    with RunLog(workdir / LOG_NAME, quiet=quiet, title=title) as log:
        cfg = load_preproc_config(workdir)
        if import_format is None:
            cfg = apply_rawlog_preproc(cfg, sequential_folder(workdir, cfg), log)
        batch, why = is_batch(batch) if input_fn is None else (batch, "--batch")
        if batch:
            log.info(f"batch mode ({why}): no questions; preproc.ini automation values or "
                     "defaults are used")
        # windows only where matplotlib can show them (a display AND an interactive backend:
        # with MPLBACKEND=Agg the editor could not wait for the user, so the terminal menu is used)
        from navlab.plot.menu import can_show_windows as windows_possible
        show = not batch and plot is not False and windows_possible()
        prompter = Prompter(log, batch, input_fn)
        logs, ship_backup, imp, system = _load_logs(workdir, cfg, import_format, log)
        start = _start_second(logs["IMU"].table)
        log.info(f"start_time = {start} ({system} s); times below are seconds after it"
                 + ("; export with --time-system gpst" if system != "UNIX" else ""))
        from navlab.preproc.seabed import seabed_unlock
        s = _convert(cfg, logs, start, log, {n: seabed_unlock(cfg, workdir, logs, log, n)
                                             for n, _ in bottom_track_dvls() if n in logs})
        if imp is not None and "posm" in s:
            s["posm"]["v_NEU"] = imp.posm_v_NEU
            if imp.posm_sd_v is not None:
                s["posm"]["sd_v"] = imp.posm_sd_v
        s = _interval(prompter, s, cfg.use_entire_interval_first_time, "IMU", log)
        for sensor in ("depthm", "cmps"):
            _ask_decimation(prompter, cfg, s, sensor, log)
        _compensate(cfg, s, log, _csv_attitude(s) if imp is not None else None)
        if "posm" in s:
            _posm_quality(cfg, s, log)
        plot_all(workdir, _series(s), show=show)
        s2 = _interval(prompter, s, cfg.use_entire_interval_second_time, "estimation", log)
        if s2 is not s:
            s = s2
            plot_all(workdir, _series(s), show=show)
        ed = None
        if "posm" in s:
            ed = _wildpoints(workdir, cfg, s, batch, prompter, show, input_fn, log)
        else:
            ed = WildpointEditor(np.zeros(0), np.zeros((0, 2)), np.zeros(0), np.zeros(0),
                                 np.zeros(0), lambda: (0.0, 0))
        paths = plot_all(workdir, [], ed, getattr(ed, "raw_ne", None), show=False)
        items = _outputs(workdir, cfg, logs, ship_backup, s, start, ed,
                         posm_quality=imp is None or imp.posm_quality)
        extra = {}
        if imp is not None:
            from navlab.preproc.csv_logs import csv_outputs
            extra = csv_outputs(workdir, cfg, imp, s, ed, start, log)
            items += extra.pop("items")
        written = D.write_many(items)
        if imp is not None:
            from navlab.preproc.importer import remove_stale_yaw
            remove_stale_yaw(data_dir(workdir), extra.pop("yaw"), log)
        if drop_marker(data_dir(workdir)):
            log.info("data/navlab_run.json (the simulation data/ held) removed: data/ now "
                     "holds this preproc output")
        counts = {k: (int(ed.kept.sum()) if k == "posm" else len(d["t"])) for k, d in s.items()}
        counts.update(extra.pop("counts", {}))
        _warn_stale(workdir, s, set(counts), log)
        log.info("written: " + ", ".join(f"{k} {n}" for k, n in counts.items()))
        log.info(f"{len(written)} files written; figures in preproc_figures/")
    return PreprocResult(float(start), counts, written + paths, ed.t,
                         ed.result.total if ed.result is not None else np.zeros(len(ed.t)),
                         ~ed.kept, **extra)


def _csv_attitude(s: dict):
    """The course attitude for the lever arms of a CSV import without a compass."""
    if "cmps" in s or "posm" not in s:
        return None
    from navlab.preproc.csv_logs import course_attitude
    return course_attitude(s["posm"]["t"], s["posm"]["v_NEU"])
