"""The ini files whose keys come from the sensor registry, assembled (guide Appendix E).

* ``simulator.ini``: :data:`~navlab.core.config.simulator.SIM_HEAD`, one ``<sensor>_available``
  per sensor with files (IMU and the aiding sensors), :data:`~navlab.core.config.simulator.SIM_TAIL`;
* ``estimator.ini``: :data:`~navlab.core.config.estimator.EST_HEAD`, the IMU's model keys, every
  aiding sensor's, every pseudo-measurement's (ZUPT, ...), every state block's of its own
  (``estimate_current``, ...), then one rate key per aiding sensor
  (:mod:`navlab.sensors.decimation`) and one innovation-gate key per measurement
  (:mod:`navlab.sensors.gating`); simulator.ini also holds the simulated truth's keys of the
  state blocks not simulated with a sensor (the ocean current);
* ``cov_matrix.ini``: :data:`~navlab.core.config.estimator.COV_HEAD`, one
  ``<sensor>_was_used_for_init`` per aiding sensor;
* each sensor's own ``<sensor>_sim.ini`` is its definition's ``sim_config`` class.

The assembled classes are made once per registry state (:func:`navlab.sensors.registry.version`),
so a sensor registered at run time (the test suite's toy sensor) brings its keys with it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from navlab.core.config.base import IniConfig, assemble_config, key_fields, load_config
from navlab.core.config.estimator import (COV_HEAD, EST_HEAD, est_cross_check,
                                          was_used_for_init_key)
from navlab.core.config.preproc import dvl_preproc_keys, preproc_config_for
from navlab.core.config.reference import class_markdown
from navlab.core.config.reference import reference_markdown as _reference_markdown
from navlab.core.config.simulator import SIM_HEAD, SIM_TAIL, available_key, sim_cross_check
from navlab.core.errors import ConfigError
from navlab.sensors import registry
from navlab.sensors.decimation import rate_keys
from navlab.sensors.gating import gate_keys

__all__ = ["simulator_config", "estimator_config", "cov_matrix_config", "sim_sensor_configs",
           "config_classes", "SimConfigs", "load_simulator_configs", "load_estimator_config",
           "load_cov_matrix_config", "preproc_config", "load_preproc_config",
           "reference_markdown"]

_CACHE: dict = {}


def _cached(name, build):
    key = (name, registry.version())
    if key not in _CACHE:
        _CACHE[key] = build()
    return _CACHE[key]


def simulator_config() -> type[IniConfig]:
    """The ``simulator.ini`` class (``SimulatorConfig``) for the registered sensors."""
    def build():
        parts = [SIM_HEAD, available_key("IMU", registry.imu().available_meaning)]
        parts += [available_key(s.name, s.available_meaning, s.optional_keys)
                  for s in registry.aiding_sensors()]
        parts += [b.sim_keys for b in registry.state_blocks() if not b.sim_file and b.sim_keys]
        parts.append(SIM_TAIL)
        return assemble_config(
            "SimulatorConfig", "simulator.ini",
            "General simulator parameters, read by navlab-sim (guide 3.5, E.1.1).",
            "``simulator.ini``: simulated interval and step, sensors to simulate, seed, initial "
            "state.", parts, sim_cross_check)
    return _cached("sim", build)


def estimator_config() -> type[IniConfig]:
    """The ``estimator.ini`` class (``EstimatorConfig``) for the registered sensors."""
    def build():
        parts = [EST_HEAD, registry.imu().est_keys]
        parts += [m.est_keys for m in registry.measurements()]
        parts += [b.est_keys for b in registry.state_blocks()]
        parts.append(rate_keys(registry.aiding_sensors()))
        parts.append(gate_keys(registry.measurements()))
        return assemble_config(
            "EstimatorConfig", "estimator.ini",
            "Estimator parameters, read by navlab-est, navlab-cov and navlab-init (guide 3.6, "
            "E.2.1).",
            "``estimator.ini``: general Estimator parameters, initial state and KF sensor models.",
            parts, est_cross_check)
    return _cached("est", build)


def cov_matrix_config() -> type[IniConfig]:
    """The ``cov_matrix.ini`` class (``CovMatrixConfig``) for the registered sensors."""
    def build():
        parts = [COV_HEAD] + [was_used_for_init_key(s.name, s.init_meaning, s.optional_keys)
                              for s in registry.aiding_sensors()]
        return assemble_config(
            "CovMatrixConfig", "cov_matrix.ini",
            "Values for the initial Kalman filter covariance matrix, read by navlab-cov "
            "(guide 3.6, E.2.2).\nMake sure estimator.ini has the correct values first.",
            "``cov_matrix.ini``: uncertainty of the initial estimate of estimator.ini (for "
            "navlab-cov).", parts)
    return _cached("cov", build)


def preproc_config() -> type[IniConfig]:
    """The ``preproc.ini`` class for the registered sensors: ``PreprocConfig`` with the keys of
    every further DVL (:func:`navlab.sensors.instances.further_dvls`;
    :func:`navlab.core.config.preproc.preproc_config_for`)."""
    from navlab.sensors.instances import further_dvls
    return _cached("preproc", lambda: preproc_config_for(further_dvls()))


def sim_sensor_configs() -> dict[str, type[IniConfig]]:
    """sensor name -> its ``<sensor>_sim.ini`` class (IMU first, then registry order)."""
    out = {"IMU": registry.imu().sim_config}
    out.update({s.name: s.sim_config for s in registry.aiding_sensors()})
    return out


def config_classes() -> tuple[type[IniConfig], ...]:
    """Every ini class, in the order of the guide's Appendix E (templates, docs)."""
    return (simulator_config(), *sim_sensor_configs().values(), estimator_config(),
            cov_matrix_config(), preproc_config())


def _further_dvl_preproc_class():
    """The preproc.ini keys of one further DVL, :data:`navlab.sensors.instances.EXAMPLE_NAME`
    (docs/ini-reference.md)."""
    from navlab.sensors.instances import EXAMPLE_NAME as n
    return assemble_config(
        f"PreprocConfig_{n}", "preproc.ini",
        f"The preproc.ini keys of a further DVL, shown for {n} (sensors.ini `further_DVLs = "
        f"{n}`; every further DVL has them with its own name in place of {n}): its lever arm "
        "(required once it is declared), misalignment, scale factor and CSV column map "
        "(navlab-preproc --import csv; docs/marine.md).",
        f"The keys a further DVL {n} adds to ``preproc.ini``.",
        [key_fields(**dvl_preproc_keys(n))])


def reference_markdown() -> str:
    """The text of ``docs/ini-reference.md`` for the registered sensors, then the preproc.ini
    keys of a further DVL (:func:`navlab.core.config.preproc.dvl_preproc_keys`)."""
    return (_reference_markdown(config_classes()) + "\n"
            + class_markdown(_further_dvl_preproc_class()))


@dataclass
class SimConfigs:
    """All Simulator configurations: ``simulator`` and, per sensor with files, its
    ``<sensor>_sim.ini`` (None when ``<sensor>_available = 0``); ``cfgs.DVL`` reads
    ``cfgs.sensors["DVL"]``."""

    simulator: IniConfig
    sensors: dict = field(default_factory=dict)

    def __getattr__(self, name):
        sensors = self.__dict__.get("sensors", {})
        if name in sensors:
            return sensors[name]
        raise AttributeError(name)


def load_simulator_configs(workdir: str | os.PathLike) -> SimConfigs:
    """Load simulator.ini and the ini file of every available sensor from ``workdir``.

    Cross-checks: ``sim_stoptime > sim_starttime`` and every ``h_<sensor> >= h`` (a sensor step
    shorter than the simulator step is a ConfigError naming both keys and files).
    """
    sim = load_config(simulator_config(), workdir)
    sensors = {}
    for name, cls in sim_sensor_configs().items():
        if getattr(sim, f"{name}_available") != 1:
            sensors[name] = None
            continue
        cfg = load_config(cls, workdir)
        hkey = f"h_{name}"
        h_s = getattr(cfg, hkey)
        if h_s < sim.h:
            file, line = sim.where("h")
            where_h = f"{file}:{line}" if line else str(file)
            raise ConfigError(f"{hkey} = {h_s:g} s is shorter than the simulator step h = "
                              f"{sim.h:g} s ({where_h}); sensors are simulated at simulator "
                              f"steps, so {hkey} must be >= h", file=cfg.where(hkey)[0],
                              line=cfg.where(hkey)[1], key=hkey)
        sensors[name] = cfg
    return SimConfigs(simulator=sim, sensors=sensors)


def load_estimator_config(workdir, required: bool = True):
    """estimator.ini of ``workdir`` (:func:`navlab.core.config.load_config`)."""
    return load_config(estimator_config(), workdir, required=required)


def load_preproc_config(workdir, required: bool = True):
    """preproc.ini of ``workdir`` with the keys of the registered further DVLs
    (:func:`preproc_config`; None when absent and not ``required``)."""
    return load_config(preproc_config(), workdir, required=required)


def load_cov_matrix_config(workdir, required: bool = True):
    """cov_matrix.ini of ``workdir`` (None when absent and not ``required``)."""
    return load_config(cov_matrix_config(), workdir, required=required)


def __getattr__(name: str):
    """``configs.EstimatorConfig`` (and ``SimulatorConfig``, ``CovMatrixConfig``,
    ``CONFIG_CLASSES``, ``SIM_SENSOR_CLASSES``, ``IMUSimConfig``, ``PosmSimConfig``, ...): the
    classes for the registry as it is now (PEP 562 module attribute)."""
    assembled = {"SimulatorConfig": simulator_config, "EstimatorConfig": estimator_config,
                 "CovMatrixConfig": cov_matrix_config, "CONFIG_CLASSES": config_classes,
                 "SIM_SENSOR_CLASSES": sim_sensor_configs}
    if name in assembled:
        return assembled[name]()
    for cls in sim_sensor_configs().values():
        if cls.__name__ == name:
            return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
