"""AST and recursive-descent parser of the Matlab subset of Trajrate.m files: tokens -> :class:`Program`.

Statements: assignments (plain and indexed), expression statements, if/elseif/else, for, return,
break, continue and an optional ``function [..] = name(t, h)`` header.  Constructs outside the subset
raise :class:`MatlabSyntaxError` (``file:line:column``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from navlab.simulator.matlab.lexer import UNSUPPORTED_KEYWORDS, Tok, tokenize
from navlab.simulator.matlab.runtime import SUBSET_HINT, MatlabSyntaxError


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
