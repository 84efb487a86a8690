"""Tests of navlab.simulator.matlab: the Matlab subset of Trajrate.m files.

Oracles: Python's own arithmetic on a tree whose Matlab text is written with MathWorks' documented
operator precedence table; numpy / math versions written by hand; Matlab's documented behaviour of
mod, rem, round, colon and concatenation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navlab.core.errors import NavlabError
from navlab.simulator.matlab import (MatlabRuntimeError, MatlabSyntaxError, compile_matlab,
                                     load_matlab, run_matlab)

from legacy_fixtures import APPENDIX_E, WORKDIR_2003

GUIDE_LINES = """\
omg_LB_B_a_deg = [0 , 7*sin(0.17*2*pi*t) , 0 ]'; % oscillate in pitch
if t >= 100 & t < 110, v_EB_B_d_a = [0.21,0,0]'; end; % accelerate
% Converts the angular rate in deg/s to radians/s
omg_LB_B_a=rad(omg_LB_B_a_deg);
"""


def guide_numpy(t):
    """The guide's example written by hand with numpy (rad/s, m/s^2)."""
    omg = np.deg2rad(np.array([0.0, 7.0 * np.sin(0.17 * 2 * np.pi * t), 0.0]))
    vd = np.array([0.21, 0.0, 0.0]) if 100 <= t < 110 else np.zeros(3)
    return omg, vd


def ws(text, t=0.0, h=0.01):
    return run_matlab(text, t=t, h=h)


# ------------------------------------------------------------------------------------------------
# Random expressions: MathWorks precedence (higher binds tighter), all binary operators left-assoc.
# ------------------------------------------------------------------------------------------------
PREC = {"||": 1, "&&": 2, "|": 3, "&": 4, "==": 5, "~=": 5, "<": 5, "<=": 5, ">": 5, ">=": 5,
        "+": 7, "-": 7, "*": 8, "/": 8, ".*": 8, "./": 8, "^": 10, ".^": 10}
UNARY_PREC = 9          # unary + - ~ : below power, above * /
POSTFIX_PREC = 10       # transpose: same level as power


def _truth(x):
    if x != x:
        raise ValueError("NaN to logical")
    return x != 0


def py_eval(node, env):
    """Python value of a tree: the oracle."""
    kind = node[0]
    if kind == "num":
        return node[1]
    if kind == "var":
        return env[node[1]]
    if kind == "un":
        x = py_eval(node[2], env)
        return {"-": lambda: -x, "+": lambda: x, "~": lambda: float(not _truth(x)),
                "'": lambda: x}[node[1]]()
    op, a = node[1], py_eval(node[2], env)
    if op == "&&":
        return float(_truth(a) and _truth(py_eval(node[3], env)))
    if op == "||":
        return float(_truth(a) or _truth(py_eval(node[3], env)))
    b = py_eval(node[3], env)
    if op in ("+", "-"):
        return a + b if op == "+" else a - b
    if op in ("*", ".*"):
        return a * b
    if op in ("/", "./"):
        return a / b
    if op in ("^", ".^"):
        return math.pow(a, b)
    if op in ("&", "|"):
        ta, tb = _truth(a), _truth(b)
        return float(ta and tb) if op == "&" else float(ta or tb)
    return float({"==": a == b, "~=": a != b, "<": a < b, "<=": a <= b, ">": a > b,
                  ">=": a >= b}[op])


def render(node, parens):
    """Matlab text of a tree with the minimal parentheses implied by PREC (plus random extras)."""
    def prec(n):
        if n[0] in ("num", "var"):
            return 100
        if n[0] == "un":
            return POSTFIX_PREC if n[1] == "'" else UNARY_PREC
        return PREC[n[1]]

    def wrap(n, need):
        text = render(n, parens)
        extra = parens.pop() if parens else False
        return f"({text})" if need or extra else text

    kind = node[0]
    if kind == "num":
        return node[2]
    if kind == "var":
        return node[1]
    if kind == "un":
        if node[1] == "'":
            return wrap(node[2], prec(node[2]) < 100) + "'"
        return node[1] + wrap(node[2], prec(node[2]) < UNARY_PREC)
    op, a, b = node[1], node[2], node[3]
    p = PREC[op]
    if op in ("^", ".^"):
        left = wrap(a, prec(a) < p or (a[0] == "un" and a[1] != "'"))
        # the exponent may carry unary signs (MathWorks level 3), otherwise it is a primary
        if b[0] == "un" and b[1] != "'" and prec(b[2]) == 100:
            right = b[1] + wrap(b[2], False)
        else:
            right = wrap(b, prec(b) < 100)
        return f"{left}{op}{right}"
    left = wrap(a, prec(a) < p)
    right = wrap(b, prec(b) <= p)
    return f"{left} {op} {right}"


numbers = st.sampled_from([("num", 2.0, "2"), ("num", 0.5, "0.5"), ("num", 3.0, "3"),
                           ("num", 0.25, ".25"), ("num", 1.5, "1.5e0"), ("num", 0.0, "0"),
                           ("num", 1.0, "1"), ("num", 7.0, "7")])
leaves = st.one_of(numbers, st.sampled_from([("var", "t"), ("var", "h")]))
BINOPS = list(PREC)


def _extend(children):
    return st.one_of(
        st.tuples(st.just("bin"), st.sampled_from(BINOPS), children, children),
        st.tuples(st.just("un"), st.sampled_from(["-", "+", "~", "'"]), children))


expressions = st.recursive(leaves, _extend, max_leaves=12)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(expressions, st.lists(st.booleans(), max_size=40),
       st.floats(-5, 5, allow_nan=False), st.sampled_from([0.01, 0.5, 2.0]))
def test_random_scalar_expressions_match_python(tree, parens, t, h):
    text = "x = " + render(tree, list(parens)) + ";"
    try:
        expected = py_eval(tree, {"t": t, "h": h})
    except (ZeroDivisionError, ValueError, OverflowError):
        with pytest.raises(MatlabRuntimeError):
            ws(text, t=t, h=h)
        return
    got = ws(text, t=t, h=h)["x"]
    assert got == expected or (math.isnan(got) and math.isnan(expected)), text


def shunting_yard_tree(operands, ops):
    """Oracle for a flat sequence ``u1 x1 op1 u2 x2 op2 ...`` (u: prefix unary operators):
    Dijkstra's shunting-yard with the MathWorks table (unary + - ~ between power and * /; binary
    operators left-associative; a sign right after ^ belongs to the exponent alone).  Returns the
    tree, evaluated by py_eval (lazy && and ||, as Matlab)."""
    trees, stack = [], []          # stack of ('u', op) / ('b', op)

    def apply(item):
        kind, op = item
        if kind == "u":
            trees.append(("un", op, trees.pop()))
        else:
            b, a = trees.pop(), trees.pop()
            trees.append(("bin", op, a, b))

    def prec(item):
        return UNARY_PREC if item[0] == "u" else PREC[item[1]]

    for k, (prefixes, leaf) in enumerate(operands):
        x = leaf
        if k > 0 and ops[k - 1] in ("^", ".^"):
            for u in reversed(prefixes):            # the exponent's own signs
                x = ("un", u, x)
            prefixes = []
        stack.extend(("u", u) for u in prefixes)
        trees.append(x)
        if k < len(ops):
            while stack and prec(stack[-1]) >= PREC[ops[k]]:
                apply(stack.pop())
            stack.append(("b", ops[k]))
    while stack:
        apply(stack.pop())
    return trees[0]


flat_operands = st.lists(st.tuples(st.lists(st.sampled_from(["-", "~", "+"]), max_size=2),
                                   st.one_of(numbers, st.sampled_from([("var", "t"), ("var", "h")]))),
                         min_size=2, max_size=6)


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(flat_operands, st.data(), st.sampled_from([-1.0, 0.0, 1.0, 2.5]), st.sampled_from([0.0, 1.0]))
def test_flat_operator_sequences_follow_the_precedence_table(operands, data, t, h):
    ops = data.draw(st.lists(st.sampled_from(BINOPS), min_size=len(operands) - 1,
                             max_size=len(operands) - 1))
    text = "x = " + "".join("".join(u) + render(leaf, []) + (f" {ops[k]} " if k < len(ops) else "")
                            for k, (u, leaf) in enumerate(operands)) + ";"
    try:
        expected = py_eval(shunting_yard_tree(operands, ops), {"t": t, "h": h})
    except (ZeroDivisionError, ValueError, OverflowError):
        with pytest.raises(MatlabRuntimeError):
            ws(text, t=t, h=h)
        return
    got = ws(text, t=t, h=h)["x"]
    assert got == expected or (math.isnan(got) and math.isnan(expected)), text


@pytest.mark.parametrize("text, value", [
    ("-2^2", -4.0), ("2^-2", 0.25), ("2^3^2", 64.0), ("-2^-2", -0.25), ("2*-3", -6.0),
    ("~1 == 0", 1.0), ("1 < 2 < 3", 1.0), ("3 > 2 > 1", 0.0), ("1 | 0 & 0", 1.0),
    ("2 - 3 - 4", -5.0), ("8 / 4 / 2", 1.0), ("2 * 3 ^ 2", 18.0), ("(1 + 2) * 3", 9.0),
    ("1 + 2 == 3", 1.0), ("~0 + 1", 2.0), ("-t'", -2.5), ("2^+1", 2.0), ("t > 2 & t < 3", 1.0),
    ("1e2 + 1E-1", 100.1), ("(t >= 2) * 10 + (t < 2) * 20", 10.0), ("true + true", 2.0),
])
def test_precedence_examples(text, value):
    assert ws(f"x = {text};", t=2.5)["x"] == value


# ------------------------------------------------------------------------------------------------
# The guide's example
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("header", ["", "function [omg_LB_B_a, v_EB_B_d_a] = Trajrate(t, h)\n"])
@pytest.mark.parametrize("t", [0.0, 50.0, 105.0, 120.0])
def test_guide_example(header, t):
    mf = compile_matlab(header + GUIDE_LINES, "Trajrate.m")
    omg, vd = mf(t, 0.01)
    omg_ref, vd_ref = guide_numpy(t)
    np.testing.assert_allclose(omg, omg_ref, rtol=1e-15, atol=1e-18)
    np.testing.assert_array_equal(vd, vd_ref)


def test_guide_fragment_file():
    """The E.1.7 fragment as the guide prints it (its first lines lost): no omg_LB_B_a_deg is
    assigned, so both outputs keep their zero defaults."""
    mf = load_matlab(APPENDIX_E / "Trajrate_fragment.m")
    assert mf(5.0, 0.01) == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@pytest.mark.parametrize("t", [0.0, 50.0, 105.0, 120.0])
def test_2003_trajrate_file(t):
    """The 2003 working directory's Trajrate.m (function header, CRLF, a latin-1 comment, the
    guide's constructs) gives what the guide's lines written in numpy give."""
    mf = load_matlab(WORKDIR_2003 / "Trajrate.m")
    omg, vd = mf(t, 0.1)
    omg_ref, vd_ref = guide_numpy(t)
    np.testing.assert_allclose(omg, omg_ref, rtol=1e-15, atol=1e-18)
    np.testing.assert_array_equal(vd, vd_ref)


def test_omg_deg_only_is_converted_at_the_end():
    mf = compile_matlab("omg_LB_B_a_deg = [1 2 3]';\n", "Trajrate.m")
    assert mf(0.0, 0.01)[0] == pytest.approx(np.deg2rad([1, 2, 3]), rel=1e-15)


def test_defaults_are_zero_and_rows_are_accepted():
    assert compile_matlab("% nothing\n", "T.m")(1.0, 0.1) == ((0.0,) * 3, (0.0,) * 3)
    mf = compile_matlab("v_EB_B_d_a = [1 2 3];", "T.m")       # a row vector is fine too
    assert mf(1.0, 0.1)[1] == (1.0, 2.0, 3.0)


def test_header_with_other_names_is_positional_and_end_is_allowed():
    text = ("function [w, a] = trajrate(time, dt)\n"
            "w = [0; 0; time];\n a = [dt 0 0];\nend\n")
    assert compile_matlab(text, "T.m")(4.0, 0.5) == ((0.0, 0.0, 4.0), (0.5, 0.0, 0.0))


def test_wrong_output_shape_is_an_error():
    with pytest.raises(MatlabRuntimeError, match="omg_LB_B_a' must be a 3-element vector.*1x2"):
        compile_matlab("omg_LB_B_a = [1 2];", "T.m")(0.0, 0.1)


# ------------------------------------------------------------------------------------------------
# Statements
# ------------------------------------------------------------------------------------------------
IF_MULTI = """\
if t < 10
  x = 1;
elseif t < 20 % comment after code
  x = 2;
  y = 5
else
  x = 3;
end
"""


@pytest.mark.parametrize("t, x", [(0.0, 1.0), (15.0, 2.0), (25.0, 3.0)])
def test_if_elseif_else_multiline(t, x):
    assert ws(IF_MULTI, t=t)["x"] == x


def test_if_one_line_and_nested():
    text = "x = 0; if t > 1, x = 1; elseif t > 0, x = 2; else, x = 3; end\n" \
           "if t > 0\n if t > 1, y = 1; else y = 2; end\nelse\n y = 3;\nend"
    assert [(ws(text, t=t)["x"], ws(text, t=t)["y"]) for t in (2, 0.5, -1)] == \
        [(1, 1), (2, 2), (3, 3)]


@pytest.mark.parametrize("loop, expected", [
    ("for i = 1:3, s = s + i; end", 6.0),
    ("for i = 1:2:9\n s = s + i;\nend", 25.0),
    ("for k = 3:-1:1, s = s * 10 + k; end", 321.0),
    ("for i = 5:1, s = 99; end", 0.0),
    ("for x = 0:0.1:0.3, s = s + 1; end", 4.0),              # Matlab's colon tolerance
    ("for v = [2 3 4], s = s + v^2; end", 29.0),
    ("for i = 1:10, if i > 3, break; end; s = s + i; end", 6.0),
    ("for i = 1:5, if mod(i, 2) == 0, continue; end; s = s + i; end", 9.0),
    ("for i = 1:3\n for j = 1:i\n s = s + 1;\n end\nend", 6.0),
    ("for (i = 1:4) s = s + i; end", 10.0),
    ("v = zeros(3,1); for i = 1:3, v(i) = i^2; end; s = v(3) + v(1);", 10.0),
])
def test_for_loops(loop, expected):
    assert ws("s = 0;\n" + loop)["s"] == expected


def test_for_loop_over_matrix_columns():
    out = ws("s = zeros(2,1); for c = [1 2; 3 4], s = s + c; end")
    np.testing.assert_array_equal(out["s"], [[3.0], [7.0]])


def test_return_stops_the_function():
    mf = compile_matlab("v_EB_B_d_a = [1 0 0]';\nif t > 1, return; end\nv_EB_B_d_a = [2 0 0]';",
                        "T.m")
    assert mf(2.0, 0.1)[1] == (1.0, 0.0, 0.0) and mf(0.0, 0.1)[1] == (2.0, 0.0, 0.0)


# ------------------------------------------------------------------------------------------------
# Matrices, whitespace rules, transposes, indexing
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, expected", [
    ("[1 -2]", [[1, -2]]), ("[1 - 2]", -1.0), ("[1 -  2]", -1.0), ("[1 , -2]", [[1, -2]]),
    ("[1 +2]", [[1, 2]]), ("[a' a']", [[1, 2, 1, 2]]),
    ("[1;2;3]", [[1], [2], [3]]), ("[0.21,0,0]'", [[0.21], [0], [0]]),
    ("[1 2\n3 4]", [[1, 2], [3, 4]]), ("[1, 2, ...\n 3]", [[1, 2, 3]]),
    ("[1 2 ...\n3]", [[1, 2, 3]]), ("[a; 3]", [[1], [2], [3]]), ("[a' 3]", [[1, 2, 3]]),
    ("[1 2; 3 4]'", [[1, 3], [2, 4]]), ("[a a]", [[1, 1], [2, 2]]), ("[(1) (2)]", [[1, 2]]),
    ("[t (1)]", [[7, 1]]), ("[t(1) 2]", [[7, 2]]), ("[~0 1]", [[1, 1]]), ("a(2)", 2.0),
    ("[1 2; 3 4] * [1; 1]", [[3], [7]]), ("[1 2] * [3; 4]", 11.0), ("2 * a", [[2], [4]]),
    ("a + [10; 20]", [[11], [22]]), ("a .* a", [[1], [4]]), ("a' .^ 2", [[1, 4]]),
    ("a / 2", [[0.5], [1]]), ("-a'", [[-1, -2]]), ("a > 1", [[0], [1]]), ("1:3", [[1, 2, 3]]),
    ("~(a > 1)", [[1], [0]]), ("2.^a'", [[2, 4]]), ("2.*a", [[2], [4]]), ("1./a", [[1], [0.5]]),
    ("3.'", 3.0), ("a.'", [[1, 2]]), ("1.5e1.*a'", [[15, 30]]), ("(a > 1) & (a < 5)", [[0], [1]]),
])
def test_matrix_literals_and_arithmetic(text, expected):
    got = ws(f"a = [1; 2]; x = {text};", t=7.0)["x"]
    np.testing.assert_array_equal(got, np.array(expected, dtype=float))


def test_indexed_assignment_and_growth():
    out = ws("v = [1 2 3]'; v(2) = 7; w(3) = 1; m = zeros(2); m(2, 1) = 5; m(3, 3) = 1; "
             "u = 4; u(2) = 5;")
    np.testing.assert_array_equal(out["v"], [[1], [7], [3]])
    np.testing.assert_array_equal(out["w"], [[0, 0, 1]])
    np.testing.assert_array_equal(out["m"], [[0, 0, 0], [5, 0, 0], [0, 0, 1]])
    np.testing.assert_array_equal(out["u"], [[4, 5]])
    assert ws("m = [1 2; 3 4]; x = m(2, 1) + m(3);")["x"] == 5.0


def test_assignment_copies_values():
    out = ws("a = [1 2 3]; b = a; b(1) = 9;")
    np.testing.assert_array_equal(out["a"], [[1, 2, 3]])


# ------------------------------------------------------------------------------------------------
# Functions
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, expected", [
    ("mod(-7, 3)", 2.0), ("mod(7, -3)", -2.0), ("mod(5.5, 2)", 1.5), ("mod(4, 0)", 4.0),
    ("rem(-7, 3)", -1.0), ("rem(7, -3)", 1.0), ("round(2.5)", 3.0), ("round(-2.5)", -3.0),
    ("round(0.49999999999999994)", 0.0), ("round(-0.5)", -1.0), ("floor(-1.5)", -2.0),
    ("ceil(-1.5)", -1.0), ("sign(-3)", -1.0), ("sign(0)", 0.0), ("abs(-2)", 2.0),
    ("atan2(1, -1)", math.atan2(1, -1)), ("sqrt(2)", math.sqrt(2)), ("exp(1)", math.e),
    ("log(10)", math.log(10)), ("asin(0.5)", math.asin(0.5)), ("acos(0.5)", math.acos(0.5)),
    ("atan(2)", math.atan(2)), ("tan(1)", math.tan(1)), ("cos(pi)", -1.0), ("pi", math.pi),
    ("pi()", math.pi), ("rad(180)", math.pi), ("deg(pi)", 180.0), ("min(3, 2)", 2.0),
    ("max(3, 2)", 3.0), ("min([4 1 3])", 1.0), ("max([4; 1; 3])", 4.0), ("zeros", 0.0),
    ("ones(1,1)", 1.0), ("fix(-2.7)", -2.0), ("max(NaN, 1)", 1.0), ("min([NaN 2 1])", 1.0),
])
def test_functions(text, expected):
    assert ws(f"x = {text};")["x"] == expected


def test_vector_functions_and_sizes():
    out = ws("a = sin([0 pi/2]); z = zeros(3,1); o = ones(1,3); q = zeros(2); "
             "m = max([1 5; 4 2]); e = min([1 5 3], 2); r = rad([180 90]'); p = [1 2] .^ [2 3];")
    np.testing.assert_allclose(out["a"], [[0, 1]], atol=1e-16)
    assert out["z"].shape == (3, 1) and out["o"].shape == (1, 3) and out["q"].shape == (2, 2)
    np.testing.assert_array_equal(out["m"], [[4, 5]])
    np.testing.assert_array_equal(out["e"], [[1, 2, 2]])
    np.testing.assert_allclose(out["r"], [[math.pi], [math.pi / 2]], rtol=1e-16)
    np.testing.assert_array_equal(out["p"], [[1, 8]])


def test_comments_and_block_comments():
    text = "x = 1; % x = 2;\n%{\nx = 3;\n%}\ny = x + 1 % trailing\n"
    out = ws(text)
    assert (out["x"], out["y"]) == (1.0, 2.0)


# ------------------------------------------------------------------------------------------------
# Static errors: file:line:column and the construct
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, line, col, what", [
    ("x = 1;\nwhile t < 3\n x = x + 1;\nend", 2, 1, "unsupported construct 'while'"),
    ("x = 1;\n\n  s.a = 3;", 3, 4, "struct field"),
    ("disp('hello')", 1, 6, "string"),
    ("x = \"a\";", 1, 5, "string"),
    ("global g", 1, 1, "'global'"),
    ("x = 1;\ny = foo + 1;", 2, 5, "undefined variable or function 'foo'"),
    ("x = bar(3);", 1, 5, "undefined variable or function 'bar'"),
    ("c = {1, 2};", 1, 5, "cell array"),
    ("v = [1 2 3];\nx = v(end);", 2, 7, "'end' inside an index"),
    ("f = @sin;", 1, 5, "function handle"),
    ("[a, b] = max([1 2]);", 1, 1, "multiple assignment"),
    ("x = 1;\nfunction y = g(x)\ny = x;", 2, 1, "function"),
    ("if t != 3, x = 1; end", 1, 6, "'!='"),
    ("x = 3i;", 1, 5, "complex"),
    ("x = v(:);\nv = 1;", 1, 7, "colon index"),
    ("switch t\ncase 1\nend", 1, 1, "'switch'"),
    ("x = [];", 1, 5, "empty matrix"),
    ("x = sin(1, 2);", 1, 5, "sin() takes 1 argument, got 2"),
    ("x = [1 2; 3];", 1, 5, "dimensions of the matrix literal"),
    ("x = 1 \\ 2;", 1, 7, "left division"),
    ("if t > 1\n x = 1;\n", 1, 1, "'if' without a matching 'end'"),
    ("x = (1 + 2;", 1, 11, "'(' at 1:5 missing its ')'"),
    ("x = (1 + 2\ny = 1;", 1, 5, "unbalanced '('"),
    ("format long", 1, 8, "unexpected 'long'"),
    ("break", 1, 1, "outside a for loop"),
])
def test_unsupported_constructs_name_file_line_column(text, line, col, what):
    with pytest.raises(MatlabSyntaxError) as info:
        compile_matlab(text, "Trajrate.m")
    err = info.value
    assert (err.line, err.column) == (line, col), str(err)
    assert what in str(err)
    assert str(err).startswith(f"Trajrate.m:{line}:{col}: ")
    assert isinstance(err, NavlabError)


def test_unsupported_message_points_to_docs(tmp_path):
    p = tmp_path / "Trajrate.m"
    p.write_text("x = 1;\n    while x < 3, x = x + 1; end\n")
    with pytest.raises(MatlabSyntaxError) as info:
        load_matlab(p)
    assert str(info.value) == (f"{p}:2:5: unsupported construct 'while' (navlab runs a subset "
                               "of Matlab: see docs/trajrate.md)")


# ------------------------------------------------------------------------------------------------
# Run-time errors: NavlabError naming the .m line and t
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("text, line, what", [
    ("x = 1;\nif t > 5\n  y = 1 / (t - t);\nend", 3, "division by zero"),
    ("a = [1 2 3];\nb = [1 2];\nc = a + b;", 3, "matrix dimensions must agree for '+': 1x3 and 1x2"),
    ("a = [1; 2; 3];\n\nx = a(4);", 3, "index out of range: a(4) but 'a' has 3 elements"),
    ("a = [1 2 3];\nx = a(1.5);", 2, "positive integer"),
    ("if t > 100, q = 1; end\nx = q + 1;", 2, "variable 'q' is used before it is assigned"),
    ("x = sqrt(-t);", 1, "math domain error"),
    ("x = (-t)^(1/3);", 1, "math domain error"),
    ("x = 0 / 0 + 1;", 1, "division by zero"),
    ("n = NaN;\nif n, x = 1; end", 2, "NaN cannot be converted to a logical value"),
    ("a = [1 2] * [3 4];", 1, "inner matrix dimensions must agree"),
    ("v = [1 2 3]; v(2) = [1 2];", 1, "cannot assign a 1x2 value"),
    ("x = [1 2] && 1;", 1, "must be scalars"),
])
def test_runtime_errors_name_line_and_t(text, line, what):
    mf = compile_matlab(text, "Trajrate.m")
    with pytest.raises(MatlabRuntimeError) as info:
        mf(8.0, 0.01)
    err = info.value
    assert err.line == line, str(err)
    assert what in str(err)
    assert str(err).startswith(f"Trajrate.m:{line}: at t = 8 s")


def test_elementwise_logical_short_circuits_only_in_if_conditions():
    # Matlab: '&' and '|' evaluate both operands, except in the expression of an if
    mf = compile_matlab("v = [1 2 3];\nif t > 5 & v(4) > 0, x = 1; end", "T.m")
    mf(0.0, 0.1)                                   # no index error: short-circuited
    with pytest.raises(MatlabRuntimeError, match="index out of range"):
        compile_matlab("v = [1 2 3];\ny = t > 5 & v(4) > 0;", "T.m")(0.0, 0.1)
    with pytest.raises(MatlabRuntimeError, match="index out of range"):
        compile_matlab("v = [1 2 3];\ny = t > 5 && v(4) > 0;", "T.m")(9.0, 0.1)
    assert ws("v = [1 2 3]; y = t > 5 && v(4) > 0;", t=0.0)["y"] == 0.0


def test_static_analysis_does_not_reject_conditional_definitions():
    text = "for i = 1:3\n if i > 1, y = x + i; end\n x = i;\nend"
    assert ws(text)["y"] == 5.0
