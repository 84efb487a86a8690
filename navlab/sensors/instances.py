"""Further sensors a working directory declares: ``sensors.ini`` (navlab extension).

A vehicle with a second DVL declares it in its working directory, in the guide's ini style::

    further_DVLs = DVL2      % further bottom-tracking DVLs (comma-separated names)

Every navlab command that works on a directory (``-C DIR``, and ``navlab-new`` on its target)
registers them for its run (:func:`workdir_sensors`): each name ``n`` becomes a bottom-tracking
DVL (:func:`navlab.sensors.dvl_bt.bottom_track_sensor`: its files ``n_tv.txt``,
``sav_v_EB_B_n_m.txt``, ``n_sim.ini``, keys ``std_w_n_x`` ..., bias ``Dv_n_bias``), with its
own calibration blocks (``n_sf``, ``n_misalign``, ``n_lever``, off until ``estimate_n_sf`` ...)
and its water track ``nwt`` (:func:`navlab.sensors.dvl_wt.water_track_sensor`, reading the one
ocean current).  ``navlab-new sim DIR`` with a ``sensors.ini`` already in DIR writes their ini
files and keys too (``navlab-new real DIR``: their preproc.ini keys).  navlab-preproc imports
each from its own CSV log with its own preproc.ini keys (lever arm, misalignment, scale factor,
column map: :func:`navlab.core.config.preproc.dvl_preproc_keys`) and navlab-calib calibrates it
through its own blocks; both loop over :func:`bottom_track_dvls`.

Figure numbers are assigned by the name's place in the list, so that adding a name at the end
changes no existing figure or menu path: the k-th name (k = 1, 2, ...) has figures
``FIRST_FIGURE + FIGURES_PER_DVL (k - 1)`` + 0..4 (bias estimate, its error, quality control,
true measurement error, innovations), + 5..9 (the same of its water track) and + 10..15 (scale
factor, misalignment and lever arm, each estimate and error).
"""

from __future__ import annotations

import re
from contextlib import ExitStack, contextmanager
from pathlib import Path

from navlab.core.errors import ConfigError
from navlab.core.ini import read_ini
from navlab.core.workdir import find_file_ci
from navlab.sensors import registry

__all__ = ["INSTANCES_FILE", "FIRST_FIGURE", "FIGURES_PER_DVL", "MAX_FURTHER_DVLS",
           "EXAMPLE_NAME", "declared_dvls", "instance_definitions", "workdir_sensors",
           "bottom_track_dvls", "further_dvls"]

#: the file a working directory declares its further sensors in
INSTANCES_FILE = "sensors.ini"
#: the first figure number of the further DVLs, and the numbers each takes
FIRST_FIGURE = 300
FIGURES_PER_DVL = 20
#: at most this many further DVLs (their figure numbers stay below 500)
MAX_FURTHER_DVLS = 10
#: the further DVL the docs show the keys of (docs/ini-reference.md)
EXAMPLE_NAME = "DVL2"
_KEYS = {"further_DVLs": "further bottom-tracking DVLs (comma-separated names)"}
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,30}")


def declared_dvls(workdir) -> tuple[str, ...]:
    """The names of ``workdir``'s ``sensors.ini`` ``further_DVLs`` (none without the file).

    Raises ConfigError naming the file, line and key for an unknown key, a name that is not an
    identifier, is given twice, is a built-in sensor's or ends in ``wt`` (the water tracks'
    names), or more than :data:`MAX_FURTHER_DVLS` names."""
    path = find_file_ci(Path(workdir), INSTANCES_FILE)
    if path is None:
        return ()
    ini = read_ini(path)
    for key, entry in ini.entries.items():
        if key not in _KEYS:
            raise ConfigError(f"unknown key (known: {', '.join(_KEYS)})", file=path,
                              line=entry.line, key=key)
    entry = ini.entries.get("further_DVLs")
    if entry is None:
        return ()
    text = entry.raw.strip().strip("'\"")
    names = tuple(n.strip() for n in text.replace(";", ",").split(",") if n.strip())
    taken = {n.lower() for n in registry.sensor_names()}
    seen: set = set()
    for n in names:
        why = None
        if not _NAME.fullmatch(n):
            why = "is not a name (a letter, then letters, digits or _; at most 31)"
        elif n.lower() in seen:
            why = "is given twice"
        elif n.lower() in taken and n not in _made_here:
            why = "is a built-in sensor's name"
        elif n.lower().endswith("wt"):
            why = "ends in 'wt', the water tracks' names"
        if why:
            raise ConfigError(f"{n!r} {why}", file=path, line=entry.line, key="further_DVLs")
        seen.add(n.lower())
    if len(names) > MAX_FURTHER_DVLS:
        raise ConfigError(f"{len(names)} names: at most {MAX_FURTHER_DVLS}", file=path,
                          line=entry.line, key="further_DVLs")
    return names


#: the names this module registered and has not unregistered yet (a nested command)
_made_here: set = set()


def instance_definitions(names) -> list:
    """The definitions of the further DVLs ``names`` (module docstring), in registration
    order: each bottom-tracking DVL, then its water track."""
    from navlab.sensors.dvl_bt import bottom_track_sensor
    from navlab.sensors.dvl_wt import water_track_sensor
    out = []
    for k, n in enumerate(names):
        f0 = FIRST_FIGURE + FIGURES_PER_DVL * k
        out.append(bottom_track_sensor(n, tuple(range(f0, f0 + 5)),
                                       calib_figures=tuple(range(f0 + 10, f0 + 16))))
        out.append(water_track_sensor(f"{n}wt", tuple(range(f0 + 5, f0 + 10)), bottom=n))
    return out


@contextmanager
def workdir_sensors(workdir):
    """``with workdir_sensors(wd):`` the further sensors ``wd`` declares are registered inside
    the block only (its names; none without ``sensors.ini``).  A name registered already (a
    nested command, or by the caller's own code) is left as it is."""
    names = declared_dvls(workdir)
    with ExitStack() as stack:
        for d in instance_definitions(names):         # numbered by the name's place
            try:
                registry.get(d.name)
                continue
            except KeyError:
                pass
            stack.enter_context(registry.registered(d))
            _made_here.add(d.name)
            stack.callback(_made_here.discard, d.name)
        yield names


def bottom_track_dvls() -> tuple[tuple[str, str | None], ...]:
    """``(name, water track)`` of every registered bottom-tracking DVL in registration order
    (the guide's DVL first, then the further ones): its name and the name of the water-track
    definition that belongs to it (``DVLwt``, ``DVL2wt``; None when none is registered).  What
    navlab-preproc and navlab-calib loop over."""
    from navlab.sensors.dvl import Dvl
    from navlab.sensors.dvl_wt import DvlWaterTrack
    sensors = registry.aiding_sensors()
    wt = {s.bottom: s.name for s in sensors if isinstance(s, DvlWaterTrack)}
    return tuple((s.name, wt.get(s.name)) for s in sensors if isinstance(s, Dvl))


def further_dvls() -> tuple[str, ...]:
    """The names of the registered further bottom-tracking DVLs
    (:func:`navlab.sensors.dvl_bt.bottom_track_sensor`, e.g. those of ``sensors.ini``)."""
    from navlab.sensors.dvl_bt import DvlBottomTrack
    return tuple(s.name for s in registry.aiding_sensors() if isinstance(s, DvlBottomTrack))
