"""Compiler of the Matlab subset: :class:`Program` AST -> Python source of ``_matlab_fn(t, h)``.

A static kind inference ("bool" < "scalar" < "any", iterated to a fixed point) lets scalar
arithmetic compile to plain Python operators and ``math`` calls; everything else calls the helpers
of :mod:`navlab.simulator.matlab.runtime`.  Compile-time constants are folded.  Each generated line
carries the ``.m`` line it came from, for run-time error messages.
"""

from __future__ import annotations

import math

from navlab.simulator.matlab.parser import (_CMP, Apply, Assign, Bin, ExprStmt, For, If, Jump, Matrix,
                                            Name, Num, Program, Range, Un)
from navlab.simulator.matlab.runtime import _RUNTIME, SUBSET_HINT, MatlabSyntaxError

OUTPUTS = ("omg_LB_B_a", "v_EB_B_d_a")
OMG_DEG = "omg_LB_B_a_deg"

# ----------------------------------------------------------------------------------------------
# Compiler: AST -> Python source.  Kinds: _B bool scalar < _S numeric scalar < _A anything.
# ----------------------------------------------------------------------------------------------
_B, _S, _A = 1, 2, 3
_NC = object()                          # "not a compile-time constant"
_FUNC1 = {"sin": "_sin", "cos": "_cos", "tan": "_tan", "asin": "_asin", "acos": "_acos",
          "atan": "_atan", "sqrt": "_sqrt", "exp": "_exp", "log": "_log", "abs": "_abs",
          "sign": "_sign", "floor": "_floor", "ceil": "_ceil", "round": "_round", "fix": "_fix"}
_FUNC2 = {"atan2": "_atan2", "mod": "_mod", "rem": "_rem"}
_CONSTANTS = {"pi": math.pi, "eps": 2.220446049250313e-16, "Inf": math.inf, "inf": math.inf,
              "NaN": math.nan, "nan": math.nan, "true": True, "false": False}
FUNCTIONS = sorted([*_FUNC1, *_FUNC2, "min", "max", "rad", "deg", "zeros", "ones", *_CONSTANTS])
_PYOP = {"+": "+", "-": "-", "*": "*", ".*": "*", "/": "/", "./": "/", "==": "==", "~=": "!=",
         "<": "<", "<=": "<=", ">": ">", ">=": ">="}
_EWOP = {"+": "_op_add", "-": "_op_sub", ".*": "_op_mul", "./": "_op_div", "==": "_op_eq",
         "~=": "_op_ne", "<": "_op_lt", "<=": "_op_le", ">": "_op_gt", ">=": "_op_ge",
         ".^": "_pow", "&": "_and", "|": "_or"}


def _assignment_lines(body, out: dict) -> None:
    """name -> set of lines where it is assigned (for messages)."""
    for st in body:
        if isinstance(st, Assign):
            out.setdefault(st.name, set()).add(st.line)
        elif isinstance(st, For):
            out.setdefault(st.var, set()).add(st.line)
            _assignment_lines(st.body, out)
        elif isinstance(st, If):
            for _, b in st.clauses:
                _assignment_lines(b, out)
            _assignment_lines(st.orelse or [], out)


class _Compiler:
    """Generates the Python source of one Trajrate function (see module docstring)."""

    def __init__(self, prog: Program, filename: str, workspace: bool):
        self.prog, self.filename, self.workspace = prog, filename, workspace
        self.ns = dict(_RUNTIME)
        self.npool = 0
        self.in_condition = False
        outs = prog.outputs or []
        if len(outs) >= 2 and not set(OUTPUTS) <= set(outs):
            self.outputs = tuple(outs[:2])          # positional, named otherwise in the header
        else:
            self.outputs = OUTPUTS
        self.assign_lines = {}
        _assignment_lines(prog.body, self.assign_lines)
        assigned = set(self.assign_lines)
        self.inputs = list(prog.inputs)
        self.defaults = [n for n in dict.fromkeys([*self.outputs, OMG_DEG]) if n not in self.inputs]
        self.variables = assigned | set(self.inputs) | set(self.defaults)
        self.kinds = {n: _S for n in self.inputs}
        self.kinds.update({n: _A for n in self.defaults})
        self.omg_from_deg = (self.outputs[0] == "omg_LB_B_a" and "omg_LB_B_a" not in assigned
                             and OMG_DEG in assigned)

    def error(self, msg, node):
        raise MatlabSyntaxError(msg, file=self.filename, line=node.line, column=node.col)

    # -- constants
    def literal(self, v) -> str:
        if type(v) is bool:
            return repr(v)
        if type(v) is float and v - v == 0:
            return repr(v)
        name = f"_K{self.npool}"
        self.npool += 1
        self.ns[name] = v
        return name

    def fold(self, code, kind, *parts):
        """(code, kind, const): evaluate now when every part is a compile-time constant."""
        if all(p[2] is not _NC for p in parts):
            try:
                v = eval(code, self.ns)
            except Exception:           # keep it for run time, where the error names the line
                return code, kind, _NC
            if type(v) is int:
                v = float(v)
            return self.literal(v), kind, v
        return code, kind, _NC

    # -- expressions: return (python code, kind, constant value or _NC)
    def ex(self, n):
        if isinstance(n, Num):
            return self.literal(n.val), _S, n.val
        if isinstance(n, Name):
            if n.name in self.variables:
                return "v_" + n.name, self.kinds.get(n.name) or _B, _NC
            return self.call(n, n.name, [])
        if isinstance(n, Apply):
            if n.name in self.variables:
                return self.index(n)
            return self.call(n, n.name, n.args)
        if isinstance(n, Matrix):
            return self.matrix(n, transpose=False)
        if isinstance(n, Un):
            return self.unary(n)
        if isinstance(n, Bin):
            return self.binary(n)
        if isinstance(n, Range):
            a, b = self.ex(n.a), self.ex(n.b)
            s = self.ex(n.s) if n.s is not None else ("1.0", _S, 1.0)
            return self.fold(f"_rangev({a[0]}, {s[0]}, {b[0]})", _A, a, s, b)
        raise AssertionError(n)

    def index(self, n: Apply):
        x = "v_" + n.name
        if not n.args:
            return x, self.kinds.get(n.name) or _B, _NC
        if len(n.args) > 2:
            self.error(f"'{n.name}' has at most two indices (N-d arrays are not supported)", n)
        args = ", ".join(self.ex(a)[0] for a in n.args)
        f = "_idx1" if len(n.args) == 1 else "_idx2"
        return f"{f}({x}, {args}, {n.name!r})", _S, _NC

    def call(self, n, name, args):
        nargs = len(args)
        if name not in FUNCTIONS:
            self.error(f"undefined variable or function '{name}'" + SUBSET_HINT, n)

        def need(*counts):
            if nargs not in counts:
                want = " or ".join(str(c) for c in counts)
                self.error(f"{name}() takes {want} argument{'s' * (counts != (1,))}, "
                           f"got {nargs}", n)

        if name in _CONSTANTS:
            need(0)
            v = _CONSTANTS[name]
            return self.literal(v), (_B if type(v) is bool else _S), v
        if name in ("zeros", "ones"):
            need(0, 1, 2)
            parts = [self.ex(a) for a in args]
            value = "0.0" if name == "zeros" else "1.0"
            return self.fold(f"_fill({', '.join([value] + [p[0] for p in parts])})",
                             _S if not args else _A, *parts)
        if name in _FUNC1 or name in ("rad", "deg"):
            need(1)
            a = self.ex(args[0])
            if name in ("rad", "deg"):
                k = "* 3.141592653589793 / 180.0" if name == "rad" else "* 180.0 / 3.141592653589793"
                code = f"({a[0]} {k})" if a[1] <= _S else f"_{name}({a[0]})"
            else:
                code = f"{_FUNC1[name]}({a[0]})" if a[1] <= _S else f"_ew1({_FUNC1[name]}, {a[0]})"
            return self.fold(code, _S if a[1] <= _S else _A, a)
        if name in _FUNC2:
            need(2)
            a, b = self.ex(args[0]), self.ex(args[1])
            return self.elementwise2(_FUNC2[name], name, a, b)
        need(1, 2)                                          # min, max
        if nargs == 1:
            a = self.ex(args[0])
            if a[1] <= _S:
                return a[0], _S, a[2]
            return self.fold(f"_{name}1({a[0]})", _A, a)
        a, b = self.ex(args[0]), self.ex(args[1])
        return self.elementwise2(f"_{name}2", name, a, b)

    def elementwise2(self, fn, opname, a, b):
        if a[1] <= _S and b[1] <= _S:
            return self.fold(f"{fn}({a[0]}, {b[0]})", _S, a, b)
        return self.fold(f"_ew2({fn}, {a[0]}, {b[0]}, {opname!r})", _A, a, b)

    def matrix(self, n: Matrix, transpose: bool):
        rows = [[self.ex(e) for e in row] for row in n.rows]
        parts = [p for row in rows for p in row]
        if all(p[1] <= _S for p in parts):
            if len(parts) == 1:
                p = parts[0]
                return p[0], p[1], p[2]
            if any(len(r) != len(rows[0]) for r in rows):
                self.error("dimensions of the matrix literal are not consistent (rows of "
                           + ", ".join(str(len(r)) for r in rows) + " elements)", n)
            nr, nc = len(rows), len(rows[0])
            if transpose:
                cols = rows                                  # columns of the transpose
                nr, nc = nc, nr
            else:
                cols = [[rows[i][j] for i in range(nr)] for j in range(nc)]
            data = ", ".join(p[0] for col in cols for p in col)
            return self.fold(f"({nr}, {nc}, ({data},))", _A, *parts)
        code = "_cat((" + "".join("(" + "".join(p[0] + ", " for p in row) + "), "
                                  for row in rows) + "))"
        if transpose:
            code = f"_tr({code})"
        return self.fold(code, _A, *parts)

    def unary(self, n: Un):
        if n.op == "'" and isinstance(n.a, Matrix):
            return self.matrix(n.a, transpose=True)
        a = self.ex(n.a)
        scalar = a[1] <= _S
        if n.op == "'":
            return self.fold(a[0] if scalar else f"_tr({a[0]})", a[1], a)
        if n.op == "-":
            return self.fold(f"(-{a[0]})" if scalar else f"_neg({a[0]})", a[1] if not scalar else _S, a)
        if n.op == "+":
            return self.fold(f"(+{a[0]})" if scalar else a[0], _S if scalar else _A, a)
        if scalar:                                          # ~
            code = f"(not {a[0]})" if a[1] == _B else f"(not _lg({a[0]}))"
            return self.fold(code, _B, a)
        return self.fold(f"_not({a[0]})", _A, a)

    def truth(self, a) -> str:
        """Python truth of a scalar-kind value (NaN checked unless it is a comparison result)."""
        return a[0] if a[1] == _B else f"_lg({a[0]})"

    def binary(self, n: Bin):
        a, b = self.ex(n.a), self.ex(n.b)
        op = n.op
        scalar = a[1] <= _S and b[1] <= _S
        if op in ("&&", "||"):
            pa = self.truth(a) if a[1] <= _S else f"_sc({a[0]})"
            pb = self.truth(b) if b[1] <= _S else f"_sc({b[0]})"
            return self.fold(f"({pa} {'and' if op == '&&' else 'or'} {pb})", _B, a, b)
        if op in ("&", "|"):
            if scalar:          # Matlab short-circuits & and | only in if conditions
                word = ("and" if op == "&" else "or") if self.in_condition else op
                return self.fold(f"({self.truth(a)} {word} {self.truth(b)})", _B, a, b)
            return self.fold(f"_ew2({_EWOP[op]}, {a[0]}, {b[0]}, {op!r})", _A, a, b)
        if op in _CMP:
            if scalar:
                return self.fold(f"({a[0]} {_PYOP[op]} {b[0]})", _B, a, b)
            return self.fold(f"_ew2({_EWOP[op]}, {a[0]}, {b[0]}, {op!r})", _A, a, b)
        if scalar:
            if op in ("^", ".^"):
                return self.fold(f"_pow({a[0]}, {b[0]})", _S, a, b)
            return self.fold(f"({a[0]} {_PYOP[op]} {b[0]})", _S, a, b)
        special = {"*": "_mul", "/": "_div", "^": "_mpow"}
        if op in special:
            return self.fold(f"{special[op]}({a[0]}, {b[0]})", _A, a, b)
        return self.fold(f"_ew2({_EWOP[op]}, {a[0]}, {b[0]}, {op!r})", _A, a, b)

    # -- statements
    def emit(self, text, line):
        self.lines.append(("    " * self.depth + text, line))

    def block(self, body):
        if not body:
            self.emit("pass", self.lines[-1][1])
        for st in body:
            self.statement(st)

    def setkind(self, name, kind):
        old = self.kinds.get(name)
        new = kind if old is None else max(old, kind)
        if new != old:
            self.kinds[name] = new
            self.changed = True

    def statement(self, st):
        ln = st.line
        if isinstance(st, Assign):
            e = self.ex(st.expr)
            if st.idx is None:
                self.setkind(st.name, e[1])
                self.emit(f"v_{st.name} = {e[0]}", ln)
                return
            self.setkind(st.name, _A)
            idx = [self.ex(i)[0] for i in st.idx]
            f = "_set1" if len(idx) == 1 else "_set2"
            target = f"v_{st.name}"
            if st.name in self.inputs or st.name in self.defaults:
                old = target
            else:
                old = "_o"
                for text, depth in (("try:", 0), (f"_o = {target}", 1), ("except NameError:", 0),
                                    ("_o = None", 1)):
                    self.depth += depth
                    self.emit(text, ln)
                    self.depth -= depth
            self.emit(f"{target} = {f}({old}, {', '.join(idx)}, {e[0]}, {st.name!r})", ln)
        elif isinstance(st, ExprStmt):
            self.emit(self.ex(st.expr)[0], ln)
        elif isinstance(st, If):
            for k, (cond, body) in enumerate(st.clauses):
                self.in_condition = True
                c = self.ex(cond)
                self.in_condition = False
                test = self.truth(c) if c[1] <= _S else f"_cond({c[0]})"
                self.emit(f"{'if' if k == 0 else 'elif'} {test}:", cond.line)
                self.depth += 1
                self.block(body)
                self.depth -= 1
            if st.orelse is not None:
                self.emit("else:", ln)
                self.depth += 1
                self.block(st.orelse)
                self.depth -= 1
        elif isinstance(st, For):
            if isinstance(st.expr, Range):
                r = st.expr
                a, b = self.ex(r.a), self.ex(r.b)
                s = self.ex(r.s) if r.s is not None else ("1.0", _S, 1.0)
                seq = self.fold(f"_range({a[0]}, {s[0]}, {b[0]})", _A, a, s, b)[0]
                self.setkind(st.var, _S)
            else:
                e = self.ex(st.expr)
                seq = f"_forcols({e[0]})"
                self.setkind(st.var, _S if e[1] <= _S else _A)
            self.emit(f"for v_{st.var} in {seq}:", ln)
            self.depth += 1
            self.block(st.body)
            self.depth -= 1
        elif isinstance(st, Jump):
            self.emit(self.final() if st.what == "return" else st.what, ln)
        else:
            raise AssertionError(st)

    def final(self) -> str:
        if self.workspace:
            return "return locals()"
        names = [OMG_DEG if self.omg_from_deg else self.outputs[0], self.outputs[1]]
        args = []
        for k, name in enumerate(names):
            lines = sorted(self.assign_lines.get(name, ()))
            where = (f" (assigned on line{'s' * (len(lines) > 1)} "
                     + ", ".join(map(str, lines)) + ")") if lines else ""
            value = f"_rad(v_{name})" if k == 0 and self.omg_from_deg else f"v_{name}"
            args.append(f"_out3({value}, {self.outputs[k]!r}, {where!r})")
        return f"return ({args[0]}, {args[1]})"

    def generate(self) -> tuple[str, list[int]]:
        """Python source of ``_matlab_fn(t, h)`` and the .m line of each Python line."""
        for _ in range(3 * len(self.variables) + 2):    # kinds to a fixed point, then the code
            self.lines, self.depth, self.changed = [], 1, False
            self.npool = 0
            ins = [f"v_{n}" for n in self.inputs] + ["_in1", "_in2"][len(self.inputs):]
            self.lines.append((f"def _matlab_fn({', '.join(ins)}):", 1))
            for name in self.defaults:
                self.emit(f"v_{name} = _Z31", 1)
            self.block(self.prog.body)
            self.emit(self.final(), self.prog.last_line)
            if not self.changed:
                break
        else:                               # pragma: no cover - the lattice has height 3
            raise AssertionError("kind inference did not converge")
        return "\n".join(t for t, _ in self.lines) + "\n", [ln for _, ln in self.lines]
