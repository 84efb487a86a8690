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
           "format_default", "header_lines", "KeyFields", "key_fields", "assemble_config"]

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
        """The value a new working directory gets: the guide's example, else the default."""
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
    """``{key: KeySpec}`` of an ini dataclass (or instance), in file order."""
    return {f.name: f.metadata["navlab"] for f in dataclasses.fields(cls_or_cfg)
            if "navlab" in f.metadata}


def _fail(msg: str, key: str, file: Any, line: int | None) -> None:
    raise ConfigError(msg, file=file, line=line, key=key)


def check_value(spec: KeySpec, key: str, value: Any, file: Any = None, line: int | None = None,
                raw: str | None = None) -> Any:
    """The checked value of ``key`` (float, int for flags/counts, str for text and paths).

    ``raw`` is the text as written, used when a text key was parsed as a number.  Raises
    ConfigError naming file:line and key for a wrong type or an impossible value.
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
        """(file, line) of ``key`` for messages: the loaded file, or the default file name."""
        return (self.source if self.source is not None else self.FILENAME), self.lines.get(key)

    def error(self, key: str, message: str) -> ConfigError:
        """A ConfigError located at ``key`` of this file (for callers' own checks)."""
        file, line = self.where(key)
        return ConfigError(message, file=file, line=line, key=key)

    def vec(self, name: str) -> np.ndarray:
        """The axis triple (or pair) of keys as an array: ``vec('std_w_DVL')`` ->
        ``[std_w_DVL_x, std_w_DVL_y, std_w_DVL_z]``.  ``{}`` marks where the axis letter goes:
        ``vec('std_e_LB_L_{}_deg')``, ``vec('p_Bref_BIMU_B{}')``.  Units are those of the keys."""
        pattern = name if "{}" in name else name + "_{}"
        names = [pattern.format(a) for a in "xyz"]
        have = [hasattr(self, n) for n in names]
        if not have[0] or not have[1]:
            raise KeyError(f"{type(self).__name__} has no keys {names[0]}, {names[1]}")
        return np.array([float(getattr(self, n)) for n, h in zip(names, have) if h])

    def values(self) -> dict[str, Any]:
        """``{key: value}`` for all ini keys, in file order."""
        return {k: getattr(self, k) for k in key_specs(self)}

    @classmethod
    def example(cls: type[T_Config]) -> T_Config:
        """The configuration a new working directory gets (the guide's example values)."""
        return cls(**{k: s.template_value for k, s in key_specs(cls).items()})


#: ``(name, type, dataclasses.Field)`` triples: the keys of one part of an assembled ini file
KeyFields = tuple


def key_fields(**fields: Any) -> KeyFields:
    """The keyword arguments (``name=Section.key(...)``, in order) as ``(name, type, Field)``
    triples for :func:`assemble_config`; the type follows the key's check."""
    out = []
    for name, f in fields.items():
        spec = f.metadata["navlab"]
        typ = int if spec.check in _INT_CHECKS else str if spec.check in _TEXT_CHECKS else float
        out.append((name, typ, f))
    return tuple(out)


def assemble_config(name: str, filename: str, description: str, doc: str,
                    parts: list[KeyFields], cross_check=None) -> type[IniConfig]:
    """An ini dataclass whose keys are ``parts`` in order (each from :func:`key_fields`).

    Used for the files whose keys come from several definitions (estimator.ini: the general keys,
    the IMU's and every sensor's).  Each part's fields are copied, so the same part can serve
    several assembled classes; a key given by two parts is a programming error.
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
    """A default/example value as it appears in an ini file (for docs and messages)."""
    return format_value(value)


def _unit_text(spec: KeySpec) -> str:
    return "no unit" if spec.unit in ("", "-") else spec.unit


def config_from_ini(cls: type[T_Config], ini: IniFile) -> T_Config:
    """The checked ``cls`` instance for a parsed ini file (see :func:`load_config`)."""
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
    """Items (section banners and ``key = value % unit: meaning``) of ``config`` for write_ini."""
    return _items(config, config.values())


def template_items(cls: type[IniConfig]) -> list[IniItem | IniSection]:
    """Items of a new file of ``cls`` with every key at its example/default value."""
    return _items(cls, {k: s.template_value for k, s in key_specs(cls).items()})


def header_lines(cls: type[IniConfig]) -> list[str]:
    """The header banner of an ini file written by navlab."""
    return [cls.FILENAME, "", *cls.DESCRIPTION.splitlines(), "",
            "Syntax: key = value % comment   (see docs/ini-reference.md)"]


def write_config(config: IniConfig, path: str | os.PathLike) -> Path:
    """Write ``config`` as an ini file (atomic), readable again by :func:`load_config`."""
    return write_ini(path, ini_items(config), header=header_lines(type(config)))
