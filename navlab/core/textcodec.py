"""Exact, fast text <-> float64 matrices for navlab's data files (used by navlab.core.datafiles).

Data files are plain text, one row per epoch, ``%.17g`` numbers separated by white space; ``%`` and
``#`` start comments. Large files go through compiled numba kernels whose decimal <-> binary
conversions are exact (double-double arithmetic with an error bound, handing the rare near-tie cases
to Python's correctly rounded ``float``/``%``); a text of tens of MB is parsed in pieces of whole
lines by several threads at once (``PARSE_PIECE_BYTES``, numba's thread count); files below
``_SMALL_BYTES`` (parsing) or ``_SMALL_VALUES`` (writing) use Python's ``float`` and ``%``
directly (the same values and bytes), which spares numba's start-up and, on a first run, the
kernels' compilation. A write/read round trip is bit-exact for every finite double, subnormals and
negative zero included.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numba
import numpy as np

from navlab.core.errors import DataFileError
from navlab.core.textcodec_py import format_small as _format_small
from navlab.core.textcodec_py import py_parse as _py_parse
from navlab.core.textcodec_py import slow_parse as _slow_parse
from navlab.core.textcodec_py import strip_comment as _strip_comment

# ----------------------------------------------------------------- exact decimal <-> binary kernels ----
# Powers of ten as double-double 10**q = hi + lo, hi pre-split (Veltkamp, 26 + 26 bits) for Dekker's
# exact product.  Fast paths are restricted to magnitudes where no product over- or underflows.
_QMIN, _QMAX = -290, 307


def _veltkamp(x: float) -> tuple[float, float]:
    m, e = math.frexp(x)
    c = m * 134217729.0
    h = c - (c - m)
    return math.ldexp(h, e), math.ldexp(m - h, e)


def _pow10_tables():
    n = _QMAX - _QMIN + 1
    hi, lo, hh, hl = (np.empty(n) for _ in range(4))
    for i, q in enumerate(range(_QMIN, _QMAX + 1)):
        exact = Fraction(10) ** q
        hi[i] = float(exact)
        lo[i] = float(exact - Fraction(hi[i]))
        hh[i], hl[i] = _veltkamp(hi[i])
    return hi, lo, hh, hl


_P10_HI, _P10_LO, _P10_HH, _P10_HL = _pow10_tables()
_TOL = 2.0 ** -96  # relative bound on the double-double error (analysis gives < 2**-102)


@numba.njit(cache=True, inline="always")
def _dd_mul_pow10(a, q):
    """(hi, lo) ~ a * 10**q with relative error < 2**-100 (a >= 0, 1e-290 < a, result < 1e300)."""
    i = q - _QMIN
    bh, bl, b_hi, b_lo = _P10_HH[i], _P10_HL[i], _P10_HI[i], _P10_LO[i]
    c = a * 134217729.0
    ah = c - (c - a)
    al = a - ah
    p = a * b_hi
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    t = e + a * b_lo
    hi = p + t
    return hi, t - (hi - p)


@numba.njit(cache=True, inline="always")
def _to_double(w, q, neg):
    """Correctly rounded w * 10**q (w int64 < 10**18) or (nan, False) when not certain."""
    if w == 0:
        return (-0.0 if neg else 0.0), True
    if q < _QMIN or q > _QMAX:
        return np.nan, False
    wh = float(w)
    wl = float(w - np.int64(wh))
    i = q - _QMIN
    bh, bl, b_hi, b_lo = _P10_HH[i], _P10_HL[i], _P10_HI[i], _P10_LO[i]
    c = wh * 134217729.0
    ah = c - (c - wh)
    al = wh - ah
    p = wh * b_hi
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    t = e + (wh * b_lo + wl * b_hi)
    hi = p + t
    lo = t - (hi - p)
    if not (1e-290 < hi < 1e300):
        return np.nan, False
    # hi is the correct rounding iff every value within the error bound of hi + lo rounds to hi
    tol = _TOL * hi
    ok = (hi + (lo + tol) == hi) and (hi + (lo - tol) == hi)
    return (-hi if neg else hi), ok


@numba.njit(cache=True, inline="always")
def _is_sep(c):
    return c == 32 or c == 9 or c == 10 or c == 13 or c == 11 or c == 12 or c == 37 or c == 35


@numba.njit(cache=True, inline="always")
def _parse_token(buf, i, n):
    """Parse the plain decimal token at buf[i]; returns (value, end, status) with status
    0 = exact, 1 = valid-looking but needs Python's float, 2 = not a plain decimal number."""
    neg = False
    c = buf[i]
    if c == 43 or c == 45:
        neg = c == 45
        i += 1
    w = np.int64(0)
    nsig = 0
    ndig = 0
    scale = 0
    seen_dot = False
    status = 0
    while i < n:
        c = buf[i]
        if 48 <= c <= 57:
            ndig += 1
            if seen_dot:
                scale += 1
            if w != 0 or c != 48:
                nsig += 1
                if nsig > 18:
                    status = 1
                else:
                    w = w * 10 + (c - 48)
        elif c == 46 and not seen_dot:
            seen_dot = True
        else:
            break
        i += 1
    if ndig == 0:
        return np.nan, i, 2
    exp = 0
    if i < n and (buf[i] == 101 or buf[i] == 69):
        i += 1
        eneg = False
        if i < n and (buf[i] == 43 or buf[i] == 45):
            eneg = buf[i] == 45
            i += 1
        nexp = 0
        while i < n and 48 <= buf[i] <= 57:
            if exp < 100000:
                exp = exp * 10 + (buf[i] - 48)
            nexp += 1
            i += 1
        if nexp == 0:
            return np.nan, i, 2
        if eneg:
            exp = -exp
    if i < n and not _is_sep(buf[i]):
        return np.nan, i, 2
    if status == 1:
        return np.nan, i, 1
    v, ok = _to_double(w, exp - scale, neg)
    return v, i, (0 if ok else 1)


@numba.njit(cache=True, nogil=True)
def _count_tokens(buf):
    """An upper bound on the number of values in ``buf``: its white-space separated tokens (those
    inside comments counted too)."""
    ntok = 0
    prev_sep = True
    for k in range(buf.size):
        s = _is_sep(buf[k])
        if prev_sep and not s:
            ntok += 1
        prev_sep = s
    return ntok


@numba.njit(cache=True, nogil=True)
def _parse_into(buf, ncols, out):
    """Scan whole lines ``buf`` into ``out`` (at least ``_count_tokens(buf)`` long).  Returns
    (nvals, ncols, status, hard, nhard): status 0 ok, 1 a token that is not a plain decimal or a row
    with another number of columns (the caller re-reads in Python for the exact message);
    ``hard[k] = (value index, start, end)`` of tokens that Python's float must convert (more than
    18 digits, out of the fast range, a near tie).  ``ncols`` -1: the first row's."""
    n = buf.size
    hard = np.empty((4096, 3), np.int64)  # more than that: status 1, Python reads the file
    nv = 0
    nh = 0
    i = 0
    in_line = 0
    while i < n:
        c = buf[i]
        if c == 10:
            if in_line > 0:
                if ncols < 0:
                    ncols = in_line
                elif in_line != ncols:
                    return nv, ncols, 1, hard, nh
            in_line = 0
            i += 1
        elif c == 37 or c == 35:
            while i < n and buf[i] != 10:
                i += 1
        elif _is_sep(c):
            i += 1
        else:
            v, j, st = _parse_token(buf, i, n)
            if st == 2:
                return nv, ncols, 1, hard, nh
            if st == 1:
                if nh == hard.shape[0]:
                    return nv, ncols, 1, hard, nh
                hard[nh, 0] = nv
                hard[nh, 1] = i
                hard[nh, 2] = j
                nh += 1
            out[nv] = v
            nv += 1
            in_line += 1
            i = j
    if in_line > 0:
        if ncols < 0:
            ncols = in_line
        elif in_line != ncols:
            return nv, ncols, 1, hard, nh
    return nv, ncols, 0, hard, nh


#: "00" .. "99": two decimal digits per table look-up when writing.
_PAIRS = np.frombuffer("".join(f"{k:02d}" for k in range(100)).encode("ascii"), np.uint8).copy()
#: floor(log10(2**(e - 1))) for the binary exponent e of frexp (a in [2**(e-1), 2**e)), e = -1100..1100
_E2_OFF = 1100
_E10_OF_E2 = np.array([math.floor((e - 1) * math.log10(2.0)) for e in range(-_E2_OFF, _E2_OFF + 1)],
                      np.int64)


_U = np.uint64


@numba.njit(cache=True, nogil=True, inline="always")
def _quads(x):
    """The four two-digit groups of 0 <= x < 10**8 (uint64), each doubled: indices into _PAIRS.
    Unsigned arithmetic: numba's signed ``//`` carries Python's floor-division fix-ups."""
    hi = x // _U(10000)
    lo = x - hi * _U(10000)
    a = hi // _U(100)
    c = lo // _U(100)
    return _U(2) * a, _U(2) * (hi - _U(100) * a), _U(2) * c, _U(2) * (lo - _U(100) * c)


@numba.njit(cache=True, nogil=True, inline="always")
def _digits17(a, e2):
    """(d, e10): the correctly rounded 17 significant digits of a > 0 (1e-290 < a < 1e290, binary
    exponent e2 as frexp's) as an integer 10**16 <= d < 10**17 (uint64) with a ~ d * 10**(e10 - 16);
    d = 0 when a lies within 1e-11 units of the 17th digit of a tie (Python decides those).

    Exactness: hi + lo equals X = a * 10**(16 - e10) to a relative 2**-100 (Dekker's exact product
    with the double-double 10**q, _dd_mul_pow10), i.e. |hi + lo - X| < 1e-13 units of the 17th
    digit.  Outside the 1e-11 doubt zone the rounding of hi + lo is the rounding of X, as C's printf
    does it.  At a decade end (hi = 10**16 or 10**17, |lo| < 1e-11) X rounds to 10**16 (or 10**17,
    the next decade's 10**16) whichever side of it X lies, so no doubt remains there.
    """
    e10 = _E10_OF_E2[e2 + _E2_OFF]
    if a >= _P10_HI[e10 + 1 - _QMIN]:
        e10 += 1
    hi, lo = _dd_mul_pow10(a, 16 - e10)
    if not (1e16 < hi < 1e17):      # rare: a at a power of ten, or the estimate of e10 was off
        for _ in range(3):
            if (hi == 1e16 or hi == 1e17) and abs(lo) < 1e-11:
                return _U(10000000000000000), e10 + (1 if hi == 1e17 else 0)
            if hi < 1e16 or (hi == 1e16 and lo < 0.0):
                e10 -= 1
            elif hi > 1e17 or (hi == 1e17 and lo >= 0.0):
                e10 += 1
            else:
                break
            hi, lo = _dd_mul_pow10(a, 16 - e10)
        if not (1e16 <= hi <= 1e17) or ((hi == 1e16 or hi == 1e17) and abs(lo) < 1e-11):
            return _U(0), e10
    fl = math.floor(lo)
    frac = lo - fl
    if abs(frac - 0.5) < 1e-11:
        return _U(0), e10
    d = _U(np.int64(hi) + np.int64(fl) + (1 if frac > 0.5 else 0))
    if d >= _U(100000000000000000):   # rounded up to 10**17: one digit fewer, next decade
        return _U(10000000000000000), e10 + 1
    return d, e10


@numba.njit(cache=True, nogil=True)
def _format_into(flat, bits, nc, out, pos, start, pairs):
    """Write flat[start:] as '%.17g' text into out[pos:] (a space between values, a newline after
    every nc-th); ``bits`` is flat viewed as int64, ``pairs`` is _PAIRS.  Stops at a value that
    needs Python (non-finite, outside 1e-290 < |v| < 1e290, a near tie); returns (pos, index of
    that value or flat.size).  Releases the GIL, so files can be formatted in parallel threads.

    Like C's %g: exponent form when the decimal exponent e10 is < -4 or >= 17, else fixed;
    trailing zeros (and a bare point) dropped; at least two exponent digits.  One function on
    purpose: array arguments handed to helpers cost numba reference counting per value.
    """
    col = start % nc
    # two passes per chunk: the digits of CH values first (independent iterations, which the CPU
    # overlaps), then the text (whose positions chain from value to value)
    CH = 128
    chunk_d = np.empty(CH, np.uint64)
    chunk_e = np.empty(CH, np.int64)
    for i in range(start, flat.size):
        j = (i - start) % CH
        if j == 0:
            for q in range(min(CH, flat.size - i)):
                aq = abs(flat[i + q])
                if 1e-290 < aq < 1e290:
                    dq, eq = _digits17(aq, ((bits[i + q] >> 52) & 0x7FF) - 1022)
                else:
                    dq, eq = _U(0), 0
                chunk_d[q] = dq
                chunk_e[q] = eq
        v = flat[i]
        if v == 0.0:
            if bits[i] < 0:
                out[pos] = 45
                pos += 1
            out[pos] = 48
            pos += 1
        else:
            a = abs(v)
            if not (1e-290 < a < 1e290):
                return pos, i
            d = chunk_d[j]
            e10 = chunk_e[j]
            if d == _U(0):
                return pos, i
            out[pos] = 45                   # branch-free sign: the '-' stays only if v < 0
            pos += np.int64(v < 0)
            # where the 17 digits go: d.dddd (point written over a copy), 0.000dddd, dddd
            expo = e10 < -4 or e10 >= 17
            out[pos] = 48                   # "0.000" (overwritten by digits unless 0.000ddd)
            out[pos + 1] = 46
            out[pos + 2] = 48
            out[pos + 3] = 48
            out[pos + 4] = 48
            s = pos + 1 if expo else (pos + 1 - e10 if e10 < 0 else pos)
            top = d // _U(10000000000000000)
            rest = d - top * _U(10000000000000000)
            h8 = rest // _U(100000000)
            q0, q1, q2, q3 = _quads(h8)
            q4, q5, q6, q7 = _quads(rest - h8 * _U(100000000))
            out[s] = _U(48) + top
            out[s + 1] = pairs[q0]
            out[s + 2] = pairs[q0 + _U(1)]
            out[s + 3] = pairs[q1]
            out[s + 4] = pairs[q1 + _U(1)]
            out[s + 5] = pairs[q2]
            out[s + 6] = pairs[q2 + _U(1)]
            out[s + 7] = pairs[q3]
            out[s + 8] = pairs[q3 + _U(1)]
            out[s + 9] = pairs[q4]
            out[s + 10] = pairs[q4 + _U(1)]
            out[s + 11] = pairs[q5]
            out[s + 12] = pairs[q5 + _U(1)]
            out[s + 13] = pairs[q6]
            out[s + 14] = pairs[q6 + _U(1)]
            out[s + 15] = pairs[q7]
            out[s + 16] = pairs[q7 + _U(1)]
            end = s + 17
            if expo:
                out[pos] = out[s]
                out[s] = 46
            elif e10 >= 0:
                k = end                     # the point after e10 + 1 digits: shift the rest right
                while k > pos + e10 + 1:
                    out[k] = out[k - 1]
                    k -= 1
                out[k] = 46
                end += 1
            while out[end - 1] == 48:       # never below the leading digit (it is not 0)
                end -= 1
            if out[end - 1] == 46:
                end -= 1
            if expo:
                out[end] = 101
                if e10 < 0:
                    out[end + 1] = 45
                    ee = _U(-e10)
                else:
                    out[end + 1] = 43
                    ee = _U(e10)
                end += 2
                if ee >= _U(100):
                    h = ee // _U(100)
                    out[end] = _U(48) + h
                    ee -= h * _U(100)
                    end += 1
                out[end] = pairs[_U(2) * ee]
                out[end + 1] = pairs[_U(2) * ee + _U(1)]
                end += 2
            pos = end
        col += 1
        if col == nc:
            out[pos] = 10
            col = 0
        else:
            out[pos] = 32
        pos += 1
    return pos, flat.size


# ------------------------------------------------------------------------------- matrices ----
#: Below these sizes the Python paths are used (Python's ``float`` and ``%``: the references
#: the compiled kernels are exact against, so the same values and bytes): they spare a short
#: command numba's start-up for start_time.txt, ZUPT or quality files, and the first run after an
#: installation the kernels' compilation (about 3.5 s; navlab-demo's files, at most ~10 000
#: values, stay below) at a few ms per file; the simulator's pieces and the files of missions
#: longer than a few minutes (docs/performance.md's memory budget) go through the kernels.
_SMALL_BYTES = 1 << 19
_SMALL_VALUES = 1 << 14
#: A text of at least twice this size [bytes] is parsed by several threads at once, one piece each.
PARSE_PIECE_BYTES = 16 << 20


def check_complete(data: bytes, path="<text>") -> None:
    """DataFileError naming the last line when numbers follow the last line break of ``data``:
    such a file may have been cut off inside its last number (an interrupted write or copy), and
    ``-1.970700610`` of ``-1.970700610e-05`` reads as a valid, wrong, number.

    Parameters
    ----------
    data : bytes
        The file's content (a tail that is blank or only a comment is fine).
    path : str or os.PathLike
        Its path, for the message.

    Raises
    ------
    navlab.core.errors.DataFileError
        Numbers after the last line break (or CR-only line ends), naming the last line.
    """
    if not data or data.endswith(b"\n"):
        return
    cut = data.rfind(b"\n") + 1
    if not _strip_comment(data[cut:]).split():
        return                                  # the tail is blank or a comment
    line = data.count(b"\n", 0, cut) + 1
    if cut == 0 and b"\r" in data:
        raise DataFileError("the lines end with CR only (old Mac text): save the file with LF or "
                            "CRLF line ends", file=path, line=1)
    raise DataFileError("the file does not end with a line break, so its last line may be cut "
                        "off inside a number (an interrupted write or copy?); if the line is "
                        "complete, end it with a line break, else delete it", file=path, line=line)


def parse_matrix(data: bytes, path="<text>", ncols: int | None = None,
                 finite: bool = True, *, complete: bool = False) -> np.ndarray:
    """The numbers of a text table (``bytes``) as an (N, k) float64 array.

    ``ncols`` None: taken from the first data row.  Raises DataFileError naming ``path`` and the line
    for a wrong number of columns, a token that is not a number, NaN/inf (unless ``finite=False``),
    for a file without numbers, and (``complete``) for numbers after the last line break
    (:func:`check_complete`).  A UTF-8 byte-order mark is skipped.

    Parameters
    ----------
    data : bytes
        The text: white-space separated numbers, one row per line, ``%`` or ``#`` comments.
    path : str or os.PathLike
        The file's path, for messages.
    ncols : int, optional
        Required number of columns.
    finite : bool
        Refuse NaN and infinite values.
    complete : bool
        Refuse numbers after the last line break.

    Returns
    -------
    (N, k) ndarray
        The numbers, float64, exactly as decimal -> binary rounding gives them.

    Raises
    ------
    navlab.core.errors.DataFileError
        As above, naming ``path`` and the line.

    Examples
    --------
    >>> parse_matrix(b"% t  x\\n0 1.5\\n0.1 2.5  # a comment\\n")
    array([[0. , 1.5],
           [0.1, 2.5]])
    >>> parse_matrix(b"0 1\\n0 1 2\\n", "posm_tv.txt")
    Traceback (most recent call last):
    ...
    navlab.core.errors.DataFileError: posm_tv.txt:2: 3 columns, expected 2
    """
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    if complete:
        check_complete(data, path)
    m = _py_parse(data, path, ncols, finite) if len(data) < _SMALL_BYTES else \
        _parse_fast(data, path, ncols, finite)
    if m.size == 0:
        raise DataFileError("the file is empty (no numbers in it)", file=path)
    return m


def _parse_threads(nbytes: int) -> int:
    """Threads for parsing ``nbytes`` of text: one per ``PARSE_PIECE_BYTES``, at most numba's
    thread count (``NUMBA_NUM_THREADS``, by default the number of cores)."""
    return max(1, min(int(numba.config.NUMBA_NUM_THREADS), nbytes // PARSE_PIECE_BYTES))


def _pieces(data: bytes, n: int) -> list[tuple[int, int]]:
    """``data`` cut into at most ``n`` (start, end) pieces of whole lines (each cut after a line
    break, so that no number or comment is split)."""
    bounds = [0]
    for k in range(1, n):
        cut = data.find(b"\n", max(bounds[-1], len(data) * k // n))
        if cut < 0:
            break
        bounds.append(cut + 1)
    bounds.append(len(data))
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def _map(fn, args: list):
    """``[fn(*a) for a in args]``, in threads when there is more than one (the kernels release
    the GIL)."""
    if len(args) == 1:
        return [fn(*args[0])]
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(len(args)) as ex:
        return list(ex.map(lambda a: fn(*a), args))


def _parse_fast(data: bytes, path, ncols, finite, pieces: int | None = None) -> np.ndarray:
    """parse_matrix in the numba kernels, a large text in pieces of whole lines parsed at once by
    several threads into one array (``pieces``: how many, by default :func:`_parse_threads`); any
    doubt (a bad row or token) goes to ``_slow_parse``."""
    buf = np.frombuffer(data, np.uint8)
    pieces = _pieces(data, _parse_threads(len(data)) if pieces is None else pieces)
    counts = _map(_count_tokens, [(buf[a:b],) for a, b in pieces])
    offsets = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    out = np.empty(int(offsets[-1]))
    want = -1 if ncols is None else int(ncols)
    done = _map(_parse_into, [(buf[a:b], want, out[offsets[k]:offsets[k + 1]])
                              for k, (a, b) in enumerate(pieces)])
    status, nc, nv = 0, -1, 0
    for k, ((a, _), (nvk, nck, stk, hard, nh)) in enumerate(zip(pieces, done)):
        if stk != 0 or (nvk > 0 and nc >= 0 and nck != nc):
            status = 1
            break
        for j, start, end in hard[:nh]:
            out[offsets[k] + j] = float(data[a + start:a + end])
        if nvk == 0:
            continue
        nc = nck
        if offsets[k] != nv:            # comments in an earlier piece: close the gap
            out[nv:nv + nvk] = out[offsets[k]:offsets[k] + nvk]
        nv += nvk
    m = out[:nv]
    if status == 0 and finite and not np.isfinite(m).all():
        status = 1
    if status != 0 or nv == 0:
        return _slow_parse(data, path, ncols, finite)
    return m.reshape(-1, nc)


def _as_2d(array) -> np.ndarray:
    a = np.asarray(array, dtype=np.float64)
    if a.ndim == 0:
        a = a.reshape(1, 1)
    elif a.ndim == 1:
        a = a.reshape(-1, 1)
    if a.ndim != 2:
        raise ValueError(f"a data file holds a 1-D or 2-D array, got shape {a.shape}")
    return a


def format_matrix(array) -> bytes:
    """Rows of ``array`` as text: ``'%.17g'`` separated by spaces, one row per line.

    Parameters
    ----------
    array : scalar, (N,) or (N, k) array_like
        The numbers (float64); a 1-D array is one column, a scalar one row of one.

    Returns
    -------
    bytes
        ASCII text, each line ending with a line break; reads back bit-exactly.

    Raises
    ------
    ValueError
        An array of more than two dimensions.

    Examples
    --------
    >>> format_matrix(np.array([[0.1, 2.0], [1 / 3, -0.0]]))
    b'0.10000000000000001 2\\n0.33333333333333331 -0\\n'
    """
    a = _as_2d(array)
    if a.size < _SMALL_VALUES:
        return _format_small(a)
    return _format_fast(a)


def format_matrix_buffer(array):
    """``format_matrix`` as a bytes-like object (``bytes``, or a ``memoryview`` of the text buffer
    for large arrays, sparing the copy into ``bytes``) for writing to a file.  Releases the GIL while formatting, so several arrays
    can be formatted in parallel threads.

    Parameters
    ----------
    array : scalar, (N,) or (N, k) array_like
        As for :func:`format_matrix`.

    Returns
    -------
    bytes or memoryview
        The text of :func:`format_matrix`.
    """
    a = _as_2d(array)
    if a.size < _SMALL_VALUES:
        return _format_small(a)
    return memoryview(_format_fast_buffer(a))


def _format_fast(a: np.ndarray) -> bytes:
    """format_matrix of a 2-D float64 array in the numba kernel, Python's % for the odd value."""
    return _format_fast_buffer(a).tobytes()


def _format_fast_buffer(a: np.ndarray) -> np.ndarray:
    """The text of ``_format_fast`` as a uint8 array."""
    flat = np.ascontiguousarray(a).reshape(-1)
    nc = max(a.shape[1], 1)
    bits = flat.view(np.int64)
    out = np.empty(flat.size * 25 + 8, np.uint8)   # <= 24 characters + separator per value
    pos, i = 0, 0
    while True:
        pos, i = _format_into(flat, bits, nc, out, pos, i, _PAIRS)
        if i >= flat.size:
            return out[:pos]
        text = ("%.17g" % flat[i]).encode("ascii") + (b"\n" if (i + 1) % nc == 0 else b" ")
        out[pos:pos + len(text)] = np.frombuffer(text, np.uint8)
        pos += len(text)
        i += 1
