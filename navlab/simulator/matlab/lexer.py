"""Tokenizer of the Matlab subset of Trajrate.m files: source text -> list of :class:`Tok`.

Handles comments (``%``, ``%{ ... %}`` blocks), continuation lines, the transpose/quote ambiguity and
whitespace-separated elements inside brackets; characters and keywords outside the subset raise
:class:`MatlabSyntaxError` (``file:line:column``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from navlab.simulator.matlab.runtime import SUBSET_HINT, MatlabSyntaxError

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
