"""Typed configuration: one dataclass per ini file, attribute names = ini keys (guide Appendix E).

``load_config(cls, workdir)`` reads and checks one file; ``load_simulator_configs(workdir)`` all of
the Simulator's; ``ini_items`` / ``write_config`` write a configuration back (e.g. next to the
results of a run); ``reference_markdown()`` generates ``docs/ini-reference.md``.
"""

from navlab.core.config.base import (CHECKS, IniConfig, KeySpec, check_value, config_from_ini,
                                format_default, ini_items, key_specs, load_config,
                                template_items, write_config)
from navlab.core.config.estimator import CovMatrixConfig, EstimatorConfig
from navlab.core.config.preproc import PreprocConfig
from navlab.core.config.simulator import (SIM_SENSOR_CLASSES, CmpsSimConfig, DepthmSimConfig,
                                     DVLSimConfig, IMUSimConfig, PosmSimConfig, SimConfigs,
                                     SimulatorConfig, load_simulator_configs)

from navlab.core.config.catalog import CONFIG_CLASSES
from navlab.core.config.reference import reference_markdown

__all__ = ["CHECKS", "IniConfig", "KeySpec", "check_value", "config_from_ini", "format_default",
           "ini_items", "key_specs", "load_config", "template_items", "write_config",
           "CovMatrixConfig", "EstimatorConfig", "PreprocConfig", "SIM_SENSOR_CLASSES",
           "CmpsSimConfig", "DepthmSimConfig", "DVLSimConfig", "IMUSimConfig", "PosmSimConfig",
           "SimConfigs", "SimulatorConfig", "load_simulator_configs", "CONFIG_CLASSES",
           "reference_markdown"]
