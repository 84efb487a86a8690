"""navlab-calib: DVL (and compass) calibration from the data (docs/marine.md "Calibration (navlab-calib)").

Every bottom-tracking DVL is calibrated the same way through its own blocks: the first DVL's
``DVL_sf``, ``DVL_misalign``, ``DVL_lever`` and a further DVL's (``sensors.ini``
``further_DVLs = DVL2``: ``DVL2_sf``, ``DVL2_misalign``, ``DVL2_lever``, named in ``blocks``),
each with its own second-pass velocity file (``<name>_calib_velocity.txt``,
``<name>_calib_lin_from_file``) and its own preproc.ini lines (``p_Bref_B<name>_B*``,
``<name>_*_deg``, ``<name>_sf_*``); several DVLs in one run when their blocks are named.

The filter and the smoother run on a **scratch working directory** ``<workdir>/navlab-calib/``
(its own ini copies, links to the other files (quality files, initial_P_KF_u.txt), ``data/``
linking to the user's D.2 files and simulator store, its own
results store ``navlab-calib/data/results/est``) with the chosen calibration blocks switched
on in its copy of estimator.ini; the user's estimator.ini and ``data/results/est`` are never
touched.  With the scale-factor or misalignment block the filter and smoother run **twice**:
the extended filter takes H's scale-factor and misalignment columns (the velocity at the DVL,
a state) at its prior estimate, whose error the innovation contains, and that correlation
biases the factor low (about -1 std on the simulated benchmark, docs/marine.md); the second
pass takes those columns at the first pass's smoothed velocity (``<name>_calib_velocity.txt``,
``<name>_calib_lin_from_file = 1`` in the scratch estimator.ini, per DVL), an estimate from all the data
whose error is not correlated with the innovations.  Each component is reported with its smoothed estimate, smoothed std and prior std
(estimator.ini ``std_*`` keys); a component is **not observable on the run** when its smoothed
std is above ``ratio`` (0.7) times its prior std (warned, and left out of the preproc.ini lines).

The preproc.ini lines compose the estimate with what preproc.ini already applied (the data in
``data/`` are preproc's output, so the estimate is what is left):

* lever arm: ``p_Bref_BDVL_B = p_Bref_BDVL_B(old) + l`` (``l`` in B from the IMU, so relative
  to Bref the IMU lever arm is unchanged);
* misalignment: ``R_BS(new) = exp([e]x) R_BS(old)`` (``R_BS = zyx2R(DVL_yaw, DVL_pitch,
  DVL_roll)``, preproc's convention; the estimator's ``R_SB(e) = exp([e]x)^T`` of the data
  after the old compensation), written as ``DVL_roll/pitch/yaw_deg``;
* scale factor: ``1 + DVL_sf(new) = (1 + DVL_sf(old)) (1 + sf)`` per DVL axis (one common
  component: the same on all three); exact for a common factor, to first order in the old
  misalignment times the scale factor for three;
* compass misalignment (``--blocks cmps_misalign``: the heading offset ``m`` of
  ``yaw_m = yaw + m + b + w``): ``R_BS(new) = R_BS(old) Rz(m)``, written as
  ``cmps_roll/pitch/yaw_deg`` (exact for a level vehicle).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core.errors import ConfigError, NavlabError, warn
from navlab.core.rotation import R2zyx, rotvec2R, zyx2R
from navlab.sensors.cmps import CMPS_MISALIGN
from navlab.sensors.dvl import DVL

__all__ = ["DVL_BLOCKS", "SCRATCH", "OBSERVABLE_RATIO", "RELINEARISED", "CalibValue",
           "CalibResult", "run_calib", "parse_blocks", "preproc_lines", "calib_text",
           "write_calib_velocity", "dvl_block_roles"]

#: the DVL's calibration blocks (navlab/sensors/dvl.py), the default of ``--blocks``
DVL_BLOCKS = (DVL.calib.sf.group, DVL.calib.misalign.group, DVL.calib.lever.group)
#: the scratch working directory inside the user's (its marker file: ``MARKER``)
SCRATCH = "navlab-calib"
MARKER = "navlab_calib.json"
#: smoothed std above this times the prior std: the component is not observable on the run
OBSERVABLE_RATIO = 0.7
_DEG = math.pi / 180.0


@dataclass(frozen=True)
class CalibValue:
    """One calibrated component: block ``group``, ``axis``, smoothed ``value``, smoothed
    ``std`` and ``prior_std`` (SI: -, rad, m), the block's ``display_unit``/``display_scale``
    and ``observable`` (std <= ratio * prior_std)."""

    group: str
    axis: str
    value: float
    std: float
    prior_std: float
    display_unit: str
    display_scale: float
    observable: bool


@dataclass
class CalibResult:
    """Result of :func:`run_calib`: the values, the preproc.ini lines (``preproc``: key ->
    value; ``current``: what preproc.ini held, or None without one), the histories of the
    figure (``history``: group -> dict of ``t``, ``x_KF``, ``std_KF``, ``x_smooth``,
    ``std_smooth``, each (N, dim)), the scratch directory, ``cov`` the smoothed covariance of
    the calibrated states at the last KF step (in the order of ``values``, SI), ``first_pass``
    the values of the first pass (linearised at the prior; empty without a second pass), the
    figure path, the files written (``(path, backup)``) and the report text."""

    workdir: Path
    scratch: Path
    blocks: tuple[str, ...]
    values: tuple[CalibValue, ...]
    preproc: dict
    current: dict | None
    history: dict
    cov: np.ndarray | None = None
    first_pass: tuple = ()
    figure: Path | None = None
    written: list = field(default_factory=list)
    report: str = ""


def parse_blocks(text: str | None) -> tuple[str, ...]:
    """The block names of ``--blocks`` ("DVL_sf,DVL_misalign"; None or "": the first DVL's),
    checked against the registered calibration blocks (ConfigError naming the choices)."""
    from navlab.sensors import registry
    if not text:
        return DVL_BLOCKS
    known = {b.group: b for b in registry.state_blocks() if b.kind == "calibration"}
    names = tuple(dict.fromkeys(s.strip() for s in text.split(",") if s.strip()))
    bad = [n for n in names if n not in known]
    if bad or not names:
        raise ConfigError(f"unknown calibration block(s) {', '.join(bad) or repr(text)}; "
                          f"choose from {', '.join(known)}", key="--blocks")
    return names


def _make_scratch(workdir: Path) -> Path:
    """``<workdir>/navlab-calib``: the ini files copied, the other files and ``data/``'s
    linked (module docstring); a folder of that name that is not navlab-calib's is refused."""
    sc = workdir / SCRATCH
    if sc.exists():
        if not (sc / MARKER).is_file():
            raise ConfigError(f"{sc} exists and was not made by navlab-calib (no {MARKER}); "
                              "move it away", file=sc)
        shutil.rmtree(sc)
    (sc / "data" / "results").mkdir(parents=True)
    (sc / MARKER).write_text(json.dumps({"command": "navlab-calib", "of": str(workdir)}) + "\n")
    for p in workdir.iterdir():
        if p.is_file() and p.suffix.lower() == ".ini":
            shutil.copy2(p, sc / p.name)            # estimator.ini is changed in the copy
        elif p.is_file() and not p.name.endswith("_log.txt"):
            _link(p, sc / p.name)
    src = workdir / "data"
    if not src.is_dir():
        raise ConfigError(f"no data/ folder in {workdir}", file=workdir)
    for p in src.iterdir():
        if p.is_file():
            _link(p, sc / "data" / p.name)
    if (src / "results" / "sim").is_dir():
        _link(src / "results" / "sim", sc / "data" / "results" / "sim")
    return sc


def _link(src: Path, dst: Path) -> None:
    try:
        os.symlink(src.resolve(), dst)
    except OSError:                          # a file system without symbolic links: copy
        (shutil.copytree if src.is_dir() else shutil.copy2)(src, dst)


def _histories(res, blk) -> dict:
    """The block's KF_u and smoothed estimates and stds from the scratch store, (N, dim)."""
    out = {"t": np.asarray(res["KF_tv"], float)}
    for key, name in (("x_KF", f"sav_{blk.state}_KF_u"), ("std_KF", f"sav_std_{blk.state}_KF_u"),
                      ("x_smooth", f"sav_{blk.state}_smooth"),
                      ("std_smooth", f"sav_std_{blk.state}_smooth")):
        if name in res:
            a = np.asarray(res[name], float)
            out[key] = a.reshape(len(a), -1)
    return out


def _values(res, cfg, groups, ratio) -> tuple[tuple[CalibValue, ...], dict]:
    from navlab.sensors import registry
    values, hist = [], {}
    for g in groups:
        blk = registry.bias_model(g).for_config(cfg)
        h = _histories(res, blk)
        if "x_smooth" not in h:
            raise NavlabError(f"navlab-calib: the run has no smoothed {blk.label} (is its "
                              f"reader {blk.reader or '-'} present in data/?)")
        hist[g] = h
        prior, _ = blk.std_T(cfg)
        for i, axis in enumerate(blk.axes):
            x, s = float(h["x_smooth"][-1, i]), float(h["std_smooth"][-1, i])
            values.append(CalibValue(g, axis, x, s, float(prior[i]), blk.display_unit,
                                     blk.display_scale, s <= ratio * float(prior[i])))
    return tuple(values), hist


def _final_cov(est, groups) -> np.ndarray | None:
    """The smoothed covariance of the calibrated states at the last KF step (SI)."""
    if est.smoothed is None or est.inputs is None:
        return None
    lay = est.inputs.layout
    idx = np.concatenate([np.arange(lay.n)[lay.block(g).slice] for g in groups])
    P = np.asarray(est.smoothed["P"][-1], float)
    return P[np.ix_(idx, idx)]


#: the roles (:func:`dvl_block_roles`) of a DVL's blocks whose H columns are a state (the
#: velocity at the DVL) times the block: a second pass linearises them at the first pass's
#: smoothed velocity
RELINEARISED = ("sf", "misalign")


def write_calib_velocity(scratch: Path, name: str = "DVL") -> Path:
    """The first pass's smoothed ``v_EB_B`` [m/s] at the epochs of the DVL ``name`` (every row
    of ``<name>_tv``, linear interpolation in the KF steps, which hold the DVL epochs), into
    ``scratch/<name>_calib_velocity.txt`` (navlab.sensors.dvl_calib.calib_lin_file;
    navlab.sensors.dvl.CALIB_LIN_FILE for the DVL)."""
    from navlab.core.datafiles import write_matrix
    from navlab.core.results import load_results
    from navlab.sensors.dvl_calib import calib_lin_file
    from navlab.sensors.files import read_sensor
    res = load_results(scratch)
    t = np.asarray(res["KF_tv"], float)
    v = np.asarray(res["sav_v_EB_B_smooth"], float)
    tv = np.asarray(read_sensor(scratch / "data", name).tv, float)
    out = np.column_stack([np.interp(tv, t, v[:, j]) for j in range(3)])
    return write_matrix(scratch / calib_lin_file(name), out)


def dvl_block_roles(groups) -> dict:
    """``{DVL name: {role: block}}`` of the DVL calibration blocks among ``groups`` (role
    ``sf``, ``misalign`` or ``lever``; the DVL is the block's reader, whose ``calib`` holds
    them), in the order of ``groups``; other blocks (``cmps_misalign``) are left out."""
    from navlab.sensors import registry
    out: dict = {}
    for g in groups:
        reader = registry.bias_model(g).reader
        cal = getattr(registry.get(reader), "calib", None) if reader else None
        if cal is None:
            continue
        roles = {cal.sf.group: "sf", cal.misalign.group: "misalign", cal.lever.group: "lever"}
        if g in roles:
            out.setdefault(reader, {})[roles[g]] = g
    return out


def _dvl_keys(n: str) -> list:
    """The preproc.ini keys of the DVL ``n`` that navlab-calib writes."""
    return ([f"p_Bref_B{n}_B{a}" for a in "xyz"] + [f"{n}_{a}_deg" for a in
                                                     ("roll", "pitch", "yaw")]
            + [f"{n}_sf_{a}" for a in "xyz"])


_CMPS_KEYS = tuple(f"cmps_{a}_deg" for a in ("roll", "pitch", "yaw"))


def _current_preproc(workdir: Path, dvls=None) -> dict | None:
    """What preproc.ini holds of the keys navlab-calib writes, for the DVLs ``dvls`` (every
    registered bottom-tracking DVL by default) and the compass; None without preproc.ini."""
    from navlab.sensors.configs import load_preproc_config
    from navlab.sensors.instances import bottom_track_dvls
    cfg = load_preproc_config(workdir, required=False)
    if cfg is None:
        return None
    dvls = [n for n, _ in bottom_track_dvls()] if dvls is None else dvls
    keys = [k for n in dvls for k in _dvl_keys(n)] + list(_CMPS_KEYS)
    return {k: float(getattr(cfg, k)) for k in keys}


def preproc_lines(values, current: dict | None) -> dict:
    """preproc.ini key -> value of the compensation (module docstring) from the observable
    components of ``values`` (:class:`CalibValue`) and what preproc.ini holds (``current``;
    None: no preproc.ini, lever arm from the IMU (Bref = IMU), no misalignment, no scale
    factor); each DVL's blocks give that DVL's keys (:func:`dvl_block_roles`)."""
    by = {}
    for v in values:
        by.setdefault(v.group, []).append(v)
    out = {}
    for n, roles in dvl_block_roles(by).items():
        cur = current or dict.fromkeys(_dvl_keys(n), 0.0)
        out.update(_dvl_lines(n, {r: by[g] for r, g in roles.items()}, cur))
    cm = CMPS_MISALIGN.group
    if cm in by and by[cm][0].observable:
        # the heading offset m left after preproc's R_NB = R_NS R_BS^T: R_BS(new) = R_BS(old)
        # Rz(m) (exact for a level vehicle, whose R_NS is a rotation about z)
        cur = current or dict.fromkeys(_CMPS_KEYS, 0.0)
        m = by[cm][0].value
        R_old = zyx2R(cur["cmps_yaw_deg"] * _DEG, cur["cmps_pitch_deg"] * _DEG,
                      cur["cmps_roll_deg"] * _DEG)
        yaw, pitch, roll = R2zyx(R_old @ zyx2R(m, 0.0, 0.0))
        out.update(cmps_roll_deg=float(roll) / _DEG, cmps_pitch_deg=float(pitch) / _DEG,
                   cmps_yaw_deg=float(yaw) / _DEG)
    return out


def _dvl_lines(n: str, by: dict, cur: dict) -> dict:
    """The preproc.ini lines of the DVL ``n`` from its values by role (``sf``, ``misalign``,
    ``lever``: lists of :class:`CalibValue`) and what preproc.ini holds (``cur``)."""
    out = {}
    if "lever" in by and any(v.observable for v in by["lever"]):
        for a, v in zip("xyz", by["lever"]):
            k = f"p_Bref_B{n}_B{a}"
            out[k] = cur[k] + (v.value if v.observable else 0.0)
    if "misalign" in by and any(v.observable for v in by["misalign"]):
        e = np.array([v.value if v.observable else 0.0 for v in by["misalign"]])
        R_old = zyx2R(cur[f"{n}_yaw_deg"] * _DEG, cur[f"{n}_pitch_deg"] * _DEG,
                      cur[f"{n}_roll_deg"] * _DEG)
        yaw, pitch, roll = R2zyx(rotvec2R(e) @ R_old)
        out.update({f"{n}_roll_deg": float(roll) / _DEG, f"{n}_pitch_deg": float(pitch) / _DEG,
                    f"{n}_yaw_deg": float(yaw) / _DEG})
    if "sf" in by and any(v.observable for v in by["sf"]):
        sv = by["sf"]
        sf = [sv[0]] * 3 if len(sv) == 1 else sv
        for a, v in zip("xyz", sf):
            if v.observable:
                k = f"{n}_sf_{a}"
                out[k] = (1.0 + cur[k]) * (1.0 + v.value) - 1.0
    return out


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def calib_text(r: CalibResult, ratio: float = OBSERVABLE_RATIO) -> str:
    """The report: one line per component (value +- smoothed std, prior std, observable), then
    the preproc.ini lines."""
    lines = [f"navlab-calib: {', '.join(r.blocks)} on {r.workdir} (run in {r.scratch})",
             f"{'block':14s} {'axis':6s} {'estimate':>12s} {'+- std':>10s} {'prior std':>10s}"
             "  unit"]
    for v in r.values:
        k = v.display_scale
        flag = "" if v.observable else f"  NOT OBSERVABLE (std > {ratio:g} x prior)"
        lines.append(f"{v.group:14s} {v.axis:6s} {v.value * k:12.5g} {v.std * k:10.3g} "
                     f"{v.prior_std * k:10.3g}  {v.display_unit}{flag}")
    if r.preproc:
        note = "" if r.current is not None else " (no preproc.ini: lever arm from the IMU)"
        lines.append(f"preproc.ini lines{note}:")
        for key, val in r.preproc.items():
            old = "" if r.current is None else f"   % was {_fmt(r.current[key])}"
            lines.append(f"{key} = {_fmt(val)}{old}")
    else:
        lines.append("no preproc.ini lines: no component is observable on this run")
    return "\n".join(lines)


def run_calib(workdir, blocks=None, *, write: bool = False, save=None, plot: bool = True,
              quiet: bool = False, ratio: float = OBSERVABLE_RATIO) -> CalibResult:
    """Calibrate the DVLs of ``workdir`` from its data (module docstring).

    Parameters
    ----------
    workdir : str or Path
        A working directory the estimator runs on (estimator.ini, cov_matrix.ini, data/ with
        the DVL and aiding that makes the blocks observable, e.g. position fixes).
    blocks : sequence of str or None
        Calibration block names (:data:`DVL_BLOCKS` by default; a further DVL's, e.g.
        ``DVL2_sf``, and several DVLs' together too); their priors are the estimator.ini
        ``std_*`` keys of the blocks.
    write : bool
        Put the preproc.ini lines into ``workdir/preproc.ini`` (old file kept as
        ``preproc.ini.bak``; navlab.core.ini.update_values).
    save : str or Path or None
        The convergence figure's PNG path (default ``navlab-calib/calib_convergence.png``).
    plot : bool
        Draw the convergence figure (off-screen, Agg).
    quiet : bool
        No progress output from the estimator run.
    ratio : float
        The observability rule: smoothed std > ratio x prior std = not observable.

    Returns
    -------
    CalibResult
        Values, preproc.ini lines, histories, figure path, files written and the report.

    Raises
    ------
    navlab.core.errors.NavlabError
        A bad working directory or block name, a failed estimator run, ``write`` without a
        preproc.ini.
    """
    from navlab.core.ini import update_values
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    from navlab.sensors.configs import load_estimator_config
    workdir = Path(workdir)
    groups = tuple(blocks) if blocks else DVL_BLOCKS
    parse_blocks(",".join(groups))
    load_estimator_config(workdir)                     # the user's file is valid first
    roles = dvl_block_roles(groups)
    current = _current_preproc(workdir, list(roles))
    if write and current is None:
        raise ConfigError(f"--write needs a preproc.ini in {workdir} (navlab-new real writes "
                          "one)", file=workdir / "preproc.ini")
    sc = _make_scratch(workdir)
    from navlab.sensors import registry
    on = {registry.bias_model(g).switch: "1" for g in groups}
    update_values(sc / "estimator.ini", {**on, "make_smoothed_estimates": "1",
                                         "skip_estimation_plot": "1"}, backup=False,
                  append_note="navlab-calib")
    est = run_estimator(sc, quiet=quiet, plot=False)
    cfg = load_estimator_config(sc)
    first = ()
    relin = [n for n, r in roles.items() if set(RELINEARISED) & set(r)]
    if relin:                                           # the second pass (module docstring)
        first, _ = _values(load_results(sc), cfg, groups, ratio)
        for n in relin:
            write_calib_velocity(sc, n)
        update_values(sc / "estimator.ini", {f"{n}_calib_lin_from_file": "1" for n in relin},
                      backup=False, append_note="navlab-calib second pass")
        est = run_estimator(sc, quiet=quiet, plot=False)
        cfg = load_estimator_config(sc)
    values, hist = _values(load_results(sc), cfg, groups, ratio)
    cov = _final_cov(est, groups)
    for v in values:
        if not v.observable:
            warn(f"{v.group} {v.axis}: not observable on this run (smoothed std "
                 f"{v.std * v.display_scale:.3g} {v.display_unit} > {ratio:g} x prior "
                 f"{v.prior_std * v.display_scale:.3g}); left out of the preproc.ini lines",
                 stacklevel=2)
    r = CalibResult(workdir, sc, groups, values, preproc_lines(values, current), current, hist,
                    cov, first)
    if plot:
        from navlab.estimator.calib_figure import convergence_figure
        r.figure = convergence_figure(r, Path(save) if save else sc / "calib_convergence.png")
    if write and r.preproc:
        from navlab.core.workdir import find_file_ci
        path = find_file_ci(workdir, "preproc.ini")
        update_values(path, {k: _fmt(v) for k, v in r.preproc.items()}, backup=True,
                      append_note="navlab-calib")
        r.written.append((path, path.with_name(path.name + ".bak")))
    r.report = calib_text(r, ratio)
    return r
