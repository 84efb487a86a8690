"""Lanes: a trajectory function evaluated for many simulator steps at once, exactly.

The trajectory function (``Trajrate.m`` through :mod:`navlab.simulator.matlab.vector`, or a
``trajrate.py`` of the subset of :mod:`navlab.simulator.pyvector`) is run once per chunk of
steps with every step a *lane*: a value is either **uniform** (a Python number, the same on every
lane) or a 1-D numpy array with one entry per lane.  Control flow is predicated: an ``if`` runs
each branch on the lanes that take it (a :class:`Lanes` subset), a ``return``, ``break`` or
``continue`` retires its lanes, and an assignment on a subset writes only those lanes of the
variable (:class:`Scope`).  Every operation repeats, lane by lane, the arithmetic the per-step
evaluation does (IEEE +, -, *, / and comparisons on the same doubles; every other function is
called per lane on Python floats), so the results are bit for bit the per-step ones.

Whatever the lanes cannot reproduce exactly raises :class:`Fallback`: a value whose structure
differs between lanes (a scalar on some, a vector on others), a variable read on lanes where it
is undefined, a division by zero or any other error, a loop whose range differs between lanes.
The caller then evaluates the chunk step by step (which also produces the user's error message).
"""

from __future__ import annotations

import math
import operator

import numpy as np

__all__ = ["Fallback", "Lanes", "Scope", "Loop", "Outputs", "run_if", "run_for", "is_lane", "take",
           "widen", "same_uniform", "to_float", "from_list", "is_int", "int_arith", "INT_BOUND"]

#: integers (Python or int64 lanes) must stay below this magnitude (exact as doubles)
INT_BOUND = 2 ** 53


class Fallback(Exception):
    """The chunk cannot be evaluated lane-wise exactly: evaluate it step by step."""


def is_lane(x) -> bool:
    """True for a lane array (one value per lane), False for a uniform Python value."""
    return type(x) is np.ndarray


class Lanes:
    """A sorted subset ``idx`` of the ``n`` lanes of a chunk (``idx`` None: all of them)."""

    __slots__ = ("n", "idx")

    def __init__(self, n: int, idx: np.ndarray | None = None):
        self.n = n
        self.idx = None if idx is not None and len(idx) == n else idx

    @property
    def all(self) -> bool:
        return self.idx is None

    def __len__(self) -> int:
        return self.n if self.idx is None else len(self.idx)

    @property
    def empty(self) -> bool:
        return len(self) == 0

    def positions(self) -> np.ndarray:
        return np.arange(self.n) if self.idx is None else self.idx

    def split(self, mask) -> tuple["Lanes", "Lanes"]:
        """(lanes where ``mask``, lanes where not); ``mask`` a bool lane array over these lanes or
        a uniform bool."""
        if not is_lane(mask):
            empty = Lanes(self.n, np.zeros(0, np.int64))
            return (self, empty) if mask else (empty, self)
        pos = self.positions()
        return Lanes(self.n, pos[mask]), Lanes(self.n, pos[~mask])

    def within(self, outer: "Lanes") -> np.ndarray | None:
        """Positions of these lanes inside the lanes ``outer`` (a superset); None if equal."""
        if len(self) == len(outer):
            return None
        return np.searchsorted(outer.positions(), self.positions())

    @staticmethod
    def union(n: int, parts) -> "Lanes":
        parts = [p for p in parts if not p.empty]
        if any(p.all for p in parts):
            return Lanes(n)
        if not parts:
            return Lanes(n, np.zeros(0, np.int64))
        if len(parts) == 1:
            return parts[0]
        idx = np.concatenate([p.idx for p in parts])        # disjoint subsets
        return Lanes(n, None if len(idx) == n else np.sort(idx))


def take(x, pos: np.ndarray | None):
    """The lane value ``x`` at the positions ``pos`` (None: all); uniform values unchanged."""
    if pos is None or not is_lane(x):
        return x
    return x[pos]


def same_uniform(a, b) -> bool:
    """Two uniform values that are the same object for every purpose (type, value, sign of
    zero)."""
    if type(a) is not type(b):
        return False
    if type(a) is float:
        if a != a:
            return b != b
        return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)
    return a == b


def is_int(x) -> bool:
    """An integer-typed leaf (Python int or an int64 lane array; bools excluded)."""
    return (x.dtype == np.int64) if is_lane(x) else type(x) is int


def int_arith(op, x, y):
    """``x op y`` (+, - or *) of two integer leaves, exactly (Fallback where the result could
    leave the integers doubles hold: checked before the operation, so int64 never wraps)."""
    ax = float(np.abs(x).max()) if is_lane(x) and len(x) else (abs(x) if not is_lane(x) else 0)
    ay = float(np.abs(y).max()) if is_lane(y) and len(y) else (abs(y) if not is_lane(y) else 0)
    if (ax * ay if op is operator.mul else ax + ay) >= INT_BOUND:
        raise Fallback
    return op(x, y)


def number_arith(op, x, y):
    """``x op y`` for + - * / of numbers or lanes of numbers (one of them a lane array), as
    Python gives it on each lane; a division by zero anywhere: Fallback."""
    if op is operator.truediv:
        if (y == 0).any() if is_lane(y) else y == 0:
            raise Fallback
        return op(x, y)
    if is_int(x) and is_int(y):
        return int_arith(op, x, y)
    return op(x, y)


def _dtype_of(x):
    if is_lane(x):
        return x.dtype
    if type(x) is bool:
        return np.dtype(bool)
    if type(x) is int:
        if not -INT_BOUND < x < INT_BOUND:
            raise Fallback
        return np.dtype(np.int64)
    if type(x) is float:
        return np.dtype(np.float64)
    raise Fallback


def widen(x, n: int, dtype=None) -> np.ndarray:
    """``x`` (uniform or a lane array) as a lane array of ``n`` lanes."""
    dtype = _dtype_of(x) if dtype is None else dtype
    if is_lane(x):
        return x.astype(dtype, copy=False)
    return np.full(n, x, dtype=dtype)


def to_float(x):
    """A numeric leaf as float64 (the conversion ``np.array(values, dtype=float)`` does)."""
    if is_lane(x):
        if x.dtype == np.int64 and len(x) and (np.abs(x) >= INT_BOUND).any():
            raise Fallback
        return x.astype(np.float64, copy=False)
    if type(x) is int and not -INT_BOUND < x < INT_BOUND:
        raise Fallback
    return float(x)


def from_list(values: list, mixed_numbers: bool) -> np.ndarray:
    """A lane array of the per-lane results ``values`` (Python floats, ints or bools).  Mixed
    types: float64 when ``mixed_numbers`` (the Matlab subset, where they behave alike), else
    Fallback."""
    kinds = set(map(type, values))
    if kinds == {float}:
        return np.array(values, dtype=np.float64)
    if kinds == {bool}:
        return np.array(values, dtype=bool)
    if not kinds <= {int, bool, float} or (len(kinds) > 1 and not mixed_numbers):
        raise Fallback
    if any(type(v) is int and not -INT_BOUND < v < INT_BOUND for v in values):
        raise Fallback
    return np.array(values, dtype=np.float64 if float in kinds else np.int64)


class Loop:
    """The lanes of one loop iteration that ran ``break`` or ``continue``."""

    def __init__(self):
        self.broken: list = []
        self.continued: list = []


class Outputs:
    """The two (n, 3) outputs of a chunk, filled lane subset by lane subset (each lane once)."""

    def __init__(self, n: int):
        self.n = n
        self.arrays = (np.empty((n, 3)), np.empty((n, 3)))
        self.filled = np.zeros(n, bool)

    def add(self, lanes: Lanes, outputs) -> None:
        """``outputs``: two sequences of three numeric leaves given at ``lanes``."""
        if lanes.empty:
            return
        pos = slice(None) if lanes.all else lanes.idx
        if self.filled[pos].any():
            raise Fallback
        self.filled[pos] = True
        for arr, leaves in zip(self.arrays, outputs):
            for j, leaf in enumerate(leaves):
                arr[pos, j] = to_float(leaf)

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.filled.all():
            raise Fallback
        return self.arrays


class Walker:
    """What the Matlab and the Python evaluators share: a statement list on lanes, and the
    guard that turns any error of a chunk into :class:`Fallback` (the per-step path then runs
    the chunk and reports the error as before).  A subclass defines ``statement(st, lanes,
    loop) -> lanes that go on``."""

    def block(self, body, lanes: Lanes, loop) -> Lanes:
        """Run the statements ``body`` on ``lanes``; returns the lanes that go on after it."""
        for st in body:
            if lanes.empty:
                break
            lanes = self.statement(st, lanes, loop)
        return lanes

    @staticmethod
    def guarded(run):
        """``run()`` with numpy's floating-point warnings off; any error but Fallback raised
        as Fallback."""
        with np.errstate(all="ignore"):
            try:
                return run()
            except Fallback:
                raise
            except Exception as exc:   # noqa: BLE001 - any error: the per-step path reports it
                raise Fallback from exc


def run_if(clauses, orelse, lanes: Lanes, truth, block, n: int) -> Lanes:
    """Predicated if/elif/else: ``clauses`` [(cond, body)], ``truth(cond, lanes)`` a bool (lane
    array or uniform), ``block(body, lanes) -> lanes that go on``.  Returns the lanes that go
    on after the statement."""
    rest, done = lanes, []
    for cond, body in clauses:
        if rest.empty:
            break
        yes, rest = rest.split(truth(cond, rest))
        if not yes.empty:
            done.append(block(body, yes))
    if orelse is not None and not rest.empty:
        done.append(block(orelse, rest))
        rest = Lanes(n, np.zeros(0, np.int64))
    return Lanes.union(n, done + [rest])


def run_for(items, lanes: Lanes, assign, block, body, n: int, max_items: int = 10_000_000) -> Lanes:
    """Predicated for loop over the uniform sequence ``items`` (each item given at ``lanes``):
    ``assign(item, lanes_now)`` binds the loop variable, ``block(body, lanes, loop)`` runs the
    body.  Returns the lanes that go on after the loop."""
    active, broken = lanes, []
    for k, item in enumerate(items):
        if active.empty:
            break
        if k >= max_items:
            raise Fallback
        assign(item, active, lanes)
        loop = Loop()
        out = block(body, active, loop)
        active = Lanes.union(n, [out] + loop.continued)
        broken += loop.broken
    return Lanes.union(n, [active] + broken)


class Scope:
    """Variables of a chunk's lanes: name -> value over all ``n`` lanes, and the lanes where it
    is defined (None: all).  Values are trees of a frontend's structures whose leaves are
    uniform numbers or lane arrays; ``leaves(value) -> (template, [leaf, ...])`` and
    ``build(template, leaves)`` are the frontend's, ``mixed_numbers`` its rule for leaves of
    different number types on different lanes (see :func:`from_list`)."""

    def __init__(self, n: int, leaves, build, mixed_numbers: bool):
        self.n = n
        self.vals: dict = {}
        self.defined: dict = {}
        self._leaves, self._build, self._mixed = leaves, build, mixed_numbers

    def __contains__(self, name) -> bool:
        return name in self.vals

    def read(self, name: str, lanes: Lanes):
        """The variable ``name`` at ``lanes`` (Fallback where it is undefined)."""
        d = self.defined.get(name)
        if d is not None and not (d if lanes.all else d[lanes.idx]).all():
            raise Fallback
        v = self.vals[name]
        if lanes.all:
            return v
        tpl, leaves = self._leaves(v)
        return self._build(tpl, [take(x, lanes.idx) for x in leaves])

    def write(self, name: str, value, lanes: Lanes) -> None:
        """Assign ``value`` (given at ``lanes``) to the variable ``name`` on those lanes."""
        if lanes.empty:
            return
        if lanes.all:
            self.vals[name] = value
            self.defined.pop(name, None)
            return
        tpl, leaves = self._leaves(value)
        old = self.vals.get(name)
        d = self.defined.get(name)
        if old is not None:
            otpl, oleaves = self._leaves(old)
        mine = np.zeros(self.n, bool)
        mine[lanes.idx] = True
        if old is None or otpl != tpl:
            if old is not None and (d is None or (d & ~mine).any()):
                raise Fallback              # other lanes hold a value of another structure
            self.vals[name] = self._build(tpl, [self._scatter(None, x, lanes) for x in leaves])
            self.defined[name] = mine
            return
        full = [self._scatter(o, x, lanes) for o, x in zip(oleaves, leaves)]
        self.vals[name] = self._build(tpl, full)
        if d is not None:
            d = d | mine
            if d.all():
                del self.defined[name]
            else:
                self.defined[name] = d

    def _scatter(self, old, new, lanes: Lanes):
        """The leaf ``old`` (all lanes; None: undefined) with ``new`` at ``lanes``."""
        if old is not None and not is_lane(old) and not is_lane(new) and same_uniform(old, new):
            return old
        dn = _dtype_of(new)
        if old is None:
            out = np.zeros(self.n, dn)
        else:
            do = _dtype_of(old)
            if do != dn:
                if not self._mixed:
                    raise Fallback
                dn = np.result_type(do, dn, np.int64)       # bool -> int64 -> float64
            out = widen(old, self.n, dn).copy()
        out = out.astype(dn, copy=False)
        out[lanes.idx] = new
        return out
