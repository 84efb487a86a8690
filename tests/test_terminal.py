"""navlab.core.terminal and the plot menu after a run: no window or prompt waits when nobody can
answer."""

import io
import sys

import pytest

from navlab.core import terminal
from navlab.plot import menu
from navlab.core.log import RunLog


class _TTY(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def linux(monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("CI", raising=False)


def test_display_detection(linux, monkeypatch):
    assert not terminal.has_display()
    monkeypatch.setenv("DISPLAY", ":99")
    assert terminal.has_display()


def test_interactive_needs_terminals_and_no_ci(linux, monkeypatch):
    monkeypatch.setattr(sys, "stdin", _TTY())
    monkeypatch.setattr(sys, "stdout", _TTY())
    assert terminal.is_interactive()
    monkeypatch.setenv("CI", "true")
    assert not terminal.is_interactive()
    monkeypatch.setenv("CI", "0")
    assert terminal.is_interactive()
    monkeypatch.setattr(sys, "stdin", io.StringIO())
    assert not terminal.is_interactive()


def test_plot_menu_is_not_opened_without_a_person(linux, monkeypatch, tmp_path):
    """With a display but no terminal (a batch job under Xvfb) the menu must not open and block."""
    monkeypatch.setenv("DISPLAY", ":99")
    opened = []
    monkeypatch.setattr(menu, "run_plot", lambda wd, **kw: opened.append(wd))
    with RunLog(None, quiet=True) as log:
        menu.open_plot_menu_after_run(tmp_path, 0, None, log)
        assert not opened and "not run from a terminal" in log.lines[-1]
        menu.open_plot_menu_after_run(tmp_path, 1, None, log)      # skip_*_plot = 1
        assert not opened and "skipped in the ini file" in log.lines[-1]
        menu.open_plot_menu_after_run(tmp_path, 1, True, log)      # forced: a display suffices
        assert opened == [tmp_path]
        monkeypatch.delenv("DISPLAY")
        menu.open_plot_menu_after_run(tmp_path, 0, True, log)
        assert opened == [tmp_path] and "no display" in log.lines[-1]
