"""The docs check: README.md, docs/*.md and the examples' READMEs name only what exists.

Everything a page is checked against is read from the code at the time of the check, never
from a list kept by hand:

* **modules and objects** (``navlab.core.results.load_results``): the longest importable module
  prefix is imported and the rest looked up as attributes;
* **source paths** (``navlab/core/textcodec.py``, ``estimator/naveq.py``, ``tests/test_x.py``,
  ``benchmarks/x.py``, ``docs/x.md``) and relative Markdown links: the file or folder exists;
* **commands and their options** (``navlab-plot --save DIR``, in code spans and code blocks):
  the command is a console script of ``pyproject.toml`` and every option after it is one that
  its ``--help`` (or a subcommand's ``--help``) lists;
* **ini keys**: ``DVL_sim.ini:std_w_DVL_x`` and "`use_NHC = 1` in estimator.ini" (the key
  belongs to that file's dataclass), and the ``key = value`` lines of the code blocks that are
  ini text (every line a ``key = value``, a ``[section]`` or a ``%`` / ``;`` / ``#`` comment):
  the key is one of the ini dataclasses of the registry
  (``navlab.sensors.configs.config_classes``), of study.ini or of mission.ini
  (``navlab.simulator.mission.spec.SECTION_KEYS``).

:func:`check_text` returns the problems of one text; :func:`check_repo` of every page.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import io
import re
import tomllib
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]

_MODULE_RE = re.compile(r"(?<![\w./-])navlab(?:\.[A-Za-z_]\w*)+")
_PACKAGES = ("core", "estimator", "simulator", "sensors", "plot", "preproc", "export", "batch",
             "templates")
_PATH_RE = re.compile(
    r"(?<![\w./-])((?:navlab/)?(?:" + "|".join(_PACKAGES) + r")(?:/[\w.-]+)*/[\w-]+\.py"
    r"|navlab/[\w-]+\.py|(?:tests|benchmarks)/[\w/.-]*[\w-]+\.py|docs/[\w-]+\.md)(?![\w/])")
_LINK_RE = re.compile(r"\]\(([^)\s#]+)(?:#[^)]*)?\)")
_COMMAND_RE = re.compile(r"(?<![\w./\"-])(navlab-[a-z]+)(?![\w/.\"-])")
_ERROR_LINE_RE = re.compile(r"^\s*navlab-[a-z]+: (error|WARNING)\b")
_INI_REF_RE = re.compile(r"(?<![\w.-])([A-Za-z][\w-]*\.ini):([A-Za-z_]\w*)")
_KEY_IN_FILE_RE = re.compile(
    r"`([A-Za-z_]\w*)(?:\s*=[^`]*)?` (?:in|of) (?:the |your |its )?`?([A-Za-z][\w-]*\.ini)\b")
_INI_LINE_RE = re.compile(r"^\s*([A-Za-z_]\w*)\s*=\s*\S")
_INI_OTHER_RE = re.compile(r"^\s*(\[[^\]]*\]|[%;#].*)?\s*$")
_OPTION_RE = re.compile(r"^(--?[A-Za-z][\w-]*)(=.*)?$")
_FENCE_RE = re.compile(r"^\s*```")
_SPAN_RE = re.compile(r"`([^`\n]+)`")
_STOP_TOKENS = {"|", "||", "&&", ";", "#", ">", ">>", "2>&1", "<"}


class Problem(NamedTuple):
    """One thing a page names that does not exist: ``file:line: message``."""
    file: str
    line: int
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.message}"


# ---- what the code holds ---------------------------------------------------------------------
@lru_cache(maxsize=None)
def console_scripts() -> dict[str, str]:
    """{command: "module:function"} of pyproject.toml's [project.scripts]."""
    with open(ROOT / "pyproject.toml", "rb") as f:
        return dict(tomllib.load(f)["project"]["scripts"])


def _help_text(entry: str, argv: list[str]) -> str:
    module, func = entry.split(":")
    main = getattr(importlib.import_module(module), func)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        try:
            main(argv)
        except SystemExit:
            pass
    return out.getvalue()


_HELP_OPTION_RE = re.compile(r"(?<![\w-])(--?[A-Za-z][\w-]*)")
_WORD_RE = re.compile(r"^[a-z]+$")


@lru_cache(maxsize=None)
def command_options(command: str, sub: str | None = None) -> frozenset[str]:
    """Every option that ``command --help`` lists, with ``sub`` (a first word such as
    ``navlab-batch plot``) also those of ``command sub --help``."""
    entry = console_scripts()[command]
    text = _help_text(entry, ["--help"])
    opts = set(_HELP_OPTION_RE.findall(text))
    if sub is not None:
        opts |= set(_HELP_OPTION_RE.findall(_help_text(entry, [sub, "--help"])))
    return frozenset(opts)


@lru_cache(maxsize=None)
def ini_keys() -> dict[str, frozenset[str]]:
    """{ini file name (lower case): its keys (lower case)}, from the registry's dataclasses and
    study.ini's."""
    from navlab.sensors.configs import config_classes
    keys: dict[str, set[str]] = {}
    for cls in config_classes():
        keys.setdefault(cls.FILENAME.lower(), set()).update(
            f.name.lower() for f in dataclasses.fields(cls))
    keys.setdefault("study.ini", set()).update(_study_keys())
    from navlab.simulator.mission.spec import SECTION_KEYS
    keys.setdefault("mission.ini", set()).update(
        k.lower() for names in SECTION_KEYS.values() for k in names)
    return {k: frozenset(v) for k, v in keys.items()}


def _study_keys() -> set[str]:
    from navlab.batch import study
    names = set()
    for name in dir(study):
        obj = getattr(study, name)
        if dataclasses.is_dataclass(obj) and isinstance(obj, type):
            names.update(f.name.lower() for f in dataclasses.fields(obj))
    return names


def _all_keys() -> frozenset[str]:
    out: set[str] = set()
    for v in ini_keys().values():
        out |= v
    return frozenset(out)


def resolve_object(dotted: str) -> str | None:
    """None when ``dotted`` (``navlab.a.b.name``) is a module or an object in one, else why not."""
    parts = dotted.split(".")
    module, n = None, len(parts)
    while n > 0:
        try:
            module = importlib.import_module(".".join(parts[:n]))
            break
        except ModuleNotFoundError as exc:
            if exc.name is None or not ".".join(parts[:n]).startswith(exc.name):
                return f"{dotted}: importing it fails ({exc})"
            n -= 1
    if module is None:
        return f"{dotted}: no such module"
    obj = module
    for i, name in enumerate(parts[n:], start=n):
        if not hasattr(obj, name):
            return f"{dotted}: {'.'.join(parts[:i])} has no {name!r}"
        obj = getattr(obj, name)
    return None


def _path_exists(path: str) -> bool:
    for base in (ROOT, ROOT / "navlab"):
        if (base / path).exists():
            return True
    return False


# ---- what a page names -----------------------------------------------------------------------
def _code_lines(text: str):
    """(line number, text of a code span or a code-block line, in_block) of a Markdown text."""
    in_block = False
    for no, line in enumerate(text.splitlines(), start=1):
        if _FENCE_RE.match(line):
            in_block = not in_block
            continue
        if in_block:
            yield no, line, True
        else:
            for m in _SPAN_RE.finditer(line):
                yield no, m.group(1), False


def _ini_blocks(text: str):
    """(line number, key) of every ``key = value`` line of the code blocks that are ini text."""
    block: list[tuple[int, str]] = []
    in_block = False
    for no, line in enumerate(text.splitlines(), start=1):
        if _FENCE_RE.match(line):
            if in_block:
                yield from _ini_block_keys(block)
                block = []
            in_block = not in_block
            continue
        if in_block:
            block.append((no, line))


def _ini_block_keys(block):
    keyed = [(no, _INI_LINE_RE.match(line)) for no, line in block]
    if not any(m for _, m in keyed):
        return
    if all(m or _INI_OTHER_RE.match(line) for (_, m), (_, line) in zip(keyed, block)):
        for no, m in keyed:
            if m:
                yield no, m.group(1)


def _check_command(no: int, segment: str, name: str) -> list[str]:
    scripts = console_scripts()
    out = []
    for m in _COMMAND_RE.finditer(segment):
        cmd = m.group(1)
        if cmd == "navlab-xxx":                     # "any command", as in an error format
            continue
        if segment[m.end():m.end() + 1] in (",", ":", ")", ";"):
            continue                                # the name in prose or a message, no options
        if cmd not in scripts:
            out.append(f"command {cmd} does not exist (pyproject.toml [project.scripts])")
            continue
        tokens = segment[m.end():].split()
        sub = tokens[0] if tokens and _WORD_RE.match(tokens[0]) else None
        for token in tokens:
            if token in _STOP_TOKENS or token.startswith("#") or _COMMAND_RE.match(token):
                break
            opt = _OPTION_RE.match(token.strip("'\"(),"))
            if opt and opt.group(1) not in command_options(cmd, sub):
                out.append(f"{cmd} has no option {opt.group(1)} (its --help)")
    return out


def check_text(text: str, name: str = "<text>", base: Path | None = None) -> list[Problem]:
    """The problems of one Markdown text (``name`` for the messages; ``base`` the folder its
    relative links start from, None: links not checked)."""
    problems: list[Problem] = []

    def add(no, msg):
        problems.append(Problem(name, no, msg))

    for no, line in enumerate(text.splitlines(), start=1):
        if _ERROR_LINE_RE.match(line):      # a message shown as an example (of a typo, say)
            continue
        for m in _MODULE_RE.finditer(line):
            why = resolve_object(m.group(0))
            if why:
                add(no, why)
        for m in _PATH_RE.finditer(line):
            if not _path_exists(m.group(1)):
                add(no, f"{m.group(1)} does not exist")
        if base is not None:
            for m in _LINK_RE.finditer(line):
                target = m.group(1)
                if "://" in target or target.startswith("mailto:"):
                    continue
                if not (base / target).exists():
                    add(no, f"link {target} leads nowhere")
        for m in _KEY_IN_FILE_RE.finditer(line):
            keys = ini_keys().get(m.group(2).lower())
            if keys is not None and m.group(1).lower() not in keys:
                add(no, f"{m.group(2)} has no key {m.group(1)}")
        for m in _INI_REF_RE.finditer(line):
            keys = ini_keys().get(m.group(1).lower())
            if keys is not None and m.group(2).lower() not in keys:
                add(no, f"{m.group(1)} has no key {m.group(2)}")
    for no, segment, in_block in _code_lines(text):
        if _ERROR_LINE_RE.match(segment):
            continue
        for msg in _check_command(no, segment, name):
            add(no, msg)
    for no, key in _ini_blocks(text):
        if key.lower() not in _all_keys():
            add(no, f"ini block: no ini file has the key {key}")
    return sorted(set(problems))


def doc_pages() -> list[Path]:
    """README.md, docs/*.md and every examples/*/README.md."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
            *sorted((ROOT / "examples").glob("*/README.md"))]


def check_repo() -> list[Problem]:
    """The problems of every page of :func:`doc_pages`."""
    out: list[Problem] = []
    for page in doc_pages():
        out += check_text(page.read_text(encoding="utf-8"), str(page.relative_to(ROOT)),
                          page.parent)
    return out


if __name__ == "__main__":                   # python tests/docs_check.py
    found = check_repo()
    print("\n".join(map(str, found)) or "docs check: nothing wrong")
    raise SystemExit(1 if found else 0)
