"""Typed configuration: one dataclass per ini file, attribute names = ini keys (guide Appendix E).

``load_config(cls, workdir)`` reads and checks one file; ``ini_items`` / ``write_config`` write a
configuration back; :func:`class_markdown` documents one.  ``preproc.ini`` is a fixed class here;
``simulator.ini``, ``estimator.ini``, ``cov_matrix.ini`` and the sensors' ``<sensor>_sim.ini`` are
assembled from the sensor registry (:mod:`navlab.sensors.configs`) out of the general parts defined
here (:mod:`navlab.core.config.simulator`, :mod:`navlab.core.config.estimator`).
"""

from navlab.core.config.base import (CHECKS, IniConfig, KeyFields, KeySpec, Section,
                                     assemble_config, check_value, config_from_ini, format_default,
                                     ini_items, key_fields, key_specs, load_config, template_items,
                                     write_config)
from navlab.core.config.preproc import PreprocConfig
from navlab.core.config.reference import class_markdown, reference_markdown

__all__ = ["CHECKS", "IniConfig", "KeyFields", "KeySpec", "Section", "assemble_config",
           "check_value", "config_from_ini", "format_default", "ini_items", "key_fields",
           "key_specs", "load_config", "template_items", "write_config", "PreprocConfig",
           "class_markdown", "reference_markdown"]
