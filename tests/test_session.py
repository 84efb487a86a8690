"""navlab.session: no window or prompt waits when nobody can answer."""

import io
import sys

import pytest

from navlab import session
from navlab.log import RunLog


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
    assert not session.has_display()
    monkeypatch.setenv("DISPLAY", ":99")
    assert session.has_display()


def test_interactive_needs_terminals_and_no_ci(linux, monkeypatch):
    monkeypatch.setattr(sys, "stdin", _TTY())
    monkeypatch.setattr(sys, "stdout", _TTY())
    assert session.is_interactive()
    monkeypatch.setenv("CI", "true")
    assert not session.is_interactive()
    monkeypatch.setenv("CI", "0")
    assert session.is_interactive()
    monkeypatch.setattr(sys, "stdin", io.StringIO())
    assert not session.is_interactive()


def test_plot_menu_is_not_opened_without_a_person(linux, monkeypatch, tmp_path):
    """With a display but no terminal (a batch job under Xvfb) the menu must not open and block."""
    monkeypatch.setenv("DISPLAY", ":99")
    opened = []
    import navlab.plot.menu as menu
    monkeypatch.setattr(menu, "run_plot", lambda wd, **kw: opened.append(wd))
    with RunLog(None, quiet=True) as log:
        session.open_plot_menu_after_run(tmp_path, 0, None, log)
        assert not opened and "not run from a terminal" in log.lines[-1]
        session.open_plot_menu_after_run(tmp_path, 1, None, log)      # skip_*_plot = 1
        assert not opened and "skipped in the ini file" in log.lines[-1]
        session.open_plot_menu_after_run(tmp_path, 1, True, log)      # forced: a display suffices
        assert opened == [tmp_path]
        monkeypatch.delenv("DISPLAY")
        session.open_plot_menu_after_run(tmp_path, 0, True, log)
        assert opened == [tmp_path] and "no display" in log.lines[-1]
