"""The trajectory function evaluated for many steps at once (navlab.simulator.lanes): bit for bit
the per-step results, for the guide's Trajrate.m, the template trajrate.py, the test fixtures'
trajectories and random programs; a function or chunk the lanes cannot reproduce is evaluated
step by step (same results, same error messages)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navlab.core.errors import NavlabError, NavlabWarning
from navlab.simulator import trajrate as TR
from navlab.simulator.lanes import Fallback
from navlab.simulator.trajrate import evaluate_trajrate, load_trajrate

ROOT = Path(__file__).resolve().parents[1]
LEGACY = ROOT / "tests" / "data" / "legacy"
#: a grid that crosses the guide's acceleration interval and sign changes of t
T_GRID = np.concatenate([np.arange(-3.0, 3.0, 0.05), np.arange(95.0, 115.0, 0.1)])


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def step_by_step(tf, t, h):
    """navlab's per-step evaluation (checked: finite, within the IMU's ranges)."""
    t = np.asarray(t, float)
    return TR._step_by_step(tf, t.tolist(), np.broadcast_to(h, t.shape).tolist())


def raw_per_step(tf, t, h):
    """The function called once per step, its values as the per-step path converts them
    (np.array(..., dtype=float)), without navlab's range checks."""
    t = np.asarray(t, float)
    out = ([], [])
    for ti, hi in zip(t.tolist(), np.broadcast_to(h, t.shape).tolist()):
        r = tf.func(ti, hi)
        for o, x in zip(out, r):
            o.append(np.asarray(x, dtype=float).reshape(3))
    return np.array(out[0]), np.array(out[1])


def assert_lanes_exact(tf, t=T_GRID, h=0.01):
    """The lane evaluator exists, does not fall back, and gives the per-step bits."""
    assert tf.lanes is not None, "expected a lane evaluator"
    omg, vd = tf.lanes(np.asarray(t, float), h)
    ref = raw_per_step(tf, t, h)
    np.testing.assert_array_equal(bits(omg), bits(ref[0]))
    np.testing.assert_array_equal(bits(vd), bits(ref[1]))


def load(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    return load_trajrate(tmp_path)


# --- the trajectories navlab ships and the tests use --------------------------------------------
def _fixture_sources():
    from test_gyrocompass import STATIC
    from test_imu_lag import DRIVE
    from test_matlab import GUIDE_LINES
    from test_sim_run import TRAJRATE_PY
    from test_trajrate import GUIDE_M, GUIDE_PY
    return {
        "workdir-2003/Trajrate.m": ("Trajrate.m", (LEGACY / "workdir-2003" / "Trajrate.m")
                                    .read_bytes().decode("latin-1")),
        "appendix-e fragment": ("Trajrate.m", (LEGACY / "appendix-e" / "Trajrate_fragment.m")
                                .read_text(encoding="latin-1")),
        "template trajrate.py": ("trajrate.py", (ROOT / "navlab" / "templates" / "trajrate.py")
                                 .read_text()),
        "test_trajrate GUIDE_M": ("Trajrate.m", GUIDE_M),
        "test_trajrate GUIDE_PY": ("trajrate.py", GUIDE_PY),
        "test_matlab GUIDE_LINES": ("Trajrate.m", GUIDE_LINES),
        "test_sim_run TRAJRATE_PY": ("trajrate.py", TRAJRATE_PY),
        "test_imu_lag DRIVE": ("trajrate.py", DRIVE),
        "test_gyrocompass STATIC": ("trajrate.py", STATIC),
        "test_gyrocompass step": ("trajrate.py", "def trajrate(t, h):\n    return (0.0, 0.0, 0.0), "
                                  "((0.5, 0.0, 0.0) if t >= 30 else (0.0, 0.0, 0.0))\n"),
    }


@pytest.mark.parametrize("key", sorted(_fixture_sources()))
def test_fixture_trajectories_are_exact(tmp_path, key):
    name, text = _fixture_sources()[key]
    tf = load(tmp_path, name, text)
    for t, h in ((T_GRID, 0.01), (T_GRID + 27.0, 0.5), (np.arange(0.0, 600.0, 0.25), 0.25)):
        assert_lanes_exact(tf, t, h)
    h_each = np.linspace(0.01, 0.3, len(T_GRID))
    assert_lanes_exact(tf, T_GRID, h_each)


def test_dvl_study_example_imports_the_template(tmp_path):
    """examples/dvl_trade_study/trajrate.py imports the template's function: its own source is
    analysed (and checked against its byte code)."""
    tf = load(tmp_path, "trajrate.py", (ROOT / "examples" / "dvl_trade_study" / "trajrate.py")
              .read_text())
    assert_lanes_exact(tf)


def test_lanes_are_used_and_faster_path_gives_the_same_run(tmp_path, monkeypatch):
    """The template working directory and the guide's 2003 one simulate to the same bytes with
    the lanes and step by step (every data file and every store variable)."""
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    from legacy_fixtures import legacy_workdir
    calls = []
    real = TR._by_lanes
    monkeypatch.setattr(TR, "_by_lanes", lambda *a: calls.append(1) or real(*a))
    new_workdir("sim", tmp_path / "a")
    dirs = {"template": tmp_path / "a", "legacy": legacy_workdir(tmp_path / "b")}
    outputs = {}
    for key, wd in dirs.items():
        run_simulator(wd, quiet=True, plot=False)
        outputs[key] = _data_bytes(wd)
    assert calls, "the lanes were not used"
    monkeypatch.setattr(TR, "LANES_MIN_STEPS", 10 ** 12)
    for key, wd in dirs.items():
        run_simulator(wd, quiet=True, plot=False)
        assert _data_bytes(wd) == outputs[key], key


def _data_bytes(wd: Path) -> dict:
    out = {}
    for p in sorted((wd / "data").rglob("*")):
        if p.is_file() and p.name not in ("navlab_run.json", "index.json") \
                and "sim_ini_used" not in p.parts:
            out[str(p.relative_to(wd))] = p.read_bytes()
    return out


# --- the Matlab subset ------------------------------------------------------------------------
M_PROGRAMS = {
    "if elseif else": """
if t < -1, a = 1; elseif t < 1, a = 2*t; else a = t^2; end
omg_LB_B_a = [a, -a, abs(t)]; v_EB_B_d_a = [sign(t); floor(t); mod(t, 0.7)];""",
    "variable defined in one branch only, used in it": """
x = 0.5;
if t > 0, y = sqrt(t); x = y + 1; end
omg_LB_B_a = [x, x*x, 0];""",
    "nested ifs and short-circuit": """
if t > -2 && (t < 2 || t > 100)
  if t >= 0 | h > 1, c = 1; else c = -1; end
else
  c = 0;
end
omg_LB_B_a = [c, c*t, ~c]; v_EB_B_d_a = [t > 0 & t < 1; t ~= 0; (t >= 1) + (t >= 2)];""",
    "return inside a lane-dependent branch": """
omg_LB_B_a = [1 2 3];
if t > 0, return; end
omg_LB_B_a = [t 2*t 3*t];""",
    "for loop with break and continue": """
s = 0;
for k = 1:6
  if k == 2, continue; end
  if t > k, break; end
  s = s + k * t;
end
omg_LB_B_a = [s, k, 0];""",
    "loop over matrix columns": """
m = [1 2 3; t 2*t 3*t];
s = 0;
for c = m, s = s + c(1) * c(2); end
omg_LB_B_a = [s; m(2, 3); m(4)];""",
    "matrix product and transpose": """
R = [cos(t) -sin(t) 0; sin(t) cos(t) 0; 0 0 1];
v = [0.1; 0.2; h];
omg_LB_B_a = R * v; v_EB_B_d_a = (v' * R')';""",
    "indexed assignment and growth": """
w = zeros(3, 1); w(2) = t; w(3) = exp(-t*t);
q(4) = 2; q(1) = t;
omg_LB_B_a = w; v_EB_B_d_a = [q(1), q(4), max([t, 0.5, -t])];""",
    "functions": """
omg_LB_B_a = [atan2(t, 1 + h), rem(t, 0.3), round(2.5*t)];
v_EB_B_d_a = [fix(t), ceil(t), min(t, 0.25)];""",
    "deg only and scalar expansion": """
omg_LB_B_a_deg = 2 * [1, t, t .^ 2] + 1;""",
    "ranges": """
r = 0:0.5:2;
omg_LB_B_a = [r(2) * t, r(5), r(1)];""",
    "the guide's acceleration with && and deg": """
if t >= 100 && t < 110, v_EB_B_d_a = [0.21,0,0]'; end
omg_LB_B_a = rad([0, 7*sin(0.17*2*pi*t), 0]');""",
}

@pytest.mark.parametrize("key", sorted(M_PROGRAMS))
def test_matlab_features_are_exact(tmp_path, key):
    tf = load(tmp_path, "Trajrate.m", M_PROGRAMS[key])
    assert_lanes_exact(tf)
    assert_lanes_exact(tf, T_GRID, np.linspace(0.5, 2.0, len(T_GRID)))


@pytest.mark.parametrize("text", [
    "k = floor(abs(t)) + 1; v = [1 2 3 4 5 6 7 8 9]; omg_LB_B_a = [v(k), 0, 0];",   # lane index
    "s = 0; for k = 1:floor(abs(t)), s = s + k; end; omg_LB_B_a = [s 0 0];",        # lane range
    "if t > 0, x = [1 2 3]; else x = 1; end; omg_LB_B_a = x * [1 1 1];",           # structure
])
def test_matlab_lane_dependent_structure_falls_back_exactly(tmp_path, text):
    tf = load(tmp_path, "Trajrate.m", text)
    with pytest.raises(Fallback):
        tf.lanes(T_GRID, 0.01)
    _compare_with_per_step(tf, T_GRID, 0.01)


@pytest.mark.parametrize("name, text", [
    ("Trajrate.m", "if t > 1.5, x = 1/(t - t); end"),
    ("Trajrate.m", "if t > 100.2, omg_LB_B_a = [1 2]; end"),
    ("Trajrate.m", "v_EB_B_d_a = [0, 0, log(t - 96)];"),
    ("Trajrate.m", "if t > 99, omg_LB_B_a = [0 0 NaN]; end"),
    ("trajrate.py", "import math\ndef trajrate(t, h):\n    return (0, 0, 1 / (t - 100)), (0, 0, 0)\n"),
    ("trajrate.py", "def trajrate(t, h):\n    if t > 101:\n        raise ValueError('late')\n"
                    "    return (0, 0, 0), (0, 0, 0)\n"),
    ("trajrate.py", "def trajrate(t, h):\n    return (0, 0, 0), (0, 0, 1e9 if t > 100 else 0)\n"),
])
def test_errors_are_those_of_the_per_step_calls(tmp_path, name, text):
    tf = load(tmp_path, name, text)
    assert tf.lanes is not None
    with pytest.raises(NavlabError) as per_step:
        step_by_step(tf, T_GRID, 0.01)
    with pytest.raises(NavlabError) as got:
        evaluate_trajrate(tf, T_GRID, 0.01)
    assert str(got.value) == str(per_step.value)


# --- the Python subset ------------------------------------------------------------------------
PY_PROGRAMS = {
    "arithmetic and math": """
import math
K = 0.5
PAIR = (1.5, -2)
def trajrate(t, h):
    a = K * t ** 2 - PAIR[1] / (1 + t * t)
    b = math.hypot(t, h) % 0.7 + math.floor(t) // 2
    c = abs(-t) + max(t, 0.5) + min(1.0, t, 2.0) + float(h)
    return (a, b, c), [round(t, 1), int(3.7), math.copysign(1.0, t)]
""",
    "branches, chained comparisons, and/or": """
def trajrate(t, h):
    if t < -1:
        x = -1.0
    elif -1 <= t < 1 and h < 1:
        x = t
    else:
        x = 1.0
    y = t > 0 or h > 0.4
    z = (t if t > 0 else -t) or 2.5
    return (x, float(y), z), (0.0, not y, 0 < t <= 100)
""",
    "augmented assignment, loops and comprehensions": """
import math
def trajrate(t, h):
    s = 0.0
    for k in range(5):
        if k == 1:
            continue
        if t > k:
            break
        s += k * t
    w = tuple(math.radians(x) for x in (1.0, t, s))
    return w, [sum(v * 2 for v in (t, h)), len(w), max([t, -t])]
""",
    "early return and tuples": """
def trajrate(t, h):
    base = (0.0, 0.0, 0.0)
    if t > 100:
        return base, (1.0, 0.0, 0.0)
    out = base[:2] + (t,)
    a, b = out[2], [0.0] * 2
    return out, [a] + b
""",
}


@pytest.mark.parametrize("key", sorted(PY_PROGRAMS))
def test_python_subset_is_exact(tmp_path, key):
    tf = load(tmp_path, "trajrate.py", PY_PROGRAMS[key])
    assert_lanes_exact(tf)
    assert_lanes_exact(tf, T_GRID, np.linspace(0.2, 0.6, len(T_GRID)))


@pytest.mark.parametrize("text", [
    "import numpy as np\ndef trajrate(t, h):\n    return np.zeros(3), np.array([t, 0, 0])\n",
    "OUT = [0.0, 0.0, 0.0]\ndef trajrate(t, h):\n    OUT[2] = t\n    return OUT, OUT\n",
    "def helper(t):\n    return t\ndef trajrate(t, h):\n    return (helper(t), 0, 0), (0, 0, 0)\n",
    "def make(k):\n    def trajrate(t, h):\n        return (k, 0, 0), (0, 0, 0)\n    return trajrate\n"
    "trajrate = make(2.0)\n",
    "def trajrate(t, h=0.1):\n    return (t, 0, 0), (0, 0, 0)\n",
    "def trajrate(t, h):\n    while t > 0:\n        t -= 1\n    return (t, 0, 0), (0, 0, 0)\n",
])
def test_functions_outside_the_subset_are_called_per_step(tmp_path, text):
    """Refused when the file is loaded, or (a call of something not in the subset, found only
    when the name is looked up) by every chunk."""
    tf = load(tmp_path, "trajrate.py", text)
    if tf.lanes is not None:
        with pytest.raises(Fallback):
            tf.lanes(T_GRID, 0.01)
    _compare_with_per_step(tf, T_GRID, 0.01)


@pytest.mark.parametrize("text", [
    "def trajrate(t, h):\n    return (max(t, 0), 0, 0), (0, 0, 0)\n",          # int or float
    "def trajrate(t, h):\n    x = 1 if t > 0 else 1.0\n    return (x, 0, 0), (0, 0, 0)\n",
    "def trajrate(t, h):\n    if t > 0:\n        y = t\n    return (y, 0, 0), (0, 0, 0)\n",
    "def trajrate(t, h):\n    return ((t > 0) + (t > 1), 0, 0), (0, 0, 0)\n",
])
def test_python_lane_dependent_types_fall_back(tmp_path, text):
    tf = load(tmp_path, "trajrate.py", text)
    with pytest.raises(Fallback):
        tf.lanes(T_GRID, 0.01)
    _compare_with_per_step(tf, T_GRID, 0.01)


def test_state_kept_between_calls_is_not_lanes(tmp_path):
    tf = load(tmp_path, "trajrate.py", "N = 0\ndef trajrate(t, h):\n    global N\n    N += 1\n"
                                       "    return (N / 1000, 0, 0), (0, 0, 0)\n")
    assert tf.lanes is None
    omg, _ = evaluate_trajrate(tf, T_GRID, 0.01)
    np.testing.assert_array_equal(omg[:, 0], np.arange(1, len(T_GRID) + 1) / 1000)


def test_random_numbers_are_not_lanes(tmp_path):
    tf = load(tmp_path, "trajrate.py", "import random\ndef trajrate(t, h):\n"
                                       "    return (random.random(), 0, 0), (0, 0, 0)\n")
    with pytest.raises(Fallback):
        tf.lanes(T_GRID, 0.01)


def test_globals_are_read_at_every_call(tmp_path):
    tf = load(tmp_path, "trajrate.py", "RATE = 0.1\ndef trajrate(t, h):\n"
                                       "    return (RATE * t, 0, 0), (0, 0, 0)\n")
    assert_lanes_exact(tf)
    tf.func.__globals__["RATE"] = 0.25
    assert_lanes_exact(tf)
    assert evaluate_trajrate(tf, T_GRID, 0.01)[0][5, 0] == 0.25 * T_GRID[5]


def test_a_disagreeing_lane_evaluation_warns_and_uses_the_per_step_results(tmp_path):
    tf = load(tmp_path, "trajrate.py", "def trajrate(t, h):\n    return (t / 1000, 0, 0), (0, 0, 0)\n")
    real = tf.lanes
    tf.lanes = lambda t, h: tuple(a + 1e-12 for a in real(t, h))
    with pytest.warns(NavlabWarning, match="differs from the per-step call"):
        got = evaluate_trajrate(tf, T_GRID, 0.01)
    ref = step_by_step(tf, T_GRID, 0.01)
    np.testing.assert_array_equal(bits(got[0]), bits(ref[0]))
    assert tf.lanes is None


# --- random programs (hypothesis) ---------------------------------------------------------------
def _m_program(exprs, conds):
    from test_matlab import render
    e = [render(x, []) for x in exprs]
    c = [render(x, []) for x in conds]
    return (f"a = {e[0]};\n"
            f"if {c[0]}, b = {e[1]}; elseif {c[1]}, b = a * 2; else b = {e[2]}; end\n"
            f"omg_LB_B_a = [a, b, {e[3]}]';\n"
            f"v_EB_B_d_a = [b - a; t; {e[0]} * h];\n")


def _m_strategies():
    from test_matlab import expressions
    return st.lists(expressions, min_size=4, max_size=4), st.lists(expressions, min_size=2,
                                                                      max_size=2)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(*_m_strategies(), st.sampled_from([0.01, 0.5, 2.0]))
def test_random_matlab_programs_match_the_per_step_calls(tmp_path_factory, exprs, conds, h):
    from navlab.simulator.matlab import compile_matlab
    from navlab.simulator.matlab.vector import MatlabLanes
    mf = compile_matlab(_m_program(exprs, conds), "random.m")
    tf = TR.TrajrateFunc(mf.raw, None, "matlab", "random", mf.map_error,
                         MatlabLanes(mf.program, mf.compiler))
    t = np.linspace(-4.0, 4.0, 81)
    _compare_with_per_step(tf, t, h)


_PY_OPS = ["+", "-", "*", "/", "**", "%", "//", "<", "<=", ">", "==", "!=", "and", "or"]
py_leaves = st.sampled_from(["t", "h", "2.0", "0.5", "3", "0", "1.5", "True", "K", "-1"])


def _py_extend(children):
    return st.one_of(
        st.tuples(st.just("bin"), st.sampled_from(_PY_OPS), children, children),
        st.tuples(st.just("un"), st.sampled_from(["-", "not ", "+"]), children),
        st.tuples(st.just("call"), st.sampled_from(["math.sin", "math.sqrt", "abs", "float",
                                                    "math.exp", "round"]), children),
        st.tuples(st.just("if"), children, children, children))


def _py_render(node):
    if isinstance(node, str):
        return node
    kind = node[0]
    if kind == "bin":
        return f"({_py_render(node[2])} {node[1]} {_py_render(node[3])})"
    if kind == "un":
        return f"({node[1]}{_py_render(node[2])})"
    if kind == "call":
        return f"{node[1]}({_py_render(node[2])})"
    return f"({_py_render(node[1])} if {_py_render(node[2])} else {_py_render(node[3])})"


py_expressions = st.recursive(py_leaves, _py_extend, max_leaves=10)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(py_expressions, min_size=4, max_size=4), py_expressions,
       st.sampled_from([0.01, 0.5]))
def test_random_python_functions_match_the_per_step_calls(exprs, cond, h):
    e = [_py_render(x) for x in exprs]
    src = ("import math\nK = 0.25\n\ndef trajrate(t, h):\n"
           f"    a = {e[0]}\n"
           f"    if {_py_render(cond)}:\n        b = {e[1]}\n    else:\n        b = a\n"
           f"    return (a, b, {e[2]}), [{e[3]}, t, 0.0]\n")
    import types
    from navlab.simulator.pyvector import python_lanes
    mod = types.ModuleType("random_trajrate")
    code = compile(src, "random_trajrate.py", "exec")
    exec(code, mod.__dict__)
    lanes = python_lanes(mod.trajrate, src, "random_trajrate.py")
    assert lanes is not None, src
    tf = TR.TrajrateFunc(mod.trajrate, None, "python", "random", lanes=lanes)
    _compare_with_per_step(tf, np.linspace(-4.0, 4.0, 81), h)


def _compare_with_per_step(tf, t, h):
    """Lanes (when they do not fall back) equal the per-step calls; evaluate_trajrate gives the
    per-step results or the per-step error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", NavlabWarning)
        try:
            raw = raw_per_step(tf, t, h)
        except Exception:  # noqa: BLE001 - an error on some step: no values to compare
            raw = None
        try:
            lanes = tf.lanes(t, h) if tf.lanes is not None else None
        except Fallback:
            lanes = None
        if lanes is not None:
            assert raw is not None, "lanes gave values where a per-step call fails"
            for g, r in zip(lanes, raw):
                np.testing.assert_array_equal(bits(g), bits(r))
        try:
            ref = step_by_step(tf, t, h)
        except NavlabError as exc:
            with pytest.raises(NavlabError) as got:
                evaluate_trajrate(tf, t, h)
            assert str(got.value) == str(exc)
            return
        for g, r in zip(evaluate_trajrate(tf, t, h), ref):
            np.testing.assert_array_equal(bits(g), bits(r))


def test_math_is_not_numpy():
    """The lanes call the per-step functions themselves (math.sin on each double), never numpy's
    versions, which may differ in the last bit."""
    import inspect
    from navlab.simulator import pyvector
    from navlab.simulator.matlab import vector
    for mod in (pyvector, vector):
        src = inspect.getsource(mod)
        for f in ("np.sin", "np.cos", "np.exp", "np.log", "np.power", "np.arctan"):
            assert f not in src, (mod.__name__, f)
    assert math.sin(0.5) == math.sin(0.5)
