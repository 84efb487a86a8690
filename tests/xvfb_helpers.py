"""A private X server for the tests that open real TkAgg windows (plot menu, wild-point editor)."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import pytest

#: how a display test's skip reason starts when no Xvfb is installed: the one skip that
#: tests/conftest.py (and so .ci/run) accepts
NO_XVFB = "display test: no X server (Xvfb is not installed"


def start_xvfb(first: int = 140, last: int = 220):
    """An Xvfb on a free display number: (process, ":n"); skips saying why where impossible."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.skip(f"{NO_XVFB}; Debian package xvfb)")
    for n in range(first, last):
        if Path(f"/tmp/.X11-unix/X{n}").exists() or Path(f"/tmp/.X{n}-lock").exists():
            continue
        proc = subprocess.Popen([exe, f":{n}", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for _ in range(50):
            if Path(f"/tmp/.X11-unix/X{n}").exists():
                return proc, f":{n}"
            if proc.poll() is not None:
                break
            time.sleep(0.1)
        proc.kill()
        proc.wait()
    pytest.skip("display test: Xvfb is installed but could not be started on displays "
                f":{first}-:{last - 1}")


def run_tk_script(tmp_path, script: str, arg, displays: tuple[int, int]) -> dict:
    """Run ``script`` (Python source printing one ``RESULT <json>`` line) with ``arg`` in a
    subprocess on a private Xvfb with the TkAgg backend; returns the decoded RESULT."""
    import json
    import os
    import sys
    proc, display = start_xvfb(*displays)
    try:
        env = dict(os.environ, DISPLAY=display, MPLBACKEND="TkAgg")
        path = Path(tmp_path) / "click.py"
        path.write_text(script)
        out = subprocess.run([sys.executable, str(path), str(arg)], env=env, capture_output=True,
                             text=True, timeout=120)
    finally:
        proc.kill()
        proc.wait()
    assert out.returncode == 0, out.stderr[-2000:]
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("RESULT "))
    return json.loads(line[len("RESULT "):])
