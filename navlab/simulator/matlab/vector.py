"""A compiled Trajrate.m evaluated for a chunk of steps at once (:mod:`navlab.simulator.lanes`).

:class:`MatlabLanes` walks the same :class:`~navlab.simulator.matlab.parser.Program` the compiler
translated, with every variable a lane value: scalars are uniform Python numbers or numpy arrays
(one entry per step), matrices the runtime's ``(rows, cols, data)`` tuples with such leaves.  Each
operation is the one the generated per-step code performs (the compiler's folding and kinds do
not change a value: the same IEEE operations on the same doubles); the structural helpers of
:mod:`~navlab.simulator.matlab.runtime` (concatenation, transpose, indexing, ``zeros``) are called
as they are, every scalar function per lane on Python numbers.  Errors, non-uniform structures,
lane-dependent indices or loop ranges raise :class:`~navlab.simulator.lanes.Fallback`; the caller
then runs the chunk step by step, which gives the user's error message.
"""

from __future__ import annotations

import math
import operator
from itertools import repeat

import numpy as np

from navlab.simulator import lanes as LN
from navlab.simulator.lanes import Fallback, Lanes, is_lane
from navlab.simulator.matlab import runtime as RT
from navlab.simulator.matlab.compiler import _CONSTANTS, _FUNC1, _FUNC2, OMG_DEG
from navlab.simulator.matlab.parser import (_CMP, Apply, Assign, Bin, ExprStmt, For, If, Jump,
                                            Matrix, Name, Num, Range, Un)

__all__ = ["MatlabLanes"]

_ARITH = {"+": operator.add, "-": operator.sub, "*": operator.mul, ".*": operator.mul,
          "/": operator.truediv, "./": operator.truediv}
_COMPARE = {"==": operator.eq, "~=": operator.ne, "<": operator.lt, "<=": operator.le,
            ">": operator.gt, ">=": operator.ge}
_PI = 3.141592653589793
_Z31 = RT._RUNTIME["_Z31"]


# --- leaves: a uniform Python number or a lane array -------------------------------------------
def _num(x):
    """Python's bool -> int promotion of an arithmetic operand."""
    if is_lane(x):
        return x.astype(np.int64) if x.dtype == np.bool_ else x
    if type(x) is bool:
        return int(x)
    if type(x) is int and not -LN.INT_BOUND < x < LN.INT_BOUND:
        raise Fallback
    return x


def _arith(op, a, b):
    """``a op b`` for + - * /, as Python does it on each lane (division by zero: Fallback)."""
    if not is_lane(a) and not is_lane(b):
        return op(a, b)
    return LN.number_arith(op, _num(a), _num(b))


def _compare(op, a, b):
    if not is_lane(a) and not is_lane(b):
        return op(a, b)
    return op(_num(a), _num(b))


def _floats(*xs) -> bool:
    """Every argument a float64 lane array or a Python float: then every scalar function of the
    runtime (math's, _sign, _floor, _mod, _min2, ...) returns a float on every lane."""
    return all(x.dtype == np.float64 if is_lane(x) else type(x) is float for x in xs)


def _map1(f, x):
    """f per lane (on the Python numbers the per-step code sees)."""
    if not is_lane(x):
        return f(x)
    if x.dtype == np.float64:
        return np.fromiter(map(f, x.tolist()), np.float64, len(x))
    return LN.from_list(list(map(f, x.tolist())), True)


def _map2(f, a, b):
    if not is_lane(a) and not is_lane(b):
        return f(a, b)
    n = len(a) if is_lane(a) else len(b)
    la = a.tolist() if is_lane(a) else repeat(a, n)
    lb = b.tolist() if is_lane(b) else repeat(b, n)
    if _floats(a, b):
        return np.fromiter(map(f, la, lb), np.float64, n)
    return LN.from_list(list(map(f, la, lb)), True)


def _truth(x):
    """``_lg``: a scalar as a logical, per lane (NaN: Fallback)."""
    if not is_lane(x):
        return RT._lg(x)
    if x.dtype == np.bool_:
        return x
    if x.dtype == np.float64 and np.isnan(x).any():
        raise Fallback
    return x != 0


def _and(x, y):
    return _truth(x) & _truth(y) if is_lane(x) or is_lane(y) else RT._and(x, y)


def _or(x, y):
    return _truth(x) | _truth(y) if is_lane(x) or is_lane(y) else RT._or(x, y)


def _neg(x):
    return -x if not is_lane(x) else -_num(x)


def _ew1(f, x):
    return (x[0], x[1], tuple(f(e) for e in x[2])) if type(x) is tuple else f(x)


def _ew2(f, a, b):
    """Element-wise with scalar expansion (runtime._ew2's rules; a mismatch is Fallback)."""
    if type(a) is tuple:
        if type(b) is tuple:
            if a[0] != b[0] or a[1] != b[1]:
                raise Fallback
            return (a[0], a[1], tuple(map(f, a[2], b[2])))
        return (a[0], a[1], tuple(f(x, b) for x in a[2]))
    if type(b) is tuple:
        return (b[0], b[1], tuple(f(a, y) for y in b[2]))
    return f(a, b)


def _fsum(parts):
    """math.fsum of per-lane products."""
    if not any(is_lane(p) for p in parts):
        return math.fsum(parts)
    n = next(len(p) for p in parts if is_lane(p))
    cols = [p.tolist() if is_lane(p) else repeat(p, n) for p in parts]
    return LN.from_list([math.fsum(v) for v in zip(*cols)], True)


def _matmul(a, b):
    """runtime._mul: scalar expansion, or the matrix product with fsum per element."""
    if type(a) is not tuple or type(b) is not tuple:
        return _ew2(lambda x, y: _arith(operator.mul, x, y), a, b)
    (ar, ac, ad), (br, bc, bd) = a, b
    if ac != br:
        raise Fallback
    out = []
    for j in range(bc):
        col = bd[j * br:(j + 1) * br]
        for i in range(ar):
            out.append(_fsum([_arith(operator.mul, ad[k * ar + i], col[k]) for k in range(ac)]))
    return RT._mk(ar, bc, tuple(out))


def _leaves(v):
    if type(v) is tuple:
        return ("m", v[0], v[1]), list(v[2])
    return ("s",), [v]


def _build(tpl, leaves):
    return (tpl[1], tpl[2], tuple(leaves)) if tpl[0] == "m" else leaves[0]


def _uniform(*values) -> None:
    """Fallback unless every value (a leaf or a matrix) is the same on every lane."""
    for v in values:
        if any(is_lane(x) for x in _leaves(v)[1]):
            raise Fallback


def _reindex(value, pos):
    if pos is None:
        return value
    tpl, leaves = _leaves(value)
    return _build(tpl, [LN.take(x, pos) for x in leaves])


class MatlabLanes(LN.Walker):
    """``(t, h) -> (omg_LB_B_a (n, 3), v_EB_B_d_a (n, 3))`` of a compiled Trajrate.m for n
    steps (``t`` (n,) [s], ``h`` [s] scalar or (n,)), bit for bit the per-step results, or
    :class:`~navlab.simulator.lanes.Fallback`.

    Parameters
    ----------
    program : navlab.simulator.matlab.parser.Program
        The parsed file.
    compiler : navlab.simulator.matlab.compiler._Compiler
        Its compiler after ``generate()`` (variables, inputs, defaults, outputs).
    """

    def __init__(self, program, compiler):
        self.prog = program
        self.variables = set(compiler.variables)
        self.inputs = list(compiler.inputs)
        self.defaults = list(compiler.defaults)
        self.omg_from_deg = compiler.omg_from_deg
        self.outputs = compiler.outputs
        self._const: dict = {}

    def __call__(self, t, h):
        t = np.ascontiguousarray(t, dtype=np.float64)
        n = len(t)
        self.scope = LN.Scope(n, _leaves, _build, mixed_numbers=True)
        self.out = LN.Outputs(n)
        lanes = Lanes(n)
        h = np.ascontiguousarray(h, dtype=np.float64) if np.ndim(h) else float(h)
        for name, value in zip(self.inputs, (t, h)):
            self.scope.write(name, value, lanes)
        for name in self.defaults:
            self.scope.write(name, _Z31, lanes)
        return self.guarded(lambda: self._run(lanes))

    def _run(self, lanes: Lanes):
        rest = self.block(self.prog.body, lanes, None)
        self.out.add(rest, self.final(rest))
        return self.out.result()

    # -- statements

    def statement(self, st, lanes: Lanes, loop) -> Lanes:
        if isinstance(st, Assign):
            if st.idx is None:
                self.scope.write(st.name, self.ex(st.expr, lanes), lanes)
                return lanes
            old = self.old_value(st.name, lanes)
            idx = [self.ex(i, lanes) for i in st.idx]
            v = self.ex(st.expr, lanes)
            _uniform(*idx)
            f = RT._set1 if len(idx) == 1 else RT._set2
            self.scope.write(st.name, f(old, *idx, v, st.name), lanes)
            return lanes
        if isinstance(st, ExprStmt):
            self.ex(st.expr, lanes)
            return lanes
        if isinstance(st, If):
            return LN.run_if(st.clauses, st.orelse, lanes, self.condition,
                             lambda body, ln: self.block(body, ln, loop), lanes.n)
        if isinstance(st, For):
            return self.for_loop(st, lanes)
        if isinstance(st, Jump):
            if st.what == "return":
                self.out.add(lanes, self.final(lanes))
            elif st.what == "break":
                loop.broken.append(lanes)
            else:
                loop.continued.append(lanes)
            return Lanes(lanes.n, np.zeros(0, np.int64))
        raise Fallback

    def old_value(self, name, lanes):
        """The variable before an indexed assignment (None where it was never assigned)."""
        if name not in self.scope:
            return None
        d = self.scope.defined.get(name)
        if d is not None:
            here = d if lanes.all else d[lanes.idx]
            if not here.any():
                return None
            if not here.all():
                raise Fallback
        return self.scope.read(name, lanes)

    def for_loop(self, st: For, lanes: Lanes) -> Lanes:
        if isinstance(st.expr, Range):
            r = st.expr
            a, b = self.ex(r.a, lanes), self.ex(r.b, lanes)
            s = self.ex(r.s, lanes) if r.s is not None else 1.0
            _uniform(a, s, b)
            items = RT._range(a, s, b)
        else:
            items = RT._forcols(self.ex(st.expr, lanes))

        def assign(item, now: Lanes, start: Lanes):
            self.scope.write(st.var, _reindex(item, now.within(start)), now)

        return LN.run_for(items, lanes, assign, self.block, st.body, lanes.n)

    def condition(self, cond, lanes: Lanes):
        """The truth of an if condition (runtime._cond / _lg) per lane."""
        c = self.ex(cond, lanes)
        if type(c) is not tuple:
            return _truth(c)
        if not c[2]:
            return False
        out = True
        for e in c[2]:                      # every element is converted (NaN anywhere: error)
            tr = _truth(e)
            out = tr if out is True else (out & tr)
        return out

    def final(self, lanes: Lanes):
        """The two outputs at ``lanes`` as two triples of leaves (runtime._out3)."""
        names = [OMG_DEG if self.omg_from_deg else self.outputs[0], self.outputs[1]]
        outs = []
        for k, name in enumerate(names):
            if name not in self.scope:
                raise Fallback
            x = self.scope.read(name, lanes)
            if k == 0 and self.omg_from_deg:
                x = _ew1(lambda e: _arith(operator.truediv, _arith(operator.mul, e, _PI), 180.0), x)
            if not (type(x) is tuple and len(x[2]) == 3 and (x[0] == 1 or x[1] == 1)):
                raise Fallback
            outs.append(x[2])
        return outs

    # -- expressions: the value at ``lanes``
    def is_const(self, n) -> bool:
        """Whether the compiler folds node ``n`` to a constant (its ``fold``: every part a
        constant); a folded int becomes a float there, which ``ex`` repeats."""
        key = id(n)
        c = self._const.get(key)
        if c is None:
            if isinstance(n, Num):
                c = True
            elif isinstance(n, Name):
                c = n.name not in self.variables
            elif isinstance(n, Apply):
                c = n.name not in self.variables and all(self.is_const(a) for a in n.args)
            elif isinstance(n, Matrix):
                c = all(self.is_const(e) for row in n.rows for e in row)
            elif isinstance(n, Un):
                c = self.is_const(n.a)
            elif isinstance(n, Bin):
                c = self.is_const(n.a) and self.is_const(n.b)
            elif isinstance(n, Range):
                c = all(self.is_const(x) for x in (n.a, n.s, n.b) if x is not None)
            else:
                c = False
            self._const[key] = c
        return c

    def ex(self, n, lanes: Lanes):
        v = self._ex(n, lanes)
        if type(v) is int and self.is_const(n):
            return float(v)
        return v

    def _ex(self, n, lanes: Lanes):
        if isinstance(n, Num):
            return n.val
        if isinstance(n, Name):
            if n.name in self.variables:
                return self.var(n.name, lanes)
            return self.call(n.name, [], lanes)
        if isinstance(n, Apply):
            if n.name in self.variables:
                x = self.var(n.name, lanes)
                if not n.args:
                    return x
                idx = [self.ex(a, lanes) for a in n.args]
                _uniform(*idx)
                return RT._idx1(x, idx[0], n.name) if len(idx) == 1 else \
                    RT._idx2(x, idx[0], idx[1], n.name)
            return self.call(n.name, n.args, lanes)
        if isinstance(n, Matrix):
            return self.matrix(n, lanes, transpose=False)
        if isinstance(n, Un):
            return self.unary(n, lanes)
        if isinstance(n, Bin):
            return self.binary(n, lanes)
        if isinstance(n, Range):
            a, b = self.ex(n.a, lanes), self.ex(n.b, lanes)
            s = self.ex(n.s, lanes) if n.s is not None else 1.0
            _uniform(a, s, b)
            return RT._rangev(a, s, b)
        raise Fallback

    def var(self, name, lanes):
        if name not in self.scope:
            raise Fallback                  # used before it is assigned
        return self.scope.read(name, lanes)

    def call(self, name, args, lanes):
        if name in _CONSTANTS:
            return _CONSTANTS[name]
        parts = [self.ex(a, lanes) for a in args]
        if name in ("zeros", "ones"):
            _uniform(*parts)
            return RT._fill(0.0 if name == "zeros" else 1.0, *parts)
        if name in ("rad", "deg"):
            k, d = (_PI, 180.0) if name == "rad" else (180.0, _PI)
            return _ew1(lambda e: _arith(operator.truediv, _arith(operator.mul, e, k), d),
                        parts[0])
        if name in _FUNC1:
            f = RT._RUNTIME[_FUNC1[name]]
            return _ew1(lambda e: _map1(f, e), parts[0])
        if name in _FUNC2:
            f = RT._RUNTIME[_FUNC2[name]]
            return _ew2(lambda x, y: _map2(f, x, y), parts[0], parts[1])
        if name in ("min", "max"):
            f2 = RT._min2 if name == "min" else RT._max2
            if len(parts) == 2:
                return _ew2(lambda x, y: _map2(f2, x, y), parts[0], parts[1])
            x = parts[0]
            if type(x) is not tuple:
                return x
            return RT._minmax1(x, lambda m, v: _map2(f2, m, v), name)
        raise Fallback

    def matrix(self, n: Matrix, lanes, transpose: bool):
        rows = [[self.ex(e, lanes) for e in row] for row in n.rows]
        parts = [p for row in rows for p in row]
        if all(type(p) is not tuple for p in parts):
            if len(parts) == 1:
                return parts[0]
            if any(len(r) != len(rows[0]) for r in rows):
                raise Fallback
            nr, nc = len(rows), len(rows[0])
            if transpose:
                cols, (nr, nc) = rows, (nc, nr)
            else:
                cols = [[rows[i][j] for i in range(nr)] for j in range(nc)]
            return (nr, nc, tuple(p for col in cols for p in col))
        m = RT._cat(tuple(tuple(r) for r in rows))
        return RT._tr(m) if transpose else m

    def unary(self, n: Un, lanes):
        if n.op == "'" and isinstance(n.a, Matrix):
            return self.matrix(n.a, lanes, transpose=True)
        a = self.ex(n.a, lanes)
        if n.op == "'":
            return RT._tr(a)
        if n.op == "-":
            return _ew1(_neg, a)
        if n.op == "+":
            return a if type(a) is tuple else _num(a)
        return _ew1(lambda e: ~_truth(e) if is_lane(e) else not RT._lg(e), a)      # ~

    def binary(self, n: Bin, lanes):
        op = n.op
        if op in ("&&", "||"):
            return self.short_circuit(n, lanes)
        a, b = self.ex(n.a, lanes), self.ex(n.b, lanes)
        if op in ("&", "|"):
            return _ew2(_and if op == "&" else _or, a, b)
        if op in _CMP:
            f = _COMPARE[op]
            return _ew2(lambda x, y: _compare(f, x, y), a, b)
        if op in (".^", "^"):
            if op == "^" and (type(a) is tuple or type(b) is tuple):
                raise Fallback              # matrix power: an error per step
            return _ew2(lambda x, y: _map2(math.pow, x, y), a, b)
        if op == "*":
            return _matmul(a, b)
        if op == "/" and type(b) is tuple:
            raise Fallback
        f = _ARITH[op]
        return _ew2(lambda x, y: _arith(f, x, y), a, b)

    def short_circuit(self, n: Bin, lanes: Lanes):
        """&& and ||: the right operand only on the lanes that need it."""
        a = self.ex(n.a, lanes)
        if type(a) is tuple:
            raise Fallback
        ta = _truth(a)
        need, _ = lanes.split(ta if n.op == "&&" else ~ta if is_lane(ta) else not ta)
        if need.empty:
            return ta if is_lane(ta) else bool(ta)
        b = self.ex(n.b, need)
        if type(b) is tuple:
            raise Fallback
        tb = _truth(b)
        if not is_lane(ta):
            return tb                       # every lane needed b
        out = ta.copy()
        pos = need.within(lanes)
        out[slice(None) if pos is None else pos] = tb
        return out
