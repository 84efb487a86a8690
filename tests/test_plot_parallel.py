"""Figures saved in forked worker processes (navlab.plot.parallel, ``navlab-plot -j N``): the same
bytes, files and order as one after the other; the automatic number of workers; a figure's error
named and no worker left behind; warnings once; Ctrl-C leaves only complete figures."""

import matplotlib

matplotlib.use("Agg")

import dataclasses  # noqa: E402
import multiprocessing  # noqa: E402
import os  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from navlab.core.errors import DataFileError, NavlabWarning, warn  # noqa: E402
from navlab.plot import catalog, parallel  # noqa: E402
from navlab.plot.data import load_plot_data  # noqa: E402
from navlab.plot.menu import save_figures  # noqa: E402
from navlab.plot.synthetic import make_synthetic_workdir  # noqa: E402

FORK = "fork" in multiprocessing.get_all_start_methods()
needs_fork = pytest.mark.skipif(not FORK, reason="no fork start method (serial path only)")


@pytest.fixture(scope="module")
def _earlier_threads():
    """Threads that earlier tests of this pytest process left running (dask's idle offload
    pool after the batch tests): a command has none of them, so the fork check here counts only
    threads started by this module's tests."""
    return set(threading.enumerate())


@pytest.fixture(autouse=True)
def _only_our_threads(_earlier_threads, monkeypatch):
    harmless = parallel._harmless
    monkeypatch.setattr(parallel, "_harmless", lambda t: harmless(t) or t in _earlier_threads)


@pytest.fixture(scope="module")
def wd(tmp_path_factory):
    return make_synthetic_workdir(tmp_path_factory.mktemp("par") / "wd", "sim+est",
                                  duration=60.0).workdir


def _files(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _no_children():
    """No worker process of this test process is left (active_children joins the ended)."""
    deadline = time.monotonic() + 10.0
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.05)
    return not multiprocessing.active_children()


# ---- the automatic rule -------------------------------------------------------------------
def test_auto_jobs_rule():
    gb = 1e9
    assert parallel.auto_jobs(45, 0.3 * gb, cpus=2) == 2            # template / 1 h run
    assert parallel.auto_jobs(45, 0.98 * gb, cpus=2) == 1           # 24 h run: 2 x 0.98 > 1.5
    assert parallel.auto_jobs(45, 0.3 * gb, cpus=8) == 5            # the budget caps: 5 x 0.3
    assert parallel.auto_jobs(45, 0.3 * gb, cpus=8, budget_bytes=10 * gb) == 8
    assert parallel.auto_jobs(1, 0.1 * gb, cpus=8) == 1             # no more than figures
    assert parallel.auto_jobs(0, 0.1 * gb, cpus=8) == 1
    assert parallel.auto_jobs(45, 2 * gb, cpus=2) == 1              # never 0
    assert parallel.auto_jobs(45, 0.75 * gb, cpus=2) == 2           # exactly the budget fits


def test_worker_bytes_estimate_from_the_longest_time_vector(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    assert parallel.worker_bytes_estimate(tmp_path / "missing") == parallel.WORKER_BASE_BYTES
    rows = 200_000
    (data / "IMU_tv.txt").write_text("".join(f"{0.01 * k:.2f}\n" for k in range(rows)))
    (data / "DVL_tv.txt").write_text("".join(f"{k}.0\n" for k in range(100)))
    got = parallel.worker_bytes_estimate(data)
    exact = parallel.WORKER_BASE_BYTES + parallel.WORKER_BYTES_PER_ROW * rows
    assert abs(got - exact) < 0.05 * parallel.WORKER_BYTES_PER_ROW * rows
    # the 24 h run (8.64 million IMU rows) gets one worker on any machine within the budget
    assert parallel.auto_jobs(45, parallel.WORKER_BASE_BYTES
                              + parallel.WORKER_BYTES_PER_ROW * 8.64e6, cpus=2) == 1


def test_fork_is_unsafe_while_a_thread_runs(wd, tmp_path):
    stop = threading.Event()
    t = threading.Thread(target=stop.wait, name="holder", daemon=True)
    t.start()
    try:
        ok, why = parallel.fork_is_safe()
        assert not ok and "holder" in why
        data = load_plot_data(wd)
        files = save_figures(data, [1, 48], tmp_path, jobs=2)     # falls back to serial
        assert [f.name for f in files] == ["fig01_long_lat.png", "fig48_colours.png"]
        assert not multiprocessing.active_children()
    finally:
        stop.set()
        t.join(5)
    assert parallel.fork_is_safe()[0] == FORK, parallel.fork_is_safe()


# ---- the same files ---------------------------------------------------------------------------
@needs_fork
def test_parallel_bytes_equal_serial_selection(wd, tmp_path):
    data = load_plot_data(wd)
    numbers = [48, 1, 21, 3, 57]
    a = save_figures(data, numbers, tmp_path / "a", jobs=1)
    b = save_figures(load_plot_data(wd), numbers, tmp_path / "b", jobs=2)
    assert [p.name for p in a] == [p.name for p in b]
    assert [p.name for p in a][:2] == ["fig48_colours.png", "fig01_long_lat.png"]
    assert _files(tmp_path / "a") == _files(tmp_path / "b")
    assert _no_children()


class _Bar:
    """A progress bar that records its updates and how many figure files exist at each."""

    def __init__(self, folder):
        self.folder, self.updates, self.files = folder, [], []

    def update(self, k):
        self.updates.append(k)
        self.files.append(len(list(self.folder.glob("fig*.png"))))


@needs_fork
def test_the_bar_counts_finished_figures(wd, tmp_path):
    data = load_plot_data(wd)
    specs = [catalog.get(n) for n in (1, 48, 3)]
    bar = _Bar(tmp_path)
    files = parallel.save_parallel(data, specs, tmp_path, "png", 2, bar)
    assert bar.updates == [1, 1, 1] and all(f.exists() for f in files)
    assert all(n >= i + 1 for i, n in enumerate(bar.files)), bar.files   # after each file


@needs_fork
@pytest.mark.slow
def test_parallel_bytes_equal_serial_every_figure(wd, tmp_path):
    numbers = catalog.available_numbers(load_plot_data(wd))
    a = save_figures(load_plot_data(wd), numbers, tmp_path / "a", jobs=1)
    b = save_figures(load_plot_data(wd), numbers, tmp_path / "b", jobs=2)
    c = save_figures(load_plot_data(wd), numbers, tmp_path / "c", jobs=3, fmt="svg")
    d = save_figures(load_plot_data(wd), numbers, tmp_path / "d", jobs=1, fmt="svg")
    assert len(a) == len(numbers) > 30
    assert [p.name for p in a] == [p.name for p in b]
    assert _files(tmp_path / "a") == _files(tmp_path / "b")
    assert [p.name for p in c] == [p.name for p in d]
    assert _files(tmp_path / "c").keys() == _files(tmp_path / "d").keys()


# ---- errors and warnings -----------------------------------------------------------------------
def _patched(monkeypatch, number, draw):
    cat = catalog._catalog()
    monkeypatch.setitem(cat, number, dataclasses.replace(cat[number], draw=draw))


def _boom(data, fig):
    raise ZeroDivisionError("no figure today")


def _bad_file(data, fig):
    raise DataFileError("3 rows but the time vector has 4", file="data/x.txt")


@needs_fork
@pytest.mark.parametrize("jobs", [1, 2])
def test_error_names_the_figure_and_ends_the_workers(wd, tmp_path, monkeypatch, jobs):
    assert parallel.fork_is_safe() == (True, "")
    _patched(monkeypatch, 48, _boom)
    data = load_plot_data(wd)
    with pytest.raises((RuntimeError, ZeroDivisionError)) as info:
        save_figures(data, [1, 48, 2, 3, 4], tmp_path, jobs=jobs)
    text = str(info.value) + " ".join(getattr(info.value, "__notes__", []))
    assert "figure 48 (" in text and "no figure today" in text
    if jobs > 1:
        assert isinstance(info.value, RuntimeError) and "ZeroDivisionError" in text
    assert _no_children()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert "fig48_colours.png" not in {p.name for p in tmp_path.iterdir()}
    _patched(monkeypatch, 48, _bad_file)
    with pytest.raises(DataFileError, match=r"data/x.txt: figure 48 \(.*3 rows"):
        save_figures(data, [48, 1], tmp_path / "b", jobs=jobs)
    assert _no_children()


def _warns(data, fig):
    warn("figure drawn from a test", key="test")
    fig.add_subplot(1, 1, 1).plot([0, 1], [1, 0])


def _messages(data, numbers, folder, jobs):
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("default")
        save_figures(data, numbers, folder, jobs=jobs)
    return [str(w.message) for w in rec if issubclass(w.category, NavlabWarning)]


@needs_fork
def test_warnings_once_as_in_the_serial_path(tmp_path_factory, tmp_path, monkeypatch):
    sim = make_synthetic_workdir(tmp_path_factory.mktemp("par_sim") / "wd", "sim",
                                 duration=30.0).workdir
    for n in (1, 3, 4, 5):
        _patched(monkeypatch, n, _warns)
    numbers = [1, 21, 3, 4, 5, 48]                   # 21: no KF in a simulation only
    serial = _messages(load_plot_data(sim), numbers, tmp_path / "a", 1)
    par = _messages(load_plot_data(sim), numbers, tmp_path / "b", 2)
    assert serial == par
    assert sum("figure 21" in m for m in par) == 1
    assert sum("drawn from a test" in m for m in par) == 1
    assert _files(tmp_path / "a") == _files(tmp_path / "b")


def test_jobs_must_be_positive(wd, tmp_path):
    from navlab.core.errors import ConfigError
    with pytest.raises(ConfigError, match="--jobs"):
        save_figures(load_plot_data(wd), [1], tmp_path, jobs=0)


# ---- Ctrl-C ----------------------------------------------------------------------------------
def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@needs_fork
@pytest.mark.slow
@pytest.mark.parametrize("to_group", [True, False], ids=["terminal", "parent-only"])
def test_ctrl_c_ends_workers_and_leaves_complete_files(wd, tmp_path, to_group):
    """SIGINT after the first figure is written: to the whole process group (a terminal's
    Ctrl-C reaches the workers too) or to the parent only; the command must end within 20 s
    with 130 (or 2), no process of its group left, no temporary file and only whole PNGs."""
    from PIL import Image
    out = tmp_path / "figs"
    cmd = [sys.executable, "-c", "import sys; from navlab.cli import main_plot; "
           "sys.exit(main_plot(sys.argv[1:]))", "-q", "-C", str(wd), "--save", str(out),
           "--all", "-j", "2"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and proc.poll() is None:
            if out.is_dir() and any(p.suffix == ".png" for p in out.iterdir()):
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the command ended before its first figure was seen"
        if to_group:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        _, err = proc.communicate(timeout=20.0)
        assert time.monotonic() - t0 < 20.0
        assert proc.returncode in (130, 2), err.decode()
        assert "Traceback" not in err.decode(), err.decode()
        deadline = time.monotonic() + 10.0
        while _group_alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _group_alive(proc.pid), "a worker outlived the command"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
    names = sorted(p.name for p in out.iterdir())
    assert names and all(n.startswith("fig") and n.endswith(".png") for n in names), names
    for n in names:
        with Image.open(out / n) as im:
            im.load()                                 # a truncated PNG raises here
    total = len(catalog.available_numbers(load_plot_data(wd)))
    assert len(names) < total, "interrupted after every figure: the test saw nothing"
