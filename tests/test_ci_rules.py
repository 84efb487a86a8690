"""The session rules of tests/conftest.py: with NAVLAB_NO_SKIPS=1 (.ci/run) a skip other than a
display test without Xvfb, a module skipped at collection, or a deselected test fails the run,
in a plain run and under pytest-xdist (``-n 2``).

Each case runs pytest in a subprocess on a scratch folder holding copies of conftest.py and
xvfb_helpers.py and one small test file; PATH is set so that Xvfb is found or not.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent

#: name: (test file text, or {file name: text}; extra pytest arguments; exit code in CI mode
#: and in a plain run)
CASES = {
    "plain": ("def test_a():\n    pass\n", [], {True: 0, False: 0}),
    "skip": ("import pytest\ndef test_a():\n    pytest.skip('no reason')\n", [],
             {True: 1, False: 0}),
    "module skip": ({"test_x.py": "import pytest\npytest.importorskip('no_such_module_xyz')\n"
                                  "def test_a():\n    pass\n",
                     "test_y.py": "def test_b():\n    pass\n"}, [], {True: 1, False: 0}),
    "xfail": ("import pytest\n@pytest.mark.xfail(reason='known')\ndef test_a():\n"
              "    assert False\n", [], {True: 1, False: 0}),
    "display, no Xvfb": ("from xvfb_helpers import start_xvfb\ndef test_a():\n"
                         "    start_xvfb()\n", [], {True: 0, False: 0}),
    "deselected": ("import pytest\n@pytest.mark.slow\ndef test_a():\n    pass\n"
                   "def test_b():\n    pass\n", ["-m", "not slow"], {True: 1, False: 0}),
    # the same rules under pytest-xdist: the workers collect, skip and deselect
    "xdist deselected": ("import pytest\n@pytest.mark.slow\ndef test_a():\n    pass\n"
                         "def test_b():\n    pass\n", ["-n", "2", "-m", "not slow"],
                         {True: 1, False: 0}),
    "xdist module skip": ({"test_x.py": "import pytest\npytest.importorskip('no_such_module_xyz')"
                                        "\ndef test_a():\n    pass\n",
                           "test_y.py": "def test_b():\n    pass\n"}, ["-n", "2"],
                          {True: 1, False: 0}),
    "xdist plain": ("def test_a():\n    pass\ndef test_b():\n    pass\n", ["-n", "2"],
                    {True: 0, False: 0}),
}


def _run(tmp_path, text, args, strict, xvfb_on_path):
    d = tmp_path / "t"
    d.mkdir()
    for f in ("conftest.py", "xvfb_helpers.py"):
        shutil.copy(HERE / f, d / f)
    for name, body in (text if isinstance(text, dict) else {"test_x.py": text}).items():
        (d / name).write_text(body)
    (d / "pytest.ini").write_text("[pytest]\nmarkers =\n    slow: slow\n")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    if xvfb_on_path:
        fake = bin_dir / "Xvfb"
        fake.write_text("#!/bin/sh\nexit 1\n")
        fake.chmod(0o755)
    env = {k: v for k, v in os.environ.items() if k != "NAVLAB_NO_SKIPS"}
    env["PATH"] = str(bin_dir)                 # Xvfb (fake) on the PATH, or none at all
    env["NAVLAB_TEST_WARMUP"] = "0"            # no numba warm-up in these tiny sessions
    if strict:
        env["NAVLAB_NO_SKIPS"] = "1"
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           *args, str(d)], cwd=d, env=env, capture_output=True, text=True,
                          timeout=120)


@pytest.mark.slow
@pytest.mark.parametrize("case, strict", [(c, True) for c in CASES]
                         + [("skip", False), ("deselected", False)],
                         ids=[f"ci-{c}" for c in CASES] + ["plain-skip", "plain-deselected"])
def test_session_rules(tmp_path, case, strict):
    text, args, expected = CASES[case]
    out = _run(tmp_path, text, args, strict, xvfb_on_path=False)
    assert out.returncode == expected[strict], out.stdout[-3000:] + out.stderr[-2000:]
    if case in ("skip", "module skip", "display, no Xvfb", "xdist module skip"):
        assert "skipped tests (navlab: no silent skips)" in out.stdout      # always listed
    if case == "display, no Xvfb":
        assert "allowed: test_x.py::test_a: display test: no X server" in out.stdout


@pytest.mark.slow
def test_display_skip_is_not_allowed_where_xvfb_is_installed(tmp_path):
    """An Xvfb that is installed but does not start (the fake exits at once): the display test
    skips, and in CI that is a failure."""
    out = _run(tmp_path, CASES["display, no Xvfb"][0], [], True, xvfb_on_path=True)
    assert out.returncode == 1, out.stdout[-3000:]
    assert "NOT ALLOWED in CI" in out.stdout and "could not be started" in out.stdout


def test_no_test_reads_the_shared_reference_folder():
    """The suite is hermetic: no test or fixture names the reference folder beside the repository
    (the guide's ini files and the recorded data sets: ``..`` + ``/`` + its name); its own
    fixtures are in tests/data/ and the real-data cut in examples/rtk-drive/cut/."""
    import re
    here = Path(__file__).resolve().parent
    name = "sha" "red"                  # spelt in two parts so that this file does not match
    pattern = re.compile(r"(\.\./|/work/)" + name + r"\b|[\"']" + name + r"[\"']\s*[,)/]")
    offenders = [f"{p.name}:{i}" for p in sorted(here.rglob("*.py"))
                 for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
                 if pattern.search(line)]
    assert offenders == []
