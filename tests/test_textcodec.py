"""navlab.core.textcodec's compiled '%.17g' writer against C's printf (Python's '%.17g' %), on the
values where a fast formatter goes wrong: decade ends, exact and near ties of the 17th digit,
the fixed/exponent switch, three-digit exponents, signs, and fallbacks in the middle of a chunk.
Also the parallel group writer of navlab.core.datafiles (same bytes, nothing left on failure).
"""

from __future__ import annotations

import numpy as np
import pytest

from navlab.core import datafiles as D
from navlab.core import textfiles
from navlab.core import textcodec as C


def printf(values, nc=1):
    v = np.asarray(values, dtype=float).reshape(-1, nc)
    return "".join(" ".join("%.17g" % x for x in row) + "\n" for row in v.tolist()).encode()


def decade_values():
    p = 10.0 ** np.arange(-289, 290)
    return np.concatenate([p, np.nextafter(p, 0), np.nextafter(p, np.inf),
                           np.nextafter(np.nextafter(p, 0), 0), -p])


def tie_values(rng, n=20000):
    """Doubles whose 17-digit rounding is an exact tie (m / 4 with 10**15 <= m / 4 < 2.25e15:
    two binary fraction digits, the 17th decimal digit followed by exactly 5), and neighbours."""
    m = rng.integers(4 * 10**15, 9 * 10**15, n)
    t = m / 4.0
    return np.concatenate([t, np.nextafter(t, 0), np.nextafter(t, np.inf), t * 2.0 ** -40])


@pytest.mark.parametrize("name", ["decades", "ties", "switch", "random_bits", "imu_like"])
def test_fast_formatter_matches_printf(name):
    rng = np.random.default_rng(11)
    if name == "decades":
        x = decade_values()
    elif name == "ties":
        x = tie_values(rng)
    elif name == "switch":       # exponent 16/17 and -4/-5: fixed <-> exponent form, integers
        e = rng.integers(-6, 19, 40000)
        x = rng.random(40000) * 10.0 ** e
        x = np.concatenate([x, np.round(x), -x, np.arange(-2000, 2000, dtype=float)])
    elif name == "random_bits":
        x = rng.integers(-2**63, 2**63 - 1, 100000, dtype=np.int64).view(np.float64)
    else:
        x = np.concatenate([1e-4 * rng.standard_normal(30000), 0.01 * np.arange(30000),
                            -9.81e-2 + 1e-3 * rng.standard_normal(30000)])
    x = np.concatenate([x, [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, 1e300, -1e-300]])
    rng.shuffle(x)                # fallbacks (non-finite, ties, tiny) land mid-chunk
    for nc in (1, 3):
        k = x.size // nc * nc
        assert C._format_fast(x[:k].reshape(-1, nc)) == printf(x[:k], nc)


def test_buffer_variant_and_small_path_agree():
    rng = np.random.default_rng(3)
    for n in (5, 4096, 10001):
        a = rng.standard_normal((n, 2))
        assert bytes(C.format_matrix_buffer(a)) == C.format_matrix(a) == printf(a, 2)


def test_parallel_group_write_same_bytes_and_clean_failure(tmp_path, monkeypatch):
    rng = np.random.default_rng(5)
    arrays = {tmp_path / f"f{i}.txt": rng.standard_normal((40000, 3)) for i in range(4)}
    paths = D.write_many(arrays)
    assert paths == [textfiles._target(p) for p in arrays]
    for p, a in arrays.items():
        assert p.read_bytes() == printf(a, 3)
    before = {p: p.read_bytes() for p in arrays}
    real = textfiles._write_temp
    calls = []

    def flaky(path, data):
        calls.append(path)
        if len(calls) == 2:
            raise OSError("disk full")
        return real(path, data)
    monkeypatch.setattr(textfiles, "_write_temp", flaky)
    with pytest.raises(OSError):
        D.write_many({p: a + 1.0 for p, a in arrays.items()})
    assert {p: p.read_bytes() for p in arrays} == before
    assert sorted(q.name for q in tmp_path.iterdir()) == sorted(p.name for p in arrays)
