"""Tests of navlab.simulator.trajrate: finding, loading and evaluating the trajectory description."""

from __future__ import annotations

import time

import numpy as np
import pytest

from navlab.core.errors import ConfigError, NavlabError
from navlab.simulator.matlab import MatlabSyntaxError
from navlab.simulator.trajrate import TrajrateFunc, evaluate_trajrate, load_trajrate

GUIDE_M = """\
function [omg_LB_B_a, v_EB_B_d_a] = Trajrate(t, h)
omg_LB_B_a_deg = [0 , 7*sin(0.17*2*pi*t) , 0 ]'; % oscillate in pitch
if t >= 100 & t < 110, v_EB_B_d_a = [0.21,0,0]'; end; % accelerate
% Converts the angular rate in deg/s to radians/s
omg_LB_B_a=rad(omg_LB_B_a_deg);
"""

GUIDE_PY = """\
import math


def trajrate(t, h):
    omg_LB_B_a = (0.0, math.radians(7 * math.sin(0.17 * 2 * math.pi * t)), 0.0)
    v_EB_B_d_a = (0.21, 0.0, 0.0) if 100 <= t < 110 else (0.0, 0.0, 0.0)
    return omg_LB_B_a, v_EB_B_d_a
"""


def guide_numpy(t):
    """The guide's example by hand, vectorised: (N, 3) rad/s and m/s^2."""
    t = np.asarray(t, dtype=float)
    omg = np.zeros((t.size, 3))
    omg[:, 1] = np.deg2rad(7 * np.sin(0.17 * 2 * np.pi * t))
    vd = np.zeros((t.size, 3))
    vd[(t >= 100) & (t < 110), 0] = 0.21
    return omg, vd


def write(folder, name, text):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_text(text)
    return folder / name


# ------------------------------------------------------------------------------------------------
# Finding the file
# ------------------------------------------------------------------------------------------------
def test_python_file(tmp_path):
    write(tmp_path, "trajrate.py", GUIDE_PY)
    tf = load_trajrate(tmp_path)
    assert tf.kind == "python" and tf.description == "trajrate.py"


def test_legacy_m_file_any_case(tmp_path):
    write(tmp_path, "TRAJRATE.M", GUIDE_M)
    tf = load_trajrate(tmp_path)
    assert tf.kind == "matlab" and tf.path.name == "TRAJRATE.M"
    assert "TRAJRATE.M" in tf.description


def test_both_present_uses_python_and_says_so(tmp_path):
    write(tmp_path, "trajrate.py", GUIDE_PY)
    write(tmp_path, "Trajrate.m", "this would not even parse {")
    tf = load_trajrate(tmp_path)
    assert tf.kind == "python"
    assert tf.description == "trajrate.py (Trajrate.m is also present and is ignored)"


def test_neither_present_tells_what_to_do(tmp_path):
    with pytest.raises(ConfigError) as info:
        load_trajrate(tmp_path)
    msg = str(info.value)
    assert "trajrate.py" in msg and "Trajrate.m" in msg and "navlab-new sim DIR" in msg


def test_m_syntax_error_at_load(tmp_path):
    write(tmp_path, "Trajrate.m", "x = 1;\nwhile x < 2\nx = 2;\nend\n")
    with pytest.raises(MatlabSyntaxError, match=r"Trajrate.m:2:1: unsupported construct 'while'"):
        load_trajrate(tmp_path)


def test_py_syntax_error_and_missing_function(tmp_path):
    write(tmp_path / "a", "trajrate.py", "def trajrate(t, h):\n    return (1, 2\n")
    with pytest.raises(NavlabError, match=r"trajrate.py:2: syntax error"):
        load_trajrate(tmp_path / "a")
    write(tmp_path / "b", "trajrate.py", "def other(t, h):\n    pass\n")
    with pytest.raises(ConfigError, match="def trajrate"):
        load_trajrate(tmp_path / "b")
    write(tmp_path / "c", "trajrate.py", "import math\nx = 1 / 0\n")
    with pytest.raises(NavlabError, match=r"trajrate.py:2: error while loading.*ZeroDivisionError"):
        load_trajrate(tmp_path / "c")


# ------------------------------------------------------------------------------------------------
# Values
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, text", [("Trajrate.m", GUIDE_M), ("trajrate.py", GUIDE_PY)])
def test_guide_example_both_forms(tmp_path, name, text):
    write(tmp_path, name, text)
    tf = load_trajrate(tmp_path)
    t = np.array([0.0, 50.0, 99.99, 100.0, 105.0, 109.99, 110.0, 120.0])
    omg, vd = evaluate_trajrate(tf, t, 0.01)
    omg_ref, vd_ref = guide_numpy(t)
    assert omg.shape == vd.shape == (t.size, 3) and omg.dtype == np.float64
    np.testing.assert_allclose(omg, omg_ref, rtol=1e-14, atol=1e-17)
    np.testing.assert_array_equal(vd, vd_ref)
    o1, v1 = tf(105.0, 0.01)
    np.testing.assert_array_equal(o1, omg[4])
    np.testing.assert_array_equal(v1, vd[4])


def test_accepted_shapes_and_variable_h(tmp_path):
    write(tmp_path, "trajrate.py", """\
import numpy as np
def trajrate(t, h):
    k = int(t) % 3
    if k == 0:
        return np.array([t, h, 0.0]), [1, 2, 3]
    if k == 1:
        return np.array([[t], [h], [0.0]]), (1.0, 2.0, 3.0)
    return [t, h, 0], np.array([1.0, 2.0, 3.0])
""")
    t = np.arange(7.0)
    h = np.linspace(0.1, 0.7, 7)
    omg, vd = evaluate_trajrate(load_trajrate(tmp_path), t, h)
    np.testing.assert_array_equal(omg, np.column_stack([t, h, np.zeros(7)]))
    np.testing.assert_array_equal(vd, np.tile([1.0, 2.0, 3.0], (7, 1)))


def test_reused_output_buffer_is_copied(tmp_path):
    write(tmp_path, "trajrate.py", """\
import numpy as np
OUT = np.zeros(3)
VD = [0.0, 0.0, 0.0]
def trajrate(t, h):
    OUT[2] = t
    VD[0] = 2 * t
    return OUT, VD
""")
    omg, vd = evaluate_trajrate(load_trajrate(tmp_path), [1.0, 2.0, 3.0], 0.1)
    np.testing.assert_array_equal(omg[:, 2], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(vd[:, 0], [2.0, 4.0, 6.0])


def test_module_features_work(tmp_path):
    write(tmp_path, "manoeuvres.py", "RATE = 0.5\n")
    write(tmp_path, "trajrate.py", """\
from dataclasses import dataclass
from manoeuvres import RATE


@dataclass
class Turn:
    start: float
    rate: float


TURNS = [Turn(1.0, RATE)]


def trajrate(t, h):
    r = sum(turn.rate for turn in TURNS if t >= turn.start)
    return (0.0, 0.0, r), (0.0, 0.0, 0.0)
""")
    omg, _ = evaluate_trajrate(load_trajrate(tmp_path), [0.0, 2.0], 0.1)
    np.testing.assert_array_equal(omg[:, 2], [0.0, 0.5])


def test_plain_callable():
    omg, vd = evaluate_trajrate(lambda t, h: ((0, 0, t), (h, 0, 0)), [1.0, 2.0], 0.5)
    np.testing.assert_array_equal(omg[:, 2], [1.0, 2.0])
    np.testing.assert_array_equal(vd[:, 0], [0.5, 0.5])


# ------------------------------------------------------------------------------------------------
# Errors: one NavlabError naming file, line and t
# ------------------------------------------------------------------------------------------------
def test_exception_inside_user_function(tmp_path):
    p = write(tmp_path, "trajrate.py", """\
def helper(t):
    return 1.0 / (t - 3.0)


def trajrate(t, h):
    x = helper(t)
    return (0, 0, x), (0, 0, 0)
""")
    with pytest.raises(NavlabError) as info:
        evaluate_trajrate(load_trajrate(tmp_path), np.arange(6.0), 0.1)
    assert str(info.value) == (f"{p}:2: at t = 3 s, h = 0.1 s: trajrate(t, h) raised "
                               "ZeroDivisionError: float division by zero")


@pytest.mark.parametrize("body, what", [
    ("return (0, 0, 0, 0), (0, 0, 0)", "omg_LB_B_a has shape (4,)"),
    ("return (0, 0, 0), 0.0", "v_EB_B_d_a has shape ()"),
    ("return (0, 0, 0), np.zeros((3, 3))", "v_EB_B_d_a has shape (3, 3)"),
    ("return (0, 0, 0), ('a', 0, 0)", "v_EB_B_d_a is not a vector of 3 numbers"),
    ("return (0, float('nan'), 0), (0, 0, 0)", "omg_LB_B_a is not finite: [0.0, nan, 0.0]"),
    ("return (0, 0, 0), (0, 0, np.inf)", "v_EB_B_d_a is not finite"),
    ("return (0, 0, 0)", "must return two 3-vectors"),
])
def test_bad_results(tmp_path, body, what):
    write(tmp_path, "trajrate.py", "import numpy as np\n\ndef trajrate(t, h):\n"
                                   "    if t < 2:\n        return (0, 0, 0), (0, 0, 0)\n"
                                   f"    {body}\n")
    with pytest.raises(NavlabError) as info:
        evaluate_trajrate(load_trajrate(tmp_path), np.arange(5.0), 0.1)
    msg = str(info.value)
    assert str(tmp_path / "trajrate.py") in msg and "at t = 2 s" in msg and what in msg, msg


def test_m_runtime_error_names_line_and_t(tmp_path):
    p = write(tmp_path, "Trajrate.m", "% comment\nv = [1 2 3]';\nif t > 1.5\n"
                                      "  v_EB_B_d_a = v(t + 0.5);\nend\n")
    with pytest.raises(NavlabError) as info:
        evaluate_trajrate(load_trajrate(tmp_path), np.arange(0.0, 10.0, 0.5), 0.5)
    assert str(info.value).startswith(f"{p}:4: at t = 2 s, h = 0.5 s: ")
    assert "index into 'v' must be a positive integer, not 2.5" in str(info.value)


def test_m_output_shape_error_names_assignment_lines(tmp_path):
    p = write(tmp_path, "Trajrate.m", "v = [1 2 3]';\nif t > 1.5\n  v_EB_B_d_a = v(t);\nend\n")
    with pytest.raises(NavlabError) as info:
        evaluate_trajrate(load_trajrate(tmp_path), np.arange(5.0), 0.5)
    assert str(info.value) == (f"{p}:4: at t = 2 s, h = 0.5 s: at the end of the function "
                               "'v_EB_B_d_a' must be a 3-element vector, but it is 1x1 "
                               "(assigned on line 3)")


def test_m_nan_output_names_t(tmp_path):
    write(tmp_path, "Trajrate.m", "v_EB_B_d_a = [0 0 rem(1, t - 4)]';\n")
    with pytest.raises(NavlabError, match=r"at t = 4 s.*v_EB_B_d_a is not finite"):
        evaluate_trajrate(load_trajrate(tmp_path), np.arange(8.0), 0.1)


# ------------------------------------------------------------------------------------------------
# Speed: the simulator's budget is 2 s for 1 h at 100 Hz (360,000 steps)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, text", [("Trajrate.m", GUIDE_M), ("trajrate.py", GUIDE_PY)])
def test_calls_per_second(tmp_path, name, text):
    write(tmp_path, name, text)
    tf = load_trajrate(tmp_path)
    t = np.arange(36_000) * 0.01
    best = np.inf
    for _ in range(3):
        c0 = time.process_time()
        evaluate_trajrate(tf, t, 0.01)
        best = min(best, time.process_time() - c0)
    rate = t.size / best
    print(f"{name}: {rate:,.0f} calls/s")
    assert rate > 100_000           # measured about 650,000 calls/s on the development machine


def test_trajrate_func_is_the_contract_type(tmp_path):
    write(tmp_path, "trajrate.py", GUIDE_PY)
    assert isinstance(load_trajrate(tmp_path), TrajrateFunc)
