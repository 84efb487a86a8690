"""``study_results.csv`` (one row per case and seed) and ``study_summary.csv`` (one row per
case) from the runs' records (docs/batch.md lists the columns)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from navlab.batch.metrics import (CONSISTENCY_STATS, ISSUE_COLUMNS, METRIC_NAMES, anees_bounds,
                                  consistency_name, window_name)
from navlab.core.ini import format_float

__all__ = ["RESULTS_FILE", "SUMMARY_FILE", "NOT_FINISHED", "result_columns", "summary_columns",
           "results_rows", "summary_rows", "write_csv", "read_csv", "measurements_of"]

RESULTS_FILE = "study_results.csv"
SUMMARY_FILE = "study_summary.csv"
NOT_FINISHED = "not finished"
NEES = ("nees_pos", "nees_att")
EXTRA = tuple(m for m in METRIC_NAMES if m not in ISSUE_COLUMNS)
#: the metrics averaged over the seeds in the summary (NEES becomes ANEES)
MEAN_METRICS = tuple(m for m in METRIC_NAMES if m not in NEES)


def _scored(windows) -> list[tuple[str, tuple | None]]:
    return [("", None)] + [(window_name("", w), tuple(w)) for w in windows]


def measurements_of(rows: list[dict]) -> list[str]:
    """The measurements with consistency columns (``nis_ratio_<s>``) in any row, in order of
    first appearance."""
    out = []
    pre = consistency_name("nis_ratio", "")
    for r in rows:
        for k in r:
            if k.startswith(pre) and "@" not in k and k[len(pre):] not in out:
                out.append(k[len(pre):])
    return out


def result_columns(varied: list[str], windows, measurements=()) -> list[str]:
    """case, the varied keys, seed, the issue's metrics, wall_s, status, the other metrics, the
    consistency columns of each measurement (``nis_ratio_<s>``, ``nis_share_<s>``,
    ``verdict_<s>``), then every metric per window (``name@t0-t1``)."""
    cols = ["case", *varied, "seed", *ISSUE_COLUMNS, "wall_s", "status", *EXTRA]
    cols += [consistency_name(st, s) for s in measurements for st in CONSISTENCY_STATS]
    for _, w in _scored(windows)[1:]:
        cols += [window_name(m, w) for m in METRIC_NAMES]
    return cols


def summary_columns(varied: list[str], windows, measurements=()) -> list[str]:
    """case, the varied keys, n_seeds, n_ok, then per metric its mean over the ok seeds and
    ``<name>_std``, the ANEES of position and attitude with bounds and inside flag, the mean
    wall time, per measurement the mean NIS / d and share of windows in band over the ok seeds
    and ``n_consistent_<s>`` (seeds called consistent), and the metrics per window."""
    cols = ["case", *varied, "n_seeds", "n_ok"]
    for suffix, w in _scored(windows):
        name = (lambda m: m) if w is None else (lambda m, w=w: window_name(m, w))
        for m in MEAN_METRICS:
            cols += [name(m), name(m + "_std")]
        for q in ("pos", "att"):
            cols += [name(f"anees_{q}"), name(f"anees_{q}_lo"), name(f"anees_{q}_hi"),
                     name(f"anees_{q}_inside")]
        if w is None:
            cols.append("wall_s")
            for s in measurements:
                cols += [consistency_name("nis_ratio", s), consistency_name("nis_share", s),
                         consistency_name("n_consistent", s)]
    return cols


def results_rows(cases, seeds, records: dict, windows) -> list[dict]:
    """One row per case and seed; ``records[(case_id, seed)]`` is a run's record or absent
    (status 'not finished')."""
    rows = []
    for case in cases:
        for seed in seeds:
            rec = records.get((case.case_id, seed))
            row = {"case": case.case_id, **case.values, "seed": seed}
            if rec is None:
                row["status"] = NOT_FINISHED
            else:
                row.update(rec.get("metrics", {}))
                row["wall_s"] = rec.get("wall_s")
                row["status"] = rec["status"]
            rows.append(row)
    return rows


def summary_rows(cases, rows: list[dict], windows, measurements=()) -> list[dict]:
    """One row per case from the result rows (means and sample std over the ok seeds; the
    consistency of each of ``measurements``: mean NIS / d, mean share in band, seeds called
    consistent)."""
    out = []
    for case in cases:
        mine = [r for r in rows if r["case"] == case.case_id]
        ok = [r for r in mine if r.get("status") == "ok"]
        srow = {"case": case.case_id, **case.values, "n_seeds": len(mine), "n_ok": len(ok)}
        for _, w in _scored(windows):
            name = (lambda m: m) if w is None else (lambda m, w=w: window_name(m, w))
            for m in MEAN_METRICS:
                a = np.array([_num(r.get(name(m))) for r in ok], dtype=float)
                srow[name(m)] = float(np.mean(a)) if a.size else math.nan
                srow[name(m + "_std")] = float(np.std(a, ddof=1)) if a.size > 1 else math.nan
            for q in ("pos", "att"):
                a = np.array([_num(r.get(name(f"nees_{q}"))) for r in ok], dtype=float)
                a = a[np.isfinite(a)]
                if a.size:
                    lo, hi = anees_bounds(a.size)
                    m = float(np.mean(a))
                    srow.update({name(f"anees_{q}"): m, name(f"anees_{q}_lo"): lo,
                                 name(f"anees_{q}_hi"): hi,
                                 name(f"anees_{q}_inside"): bool(lo <= m <= hi)})
            if w is None:
                wall = [_num(r.get("wall_s")) for r in mine if r.get("wall_s") is not None]
                srow["wall_s"] = float(np.mean(wall)) if wall else math.nan
                srow.update(_consistency_summary(ok, measurements))
        out.append(srow)
    return out


def _consistency_summary(ok: list[dict], measurements) -> dict:
    out = {}
    for s in measurements:
        for st in ("nis_ratio", "nis_share"):
            a = np.array([_num(r.get(consistency_name(st, s))) for r in ok], dtype=float)
            a = a[np.isfinite(a)]
            out[consistency_name(st, s)] = float(np.mean(a)) if a.size else math.nan
        out[consistency_name("n_consistent", s)] = sum(
            r.get(consistency_name("verdict", s)) == "consistent" for r in ok)
    return out


def _num(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _cell(x) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, (int, float, np.integer, np.floating)):
        x = float(x) if not isinstance(x, (int, np.integer)) else int(x)
        return "" if isinstance(x, float) and math.isnan(x) else format_float(x)
    return str(x)


def write_csv(path: Path, columns: list[str], rows: list[dict]) -> Path:
    """Write rows (missing cells empty, NaN empty, floats that read back exactly) atomically."""
    from navlab.core.datafiles import write_text_atomic
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return write_text_atomic(path, buf.getvalue().encode("utf-8"))


def read_csv(path: Path) -> list[dict]:
    """Rows of a study CSV as {column: text}."""
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))
