"""``study.ini``: what a sensor trade study or Monte Carlo varies, and its cases (docs/batch.md).

The file is in the legacy ini syntax (:mod:`navlab.core.ini`: ``key = value % comment``) with three
kinds of line of its own, parsed here strictly with ``study.ini:line`` in every message:

``vary FILE:KEY = v1 v2 ...``
    the values of one key of one of the working directory's ini files (``DVL_sim.ini``,
    ``estimator.ini``, ...); numbers separated by blanks or commas.
``link FILE:KEY = FILE:KEY [FILE:KEY ...]``
    the keys on the right take the value of the varied key on the left in every case (e.g. the
    estimator's model of the DVL noise follows the simulated DVL noise).
``window = T0 T1``
    a time window [s, simulator time] scored on its own besides the whole run; repeatable.

Every other line is an ordinary key of the study itself (:class:`StudyConfig`).  Every
``FILE:KEY`` is checked against the navlab ini dataclass of that file and every value against the
key's check before any case runs: a mistyped file or key is a ConfigError naming study.ini, the
line and the key, with a did-you-mean.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navlab.core.config.base import IniConfig, KeySpec, Section, check_value, config_from_ini, key_specs
from navlab.core.errors import ConfigError
from navlab.core.ini import format_float, parse_ini_text
from navlab.sensors import configs

__all__ = ["StudyConfig", "Vary", "Link", "Study", "Case", "variable_files", "read_study",
           "value_text", "parse_study_text", "expand_cases"]

def variable_files() -> dict[str, type[IniConfig]]:
    """The ini files a study may vary: file name -> dataclass (simulator.ini, every registered
    sensor's ``<sensor>_sim.ini``, estimator.ini, cov_matrix.ini)."""
    classes = (configs.simulator_config(), *configs.sim_sensor_configs().values(),
               configs.estimator_config(), configs.cov_matrix_config())
    return {c.FILENAME: c for c in classes}

#: keys the batch sets itself in every run (the seed) and that a study therefore cannot vary
RESERVED = {("simulator.ini", "random_seed"): "the seeds are the study's own (seeds, first_seed)",
            ("simulator.ini", "save_sim_data_to_files"): "navlab-batch always saves the data"}
GRIDS = ("full", "zip")
KEEPS = ("results", "figures", "none", "all")
INITIAL_ERRORS = ("ini", "drawn")
ESTIMATES = ("KF", "smooth")

_S = Section("Study")
_KEYWORD_RE = re.compile(r"\s*(vary|link)\b(.*)\Z", re.IGNORECASE | re.DOTALL)
_WINDOW_RE = re.compile(r"\s*window\s*=(.*)\Z", re.IGNORECASE | re.DOTALL)
_NUMBER_RE = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf)\Z", re.IGNORECASE)


def _choice(value: str, choices: tuple, key: str, file, line) -> str:
    for c in choices:
        if value.lower() == c.lower():
            return c
    raise ConfigError(f"must be one of {' | '.join(choices)}, got {value!r}", file=file,
                      line=line, key=key)


@dataclass(kw_only=True)
class StudyConfig(IniConfig):
    """The study's own keys in ``study.ini`` (the vary/link/window lines are :class:`Study`'s)."""

    FILENAME = "study.ini"
    DESCRIPTION = "Sensor trade study / Monte Carlo, read by navlab-batch (docs/batch.md)."

    seeds: int = _S.key("-", "number of seeds (simulator random_seed) per case", "count",
                        default=10, ext=True)
    first_seed: int = _S.key("-", "random_seed of the first seed; the others follow", "count",
                             default=1, ext=True)
    grid: str = _S.key("-", "full: every combination of the varied values; zip: the i-th "
                       "values together", "string", default="full", ext=True)
    keep: str = _S.key("-", "what a finished run keeps: results (stores, not the measurement "
                       "files) | figures | none | all", "string", default="results", ext=True)
    initial_error: str = _S.key("-", "ini: the estimator starts from estimator.ini; drawn: from "
                                "the truth plus an error drawn from the initial covariance",
                                "string", default="ini", ext=True)
    estimate: str = _S.key("-", "the estimate scored: KF (real-time filter) or smooth", "string",
                           default="KF", ext=True)

    def cross_check(self) -> None:
        for key, choices in (("grid", GRIDS), ("keep", KEEPS), ("initial_error", INITIAL_ERRORS),
                             ("estimate", ESTIMATES)):
            file, line = self.where(key)
            setattr(self, key, _choice(getattr(self, key), choices, key, file, line))


@dataclass(frozen=True)
class Vary:
    """``vary FILE:KEY = values`` at study.ini line ``line``; values checked and typed."""

    file: str
    key: str
    values: tuple
    line: int

    @property
    def name(self) -> str:
        return f"{self.file}:{self.key}"


@dataclass(frozen=True)
class Link:
    """``link FILE:KEY = targets`` at line ``line``: each target (file, key) follows the source."""

    source: tuple
    targets: tuple
    line: int


@dataclass(frozen=True)
class Case:
    """One combination of values: ``case_id`` (folder name under runs/), ``values`` (the varied
    keys' values, by ``FILE:KEY``), and ``settings`` (every (file, key) -> value to write,
    linked keys included)."""

    case_id: str
    values: dict
    settings: dict

    def fingerprint(self) -> str:
        """SHA-256 of the settings (what makes two cases the same)."""
        items = sorted((f"{f}:{k}", value_text(v)) for (f, k), v in self.settings.items())
        return hashlib.sha256(json.dumps(items).encode()).hexdigest()


@dataclass
class Study:
    """A parsed and checked study.ini: path, own keys, vary/link lines, windows (t0, t1) [s]."""

    path: Path
    config: StudyConfig
    varies: list = field(default_factory=list)
    links: list = field(default_factory=list)
    windows: list = field(default_factory=list)

    @property
    def base(self) -> Path:
        """The base working directory: the folder of study.ini."""
        return self.path.parent

    @property
    def seeds(self) -> list[int]:
        return list(range(self.config.first_seed, self.config.first_seed + self.config.seeds))

    @property
    def varied_names(self) -> list[str]:
        return [v.name for v in self.varies]


def value_text(value: Any) -> str:
    return format_float(value) if isinstance(value, (int, float)) else str(value)


def _err(msg: str, path, line, key=None) -> ConfigError:
    return ConfigError(msg, file=path, line=line, key=key)


def _file_key(token: str, path, line) -> tuple[str, str, KeySpec]:
    """(canonical file name, key, spec) of ``FILE:KEY``; ConfigError with did-you-mean."""
    if token.count(":") != 1:
        raise _err(f"expected FILE:KEY (e.g. DVL_sim.ini:std_w_DVL_x), got {token!r}", path,
                   line)
    fname, key = (p.strip() for p in token.split(":"))
    files = variable_files()
    by_lower = {n.lower(): n for n in files}
    canon = by_lower.get(fname.lower())
    if canon is None:
        close = difflib.get_close_matches(fname.lower(), list(by_lower), n=1, cutoff=0.6)
        hint = f"; did you mean '{by_lower[close[0]]}'?" if close else ""
        raise _err(f"unknown ini file '{fname}' (one of {', '.join(files)}){hint}",
                   path, line, key=token)
    specs = key_specs(files[canon])
    if key not in specs:
        close = difflib.get_close_matches(key, list(specs), n=1, cutoff=0.6)
        hint = f"; did you mean '{canon}:{close[0]}'?" if close else ""
        elsewhere = [f for f, c in files.items() if f != canon and key in key_specs(c)]
        also = f" (it is a key of {', '.join(elsewhere)})" if elsewhere else ""
        raise _err(f"{canon} has no key '{key}'{also}{hint}", path, line, key=f"{canon}:{key}")
    if (canon, key) in RESERVED:
        raise _err(f"cannot be varied: {RESERVED[(canon, key)]}", path, line,
                   key=f"{canon}:{key}")
    return canon, key, specs[key]


def _parse_vary(rest: str, path, line) -> Vary:
    lhs, eq, rhs = rest.partition("=")
    if not eq:
        raise _err("expected 'vary FILE:KEY = v1 v2 ...'", path, line)
    fname, key, spec = _file_key(lhs.strip(), path, line)
    tokens = rhs.replace(",", " ").split()
    if not tokens:
        raise _err("no values after '='", path, line, key=f"{fname}:{key}")
    values = []
    for tok in tokens:
        if not _NUMBER_RE.match(tok):
            raise _err(f"value {tok!r} is not a number", path, line, key=f"{fname}:{key}")
        values.append(check_value(spec, f"{fname}:{key}", float(tok), path, line))
    texts = [value_text(v) for v in values]
    dup = sorted({t for t in texts if texts.count(t) > 1})
    if dup:
        raise _err(f"value given twice: {', '.join(dup)}", path, line, key=f"{fname}:{key}")
    return Vary(file=fname, key=key, values=tuple(values), line=line)


def _parse_link(rest: str, path, line) -> Link:
    lhs, eq, rhs = rest.partition("=")
    if not eq or not rhs.split():
        raise _err("expected 'link FILE:KEY = FILE:KEY [FILE:KEY ...]'", path, line)
    src = _file_key(lhs.strip(), path, line)[:2]
    targets = tuple(_file_key(t, path, line)[:2] for t in rhs.replace(",", " ").split())
    return Link(source=src, targets=targets, line=line)


def _parse_window(rest: str, path, line) -> tuple[float, float]:
    tokens = rest.replace(",", " ").split()
    if len(tokens) != 2 or not all(_NUMBER_RE.match(t) for t in tokens):
        raise _err(f"expected 'window = T0 T1' (two numbers, s), got {rest.strip()!r}", path,
                   line, key="window")
    t0, t1 = float(tokens[0]), float(tokens[1])
    if not t1 > t0 or not all(map(lambda x: abs(x) < float("inf"), (t0, t1))):
        raise _err(f"window end {tokens[1]} must be finite and later than its start {tokens[0]}",
                   path, line, key="window")
    return t0, t1


def parse_study_text(text: str, path: str | os.PathLike = "study.ini") -> Study:
    """Parse and check study.ini text (module docstring); ConfigError/IniError name the line."""
    path = Path(path)
    varies, links, windows, plain = [], [], [], []
    for lineno, raw in enumerate(text.split("\n"), start=1):
        code = raw.rstrip("\r").split("%", 1)[0]
        m = _KEYWORD_RE.match(code)
        w = _WINDOW_RE.match(code)
        if m and not code.lstrip()[len(m.group(1)):].lstrip().startswith("="):
            kind, rest = m.group(1).lower(), m.group(2)
            (varies.append(_parse_vary(rest, path, lineno)) if kind == "vary"
             else links.append(_parse_link(rest, path, lineno)))
            plain.append("")
        elif w:
            windows.append(_parse_window(w.group(1), path, lineno))
            plain.append("")
        else:
            plain.append(raw)
    ini = parse_ini_text("\n".join(plain), path)
    specs = key_specs(StudyConfig)
    for key, entry in ini.entries.items():
        if key not in specs:
            close = difflib.get_close_matches(key, list(specs) + ["window"], n=1, cutoff=0.6)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise _err(f"unknown study key{hint} (study keys: {', '.join(specs)}, window; "
                       "and the lines 'vary FILE:KEY = ...', 'link FILE:KEY = FILE:KEY')", path,
                       entry.line, key=key)
    study = Study(path=path, config=config_from_ini(StudyConfig, ini), varies=varies,
                  links=links, windows=windows)
    _cross_check(study)
    return study


def _cross_check(study: Study) -> None:
    path = study.path
    seen: dict[tuple, int] = {}
    for v in study.varies:
        if (v.file, v.key) in seen:
            raise _err(f"varied twice (also at line {seen[(v.file, v.key)]})", path, v.line,
                       key=v.name)
        seen[(v.file, v.key)] = v.line
    linked: dict[tuple, int] = {}
    for ln in study.links:
        if ln.source not in seen:
            raise _err("the linked key is not varied: add 'vary " + ":".join(ln.source)
                       + " = ...' (a link gives its targets the varied key's values)", path,
                       ln.line, key=":".join(ln.source))
        for t in ln.targets:
            where = seen.get(t) or linked.get(t)
            if t == ln.source or where:
                raise _err(f"{':'.join(t)} is already set (line {where or ln.line}): a key "
                           "takes its values from one line only", path, ln.line, key=":".join(t))
            spec = key_specs(variable_files()[t[0]])[t[1]]
            src = next(v for v in study.varies if (v.file, v.key) == ln.source)
            for value in src.values:
                check_value(spec, ":".join(t), value, path, ln.line)
            linked[t] = ln.line
    if study.config.grid == "zip" and study.varies:
        n = {len(v.values) for v in study.varies}
        if len(n) > 1:
            listing = ", ".join(f"{v.name} {len(v.values)} (line {v.line})" for v in study.varies)
            file, line = study.config.where("grid")
            raise _err(f"grid = zip needs the same number of values on every vary line: "
                       f"{listing}", file, line, key="grid")


def read_study(path: str | os.PathLike) -> Study:
    """Read and check the study file at ``path`` (see :func:`parse_study_text`)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read the study file: {exc.strerror or exc}", file=path) \
            from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_study_text(text, path)


def expand_cases(study: Study) -> list[Case]:
    """The cases of ``study`` in a fixed order: ``grid = full`` the product of the value lists
    (the first vary line slowest), ``zip`` the i-th values together; ids ``case000``, ... (in
    that order, so changing a value in place changes only the cases that use it)."""
    lists = [v.values for v in study.varies]
    combos = list(zip(*lists)) if study.config.grid == "zip" else list(itertools.product(*lists))
    if not study.varies:
        combos = [()]
    width = max(3, len(str(len(combos) - 1)))
    cases = []
    for i, combo in enumerate(combos):
        values = {v.name: x for v, x in zip(study.varies, combo)}
        settings = {(v.file, v.key): x for v, x in zip(study.varies, combo)}
        for ln in study.links:
            for t in ln.targets:
                settings[t] = settings[ln.source]
        cases.append(Case(case_id=f"case{i:0{width}d}", values=values, settings=settings))
    return cases


