"""The user's trajectory description: ``trajrate.py`` or a legacy ``Trajrate.m`` (guide 3.5, 4.1.3).

For each simulator step starting at time ``t`` (s) with length ``h`` (s) the trajectory simulator
needs ``omg_LB_B_a`` (rad/s): the average angular rate of B relative to L, decomposed in B, and
``v_EB_B_d_a`` (m/s^2): the average time derivative of v_EB_B (decomposed in B), over [t, t+h].
Zero for both means: attitude follows L, velocity constant seen from B.

``load_trajrate(workdir)`` finds the description in the working directory; ``evaluate_trajrate``
evaluates it for every step and returns (N, 3) arrays, turning any problem (an exception in the
user's function, a wrong shape, a NaN) into one NavlabError naming the file, the line and the time
t.  A Trajrate.m, and a trajrate.py inside a small pure subset of Python, are evaluated for many
steps at once (:mod:`navlab.simulator.lanes`), bit for bit the per-step results; anything the
lanes cannot reproduce is evaluated step by step.  See docs/trajrate.md.
"""

from __future__ import annotations

import hashlib
import os
import sys
import traceback
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from navlab.sensors import registry
from navlab.core.errors import ConfigError, NavlabError
from navlab.simulator.matlab import load_matlab
from navlab.core.workdir import find_file_ci

PY_NAME = "trajrate.py"
M_NAME = "Trajrate.m"
OUTPUT_NAMES = ("omg_LB_B_a", "v_EB_B_d_a")


@dataclass
class TrajrateFunc:
    """A loaded trajectory description.

    func : callable (t [s], h [s]) -> (omg_LB_B_a [rad/s, in B], v_EB_B_d_a [m/s^2, in B]).
    path : the file it came from (None for a plain callable).
    kind : 'python', 'matlab' or 'callable'.
    description : one line for the run log, e.g. ``trajrate.py (Trajrate.m also present: ignored)``.
    map_error : for 'matlab', maps an exception of ``func`` to a NavlabError naming the .m line.
    lanes : the lane evaluator (t (n,), h) -> (omg (n, 3), vd (n, 3)) of ``func`` (None: step by
        step only); it raises :class:`navlab.simulator.lanes.Fallback` where it cannot.
    """
    func: Callable
    path: Path | None
    kind: str
    description: str
    map_error: Callable | None = None
    lanes: Callable | None = None

    def __call__(self, t: float, h: float) -> tuple[np.ndarray, np.ndarray]:
        """One step: (omg_LB_B_a (3,) rad/s, v_EB_B_d_a (3,) m/s^2), validated like a run."""
        omg, vd = evaluate_trajrate(self, [t], h)
        return omg[0], vd[0]


def load_trajrate_py(path: str | os.PathLike) -> TrajrateFunc:
    """Execute a ``trajrate.py`` and return its ``trajrate(t, h)`` function.

    Syntax errors and exceptions while the module runs become NavlabError with file:line.
    """
    path = Path(path)
    source = path.read_text(encoding="utf-8-sig")
    try:
        code = compile(source, str(path), "exec")
    except SyntaxError as exc:
        raise NavlabError(f"syntax error: {exc.msg}", file=path, line=exc.lineno) from exc
    name = "navlab_user_trajrate_" + hashlib.sha1(str(path.resolve()).encode()).hexdigest()[:12]
    module = types.ModuleType(name)
    module.__file__ = str(path)
    sys.modules[name] = module          # so that dataclasses, pickling etc. find the module
    sys.path.insert(0, str(path.parent))    # helper modules next to trajrate.py
    try:
        exec(code, module.__dict__)
    except (Exception, SystemExit) as exc:      # not KeyboardInterrupt: Ctrl-C stays Ctrl-C
        del sys.modules[name]
        line = _user_line(exc, path)
        what = (f"the module {_exc_text(exc)}" if isinstance(exc, SystemExit) else
                f"error while loading the module: {_exc_text(exc)}")
        raise NavlabError(what, file=path, line=line) from exc
    finally:
        sys.path.remove(str(path.parent))
    namespace = module.__dict__
    func = namespace.get("trajrate", namespace.get("Trajrate"))
    if func is None:
        raise ConfigError("trajrate.py must define a function 'def trajrate(t, h):' returning "
                          "(omg_LB_B_a, v_EB_B_d_a)", file=path)
    if not callable(func):
        raise ConfigError("'trajrate' in trajrate.py is not a function", file=path)
    from navlab.simulator.pyvector import python_lanes
    return TrajrateFunc(func, path, "python", path.name, lanes=python_lanes(func, source, path))


def load_trajrate(workdir: str | os.PathLike) -> TrajrateFunc:
    """The trajectory description of a working directory.

    ``trajrate.py`` (Python, ``def trajrate(t, h)``) or a legacy ``Trajrate.m`` (Matlab subset,
    compiled by navlab.simulator.matlab); file names match case-insensitively.  When both exist the
    Python file is used and the description says so.  Neither: ConfigError.
    """
    workdir = Path(workdir)
    py = find_file_ci(workdir, PY_NAME)
    m = find_file_ci(workdir, M_NAME)
    if py is not None:
        tf = load_trajrate_py(py)
        if m is not None:
            tf.description = f"{py.name} ({m.name} is also present and is ignored)"
        return tf
    if m is not None:
        from navlab.simulator.matlab.vector import MatlabLanes
        mf = load_matlab(m)
        return TrajrateFunc(mf.raw, m, "matlab", f"{m.name} (legacy Matlab, compiled by navlab)",
                            mf.map_error, MatlabLanes(mf.program, mf.compiler))
    raise ConfigError(
        f"no trajectory description in {workdir}: create {PY_NAME} with "
        "'def trajrate(t, h):' returning (omg_LB_B_a, v_EB_B_d_a) (rad/s and m/s^2, in B), or copy "
        f"a legacy {M_NAME} here; 'navlab-new sim DIR' writes an example", file=workdir / PY_NAME)


def _exc_text(exc: BaseException) -> str:
    """``Type: message``; for SystemExit what the user's code did (sys.exit/exit/quit)."""
    if isinstance(exc, SystemExit):
        return (f"called sys.exit({exc.code!r}) (SystemExit); a trajectory description must "
                "return its values, not end the program")
    return f"{type(exc).__name__}: {exc}"


def _user_line(exc: BaseException, path) -> int | None:
    """Line of the innermost traceback frame in the user's file ``path``."""
    line = None
    for fr in traceback.extract_tb(exc.__traceback__):
        if fr.filename == str(path):
            line = fr.lineno
    return line


def _where(tf: TrajrateFunc) -> str:
    return str(tf.path) if tf.path is not None else getattr(tf.func, "__name__", "trajrate")


def _call_error(tf: TrajrateFunc, exc: Exception, t: float, h: float, own_frame: bool):
    """The NavlabError for an exception raised while calling ``tf.func(t, h)``."""
    if own_frame:           # raised while unpacking the result in evaluate_trajrate itself
        try:
            r = tf.func(t, h)
            got = f"{type(r).__name__} {r!r:.80}"
        except Exception:   # pragma: no cover - the function is not deterministic
            got = type(exc).__name__
        return NavlabError(f"at t = {t:.12g} s: the trajectory function must return two "
                           f"3-vectors (omg_LB_B_a, v_EB_B_d_a), got {got}", file=tf.path)
    if tf.map_error is not None:
        err = tf.map_error(exc, t, h)
        if err is not None:
            return err
        return None
    line = _user_line(exc, tf.path) if tf.path is not None else None
    what = _exc_text(exc) if isinstance(exc, SystemExit) else f"raised {_exc_text(exc)}"
    return NavlabError(f"at t = {t:.12g} s, h = {h:.6g} s: trajrate(t, h) {what}",
                       file=_where(tf), line=line)


def _check3(x) -> str | None:
    """Why ``x`` is not a 3-vector ((3,), (3, 1), (1, 3) or a list of 3 numbers), or None."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        return f"is not a vector of 3 numbers ({type(x).__name__}: {exc})"
    if a.shape not in ((3,), (3, 1), (1, 3)):
        return f"has shape {a.shape} ({type(x).__name__}), expected (3,) or (3, 1)"
    return None


def _stack(tf: TrajrateFunc, values: list, name: str, t: list, h: list) -> np.ndarray:
    """(N, 3) float array of the returned vectors, or one NavlabError at the first bad one."""
    n = len(values)
    arr = None
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError):
        pass
    if arr is not None and arr.shape in ((n, 3), (n, 3, 1), (n, 1, 3)):
        arr = arr.reshape(n, 3)
    else:
        rows = []
        for k, x in enumerate(values):
            why = _check3(x)
            if why is not None:
                raise NavlabError(f"at t = {t[k]:.12g} s: {name} {why}", file=_where(tf))
            rows.append(np.asarray(x, dtype=float).reshape(3))
        arr = np.array(rows).reshape(n, 3)
    return _check_finite(tf, arr, name, t, h)


#: Largest |component| of the rates a trajectory may have: what the simulated IMU can measure
#: (the IMU definition's physical ranges, navlab.sensors.imu: 2000 deg/s, 50 g); (limit, unit,
#: text).
RATE_LIMITS = {
    "omg_LB_B_a": (registry.imu().part_limit("gyro").high, "rad/s", "2000 deg/s"),
    "v_EB_B_d_a": (registry.imu().part_limit("acc").high, "m/s^2", "50 g"),
}


def _check_finite(tf: TrajrateFunc, arr: np.ndarray, name: str, t: list, h: list) -> np.ndarray:
    """``arr`` (N, 3) if all finite and within RATE_LIMITS, else a NavlabError at the first bad
    row naming the time and the value."""
    limit, unit, text = RATE_LIMITS[name]
    if np.isfinite(arr).all() and (arr.size == 0 or np.abs(arr).max() <= limit):
        return arr                          # the common case, checked over the whole array
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        raise NavlabError(f"at t = {t[k]:.12g} s, h = {h[k]:.6g} s: {name} is not finite: "
                          f"{arr[k].tolist()}", file=_where(tf))
    big = np.abs(arr).max(axis=1) > limit
    if big.any():
        k = int(np.argmax(big))
        raise NavlabError(f"at t = {t[k]:.12g} s, h = {h[k]:.6g} s: {name} = {arr[k].tolist()} "
                          f"{unit} is beyond {text} ({limit:.4g} {unit}) on an axis, more than the "
                          "IMU could measure (docs/data-files.md, Physical ranges): a wrong unit "
                          "(degrees instead of radians?) or a bug in the function", file=_where(tf))
    return arr


#: chunks shorter than this are evaluated step by step (the lanes cost ~0.1 ms per chunk)
LANES_MIN_STEPS = 64
#: steps of every chunk whose lane results are compared with a per-step call, bit for bit
CHECK_STEPS = 8


def evaluate_trajrate(func, t, h) -> tuple[np.ndarray, np.ndarray]:
    """Evaluate the trajectory function for every step.

    Parameters
    ----------
    func : TrajrateFunc (from load_trajrate) or any callable (t, h) -> (omg_LB_B_a, v_EB_B_d_a).
    t : (N,) step start times, s.
    h : step length(s), s: a scalar or (N,).

    Returns
    -------
    omg_LB_B_a : (N, 3) rad/s, average angular rate of B relative to L over [t, t+h], in B.
    v_EB_B_d_a : (N, 3) m/s^2, average time derivative of v_EB_B over [t, t+h], in B.

    Each result must be a 3-vector (shape (3,), (3, 1) or a list/tuple of 3) of finite numbers;
    an exception in the function, a wrong shape or a NaN is one NavlabError naming the file (and
    line), the time t and the problem.  A function with a lane evaluator (``func.lanes``) is
    evaluated for all steps at once, with the same results bit for bit (a few steps of every
    call are compared with per-step calls); where the lanes cannot, step by step.
    """
    tf = func if isinstance(func, TrajrateFunc) else TrajrateFunc(
        func, None, "callable", getattr(func, "__name__", "trajrate"))
    t_arr = np.asarray(t, dtype=float).reshape(-1)
    h_arr = np.broadcast_to(np.asarray(h, dtype=float), t_arr.shape)
    if tf.lanes is not None and len(t_arr) >= LANES_MIN_STEPS:
        res = _by_lanes(tf, t_arr, h if np.ndim(h) == 0 else h_arr)
        if res is not None:
            return tuple(_check_finite(tf, arr, name, t_arr, h_arr)
                         for arr, name in zip(res, OUTPUT_NAMES))
    return _step_by_step(tf, t_arr.tolist(), h_arr.tolist())


def _by_lanes(tf: TrajrateFunc, t: np.ndarray, h):
    """The lane evaluation of all steps, checked at CHECK_STEPS steps against the per-step
    call; None where the lanes cannot (Fallback), or when a per-step call of the checked steps
    fails (the step-by-step evaluation then reports it).  A check that disagrees is a bug in
    navlab: a warning, and this function is evaluated step by step from then on."""
    from navlab.simulator.lanes import Fallback
    try:
        omg, vd = tf.lanes(t, h)
    except Fallback:
        return None
    k = np.unique(np.linspace(0, len(t) - 1, CHECK_STEPS).round().astype(np.int64))
    hk = np.broadcast_to(np.asarray(h, dtype=float), t.shape)[k]
    try:
        ref = _step_by_step(tf, t[k].tolist(), hk.tolist())
    except Exception:  # noqa: BLE001 - the step-by-step evaluation reports it
        return None
    for got, want, name in zip((omg, vd), ref, OUTPUT_NAMES):
        if not np.array_equal(got[k].view(np.uint64), np.ascontiguousarray(want).view(np.uint64)):
            from navlab.core.errors import warn
            tf.lanes = None
            warn(f"{_where(tf)}: the evaluation of {name} for many steps at once differs from "
                 "the per-step call (a navlab bug, please report it); evaluating step by step",
                 file=tf.path)
            return None
    return omg, vd


def _step_by_step(tf: TrajrateFunc, tl: list, hl: list) -> tuple[np.ndarray, np.ndarray]:
    """The function called once per step at the times ``tl`` with the steps ``hl`` (lists of
    floats [s]): checked (N, 3) arrays (evaluate_trajrate's errors)."""
    f = tf.func
    omg, vd = [], []
    add_o, add_v = omg.append, vd.append
    ti = hi = None
    nd = np.ndarray
    try:
        if tf.kind == "matlab":             # results are fresh 3-tuples, shape-checked already
            ext_o, ext_v = omg.extend, vd.extend
            for ti, hi in zip(tl, hl):
                o, v = f(ti, hi)
                ext_o(o)
                ext_v(v)
        else:
            for ti, hi in zip(tl, hl):
                o, v = f(ti, hi)
                # copy mutable results: a function may return the same buffer every call
                if type(o) is nd or type(o) is list:
                    o = o.tolist() if type(o) is nd else list(o)
                if type(v) is nd or type(v) is list:
                    v = v.tolist() if type(v) is nd else list(v)
                add_o(o)
                add_v(v)
    except (Exception, SystemExit) as exc:      # not KeyboardInterrupt: Ctrl-C stays Ctrl-C
        err = _call_error(tf, exc, ti, hi, own_frame=exc.__traceback__.tb_next is None)
        if err is None:
            raise
        raise err from exc
    if tf.kind == "matlab":
        return tuple(_check_finite(tf, np.array(x, dtype=float).reshape(len(tl), 3), name, tl, hl)
                     for x, name in ((omg, OUTPUT_NAMES[0]), (vd, OUTPUT_NAMES[1])))
    return (_stack(tf, omg, OUTPUT_NAMES[0], tl, hl), _stack(tf, vd, OUTPUT_NAMES[1], tl, hl))
