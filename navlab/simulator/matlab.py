"""The subset of Matlab that legacy ``Trajrate.m`` files use, compiled to Python (guide 4.1.3, E.1.7).

An old NavLab working directory carries over file for file: its ``Trajrate.m`` describes the
trajectory as a Matlab function of the step start time ``t`` (s) and step length ``h`` (s) that sets
``omg_LB_B_a`` (rad/s, B relative to L, decomposed in B) and ``v_EB_B_d_a`` (m/s^2, time derivative
of v_EB_B, in B), both averaged over [t, t+h].  This module runs such files without Matlab:

    text --tokenize--> tokens --Parser--> AST --_Compiler--> Python source --compile()--> function

The generated function works on Python floats (scalars, ``math`` functions) and small tuples
``(rows, cols, data)`` with ``data`` in column-major order (vectors and matrices; a 1x1 result is
always a float).  A static kind inference ("bool", "scalar", "any") lets scalar arithmetic compile to
plain Python operators, so a call of the guide's example costs about a microsecond.  Anything outside
the subset is a :class:`MatlabSyntaxError` (``file:line:column: ...``) when the file is loaded; errors
at run time (division by zero, dimension mismatch, index out of range, undefined variable) become a
:class:`MatlabRuntimeError` naming the ``.m`` line.  The supported subset is tabulated in
docs/trajrate.md.
"""

from __future__ import annotations

import math
import operator
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from navlab.errors import NavlabError

SUBSET_HINT = " (navlab runs a subset of Matlab: see docs/trajrate.md)"
OUTPUTS = ("omg_LB_B_a", "v_EB_B_d_a")
OMG_DEG = "omg_LB_B_a_deg"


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


# ----------------------------------------------------------------------------------------------
# Tokenizer
# ----------------------------------------------------------------------------------------------
KEYWORDS = {"if", "elseif", "else", "end", "for", "function", "return", "break", "continue"}
UNSUPPORTED_KEYWORDS = {
    "while", "switch", "case", "otherwise", "try", "catch", "global", "persistent", "parfor",
    "spmd", "classdef", "do", "until", "unwind_protect", "unwind_protect_cleanup", "endif",
    "endfor", "endwhile", "endfunction", "endswitch", "end_try_catch", "end_unwind_protect"}
_NUM_RE = re.compile(r"(\d+\.?\d*|\.\d+)([eEdD][+-]?\d+)?")
_ID_RE = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
_OPS2 = ("==", "~=", "<=", ">=", "&&", "||", ".*", "./", ".^", ".'", ".\\")
_OPS1 = set("+-*/\\^<>&|~=:()[]")
_BAD_CHARS = {"{": "cell array '{...}'", "}": "cell array '{...}'", "@": "function handle '@'",
              '"': "string", "!": "'!' (use ~ for not)", "#": "'#' (Octave comment; use %)",
              "$": "'$'", "?": "'?'", "`": "'`'"}


@dataclass(frozen=True, slots=True)
class Tok:
    """A token: kind is 'num', 'id', 'kw', 'op', 'sep' (',' ';' or newline) or 'eof'."""
    kind: str
    val: object
    line: int
    col: int
    space: bool = False       # whitespace before the token


def _value_end(tok: Tok | None) -> bool:
    return tok is not None and (tok.kind in ("num", "id") or
                                (tok.kind == "op" and tok.val in (")", "]", "'", ".'")))


def _strip_block_comments(text: str) -> list[str]:
    """Lines of ``text`` with ``%{ ... %}`` blocks blanked (line numbers kept)."""
    lines, depth = text.split("\n"), 0
    for k, ln in enumerate(lines):
        s = ln.strip()
        if s == "%{":
            depth += 1
            lines[k] = ""
        elif s == "%}" and depth:
            depth -= 1
            lines[k] = ""
        elif depth:
            lines[k] = ""
    return lines


def tokenize(text: str, filename: str = "<string>") -> list[Tok]:
    """Matlab tokens of ``text``; raises MatlabSyntaxError for characters outside the subset.

    Inside ``[...]`` a newline is a row separator and whitespace separates elements (Matlab's rule:
    ``[1 -2]`` is two elements, ``[1 - 2]`` and ``[1 -  2]`` one); ``'`` is a transpose after a
    value (not after whitespace inside brackets) and a string quote otherwise.
    """
    def err(msg, line, col):
        raise MatlabSyntaxError(msg, file=filename, line=line, column=col)

    text = text.replace("\r\n", "\n").replace("\r", "\n").lstrip("\ufeff")
    toks: list[Tok] = []
    stack: list[tuple[str, int, int]] = []
    continued = False
    for lineno, ln in enumerate(_strip_block_comments(text), start=1):
        i, n, space = 0, len(ln), continued      # '...' counts as whitespace
        continued = False
        while i < n:
            c = ln[i]
            col = i + 1
            in_brackets = bool(stack) and stack[-1][0] == "["
            if c in " \t\f\v":
                space, i = True, i + 1
                continue
            if c == "%":
                break
            if ln.startswith("...", i):
                continued = True
                break
            prev = toks[-1] if toks else None
            if c.isdigit() or (c == "." and i + 1 < n and ln[i + 1].isdigit()):
                m = _NUM_RE.match(ln, i)
                j = m.end()
                if m.group(2) is None and ln[j - 1] == "." and j < n and ln[j] in "*/^\\'":
                    j -= 1                       # 2.^x is 2 .^ x, as Matlab reads it
                if j < n and (ln[j].isalnum() or ln[j] == "_"):
                    if ln[j] in "ijIJ" and not (j + 1 < n and (ln[j + 1].isalnum() or ln[j + 1] == "_")):
                        err("unsupported construct 'complex number'" + SUBSET_HINT, lineno, col)
                    err(f"invalid number '{ln[i:j + 1]}'", lineno, col)
                tok = Tok("num", float(ln[i:j].replace("d", "e").replace("D", "e")),
                          lineno, col, space)
            elif c.isalpha():
                j = _ID_RE.match(ln, i).end()
                word = ln[i:j]
                kind = "kw" if word in KEYWORDS or word in UNSUPPORTED_KEYWORDS else "id"
                tok = Tok(kind, word, lineno, col, space)
            elif c == "_":
                err("identifiers must start with a letter", lineno, col)
            elif c == "'":
                if _value_end(prev) and not (space and in_brackets):
                    tok, j = Tok("op", "'", lineno, col, space), i + 1
                else:
                    err("unsupported construct 'string'" + SUBSET_HINT, lineno, col)
            elif c in _BAD_CHARS or (c == "!" and ln.startswith("!=", i)):
                what = "'!=' (use ~= for not equal)" if ln.startswith("!=", i) else _BAD_CHARS[c]
                err(f"unsupported construct {what}" + SUBSET_HINT, lineno, col)
            elif c == "." and i + 1 < n and (ln[i + 1].isalpha() or ln[i + 1] == "("):
                err("unsupported construct 'struct field'" + SUBSET_HINT, lineno, col)
            elif ln[i:i + 2] in _OPS2:
                if ln[i:i + 2] == ".\\":
                    err("unsupported construct 'left division .\\'" + SUBSET_HINT, lineno, col)
                tok, j = Tok("op", ln[i:i + 2], lineno, col, space), i + 2
            elif c in ",;":
                if stack and stack[-1][0] == "(" and c == ";":
                    err(f"';' inside parentheses (is the '(' at {stack[-1][1]}:{stack[-1][2]} "
                        "missing its ')'?)", lineno, col)
                tok, j = Tok("sep", c, lineno, col, space), i + 1
            elif c in _OPS1:
                if c == "\\":
                    err("unsupported construct 'left division \\'" + SUBSET_HINT, lineno, col)
                tok, j = Tok("op", c, lineno, col, space), i + 1
            else:
                err(f"unexpected character {c!r}", lineno, col)
            # Matlab's whitespace rule inside brackets: a space between two values separates elements.
            if in_brackets and space and _value_end(prev):
                starts = tok.kind in ("num", "id") or (tok.kind == "op" and tok.val in ("(", "[", "~"))
                if tok.kind == "op" and tok.val in ("+", "-"):
                    starts = j < n and ln[j] not in " \t"
                if starts:
                    toks.append(Tok("sep", ",", lineno, col, True))
            if tok.kind == "op" and tok.val in ("(", "["):
                stack.append((tok.val, lineno, col))
            elif tok.kind == "op" and tok.val in (")", "]"):
                want = "(" if tok.val == ")" else "["
                if not stack or stack[-1][0] != want:
                    err(f"unbalanced '{tok.val}'", lineno, col)
                stack.pop()
            toks.append(tok)
            i, space = j, False
        if continued:
            continue
        if stack and stack[-1][0] == "(":
            err("unbalanced '(' (a line break inside parentheses needs '...')", *stack[-1][1:])
        toks.append(Tok("sep", ";" if stack else "\n", lineno, n + 1, space))
    if stack:
        err(f"unbalanced '{stack[-1][0]}'", *stack[-1][1:])
    toks.append(Tok("eof", None, lineno if text else 1, 1))
    return toks


# ----------------------------------------------------------------------------------------------
# AST
# ----------------------------------------------------------------------------------------------
@dataclass(slots=True)
class Node:
    line: int
    col: int


@dataclass(slots=True)
class Num(Node):
    val: float


@dataclass(slots=True)
class Name(Node):
    name: str


@dataclass(slots=True)
class Apply(Node):          # name(args): indexing or function call, resolved by the compiler
    name: str
    args: list


@dataclass(slots=True)
class Matrix(Node):
    rows: list              # list of lists of expressions


@dataclass(slots=True)
class Bin(Node):
    op: str
    a: Node
    b: Node


@dataclass(slots=True)
class Un(Node):
    op: str                 # '-', '+', '~', "'" (transpose)
    a: Node


@dataclass(slots=True)
class Range(Node):
    a: Node
    s: Node | None
    b: Node


@dataclass(slots=True)
class Assign(Node):
    name: str
    idx: list | None        # None: plain assignment; else 1 or 2 index expressions
    expr: Node


@dataclass(slots=True)
class ExprStmt(Node):
    expr: Node


@dataclass(slots=True)
class If(Node):
    clauses: list           # [(cond, body), ...]
    orelse: list | None


@dataclass(slots=True)
class For(Node):
    var: str
    expr: Node
    body: list


@dataclass(slots=True)
class Jump(Node):
    what: str               # 'return', 'break', 'continue'


@dataclass(slots=True)
class Program:
    body: list
    inputs: list = field(default_factory=lambda: ["t", "h"])
    outputs: list | None = None     # header output names, None without a header
    last_line: int = 1


# ----------------------------------------------------------------------------------------------
# Parser (precedence from MathWorks' "Operator Precedence", highest first: transpose and power
# (left to right, exponent may carry unary signs); unary + - ~; * / .* ./; + -; colon;
# comparisons; &; |; &&; ||)
# ----------------------------------------------------------------------------------------------
_CMP = ("==", "~=", "<", "<=", ">", ">=")


class Parser:
    """Recursive-descent parser for the Trajrate subset; ``parse()`` returns a :class:`Program`."""

    def __init__(self, toks: list[Tok], filename: str):
        self.toks, self.pos, self.filename = toks, 0, filename
        self.loop_depth = 0
        self.index_depth = 0

    # -- helpers
    def peek(self, k=0) -> Tok:
        return self.toks[min(self.pos + k, len(self.toks) - 1)]

    def next(self) -> Tok:
        tok = self.toks[self.pos]
        self.pos += 1
        return tok

    def is_op(self, *vals) -> bool:
        t = self.peek()
        return t.kind == "op" and t.val in vals

    def is_kw(self, *vals) -> bool:
        t = self.peek()
        return t.kind == "kw" and t.val in vals

    def error(self, msg, tok=None):
        tok = tok or self.peek()
        raise MatlabSyntaxError(msg, file=self.filename, line=tok.line, column=tok.col)

    def expect_op(self, val) -> Tok:
        if not self.is_op(val):
            self.unexpected(f"expected '{val}'")
        return self.next()

    def unexpected(self, what="syntax error"):
        t = self.peek()
        shown = {"eof": "end of file", "sep": {"\n": "end of line"}.get(t.val, repr(t.val))}.get(
            t.kind, repr(t.val))
        if t.kind == "kw" and t.val in UNSUPPORTED_KEYWORDS:
            self.error(f"unsupported construct '{t.val}'" + SUBSET_HINT, t)
        self.error(f"{what}: unexpected {shown}", t)

    def skip_seps(self):
        while self.peek().kind == "sep":
            self.pos += 1

    # -- statements
    def parse(self) -> Program:
        prog = Program(body=[])
        self.skip_seps()
        if self.is_kw("function"):
            self.parse_header(prog)
        prog.body = self.parse_block(())
        if self.is_kw("end") and prog.outputs is not None:      # the function's own 'end'
            self.next()
            self.skip_seps()
        if self.peek().kind != "eof":
            if self.is_kw("function"):
                self.error("unsupported construct 'subfunction'" + SUBSET_HINT)
            self.unexpected()
        real = [t for t in self.toks if t.kind not in ("sep", "eof")]
        prog.last_line = real[-1].line if real else 1
        return prog

    def parse_header(self, prog: Program):
        self.next()
        outs = []
        if self.is_op("["):
            self.next()
            while not self.is_op("]"):
                if self.peek().kind == "sep" and self.peek().val == ",":
                    self.next()
                    continue
                if self.peek().kind != "id":
                    self.unexpected("in the function's output list")
                outs.append(self.next().val)
            self.next()
            self.expect_op("=")
        elif self.peek().kind == "id" and self.peek(1).kind == "op" and self.peek(1).val == "=":
            outs.append(self.next().val)
            self.next()
        if self.peek().kind != "id":
            self.unexpected("expected the function name")
        self.next()
        ins = []
        if self.is_op("("):
            self.next()
            while not self.is_op(")"):
                if self.peek().kind == "sep" and self.peek().val == ",":
                    self.next()
                    continue
                if self.peek().kind != "id":
                    self.unexpected("in the function's input list")
                ins.append(self.next().val)
            self.next()
        if len(ins) > 2:
            self.error("Trajrate takes at most two inputs (t, h)")
        prog.inputs, prog.outputs = ins, outs
        self.end_statement()

    def parse_block(self, terminators) -> list:
        body = []
        while True:
            self.skip_seps()
            t = self.peek()
            if t.kind == "eof" or (t.kind == "kw" and t.val in terminators):
                return body
            if t.kind == "kw" and t.val in ("end", "else", "elseif"):
                return body         # caller decides whether this keyword is expected
            body.append(self.parse_statement())

    def end_statement(self):
        t = self.peek()
        if t.kind in ("sep", "eof") or (t.kind == "kw" and t.val in ("end", "else", "elseif")):
            return
        self.unexpected("expected ',', ';' or a new line")

    def parse_statement(self):
        t = self.peek()
        if t.kind == "kw":
            if t.val == "if":
                return self.parse_if()
            if t.val == "for":
                return self.parse_for()
            if t.val in ("return", "break", "continue"):
                self.next()
                if t.val != "return" and self.loop_depth == 0:
                    self.error(f"'{t.val}' outside a for loop", t)
                self.end_statement()
                return Jump(t.line, t.col, t.val)
            if t.val == "function":
                self.error("unsupported construct 'function' here (only one function header, "
                           "at the top of the file)" + SUBSET_HINT, t)
            self.unexpected()
        expr = self.parse_expr()
        if self.is_op("="):
            eq = self.next()
            if isinstance(expr, Name):
                name, idx = expr.name, None
            elif isinstance(expr, Apply):
                name, idx = expr.name, expr.args
                if not 1 <= len(idx) <= 2:
                    self.error("indexed assignment takes one or two indices", eq)
            elif isinstance(expr, Matrix):
                self.error("unsupported construct 'multiple assignment [a, b] = ...'" + SUBSET_HINT,
                           t)
            else:
                self.error("invalid assignment target", t)
            rhs = self.parse_expr()
            self.end_statement()
            return Assign(t.line, t.col, name, idx, rhs)
        self.end_statement()
        return ExprStmt(t.line, t.col, expr)

    def parse_if(self):
        t = self.next()
        clauses, orelse = [], None
        cond = self.parse_expr()
        while True:
            clauses.append((cond, self.parse_block(())))
            if not self.is_kw("elseif"):
                break
            self.next()
            cond = self.parse_expr()
        if self.is_kw("else"):
            self.next()
            orelse = self.parse_block(())
        if not self.is_kw("end"):
            k = self.peek()
            self.error("'if' without a matching 'end'", t if k.kind == "eof" else k)
        self.next()
        self.end_statement()
        return If(t.line, t.col, clauses, orelse)

    def parse_for(self):
        t = self.next()
        paren = self.is_op("(")
        if paren:
            self.next()
        if self.peek().kind != "id":
            self.unexpected("expected the loop variable")
        var = self.next().val
        self.expect_op("=")
        expr = self.parse_expr()
        if paren:
            self.expect_op(")")
        self.loop_depth += 1
        body = self.parse_block(())
        self.loop_depth -= 1
        if not self.is_kw("end"):
            self.error("'for' without a matching 'end'", t)
        self.next()
        self.end_statement()
        return For(t.line, t.col, var, expr, body)

    # -- expressions, lowest precedence first
    def parse_expr(self):
        return self._binary(0)

    _LEVELS = (("||",), ("&&",), ("|",), ("&",), _CMP)

    def _binary(self, level):
        if level == len(self._LEVELS):
            return self.parse_range()
        a = self._binary(level + 1)
        while self.is_op(*self._LEVELS[level]):
            op = self.next()
            a = Bin(op.line, op.col, op.val, a, self._binary(level + 1))
        return a

    def parse_range(self):
        a = self.parse_additive()
        if not self.is_op(":"):
            return a
        c = self.next()
        b = self.parse_additive()
        s = None
        if self.is_op(":"):
            self.next()
            s, b = b, self.parse_additive()
        if self.is_op(":"):
            self.error("chained ranges 'a:b:c:d' are not supported")
        return Range(c.line, c.col, a, s, b)

    def parse_additive(self):
        a = self.parse_multiplicative()
        while self.is_op("+", "-"):
            op = self.next()
            a = Bin(op.line, op.col, op.val, a, self.parse_multiplicative())
        return a

    def parse_multiplicative(self):
        a = self.parse_unary()
        while self.is_op("*", "/", ".*", "./"):
            op = self.next()
            a = Bin(op.line, op.col, op.val, a, self.parse_unary())
        return a

    def parse_unary(self):
        if self.is_op("-", "+", "~"):
            op = self.next()
            return Un(op.line, op.col, op.val, self.parse_unary())
        return self.parse_postfix()

    def parse_postfix(self):
        a = self.parse_primary()
        while True:
            if self.is_op("'", ".'"):
                op = self.next()
                a = Un(op.line, op.col, "'", a)
            elif self.is_op("^", ".^"):
                op = self.next()
                signs = []
                while self.is_op("-", "+", "~"):
                    signs.append(self.next())
                b = self.parse_primary()
                for s in reversed(signs):
                    b = Un(s.line, s.col, s.val, b)
                a = Bin(op.line, op.col, op.val, a, b)
            else:
                return a

    def parse_primary(self):
        t = self.peek()
        if t.kind == "num":
            self.next()
            return Num(t.line, t.col, t.val)
        if t.kind == "id":
            self.next()
            if not self.is_op("("):
                return Name(t.line, t.col, t.val)
            self.next()
            args = []
            self.index_depth += 1
            while not self.is_op(")"):
                if args:
                    if not (self.peek().kind == "sep" and self.peek().val == ","):
                        self.unexpected("expected ',' or ')'")
                    self.next()
                if self.is_op(":") and (self.peek(1).kind == "sep" or
                                        (self.peek(1).kind == "op" and self.peek(1).val == ")")):
                    self.error("unsupported construct 'colon index v(:)'" + SUBSET_HINT)
                args.append(self.parse_expr())
            self.index_depth -= 1
            self.next()
            if self.is_op("("):
                self.error("unsupported construct 'chained indexing'" + SUBSET_HINT)
            return Apply(t.line, t.col, t.val, args)
        if t.kind == "op" and t.val == "(":
            self.next()
            depth, self.index_depth = self.index_depth, 0
            e = self.parse_expr()
            self.index_depth = depth
            self.expect_op(")")
            return e
        if t.kind == "op" and t.val == "[":
            return self.parse_matrix()
        if t.kind == "kw" and t.val == "end" and self.index_depth:
            self.error("unsupported construct 'end' inside an index" + SUBSET_HINT)
        self.unexpected()

    def parse_matrix(self):
        t = self.next()
        rows, row = [], []
        depth, self.index_depth = self.index_depth, 0
        while True:
            k = self.peek()
            if k.kind == "op" and k.val == "]":
                self.next()
                break
            if k.kind == "sep":
                self.next()
                if k.val == ";" and row:
                    rows.append(row)
                    row = []
                continue
            row.append(self.parse_expr())
            if not (self.is_op("]") or self.peek().kind == "sep"):
                self.unexpected("in a matrix literal")
        self.index_depth = depth
        if row:
            rows.append(row)
        if not rows:
            self.error("unsupported construct 'empty matrix []'" + SUBSET_HINT, t)
        return Matrix(t.line, t.col, rows)


def parse(text: str, filename: str = "<string>") -> Program:
    """Parse Matlab source into a :class:`Program` (raises MatlabSyntaxError with file:line:col)."""
    return Parser(tokenize(text, filename), filename).parse()


# ----------------------------------------------------------------------------------------------
# Run-time library of the generated code.  Values: Python floats/bools (scalars) and tuples
# (rows, cols, data) with data column-major; a 1x1 result is always returned as a scalar.
# ----------------------------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------------------------
# Public API
# ----------------------------------------------------------------------------------------------
_NAME_RE = re.compile(r"'v_(\w+)'")


@dataclass
class MatlabFunction:
    """A compiled Trajrate.m.

    ``raw(t, h)`` is the generated function: t, h in seconds -> (omg_LB_B_a, v_EB_B_d_a) as two
    3-tuples (rad/s in B; m/s^2 in B), raising plain Python exceptions; ``__call__`` is the same with
    errors turned into :class:`MatlabRuntimeError` naming the .m line (see :meth:`map_error`).
    """
    path: str
    python_source: str
    raw: object
    linemap: list
    codename: str
    outputs: tuple

    def __call__(self, t, h):
        try:
            return self.raw(t, h)
        except Exception as exc:
            err = self.map_error(exc, t, h)
            if err is None:
                raise
            raise err from exc

    def map_error(self, exc: BaseException, t, h) -> NavlabError | None:
        """The user error for ``exc`` raised by ``raw(t, h)`` (None: not a user error, a bug)."""
        line = None
        tb = exc.__traceback__
        while tb is not None:
            if tb.tb_frame.f_code.co_filename == self.codename:
                line = self.linemap[tb.tb_lineno - 1]
            tb = tb.tb_next
        if isinstance(exc, MatlabRuntimeError):
            msg = exc.message
        elif isinstance(exc, ZeroDivisionError):
            msg = "division by zero"
        elif isinstance(exc, ValueError):
            msg = ("invalid argument (math domain error): the result would be complex, infinite "
                   "or NaN in Matlab (e.g. sqrt or log of a negative number, asin(2), "
                   "(-8)^(1/3), 0^-1)")
        elif isinstance(exc, OverflowError):
            msg = "numeric overflow (a result is too large for a double)"
        elif isinstance(exc, NameError):
            m = _NAME_RE.search(str(exc))
            name = m.group(1) if m else "?"
            msg = f"variable '{name}' is used before it is assigned"
        else:
            return None
        return MatlabRuntimeError(f"at t = {t:.12g} s, h = {h:.6g} s: {msg}", file=self.path,
                                  line=line)


def compile_matlab(text: str, filename: str = "<string>", *, workspace: bool = False):
    """Compile Trajrate.m source ``text`` to a :class:`MatlabFunction` (or, with ``workspace``, to
    a function (t, h) -> dict of all variables, for tests and debugging).

    Raises MatlabSyntaxError (file:line:column) for anything outside the supported subset.
    """
    prog = parse(text, filename)
    comp = _Compiler(prog, filename, workspace)
    source, linemap = comp.generate()
    codename = f"<navlab-matlab {filename}>"
    ns = comp.ns
    exec(compile(source, codename, "exec"), ns)
    fn = ns["_matlab_fn"]
    return MatlabFunction(str(filename), source, fn, linemap, codename, comp.outputs)


def read_m_file(path: str | os.PathLike) -> str:
    """Text of an .m file (UTF-8, or Latin-1 as old Windows Matlab wrote it)."""
    raw = Path(path).read_bytes()
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def load_matlab(path: str | os.PathLike) -> MatlabFunction:
    """Read and compile a Trajrate.m file (static errors name the file, line and column)."""
    return compile_matlab(read_m_file(path), str(path))


def run_matlab(text: str, t: float = 0.0, h: float = 0.01, filename: str = "<string>") -> dict:
    """Run Matlab-subset ``text`` once with inputs t, h (s) and return its variables: scalars as
    float, arrays as numpy arrays of shape (rows, cols).  Run-time errors: MatlabRuntimeError."""
    import numpy as np

    mf = compile_matlab(text, filename, workspace=True)
    ws = mf(float(t), float(h))
    out = {}
    for key, v in ws.items():
        if not key.startswith("v_"):
            continue
        if type(v) is tuple:
            r, c, d = v
            out[key[2:]] = np.array(d, dtype=float).reshape(c, r).T
        else:
            out[key[2:]] = float(v)
    return out
