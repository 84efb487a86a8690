"""Is anybody there? Display and terminal checks shared by every part that may open a window or ask.

navlab must never block when nobody can answer: no window is opened without a display, and no window
or prompt waits for a user when the command runs without a terminal (a batch script, CI, a pipe).
"""

from __future__ import annotations

import os
import sys


def has_display() -> bool:
    """True where a window can be shown: a DISPLAY/WAYLAND_DISPLAY on Linux/BSD; always on Windows
    and macOS (they have a desktop session whenever a user runs a command)."""
    if sys.platform.startswith(("win", "darwin")):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def is_interactive() -> bool:
    """True when a person can answer: standard input and output are terminals and not under CI
    (the ``CI`` environment variable set to anything but ``0``/``false``)."""
    if os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no"):
        return False
    try:
        return sys.stdin.isatty() and sys.stdout.isatty()
    except (AttributeError, ValueError):       # closed or replaced streams
        return False


def may_open_window() -> bool:
    """A window that waits for the user (the plot menu, the wild-point editor) may be opened."""
    return has_display() and is_interactive()


def open_plot_menu_after_run(workdir, skip_ini: int, plot: bool | None, log) -> None:
    """The end of ``navlab-sim`` / ``navlab-est``: open the plot menu (guide 3.4 step 6) or say how.

    ``skip_ini``: the ini's ``skip_simulation_plot`` / ``skip_estimation_plot``; ``plot``: None lets
    the ini decide, False never opens, True opens whenever a window can be shown. The menu opens only
    with a display and a person at a terminal; otherwise the log says how to plot later.
    """
    want = (int(skip_ini) != 1) if plot is None else bool(plot)
    if want and (may_open_window() or (plot is True and has_display())):
        from navlab.plot.menu import run_plot
        run_plot(workdir)
        return
    if not want:
        why = "--no-plot" if plot is False else "skipped in the ini file"
    else:
        why = "no display" if not has_display() else "not run from a terminal"
    log.info(f"plot later with: navlab-plot -C {workdir}  ({why})")
