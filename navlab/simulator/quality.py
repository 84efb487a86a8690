"""Varying sensor quality in the Simulator (guide 5.2.1, 5.2.2.1).

``<sensor>_sim_quality_intervals.txt`` (working directory) has one row per interval:
``t0 t1 std_w(n) [std_bias(n) [T(n)]]`` for an n-axis sensor (posm 2, depthm 1, DVL 3, cmps 1),
in the units of ``<sensor>_sim.ini`` (m, m/s, deg for the compass, s).  A measurement at time t
with ``t0 <= t <= t1`` uses that row (a later row wins where intervals overlap); parameters not
given, and all parameters outside the intervals, come from the ini file.

When such a file exists the simulator writes ``<sensor>_sim_quality.txt`` (working directory)
with one row per measurement, the same format as ``<sensor>_est_quality.txt`` (guide 5.2.2), so
copying it to that name gives the Estimator the simulated quality.  Its columns are the groups
the intervals file gave (the most any row gave): std_w, then std_bias, then T, n each.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError
from navlab.simulator.sensors import ErrorModel

__all__ = ["intervals_path", "sim_quality_path", "quality_from_intervals", "load_sim_quality",
           "write_sim_quality"]


def intervals_path(workdir, sensor: str) -> Path | None:
    """``<workdir>/<sensor>_sim_quality_intervals.txt`` if it exists (any case), else None."""
    from navlab.core.workdir import find_file_ci
    return find_file_ci(workdir, f"{sensor}_sim_quality_intervals.txt")


def sim_quality_path(workdir, sensor: str) -> Path:
    """``<workdir>/<sensor>_sim_quality.txt`` (the file the simulator writes)."""
    from navlab.core.workdir import find_file_ci
    name = f"{sensor}_sim_quality.txt"
    return find_file_ci(workdir, name) or Path(workdir) / name


def _as_rows(q) -> list[np.ndarray]:
    """Rows ``[t0, t1, std_w(n) [, std_bias(n) [, T(n)]]]`` from a navlab.core.datafiles.Quality read
    from an intervals file."""
    groups = [g for g in (q.std_w, q.std_bias, q.T) if g is not None]
    return [np.concatenate([[q.t0[i], q.t1[i]]] + [np.atleast_2d(g.T).T[i] if g.ndim == 1
                                                    else g[i] for g in groups])
            for i in range(len(q.t0))]


def quality_from_intervals(tv, rows, n_dim: int, std_w, std_bias, T, *, scale=1.0,
                           path=None) -> ErrorModel:
    """Per-measurement quality at times ``tv`` (K,) from interval rows (guide 5.2.1).

    rows : iterable of ``[t0, t1, std_w(n) [, std_bias(n) [, T(n)]]]`` (ini units);
    std_w, std_bias, T : (n,) or (K, n) ini values (ini units); scale : factor from ini units to SI applied
    to the stds (pi/180 for the compass, else 1).  Returns :class:`ErrorModel` in SI units with
    ``n_groups`` = most groups given by any row.  A row with a number of values that is not
    2 + n, 2 + 2n or 2 + 3n raises DataFileError (file and line).
    """
    tv = np.asarray(tv, float)
    K = len(tv)
    q = ErrorModel.constant(K, std_w, std_bias, T)
    groups = 0
    for i, r in enumerate(rows, 1):
        r = np.asarray(r, float)
        m = r.size - 2
        if m <= 0 or m % n_dim or m // n_dim > 3:
            raise DataFileError(f"expected t0 t1 and {n_dim}, {2 * n_dim} or {3 * n_dim} values, "
                                f"got {r.size} numbers", file=path, line=i)
        g = m // n_dim
        groups = max(groups, g)
        sel = (tv >= r[0]) & (tv <= r[1])
        vals = r[2:].reshape(g, n_dim)
        q.std_w[sel] = vals[0]
        if g > 1:
            q.std_bias[sel] = vals[1]
        if g > 2:
            q.T[sel] = vals[2]
    q.std_w *= scale
    q.std_bias *= scale
    q.n_groups = groups
    return q


def load_sim_quality(workdir, sensor: str, tv, n_dim: int, std_w, std_bias, T, *,
                     scale=1.0) -> ErrorModel:
    """The error model (ErrorModel) of ``sensor``'s K measurements at ``tv`` [s]: from the intervals file when present
    (see :func:`quality_from_intervals`), else constant from the ini values (ini units, converted
    to SI with ``scale``)."""
    path = intervals_path(workdir, sensor)
    if path is None:
        q = ErrorModel.constant(len(tv), std_w, std_bias, T)
        q.std_w *= scale
        q.std_bias *= scale
        return q
    from navlab.core.datafiles import read_quality_intervals
    rows = _as_rows(read_quality_intervals(path, n_dim))
    return quality_from_intervals(tv, rows, n_dim, std_w, std_bias, T, scale=scale, path=path)


def write_sim_quality(workdir, sensor: str, quality: ErrorModel, *, scale=1.0,
                      path=None) -> Path | None:
    """Write ``<sensor>_sim_quality.txt`` (one row per measurement, ini units: the stds are
    divided by ``scale``) with the groups the intervals file gave; None when it gave none.
    ``path``: write there instead (a staged file that becomes the workdir's file)."""
    if quality.n_groups == 0:
        return None
    from navlab.core.datafiles import write_quality
    path = sim_quality_path(workdir, sensor) if path is None else Path(path)
    g = quality.n_groups
    write_quality(path, quality.std_w / scale,
                  std_bias=quality.std_bias / scale if g > 1 else None,
                  T=quality.T if g > 2 else None)
    return path
