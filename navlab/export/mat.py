"""The estimator's saved results as a Matlab workspace file ``matlab.mat`` (guide C.2 step 4).

Every variable of the results store ``data/results/est`` under its guide name (``sav_n_E_smooth``,
``KF_tv``, ...), in NavLab's column-per-time layout (guide D.2 footnote 1): a history (N,) becomes a
1 x N row, (N, k) becomes k x N, (N, a, b) becomes a x b x N -- so ``sav_n_E_smooth(:,1)`` is the first
n-vector, as in a NavLab workspace.  ``start_time`` (UNIX s) is added.  MAT-file version 5
(``scipy.io.savemat``, readable by Matlab, Octave and scipy.io.loadmat).

With an interval, each history is cut to the epochs of its time vector inside the interval: names
ending in ``_naveq_c`` follow ``naveq_tv``; ``sav_innov[_std]_<sensor>`` follow
``<sensor>_innov_tv``; every other history whose length is that of ``KF_tv`` follows ``KF_tv``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import scipy.io

from navlab.datafiles import read_start_time, write_many
from navlab.errors import ConfigError
from navlab.results import load_results
from navlab.workdir import data_dir

MAT_FILE = "matlab.mat"


def column_per_time(a: np.ndarray) -> np.ndarray:
    """(N,) -> (1, N); (N, k, ...) -> (k, ..., N) (time along the last axis); 0-d unchanged."""
    a = np.asarray(a)
    if a.ndim == 0:
        return a
    if a.ndim == 1:
        return a.reshape(1, -1)
    return np.moveaxis(a, 0, -1)


def time_vector_of(name: str, names, lengths: dict) -> str | None:
    """The name of the time vector that history ``name`` follows (module docstring), or None."""
    if name.endswith("_tv"):
        return name
    if name.endswith("_naveq_c") and "naveq_tv" in names:
        return "naveq_tv"
    for prefix in ("sav_innov_std_", "sav_innov_"):
        if name.startswith(prefix):
            tv = name[len(prefix):] + "_innov_tv"
            return tv if tv in names else None
    if "KF_tv" in names and lengths.get(name) == lengths["KF_tv"]:
        return "KF_tv"
    return None


def mat_variables(workdir: str | Path, interval: tuple[float, float] | None = None) -> dict:
    """name -> array (column-per-time) of the est store of ``workdir``, cut to ``interval``."""
    res = load_results(workdir, store="est")
    names = set(res)
    lengths = {n: (res.shapes[n][0] if res.shapes[n] else None) for n in res}
    keep = {}
    if interval is not None:
        t0, t1 = interval
        for n in names:
            if n.endswith("_tv"):
                t = np.asarray(res[n]).reshape(-1)
                keep[n] = (t >= t0) & (t <= t1)
    out = {}
    for n in sorted(res):
        a = np.asarray(res[n])
        tv = time_vector_of(n, names, lengths) if interval is not None else None
        if tv is not None and a.ndim and a.shape[0] == keep[tv].size:
            a = a[keep[tv]]
        out[n] = column_per_time(a)
    if "start_time" in out:
        raise ConfigError("the results store holds a variable named start_time")
    out["start_time"] = np.array([[read_start_time(data_dir(workdir))[0]]])
    return out


def write_mat(workdir: str | Path, interval: tuple[float, float] | None = None) -> list[Path]:
    """Write ``matlab.mat`` into ``workdir`` atomically; returns [path]."""
    buf = io.BytesIO()
    scipy.io.savemat(buf, mat_variables(workdir, interval), format="5", do_compression=False,
                     oned_as="row")
    return write_many([(Path(workdir) / MAT_FILE, buf.getvalue())])
