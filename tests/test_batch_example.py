"""examples/dvl_trade_study runs as its README says: better DVL, smaller error; the filter's
ANEES inside the chi-square bounds; and the committed tables are what the code gives (to
1e-6: regenerate them with ``navlab-batch study.ini`` there when the estimator changes)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest

from navlab.batch.runner import run_study
from navlab.batch.tables import read_csv

EXAMPLE = Path(__file__).parents[1] / "examples" / "dvl_trade_study"


@pytest.mark.slow
def test_the_dvl_trade_study_example(tmp_path):
    wd = tmp_path / "dvl"
    shutil.copytree(EXAMPLE, wd, ignore=shutil.ignore_patterns(
        "runs", "figures", "study_*.csv", "batch_log.txt", "README.md"))
    res = run_study(wd / "study.ini", jobs=2, quiet=True)
    assert (res.n_runs, res.n_failed) == (30, 0)
    summary = read_csv(res.summary_csv)
    grades = [float(r["DVL_sim.ini:std_w_DVL_x"]) for r in summary]
    assert grades == sorted(grades) and len(grades) == 3
    for q in ("h_rms_m", "h_final_m", "h_std_mean_m", "vel_rms_m_s", "pitch_rms_deg"):
        v = [float(r[q]) for r in summary]
        assert v[0] < v[1] < v[2], (q, v)                   # better DVL, smaller error
    for r in summary:
        assert r["anees_pos_inside"] == "True" and r["anees_att_inside"] == "True", r
    # the committed tables
    for name in ("study_results.csv", "study_summary.csv"):
        new, old = read_csv(wd / name), read_csv(EXAMPLE / name)
        assert [list(r) for r in new] == [list(r) for r in old]
        for a, b in zip(new, old):
            for k in a:
                if k.startswith("wall_s"):
                    continue
                try:
                    x, y = float(a[k]), float(b[k])
                except ValueError:
                    assert a[k] == b[k], (name, k)
                    continue
                assert (math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, rel=1e-6), \
                    (name, a["case"], k, x, y)
