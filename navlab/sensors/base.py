"""What a sensor is: one definition that every part of navlab loops over.

A :class:`Measurement` is anything the Kalman filter processes as ``(z, H, R)``: an aiding sensor
with D.2 files (:class:`AidingSensor`) or a pseudo-measurement without files (the zero-velocity
update, :mod:`navlab.sensors.zupt`).  A definition says, in one place:

* what is measured: dimension ``dim``, SI unit, axis labels, display unit and scale;
* its files (guide D.2): time vector, measurement file and its columns, quality dimension;
* its ini keys: its own ``<name>_sim.ini`` class, its estimator.ini keys (assembled into
  estimator.ini by :mod:`navlab.sensors.configs`), ``<name>_available`` and
  ``<name>_was_used_for_init``;
* its bias state block (:class:`BiasModel`, a first-order Markov process per axis);
* its measurement model: a numba-compatible function with the signature of
  :data:`navlab.sensors.context.MODEL_SIG` that writes z, H and R rows (compiled on first use,
  cached, and called by the filter through a tuple of compiled functions);
* how it is simulated, initialised (``navlab-init``, ``navlab-cov``) and compared with a state
  history (quality control and true-error figures), and the numbers of its figures.

The base classes hold no sensor names; the sensor modules (``posm.py``, ``depthm.py``, ...) do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, ClassVar

import numpy as np

from navlab.core.config.base import KeyFields
from navlab.core.errors import ConfigError

__all__ = ["StateBlock", "BiasModel", "BLOCK_KINDS", "BiasFigures", "Measurement", "AidingSensor",
           "SimPlan", "interp_at",
           "misalignment_R_SB", "scale_and_misalign"]

DEG = math.pi / 180.0

@dataclass(frozen=True)
class BiasFigures:
    """Figure numbers of a bias group: its estimate, estimate minus truth, quality control and
    the sensor's true total measurement error (docs/figures.md; None: the group has no such
    figure, e.g. the IMU scale factors, whose measurement error is the gyro's/accelerometer's)."""

    bias: int
    bias_err: int
    qc: int | None
    true_err: int | None


#: the kinds of state block: a sensor's own bias, an environment state seen by several
#: measurements (ocean current), a calibration constant of a sensor (scale factor, misalignment)
BLOCK_KINDS = ("bias", "environment", "calibration")


@dataclass(frozen=True)
class StateBlock:
    """A block of error states: one first-order Markov process per component, declared once.

    A sensor's bias (``kind = "bias"``, its definition's ``bias``, in the state when the sensor
    is present), an environment state (``"environment"``: the ocean current) or a calibration
    state (``"calibration"``: the DVL scale factor) registered on its own
    (:func:`navlab.sensors.registry.register_block`) and switched on by its estimator.ini key
    ``switch``.  A measurement reads blocks by name (:attr:`Measurement.reads`).

    ``group``: the block's name (``gyro``, ``acc``, a sensor's name, ``current``); ``state``:
    its name in the results store (``sav_<state>_<src>``, ``sav_std_<state>_<src>``) and in
    the sim store (``sav_<state>``; random constant ``<state without _bias>_const``); ``axes``:
    display label of each component; ``state_axes``: suffix of each component's state name
    (empty for one component); ``unit``: SI unit; ``display_unit``/``display_scale``: how
    figures show it (SI times scale); ``std_keys``/``T_keys``: the estimator.ini keys of the
    model std and time constant of each component (one key may serve several components; T = 0
    or inf: a random constant), ``ini_scale`` converting the std keys' unit to SI;
    ``white_keys``/``white_scale``: the sensor's white-noise keys (the summary figure's model);
    ``coupling``: how the error enters the navigation errors (``"none"``: only through H;
    ``"rate"``/``"force"``: an IMU gyro or accelerometer bias, ``-R_LB b`` in the attitude or
    velocity error rate); ``sim_tv``: the sim-store time vector of its simulated truth;
    ``title``: what the state is in figure titles (default ``"<group> bias"``).

    Blocks of their own (not a sensor's bias) further declare: ``switch`` (the estimator.ini
    flag that puts them in the state), ``reader`` (the aiding sensor that must be present too,
    "" for none), ``est_keys`` (their estimator.ini keys, :func:`navlab.core.config.base.key_fields`:
    the switch, std and T keys), and their simulated truth: ``sim_file`` (the sensor whose
    ``<name>_sim.ini`` holds the keys; "" for simulator.ini), ``sim_keys`` (those keys),
    ``sim_switch`` (a simulator.ini flag that switches the simulated truth on; "" when it is
    simulated with its sensor), ``sim_std_keys``/``sim_T_keys`` (Markov part, may be empty),
    ``sim_const_keys`` (random constant part), ``sim_scale`` (their unit to SI), ``sim_h_key``
    (the simulator.ini key of its truth's time step [s]).  ``dim_key``: a key that sizes the
    block (:meth:`for_config`), to one of ``dim_choices`` (default: 1 or all) components:
    ``dim_mode = "common"``, 1 is one state common to all axes (a DVL scale factor);
    ``"first"``, n is its first n axes (a horizontal or 3-D current; the key is then in its
    ``sim_keys`` too, so the simulated truth has the same axes).  ``menu_late``: a built-in
    block added after the sensors with ``menu_late`` (:attr:`Measurement.menu_late`), listed
    after them in the plot menus so that no earlier ``--select`` path moves.
    """

    group: str
    state: str
    axes: tuple[str, ...]
    state_axes: tuple[str, ...]
    unit: str
    display_unit: str
    display_scale: float
    std_keys: tuple[str, ...]
    T_keys: tuple[str, ...]
    figures: BiasFigures
    ini_scale: float = 1.0
    white_keys: tuple[str, ...] = ()
    white_scale: float = 1.0
    coupling: str = "none"
    sim_tv: str = ""
    title: str = ""
    kind: str = "bias"
    switch: str = ""
    reader: str = ""
    est_keys: KeyFields = ()
    sim_file: str = ""
    sim_keys: KeyFields = ()
    sim_switch: str = ""
    sim_std_keys: tuple[str, ...] = ()
    sim_T_keys: tuple[str, ...] = ()
    sim_const_keys: tuple[str, ...] = ()
    sim_scale: float = 1.0
    sim_h_key: str = ""
    dim_key: str = ""
    dim_mode: str = "common"
    dim_choices: tuple[int, ...] = ()
    menu_late: bool = False

    @property
    def label(self) -> str:
        """The state's name in figure titles (``title``, or ``"<group> bias"``)."""
        return self.title or f"{self.group} bias"

    @property
    def dim(self) -> int:
        return len(self.axes)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the components' error states (``Dv_DVL_bias_x`` ..., or ``Dz_depthm_bias``)."""
        if not self.state_axes:
            return (self.state,)
        return tuple(f"{self.state}_{a}" for a in self.state_axes)

    @property
    def const_name(self) -> str:
        """Sim-store name of the simulated random constant part (``Dv_DVL_const``)."""
        return self.state.replace("_bias", "_const")

    def std_T(self, cfg) -> tuple[np.ndarray, np.ndarray]:
        """Model std (SI) and time constant [s] per component from estimator.ini ``cfg``."""
        std = np.array([float(getattr(cfg, k)) for k in self.std_keys]) * self.ini_scale
        T = np.array([float(getattr(cfg, k)) for k in self.T_keys])
        return std, T

    def enabled(self, cfg) -> bool:
        """Whether the block is in the error state for estimator.ini ``cfg``: a bias block
        always (with its sensor), another when its ``switch`` is 1 (never with ``cfg`` None)."""
        if not self.switch:
            return True
        return cfg is not None and int(getattr(cfg, self.switch, 0) or 0) == 1

    @property
    def sizes(self) -> tuple[int, ...]:
        """The component counts its ``dim_key`` may choose (``dim_choices``, default 1 or all)."""
        return tuple(self.dim_choices) or (1, self.dim)

    def for_config(self, cfg) -> "StateBlock":
        """The block as ``cfg`` (estimator.ini or the ini file of its simulated truth) sizes it
        with its ``dim_key`` (:meth:`with_dim`); itself without one, or when ``cfg`` lacks the
        key.  A value not in :attr:`sizes` is a ConfigError naming the key."""
        if not self.dim_key or getattr(cfg, self.dim_key, None) is None:
            return self
        n = int(getattr(cfg, self.dim_key))
        if n not in self.sizes:
            file, line = cfg.where(self.dim_key) if hasattr(cfg, "where") else (None, None)
            raise ConfigError(f"{self.dim_key} = {n}: the {self.label} has "
                              f"{' or '.join(map(str, self.sizes))} components", file=file,
                              line=line, key=self.dim_key)
        return self.with_dim(n)

    def with_dim(self, n: int) -> "StateBlock":
        """The block with ``n`` components: itself (n = dim), one common component (n = 1,
        ``dim_mode = "common"``) or its first n axes (``"first"``)."""
        if n == self.dim:
            return self
        if self.dim_mode == "first" and 1 <= n < self.dim:
            cut = lambda keys: keys[:n]
            return replace(self, axes=self.axes[:n], state_axes=self.state_axes[:n],
                           std_keys=cut(self.std_keys), T_keys=cut(self.T_keys),
                           sim_std_keys=cut(self.sim_std_keys), sim_T_keys=cut(self.sim_T_keys),
                           sim_const_keys=cut(self.sim_const_keys))
        if n != 1 or self.dim_mode != "common":
            raise ValueError(f"state block {self.group!r} has {self.dim} components, not {n}")
        return replace(self, axes=("common",), state_axes=(), std_keys=self.std_keys[:1],
                       T_keys=self.T_keys[:1])

    def sim_model(self, cfg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(std, T, std_const)`` per component (SI, s) of the simulated truth from the sim
        ini ``cfg`` holding :attr:`sim_keys` (zeros where the block declares no such keys)."""
        n = self.dim
        get = lambda keys, scale: (np.array([float(getattr(cfg, k)) for k in keys]) * scale
                                   if keys else np.zeros(n))
        return (get(self.sim_std_keys, self.sim_scale),
                get(self.sim_T_keys, 1.0) if self.sim_T_keys else np.full(n, np.inf),
                get(self.sim_const_keys, self.sim_scale))

    def check(self, est_keys=None, sim_keys=None) -> None:
        """A definition error (ValueError naming the block): dimension vs axes vs keys, the
        kind, the switch key declared among ``est_keys``, every sim key among ``sim_keys``;
        with ``est_keys`` (the names of the estimator.ini keys its definition declares: its
        sensor's, or its own) its std, T and white-noise keys among them, with ``sim_keys``
        (the names of the ini file that holds its simulated truth) its sim keys among them."""
        where = f"state block {self.group!r}"
        if self.kind not in BLOCK_KINDS:
            raise ValueError(f"{where}: kind {self.kind!r} is not one of {', '.join(BLOCK_KINDS)}")
        n = self.dim
        if n < 1:
            raise ValueError(f"{where}: no axes")
        if self.state_axes and len(self.state_axes) != n:
            raise ValueError(f"{where}: {len(self.state_axes)} state_axes for {n} axes")
        if not self.state_axes and n != 1:
            raise ValueError(f"{where}: {n} axes need state_axes (one name suffix each)")
        for what, keys in (("std_keys", self.std_keys), ("T_keys", self.T_keys)):
            if len(keys) != n:
                raise ValueError(f"{where}: {len(keys)} {what} for {n} axes")
        for what, keys in (("sim_std_keys", self.sim_std_keys), ("sim_T_keys", self.sim_T_keys),
                           ("sim_const_keys", self.sim_const_keys)):
            if keys and len(keys) != n:
                raise ValueError(f"{where}: {len(keys)} {what} for {n} axes")
        if self.kind != "bias":
            est = {k for k, _, _ in self.est_keys}
            if not self.switch or self.switch not in est:
                raise ValueError(f"{where}: its switch key {self.switch!r} must be one of its "
                                 "est_keys")
            if self.dim_key and self.dim_key not in est:
                raise ValueError(f"{where}: dim_key {self.dim_key!r} is not one of its est_keys")
            if self.dim_mode not in ("common", "first"):
                raise ValueError(f"{where}: dim_mode {self.dim_mode!r} is not common or first")
            if (self.dim_key and self.dim_mode == "first" and self.sim_keys
                    and self.dim_key not in {k for k, _, _ in self.sim_keys}):
                raise ValueError(f"{where}: dim_key {self.dim_key!r} must be one of its sim_keys "
                                 "too (its truth has the same axes)")
            sim = {k for k, _, _ in self.sim_keys}
            for k in (*self.sim_std_keys, *self.sim_T_keys, *self.sim_const_keys,
                      *((self.sim_switch,) if self.sim_switch else ()),
                      *((self.sim_h_key,) if self.sim_h_key else ())):
                if k not in sim:
                    raise ValueError(f"{where}: simulator key {k!r} is not one of its sim_keys")
            est_keys = {k for k, _, _ in self.est_keys} if est_keys is None else est_keys
        if est_keys is not None:
            missing = [k for k in (*self.std_keys, *self.T_keys, *self.white_keys)
                       if k not in est_keys]
            if missing:
                raise ValueError(f"{where}: estimator.ini keys {', '.join(missing)} are not "
                                 "declared")
        if sim_keys is not None:
            missing = [k for k, _, _ in self.sim_keys if k not in sim_keys]
            if missing:
                raise ValueError(f"{where}: its sim_keys {', '.join(missing)} are not in the "
                                 f"ini file of {self.sim_file or 'the simulator'}")


#: the name of a sensor's bias block definition before blocks of other kinds existed
BiasModel = StateBlock


@dataclass
class SimPlan:
    """A sensor's own plan of its simulated measurements (:meth:`AidingSensor.sim_plan`).

    ``rows`` (K',) int: the epochs of its time vector that give a measurement (in order);
    ``std_w`` (K', dim) or None: the white-noise std of each, in ``<name>_sim.ini`` units,
    instead of :meth:`AidingSensor.sim_model`'s (a quality-intervals file still overrides it);
    ``measure(truth, err, rng) -> (K', value_cols)``: the measurements from the truth at those
    epochs, the drawn errors (``err.extra`` takes extra sim-store variables, ``{name: (array,
    unit)}``) and the sensor's generator (after the error draws).
    """

    rows: np.ndarray
    std_w: np.ndarray | None
    measure: Callable


class Measurement:
    """A measurement the Kalman filter processes (module docstring).

    Class attributes of a definition: ``name``, ``dim``, ``unit`` (SI), ``axes`` (label per
    component), ``display_unit``/``display_scale``, ``innov_figure`` (figure number of the
    innovations or None), ``est_keys`` (its estimator.ini keys,
    :func:`navlab.core.config.base.key_fields`),
    ``model`` (the numba-compatible model function, :data:`navlab.sensors.context.MODEL_SIG`);
    for a pseudo-measurement ``intervals_file``, ``continuous``, ``bias_group`` and the methods
    :meth:`enabled`, :meth:`rate_hz` (below).  Every measurement has an innovation-gate key in
    estimator.ini (:mod:`navlab.sensors.gating`).
    """

    name: ClassVar[str] = ""
    dim: ClassVar[int] = 0
    unit: ClassVar[str] = ""
    axes: ClassVar[tuple[str, ...]] = ()
    display_unit: ClassVar[str] = ""
    display_scale: ClassVar[float] = 1.0
    innov_figure: ClassVar[int | None] = None
    est_keys: ClassVar[KeyFields] = ()
    model: ClassVar[Callable] = None
    has_files: ClassVar[bool] = False
    intervals_file: ClassVar[str | None] = None
    continuous: ClassVar[bool] = False
    bias_group: ClassVar[str | None] = None
    #: a sensor added after the IMU's optional blocks and the pseudo-measurements: its figures
    #: follow theirs in the plot menu's sensor submenus, so the buttons of the figures that
    #: existed before it keep their numbers (``--select`` paths; the state order is unchanged)
    menu_late: ClassVar[bool] = False
    reads: ClassVar[tuple[str, ...]] = ()

    @property
    def read_blocks(self) -> tuple[str, ...]:
        """The state blocks the model reads, in the order of its ``offs`` array: ``reads``,
        or by default its own bias block (``bias_group``, else its name).  The first is its
        own bias block (the one a quality file's bias model and a depth-dependent std
        change)."""
        return tuple(self.reads) or ((self.bias_group or self.name),)

    def params(self, cfg) -> np.ndarray:
        """Constant parameters of the model from estimator.ini ``cfg`` (read by the model as
        ``par``); none by default."""
        return np.zeros(0)

    # ---- when the filter processes a pseudo-measurement (no files) ---------------------------
    # ``intervals_file``: an interval pseudo-measurement, processed at every KF step inside the
    # intervals of this working-directory file (ZUPT_intervals.txt); ``continuous``: processed
    # over the whole run, at every KF step or at :meth:`rate_hz`.  ``bias_group``: the bias block
    # the model's ``offs[0]`` points at (None: its own; ZARU: the gyro bias); ``reads``: every
    # block the model reads (its ``offs``, :attr:`read_blocks`).
    def enabled(self, cfg) -> bool:
        """Whether estimator.ini ``cfg`` switches this pseudo-measurement on (default: yes)."""
        return True

    def rate_hz(self, cfg) -> float:
        """A continuous pseudo-measurement's rate [Hz] from ``cfg``: KF steps are added on a
        grid of this rate and it is processed at those steps only; an interval
        pseudo-measurement's: processed only at the first KF step in each 1/rate interval
        inside its intervals; 0: at every KF step."""
        return 0.0

    def compiled_model(self):
        """The model compiled with :data:`~navlab.sensors.context.MODEL_SIG` (once per process,
        cached on disk by numba)."""
        from navlab.sensors.context import compile_model
        return compile_model(type(self).model)

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name}>"


class AidingSensor(Measurement):
    """An aiding sensor with D.2 files, a simulator ini file and a bias block.

    Further class attributes: ``title`` (what it measures, in ini texts: "position"),
    ``tv_file``, ``value_file``, ``value_cols`` (D.2 files), ``value_unit`` (of the stored value),
    ``ini_scale`` (its std keys' unit to SI: 1, or pi/180 for degrees), ``white_keys``
    (estimator.ini white-noise std keys), ``bias`` (:class:`BiasModel` or None), ``sim_config``
    (the ``<name>_sim.ini`` class), ``overlay`` (the total-state figure quantity it is drawn on:
    ``n_E``, ``z``, ``yaw``, ``v_EB_B`` or None), ``state_fields`` (the state-history fields
    :meth:`residual` needs), ``init_rows`` (the initial-error coordinates ``[dp_L, dv_B, eps_L]``
    a measurement used for the initial value initialises, for navlab-cov), ``available_meaning``
    and ``init_meaning`` (texts of its simulator.ini and cov_matrix.ini keys), ``sim_white``
    (sim-store name of its simulated white noise), ``value_limit`` (the physical range of its
    values, a :class:`navlab.core.datafiles.Limit`: a value outside is refused naming file:line,
    docs/data-files.md "Physical ranges"), ``init_needs_attitude`` (navlab-init asks
    :meth:`init_values_with_attitude`), ``switch_partner`` (a sensor that measures at the
    epochs this one does not: a DVL's water track names its bottom track; the QC figures shade
    the partner's epochs), ``own_stream`` (its simulated errors drawn from a generator keyed by
    its name, not by its place in the registry: adding it moves no other sensor's random
    stream), ``optional_keys`` (a navlab extension: its
    ``<name>_available`` and ``<name>_was_used_for_init`` keys default to 0, so working
    directories written before it existed still load), ``availability`` (the rule a mission's
    geometry applies to it, docs/mission-planning.md).
    """

    has_files: ClassVar[bool] = True
    title: ClassVar[str] = ""
    tv_file: ClassVar[str] = ""
    value_file: ClassVar[str] = ""
    value_cols: ClassVar[int] = 1
    value_unit: ClassVar[str] = ""
    ini_scale: ClassVar[float] = 1.0
    white_keys: ClassVar[tuple[str, ...]] = ()
    bias: ClassVar[BiasModel | None] = None
    sim_config: ClassVar[type | None] = None
    overlay: ClassVar[str | None] = None
    state_fields: ClassVar[tuple[str, ...]] = ()
    init_rows: ClassVar[tuple[int, ...]] = ()
    available_meaning: ClassVar[str] = ""
    init_meaning: ClassVar[str] = ""
    sim_white: ClassVar[str] = ""
    value_limit: ClassVar[object] = None
    optional_keys: ClassVar[bool] = False
    init_needs_attitude: ClassVar[bool] = False
    #: when a mission (mission.ini) lets it measure: "always", "bottom_lock" (the DVL's
    #: altitude range), "surface" (GNSS), "range" (an acoustic transponder within range) or
    #: "usbl" (within the USBL cone and range); navlab.simulator.mission.availability
    availability: ClassVar[str] = "always"
    #: working-directory files the sensor reads besides its D.2 files (LBL: the transponder
    #: file): navlab-sim copies them to ``data/sim_ini_used/``, navlab-batch into every run
    input_files: ClassVar[tuple[str, ...]] = ()
    switch_partner: ClassVar[str] = ""
    own_stream: ClassVar[bool] = False

    # ---- files ----------------------------------------------------------------------------
    @property
    def value_stem(self) -> str:
        """Stem of the measurement file (``sav_v_EB_B_DVL_m``), the key of its values."""
        return self.value_file.rsplit(".", 1)[0]

    @property
    def tv_stem(self) -> str:
        return self.tv_file.rsplit(".", 1)[0]

    @property
    def files(self) -> tuple[str, tuple[tuple[str, int], ...]]:
        """``(time-vector file, ((measurement file, columns),))`` as in guide D.2."""
        return self.tv_file, ((self.value_file, self.value_cols),)

    @property
    def limits(self) -> dict:
        """measurement file -> its physical range (:class:`navlab.core.datafiles.Limit`)."""
        return {} if self.value_limit is None else {self.value_file: self.value_limit}

    def read_values(self, values: np.ndarray, path) -> np.ndarray:
        """The measured values (N, value_cols) in SI as the model reads them, from the D.2 file's
        array (``path`` for messages); checks beyond the file format go here."""
        return values

    def linearisation_values(self, cfg, workdir, tv: np.ndarray) -> np.ndarray | None:
        """Further value columns (N, k) the model reads after the measured ones, for the
        measurement times ``tv`` (N,) [s], from estimator.ini ``cfg`` and the working directory
        ``workdir`` (a :class:`navlab.core.workdir.Workdir`); None (the default): none.  The DVL
        gives the velocity its calibration columns are linearised at on navlab-calib's second
        pass (navlab.sensors.dvl)."""
        return None

    # ---- estimator ------------------------------------------------------------------------
    def white_std(self, cfg) -> np.ndarray:
        """White-noise std per component (dim,) [SI] from estimator.ini ``cfg``."""
        return np.array([float(getattr(cfg, k)) for k in self.white_keys]) * self.ini_scale

    def bias_depth_coefficient(self, cfg) -> float | None:
        """``d std / d depth`` of a bias std that grows with depth (std = depth * c + 1 mm at
        every KF step), or None for a constant model (the default)."""
        return None

    def init_values(self, tv: np.ndarray, values: np.ndarray, t: float):
        """``({estimator.ini key: value in ini units}, inside)`` at time t for navlab-init, from
        this sensor's measurements (``inside``: t within the data, else the nearest used); an
        empty dict when the sensor gives no initial value."""
        return {}, True

    def init_values_with_attitude(self, tv: np.ndarray, values: np.ndarray, t: float,
                                  roll: float, pitch: float, yaw: float):
        """Like :meth:`init_values`, for a sensor with ``init_needs_attitude`` whose initial value
        needs the initial attitude (roll, pitch, yaw relative north [rad], found by navlab-init
        first), e.g. a velocity in the north-east-down frame given as ``v_EB_B``."""
        return {}, True

    def init_map(self, R_NB: np.ndarray) -> np.ndarray:
        """``A`` (len(init_rows), dim): the initial error it gives is ``-A (bias + noise)`` in the
        ``init_rows`` coordinates (navlab-cov), at the initial attitude ``R_NB`` (B to
        north-east-down); the identity by default (the measurement is in those coordinates)."""
        return np.eye(len(self.init_rows), self.dim)

    # ---- simulator ------------------------------------------------------------------------
    def sim_model(self, cfg, depth: np.ndarray):
        """``(std_w, std_bias, T)`` per component in ``<name>_sim.ini`` units from its config
        ``cfg`` at the measurement depths ``depth`` (K,) [m]: each (n,) or (K, n)."""
        raise NotImplementedError

    def sim_errors(self, cfg) -> dict:
        """Extra error parameters of :func:`navlab.simulator.sensors.simulate_aiding_errors`
        (``std_const``; ``std_sf`` and ``std_misalign`` where the sensor has them), SI."""
        raise NotImplementedError

    def measure(self, truth, k: np.ndarray, err, cfg=None, blocks=None) -> np.ndarray:
        """The simulated measurement (K, value_cols) from the truth at simulator steps ``k``
        (``truth`` has the :class:`navlab.simulator.trajectory.Trajectory` fields), the drawn
        errors ``err`` (``.total_additive`` (K, dim), ``.sf``, ``.misalign``), its
        ``<name>_sim.ini`` ``cfg`` and the simulated truth of the state blocks of their own
        (``blocks``: group -> :class:`navlab.simulator.sensors.BlockTruth`, e.g. the ocean
        current a water-track velocity sees)."""
        raise NotImplementedError

    def sim_plan(self, workdir, cfg, truth, rng) -> SimPlan | None:
        """None (the default): every epoch of the sensor's time vector gives a measurement,
        :meth:`measure` makes it.  A sensor whose epochs, noise or values depend on the
        geometry or on random events (acoustic ranges: transponders in range, dropouts, wild
        points) returns a :class:`SimPlan`, from its ``<name>_sim.ini`` ``cfg``, the truth at
        its epochs (:class:`navlab.simulator.trajectory.Trajectory` fields) and its generator
        (drawn from first)."""
    def sim_select(self, truth, cfgs) -> np.ndarray | None:
        """Which of the epochs the simulator gives (``truth``: the true trajectory at them) the
        sensor measures, from the simulator's configurations ``cfgs``
        (:class:`navlab.sensors.configs.SimConfigs`): a bool mask (K,), or None for all (the
        default).  A DVL measures over ground only where it has bottom lock
        (:mod:`navlab.sensors.seabed`), its water track elsewhere."""
        return None

    def sim_extra_variables(self, err) -> dict:
        """Sim-store variables beyond bias, constant and white noise: {name: (array, unit)}."""
        return {}

    # ---- comparisons (plot) -------------------------------------------------------------------
    def residual_values(self, values: np.ndarray, path) -> np.ndarray | None:
        """The stored values (N, value_cols) of the file ``path`` as :meth:`residual` reads them
        (the default: unchanged; a sensor whose values refer to other files of the working
        directory resolves them here, e.g. LBL's transponder numbers); None when it cannot."""
        return values

    def residual(self, values: np.ndarray, state, cfg=None) -> np.ndarray | None:
        """Measurement minus what ``state`` predicts, (N, dim) SI, at the measurement times.

        ``values`` (N, value_cols) as stored; ``state`` a state history at the same times with the
        :attr:`state_fields` (``n_E`` (N,3), ``z``, ``roll``, ``pitch``, ``yaw`` (N,), ``v_EB_B``
        (N,3)); ``cfg`` the sensor's ``<name>_sim.ini`` config when a figure has it (else
        None); None when the state lacks a field (the figures then leave the line out)."""
        raise NotImplementedError


def interp_at(tv: np.ndarray, values: np.ndarray, t: float):
    """``(values at t (k,), inside)``: linear interpolation of (N, k) values, the nearest value
    outside the time span (``inside`` False then)."""
    vals = np.asarray(values, dtype=float).reshape(tv.size, -1)
    out = np.array([np.interp(t, tv, vals[:, j]) for j in range(vals.shape[1])])
    return out, bool(tv[0] <= t <= tv[-1])


def misalignment_R_SB(e) -> np.ndarray:
    """``R_SB = exp([e]x)^T``: B to the sensor axes of a triad misaligned by the rotation vector
    ``e`` (3,) [rad] (the sensor measures components along its own axes)."""
    from navlab.core.rotation import rotvec2R
    return np.ascontiguousarray(np.asarray(rotvec2R(np.asarray(e, float)), float).T)


def scale_and_misalign(x, sf, R_SB) -> np.ndarray:
    """``diag(1 + sf) R_SB x`` for x (K, 3): a triad's scale-factor errors sf (3,) [-] after the
    projection onto its misaligned axes R_SB (column form: numpy's small-matrix matmul is slow)."""
    y = x[:, 0:1] * R_SB[:, 0] + x[:, 1:2] * R_SB[:, 1] + x[:, 2:3] * R_SB[:, 2]
    y *= 1.0 + sf
    return y
