"""examples/survey_planning/run_example.py end to end on a short version (6 min, 1 seed, one
surfacing interval): the studies run through navlab-batch, the decision table and the figure
are written, and a second call skips every run and writes the same table from the same seeds."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "survey_planning"


def _module():
    spec = importlib.util.spec_from_file_location("survey_planning_example",
                                                  EXAMPLE / "run_example.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_the_example_runs_and_reproduces_its_table(tmp_path, capsys):
    mod = _module()
    argv = ["--work", str(tmp_path / "work"), "--out", str(tmp_path), "--hours", "0.1",
            "--seeds", "1", "--intervals", "3", "--jobs", "1"]
    assert mod.main(argv) == 0
    first = (tmp_path / "decision_table.csv").read_text()
    assert first.count("\n") == 3                   # header + two DVL grades
    assert (tmp_path / "figures" / "error_growth.png").stat().st_size > 10000
    assert "2 run(s) done, 0 skipped" in capsys.readouterr().out
    assert mod.main(argv) == 0
    assert "0 run(s) done, 2 skipped" in capsys.readouterr().out
    assert (tmp_path / "decision_table.csv").read_text() == first
    log = (tmp_path / "work" / "surface_003" / "runs" / "case000" / "1" /
           "simulator_log.txt").read_text()
    assert "trajectory: mission.ini (mission plan" in log
