"""Test-session rules: no silent skips, the slow tests are run.

Every skipped test (and every skipped module, e.g. an ``importorskip`` at collection) is listed
at the end of the run with its reason.  The only skip that is expected anywhere is a display test
on a machine without Xvfb: its reason starts with :data:`xvfb_helpers.NO_XVFB`.

With ``NAVLAB_NO_SKIPS=1`` (set by ``.ci/run``) the session fails (exit code 1) when

* any test or module was skipped (or xfailed) for another reason, or a display test was skipped
  although an ``Xvfb`` is on the PATH;
* tests were deselected (``-m``, ``-k``, ``--deselect``): CI runs all of them, the ``slow`` ones
  included.

Under pytest-xdist (``-n N``) the rules hold the same way: the workers collect and deselect, and
send their deselected tests to the controller (``workeroutput``); skips reach the controller as
reports.  Before the workers start, the controller fills numba's on-disk cache with the
parallel warm-up (:func:`navlab.warmup.run_warmup`, only the tasks whose kernels are not in the
cache), so that the workers load the kernels instead of each compiling them
(``NAVLAB_TEST_WARMUP=0``: no warm-up).
"""

from __future__ import annotations

import os
import shutil
import sys
import time

import pytest
from xvfb_helpers import NO_XVFB

STRICT_ENV = "NAVLAB_NO_SKIPS"
#: set (for the workers) when this session's warm-up ran every task on a cold cache
WARMED_ENV = "NAVLAB_TEST_WARMED"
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
    out = getattr(items[0].config, "workeroutput", None) if items else None
    if out is not None:                     # an xdist worker: tell the controller
        out.setdefault("navlab_deselected", []).extend(item.nodeid for item in items)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error):
    """(xdist controller) the tests a worker deselected."""
    for nodeid in getattr(node, "workeroutput", {}).get("navlab_deselected", ()):
        if nodeid not in _deselected:
            _deselected.append(nodeid)


def _xdist_controller(config) -> bool:
    return (not hasattr(config, "workerinput")
            and bool(getattr(config.option, "numprocesses", None))
            and getattr(config.option, "dist", "no") != "no")


def pytest_sessionstart(session):
    """As the xdist controller: warm numba's cache up before the workers start."""
    if not _xdist_controller(session.config) or os.environ.get("NAVLAB_TEST_WARMUP") == "0":
        return
    t0 = time.perf_counter()
    try:
        from navlab.warmup import run_warmup
        res = run_warmup(only_cold=True)
    except Exception as exc:                # the workers then compile what they need
        print(f"navlab: numba cache warm-up failed ({str(exc).splitlines()[0]}); the workers "
              "compile the kernels themselves", file=sys.stderr)
        return
    if res.tasks:
        print(f"navlab: numba cache warmed up before the workers start: {len(res.tasks)} "
              f"task(s) in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    from navlab.warmup import TASKS
    if set(res.tasks) == set(TASKS):
        # every kernel of navlab's runs is now in the cache from the warm-up alone (a cold cache,
        # as in CI): tests/test_demo.py checks that the demo then compiles nothing
        os.environ[WARMED_ENV] = "1"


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
