"""Results that belong to their data (navlab.core.lineage, docs/guarantees.md): the estimator's
store records the simulation run and a fingerprint of data/; navlab-plot, navlab-export and
navlab-batch's scoring refuse a store computed from other data (one line, exit 2) unless
--stale; plus the smaller promises of issue 23: a refused scheduler fails at once, a late Ctrl-C
exits 130, log lines never mix, hints quote their paths."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from navlab import cli
from navlab.core import lineage
from reliability_helpers import copy_workdir, set_ini, simulated, snapshot


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return simulated(tmp_path_factory.mktemp("lineage") / "wd")


@pytest.fixture
def wd(base, tmp_path):
    return copy_workdir(base, tmp_path / "wd")


def _one_error_line(err: str, prog: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith(f"{prog}: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_store_records_the_run_and_the_data_fingerprint(wd):
    from navlab.core.results import load_results
    from navlab.core.staging import read_marker
    rec = load_results(wd).meta["lineage"]
    assert rec["data_run_id"] == read_marker(wd / "data")["run_id"]
    assert rec == lineage.data_lineage(wd)
    assert "IMU_tv.txt" in rec["files"] and "navlab_run.json" not in rec["files"]


def test_new_simulation_makes_the_estimate_stale_plot_and_export_refuse_stale_passes(
        wd, tmp_path, capsys):
    from navlab.core.staging import read_marker
    old_run = read_marker(wd / "data")["run_id"]
    set_ini(wd / "simulator.ini", yaw_deg=0)
    assert cli.main_sim(["-C", str(wd), "--no-plot"]) == 0
    new_run = read_marker(wd / "data")["run_id"]
    out = capsys.readouterr().out
    assert "results/est" in out and "stale now" in out and old_run in out
    est_before = snapshot(wd / "data" / "results" / "est")
    figs = tmp_path / "figs"
    assert cli.main_plot(["-C", str(wd), "-q", "--save", str(figs), "--all"]) == 2
    line = _one_error_line(capsys.readouterr().err, "navlab-plot")
    assert (f"data/results/est was computed from simulation run {old_run}; data/ now holds run "
            f"{new_run}: run navlab-est, or pass --stale to use it anyway") in line
    assert not figs.exists()
    assert cli.main_export(["-C", str(wd), "-q"]) == 2
    assert "pass --stale" in _one_error_line(capsys.readouterr().err, "navlab-export")
    assert not (wd / "position_smooth.txt").exists()
    # --stale: used anyway, with a warning, and the lineage files say so
    assert cli.main_export(["-C", str(wd), "-q", "--stale"]) == 0
    assert "used anyway (--stale)" in capsys.readouterr().err
    rec = json.loads((wd / lineage.EXPORT_LINEAGE_FILE).read_text())
    assert rec["stale"] and rec["store_lineage"]["data_run_id"] == old_run
    assert rec["lineage"]["data_run_id"] == new_run and "position_smooth.txt" in rec["files"]
    assert cli.main_plot(["-C", str(wd), "-q", "--save", str(figs), "--select", "1", "1",
                          "-j", "1", "--stale"]) == 0
    assert json.loads((figs / lineage.LINEAGE_FILE).read_text())["stale"] is True
    assert snapshot(wd / "data" / "results" / "est") == est_before       # refusals changed nothing
    # navlab-est makes it current again
    assert cli.main_est(["-C", str(wd), "-q", "--no-plot"]) == 0
    capsys.readouterr()
    assert cli.main_export(["-C", str(wd), "-q"]) == 0
    assert "WARNING" not in capsys.readouterr().err


def test_data_files_changed_without_a_simulation_are_named(wd, capsys):
    """navlab-preproc drops data/'s marker; then the fingerprint alone decides."""
    from navlab.core.staging import drop_marker, read_marker
    run = read_marker(wd / "data")["run_id"]
    drop_marker(wd / "data")
    assert cli.main_export(["-C", str(wd), "-q"]) == 0          # the same files: it belongs
    p = wd / "data" / "posm_tv.txt"
    p.write_text(p.read_text().replace("5", "6", 1))
    capsys.readouterr()
    assert cli.main_export(["-C", str(wd), "-q"]) == 2
    line = _one_error_line(capsys.readouterr().err, "navlab-export")
    assert line.endswith(f"data/results/est was computed from simulation run {run}; data/ "
                         "files changed since: posm_tv.txt: run navlab-est, or pass --stale to "
                         "use it anyway")


def test_deleted_data_files_do_not_make_the_store_stale(wd, capsys):
    """navlab-batch keeps a run's stores but deletes its text files: plotting it still works."""
    for name in ("true_position.txt", "sav_delta_v_acc_m.txt"):
        (wd / "data" / name).unlink()
    assert lineage.compare(lineage.store_lineage(wd), lineage.data_lineage(wd), "x") is None
    (wd / "data" / "extra_tv.txt").write_text("0\n")        # a new file: other data
    assert "files changed since: extra_tv.txt" in lineage.compare(
        lineage.store_lineage(wd), lineage.data_lineage(wd), "x")


def test_copied_workdir_keeps_its_lineage(wd, tmp_path, capsys):
    """File times are not part of the fingerprint: cp -r (new times) still belongs."""
    dst = tmp_path / "copy"
    shutil.copytree(wd, dst, copy_function=shutil.copyfile)
    assert cli.main_export(["-C", str(dst), "-q"]) == 0
    assert "WARNING" not in capsys.readouterr().err


def test_store_without_lineage_warns_not_refuses(wd, capsys):
    idx = wd / "data" / "results" / "est" / "index.json"
    index = json.loads(idx.read_text())
    del index["meta"]["lineage"]
    idx.write_text(json.dumps(index))
    assert cli.main_export(["-C", str(wd), "-q"]) == 0
    assert "records no lineage (written by an older navlab)" in capsys.readouterr().err


def test_batch_scoring_refuses_an_estimate_of_other_data(wd):
    """The worker checks the lineage before it scores (navlab.batch.worker)."""
    from navlab.core.lineage import StaleResultsError, check_lineage
    set_ini(wd / "simulator.ini", yaw_deg=0)
    from navlab.simulator.run import run_simulator
    run_simulator(wd, quiet=True, plot=False)
    with pytest.raises(StaleResultsError, match="run navlab-est"):
        check_lineage(wd, "est")
    src = Path(__file__).parent.parent / "navlab" / "batch" / "worker.py"
    assert 'check_lineage(stage, "est")' in src.read_text()


# ------------------------------------------------------------------- the smaller points ----
def _closed_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def test_refused_scheduler_fails_at_once_with_one_line(tmp_path, capsys, monkeypatch):
    from batch_helpers import base_workdir
    from navlab.batch import execute
    base = base_workdir(tmp_path / "study")
    calls = []
    monkeypatch.setattr(execute, "_dask", lambda: calls.append(1))    # never reached
    port = _closed_port()
    code = cli.main_batch([str(base / "study.ini"), "--scheduler", f"tcp://127.0.0.1:{port}",
                           "--connect-timeout", "5"])
    assert code == 2 and not calls
    line = _one_error_line(capsys.readouterr().err, "navlab-batch")
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}: Connection refused" in line
    assert not (base / "runs").exists()
    assert cli.main_batch([str(base / "study.ini"), "--scheduler", "tcp://127.0.0.1:1",
                           "--connect-timeout", "0"]) == 2
    assert "--connect-timeout must be positive" in capsys.readouterr().err


def test_late_ctrl_c_exits_130_and_says_interrupted(tmp_path):
    """A SIGINT after the command's last line (while the process ends) gives 130, no traceback."""
    code = ("import os, signal, sys\n"
            "from navlab import cli\n"
            f"sys.argv = ['navlab-new', 'sim', {str(tmp_path / 'new')!r}, '-q']\n"
            "rc = cli.main_new()\n"
            "os.kill(os.getpid(), signal.SIGINT)\n"
            "sys.exit(rc)\n")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parent.parent))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=120)
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert p.stderr.strip() == "navlab-new: interrupted"
    assert (tmp_path / "new" / "simulator.ini").is_file()


def test_two_logs_writing_at_once_never_mix_their_lines(tmp_path):
    from navlab.core.log import RunLog
    path = tmp_path / "estimator_log.txt"
    lines = {c: c * 200_000 for c in "ab"}          # far beyond any buffer of a text file
    barrier = threading.Barrier(2)

    def writer(c):
        with RunLog(path, quiet=True, title=c) as log:
            barrier.wait()
            for _ in range(20):
                log.info(lines[c])
    threads = [threading.Thread(target=writer, args=(c,)) for c in "ab"]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    got = path.read_text().splitlines()
    body = [ln for ln in got if not ln.startswith("=====")]
    assert len(body) == 40 and set(body) == set(lines.values())


def test_plot_later_hint_quotes_a_path_with_spaces(tmp_path):
    import shlex
    from navlab.core.log import RunLog
    from navlab.plot.menu import open_plot_menu_after_run
    wd = tmp_path / "my run (1)"
    with RunLog(None, quiet=True) as log:
        open_plot_menu_after_run(wd, 1, False, log)
    hint = log.lines[-1]
    assert hint.startswith(f"plot later with: navlab-plot -C {shlex.quote(str(wd))}  (")
    assert shlex.split(hint.split(": ", 1)[1].split("  (")[0])[2] == str(wd)


def test_sigint_handler_is_left_alone_in_process(tmp_path):
    """Tests and scripts pass argv: the late-Ctrl-C handler is only for console scripts."""
    before = signal.getsignal(signal.SIGINT)
    assert cli.main_new(["sim", str(tmp_path / "n"), "-q"]) == 0
    assert signal.getsignal(signal.SIGINT) is before
