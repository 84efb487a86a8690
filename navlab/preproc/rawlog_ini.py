"""The preproc.ini a folder of raw logs was made with (``rawlogs_preproc.ini``).

``navlab-sim --raw-logs DIR`` writes the raw logs by applying a preproc.ini in reverse (lever arms,
sensor misalignments, known constant IMU errors, the position quality models) and writes that
preproc.ini, or the neutral values when the working directory had none, to
``DIR/rawlogs_preproc.ini``.  Those keys describe the logs, not the processing, so navlab-preproc
takes them from that file when the folder of the sequential files holds one, and says where the
working directory's preproc.ini differs.  Delete the file to use preproc.ini's values instead.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from navlab.core.config import PreprocConfig
from navlab.core.config.base import config_from_ini, key_specs
from navlab.core.errors import warn
from navlab.core.ini import read_ini
from navlab.core.workdir import find_file_ci

__all__ = ["RAWLOG_PREPROC", "SENSOR_MODEL_SECTIONS", "sensor_model_keys", "apply_rawlog_preproc"]

#: File name (navlab.simulator.rawlogs.RAWLOG_PREPROC writes it; a test checks they agree).
RAWLOG_PREPROC = "rawlogs_preproc.ini"
#: preproc.ini sections (title starts) whose keys describe how the raw logs were made.
SENSOR_MODEL_SECTIONS = ("Lever arms", "Misalignment", "Known constant", "posm quality")
MAX_LISTED = 6


def sensor_model_keys() -> list[str]:
    """The preproc.ini keys of :data:`SENSOR_MODEL_SECTIONS` that the raw logs depend on, in file
    order (the bias time constants ``T_*`` only shape the estimator's model: not included)."""
    return [k for k, s in key_specs(PreprocConfig).items()
            if s.section.startswith(SENSOR_MODEL_SECTIONS) and not k.startswith("T_")]


def apply_rawlog_preproc(cfg: PreprocConfig, folder, log=None) -> PreprocConfig:
    """``cfg`` with the sensor-model keys of ``folder/rawlogs_preproc.ini`` when that file exists
    (module docstring), else ``cfg`` itself.  ``log`` (a RunLog) is told which file is used; the
    keys where ``cfg`` differed are named in a warning."""
    path = find_file_ci(folder, RAWLOG_PREPROC) if Path(folder).is_dir() else None
    if path is None:
        return cfg
    from navlab.sensors.configs import preproc_config
    made = config_from_ini(preproc_config(), read_ini(path))
    keys = sensor_model_keys()
    differ = [k for k in keys if getattr(made, k) != getattr(cfg, k)]
    if log is not None:
        log.info(f"{path}: lever arms, misalignments, constant IMU errors and position quality "
                 "models of the raw logs (written by navlab-sim --raw-logs) are used")
    if differ:
        listed = ", ".join(differ[:MAX_LISTED]) + (" ..." if len(differ) > MAX_LISTED else "")
        warn(f"{cfg.source or PreprocConfig.FILENAME} differs from {path.name} in {len(differ)} "
             f"sensor key(s) ({listed}): the values of {path.name} are used because they describe "
             f"how these logs were made (delete {path.name} to use preproc.ini's)", file=path)
    return dataclasses.replace(cfg, **{k: getattr(made, k) for k in keys},
                               _source=cfg.source, _lines=cfg.lines)
