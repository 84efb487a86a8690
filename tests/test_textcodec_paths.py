"""navlab.core.textcodec's two paths agree: small files go through Python's ``%`` and ``float``
(``_format_small``, ``_py_parse``), large ones through the compiled kernels (``_format_fast``,
``_parse_fast``); the sizes where one or the other is used must not change a byte or a bit.
Random arrays and texts with the edge values (NaN, infinities, -0.0, subnormals, the largest and
smallest exponents, near ties) and malformed tokens (same values, or the same message).
"""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from navlab.core import textcodec as C
from navlab.core.errors import DataFileError

EDGE = [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -5e-324, 2.2250738585072014e-308,
        1.7976931348623157e308, -1.7976931348623157e308, 1e-290, 1e290, 9.999999999999999e289,
        1e-5, 1e-4, 0.0001, 1e16, 1e17, 123456789012345678.0, 0.1, 1 / 3, 2.5, 1e23, 5e-310]

floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
                   st.sampled_from(EDGE),
                   st.integers(-2**63, 2**63 - 1).map(lambda i: float(np.int64(i).view(np.float64))))


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


@settings(max_examples=150, deadline=None)
@given(st.lists(floats, min_size=1, max_size=60), st.integers(1, 4))
@example(EDGE, 1)
def test_python_and_compiled_writers_give_the_same_bytes(values, nc):
    a = np.array(values[:max(len(values) // nc, 1) * nc] if len(values) >= nc else values[:1])
    a = a.reshape(-1, nc if a.size % nc == 0 else 1)
    small = C._format_small(a)
    assert C._format_fast(a) == small
    assert small == "".join(" ".join("%.17g" % x for x in row) + "\n"
                            for row in a.tolist()).encode()


TOKENS = st.one_of(
    floats.map(lambda x: "%.17g" % x), floats.map(repr), floats.map(lambda x: "%.3e" % x),
    st.integers(-10**20, 10**20).map(str),
    st.sampled_from(["+1.5", ".5", "5.", "-0", "1e-400", "1E+300", "1e400", "-nan", "inf",
                     "Infinity", "1_0", "abc", "0x10", "1e", "1.2.3", "--1", "1e+", "e5",
                     "00012", "1" * 25, "0." + "0" * 30 + "1"]))
SEPS = st.sampled_from([" ", "\t", "  ", " \t "])
ENDS = st.sampled_from(["\n", "\r\n", " % a comment\n", "# note\n", "\n\n"])


def outcome(parse, data, ncols, finite):
    try:
        return "ok", parse(data, "t.txt", ncols, finite)
    except DataFileError as err:
        return "error", str(err)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.lists(TOKENS, min_size=1, max_size=4), min_size=1, max_size=12), SEPS, ENDS,
       st.sampled_from([None, 1, 2, 3]), st.booleans(), st.booleans())
def test_python_and_compiled_parsers_give_the_same_values_or_message(rows, sep, end, ncols,
                                                                     finite, header):
    text = ("% t_s  x_m y  # sav_x\n" if header else "") + "".join(sep.join(r) + end for r in rows)
    data = text.encode()
    ref = outcome(C._slow_parse, data, ncols, finite)
    for parse in (C._py_parse, C._parse_fast):
        got = outcome(parse, data, ncols, finite)
        assert got[0] == ref[0], (parse.__name__, got, ref)
        if ref[0] == "ok":
            assert got[1].shape == ref[1].shape and np.array_equal(bits(got[1]), bits(ref[1]))
        else:
            assert got[1] == ref[1]


@settings(max_examples=60, deadline=None)
@given(st.lists(floats, min_size=3, max_size=90))
def test_a_written_table_reads_back_bit_exactly_on_both_paths(values):
    a = np.array(values[:len(values) // 3 * 3]).reshape(-1, 3)
    data = C._format_small(a)
    nan = np.isnan(a)                # text has one NaN: its payload and sign do not come back
    for parse in (C._py_parse, C._parse_fast):
        back = parse(data, "t.txt", 3, False)
        assert np.array_equal(np.isnan(back), nan)
        assert np.array_equal(bits(back[~nan]), bits(a[~nan]))


def test_the_sizes_choose_the_paths(monkeypatch):
    """format_matrix / parse_matrix take the Python path below the sizes, the kernels above."""
    used = []
    monkeypatch.setattr(C, "_format_fast", lambda a: used.append("fast") or b"")
    monkeypatch.setattr(C, "_format_small", lambda a: used.append("small") or b"")
    C.format_matrix(np.zeros((C._SMALL_VALUES - 1, 1)))
    C.format_matrix(np.zeros((C._SMALL_VALUES, 1)))
    monkeypatch.setattr(C, "_parse_fast", lambda d, p, n, f: used.append("pfast") or np.ones(1))
    monkeypatch.setattr(C, "_py_parse", lambda d, p, n, f: used.append("psmall") or np.ones(1))
    C.parse_matrix(b"1\n" * (C._SMALL_BYTES // 2 - 1))
    C.parse_matrix(b"1\n" * (C._SMALL_BYTES // 2))
    assert used == ["small", "fast", "psmall", "pfast"]
