"""navlab-est around the filter: the stale-sensor warning (guide 4.1.2), the copies of the inputs
used stored with the results, the forward-pass progress bar, and the test files the estimator's
docstrings cite."""

from __future__ import annotations

import hashlib
import io
import re
import shutil
import sys
from pathlib import Path

import pytest

from kf_helpers import example_workdir, set_key

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def short_example(tmp_path_factory):
    """The guide's example shortened to 30 s, simulated once (all sensors)."""
    from navlab.simulator.run import run_simulator
    wd = example_workdir(tmp_path_factory.mktemp("io") / "wd")
    set_key(wd / "Simulator.ini", "sim_stoptime", 30)
    set_key(wd / "Simulator.ini", "skip_simulation_plot", 1)
    set_key(wd / "Estimator.ini", "skip_estimation_plot", 1)
    run_simulator(wd, quiet=True, plot=False)
    return wd


def _copy(src, tmp_path):
    wd = tmp_path / "wd"
    shutil.copytree(src, wd)
    return wd


def _run(wd, quiet=True):
    from navlab.estimator.run import run_estimator
    return run_estimator(wd, quiet=quiet, plot=False)


def _stale_warnings(res):
    return [w for w in res.warnings if "4.1.2" in w]


def test_no_stale_warning_for_files_of_the_last_simulator_run(short_example, tmp_path):
    wd = _copy(short_example, tmp_path)
    res = _run(wd)
    assert _stale_warnings(res) == [], res.warnings
    log = (wd / "estimator_log.txt").read_text()
    for s in ("posm", "depthm", "DVL", "cmps"):
        assert re.search(rf"^using {s}: {s}_tv.txt", log, re.M), s      # info lines stay


def test_stale_warning_names_the_sensor_the_simulator_disabled(short_example, tmp_path):
    from navlab.simulator.run import run_simulator
    wd = _copy(short_example, tmp_path)
    set_key(wd / "Simulator.ini", "posm_available", 0)
    run_simulator(wd, quiet=True, plot=False)          # posm files of the first run stay
    res = _run(wd)
    stale = _stale_warnings(res)
    assert len(stale) == 1 and stale[0].startswith("posm:") and "posm_available = 0" in stale[0]
    assert "posm" in res.summary["sensors_used"]       # still used, as the guide says


def test_stale_warning_for_files_older_than_the_run(short_example, tmp_path):
    import os
    wd = _copy(short_example, tmp_path)
    old = (wd / "data" / "DVL_tv.txt").stat().st_mtime - 3600
    os.utime(wd / "data" / "DVL_tv.txt", (old, old))
    stale = _stale_warnings(_run(wd))
    assert len(stale) == 1 and stale[0].startswith("DVL:") and "older" in stale[0]


def test_real_data_gives_no_stale_warning(short_example, tmp_path):
    wd = _copy(short_example, tmp_path)
    shutil.rmtree(wd / "data" / "results" / "sim")
    shutil.rmtree(wd / "data" / "sim_ini_used")
    assert _stale_warnings(_run(wd)) == []


def test_inputs_used_are_stored_with_the_results(short_example, tmp_path):
    from navlab.core.results import load_results
    wd = _copy(short_example, tmp_path)
    (wd / "ZUPT_intervals.txt").write_text("100 110\n")        # outside the run: read, no effect
    res = _run(wd)
    ini = wd / "data" / "results" / "est" / "ini"
    names = sorted(p.name for p in ini.iterdir())
    assert names == sorted(["Estimator.ini", "cov_matrix.ini", "initial_P_KF_u.txt",
                            "ZUPT_intervals.txt"])
    meta = load_results(wd, "est").meta["inputs_used"]
    for name in names:
        data = (ini / name).read_bytes()
        assert data == (wd / name).read_bytes()
        assert meta[name]["sha256"] == hashlib.sha256(data).hexdigest()
    # a later run replaces the copies with the store; nothing is left beside the store
    (wd / "ZUPT_intervals.txt").unlink()
    set_key(wd / "Estimator.ini", "n_of_k_KF_per_reset", 1)
    _run(wd)
    assert sorted(p.name for p in ini.iterdir()) == sorted(["Estimator.ini", "cov_matrix.ini",
                                                           "initial_P_KF_u.txt"])
    assert (ini / "Estimator.ini").read_bytes() == (wd / "Estimator.ini").read_bytes()
    assert re.search(rb"(?m)^n_of_k_KF_per_reset\s*=\s*1\b", (ini / "Estimator.ini").read_bytes())
    assert [p.name for p in ini.parent.parent.iterdir() if p.name.startswith(".")] == []
    assert res.store is not None


class _FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar_on_a_terminal_only(short_example, tmp_path, monkeypatch, capsys):
    import navlab.estimator.run as run
    wd = _copy(short_example, tmp_path)
    _run(wd, quiet=False)
    assert "navlab-est KF" not in capsys.readouterr().err     # stderr is not a terminal here
    fake = _FakeTTY()
    monkeypatch.setattr(sys, "stderr", fake)
    monkeypatch.setattr(run, "PROGRESS_DELAY_S", 0.0)
    _run(wd, quiet=True)
    assert "navlab-est KF" not in fake.getvalue()              # quiet: no bar
    res = _run(wd, quiet=False)
    out = fake.getvalue()
    assert "navlab-est KF" in out and f"/{res.summary['n_KF_steps']} " in out


def test_cited_test_files_exist():
    """Every tests/*.py a docstring of the estimator (or its doc page) cites exists."""
    cited = set()
    for src in list((ROOT / "navlab" / "estimator").glob("*.py")) + [ROOT / "docs" / "estimator.md"]:
        cited |= set(re.findall(r"tests/(test_\w+\.py)", src.read_text()))
    assert cited, "no citations found"
    missing = sorted(c for c in cited if not (ROOT / "tests" / c).is_file())
    assert missing == []
