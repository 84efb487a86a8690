"""Run logs: every line a command prints also goes to its log file in the working directory."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path


class RunLog:
    """Print to stdout (unless ``quiet``) and append to ``path``.

    Use as a context manager; the file is opened in append mode, so a log keeps the history of runs,
    each starting with a time-stamped banner.
    """

    def __init__(self, path: str | os.PathLike | None, quiet: bool = False, title: str = "navlab"):
        self.path = None if path is None else Path(path)
        self.quiet = quiet
        self.title = title
        self._fh = None
        self.lines: list[str] = []

    def __enter__(self) -> "RunLog":
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(self.path, "a", encoding="utf-8")
            self._write(f"===== {self.title} {time.strftime('%Y-%m-%d %H:%M:%S')} =====")
        return self

    def __exit__(self, *exc) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def _write(self, line: str) -> None:
        self.lines.append(line)
        if self._fh is not None:
            self._fh.write(line + "\n")
            self._fh.flush()

    def info(self, msg: str) -> None:
        """One line of normal output."""
        for line in str(msg).splitlines() or [""]:
            self._write(line)
            if not self.quiet:
                print(line)

    def warning(self, msg: str) -> None:
        """A warning: always printed (to stderr), also when quiet, and logged with 'WARNING:'."""
        for line in str(msg).splitlines():
            self._write("WARNING: " + line)
            print("WARNING: " + line, file=sys.stderr)
