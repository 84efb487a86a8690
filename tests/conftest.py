"""Test-session rules: no silent skips, the slow tests are run.

Every skipped test (and every skipped module, e.g. an ``importorskip`` at collection) is listed
at the end of the run with its reason.  The only skip that is expected anywhere is a display test
on a machine without Xvfb: its reason starts with :data:`xvfb_helpers.NO_XVFB`.

With ``NAVLAB_NO_SKIPS=1`` (set by ``.ci/run``) the session fails (exit code 1) when

* any test or module was skipped (or xfailed) for another reason, or a display test was skipped
  although an ``Xvfb`` is on the PATH;
* tests were deselected (``-m``, ``-k``, ``--deselect``): CI runs all of them, the ``slow`` ones
  included.
"""

from __future__ import annotations

import os
import shutil

from xvfb_helpers import NO_XVFB

STRICT_ENV = "NAVLAB_NO_SKIPS"
_skips: list[tuple[str, str]] = []          # (test or module, reason)
_deselected: list[str] = []


def _reason(report) -> str:
    if hasattr(report, "wasxfail"):
        return f"xfail: {report.wasxfail}"
    lr = report.longrepr
    text = lr[2] if isinstance(lr, tuple) and len(lr) == 3 else str(lr)
    return text[len("Skipped: "):] if text.startswith("Skipped: ") else text


def pytest_runtest_logreport(report):
    if report.skipped:
        _skips.append((report.nodeid, _reason(report)))


def pytest_collectreport(report):
    if report.skipped:
        _skips.append((report.nodeid or "(collection)", _reason(report)))


def pytest_deselected(items):
    _deselected.extend(item.nodeid for item in items)


def allowed_skip(reason: str) -> bool:
    """A display test skipped because no Xvfb is installed (and there really is none)."""
    return reason.startswith(NO_XVFB) and shutil.which("Xvfb") is None


def _strict() -> bool:
    return os.environ.get(STRICT_ENV, "") not in ("", "0")


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    tr = terminalreporter
    bad = [(n, r) for n, r in _skips if not allowed_skip(r)]
    if _skips:
        tr.section("skipped tests (navlab: no silent skips)")
        for nodeid, reason in _skips:
            tag = "allowed" if allowed_skip(reason) else "NOT ALLOWED in CI"
            tr.write_line(f"{tag}: {nodeid}: {reason}")
    if _strict():
        if bad:
            tr.write_line(f"{STRICT_ENV}: {len(bad)} skip(s) other than the display tests "
                          "without Xvfb", red=True)
        if _deselected:
            tr.write_line(f"{STRICT_ENV}: {len(_deselected)} test(s) deselected; CI runs all "
                          "of them (the slow ones included)", red=True)


def pytest_sessionfinish(session, exitstatus):
    if _strict() and exitstatus == 0 and (
            any(not allowed_skip(r) for _, r in _skips) or _deselected):
        session.exitstatus = 1
