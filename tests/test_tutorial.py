"""docs/tutorial-own-data.md, run as a reader would: every command of its ``sh`` blocks, in order,
in one new folder; every output line shown in the ``text`` block after a block must be printed by
that block's commands (``...`` lines stand for output left out).

The commands run in this process through the console scripts' ``main_*`` functions (the same code
as the installed commands); ``mkdir``, ``cd`` and ``cp`` are done here; ``NAVLAB=...`` is the
repository.  So the page's commands, options, file names and printed figures are checked on every
test run.
"""

from __future__ import annotations

import contextlib
import glob
import importlib
import io
import os
import re
import shlex
import shutil
from pathlib import Path

import pytest

from docs_check import ROOT, console_scripts

PAGE = ROOT / "docs" / "tutorial-own-data.md"
_FENCE = re.compile(r"^```(\w*)\s*$")


def blocks(text: str) -> list[tuple[str, int, list[str]]]:
    """(language, first line number, lines) of every fenced block of a Markdown text."""
    out, lang, start, lines = [], None, 0, []
    for no, line in enumerate(text.splitlines(), start=1):
        m = _FENCE.match(line.strip())
        if m and lang is None:
            lang, start, lines = m.group(1), no + 1, []
        elif line.strip() == "```" and lang is not None:
            out.append((lang, start, lines))
            lang = None
        elif lang is not None:
            lines.append(line)
    return out


class Reader:
    """A minimal shell for the page: variables, mkdir, cd, cp and the navlab commands."""

    def __init__(self, home: Path):
        self.cwd = home
        self.vars = {"NAVLAB": str(ROOT)}

    def expand(self, word: str) -> str:
        return re.sub(r"\$(\w+)", lambda m: self.vars[m.group(1)], os.path.expanduser(word))

    def run(self, line: str, where: str) -> str:
        words = shlex.split(line, comments=True)
        if not words:
            return ""
        if re.fullmatch(r"\w+=\S*", words[0]) and len(words) == 1:
            name = words[0].split("=")[0]
            if name not in self.vars:
                self.vars[name] = self.expand(words[0].split("=", 1)[1])
            return ""
        cmd, args = words[0], [self.expand(w) for w in words[1:]]
        if cmd == "mkdir":
            for a in args:
                (self.cwd / a).mkdir()
            return ""
        if cmd == "cd":
            self.cwd = (self.cwd / args[0]).resolve()
            return ""
        if cmd == "cp":
            *sources, dest = args
            for pattern in sources:
                found = glob.glob(str(self.cwd / pattern) if not os.path.isabs(pattern)
                                  else pattern)
                assert found, f"{where}: cp: {pattern} matches nothing"
                for src in found:
                    shutil.copy(src, self.cwd / dest)
            return ""
        assert cmd in console_scripts(), f"{where}: {cmd} is no navlab command"
        module, func = console_scripts()[cmd].split(":")
        main = getattr(importlib.import_module(module), func)
        out = io.StringIO()
        old = Path.cwd()
        os.chdir(self.cwd)
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
                rc = main(args)
        finally:
            os.chdir(old)
        assert rc == 0, f"{where}: {line} exited {rc}:\n{out.getvalue()[-3000:]}"
        return out.getvalue()


def _norm(s: str) -> str:
    return " ".join(s.split())


@pytest.mark.slow
def test_the_tutorial_runs_as_written(tmp_path):
    reader = Reader(tmp_path)
    page = blocks(PAGE.read_text(encoding="utf-8"))
    ran = 0
    for i, (lang, start, lines) in enumerate(page):
        if lang != "sh":
            continue
        printed = []
        for k, line in enumerate(lines):
            printed += reader.run(line, f"{PAGE.name}:{start + k}").splitlines()
            ran += 1
        if i + 1 < len(page) and page[i + 1][0] == "text":
            _, tstart, expected = page[i + 1]
            have = [_norm(p) for p in printed]
            for k, want in enumerate(expected):
                if want.strip() in ("", "..."):
                    continue
                assert any(_norm(want) in h for h in have), (
                    f"{PAGE.name}:{tstart + k}: not printed: {want!r}\nprinted:\n"
                    + "\n".join(printed[-40:]))
    assert ran >= 15
    wd = reader.cwd
    assert (wd / "navigation_smooth.csv").exists() and (wd / "track_smooth.kml").exists()
    assert len(list((wd / "figures").glob("*.png"))) >= 20


def test_blocks_and_reader_basics(tmp_path):
    text = "a\n```sh\nmkdir x\ncd x   # comment\n```\n```text\nout\n```\n"
    assert blocks(text) == [("sh", 3, ["mkdir x", "cd x   # comment"]), ("text", 7, ["out"])]
    r = Reader(tmp_path)
    for line in blocks(text)[0][2]:
        r.run(line, "t")
    assert r.cwd == (tmp_path / "x").resolve()
    r.run("FOO=bar", "t")
    assert r.expand("$FOO/$NAVLAB") == f"bar/{ROOT}"
    with pytest.raises(AssertionError, match="no navlab command"):
        r.run("rm -rf /", "t")
