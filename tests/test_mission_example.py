"""examples/survey_planning/run_example.py end to end on a short version (6 min, 1 seed, one
surfacing interval, without and with the transponder): the studies run through navlab-batch,
the decision table and the figure are written, the transponder option's runs simulate and use
the ranges, and a second call skips every run and writes the same table from the same seeds."""

from __future__ import annotations

import importlib.util
import re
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
    lines = first.splitlines()
    assert len(lines) == 5                          # header + 2 DVL grades x 2 transponder options
    assert lines[0].startswith("DVL,surface_every_min,transponder,seeds,")
    assert [ln.split(",")[2] for ln in lines[1:]] == ["none", "none", "centre", "centre"]
    assert (tmp_path / "figures" / "error_growth.png").stat().st_size > 10000
    out = capsys.readouterr().out
    assert out.count("2 run(s) done, 0 skipped") == 2
    assert mod.main(argv) == 0
    assert capsys.readouterr().out.count("0 run(s) done, 2 skipped") == 2
    assert (tmp_path / "decision_table.csv").read_text() == first
    work = tmp_path / "work"
    log = (work / "surface_003" / "runs" / "case000" / "1" / "simulator_log.txt").read_text()
    assert "trajectory: mission.ini (mission plan" in log
    assert "LBL" not in log.split("measurements:")[1].splitlines()[0]
    run = work / "surface_003_transponder" / "runs" / "case001" / "1"
    sim_log = (run / "simulator_log.txt").read_text()
    assert "mission: wrote LBL_transponders.txt (1 transponders)" in sim_log
    assert "mission: LBL available at 73 of 73 times (range)" in sim_log   # 6 min, every 5 s
    est_log = (run / "estimator_log.txt").read_text()
    assert "sensors: depthm, DVL, cmps, LBL" in est_log
    used = re.search(r"measurements used \{[^}]*'LBL': (\d+)", est_log)
    assert used and 50 <= int(used.group(1)) <= 73          # 10 % lost, a few gated
