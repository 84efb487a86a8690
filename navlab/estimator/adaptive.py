"""A measurement's white-noise std per event from a run's own innovations (adaptive R).

The innovations of a filter whose models fit have the covariance ``S = H P H' + R`` that it
predicts; where a sensor is noisier than its model for a while (a DVL's bottom track over rough
ground, multipath), ``nu^2`` exceeds ``S`` there.  The innovation-based adaptive estimate of R
(Mehra 1970; Mohamed & Schwarz 1999, J. Geodesy 73:193) over a window of events is ``R + mean(nu^2
- S)``: :func:`innovation_quality` computes it per event and axis from the last navlab-est run
of a working directory (the events the innovation gate rejected included, at their prior) and
writes it as the sensor's ``<sensor>_est_quality.txt`` (guide 5.2.2, white-noise column only),
never below estimator.ini's white noise.  A second navlab-est run then uses it.  Nothing but the
sensor's own innovations is used (no reference, no truth).  docs/real-data.md "The A-KIT AUV".
:func:`run_adaptive` (``navlab-est --adaptive-R SENSOR``) does the three steps: a run, the
quality files, the second run.  A quality file there already is kept as ``<file>.bak``.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from navlab.core.datafiles import est_quality_name, read_est_quality, write_quality
from navlab.core.errors import NavlabError
from navlab.core.results import load_results
from navlab.core.workdir import find_file_ci
from navlab.sensors import configs, registry
from navlab.sensors.files import read_sensor

__all__ = ["innovation_quality", "run_adaptive"]


def _events(res, sensor: str, dim: int):
    """(t, nu, S) of every event of ``sensor`` in the run, accepted and rejected, time order."""
    keys = (f"{sensor}_innov_tv", f"sav_innov_{sensor}", f"sav_innov_sigma_{sensor}")
    if keys[0] not in res.keys():
        raise NavlabError(f"the last navlab-est run has no innovations of {sensor}")
    t, nu, sig = (np.asarray(res[k], dtype=float) for k in keys)
    parts = [(t, nu.reshape(t.size, dim), sig.reshape(t.size, dim))]
    rk = (f"{sensor}_innov_rejected_tv", f"sav_innov_rejected_{sensor}",
          f"sav_innov_sigma_rejected_{sensor}")
    if rk[0] in res.keys():
        tr = np.asarray(res[rk[0]], dtype=float).reshape(-1)
        if tr.size:
            parts.append((tr, np.asarray(res[rk[1]], dtype=float).reshape(tr.size, dim),
                          np.asarray(res[rk[2]], dtype=float).reshape(tr.size, dim)))
    t = np.concatenate([p[0] for p in parts])
    nu = np.vstack([p[1] for p in parts])
    S = np.vstack([p[2] for p in parts]) ** 2
    o = np.argsort(t, kind="stable")
    return t[o], nu[o], S[o]


def _check_window(half_s) -> None:
    if not float(half_s) > 0:
        raise NavlabError(f"the window half-width must be > 0 s, not {half_s}")


def innovation_quality(workdir, sensor: str = "DVL", half_s: float = 10.0) -> np.ndarray:
    """Write ``<sensor>_est_quality.txt`` with each measurement's white-noise std from the last
    run's innovations within +- ``half_s`` of it (module docstring).

    Parameters
    ----------
    workdir : path
        A working directory after a navlab-est run (its results store holds the innovations).
    sensor : str
        A registered aiding sensor with an ini white-noise std (``DVL``, ``depthm``, ...).
    half_s : float
        Half the window [s] over which the excess ``nu^2 - S`` is averaged, > 0.

    Returns
    -------
    (N, d) ndarray
        The stds written, one row per measurement of ``data/`` (the sensor's units, e.g. m/s);
        per row and axis ``sqrt(max(R + mean(nu^2 - S), R_ini))``, R the variance the run
        used (the quality file's, else estimator.ini's), ``R_ini`` estimator.ini's.  A quality
        file's bias-std and time-constant columns, when it has them, are written back as they
        were.

    Raises
    ------
    navlab.core.errors.NavlabError
        ``half_s`` not > 0, no such sensor or measurements, a sensor whose ini stds are not in
        SI units, no innovations of it in the results,
        or a quality file that does not match the measurements (DataFileError, naming its line).
    """
    _check_window(half_s)
    wd = Path(workdir)
    defn = registry.get(sensor)
    data = read_sensor(wd / "data", defn.name)
    if data is None or len(data) == 0:
        raise NavlabError(f"no {defn.name} measurements in {wd / 'data'}")
    if float(getattr(defn, "ini_scale", 1.0)) != 1.0:
        raise NavlabError(f"{defn.name}: its ini stds are not in the unit of its innovations "
                          "(ini_scale); an adaptive quality file is made for sensors in SI "
                          "units (DVL, depthm, ...)")
    d = int(defn.dim)
    t, nu, S = _events(load_results(wd), defn.name, d)
    c = np.vstack([np.zeros((1, d)), np.cumsum(nu ** 2 - S, axis=0)])
    lo = np.searchsorted(t, data.tv - half_s, side="left")
    hi = np.searchsorted(t, data.tv + half_s, side="right")
    n = (hi - lo)[:, None]
    excess = np.where(n > 0, (c[hi] - c[lo]) / np.maximum(n, 1), 0.0)
    r_ini = np.asarray(defn.white_std(configs.load_estimator_config(wd)), dtype=float)
    path = find_file_ci(wd, est_quality_name(defn.name))
    if path is not None:                 # read as the estimator reads it; its bias columns kept
        old = read_est_quality(path, len(data), d)
        r_now, std_bias, T = old.std_w, old.std_bias, old.T
    else:
        path = wd / est_quality_name(defn.name)
        r_now, std_bias, T = np.tile(r_ini, (len(data), 1)), None, None
    std = np.sqrt(np.maximum(r_now ** 2 + excess, r_ini ** 2))
    if path.is_file():
        shutil.copy2(path, path.with_name(path.name + ".bak"))
    write_quality(path, std, std_bias, T)
    return std


def run_adaptive(workdir, sensors, half_s: float = 10.0, *, quiet: bool = False,
                 plot: bool = False):
    """navlab-est with adaptive R: run the estimator, write each of ``sensors``' quality file
    from that run's innovations (:func:`innovation_quality`), run it again with them.

    Parameters
    ----------
    workdir : path
        The working directory (navlab-est's).
    sensors : sequence of str
        Aiding sensors in SI units whose R is adapted (``DVL``, ``depthm``, ...), each present
        in the run.
    half_s : float
        Half the averaging window [s], > 0.
    quiet, plot : bool
        As for :func:`navlab.estimator.run.run_estimator` (the second run); the first run is
        quiet and never plots.

    Returns
    -------
    (EstResult, str)
        The second run's result, and one line per sensor: the range and median of the stds
        written and the file.
    """
    from navlab.estimator.run import run_estimator
    names = [str(n) for n in sensors]
    if not names:
        raise NavlabError("--adaptive-R needs at least one sensor name")
    known = registry.aiding_names()
    for n in names:
        if n not in known:
            raise NavlabError(f"--adaptive-R: no aiding sensor {n!r} (known: {', '.join(known)})")
    _check_window(half_s)              # before the first run, not after it
    run_estimator(workdir, quiet=True, plot=False)
    lines = []
    for n in names:
        std = innovation_quality(workdir, n, half_s)
        lines.append(f"{n}: R from the first run's innovations (+-{half_s:g} s): std "
                     f"{np.min(std):.4g} .. {np.max(std):.4g}, median {np.median(std):.4g} "
                     f"(written to {est_quality_name(n)}, used by the second run)")
    return run_estimator(workdir, quiet=quiet, plot=plot), "\n".join(lines)
