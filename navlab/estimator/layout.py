"""The error-state layout: which blocks, in which order, at which indices.

Order (:mod:`navlab.estimator.blocks`): the navigation block (9), the IMU bias blocks (gyro 3,
accelerometer 3), the IMU's optional coupled blocks that estimator.ini switches on (gyro and
accelerometer scale factors 3 + 3, ``estimate_IMU_scale_factors = 1``; triad misalignments 3 + 3,
``estimate_IMU_misalignment = 1``; :meth:`navlab.sensors.imu.Imu.state_models`), then the bias
block of every aiding sensor present in ``data/``, in registry order
(:mod:`navlab.sensors.registry`), then the state blocks of their own that estimator.ini switches
on (``estimate_current``, ``estimate_DVL_sf``, ...; a calibration block only with its sensor
present), in :func:`~navlab.sensors.registry.state_blocks` order.  With the guide's four sensors that is the guide's 22-state
vector ``dp_L(3) dv_L(3) eps_L(3) gyro(3) acc(3) posm(2) depthm(1) DVL(3) cmps(1)``.  The coupled
blocks come first, so the series discretisation covers ``[0, n_coupled)`` and the rest are
independent scalar Markov states.  This module is the only place that knows the indices; every
other module asks the layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navlab.estimator.blocks import NAV, Block
from navlab.sensors import registry
from navlab.sensors.context import MAX_READS

__all__ = ["StateLayout"]


@dataclass(frozen=True)
class StateLayout:
    """The blocks of the error state (module docstring).

    ``blocks``: in state order, the navigation block first; ``sensors``: the aiding sensors with
    a bias block, in order; ``n``: the number of states; ``n_coupled``: the states
    ``[0, n_coupled)`` whose dynamics are coupled; ``names``: every state's name.
    """

    blocks: tuple[Block, ...]
    sensors: tuple[str, ...]

    @classmethod
    def for_sensors(cls, present, cfg=None) -> "StateLayout":
        """The layout with bias blocks for the aiding sensors in ``present`` (names) and the
        IMU blocks that estimator.ini ``cfg`` switches on (None: the IMU biases only)."""
        blocks = [NAV]
        start = NAV.size

        def add(b):
            blocks.append(Block(b.group, start, b.dim, b.state_names, b.unit, b.coupling, b))
            return start + b.dim

        for b in registry.imu().state_models(cfg):
            start = add(b)
        sensors = []
        for s in registry.aiding_sensors():
            if s.name in present and s.bias is not None:
                start = add(s.bias)
                sensors.append(s.name)
        for b in registry.state_blocks():
            if b.enabled(cfg) and (not b.reader or b.reader in present):
                start = add(b.for_config(cfg))
        coupled = [blk.coupled for blk in blocks]
        first_free = coupled.index(False) if False in coupled else len(coupled)
        if any(coupled[first_free:]):
            raise ValueError("coupled state blocks must come before the uncoupled ones")
        return cls(tuple(blocks), tuple(sensors))

    @property
    def n(self) -> int:
        return self.blocks[-1].stop

    @property
    def n_coupled(self) -> int:
        return max((b.stop for b in self.blocks if b.coupled), default=0)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for b in self.blocks for n in b.names)

    @property
    def bias_blocks(self) -> tuple[Block, ...]:
        """The blocks after the navigation block, in state order."""
        return self.blocks[1:]

    @property
    def bias_groups(self) -> tuple[str, ...]:
        """``('gyro', 'acc', *aiding sensors present)``, in state order."""
        return tuple(b.name for b in self.bias_blocks)

    @property
    def slices(self) -> dict[str, slice]:
        """bias group -> its slice of the error state."""
        return {b.name: b.slice for b in self.bias_blocks}

    @property
    def n_nav(self) -> int:
        """Size of the navigation block; the bias states are ``[n_nav, n)``."""
        return NAV.size

    def block(self, group: str) -> Block:
        for b in self.blocks:
            if b.name == group:
                return b
        raise KeyError(group)

    def offset(self, group: str) -> int:
        """First state index of a block, -1 if absent (for the compiled kernels)."""
        for b in self.blocks:
            if b.name == group:
                return b.start
        return -1

    def offsets_table(self, measurements) -> np.ndarray:
        """``(C, MAX_READS)`` int64: per measurement (in the order given) the first state index
        of each block it reads (:attr:`navlab.sensors.base.Measurement.read_blocks`), -1 for a
        block not in this layout and for the unused places (the models' ``offs``)."""
        out = np.full((len(measurements), MAX_READS), -1, dtype=np.int64)
        for c, m in enumerate(measurements):
            for j, g in enumerate(m.read_blocks):
                out[c, j] = self.offset(g)
        return out

    def coupling_offset(self, coupling: str) -> int:
        """First state of the block with ``coupling`` (``rate``: the gyro bias, ``force``: the
        accelerometer bias), -1 if none: the biases the navigation equations subtract."""
        for b in self.blocks:
            if b.coupling == coupling:
                return b.start
        return -1

    def imu_offsets(self):
        """First state of the gyro and accelerometer scale-factor and misalignment blocks,
        ``[gyro_sf, acc_sf, gyro_mis, acc_mis]`` (int64, -1 when absent): the corrections the
        navigation equations apply (naveq ``comp``)."""
        return np.array([self.coupling_offset(c) for c in
                         ("rate_sf", "force_sf", "rate_mis", "force_mis")], dtype=np.int64)

    def bias_slice(self, group: str) -> slice:
        """The slice of ``group`` within the bias states (index 0 = the first bias state)."""
        b = self.block(group)
        return slice(b.start - NAV.size, b.stop - NAV.size)

    def coupling_tables(self, params: dict):
        """``(kinds, offsets, params)`` of the coupled blocks for the compiled F/Q builder:
        each block's code in :func:`~navlab.estimator.blocks.coupling_functions` (int64), first
        state index (int64) and parameter row (float64, zero padded) from ``params`` (block
        name -> its parameters; blocks not in it have none)."""
        cb = [b for b in self.blocks if b.coupled]
        width = max([1] + [len(v) for v in params.values()])
        par = np.zeros((len(cb), width))
        for i, b in enumerate(cb):
            v = np.asarray(params.get(b.name, ()), dtype=float)
            par[i, :v.size] = v
        return (np.array([b.kind for b in cb], dtype=np.int64),
                np.array([b.start for b in cb], dtype=np.int64), par)

