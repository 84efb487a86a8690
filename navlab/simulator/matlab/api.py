"""Public entry points of the Matlab subset: compile, load and run Trajrate.m files.

:func:`compile_matlab` chains :func:`~navlab.simulator.matlab.parser.parse` and the compiler and
wraps the generated function in a :class:`MatlabFunction`, which maps Python exceptions of the
generated code to :class:`MatlabRuntimeError` naming the ``.m`` line.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from navlab.core.errors import NavlabError
from navlab.simulator.matlab.compiler import _Compiler
from navlab.simulator.matlab.parser import parse
from navlab.simulator.matlab.runtime import MatlabRuntimeError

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
    program: object = None          # the parsed Program (for the lane evaluator)
    compiler: object = None         # its _Compiler after generate() (variables, kinds, outputs)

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
    return MatlabFunction(str(filename), source, fn, linemap, codename, comp.outputs, prog, comp)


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
