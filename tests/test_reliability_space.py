"""When the machine says no (docs/guarantees.md): a full disk, a quota, a folder that may not be
written, a run too large for the disk, the memory or the step bound.  Each ends in one line and
exit 2, no traceback, and the old results byte for byte as they were.  We run as root, which
chmod does not stop, so the refusals of the file system are injected by patching the os
functions (and, as the kernel's own refusal, RLIMIT_FSIZE in a subprocess)."""

from __future__ import annotations

import errno
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navlab import cli
from navlab.core import space
from reliability_helpers import copy_workdir, set_ini, simulated, snapshot

REPO = Path(__file__).parent.parent


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return simulated(tmp_path_factory.mktemp("space") / "wd")


@pytest.fixture
def wd(base, tmp_path):
    return copy_workdir(base, tmp_path / "wd")


def _logs_skipped(snap: dict) -> dict:
    return {k: v for k, v in snap.items() if not k.endswith("_log.txt")}


def _one_error_line(err: str, prog: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith(f"{prog}: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _run(main, wd, capsys) -> tuple[int, str]:
    capsys.readouterr()
    code = main(["-C", str(wd), "-q", "--no-plot"])
    return code, capsys.readouterr().err


# ---------------------------------------------------------------- a full disk, a quota ----
@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EDQUOT])
@pytest.mark.parametrize("prog", ["sim", "est"])
def test_full_disk_during_the_write_is_one_line_and_the_old_results_stay(wd, capsys,
                                                                         monkeypatch, err, prog):
    before = snapshot(wd)
    real_fsync = os.fsync

    def fsync(fd):                       # delayed allocation: the disk says no at the fsync
        raise OSError(err, os.strerror(err))
    monkeypatch.setattr(os, "fsync", fsync)
    main = cli.main_sim if prog == "sim" else cli.main_est
    code, out = _run(main, wd, capsys)
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert code == 2
    line = _one_error_line(out, f"navlab-{prog}")
    assert space.ROOM_ERRNOS[err] in line and "free now" in line and "as they were" in line
    assert _logs_skipped(snapshot(wd)) == _logs_skipped(before)
    log = (wd / ("simulator_log.txt" if prog == "sim" else "estimator_log.txt")).read_text()
    last = log.splitlines()[-1]
    assert last.startswith("ERROR: cannot write") and "internal error" not in last


def test_numpy_short_write_is_a_full_disk():
    e = space.plain_os_error(OSError("1443 requested and 1008 written"), "/tmp")
    assert isinstance(e, space.NoRoomError) and "took only part of a write" in str(e)
    assert space.plain_os_error(OSError(errno.EIO, "I/O error")) is None    # a real fault


@pytest.mark.slow
def test_kernel_file_size_limit_in_a_subprocess(wd):
    """RLIMIT_FSIZE: the kernel itself refuses the write (EFBIG) part way through data/."""
    before = snapshot(wd)
    code = ("import resource, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (4000, 4000))\n"
            "from navlab import cli\n"
            f"rc = [cli.main_sim(['-C', {str(wd)!r}, '-q', '--no-plot']),\n"
            f"      cli.main_est(['-C', {str(wd)!r}, '-q', '--no-plot'])]\n"
            "print(rc)\n")
    env = dict(os.environ, PYTHONPATH=str(REPO), NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=300)
    assert p.stdout.strip() == "[2, 2]", p.stderr
    assert "Traceback" not in p.stderr
    for prog in ("navlab-sim", "navlab-est"):          # EFBIG, or numpy's short write of it
        line = _one_error_line(p.stderr, prog)
        assert "file too large" in line or "took only part of a write" in line, line
        assert "nothing was replaced" in line
    assert _logs_skipped(snapshot(wd)) == _logs_skipped(before)


# ------------------------------------------------------------- a folder that says no ----
@pytest.mark.parametrize("err", [errno.EACCES, errno.EPERM, errno.EROFS])
@pytest.mark.parametrize("prog", ["sim", "est"])
def test_folder_that_cannot_be_written_is_one_line_naming_it(wd, capsys, monkeypatch, err,
                                                             prog):
    before = snapshot(wd)
    real_mkdir = os.mkdir

    def mkdir(path, *a, **k):                 # the staged folder beside data/ or the store
        if str(wd) in os.fspath(path) and ".tmp-" in os.fspath(path):
            raise PermissionError(err, os.strerror(err), os.fspath(path)) if err != errno.EROFS \
                else OSError(err, os.strerror(err), os.fspath(path))
        return real_mkdir(path, *a, **k)
    monkeypatch.setattr(os, "mkdir", mkdir)
    code, out = _run(cli.main_sim if prog == "sim" else cli.main_est, wd, capsys)
    assert code == 2
    line = _one_error_line(out, f"navlab-{prog}")
    assert space.ACCESS_ERRNOS[err] in line and "nothing was replaced" in line
    assert (str(wd) if prog == "sim" else str(wd / "data" / "results")) in line
    assert _logs_skipped(snapshot(wd)) == _logs_skipped(before)


def test_immutable_data_folder_refuses_the_swap(wd, capsys, monkeypatch):
    """chattr +i data/: the rename of data/ is refused (EPERM); the staged copy is deleted."""
    import navlab.core.staging as staging
    before = snapshot(wd)
    real_replace = os.replace
    monkeypatch.setattr(staging, "_exchange", lambda a, b: False)

    def replace(src, dst, *a, **k):
        if os.fspath(src) == str(wd / "data"):
            raise PermissionError(errno.EPERM, "Operation not permitted", os.fspath(src))
        return real_replace(src, dst, *a, **k)
    monkeypatch.setattr(os, "replace", replace)
    code, out = _run(cli.main_sim, wd, capsys)
    assert code == 2 and "operation not permitted on" in _one_error_line(out, "navlab-sim")
    assert _logs_skipped(snapshot(wd)) == _logs_skipped(before)


def test_log_that_cannot_be_opened_is_one_line(wd, capsys, monkeypatch):
    real_open = os.open

    def open_(path, flags, *a, **k):
        if os.fspath(path).endswith("simulator_log.txt"):
            raise OSError(errno.EROFS, "Read-only file system", os.fspath(path))
        return real_open(path, flags, *a, **k)
    monkeypatch.setattr(os, "open", open_)
    code, out = _run(cli.main_sim, wd, capsys)
    assert code == 2
    assert "cannot append to the run log simulator_log.txt: read-only file system" in \
        _one_error_line(out, "navlab-sim")


# --------------------------------------------------------------------- impossible sizes ----
@pytest.mark.parametrize("keys, sim_keys, match", [
    ({"sim_stoptime": "1e12"}, {}, "more than max_sim_steps = 2e+08"),
    ({"h": "1e-9"}, {"IMU_sim.ini": {"h_IMU": "1e-9"}}, "more than max_sim_steps = 2e+08"),
    ({"h": "1e-9", "max_sim_steps": "1e12"}, {"IMU_sim.ini": {"h_IMU": "1e-9"}}, "free: free"),
    ({"h": "1e-7", "sim_stoptime": "30", "max_sim_steps": "1e12",
      "save_sim_data_to_files": "0"}, {"IMU_sim.ini": {"h_IMU": "1e-7"}}, "of memory but"),
])
def test_impossible_sizes_are_refused_before_anything_is_written(wd, capsys, keys, sim_keys,
                                                                 match):
    if "max_sim_steps" in keys:
        with open(wd / "simulator.ini", "a") as fh:
            fh.write(f"max_sim_steps = {keys.pop('max_sim_steps')}\n")
    set_ini(wd / "simulator.ini", **keys)
    for f, kv in sim_keys.items():
        set_ini(wd / f, **kv)
    before = snapshot(wd)
    code, out = _run(cli.main_sim, wd, capsys)
    assert code == 2
    line = _one_error_line(out, "navlab-sim")
    assert match in line and "sim_stoptime" in line
    assert _logs_skipped(snapshot(wd)) == _logs_skipped(before)     # no temporary folder either


def test_disk_refusal_names_both_figures_and_large_runs_are_announced(wd, capsys, monkeypatch):
    from navlab.simulator import size
    monkeypatch.setattr(space, "free_bytes", lambda folder: 100_000)
    code, out = _run(cli.main_sim, wd, capsys)
    assert code == 2
    line = _one_error_line(out, "navlab-sim")
    assert re.search(r"writes about \d+ kB but .* has 100 kB free", line), line
    monkeypatch.undo()
    monkeypatch.setattr(size, "ANNOUNCE_BYTES", 0)
    capsys.readouterr()
    assert cli.main_sim(["-C", str(wd), "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "this run writes about" in out and "on disk," in out and "(estimate)" in out


# ------------------------------------------------ random sizes: fits its estimate or refused ----
def _bytes_below(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


#: free space as a multiple of what the check asks for (not within 10 % of the boundary)
_FREE = st.floats(0.2, 0.9) | st.floats(1.1, 3.0)


@pytest.mark.slow
@settings(max_examples=10, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(stop=st.floats(5.0, 25.0), h=st.sampled_from([0.05, 0.1, 0.2]),
       m=st.sampled_from([1, 2, 3]), rates=st.lists(st.sampled_from([0.2, 0.5, 1.0, 5.0]),
                                                      min_size=4, max_size=4),
       save=st.sampled_from([0, 1]), free_factor=_FREE, smooth=st.sampled_from([0, 1]),
       est_free=_FREE)
def test_random_runs_fit_their_estimate_or_are_refused_before_writing(base, tmp_path_factory,
                                                                      stop, h, m, rates, save,
                                                                      free_factor, smooth,
                                                                      est_free):
    """navlab-sim, then navlab-est, with random sizes, rates and free space: each either writes
    within +-50 % of its estimate or is refused before it writes anything."""
    from navlab.core.log import RunLog
    from navlab.sensors.configs import load_simulator_configs
    from navlab.simulator.run import run_simulator
    from navlab.simulator.size import estimate_run
    from navlab.simulator.trajectory import grid_steps
    wd = copy_workdir(base, tmp_path_factory.mktemp("hyp") / "wd")
    import shutil
    shutil.rmtree(wd / "data")
    set_ini(wd / "simulator.ini", sim_stoptime=stop, h=h, save_sim_data_to_files=save)
    set_ini(wd / "IMU_sim.ini", h_IMU=round(m * h, 10))
    for s, r in zip(("posm", "depthm", "DVL", "cmps"), rates):
        set_ini(wd / f"{s}_sim.ini", **{f"h_{s}": r})
    n = grid_steps(0.0, stop, h)
    est = estimate_run(wd, load_simulator_configs(wd), n, m)
    free = est.disk_bytes * (1 + space.SPACE_MARGIN) * free_factor
    real = space.free_bytes
    space.free_bytes = lambda folder: int(free)
    try:
        with RunLog(None, quiet=True):
            try:
                run_simulator(wd, quiet=True, plot=False)
                refused = None
            except space.NoRoomError as exc:
                refused = exc
    finally:
        space.free_bytes = real
    if refused is not None:                      # refused: only if it would not fit, nothing
        assert save == 1 and free_factor < 1     # written
        assert not (wd / "data").exists() and not list(wd.glob(".data.*"))
        assert "writes about" in str(refused)
        return
    assert save == 0 or free_factor >= 1
    if save == 0:
        assert est.disk_bytes == 0 and not (wd / "data").exists()
        return
    got = _bytes_below(wd / "data")
    assert 0.5 * est.disk_bytes <= got <= 1.5 * est.disk_bytes, (got, est)
    _estimate_then_run_est(wd, smooth, est_free)


def _estimate_then_run_est(wd: Path, smooth: int, free_factor: float) -> None:
    from navlab.estimator import size as es
    from navlab.estimator.run import run_estimator
    set_ini(wd / "estimator.ini", make_smoothed_estimates=smooth)
    seen = []
    real_estimate, real_free = es.estimate_est_run, space.free_bytes

    def estimate(*a):
        seen.append(real_estimate(*a))
        return seen[-1]
    es.estimate_est_run = estimate
    space.free_bytes = lambda folder: int(seen[-1].disk_bytes * (1 + space.SPACE_MARGIN)
                                          * free_factor) if seen else real_free(folder)
    store = wd / "data" / "results" / "est"
    try:
        run_estimator(wd, quiet=True, plot=False)
        refused = None
    except space.NoRoomError as exc:
        refused = exc
    finally:
        es.estimate_est_run, space.free_bytes = real_estimate, real_free
    assert (refused is not None) == (free_factor < 1), refused
    if refused is not None:
        assert not store.exists() and "writes about" in str(refused)
        return
    got = _bytes_below(store)
    assert 0.5 * seen[-1].disk_bytes <= got <= 1.5 * seen[-1].disk_bytes, (got, seen[-1])
