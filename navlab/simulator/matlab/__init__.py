"""The subset of Matlab that legacy ``Trajrate.m`` files use, compiled to Python (guide 4.1.3, E.1.7).

An old NavLab working directory carries over file for file: its ``Trajrate.m`` describes the
trajectory as a Matlab function of the step start time ``t`` (s) and step length ``h`` (s) that sets
``omg_LB_B_a`` (rad/s, B relative to L, decomposed in B) and ``v_EB_B_d_a`` (m/s^2, time derivative
of v_EB_B, in B), both averaged over [t, t+h].  This package runs such files without Matlab:

    text --tokenize--> tokens --Parser--> AST --_Compiler--> Python source --compile()--> function

    lexer.py     tokenize(), Tok, keyword sets
    parser.py    AST node dataclasses, Parser, parse()
    compiler.py  kind inference and code generation (_Compiler), FUNCTIONS, OUTPUTS
    runtime.py   helpers the generated code calls (_RUNTIME), MatlabSyntaxError, MatlabRuntimeError
    api.py       MatlabFunction, compile_matlab(), read_m_file(), load_matlab(), run_matlab()

The generated function works on Python floats (scalars, ``math`` functions) and small tuples
``(rows, cols, data)`` with ``data`` in column-major order (vectors and matrices; a 1x1 result is
always a float).  A static kind inference ("bool", "scalar", "any") lets scalar arithmetic compile to
plain Python operators, so a call of the guide's example costs about a microsecond.  Anything outside
the subset is a :class:`MatlabSyntaxError` (``file:line:column: ...``) when the file is loaded; errors
at run time (division by zero, dimension mismatch, index out of range, undefined variable) become a
:class:`MatlabRuntimeError` naming the ``.m`` line.  The supported subset is tabulated in
docs/trajrate.md.
"""

from navlab.simulator.matlab.api import (MatlabFunction, compile_matlab, load_matlab, read_m_file,
                                         run_matlab)
from navlab.simulator.matlab.compiler import FUNCTIONS, OMG_DEG, OUTPUTS
from navlab.simulator.matlab.lexer import KEYWORDS, UNSUPPORTED_KEYWORDS, Tok, tokenize
from navlab.simulator.matlab.parser import (Apply, Assign, Bin, ExprStmt, For, If, Jump, Matrix, Name,
                                            Node, Num, Parser, Program, Range, Un, parse)
from navlab.simulator.matlab.runtime import SUBSET_HINT, MatlabRuntimeError, MatlabSyntaxError

__all__ = [
    "SUBSET_HINT", "OUTPUTS", "OMG_DEG", "MatlabSyntaxError", "MatlabRuntimeError", "KEYWORDS",
    "UNSUPPORTED_KEYWORDS", "Tok", "tokenize", "Node", "Num", "Name", "Apply", "Matrix", "Bin", "Un",
    "Range", "Assign", "ExprStmt", "If", "For", "Jump", "Program", "Parser", "parse", "FUNCTIONS",
    "MatlabFunction", "compile_matlab", "read_m_file", "load_matlab", "run_matlab"]
