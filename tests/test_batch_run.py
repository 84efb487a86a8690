"""navlab-batch end to end: the same rows serially, in a process pool and on a real Dask
LocalCluster; failing runs recorded; killed batches completed; stale cases; what is kept."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from batch_helpers import base_workdir, rows_without_wall
from navlab.batch.runner import run_study
from navlab.batch.tables import NOT_FINISHED, read_csv
from navlab.cli import main_batch
from navlab.core.errors import ConfigError


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("runs", "study_*.csv"))
    return dst


@pytest.mark.slow
def test_serial_pool_and_dask_give_identical_rows(tmp_path):
    base = base_workdir(tmp_path / "serial")
    res = run_study(base / "study.ini", jobs=1, quiet=True)
    assert (res.n_runs, res.n_run, res.n_failed) == (4, 4, 0)
    serial = rows_without_wall(res.results_csv)
    assert [r["status"] for r in serial] == ["ok"] * 4
    assert [(r["case"], r["DVL_sim.ini:std_w_DVL_x"], r["seed"]) for r in serial] == [
        ("case000", "0.003", "1"), ("case000", "0.003", "2"),
        ("case001", "0.012", "1"), ("case001", "0.012", "2")]
    pool = run_study(_copy(base, tmp_path / "pool") / "study.ini", jobs=2, quiet=True,
                     scratch=None)                          # built in place under runs/
    assert rows_without_wall(pool.results_csv) == serial
    dask = run_study(_copy(base, tmp_path / "dask") / "study.ini", dask_local=2, quiet=True)
    assert rows_without_wall(dask.results_csv) == serial
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    built = run_study(_copy(base, tmp_path / "scratch_pool") / "study.ini", jobs=2, quiet=True,
                      scratch=scratch)
    assert rows_without_wall(built.results_csv) == serial
    assert list(scratch.iterdir()) == []                    # nothing left behind
    # an existing cluster (--scheduler ADDRESS) without a shared file system
    import distributed
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None,     # and the scheduler's HTTP server
                                  scheduler_kwargs={"dashboard_address": ":0"}) as cluster:
        nofs = run_study(_copy(base, tmp_path / "nofs") / "study.ini",
                         scheduler=cluster.scheduler_address, shared_fs=False, quiet=True)
    assert rows_without_wall(nofs.results_csv) == serial
    # the runs sent back are ordinary working directories with both results stores
    run = tmp_path / "nofs" / "runs" / "case001" / "2"
    assert (run / "data" / "results" / "est" / "index.json").is_file()
    assert (run / "data" / "results" / "sim" / "index.json").is_file()
    assert (run / "estimator_log.txt").is_file() and (run / "batch_log.txt").is_file()
    # each ran where it should: here, in two pool processes, in two Dask worker processes
    here = f":{os.getpid()}"
    workers = {name: {json.loads(p.read_text())["worker"]
                      for p in (tmp_path / name / "runs").glob("*/*/batch_result.json")}
               for name in ("serial", "pool", "dask", "nofs")}
    assert workers["serial"] == {next(iter(workers["serial"]))} and \
        next(iter(workers["serial"])).endswith(here)
    for name in ("pool", "dask", "nofs"):
        assert 1 <= len(workers[name]) <= 2 and not any(w.endswith(here) for w in workers[name])
    summary = read_csv(res.summary_csv)
    assert [r["n_ok"] for r in summary] == ["2", "2"]
    for r in summary:
        assert float(r["anees_pos_lo"]) < float(r["anees_pos_hi"])
        assert r["anees_pos_inside"] in ("True", "False")
        assert r["h_rms_m@10-20"] != ""


def test_bad_value_is_reported_and_the_others_finish(tmp_path, capsys):
    study = ("vary simulator.ini:sim_stoptime = 20 -5\n"
             "vary DVL_sim.ini:h_DVL = 1 0.01\n"
             "seeds = 1\n")
    base = base_workdir(tmp_path / "b", study=study)
    code = main_batch([str(base / "study.ini"), "-j", "1", "-q"])
    assert code == 0
    rows = read_csv(base / "study_results.csv")
    by_case = {(r["simulator.ini:sim_stoptime"], r["DVL_sim.ini:h_DVL"]): r for r in rows}
    assert by_case[("20", "1")]["status"] == "ok"
    assert float(by_case[("20", "1")]["h_rms_m"]) > 0
    bad_stop = by_case[("-5", "1")]["status"]
    assert bad_stop.startswith("error: simulator.ini:") and "sim_stoptime" in bad_stop
    assert "later than sim_starttime" in bad_stop and "\n" not in bad_stop
    assert str(tmp_path) not in bad_stop                   # relative to the run folder
    bad_h = by_case[("20", "0.01")]["status"]
    assert bad_h.startswith("error: DVL_sim.ini:") and "h_DVL" in bad_h
    assert by_case[("20", "1")]["h_rms_m"] and not by_case[("20", "0.01")]["h_rms_m"]
    assert "3 run(s) failed" in capsys.readouterr().err
    # the failed run's folder holds its log with the traceback
    failed = next(r for r in rows if r["status"] == bad_h)
    log = (base / "runs" / failed["case"] / "1" / "batch_log.txt").read_text()
    assert "Traceback" in log and "h_DVL" in log
    # failed runs are finished: skipped on a re-run unless asked to retry
    again = run_study(base / "study.ini", jobs=1, quiet=True)
    assert (again.n_skipped, again.n_run) == (4, 0)
    retry = run_study(base / "study.ini", jobs=1, quiet=True, retry_failed=True)
    assert (retry.n_skipped, retry.n_run, retry.n_failed) == (1, 3, 3)


def _results(base: Path) -> dict:
    out = {}
    for p in (base / "runs").glob("*/*/batch_result.json"):
        if p.parent.name.startswith("."):       # a run being copied into place
            continue
        st = p.stat()
        out[(p.parent.parent.name, p.parent.name)] = (st.st_ino, st.st_mtime_ns)
    return out


@pytest.mark.parametrize("sig, jobs", [(signal.SIGKILL, 1), (signal.SIGINT, 1),
                                       (signal.SIGKILL, 2), (signal.SIGINT, 2)])
def test_killed_batch_is_completed_by_a_rerun(tmp_path, sig, jobs):
    # every run sleeps 0.6 s in trajrate.py's import: 6 runs last >= 3.6 s
    study = "vary DVL_sim.ini:std_w_DVL_x = 3e-3 6e-3 1.2e-2\nseeds = 2\n"
    base = base_workdir(tmp_path / "k", stop=20, study=study,
                        trajrate_extra="import time\ntime.sleep(0.6)")
    # a scratch folder of this test's own: the shared tmpfs may hold other sessions' runs
    scratch_dir = tmp_path / "scratch"
    scratch_dir.mkdir()
    cmd = [sys.executable, "-c", "import sys; from navlab.cli import main_batch; "
           "sys.exit(main_batch())", str(base / "study.ini"), "-j", str(jobs), "-q",
           "--scratch", str(scratch_dir)]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while len(_results(base)) < 2 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    os.killpg(proc.pid, sig)
    out, err = proc.communicate(timeout=60)
    for _ in range(500):                       # the pool's workers die too (bounded wait)
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.02)
    done = _results(base)
    assert 2 <= len(done) < 6, (len(done), err)
    if sig == signal.SIGINT:
        assert proc.returncode == 130, err
        assert b"interrupted" in err
        rows = read_csv(base / "study_results.csv")        # written for what finished
        assert sum(r["status"] == "ok" for r in rows) == len(done)
        assert sum(r["status"] == NOT_FINISHED for r in rows) == 6 - len(done)
    res = run_study(base / "study.ini", jobs=1, quiet=True, scratch=scratch_dir)
    assert (res.n_skipped, res.n_run, res.n_failed) == (len(done), 6 - len(done), 0)
    after = _results(base)
    assert len(after) == 6
    assert all(after[k] == v for k, v in done.items())      # finished runs untouched
    assert not list((base / "runs").glob("*/.*"))           # no partial folder left
    assert list(scratch_dir.iterdir()) == []                # the re-run removed the orphans
    rows = read_csv(base / "study_results.csv")
    assert [r["status"] for r in rows] == ["ok"] * 6


def test_changed_value_makes_only_its_cases_stale(tmp_path):
    study = ("vary DVL_sim.ini:std_w_DVL_x = 3e-3 1.2e-2\n"
             "vary posm_sim.ini:h_posm = 5 10\nseeds = 1\nkeep = none\n")
    base = base_workdir(tmp_path / "s", stop=12, study=study)
    first = run_study(base / "study.ini", jobs=1, quiet=True)
    assert first.n_run == 4
    before = _results(base)
    (base / "study.ini").write_text(study.replace("h_posm = 5 10", "h_posm = 5 2"))
    (base / "notes.txt").write_text("not an input\n")          # does not make anything stale
    res = run_study(base / "study.ini", jobs=1, quiet=True)
    # full grid, first vary line slowest: case001 and case003 use h_posm's second value
    assert res.stale == {"case001": "posm_sim.ini:h_posm 10 -> 2",
                         "case003": "posm_sim.ini:h_posm 10 -> 2"}
    assert (res.n_skipped, res.n_run) == (2, 2)
    after = _results(base)
    assert after[("case000", "1")] == before[("case000", "1")]
    assert after[("case001", "1")] != before[("case001", "1")]
    log = (base / "batch_log.txt").read_text()
    assert "case001: posm_sim.ini:h_posm 10 -> 2" in log
    # a change in a base ini file makes every case stale and names the file
    est = base / "estimator.ini"
    est.write_text(est.read_text() + "\n% a comment\n")
    res = run_study(base / "study.ini", jobs=1, quiet=True)
    assert res.n_run == 4 and all("estimator.ini" in why for why in res.stale.values())
    # keep = none: only the ini files, logs and the result record
    run = base / "runs" / "case000" / "1"
    assert not (run / "data").exists()
    rec = json.loads((run / "batch_result.json").read_text())
    assert rec["status"] == "ok" and rec["metrics"]["h_rms_m"] > 0


def test_keep_results_deletes_the_measurement_files_only(tmp_path):
    from navlab.core.results import load_results
    base = base_workdir(tmp_path / "r", stop=12,
                        study="vary DVL_sim.ini:std_w_DVL_x = 3e-3\nseeds = 1\n")
    run_study(base / "study.ini", jobs=1, quiet=True)
    run = base / "runs" / "case000" / "1"
    data = sorted(p.name for p in (run / "data").iterdir())
    assert data == ["navlab_run.json", "results", "sim_ini_used", "start_time.txt"]
    assert "sav_P_pos_KF_u" in load_results(run, "est")
    assert "n_EB_E" in load_results(run, "sim")
    from navlab.core.ini import read_ini
    ini = read_ini(run / "DVL_sim.ini")
    assert ini["std_w_DVL_x"] == 0.003 and ini["std_w_DVL_y"] == 6e-3    # not linked here
    assert ini.entries["std_w_DVL_x"].comment.startswith("m/s")         # comment kept
    assert read_ini(run / "simulator.ini")["random_seed"] == 1


@pytest.mark.parametrize("args, text", [
    (["--no-shared-fs"], "--no-shared-fs needs --scheduler or --dask-local"),
    (["-j", "0"], "-j must be at least 1"),
    (["--dask-local", "2", "--scheduler", "tcp://127.0.0.1:1"], "not both"),
    (["--scratch", "/nonexistent/scratch"], "the scratch folder does not exist"),
])
def test_bad_options_are_one_line_errors(tmp_path, capsys, args, text):
    base = base_workdir(tmp_path / "o", study="seeds = 1\n")
    assert main_batch([str(base / "study.ini"), "-q", *args]) == 2
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1
    assert not (base / "runs").exists()


def test_a_study_outside_a_simulation_working_directory_is_refused(tmp_path):
    (tmp_path / "study.ini").write_text("seeds = 2\n")
    with pytest.raises(ConfigError, match="has no simulator.ini"):
        run_study(tmp_path / "study.ini", jobs=1, quiet=True)
    assert not (tmp_path / "runs").exists()


def test_mistyped_key_is_refused_before_any_run(tmp_path, capsys):
    study = ("seeds = 2\n"
             "vary DVL_sim.ini:std_w_DVL_x = 3e-3 6e-3\n"
             "vary DVL_sim.ini:std_w_DLV_y = 3e-3 6e-3\n")
    base = base_workdir(tmp_path / "m", study=study)
    code = main_batch([str(base / "study.ini"), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert f"{base / 'study.ini'}:3:" in err and "DVL_sim.ini:std_w_DLV_y" in err
    assert "did you mean 'DVL_sim.ini:std_w_DVL_y'" in err
    assert not (base / "runs").exists() and not (base / "study_results.csv").exists()


@pytest.mark.slow
def test_plot_writes_every_figure_and_refuses_stale_tables(tmp_path):
    from navlab.batch.plot import plot_study
    study = ("vary DVL_sim.ini:std_w_DVL_x = 3e-3 1.2e-2\nvary posm_sim.ini:h_posm = 5 10\n"
             "seeds = 1\nwindow = 2 8\nestimate = smooth\nkeep = none\n")
    base = base_workdir(tmp_path / "p", stop=10, study=study)
    with pytest.raises(ConfigError, match="run 'navlab-batch study.ini' first"):
        plot_study(base / "study.ini", save=tmp_path / "figs")
    assert main_batch(["plot", str(base / "study.ini"), "--save", str(tmp_path / "f2"),
                       "-q"]) == 2
    run_study(base / "study.ini", jobs=1, quiet=True)
    written = plot_study(base / "study.ini", save=tmp_path / "figs")
    assert sorted(p.name for p in written) == sorted([
        "batch_accuracy_DVL_sim.ini_std_w_DVL_x.png", "batch_accuracy_posm_sim.ini_h_posm.png",
        "batch_anees.png", "batch_accuracy_DVL_sim.ini_std_w_DVL_x_2-8.png",
        "batch_accuracy_posm_sim.ini_h_posm_2-8.png", "batch_anees_2-8.png"])
    assert all(p.stat().st_size > 10_000 for p in written)
    (base / "study.ini").write_text(study.replace("h_posm = 5 10", "h_posm = 5 20"))
    with pytest.raises(ConfigError, match="not from the cases of study.ini"):
        plot_study(base / "study.ini", save=tmp_path / "figs")


@pytest.mark.slow
def test_keep_figures_saves_the_plot_menu_figures_and_drops_data(tmp_path):
    base = base_workdir(tmp_path / "f", stop=10,
                        study="vary DVL_sim.ini:std_w_DVL_x = 3e-3\nseeds = 1\nkeep = figures\n")
    res = run_study(base / "study.ini", jobs=1, quiet=True)
    assert res.n_failed == 0
    run = base / "runs" / "case000" / "1"
    assert not (run / "data").exists()
    names = {p.name for p in (run / "figures").glob("*.png")}
    assert {"fig26_err_position.png", "fig25_std_position.png", "fig45_summary_general.png"} \
        <= names


def test_scratch_roots_of_dead_workers_are_removed(tmp_path):
    from navlab.batch import scratch
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    (tmp_path / f"navlab-batch-{dead}-abc").mkdir()
    (tmp_path / f"navlab-batch-{os.getpid()}-def").mkdir()      # alive: kept
    (tmp_path / "navlab-batch-notapid-x").mkdir()               # not ours: kept
    assert scratch.remove_orphans(str(tmp_path)) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        f"navlab-batch-{os.getpid()}-def", "navlab-batch-notapid-x"]
    assert scratch.auto_scratch(1, tmp_path / "missing") is None
    assert scratch.auto_scratch(10 ** 9, tmp_path) is None              # not that much room


def test_a_second_batch_on_the_same_study_is_refused(tmp_path):
    import fcntl
    base = base_workdir(tmp_path / "l", stop=5,
                        study="vary DVL_sim.ini:std_w_DVL_x = 3e-3\nseeds = 1\n")
    (base / "runs").mkdir()
    with open(base / "runs" / ".navlab-batch.lock", "a+") as fh:
        fh.write("4242\n")
        fh.flush()
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)          # as a running navlab-batch
        with pytest.raises(ConfigError, match=r"another navlab-batch is running this study "
                                              r"\(pid 4242\)"):
            run_study(base / "study.ini", jobs=1, quiet=True)
    res = run_study(base / "study.ini", jobs=1, quiet=True)     # released: runs
    assert res.n_run == 1 and res.n_failed == 0


def test_a_ctrl_c_ends_the_pool_worker_instead_of_its_next_run():
    """In a pool worker an interrupted run ends the worker process (exit 130) once the run has
    cleaned up, so it cannot go on to a run queued for it; other errors stay the run's record."""
    code = ("import navlab.batch.execute as e\n"
            "def interrupted(task):\n"
            "    raise KeyboardInterrupt\n"
            "e.run_task = interrupted\n"
            "e._pool_task(None)\n"
            "print('went on')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 130 and "went on" not in out.stdout, out.stderr[-2000:]
    from navlab.batch import execute
    assert execute._pool_task.__module__ == "navlab.batch.execute"     # picklable by reference
