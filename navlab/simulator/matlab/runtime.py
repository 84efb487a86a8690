"""Run-time library of the code generated from Trajrate.m, and the error types of the Matlab subset.

Values: Python floats/bools (scalars) and tuples ``(rows, cols, data)`` with ``data`` column-major
(vectors and matrices); a 1x1 result is always returned as a scalar.  The helpers implement Matlab's
2003 semantics (scalar expansion, dimension checks, 1-based indexing) and raise
:class:`MatlabRuntimeError`, which :class:`~navlab.simulator.matlab.api.MatlabFunction` locates on
the ``.m`` line.  ``_RUNTIME`` is the namespace the generated function runs in.
"""

from __future__ import annotations

import math
import operator

from navlab.core.errors import NavlabError

SUBSET_HINT = " (navlab runs a subset of Matlab: see docs/trajrate.md)"


class MatlabSyntaxError(NavlabError):
    """A construct in an .m file that navlab cannot run; ``str()`` is ``file:line:column: message``."""

    def __init__(self, message, *, file=None, line=None, column=None):
        self.column = column
        super().__init__(message, file=file, line=line)

    def __str__(self) -> str:
        loc = [str(x) for x in (self.file, self.line, self.column) if x is not None]
        return (":".join(loc) + ": " if loc else "") + self.message


class MatlabRuntimeError(NavlabError):
    """An error while running an .m file (raised by the runtime helpers, located by the caller)."""


def _shape(x) -> str:
    return f"{x[0]}x{x[1]}" if type(x) is tuple else "1x1"


def _mk(r, c, d):
    return d[0] if r == 1 and c == 1 else (r, c, d)


def _ew1(f, x):
    """Element-wise f of a scalar or matrix."""
    if type(x) is tuple:
        return (x[0], x[1], tuple(map(f, x[2])))
    return f(x)


def _ew2(f, a, b, op):
    """Element-wise f(a, b) with scalar expansion; equal shapes otherwise (Matlab 2003 rules)."""
    if type(a) is tuple:
        if type(b) is tuple:
            if a[0] != b[0] or a[1] != b[1]:
                raise MatlabRuntimeError(f"matrix dimensions must agree for '{op}': "
                                         f"{_shape(a)} and {_shape(b)}")
            return (a[0], a[1], tuple(map(f, a[2], b[2])))
        return (a[0], a[1], tuple([f(x, b) for x in a[2]]))
    if type(b) is tuple:
        return (b[0], b[1], tuple([f(a, y) for y in b[2]]))
    return f(a, b)


def _lg(x) -> bool:
    """Scalar to logical (NaN cannot be converted, as in Matlab)."""
    if x != x:
        raise MatlabRuntimeError("NaN cannot be converted to a logical value")
    return x != 0


def _cond(x) -> bool:
    """Truth of an if condition: all elements nonzero (and not empty)."""
    if type(x) is not tuple:
        return _lg(x)
    return len(x[2]) > 0 and all([_lg(e) for e in x[2]])


def _sc(x) -> bool:
    """Operand of && and ||: must be a scalar."""
    if type(x) is tuple:
        raise MatlabRuntimeError(f"operands of && and || must be scalars, not {_shape(x)}")
    return _lg(x)


def _and(x, y):
    return _lg(x) and _lg(y)


def _or(x, y):
    return _lg(x) or _lg(y)


def _not(x):
    return _ew1(lambda e: not _lg(e), x)


def _neg(x):
    return _ew1(operator.neg, x)


def _tr(x):
    """Transpose ' or .' (real values)."""
    if type(x) is not tuple:
        return x
    r, c, d = x
    if r == 1 or c == 1:
        return (c, r, d)
    return (c, r, tuple(d[i + j * r] for i in range(r) for j in range(c)))


def _mul(a, b):
    """Matlab '*': scalar times anything, or the matrix product."""
    if type(a) is not tuple or type(b) is not tuple:
        return _ew2(operator.mul, a, b, "*")
    (ar, ac, ad), (br, bc, bd) = a, b
    if ac != br:
        raise MatlabRuntimeError(f"inner matrix dimensions must agree for '*': {_shape(a)} * "
                                 f"{_shape(b)} (use .* for element-wise products)")
    out = []
    for j in range(bc):
        col = bd[j * br:(j + 1) * br]
        for i in range(ar):
            out.append(math.fsum([ad[k * ar + i] * col[k] for k in range(ac)]))
    return _mk(ar, bc, tuple(out))


def _div(a, b):
    """Matlab '/': division by a scalar only."""
    if type(b) is tuple:
        raise MatlabRuntimeError(f"matrix division '/' by a {_shape(b)} matrix is not supported "
                                 f"(use ./ for element-wise division)")
    return _ew2(operator.truediv, a, b, "/")


def _pow(a, b):
    """Scalar power (math.pow: a complex or infinite result is an error)."""
    return math.pow(a, b)


def _mpow(a, b):
    """Matlab '^': scalars only (matrix powers are not supported)."""
    if type(a) is tuple or type(b) is tuple:
        raise MatlabRuntimeError(f"matrix power '^' of {_shape(a)} and {_shape(b)} is not "
                                 f"supported (use .^ for element-wise powers)")
    return math.pow(a, b)


def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else (0.0 if x == 0 else x))


def _floor(x):
    return float(math.floor(x)) if x - x == 0 else float(x)


def _ceil(x):
    return float(math.ceil(x)) if x - x == 0 else float(x)


def _fix(x):
    return float(math.trunc(x)) if x - x == 0 else float(x)


def _round(x):
    """Round half away from zero (Matlab's round, not Python's)."""
    if x - x != 0:
        return float(x)
    a = abs(x)
    y = math.floor(a)
    if a - y >= 0.5:
        y += 1
    return math.copysign(float(y), x)


def _mod(x, y):
    """Matlab mod: result has the sign of y; mod(x, 0) = x."""
    if y == 0:
        return float(x)
    r = math.fmod(x, y)
    if r != 0 and (r < 0) != (y < 0):
        r += y
    return r


def _rem(x, y):
    """Matlab rem: result has the sign of x; rem(x, 0) = NaN."""
    return math.nan if y == 0 else math.fmod(x, y)


def _min2(x, y):
    if x != x:
        return y
    if y != y:
        return x
    return y if y < x else x


def _max2(x, y):
    if x != x:
        return y
    if y != y:
        return x
    return y if y > x else x


def _minmax1(x, f, name):
    """min(v) / max(v): over a vector, or column-wise over a matrix (NaN ignored)."""
    if type(x) is not tuple:
        return x
    r, c, d = x
    if not d:
        raise MatlabRuntimeError(f"{name} of an empty array")
    cols = [d] if r == 1 or c == 1 else [d[j * r:(j + 1) * r] for j in range(c)]
    res = []
    for col in cols:
        m = math.nan
        for v in col:
            m = f(m, v)
        res.append(m)
    return _mk(1, len(res), tuple(res))


def _min1(x):
    return _minmax1(x, _min2, "min")


def _max1(x):
    return _minmax1(x, _max2, "max")


_RAD, _DEG = math.pi / 180.0, 180.0 / math.pi


def _rad(x):
    """NavLab's rad(): degrees to radians, x*pi/180 element-wise."""
    if type(x) is tuple:
        d = x[2]
        if len(d) == 3:
            return (x[0], x[1], (d[0] * math.pi / 180.0, d[1] * math.pi / 180.0,
                                 d[2] * math.pi / 180.0))
        return (x[0], x[1], tuple([e * math.pi / 180.0 for e in d]))
    return x * math.pi / 180.0


def _deg(x):
    """NavLab's deg(): radians to degrees, x*180/pi element-wise."""
    if type(x) is tuple:
        return (x[0], x[1], tuple([e * 180.0 / math.pi for e in x[2]]))
    return x * 180.0 / math.pi


def _dim(v, what) -> int:
    if type(v) is tuple or v != v or abs(v) == math.inf or v != math.floor(v):
        raise MatlabRuntimeError(f"{what}: size arguments must be integer scalars")
    return max(int(v), 0)


def _fill(value, *dims):
    """zeros(...) / ones(...): (), (n) for n x n, (r, c) or ([r c])."""
    if len(dims) == 1 and type(dims[0]) is tuple:
        if len(dims[0][2]) != 2:
            raise MatlabRuntimeError("zeros/ones: a size vector must have two elements")
        dims = dims[0][2]
    what = "zeros" if value == 0 else "ones"
    if not dims:
        return value
    r = _dim(dims[0], what)
    c = r if len(dims) == 1 else _dim(dims[1], what)
    return _mk(r, c, (value,) * (r * c))


def _posint(i, name, n=None):
    """A 1-based index as an int (must be a positive integer scalar, <= n when n is given)."""
    if type(i) is tuple:
        raise MatlabRuntimeError(f"index into '{name}' must be a scalar, not {_shape(i)} "
                                 f"(vector indices and ranges are not supported)")
    if not (i >= 1) or i == math.inf or i != math.floor(i):
        raise MatlabRuntimeError(f"index into '{name}' must be a positive integer, not {i!r}")
    k = int(i)
    if n is not None and k > n:
        raise MatlabRuntimeError(f"index out of range: {name}({k}) but '{name}' has {n} elements")
    return k


def _idx1(x, i, name):
    """x(i): linear index."""
    if type(x) is tuple:
        return x[2][_posint(i, name, len(x[2])) - 1]
    _posint(i, name, 1)
    return x


def _idx2(x, i, j, name):
    """x(i, j)."""
    r, c, d = x if type(x) is tuple else (1, 1, (x,))
    ki, kj = _posint(i, name), _posint(j, name)
    if ki > r or kj > c:
        raise MatlabRuntimeError(f"index out of range: {name}({ki},{kj}) but '{name}' is {r}x{c}")
    return d[(kj - 1) * r + ki - 1]


def _scalar_rhs(v, name):
    if type(v) is tuple:
        raise MatlabRuntimeError(f"cannot assign a {_shape(v)} value to one element of '{name}'")
    return v


def _set1(x, i, v, name):
    """x(i) = v, growing a vector with zeros like Matlab (x None: undefined, becomes a row)."""
    v = _scalar_rhs(v, name)
    k = _posint(i, name)
    if x is None:
        r, c, d = 1, 0, []
    elif type(x) is tuple:
        r, c, d = x[0], x[1], list(x[2])
    else:
        r, c, d = 1, 1, [x]
    n = r * c
    if k > n:
        if n == 0 or r == 1:
            r, c = 1, k
        elif c == 1:
            r = k
        else:
            raise MatlabRuntimeError(f"{name}({k}) = ...: cannot grow a {r}x{c} matrix with a "
                                     f"linear index")
        d.extend([0.0] * (k - n))
    d[k - 1] = v
    return _mk(r, c, tuple(d))


def _set2(x, i, j, v, name):
    """x(i, j) = v, growing the matrix with zeros like Matlab."""
    v = _scalar_rhs(v, name)
    ki, kj = _posint(i, name), _posint(j, name)
    r, c, d = (0, 0, ()) if x is None else (x if type(x) is tuple else (1, 1, (x,)))
    r2, c2 = max(r, ki), max(c, kj)
    if (r2, c2) != (r, c):
        new = [0.0] * (r2 * c2)
        for jj in range(c):
            new[jj * r2:jj * r2 + r] = d[jj * r:(jj + 1) * r]
        d = new
    else:
        d = list(d)
    d[(kj - 1) * r2 + ki - 1] = v
    return _mk(r2, c2, tuple(d))


def _cat(rows):
    """A matrix literal with non-scalar elements: [a, b; c, d] (horizontal, then vertical)."""
    blocks = []
    for row in rows:
        items = [x if type(x) is tuple else (1, 1, (x,)) for x in row]
        items = [it for it in items if it[0] * it[1] > 0]
        if not items:
            continue
        r = items[0][0]
        if any(it[0] != r for it in items):
            raise MatlabRuntimeError("dimensions of arrays being concatenated are not consistent: "
                                     + ", ".join(_shape(it) for it in items) + " in one row")
        blocks.append((r, sum(it[1] for it in items), sum((it[2] for it in items), ())))
    if not blocks:
        return (0, 0, ())
    c = blocks[0][1]
    if any(b[1] != c for b in blocks):
        raise MatlabRuntimeError("dimensions of arrays being concatenated are not consistent: "
                                 "rows of " + ", ".join(str(b[1]) for b in blocks) + " columns")
    rr = sum(b[0] for b in blocks)
    data = []
    for j in range(c):
        for r, _, d in blocks:
            data.extend(d[j * r:(j + 1) * r])
    return _mk(rr, c, tuple(data))


def _range(a, s, b):
    """The elements of a:s:b as a tuple of floats (Matlab's colon with its round-off tolerance)."""
    for v in (a, s, b):
        if type(v) is tuple:
            raise MatlabRuntimeError(f"range bounds must be scalars, not {_shape(v)}")
        if v != v or abs(v) == math.inf:
            raise MatlabRuntimeError("range bounds must be finite numbers")
    if s == 0 or (b - a) / s < 0:
        return ()
    tol = 2.0 * 2.220446049250313e-16 * max(abs(a), abs(b)) / abs(s)
    n = int(math.floor((b - a) / s + tol))
    if n > 10_000_000:
        raise MatlabRuntimeError(f"range with {n + 1} elements is too long")
    last = b if abs(a + n * s - b) <= tol * abs(s) else a + n * s
    half = n // 2
    return tuple([a + k * s for k in range(half + 1)] + [last - (n - k) * s
                                                         for k in range(half + 1, n + 1)])


def _rangev(a, s, b):
    """a:s:b as a value (a row vector)."""
    d = _range(a, s, b)
    return _mk(1, len(d), d)


def _forcols(x):
    """What 'for v = x' iterates over: the columns of x (the elements of a row vector)."""
    if type(x) is not tuple:
        return (x,)
    r, c, d = x
    if r == 1:
        return d
    return tuple(_mk(r, 1, d[j * r:(j + 1) * r]) for j in range(c))


def _out3(x, name, where=""):
    """An output at the end of the function: a 3-element row or column vector -> 3-tuple."""
    if type(x) is tuple and len(x[2]) == 3 and (x[0] == 1 or x[1] == 1):
        return x[2]
    raise MatlabRuntimeError(f"at the end of the function '{name}' must be a 3-element vector, "
                             f"but it is {_shape(x)}{where}")


_RUNTIME = {k: v for k, v in globals().items() if k.startswith("_") and callable(v)}
_RUNTIME.update({
    "_sin": math.sin, "_cos": math.cos, "_tan": math.tan, "_asin": math.asin, "_acos": math.acos,
    "_atan": math.atan, "_sqrt": math.sqrt, "_exp": math.exp, "_log": math.log, "_abs": abs,
    "_atan2": math.atan2, "_op_add": operator.add, "_op_sub": operator.sub,
    "_op_mul": operator.mul, "_op_div": operator.truediv, "_op_eq": operator.eq,
    "_op_ne": operator.ne, "_op_lt": operator.lt, "_op_le": operator.le, "_op_gt": operator.gt,
    "_op_ge": operator.ge, "_Z31": (3, 1, (0.0, 0.0, 0.0)), "__builtins__": {}})
_RUNTIME["__builtins__"] = {"NameError": NameError, "locals": locals}
