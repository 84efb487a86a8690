"""Editing ini files in tests: change the value text of existing ``key = value`` lines."""

from __future__ import annotations

import re
from pathlib import Path


def set_keys(path, **kv) -> None:
    """Change ``key = value`` lines of an ini file in place (each key must occur exactly once;
    the comment after the value is kept)."""
    text = Path(path).read_text()
    for k, v in kv.items():
        text, n = re.subn(rf"(?m)^(\s*{k}\s*=\s*)[^%\n]*", rf"\g<1>{v} ", text)
        assert n == 1, k
    Path(path).write_text(text)
