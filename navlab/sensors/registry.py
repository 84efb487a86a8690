"""The sensor registry: every sensor navlab knows, in order; every part of navlab loops over it.

The order of :data:`_AIDING` is the order of the bias states in the error state, of the D.2 files
and of the figures; the filter numbers the measurements in :func:`measurements` order.  A new
sensor is one definition module (see :mod:`navlab.sensors.base`) and one registration line here
(or a call of :func:`register`, as the test suite's toy sensor does).

State blocks that belong to no sensor (:data:`_BLOCKS`: the ocean current, the DVL's
calibration blocks; :class:`navlab.sensors.base.StateBlock`) are registered in a list of their
own (:func:`state_blocks`, :func:`register_block`): after the sensors' bias blocks in the error
state, when estimator.ini switches them on.  Every definition is checked when registered
(:func:`check_definitions`: dimensions, axes and keys, unique names, unique figure numbers,
the blocks a measurement reads exist).
"""

from __future__ import annotations

from contextlib import contextmanager

from navlab.sensors.base import AidingSensor, BiasModel, Measurement, StateBlock
from navlab.sensors.cmps import CMPS, CMPS_MISALIGN
from navlab.sensors.current import CURRENT
from navlab.sensors.depthm import DEPTHM
from navlab.sensors.context import MAX_READS
from navlab.sensors.dvl import DVL, DVL_LEVER, DVL_MISALIGN, DVL_SF
from navlab.sensors.dvl_wt import DVLWT
from navlab.sensors.imu import IMU, Imu
from navlab.sensors.lbl import LBL
from navlab.sensors.nhc import NHC
from navlab.sensors.posm import POSM
from navlab.sensors.usbl import USBL
from navlab.sensors.velm import VELM
from navlab.sensors.zaru import ZARU
from navlab.sensors.zupt import ZUPT

__all__ = ["imu", "aiding_sensors", "pseudo_measurements", "measurements", "get", "sensor_names",
           "aiding_names", "bias_models", "bias_model", "menu_measurements", "state_blocks",
           "register", "unregister", "registered", "register_block", "unregister_block",
           "registered_block", "check_definitions", "figure_numbers", "stable_order", "version"]

# ---- registration (one line per sensor) ---------------------------------------------------------
_AIDING: list[AidingSensor] = [POSM, DEPTHM, DVL, CMPS, VELM, LBL, USBL, DVLWT]
_PSEUDO: list[Measurement] = [ZUPT, ZARU, NHC]
_BLOCKS: list[StateBlock] = [CURRENT, DVL_SF, DVL_MISALIGN, DVL_LEVER, CMPS_MISALIGN]

_version = [0]
#: the built-in definitions and blocks added after the menus' paths were fixed (``menu_late``:
#: LBL, USBL, the water track, the compass misalignment): the plot menus list them after the
#: others, in this order (:func:`stable_order`)
_BUILTIN_LATE: tuple[str, ...] = tuple([d.name for d in _AIDING + _PSEUDO if d.menu_late]
                                       + [b.group for b in _BLOCKS if b.menu_late])
#: the names of the definitions and blocks registered after import, in registration order
#: (listed after the built-in ones, so that no existing ``--select`` path moves)
_LATE: list[str] = []


def imu() -> Imu:
    """The IMU definition (files, ini file, the gyro and accelerometer bias blocks)."""
    return IMU


def aiding_sensors() -> tuple[AidingSensor, ...]:
    """The aiding sensors with D.2 files, in registry order."""
    return tuple(_AIDING)


def pseudo_measurements() -> tuple[Measurement, ...]:
    """The pseudo-measurements without files (ZUPT, ...), in registry order."""
    return tuple(_PSEUDO)


def measurements() -> tuple[Measurement, ...]:
    """Everything the filter processes: the aiding sensors, then the pseudo-measurements; the
    position in this tuple is the measurement's code in the compiled filter."""
    return tuple(_AIDING) + tuple(_PSEUDO)


def sensor_names() -> tuple[str, ...]:
    """The names of the sensors with D.2 files: ``IMU`` and the aiding sensors."""
    return (IMU.name,) + tuple(s.name for s in _AIDING)


def aiding_names() -> tuple[str, ...]:
    return tuple(s.name for s in _AIDING)


def get(name: str):
    """The definition called ``name`` (case-insensitive: ``dvl`` is ``DVL``); KeyError naming the
    known ones otherwise."""
    low = str(name).lower()
    for d in (IMU, *_AIDING, *_PSEUDO):
        if d.name.lower() == low:
            return d
    known = ", ".join((IMU.name, *(d.name for d in _AIDING), *(d.name for d in _PSEUDO)))
    raise KeyError(f"unknown sensor {name!r}; one of {known}")


def state_blocks() -> tuple[StateBlock, ...]:
    """The state blocks of their own (environment, calibration), in registration order: their
    order in the error state (after the sensors' bias blocks) when switched on."""
    return tuple(_BLOCKS)


def bias_models() -> tuple[BiasModel, ...]:
    """Every state block after the navigation block: the IMU's (gyro, acc), each aiding
    sensor's bias (state order), the IMU's optional blocks (scale factors, misalignments; in
    the state after the IMU biases when switched on, listed after the sensors here so the plot
    menu's buttons of the others keep their numbers), the bias blocks of the sensors with
    ``menu_late`` (LBL, USBL, DVLwt: added after those), then the blocks of their own
    (:func:`state_blocks`)."""
    have = [s for s in _AIDING if s.bias is not None]
    return (IMU.bias_models + tuple(s.bias for s in have if not s.menu_late)
            + IMU.optional_models + tuple(s.bias for s in have if s.menu_late) + tuple(_BLOCKS))


def menu_measurements() -> tuple[Measurement, ...]:
    """:func:`measurements` in the plot menu's order: those with ``menu_late`` last."""
    ms = measurements()
    return tuple(m for m in ms if not m.menu_late) + tuple(m for m in ms if m.menu_late)


def bias_model(group: str) -> BiasModel:
    """The state block of ``group`` (``gyro``, ``acc``, an aiding sensor's name, ``current``)."""
    for b in bias_models():
        if b.group == group:
            return b
    raise KeyError(f"no state block {group!r}")


def version() -> int:
    """Changes whenever a sensor is registered or removed (for caches of assembled classes)."""
    return _version[0]


def stable_order(items: dict) -> dict:
    """``items`` (definition or block name -> anything, in registry order) reordered so that
    the built-in definitions keep their places and those registered later follow in the order
    they were registered: appending a sensor or a block moves no existing menu button
    (the plot menus' ``--select`` paths)."""
    late = [k for k in _BUILTIN_LATE if k in items]       # their own order, always
    late += [k for k in _LATE if k in items and k not in _BUILTIN_LATE]
    out = {k: v for k, v in items.items() if k not in late}
    out.update({k: items[k] for k in late})
    return out


def figure_numbers() -> dict[int, str]:
    """figure number -> what draws it (``"<group> bias"``, ``"<name> innovations"``) for every
    number the registered definitions declare."""
    out: dict[int, str] = {}
    for b in bias_models():
        for what, num in (("estimate", b.figures.bias), ("estimate error", b.figures.bias_err),
                          ("quality control", b.figures.qc),
                          ("true measurement error", b.figures.true_err)):
            if num is not None:
                out.setdefault(int(num), f"{b.group} {what}")
    for m in measurements():
        if m.innov_figure is not None:
            out.setdefault(int(m.innov_figure), f"{m.name} innovations")
    return out


def check_definitions(*new) -> None:
    """Check the registered definitions (and ``new``: definitions and blocks about to be
    registered):
    every state block's own check (:meth:`~navlab.sensors.base.StateBlock.check`), unique
    definition and block names, unique figure numbers, and that every block a measurement reads
    is a registered block (at most :data:`~navlab.sensors.context.MAX_READS` of them).
    ValueError naming the definitions at fault."""
    ms = list(measurements())
    blocks = list(bias_models())
    for n in new:
        if isinstance(n, StateBlock):
            blocks.append(n)
        else:
            ms.append(n)
            if isinstance(n, AidingSensor) and n.bias is not None:
                blocks.append(n.bias)
    owners = {b.group: m for m in ms if getattr(m, "bias", None) is not None
              for b in (m.bias,)}
    imu_keys = {k for k, _, _ in IMU.est_keys}
    sims = {m.name: set(m.sim_config.__dataclass_fields__) for m in ms
            if getattr(m, "sim_config", None) is not None}
    for b in blocks:
        if b.kind != "bias":
            b.check(sim_keys=sims.get(b.sim_file) if b.sim_file else None)
        elif b.group in owners:
            b.check({k for k, _, _ in owners[b.group].est_keys})
        else:
            b.check(imu_keys)
    seen: dict = {}
    for m in [IMU, *ms]:
        if m.name.lower() in seen:
            raise ValueError(f"sensor {m.name!r}: the name is taken by another definition")
        seen[m.name.lower()] = getattr(m, "bias", None)
    groups: dict = {}
    for b in blocks:
        if b.group in groups:
            raise ValueError(f"state block {b.group!r}: the name is taken by another block")
        groups[b.group] = b
        if seen.get(b.group.lower(), b) is not b:
            raise ValueError(f"state block {b.group!r}: the name is a sensor's that does not "
                             "own it")
    owner: dict = {}
    figs = [(int(n), f"state block {b.group!r}") for b in blocks
            for n in (b.figures.bias, b.figures.bias_err, b.figures.qc, b.figures.true_err)
            if n is not None]
    figs += [(int(m.innov_figure), f"measurement {m.name!r} (innovations)") for m in ms
             if m.innov_figure is not None]
    for num, who in figs:
        if num in owner:
            raise ValueError(f"figure {num} is declared by {owner[num]} and by {who}")
        owner[num] = who
    for m in ms:
        reads = m.read_blocks
        if len(reads) > MAX_READS:
            raise ValueError(f"measurement {m.name!r} reads {len(reads)} state blocks, at most "
                             f"{MAX_READS}")
        own = getattr(m, "bias", None)
        for g in reads:
            if g not in groups and not (own is None and g == (m.bias_group or m.name)):
                raise ValueError(f"measurement {m.name!r} reads state block {g!r}, which is not "
                                 "registered")


def register(defn: Measurement) -> None:
    """Add a definition at the end of its list (aiding sensors before the pseudo-measurements),
    and the state blocks it owns (``defn.calib.all``: a further DVL's calibration blocks,
    :mod:`navlab.sensors.dvl_calib`) at the end of :func:`state_blocks`; all checked together
    first (:func:`check_definitions`)."""
    try:
        get(defn.name)
    except KeyError:
        pass
    else:
        raise ValueError(f"a sensor called {defn.name!r} is registered already")
    owned = _owned_blocks(defn)
    check_definitions(defn, *owned)
    _add_blocks(owned)
    (_AIDING if isinstance(defn, AidingSensor) else _PSEUDO).append(defn)
    _LATE.append(defn.name)
    _version[0] += 1


def _owned_blocks(defn) -> tuple:
    """The state blocks a definition owns (its ``calib`` blocks; none for most)."""
    calib = getattr(defn, "calib", None)
    return tuple(calib.all) if calib is not None else ()


def _add_blocks(blocks) -> None:
    """Append checked blocks to :func:`state_blocks` and to the late names."""
    _BLOCKS.extend(blocks)
    _LATE.extend(b.group for b in blocks)
    _version[0] += 1


def _remove_block(block: StateBlock) -> None:
    """Take a block out of :func:`state_blocks` and of the late names."""
    _BLOCKS.remove(block)
    if block.group in _LATE:
        _LATE.remove(block.group)
    _version[0] += 1


def unregister(name: str) -> None:
    """Remove the definition called ``name`` (and the state blocks it owns)."""
    d = get(name)
    (_AIDING if isinstance(d, AidingSensor) else _PSEUDO).remove(d)
    if d.name in _LATE:
        _LATE.remove(d.name)
    for b in _owned_blocks(d):
        if b in _BLOCKS:
            _remove_block(b)
    _version[0] += 1


@contextmanager
def registered(defn: Measurement):
    """``with registered(MySensor()):`` the sensor is known inside the block only."""
    register(defn)
    try:
        yield defn
    finally:
        unregister(defn.name)


def register_block(block: StateBlock) -> None:
    """Add a state block of its own at the end of :func:`state_blocks` (checked first:
    :func:`check_definitions`)."""
    if not isinstance(block, StateBlock):
        raise TypeError(f"register_block takes a StateBlock, not {type(block).__name__}")
    if any(b.group == block.group for b in bias_models()):
        raise ValueError(f"a state block called {block.group!r} is registered already")
    check_definitions(block)
    _add_blocks((block,))


def unregister_block(group: str) -> None:
    """Remove the state block of its own called ``group``."""
    for b in _BLOCKS:
        if b.group == group:
            _remove_block(b)
            return
    raise KeyError(f"no registered state block {group!r}")


@contextmanager
def registered_block(block: StateBlock):
    """``with registered_block(MY_BLOCK):`` the block is known inside the with-block only."""
    register_block(block)
    try:
        yield block
    finally:
        unregister_block(block.group)
