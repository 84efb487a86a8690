"""Progress bars on the terminal for the long steps of every part (tqdm; the core has none).

:func:`progress_bar` gives a tqdm bar with the time remaining on stderr, shown only when
``enabled`` (not ``-q``), stderr is a terminal, and the step lasts longer than ``delay`` s;
otherwise None, so callers write ``if bar is not None: bar.update(k)``.
"""

from __future__ import annotations

import sys

__all__ = ["progress_bar"]


def progress_bar(total: int, desc: str, enabled: bool, *, unit: str = "step",
                 delay: float = 2.0):
    """A tqdm bar counting ``total`` ``unit`` on stderr, or None (module docstring)."""
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit=unit, unit_scale=unit == "step", delay=delay,
                file=sys.stderr, leave=False)
