"""Typed configuration: the machinery shared by all ini-file dataclasses.

Every ini file is one dataclass whose attribute names are the ini keys exactly.  Each field carries
a :class:`KeySpec` in its metadata (unit, meaning, check, default or required, example value used by
the templates, whether it is a navlab extension).  :func:`load_config` reads a working directory's
file (found case-insensitively), reports all missing required keys in one ConfigError, checks every
value (ConfigError with file:line and key) and warns about unknown keys with a did-you-mean
suggestion.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
from dataclasses import InitVar, dataclass
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np

from navlab.core.errors import ConfigError, warn
from navlab.core.ini import (IniEntry, IniFile, IniItem, IniSection, format_value, read_ini,
                        write_ini)
from navlab.core.workdir import find_file_ci

__all__ = ["KeySpec", "Section", "IniConfig", "CHECKS", "key_specs", "check_value",
           "load_config", "config_from_ini", "ini_items", "write_config", "template_items",
           "format_default", "header_lines", "KeyFields", "key_fields", "same_keys", "assemble_config"]

_REQUIRED = object()

#: check name -> (description used in messages and docs, kind of value)
CHECKS: dict[str, str] = {
    "std": "standard deviation, >= 0",
    "T": "time constant, > 0 (inf: random constant)",
    "step": "time step, > 0",
    "positive": "number > 0",
    "nonneg": "number >= 0",
    "flag01": "flag 0 or 1",
    "flag012": "0, 1 or 2",
    "fraction": "fraction in [0, 1]",
    "number": "any number",
    "latitude": "latitude in [-90, 90]",
    "seed": "integer >= 0",
    "count": "integer >= 1",
    "count0": "integer >= 0",
    "string": "text",
    "path": "folder or file path",
}
_INT_CHECKS = {"flag01", "flag012", "seed", "count", "count0"}
_TEXT_CHECKS = {"string", "path"}


@dataclass(frozen=True)
class KeySpec:
    """What one ini key means: unit ('-' = no unit), meaning, check (a key of :data:`CHECKS`),
    default (None when required), example (the guide's value, used for templates), section title,
    and whether it is a navlab extension (not in the 2003 NavLab)."""

    unit: str
    meaning: str
    check: str
    required: bool
    default: Any
    example: Any
    section: str
    extension: bool

    @property
    def template_value(self) -> Any:
        """The value a new working directory gets: the guide's example, else the default.

        Returns
        -------
        float or int or str or None
            ``example`` when given, else ``default`` (in the key's ini unit).
        """
        return self.default if self.example is None else self.example


class Section:
    """Field factory for one ``%`` section of an ini file.

    ``S = Section("General parameters")`` then ``h: float = S.key("s", "time step", "step", ex=0.1)``
    declares a required key; ``default=`` makes it optional; ``ext=True`` marks a navlab extension.
    """

    def __init__(self, title: str):
        self.title = title

    def key(self, unit: str, meaning: str, check: str = "number", *, ex: Any = None,
            default: Any = _REQUIRED, ext: bool = False) -> Any:
        """A dataclass field for one key of this section, its :class:`KeySpec` in the metadata.

        Parameters
        ----------
        unit : str
            The key's unit as written in the ini file (``'s'``, ``'deg/h'``; ``'-'``: none).
        meaning : str
            What the key means (templates, docs/ini-reference.md, messages).
        check : str
            A key of :data:`CHECKS`: what values are allowed.
        ex : object, optional
            The guide's example value (templates); required for a required key.
        default : object, optional
            The value when the file does not give the key; without it the key is required.
        ext : bool
            A navlab extension (not in the 2003 NavLab).

        Returns
        -------
        dataclasses.Field
            The field (with ``default`` when optional), ``metadata["navlab"]`` its KeySpec.

        Raises
        ------
        ValueError
            An unknown check, or a required key without an example (programming errors).
        """
        if check not in CHECKS:
            raise ValueError(f"unknown check {check!r}")
        required = default is _REQUIRED
        if required and ex is None:
            raise ValueError(f"required key '{meaning}' needs an example value")
        spec = KeySpec(unit=unit, meaning=meaning, check=check, required=required,
                       default=None if required else default, example=ex, section=self.title,
                       extension=ext)
        meta = {"navlab": spec}
        if required:
            return dataclasses.field(metadata=meta)
        return dataclasses.field(default=default, metadata=meta)


def key_specs(cls_or_cfg: Any) -> dict[str, KeySpec]:
    """``{key: KeySpec}`` of an ini dataclass (or instance), in file order.

    Parameters
    ----------
    cls_or_cfg : type or IniConfig
        An ini dataclass or an instance of one.

    Returns
    -------
    dict of str to KeySpec
        Every field that carries a KeySpec, in declaration (= file) order.
    """
    return {f.name: f.metadata["navlab"] for f in dataclasses.fields(cls_or_cfg)
            if "navlab" in f.metadata}


def _fail(msg: str, key: str, file: Any, line: int | None) -> None:
    raise ConfigError(msg, file=file, line=line, key=key)


def check_value(spec: KeySpec, key: str, value: Any, file: Any = None, line: int | None = None,
                raw: str | None = None) -> Any:
    """The checked value of ``key`` (float, int for flags/counts, str for text and paths).

    Parameters
    ----------
    spec : KeySpec
        The key's definition (its ``check``, ``unit`` for messages).
    key : str
        The key's name (messages).
    value : object
        The value as parsed (:mod:`navlab.core.ini`) or given: float, int, 1-element ndarray
        or str.
    file : str or os.PathLike, optional
        The file it came from (messages).
    line : int, optional
        Its line there (messages).
    raw : str, optional
        The text as written, used when a text key was parsed as a number.

    Returns
    -------
    float or int or str
        The value in the key's ini unit: int for flags, counts and seeds, str for text and
        paths, float otherwise (``inf`` only for a time constant).

    Raises
    ------
    navlab.core.errors.ConfigError
        A wrong type (text for a number, a vector) or an impossible value (NaN, out of the
        check's range), naming file:line and key.

    Examples
    --------
    >>> h = KeySpec(unit="s", meaning="time step", check="step", required=True, default=None,
    ...             example=0.1, section="General parameters", extension=False)
    >>> check_value(h, "h", 0.1)
    0.1
    >>> check_value(h, "h", -1.0, "simulator.ini", 12)
    Traceback (most recent call last):
    ...
    navlab.core.errors.ConfigError: simulator.ini:12: h: must be a time step, > 0, got -1 s
    """
    check = spec.check
    if check in _TEXT_CHECKS:
        if isinstance(value, str):
            return value
        if raw is not None:
            return raw
        if isinstance(value, (int, float, np.number)) and not isinstance(value, bool):
            return str(value)
        _fail(f"expected {CHECKS[check]}, got {value!r}", key, file, line)
    if isinstance(value, np.ndarray):
        if value.size != 1:
            _fail(f"expected a single number ({CHECKS[check]}), got a vector of {value.size}",
                  key, file, line)
        value = float(value.reshape(-1)[0])
    if isinstance(value, str) or not isinstance(value, (int, float, np.number)):
        _fail(f"expected a number ({CHECKS[check]}), got {value!r}", key, file, line)
    x = float(value)
    unit = "" if spec.unit in ("", "-") else " " + spec.unit
    if math.isnan(x):
        _fail("value is NaN", key, file, line)
    if math.isinf(x) and check != "T":
        _fail(f"value must be finite ({CHECKS[check]}), got {x}", key, file, line)
    bad = {
        "std": x < 0, "T": x <= 0, "step": x <= 0, "positive": x <= 0, "nonneg": x < 0,
        "flag01": x not in (0, 1), "flag012": x not in (0, 1, 2),
        "fraction": not 0 <= x <= 1, "latitude": not -90 <= x <= 90,
        "seed": x < 0 or not x.is_integer(), "count": x < 1 or not x.is_integer(),
        "count0": x < 0 or not x.is_integer(), "number": False,
    }[check]
    if bad:
        _fail(f"must be a {CHECKS[check]}, got {format(x, 'g')}{unit}", key, file, line)
    return int(x) if check in _INT_CHECKS else x


T_Config = TypeVar("T_Config", bound="IniConfig")


@dataclass(kw_only=True)
class IniConfig:
    """Base of the ini dataclasses.

    Construct directly (values are checked and coerced in ``__post_init__``) or with
    :func:`load_config`.  ``source`` is the file a loaded config came from, ``lines`` maps each key
    to its line there (for messages of later checks: :meth:`where`).
    """

    FILENAME: ClassVar[str] = ""
    DESCRIPTION: ClassVar[str] = ""
    _source: InitVar[Any] = None
    _lines: InitVar[Any] = None

    def __post_init__(self, _source: Any = None, _lines: Any = None) -> None:
        self.source = None if _source is None else Path(_source)
        self.lines = dict(_lines or {})
        for k, spec in key_specs(self).items():
            file, line = self.where(k)
            setattr(self, k, check_value(spec, k, getattr(self, k), file, line))
        self.cross_check()

    def cross_check(self) -> None:
        """Checks between keys of this file (raise ConfigError); none by default."""

    def where(self, key: str) -> tuple[Path | str, int | None]:
        """(file, line) of ``key`` for messages: the loaded file, or the default file name.

        Parameters
        ----------
        key : str
            An ini key of this file.

        Returns
        -------
        file : Path or str
            The file the configuration was loaded from, else ``FILENAME``.
        line : int or None
            The key's line in that file; None when it was not given there.
        """
        return (self.source if self.source is not None else self.FILENAME), self.lines.get(key)

    def error(self, key: str, message: str) -> ConfigError:
        """A ConfigError located at ``key`` of this file (for callers' own checks).

        Parameters
        ----------
        key : str
            The ini key the error is about.
        message : str
            What is wrong.

        Returns
        -------
        navlab.core.errors.ConfigError
            The error (to be raised by the caller), located by :meth:`where`.
        """
        file, line = self.where(key)
        return ConfigError(message, file=file, line=line, key=key)

    def vec(self, name: str) -> np.ndarray:
        """The axis triple (or pair) of keys as an array: ``vec('std_w_DVL')`` ->
        ``[std_w_DVL_x, std_w_DVL_y, std_w_DVL_z]``.  ``{}`` marks where the axis letter goes:
        ``vec('std_e_LB_L_{}_deg')``, ``vec('p_Bref_BIMU_B{}')``.  Units are those of the keys.

        Parameters
        ----------
        name : str
            The keys' common name: ``{}`` marks the axis letter, else ``_x``/``_y``/``_z`` is
            appended.

        Returns
        -------
        (3,) or (2,) ndarray
            The x, y (and z, when the file has it) values, float.

        Raises
        ------
        KeyError
            The configuration has no x and y keys of that name (a programming error).
        """
        pattern = name if "{}" in name else name + "_{}"
        names = [pattern.format(a) for a in "xyz"]
        have = [hasattr(self, n) for n in names]
        if not have[0] or not have[1]:
            raise KeyError(f"{type(self).__name__} has no keys {names[0]}, {names[1]}")
        return np.array([float(getattr(self, n)) for n, h in zip(names, have) if h])

    def values(self) -> dict[str, Any]:
        """``{key: value}`` for all ini keys, in file order.

        Returns
        -------
        dict of str to object
            The checked values, in the keys' ini units.
        """
        return {k: getattr(self, k) for k in key_specs(self)}

    @classmethod
    def example(cls: type[T_Config]) -> T_Config:
        """The configuration a new working directory gets (the guide's example values).

        Returns
        -------
        IniConfig
            An instance of ``cls`` with every key at :attr:`KeySpec.template_value`.
        """
        return cls(**{k: s.template_value for k, s in key_specs(cls).items()})


#: ``(name, type, dataclasses.Field)`` triples: the keys of one part of an assembled ini file
KeyFields = tuple


def key_fields(**fields: Any) -> KeyFields:
    """The keyword arguments (``name=Section.key(...)``, in order) as ``(name, type, Field)``
    triples for :func:`assemble_config`; the type follows the key's check.

    Parameters
    ----------
    **fields : dataclasses.Field
        ``key=Section.key(...)`` for every key of the part, in file order.

    Returns
    -------
    KeyFields
        A tuple of ``(key, int | str | float, Field)``: int for flags, counts and seeds, str
        for text and paths, float otherwise.
    """
    out = []
    for name, f in fields.items():
        spec = f.metadata["navlab"]
        typ = int if spec.check in _INT_CHECKS else str if spec.check in _TEXT_CHECKS else float
        out.append((name, typ, f))
    return tuple(out)


def same_keys(source: Any, names, section: str, meanings: dict | None = None) -> KeyFields:
    """The keys ``names`` of ``source`` (an ini dataclass, or KeyFields) for another file: the
    same key, unit, check, example, default and meaning (declared once, in ``source``), under
    the section title ``section`` of the other file; ``meanings`` may say more of a key there
    (``{key: meaning}``).  A sensor's estimator.ini keys are its ``<name>_sim.ini`` keys of the
    same name so (its white-noise and bias models).

    Parameters
    ----------
    source : type or KeyFields
        The ini dataclass (e.g. ``DVLSimConfig``) or the :func:`key_fields` part declaring them.
    names : iterable of str
        The keys, in the order of the other file.
    section : str
        Their section title in the other file.
    meanings : dict, optional
        A longer meaning of some keys in the other file.

    Returns
    -------
    KeyFields
        The keys as a part for :func:`assemble_config`.

    Raises
    ------
    KeyError
        A name ``source`` does not declare (a programming error).

    Examples
    --------
    >>> G = Section("Simulated sensor")
    >>> part = key_fields(std_w=G.key("m", "white noise std", "std", ex=0.1))
    >>> (name, typ, f), = same_keys(part, ["std_w"], "Sensor model in the filter")
    >>> name, f.metadata["navlab"].section, f.metadata["navlab"].example
    ('std_w', 'Sensor model in the filter', 0.1)
    """
    fields = (source.__dataclass_fields__ if isinstance(source, type)
              else {k: f for k, _, f in source})
    meanings = meanings or {}
    out = {}
    for name in names:
        spec = fields[name].metadata["navlab"]
        new = dataclasses.replace(spec, section=section, meaning=meanings.get(name, spec.meaning))
        meta = {"navlab": new}
        out[name] = (dataclasses.field(metadata=meta) if spec.required
                     else dataclasses.field(default=spec.default, metadata=meta))
    return key_fields(**out)


def assemble_config(name: str, filename: str, description: str, doc: str,
                    parts: list[KeyFields], cross_check=None) -> type[IniConfig]:
    """An ini dataclass whose keys are ``parts`` in order (each from :func:`key_fields`).

    Used for the files whose keys come from several definitions (estimator.ini: the general keys,
    the IMU's and every sensor's).  Each part's fields are copied, so the same part can serve
    several assembled classes; a key given by two parts is a programming error.

    Parameters
    ----------
    name : str
        The class name (e.g. ``EstimatorConfig``).
    filename : str
        The ini file's name (``FILENAME``, e.g. ``estimator.ini``).
    description : str
        ``DESCRIPTION``: the header of written files and of its docs section.
    doc : str
        The class docstring (its first line goes into docs/ini-reference.md).
    parts : list of KeyFields
        The keys, part after part, each from :func:`key_fields`.
    cross_check : callable, optional
        ``cross_check(self)``: checks between keys, raising ConfigError (e.g.
        ``navlab.core.config.simulator.sim_cross_check``).

    Returns
    -------
    type
        A keyword-only dataclass derived from :class:`IniConfig`.

    Raises
    ------
    ValueError
        A key given by two parts.

    Examples
    --------
    >>> from navlab.core.ini import parse_ini_text
    >>> G = Section("General parameters")
    >>> Demo = assemble_config("DemoConfig", "demo.ini", "A demo file.", "Demo.", [key_fields(
    ...     h=G.key("s", "time step", "step", ex=0.1),
    ...     n=G.key("-", "repetitions", "count", default=3))])
    >>> config_from_ini(Demo, parse_ini_text("h = 0.05\\n", "demo.ini"))
    DemoConfig(h=0.05, n=3)
    >>> Demo.example()
    DemoConfig(h=0.1, n=3)
    """
    fields, seen = [], set()
    for part in parts:
        for key, typ, f in part:
            if key in seen:
                raise ValueError(f"{filename}: key {key} defined twice")
            seen.add(key)
            kw = {"metadata": f.metadata}
            if f.default is not dataclasses.MISSING:
                kw["default"] = f.default
            fields.append((key, typ, dataclasses.field(**kw)))
    ns = {"FILENAME": filename, "DESCRIPTION": description, "__doc__": doc}
    if cross_check is not None:
        ns["cross_check"] = cross_check
    return dataclasses.make_dataclass(name, fields, bases=(IniConfig,), kw_only=True,
                                      namespace=ns)


def format_default(value: Any) -> str:
    """A default/example value as it appears in an ini file (for docs and messages).

    Parameters
    ----------
    value : float or int or str or (n,) array_like
        The value.

    Returns
    -------
    str
        Its ini text (:func:`navlab.core.ini.format_value`).
    """
    return format_value(value)


def _unit_text(spec: KeySpec) -> str:
    return "no unit" if spec.unit in ("", "-") else spec.unit


def config_from_ini(cls: type[T_Config], ini: IniFile) -> T_Config:
    """The checked ``cls`` instance for a parsed ini file (see :func:`load_config`).

    Unknown keys give a NavlabWarning with a did-you-mean suggestion.

    Parameters
    ----------
    cls : type
        An ini dataclass (derived from :class:`IniConfig`).
    ini : navlab.core.ini.IniFile
        The parsed file.

    Returns
    -------
    IniConfig
        The configuration, every value checked, ``source`` and ``lines`` set from ``ini``.

    Raises
    ------
    navlab.core.errors.ConfigError
        Required keys missing (all listed with their units in one message), a bad value
        (file:line and key), or a failed cross check.
    """
    specs = key_specs(cls)
    for key, entry in ini.entries.items():
        if key not in specs:
            close = difflib.get_close_matches(key, list(specs), n=1, cutoff=0.6)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            warn(f"unknown key in {cls.FILENAME}, ignored{hint}", file=ini.path, line=entry.line,
                 key=key)
    missing = [k for k, s in specs.items() if s.required and k not in ini.entries]
    if missing:
        listing = ", ".join(f"{k} [{_unit_text(specs[k])}]" for k in missing)
        raise ConfigError(f"{len(missing)} required key{'s' if len(missing) > 1 else ''} "
                          f"missing: {listing}", file=ini.path)
    values = {}
    for key, spec in specs.items():
        entry: IniEntry | None = ini.entries.get(key)
        if entry is not None:
            values[key] = check_value(spec, key, entry.value, ini.path, entry.line, entry.raw)
    lines = {k: e.line for k, e in ini.entries.items() if k in specs}
    return cls(**values, _source=ini.path, _lines=lines)


def load_config(cls: type[T_Config], workdir: str | os.PathLike,
                required: bool = True) -> T_Config | None:
    """Load ``cls.FILENAME`` from ``workdir`` (case-insensitive name).

    A missing file is a ConfigError (or None when ``required=False``); two spellings of the name
    are a ConfigError naming both.  Missing required keys: one ConfigError listing all of them with
    units; bad values: ConfigError with file:line and key; unknown and duplicate keys: warnings.

    Parameters
    ----------
    cls : type
        An ini dataclass (derived from :class:`IniConfig`) naming its file in ``FILENAME``.
    workdir : str or os.PathLike
        The working directory.
    required : bool
        A missing file is an error (True) or gives None (False).

    Returns
    -------
    IniConfig or None
        The checked configuration; None for a missing file when not ``required``.

    Raises
    ------
    navlab.core.errors.ConfigError
        As above.
    navlab.core.errors.IniError
        The file is unreadable, not text or has a syntax error.
    """
    path = find_file_ci(workdir, cls.FILENAME)
    if path is None:
        if not required:
            return None
        raise ConfigError(f"{cls.FILENAME} not found in {workdir} (navlab-new writes templates "
                          "of all ini files)", file=Path(workdir) / cls.FILENAME)
    return config_from_ini(cls, read_ini(path))


def _items(cls_or_cfg: Any, values: dict[str, Any]) -> list[IniItem | IniSection]:
    out: list[IniItem | IniSection] = []
    section = None
    for key, spec in key_specs(cls_or_cfg).items():
        if spec.section != section:
            section = spec.section
            out.append(IniSection(section))
        meaning = spec.meaning + (" (navlab extension)" if spec.extension else "")
        unit = spec.unit
        if unit in ("", "-"):
            unit = "" if spec.check in _INT_CHECKS or spec.check in _TEXT_CHECKS else "no unit"
        out.append(IniItem(key, values[key], unit, meaning))
    return out


def ini_items(config: IniConfig) -> list[IniItem | IniSection]:
    """Items (section banners and ``key = value % unit: meaning``) of ``config`` for write_ini.

    Parameters
    ----------
    config : IniConfig
        The configuration to write.

    Returns
    -------
    list of IniItem and IniSection
        A banner at each new section, then one item per key with its current value.
    """
    return _items(config, config.values())


def template_items(cls: type[IniConfig]) -> list[IniItem | IniSection]:
    """Items of a new file of ``cls`` with every key at its example/default value.

    Parameters
    ----------
    cls : type
        An ini dataclass.

    Returns
    -------
    list of IniItem and IniSection
        As :func:`ini_items`, with :attr:`KeySpec.template_value` for every key.
    """
    return _items(cls, {k: s.template_value for k, s in key_specs(cls).items()})


def header_lines(cls: type[IniConfig]) -> list[str]:
    """The header banner of an ini file written by navlab.

    Parameters
    ----------
    cls : type
        An ini dataclass.

    Returns
    -------
    list of str
        Its file name, its description's lines and a syntax note.
    """
    return [cls.FILENAME, "", *cls.DESCRIPTION.splitlines(), "",
            "Syntax: key = value % comment   (see docs/ini-reference.md)"]


def write_config(config: IniConfig, path: str | os.PathLike) -> Path:
    """Write ``config`` as an ini file (atomic), readable again by :func:`load_config`.

    Parameters
    ----------
    config : IniConfig
        The configuration.
    path : str or os.PathLike
        The file to write (replaced as a whole).

    Returns
    -------
    Path
        ``path``.
    """
    return write_ini(path, ini_items(config), header=header_lines(type(config)))
