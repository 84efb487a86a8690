"""``navlab-new``: a new working directory with template ini files (guide 3.3.2, 3.4, C.1).

The ini files are generated from the configuration dataclasses (every key, including the navlab
extensions, with its unit and meaning as a comment and the guide's example values), so templates and
code cannot drift apart.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from navlab.core.config.base import header_lines, key_specs, template_items
from navlab.core.errors import ConfigError
from navlab.core.ini import IniItem, write_ini
from navlab.core.workdir import DATA_DIR, find_file_ci
from navlab.sensors import configs
from navlab.templates.vehicles import DEFAULT_VEHICLE, VEHICLES, VehicleProfile, vehicle

__all__ = ["new_workdir", "TEMPLATE_KINDS", "template_classes", "TRAJRATE_TEMPLATE",
           "profile_items", "VEHICLES", "DEFAULT_VEHICLE"]

#: the kinds of working directory ``navlab-new`` makes
TEMPLATE_KINDS = ("sim", "real")


def template_classes(kind: str) -> tuple:
    """The ini dataclasses whose files a new working directory of ``kind`` gets: ``sim``:
    simulator.ini, every sensor's ``<sensor>_sim.ini``, estimator.ini, cov_matrix.ini; ``real``:
    preproc.ini, estimator.ini, cov_matrix.ini."""
    if kind == "sim":
        return (configs.simulator_config(), *configs.sim_sensor_configs().values(),
                configs.estimator_config(), configs.cov_matrix_config())
    return (configs.preproc_config(), configs.estimator_config(), configs.cov_matrix_config())
#: the trajectory-rate template copied to ``trajrate.py`` in a simulation working directory
TRAJRATE_TEMPLATE = Path(__file__).with_name("trajrate.py")


def profile_items(cls, profile: VehicleProfile) -> list:
    """The template items of ``cls`` with ``profile``'s values for that file, each changed key's
    comment followed by the profile's reason.

    Parameters
    ----------
    cls : type
        An ini dataclass (its ``FILENAME`` selects the profile's part).
    profile : VehicleProfile
        The vehicle profile (navlab.templates.vehicles).

    Returns
    -------
    list of IniItem and IniSection
        As :func:`navlab.core.config.base.template_items`.

    Raises
    ------
    ConfigError
        A key of the profile that ``cls`` does not have.
    """
    settings = profile.files.get(cls.FILENAME, {})
    unknown = sorted(set(settings) - set(key_specs(cls)))
    if unknown:
        raise ConfigError(f"vehicle profile {profile.name!r} sets keys that {cls.FILENAME} does "
                          f"not have: {', '.join(unknown)}")
    out = []
    for item in template_items(cls):
        if isinstance(item, IniItem) and item.key in settings:
            s = settings[item.key]
            item = IniItem(item.key, s.value, item.unit,
                           f"{item.comment} [{profile.name}: {s.why}]")
        out.append(item)
    return out


def new_workdir(kind: str, directory: str | os.PathLike, vehicle_name: str | None = None
                ) -> list[Path]:
    """Create (or fill an empty-of-these-files) working directory of ``kind`` at ``directory``.

    ``kind='sim'``: simulator.ini, every sensor's ``<sensor>_sim.ini``, estimator.ini, cov_matrix.ini,
    trajrate.py and data/.  ``kind='real'``: preproc.ini, estimator.ini, cov_matrix.ini and data/,
    with the values of the vehicle profile ``vehicle_name`` (:data:`VEHICLES`: car, walker, auv,
    ship; default :data:`DEFAULT_VEHICLE`, the guide's HUGIN example).
    Existing files are never overwritten: if any of them exists (in any spelling of its name) a
    ConfigError names them and nothing is written.  Returns the files and folders created.
    """
    if kind not in TEMPLATE_KINDS:
        raise ConfigError(f"unknown working directory kind {kind!r}; choose one of "
                          f"{', '.join(TEMPLATE_KINDS)}")
    if kind == "sim" and vehicle_name is not None:
        raise ConfigError("a vehicle profile is for a real-data working directory (navlab-new "
                          "real DIR --vehicle NAME); a simulation's vehicle is its trajectory",
                          key="--vehicle")
    profile = vehicle(vehicle_name or DEFAULT_VEHICLE)
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ConfigError("exists and is not a folder", file=directory)
    names = [cls.FILENAME for cls in template_classes(kind)]
    if kind == "sim":
        names.append("trajrate.py")
    existing = [p for p in (find_file_ci(directory, n) for n in names) if p is not None]
    if kind == "sim":
        old_m = find_file_ci(directory, "Trajrate.m")
        existing += [old_m] if old_m is not None else []
    data = directory / DATA_DIR
    if data.exists() and not data.is_dir():
        existing.append(data)
    if existing:
        raise ConfigError("refusing to overwrite existing files: "
                          + ", ".join(str(p) for p in existing), file=directory)
    files = [(cls, profile_items(cls, profile)) for cls in template_classes(kind)]
    directory.mkdir(parents=True, exist_ok=True)
    created: list[Path] = []
    for cls, items in files:
        header = header_lines(cls)
        if kind == "real":
            header = [*header, "", f"Vehicle profile {profile.name} (navlab-new real --vehicle): "
                      f"{profile.summary}"]
        created.append(write_ini(directory / cls.FILENAME, items, header=header))
    if kind == "sim":
        target = directory / "trajrate.py"
        shutil.copyfile(TRAJRATE_TEMPLATE, target)
        created.append(target)
    if not data.exists():
        data.mkdir()
        created.append(data)
    return created
