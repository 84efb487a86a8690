"""Is anybody there? The display and terminal checks of every part that may open a window or ask.

navlab must never block when nobody can answer: no window is opened without a display, and no window
or prompt waits for a user when the command runs without a terminal (a batch script, CI, a pipe).
"""

from __future__ import annotations

import os
import sys

__all__ = ["has_display", "is_interactive", "may_open_window"]


def has_display() -> bool:
    """True where a window can be shown: a DISPLAY/WAYLAND_DISPLAY on Linux/BSD; always on Windows
    and macOS (they have a desktop session whenever a user runs a command).

    Returns
    -------
    bool
        A display is available.
    """
    if sys.platform.startswith(("win", "darwin")):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def is_interactive() -> bool:
    """True when a person can answer: standard input and output are terminals and not under CI
    (the ``CI`` environment variable set to anything but empty, ``0``, ``false`` or ``no``).

    Returns
    -------
    bool
        A person at a terminal can answer a prompt (False for closed or replaced streams).
    """
    if os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no"):
        return False
    try:
        return sys.stdin.isatty() and sys.stdout.isatty()
    except (AttributeError, ValueError):       # closed or replaced streams
        return False


def may_open_window() -> bool:
    """A window that waits for the user (the plot menu, the wild-point editor) may be opened.

    Returns
    -------
    bool
        :func:`has_display` and :func:`is_interactive`.
    """
    return has_display() and is_interactive()
