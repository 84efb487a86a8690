"""navlab.core.geo's two paths agree bit for bit: histories below ``_SMALL_ROWS`` epochs go
through numpy (``_p_AB_N_columns``, ``_bracket_columns``, ``_apply_columns``), longer ones through
the compiled kernels; random n-vectors, depths, times and values with the edge cases (poles,
NaN, infinities, -0.0, queries exactly at, between, before and after the samples, unsorted).
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from navlab.core import geo

finite = st.floats(-1e6, 1e6, allow_nan=False)
edge = st.sampled_from([0.0, -0.0, np.nan, np.inf, -np.inf, 1e-300, 5e-324])
value = st.one_of(finite, edge)


def same(a, b):
    """The same bits, NaN at the same places (a NaN's sign and payload are no value: x86's
    scalar and vector units make different ones)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    if a.dtype.kind == "f":
        nan = np.isnan(a)
        if not np.array_equal(nan, np.isnan(b)):
            return False
        a, b = np.where(nan, 0.0, a), np.where(nan, 0.0, b)
    return np.array_equal(a.view(np.int64), b.view(np.int64))


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2**32 - 1), st.booleans())
def test_p_AB_N_numpy_and_kernel_give_the_same_bits(n, seed, odd):
    rng = np.random.default_rng(seed)
    na = rng.standard_normal((n, 3))
    nb = na + 1e-4 * rng.standard_normal((n, 3))
    na /= np.linalg.norm(na, axis=1)[:, None]
    nb /= np.linalg.norm(nb, axis=1)[:, None]
    z_A, z_B = 1e3 * rng.standard_normal(n), 1e3 * rng.standard_normal(n)
    na[0] = (1.0, 0.0, 0.0)                      # a pole
    if odd:                                      # NaN, inf, -0.0 in the inputs
        na[-1, 1], nb[-1, 2], z_A[-1], z_B[0] = np.nan, -0.0, np.inf, -0.0
    fast, slow = np.empty((n, 3)), np.empty((n, 3))
    with np.errstate(all="ignore"):
        geo._p_AB_N_columns(na, nb, z_A, z_B, fast)
    geo._p_AB_N_kernel(na, nb, z_A, z_B, slow)
    assert same(fast, slow)


@settings(max_examples=80, deadline=None)
@given(st.lists(finite, min_size=1, max_size=30, unique=True),
       st.lists(st.one_of(finite, st.sampled_from([np.nan, np.inf, -np.inf])), max_size=30),
       st.integers(0, 2**32 - 1), st.lists(value, min_size=1, max_size=90))
def test_interpolation_numpy_and_kernel_give_the_same_bits(t, tq, seed, ys):
    rng = np.random.default_rng(seed)
    t = np.sort(np.array(t))
    tq = np.array(tq + list(rng.choice(t, min(3, t.size))) + [t[0], t[-1]])   # at the samples
    rng.shuffle(tq)                              # unsorted queries: the binary search
    fast = [np.zeros(tq.size, np.int64), np.zeros(tq.size, np.int64), np.full(tq.size, np.nan)]
    slow = [np.zeros(tq.size, np.int64), np.zeros(tq.size, np.int64), np.full(tq.size, np.nan)]
    geo._bracket_columns(t, tq, *fast)
    geo._bracket(t, tq, *slow)
    assert all(same(a, b) for a, b in zip(fast, slow))
    y = np.resize(np.array(ys), (t.size, 3))
    out_f, out_s = np.empty((tq.size, 3)), np.empty((tq.size, 3))
    geo._apply_columns(y, *fast, out_f)
    geo._apply(y, *slow, out_s)
    assert same(out_f, out_s)


def test_the_public_functions_take_the_kernels_above_the_size(monkeypatch):
    """p_AB_N and interp give the same bits through either path (the size switched)."""
    rng = np.random.default_rng(1)
    n = 500
    na = rng.standard_normal((n, 3))
    na /= np.linalg.norm(na, axis=1)[:, None]
    t = np.cumsum(rng.random(n) + 0.01)
    tq = np.sort(rng.uniform(t[0] - 1, t[-1] + 1, 700))
    small = geo.p_AB_N(na[0], na, 0.0, rng.standard_normal(n)), geo.interp(tq, t, na)
    monkeypatch.setattr(geo, "_SMALL_ROWS", 0)
    rng = np.random.default_rng(1)
    na2 = rng.standard_normal((n, 3))
    na2 /= np.linalg.norm(na2, axis=1)[:, None]
    t2 = np.cumsum(rng.random(n) + 0.01)
    tq2 = np.sort(rng.uniform(t2[0] - 1, t2[-1] + 1, 700))
    large = geo.p_AB_N(na2[0], na2, 0.0, rng.standard_normal(n)), geo.interp(tq2, t2, na2)
    assert same(small[0], large[0]) and same(small[1], large[1])
    assert na.flags.writeable                    # the caller's arrays are left writable
