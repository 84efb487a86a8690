"""The core's docstrings: its doctests pass, and its public API has numpydoc sections.

(a) Every module of ``navlab/core`` runs its doctests (numpy print options fixed to numpy's
defaults, ``NORMALIZE_WHITESPACE | ELLIPSIS``).  The maths modules' examples hold values checked
against sources we did not write: FFI's ``nvector`` package (1.2.0, NavLab E axes) for the
n-vector, frame and Euler-angle conversions and Gade (2010) example 1, TR8350.2's normal gravity
table, and analytic results (WGS-84 radii, transport rate ``v/R``, Markov and Van Loan
discretisations, exact round trips).

(b) The numpydoc rule (issue 10): every public function of ``navlab/core`` (the names in
``__all__`` where a module has one, else every top-level function not starting with ``_``), every
public method of its public classes, and the entry points ``run_filter``, the smoother
(``smooth``, ``rts_feedback``), ``run_simulator`` and ``run_estimator`` have a ``Parameters``
section naming each argument when they take arguments, and a ``Returns`` (``Yields`` for a
generator) section when they return a value.  The rule is checked on the source with ``ast``.
"""

from __future__ import annotations

import ast
import doctest
import importlib
import pkgutil
import re
from pathlib import Path

import numpy as np
import pytest

import navlab
import navlab.core

NAVLAB = Path(navlab.__file__).parent
CORE = NAVLAB / "core"

#: The maths modules: each must keep examples (doctests), not only pass them.
MATHS_WITH_EXAMPLES = ("earth", "errorstate", "geo", "nvector", "rotation", "stochastic")

#: Entry points outside the core: file below navlab/ -> function names.
ENTRY_POINTS = {
    "estimator/kalman.py": ("run_filter",),
    "estimator/smoother.py": ("smooth", "rts_feedback"),
    "simulator/run.py": ("run_simulator",),
    "estimator/run.py": ("run_estimator",),
}

#: numpy's default print options, so that another test's settings cannot change the output.
PRINT_OPTIONS = dict(precision=8, threshold=1000, edgeitems=3, linewidth=75, suppress=False,
                     nanstr="nan", infstr="inf", sign="-", floatmode="maxprec", legacy=False)
FLAGS = doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS


def _core_modules() -> list[str]:
    names = ["navlab.core"]
    for info in pkgutil.walk_packages(navlab.core.__path__, "navlab.core."):
        names.append(info.name)
    return sorted(names)


CORE_MODULES = _core_modules()


# ----------------------------------------------------------------------------- (a) doctests ----
def _run_doctests(module) -> tuple[int, int, str]:
    """(failures, examples run, report) of the doctests of ``module``."""
    out: list[str] = []
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    with np.printoptions(**PRINT_OPTIONS):
        for test in finder.find(module, module.__name__):
            runner.run(test, out=out.append)
    res = runner.summarize(verbose=False)
    return res.failed, res.attempted, "".join(out)


def test_core_modules_found():
    assert {f"navlab.core.{m}" for m in MATHS_WITH_EXAMPLES} <= set(CORE_MODULES)
    assert "navlab.core.config.base" in CORE_MODULES


@pytest.mark.parametrize("name", CORE_MODULES)
def test_doctests(name):
    failed, attempted, report = _run_doctests(importlib.import_module(name))
    assert failed == 0, report
    if name.rsplit(".", 1)[-1] in MATHS_WITH_EXAMPLES:
        assert attempted >= 5, f"{name}: only {attempted} doctest examples"


# ------------------------------------------------------------------------ (b) numpydoc rule ----
_SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}$", re.MULTILINE)
_ENTRY = re.compile(r"^(\*{0,2}\w+(?:\s*,\s*\*{0,2}\w+)*)\s*(?::|$)")


def _sections(doc: str) -> dict[str, str]:
    """numpydoc section title -> its text (the docstring cleaned as ``ast.get_docstring``)."""
    heads = list(_SECTION.finditer(doc))
    return {m.group(1).strip(): doc[m.end():heads[i + 1].start() if i + 1 < len(heads) else None]
            for i, m in enumerate(heads)}


def _documented_names(text: str) -> set[str]:
    """The names a Parameters section describes (entries at its base indentation)."""
    names: set[str] = set()
    for line in text.splitlines():
        if not line.strip() or line[:1].isspace():
            continue
        m = _ENTRY.match(line)
        if m:
            names.update(n.strip().lstrip("*") for n in m.group(1).split(","))
    return names


def _own_nodes(fn: ast.AST):
    """The nodes of ``fn``'s body, not descending into nested functions, lambdas or classes."""
    todo = list(fn.body)
    while todo:
        node = todo.pop()
        yield node
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            todo.extend(ast.iter_child_nodes(node))


def _problems(fn: ast.FunctionDef, where: str) -> list[str]:
    """What ``fn`` lacks under the numpydoc rule (module docstring), one text per problem."""
    a = fn.args
    args = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
    args += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
    args = [n for n in args if n not in ("self", "cls")]
    sections = _sections(ast.get_docstring(fn) or "")
    out = []
    if args:
        if "Parameters" not in sections:
            out.append(f"{where}: no Parameters section")
        else:
            missing = [n for n in args if n not in _documented_names(sections["Parameters"])]
            if missing:
                out.append(f"{where}: Parameters does not describe {', '.join(missing)}")
    nodes = list(_own_nodes(fn))
    if any(isinstance(n, (ast.Yield, ast.YieldFrom)) for n in nodes):
        if "Yields" not in sections and "Returns" not in sections:
            out.append(f"{where}: a generator without a Yields section")
    elif any(isinstance(n, ast.Return) and n.value is not None for n in nodes):
        if "Returns" not in sections:
            out.append(f"{where}: returns a value but has no Returns section")
    return out


def _public_api(path: Path):
    """(qualified name, function node) of the public functions and methods of one module."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = None
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__all__"
                                                for t in node.targets):
            names = set(ast.literal_eval(node.value))
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and not node.name.startswith("_") and \
                (names is None or node.name in names):
            yield node.name, node
        elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
            for m in node.body:
                if isinstance(m, ast.FunctionDef) and not m.name.startswith("_"):
                    yield f"{node.name}.{m.name}", m


def _core_api() -> list[tuple[str, ast.FunctionDef]]:
    return [(f"{p.relative_to(NAVLAB.parent).as_posix()}:{fn.lineno} {q}", fn)
            for p in sorted(CORE.rglob("*.py")) for q, fn in _public_api(p)]


def test_rule_catches_missing_sections():
    """The checker itself: each kind of gap is reported, a complete docstring passes."""
    src = '''
def no_params(x):
    """Summary.

    Returns
    -------
    float
        x.
    """
    return x

def no_returns(x):
    """Summary.

    Parameters
    ----------
    x : float
        A value.
    """
    def inner():
        return 1
    return x

def missing_name(x, *, y=1, **kw):
    """Summary.

    Parameters
    ----------
    x : float
        A value.
    **kw
        More.
    """

def gen(path):
    """Summary.

    Parameters
    ----------
    path : str
        A path.
    """
    yield path

def complete(a, b, *args):
    """Summary.

    Parameters
    ----------
    a, b : float
        Values.
    *args : float
        More values.

    Returns
    -------
    float
        The sum.
    """
    return a + b + sum(args)

def nothing():
    """Returns nothing, takes nothing."""
    def inner(z):
        return z
    return None if False else inner(0) and None
'''
    fns = {n.name: n for n in ast.parse(src).body}
    got = {name: _problems(fn, name) for name, fn in fns.items()}
    assert got["no_params"] == ["no_params: no Parameters section"]
    assert got["no_returns"] == ["no_returns: returns a value but has no Returns section"]
    assert got["missing_name"] == ["missing_name: Parameters does not describe y"]
    assert got["gen"] == ["gen: a generator without a Yields section"]
    assert got["complete"] == []
    assert got["nothing"] == ["nothing: returns a value but has no Returns section"]


def test_core_public_api_is_documented():
    api = _core_api()
    assert len(api) > 150                       # the whole API was found, not a part of it
    problems = [p for where, fn in api for p in _problems(fn, where)]
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("rel, names", sorted(ENTRY_POINTS.items()), ids=sorted(ENTRY_POINTS))
def test_entry_points_are_documented(rel, names):
    tree = ast.parse((NAVLAB / rel).read_text(encoding="utf-8"))
    fns = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert set(names) <= set(fns), f"{rel}: {sorted(set(names) - set(fns))} not found"
    problems = [p for n in names for p in _problems(fns[n], f"navlab/{rel} {n}")]
    assert not problems, "\n".join(problems)
