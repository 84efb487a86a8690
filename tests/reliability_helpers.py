"""Working directories and snapshots for the reliability tests (tests/test_reliability_*.py).

A short simulation working directory made from the ``navlab-new sim`` templates (hermetic: no
file outside the repository), simulated and estimated once, then copied per test case."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from pathlib import Path

#: Keys changed from the templates for short, quiet runs.
SHORT_RUN = {"simulator.ini": {"sim_stoptime": 30, "skip_simulation_plot": 1},
             "estimator.ini": {"skip_estimation_plot": 1}}


def set_ini(path: Path, **kv) -> None:
    """Change the value text of ``key = value`` lines (each key exactly once in the file)."""
    text = Path(path).read_text()
    for k, v in kv.items():
        text, n = re.subn(rf"(?m)^(\s*{re.escape(k)}\s*=\s*)[^%\n]*", rf"\g<1>{v} ", text)
        assert n == 1, k
    Path(path).write_text(text)


def short_workdir(path: Path, *, stop: float = 30, seed: int = 1977) -> Path:
    """A new simulation working directory (templates) with a ``stop`` s run, no plot menus."""
    from navlab.templates import new_workdir
    new_workdir("sim", path)
    for name, kv in SHORT_RUN.items():
        set_ini(path / name, **kv)
    set_ini(path / "simulator.ini", sim_stoptime=stop, random_seed=seed)
    return path


def simulated(path: Path, *, estimate: bool = True, **kw) -> Path:
    """:func:`short_workdir`, simulated (and estimated)."""
    from navlab.simulator.run import run_simulator
    wd = short_workdir(path, **kw)
    run_simulator(wd, quiet=True, plot=False)
    if estimate:
        from navlab.estimator.run import run_estimator
        run_estimator(wd, quiet=True, plot=False)
    return wd


def copy_workdir(src: Path, dst: Path) -> Path:
    """A copy of a working directory (file times kept, as the stale-file check needs)."""
    shutil.copytree(src, dst, symlinks=True)
    return dst


def snapshot(folder: Path, *, skip=()) -> dict:
    """{relative path: sha256} of every file below ``folder`` (hidden ones included), and
    {relative path/: 'dir'} of every folder; ``skip`` names (relative paths) left out."""
    folder = Path(folder)
    out = {}
    if not folder.exists():
        return out
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        for d in dirs:
            r = (rel / d).as_posix()
            if r not in skip:
                out[r + "/"] = "dir"
        for f in files:
            r = (rel / f).as_posix()
            if r not in skip:
                out[r] = hashlib.sha256((Path(root) / f).read_bytes()).hexdigest()
    return out


def without_run_stamp(snap: dict) -> dict:
    """A snapshot without what differs between two identical runs: the markers
    (``navlab_run.json``: run id and time) and the stores' ``index.json`` (creation time)."""
    return {k: v for k, v in snap.items()
            if not k.endswith("navlab_run.json") and not k.endswith("index.json")}


# ------------------------------------------------------------- killing real processes, fast ----
_ZYGOTE = r'''
import json, os, signal, sys, time
from navlab import cli
warm = sys.argv[1]
for main in (cli.main_sim, cli.main_est):        # load every compiled kernel once, here
    assert main(["-C", warm, "-q", "--no-plot"]) == 0
out = sys.stdout
while True:
    line = sys.stdin.readline()
    if not line:
        break
    req = json.loads(line)
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:                                  # the child: one command, then exit
        fd = os.open(req["log"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(fd, 1); os.dup2(fd, 2)
        os.environ.update(req["env"])
        if req.get("no_exchange"):
            import navlab.core.staging as staging
            staging._exchange = lambda a, b: False
        main = {"sim": cli.main_sim, "est": cli.main_est}[req["cmd"]]
        try:
            code = main(["-C", req["workdir"], "-q", "--no-plot"])
        except BaseException:
            code = 99
        sys.stdout.flush(); sys.stderr.flush()
        os._exit(code)
    if req.get("delay") is not None:
        time.sleep(req["delay"])
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    _, status = os.waitpid(pid, 0)
    res = {"signal": os.WTERMSIG(status)} if os.WIFSIGNALED(status) else \
        {"exit": os.WEXITSTATUS(status)}
    res["seconds"] = time.perf_counter() - t0
    out.write(json.dumps(res) + "\n"); out.flush()
'''


class Forker:
    """A Python process with navlab imported and its kernels loaded that forks one child per
    :meth:`run` (navlab-sim or navlab-est in-process): a real process to kill (by the fault hook
    of navlab.core.staging, ``NAVLAB_FAULT_INJECT=kill:N``, or by SIGKILL after ``delay`` s)
    without paying the interpreter and numba start-up for each of many runs."""

    def __init__(self, warm_workdir: Path, log: Path):
        import subprocess
        import sys
        self.log = Path(log)
        self.proc = subprocess.Popen([sys.executable, "-c", _ZYGOTE, str(warm_workdir)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=open(self.log, "ab"), text=True)

    def run(self, cmd: str, workdir: Path, env: dict | None = None, delay: float | None = None,
            no_exchange: bool = False) -> dict:
        """Run ``cmd`` ('sim' or 'est') in ``workdir``; {'exit': code} or {'signal': n}, and
        'seconds'."""
        import json
        req = {"cmd": cmd, "workdir": str(workdir), "env": dict(env or {}), "delay": delay,
               "no_exchange": no_exchange, "log": str(self.log)}
        self.proc.stdin.write(json.dumps(req) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, f"the forking process died; see {self.log}"
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)
