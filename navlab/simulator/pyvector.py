"""A ``trajrate.py`` function evaluated for a chunk of steps at once (:mod:`navlab.simulator.lanes`).

:func:`python_lanes` reads the function's source (the file navlab-sim loaded) and, when its body
stays inside a small pure subset of Python, returns a :class:`PythonLanes` evaluator; otherwise
None (the function is then called once per step, as always).  The subset:

* statements: ``x = e``, ``a, b = e``, ``x += e`` (numbers), ``if/elif/else``, ``for x in
  <tuple, list or range(...)>`` with ``break``/``continue``, ``return``, ``pass``, a docstring,
  ``raise`` (its lanes fall back to the per-step call, which raises);
* expressions: numbers, ``True``/``False``, names (arguments, locals, module-level numbers and
  tuples/lists of numbers), ``+ - * / ** % //``, unary ``- + not``, comparisons (chained),
  ``and``/``or``, ``a if c else b``, tuples and lists (indexing and slicing by constants,
  concatenation, repetition), ``math.<anything>`` and the builtins ``abs min max float int
  round sum len tuple list range pow bool``, generator expressions and list comprehensions
  over tuples/lists/ranges inside those calls.

Semantics are Python's, per lane: + - * / and comparisons are IEEE operations on the same
doubles (a zero divisor falls back: Python raises), every function is called per lane on Python
numbers, and anything whose type or structure differs between lanes falls back.  A module-level
name is read from the function's globals at every chunk, as the per-step call reads it.
"""

from __future__ import annotations

import __future__
import ast
import builtins
import math
import operator
import types
from itertools import repeat
from pathlib import Path

import numpy as np

from navlab.simulator import lanes as LN
from navlab.simulator.lanes import Fallback, Lanes, is_lane

__all__ = ["python_lanes", "PythonLanes"]

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow, ast.Mod: operator.mod,
           ast.FloorDiv: operator.floordiv}
_CMPOPS = {ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt,
           ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge}
_BUILTINS = {getattr(builtins, n) for n in ("abs", "min", "max", "float", "int", "round", "sum",
                                            "len", "tuple", "list", "range", "pow", "bool")}
#: functions that return a float for float arguments (or raise)
_FLOAT_FUNCS = [getattr(math, n) for n in (
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh",
    "acosh", "atanh", "exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "sqrt", "cbrt",
    "pow", "hypot", "degrees", "radians", "fabs", "fmod", "copysign", "erf", "erfc", "gamma",
    "lgamma", "remainder") if hasattr(math, n)] + [abs, float, min, max, operator.mod,
                                                    operator.floordiv]
_FUTURE_FLAGS = 0
for _f in __future__.all_feature_names:
    _FUTURE_FLAGS |= getattr(__future__, _f).compiler_flag
_ITERABLE_CALLS = {"tuple", "list", "sum", "min", "max"}     # calls that take a generator
_NODES = (ast.Assign, ast.AugAssign, ast.If, ast.For, ast.Return, ast.Pass, ast.Expr, ast.Break,
          ast.Continue, ast.Raise, ast.Constant, ast.Name, ast.Load, ast.Store, ast.BinOp,
          ast.UnaryOp, ast.USub, ast.UAdd, ast.Not, ast.BoolOp, ast.And, ast.Or, ast.Compare,
          ast.IfExp, ast.Call, ast.Attribute, ast.Tuple, ast.List, ast.Subscript, ast.Slice,
          ast.GeneratorExp, ast.ListComp, ast.comprehension, *_BINOPS, *_CMPOPS)


class Seq:
    """A tuple, list or range value: ``kind`` ('tuple', 'list', 'range') and its ``items``."""

    __slots__ = ("kind", "items")

    def __init__(self, kind: str, items):
        self.kind, self.items = kind, tuple(items)


class _Ref:
    """A module or function the subset may call (math, math.f, a builtin)."""

    __slots__ = ("obj",)

    def __init__(self, obj):
        self.obj = obj


def _leaf_class(x) -> str:
    if is_lane(x):
        return {np.dtype(np.float64): "f", np.dtype(bool): "b", np.dtype(np.int64): "i"}[x.dtype]
    t = type(x)
    if t is float:
        return "f"
    if t is bool:
        return "b"
    if t is int:
        return "i"
    raise Fallback


def _leaves(v):
    if type(v) is Seq:
        parts = [_leaves(x) for x in v.items]
        return (v.kind, tuple(p[0] for p in parts)), [leaf for p in parts for leaf in p[1]]
    return (_leaf_class(v),), [v]


def _build(tpl, leaves):
    it = iter(leaves)

    def make(t):
        if len(t) == 1:
            return next(it)
        return Seq(t[0], [make(c) for c in t[1]])
    return make(tpl)


def _from_python(x, depth=0):
    """A module-level value as a lane value (numbers, tuples/lists of numbers), else Fallback."""
    t = type(x)
    if t in (float, int, bool):
        if t is int and not -LN.INT_BOUND < x < LN.INT_BOUND:
            raise Fallback
        return x
    if t in (tuple, list) and depth < 4:
        return Seq(t.__name__, [_from_python(e, depth + 1) for e in x])
    raise Fallback


def _as_python(v):
    """The Python value of a uniform lane value (numbers, tuples and lists)."""
    if type(v) is Seq:
        if v.kind == "range":
            raise Fallback
        items = [_as_python(x) for x in v.items]
        return tuple(items) if v.kind == "tuple" else items
    if is_lane(v):
        raise Fallback
    return v


def _per_lane(f, args, n: int | None):
    """f(*args) on every lane (args: numbers or tuples/lists of numbers), as a lane value of
    the results (Python numbers, all of one type)."""
    if n is None:
        return f(*[_as_python(a) for a in args])
    if any(f is g for g in _FLOAT_FUNCS) and all(
            x.dtype == np.float64 if is_lane(x) else type(x) is float for x in args):
        cols = [a.tolist() if is_lane(a) else repeat(a, n) for a in args]
        return np.fromiter(map(f, *cols), np.float64, n)       # floats in, a float out
    cols = []
    for a in args:
        if is_lane(a):
            cols.append(a.tolist())
        elif type(a) is Seq and _lanes_of(a) is not None:
            tpl, leaves = _leaves(a)
            lists = [x.tolist() if is_lane(x) else repeat(x, n) for x in leaves]
            cols.append([_as_python(_build(tpl, list(v))) for v in zip(*lists)])
        else:
            cols.append(repeat(_as_python(a), n))
    return LN.from_list(list(map(f, *cols)), False)


def _lanes_of(*values) -> int | None:
    for v in values:
        for x in _leaves(v)[1]:
            if is_lane(x):
                return len(x)
    return None


def _truth(x):
    """Python's truth of a value, per lane."""
    if type(x) is Seq:
        return len(x.items) > 0
    if not is_lane(x):
        return bool(x)
    return x if x.dtype == np.bool_ else x != 0


def _merge(a, pos_a, b, pos_b, n: int):
    """One value on n lanes: ``a`` at the positions ``pos_a``, ``b`` at ``pos_b`` (together all
    of them; the same structure and leaf types, else Fallback)."""
    ta, la = _leaves(a)
    tb, lb = _leaves(b)
    if ta != tb:
        raise Fallback
    out = []
    for x, y in zip(la, lb):
        if not is_lane(x) and not is_lane(y) and LN.same_uniform(x, y):
            out.append(x)
            continue
        arr = np.empty(n, LN._dtype_of(x))
        arr[pos_a] = x
        arr[pos_b] = y
        out.append(arr)
    return _build(ta, out)


def _spread(value, pos, n: int, fill):
    """``value`` given at the positions ``pos`` of n lanes, ``fill`` (a value of the same
    structure on all n lanes) elsewhere."""
    if pos is None:
        return value
    tv, lv = _leaves(value)
    tf, lf = _leaves(fill)
    if tv != tf:
        raise Fallback
    out = []
    for x, y in zip(lv, lf):
        arr = LN.widen(y, n).copy()
        arr[pos] = x
        out.append(arr)
    return _build(tv, out)


def _arith(op, a, b):
    """A binary operator on two leaves (numbers), Python's semantics per lane."""
    if not is_lane(a) and not is_lane(b):
        return op(a, b)
    for x in (a, b):
        if is_lane(x) and x.dtype == np.bool_:
            raise Fallback                  # bool arithmetic makes ints: not worth it
        if type(x) is int and not -LN.INT_BOUND < x < LN.INT_BOUND:
            raise Fallback
    if op in (operator.add, operator.sub, operator.mul, operator.truediv):
        x = int(a) if type(a) is bool else a
        y = int(b) if type(b) is bool else b
        return LN.number_arith(op, x, y)
    return _per_lane(op, (a, b), len(a) if is_lane(a) else len(b))


def _binop(op, a, b):
    if type(a) is Seq or type(b) is Seq:
        if op is operator.add and type(a) is Seq and type(b) is Seq and a.kind == b.kind \
                and a.kind != "range":
            return Seq(a.kind, a.items + b.items)
        if op is operator.mul:
            s, k = (a, b) if type(a) is Seq else (b, a)
            if type(s) is Seq and s.kind != "range" and type(k) in (int, bool):
                return Seq(s.kind, s.items * int(k))
        raise Fallback
    return _arith(op, a, b)


def _compare(op, a, b):
    if type(a) is Seq or type(b) is Seq:
        raise Fallback
    if not is_lane(a) and not is_lane(b):
        return op(a, b)
    for x in (a, b):
        if type(x) is int and not -LN.INT_BOUND < x < LN.INT_BOUND:
            raise Fallback
    return op(a, b)


class _Checker(ast.NodeVisitor):
    """Whether a function body is inside the subset; collects its local names."""

    def __init__(self):
        self.locals: set = set()
        self.ok = True

    def generic_visit(self, node):
        if not isinstance(node, _NODES):
            self.ok = False
            return
        if isinstance(node, ast.Call):
            if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
                self.ok = False
                return
            for a in node.args:
                if isinstance(a, ast.GeneratorExp) and not (
                        isinstance(node.func, ast.Name) and node.func.id in _ITERABLE_CALLS
                        or isinstance(node.func, ast.Attribute)):
                    self.ok = False
        if isinstance(node, ast.GeneratorExp | ast.ListComp):
            if len(node.generators) != 1 or node.generators[0].ifs or \
                    node.generators[0].is_async or not isinstance(node.generators[0].target,
                                                                 ast.Name):
                self.ok = False
                return
        if isinstance(node, ast.Attribute) and not isinstance(node.value, ast.Name):
            self.ok = False
        if isinstance(node, ast.Constant) and type(node.value) not in (int, float, bool, str):
            self.ok = False
        if isinstance(node, ast.Raise):
            return                          # never evaluated: its lanes fall back
        if isinstance(node, ast.Assign | ast.AugAssign | ast.For):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for tg in targets:
                self._targets(tg)
        super().generic_visit(node)

    def _targets(self, tg):
        if isinstance(tg, ast.Name):
            self.locals.add(tg.id)
        elif isinstance(tg, ast.Tuple | ast.List):
            for e in tg.elts:
                self._targets(e)
        else:
            self.ok = False


def python_lanes(func, source: str | None = None, filename=None) -> "PythonLanes | None":
    """The lane evaluator of the function ``func``, or None when it is outside the subset
    (module docstring).

    Parameters
    ----------
    func : callable
        The user's ``trajrate(t, h)``.
    source, filename : str, path
        The module source it was compiled from and its file name (the trajrate.py navlab-sim
        loaded); a function of another module (imported by trajrate.py) is read from its own
        file.  The definition found is compiled again and must give ``func``'s very byte code.
    """
    if type(func) is not types.FunctionType or func.__closure__ or func.__defaults__ \
            or func.__kwdefaults__:
        return None
    code = func.__code__
    if code.co_argcount != 2 or code.co_kwonlyargcount or code.co_posonlyargcount \
            or code.co_flags & (0x04 | 0x08 | 0x20 | 0x80 | 0x100 | 0x200):
        return None
    if source is None or code.co_filename != str(filename):
        try:
            source = Path(code.co_filename).read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError):
            return None
    try:
        tree = ast.parse(source, code.co_filename)
        flags = code.co_flags & _FUTURE_FLAGS       # compiled as func was (its __future__s)
        same = _compiled_codes(compile(source, code.co_filename, "exec", flags=flags,
                                       dont_inherit=True), code)
    except (SyntaxError, ValueError):
        return None
    defs = [d for d in ast.walk(tree) if isinstance(d, ast.FunctionDef)
            and d.lineno == code.co_firstlineno and d.name == code.co_name]
    if len(defs) != 1 or not same:
        return None
    d = defs[0]
    a = d.args
    if d.decorator_list or a.vararg or a.kwarg or a.kwonlyargs or a.defaults or a.posonlyargs \
            or len(a.args) != 2:
        return None
    chk = _Checker()
    for st in d.body:
        chk.visit(st)
    if not chk.ok:
        return None
    return PythonLanes(func, d, chk.locals | {a.args[0].arg, a.args[1].arg})


def _compiled_codes(module_code, code) -> bool:
    """True when compiling the source gives exactly one function code object equal to ``code``
    (the source analysed is the one the function was compiled from)."""
    stack, found = [module_code], 0
    while stack:
        c = stack.pop()
        for k in c.co_consts:
            if isinstance(k, types.CodeType):
                if k.co_name == code.co_name and k.co_firstlineno == code.co_firstlineno:
                    found += 1 if k == code else 2
                stack.append(k)
    return found == 1


class PythonLanes(LN.Walker):
    """``(t, h) -> (omg_LB_B_a (n, 3), v_EB_B_d_a (n, 3))`` of a ``trajrate(t, h)`` inside the
    subset, for n steps (``t`` (n,) [s], ``h`` [s] scalar or (n,)), bit for bit the per-step
    results, or :class:`~navlab.simulator.lanes.Fallback`.

    Parameters
    ----------
    func : function
        The user's function (its globals are read at every call).
    node : ast.FunctionDef
        Its definition.
    local_names : set of str
        The names local to it (arguments and assigned names).
    """

    def __init__(self, func, node: ast.FunctionDef, local_names: set):
        self.func, self.node, self.locals = func, node, local_names
        self.args = [a.arg for a in node.args.args]

    def __call__(self, t, h):
        t = np.ascontiguousarray(t, dtype=np.float64)
        n = len(t)
        self.scope = LN.Scope(n, _leaves, _build, mixed_numbers=False)
        self.out = LN.Outputs(n)
        self.comp: list[dict] = []
        lanes = Lanes(n)
        h = np.ascontiguousarray(h, dtype=np.float64) if np.ndim(h) else float(h)
        self.scope.write(self.args[0], t, lanes)
        self.scope.write(self.args[1], h, lanes)
        return self.guarded(lambda: self._run(lanes))

    def _run(self, lanes: Lanes):
        rest = self.block(self.node.body, lanes, None)
        if not rest.empty:
            raise Fallback                      # the function returns None there
        return self.out.result()

    # -- statements

    def statement(self, st, lanes: Lanes, loop) -> Lanes:
        none = Lanes(lanes.n, np.zeros(0, np.int64))
        if isinstance(st, ast.Assign):
            v = self.ex(st.value, lanes)
            for tg in st.targets:
                self.assign(tg, v, lanes)
            return lanes
        if isinstance(st, ast.AugAssign):
            old = self.ex(ast.Name(st.target.id, ast.Load()), lanes)
            v = self.ex(st.value, lanes)
            if type(old) is Seq or type(v) is Seq:
                raise Fallback
            self.assign(st.target, _binop(_BINOPS[type(st.op)], old, v), lanes)
            return lanes
        if isinstance(st, ast.If):
            return LN.run_if([(st.test, st.body)], st.orelse or None, lanes,
                             lambda c, ln: _truth(self.ex(c, ln)),
                             lambda body, ln: self.block(body, ln, loop), lanes.n)
        if isinstance(st, ast.For):
            if st.orelse:
                raise Fallback
            seq = self.ex(st.iter, lanes)
            if type(seq) is not Seq:
                raise Fallback

            def bind(item, now, start):
                pos = now.within(start)
                tpl, lv = _leaves(item)
                self.assign(st.target, _build(tpl, [LN.take(x, pos) for x in lv]), now)
            return LN.run_for(seq.items, lanes, bind, self.block, st.body, lanes.n)
        if isinstance(st, ast.Return):
            if st.value is None:
                raise Fallback
            self.out.add(lanes, self.outputs(self.ex(st.value, lanes)))
            return none
        if isinstance(st, ast.Break):
            loop.broken.append(lanes)
            return none
        if isinstance(st, ast.Continue):
            loop.continued.append(lanes)
            return none
        if isinstance(st, ast.Pass):
            return lanes
        if isinstance(st, ast.Expr):
            if not isinstance(st.value, ast.Constant):
                self.ex(st.value, lanes)
            return lanes
        raise Fallback                      # raise, or anything unexpected

    def assign(self, tg, v, lanes: Lanes) -> None:
        if isinstance(tg, ast.Name):
            self.scope.write(tg.id, v, lanes)
            return
        if type(v) is not Seq or len(v.items) != len(tg.elts):
            raise Fallback
        for e, x in zip(tg.elts, v.items):
            self.assign(e, x, lanes)

    @staticmethod
    def outputs(v):
        if type(v) is not Seq or v.kind == "range" or len(v.items) != 2:
            raise Fallback
        outs = []
        for o in v.items:
            if type(o) is not Seq or o.kind == "range" or len(o.items) != 3 or \
                    any(type(x) is Seq for x in o.items):
                raise Fallback
            outs.append(o.items)
        return outs

    # -- expressions
    def ex(self, node, lanes: Lanes):
        m = getattr(self, "ex_" + type(node).__name__, None)
        if m is None:
            raise Fallback
        return m(node, lanes)

    def ex_Constant(self, node, lanes):
        if type(node.value) not in (int, float, bool):
            raise Fallback
        return _from_python(node.value)

    def ex_Name(self, node, lanes):
        name = node.id
        for frame in reversed(self.comp):
            if name in frame:
                tpl, lv = _leaves(frame[name][0])
                pos = lanes.within(frame[name][1])
                return _build(tpl, [LN.take(x, pos) for x in lv])
        if name in self.locals:
            if name not in self.scope:
                raise Fallback              # UnboundLocalError per step
            return self.scope.read(name, lanes)
        g = self.func.__globals__
        if name in g:
            obj = g[name]
        else:
            b = g.get("__builtins__", builtins)
            b = b.__dict__ if isinstance(b, types.ModuleType) else b
            if name not in b:
                raise Fallback
            obj = b[name]
        if obj is math or (callable(obj) and any(obj is f for f in _BUILTINS)):
            return _Ref(obj)
        return _from_python(obj)

    def ex_Attribute(self, node, lanes):
        base = self.ex(node.value, lanes)
        if type(base) is not _Ref or base.obj is not math:
            raise Fallback
        obj = getattr(math, node.attr)
        if callable(obj):
            return _Ref(obj)
        return _from_python(obj)

    def ex_BinOp(self, node, lanes):
        return _binop(_BINOPS[type(node.op)], self.ex(node.left, lanes),
                      self.ex(node.right, lanes))

    def ex_UnaryOp(self, node, lanes):
        a = self.ex(node.operand, lanes)
        if isinstance(node.op, ast.Not):
            tr = _truth(a)
            return ~tr if is_lane(tr) else not tr
        if type(a) is Seq or is_lane(a) and a.dtype == np.bool_:
            raise Fallback
        return -a if isinstance(node.op, ast.USub) else +a

    def ex_Compare(self, node, lanes):
        """A chain ``a < b <= c``: each comparison only on the lanes where the ones before it
        held (Python evaluates ``c`` only there); the result is a bool per lane."""
        n = len(lanes)
        left = self.ex(node.left, lanes)
        res, cur = True, lanes
        for op, right_node in zip(node.ops, node.comparators):
            right = self.ex(right_node, cur)
            r = _compare(_CMPOPS[type(op)], left, right)
            pos = cur.within(lanes)
            if not is_lane(r):
                if r:
                    left = right
                    continue
                if pos is None:
                    return False
                res = LN.widen(res, n).copy()
                res[pos] = False
                return res
            if pos is None:
                res = r
            else:
                res = LN.widen(res, n).copy()
                res[pos] = r
            keep, _ = cur.split(r)
            left = LN.take(right, keep.within(cur))
            cur = keep
            if cur.empty:
                break
        return res

    def ex_BoolOp(self, node, lanes):
        return self._boolop(node.values, lanes, isinstance(node.op, ast.And))

    def _boolop(self, values, lanes: Lanes, is_and: bool):
        first = self.ex(values[0], lanes)
        if len(values) == 1:
            return first
        tr = _truth(first)
        go_on, stop = lanes.split(tr if is_and else (~tr if is_lane(tr) else not tr))
        if go_on.empty:
            return first
        rest = self._boolop(values[1:], go_on, is_and)
        if stop.empty:
            return rest
        return _spread(rest, go_on.within(lanes), len(lanes), first)

    def ex_IfExp(self, node, lanes):
        c = _truth(self.ex(node.test, lanes))
        yes, no = lanes.split(c)
        if no.empty:
            return self.ex(node.body, yes)
        if yes.empty:
            return self.ex(node.orelse, no)
        a, b = self.ex(node.body, yes), self.ex(node.orelse, no)
        return _merge(a, yes.within(lanes), b, no.within(lanes), len(lanes))

    def ex_Tuple(self, node, lanes):
        return Seq("tuple", [self.ex(e, lanes) for e in node.elts])

    def ex_List(self, node, lanes):
        return Seq("list", [self.ex(e, lanes) for e in node.elts])

    def ex_Subscript(self, node, lanes):
        v = self.ex(node.value, lanes)
        if type(v) is not Seq:
            raise Fallback
        if isinstance(node.slice, ast.Slice):
            parts = [None if p is None else self.ex(p, lanes)
                     for p in (node.slice.lower, node.slice.upper, node.slice.step)]
            if any(p is not None and type(p) not in (int, bool) for p in parts):
                raise Fallback
            if v.kind == "range":
                raise Fallback
            return Seq(v.kind, v.items[slice(*parts)])
        i = self.ex(node.slice, lanes)
        if type(i) not in (int, bool):
            raise Fallback
        return v.items[i]

    def ex_GeneratorExp(self, node, lanes):
        return Seq("list", self._comprehension(node, lanes))

    def ex_ListComp(self, node, lanes):
        return Seq("list", self._comprehension(node, lanes))

    def _comprehension(self, node, lanes):
        gen = node.generators[0]
        seq = self.ex(gen.iter, lanes)
        if type(seq) is not Seq:
            raise Fallback
        out = []
        for item in seq.items:
            self.comp.append({gen.target.id: (item, lanes)})
            try:
                out.append(self.ex(node.elt, lanes))
            finally:
                self.comp.pop()
        return out

    def ex_Call(self, node, lanes):
        f = self.ex(node.func, lanes)
        if type(f) is not _Ref or f.obj is math:
            raise Fallback
        args = [self.ex(a, lanes) for a in node.args]
        obj = f.obj
        if obj is tuple or obj is list:
            if len(args) != 1 or type(args[0]) is not Seq:
                raise Fallback
            return Seq(obj.__name__, args[0].items)
        if obj is len:
            if len(args) != 1 or type(args[0]) is not Seq:
                raise Fallback
            return len(args[0].items)
        if obj is range:
            if any(type(a) is not int for a in args) or not 1 <= len(args) <= 3:
                raise Fallback
            r = range(*args)
            if len(r) > 10_000_000:
                raise Fallback
            return Seq("range", r)
        if obj in (min, max, sum) and len(args) == 1 and type(args[0]) is Seq:
            items = args[0].items
            if args[0].kind == "range" or any(type(x) is Seq for x in items) or not items:
                raise Fallback
            n = _lanes_of(*items)
            return _per_lane(lambda *xs: obj(xs), items, n)
        if any(type(a) is Seq and a.kind == "range" for a in args):
            raise Fallback
        return _per_lane(obj, args, _lanes_of(*args))
