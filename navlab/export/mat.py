"""The working directory's histories as a Matlab workspace file ``matlab.mat`` (guide C.2 step 4).

What NavLab's workspace holds after an estimation, under the guide's names, in NavLab's
column-per-time layout (guide D.2 footnote 1): a history (N,) becomes a 1 x N row, (N, k) becomes
k x N, (N, a, b) becomes a x b x N -- so ``sav_n_E_smooth(:,1)`` is the first n-vector and the
guide's C.2.2 snippet ``n_E2long_lat(sav_n_E_posm_m(:,1))`` works as in a NavLab workspace:

1. every variable of the estimator's results store ``data/results/est`` (``KF_tv``,
   ``sav_n_E_smooth``, ...);
2. the D.2 measurements in ``data/`` (guide D.2): ``IMU_tv``, ``sav_delta_theta_gyro_m``,
   ``sav_delta_v_acc_m``, ``posm_tv``, ``sav_n_E_posm_m``, ``depthm_tv``, ``sav_z_depthm_m``,
   ``DVL_tv``, ``sav_v_EB_B_DVL_m``, ``cmps_tv``, ``sav_yaw_north_cmps_m`` (the files that exist);
3. after a simulation, the simulator's results store ``data/results/sim`` (truth ``t``,
   ``n_EB_E``, ``z``, ``roll`` ..., true sensor errors ``sav_Dv_DVL_bias`` ...; docs/simulator.md).
   A name already taken by 1 or 2 (the sensors' time vectors) is left out when the arrays are
   equal, else written with the suffix ``_sim``;
4. ``start_time`` (UNIX s).

Size limit: a history of more than :data:`MAT_MAX_SAMPLES` samples from ``data/`` or the sim store
(at 100 Hz: more than 2.8 h of IMU data or simulator truth; a 24 h 100 Hz IMU would add 415 MB) is
left out with a warning naming it; the est store is always written whole.  Everything the plots and
the C.2.2 snippets need at the aiding sensors' rates stays.

With an interval, each history is cut to the epochs of its time vector inside the interval: names
ending in ``_naveq_c`` follow ``naveq_tv``; ``sav_innov[_std]_<sensor>`` follow
``<sensor>_innov_tv``; every other est history whose length is that of ``KF_tv`` follows ``KF_tv``;
measurements follow their sensor's ``<sensor>_tv``; sim histories follow the sim store's time
vector of their sensor (``IMU_tv`` for gyro/acc, ``trajrate_tv`` for the trajectory function's
output, ``t`` for the truth).  MAT-file version 5 (``scipy.io.savemat``, readable by Matlab,
Octave and scipy.io.loadmat).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.io

from navlab.core.datafiles import read_start_time, read_tv, write_many
from navlab.core.errors import ConfigError, warn
from navlab.core.pages import BLOCK_ROWS, release_rows
from navlab.core.results import load_results, results_exist
from navlab.core.workdir import data_dir, find_file_ci
from navlab.sensors import registry
from navlab.sensors.files import present_sensors, read_sensor

MAT_FILE = "matlab.mat"
#: histories from data/ and the sim store with more samples than this are not written
MAT_MAX_SAMPLES = 1_000_000


def _sim_sensor_tags() -> dict:
    """sensor -> the parts of sim-store names that belong to it (their time vector is
    ``<sensor>_tv``): the IMU's bias groups (``_gyro_``, ``gyro_``, ...), an aiding sensor's name."""
    imu = registry.imu()
    tags = {imu.name: tuple(t for b in imu.bias_models for t in (f"_{b.group}_", f"{b.group}_"))}
    tags.update({s.name: (s.name,) for s in registry.aiding_sensors()})
    return tags


def column_per_time(a: np.ndarray) -> np.ndarray:
    """(N,) -> (1, N); (N, k, ...) -> (k, ..., N) (time along the last axis); 0-d unchanged."""
    a = np.asarray(a)
    if a.ndim == 0:
        return a
    if a.ndim == 1:
        return a.reshape(1, -1)
    return np.moveaxis(a, 0, -1)


def time_vector_of(name: str, names, lengths: dict) -> str | None:
    """The name of the time vector that est-store history ``name`` follows (module docstring),
    or None."""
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


def sim_time_vector_of(name: str, names, lengths: dict) -> str | None:
    """The name of the sim-store time vector that history ``name`` follows, or None: its own
    name for ``*_tv`` and ``t``; ``<sensor>_tv`` for a name of that sensor's errors (``IMU_tv``
    for gyro/acc); ``trajrate_tv`` or ``t`` by length for the rest.  Only a time vector of the
    history's length is returned."""
    if name.endswith("_tv") or name == "t":
        return name
    n = lengths.get(name)
    if n is None:
        return None
    for sensor, tags in _sim_sensor_tags().items():
        if any(tag in name for tag in tags):
            tv = f"{sensor}_tv"
            return tv if tv in names and lengths.get(tv) == n else None
    for tv in ("trajrate_tv", "t"):
        if tv in names and lengths.get(tv) == n:
            return tv
    return None


def _cut(arrays: dict, follows, interval) -> dict:
    """``arrays`` (name -> (N, ...) array) cut to the epochs of their time vector (``follows(name)``
    -> time vector name or None) inside ``interval``; unchanged when interval is None."""
    if interval is None:
        return dict(arrays)
    t0, t1 = interval
    keep = {n: (np.asarray(a).reshape(-1) >= t0) & (np.asarray(a).reshape(-1) <= t1)
            for n, a in arrays.items() if n.endswith("_tv") or n == "t"}
    out = {}
    for n, a in arrays.items():
        tv = follows(n)
        a = np.asarray(a)
        if tv in keep and a.ndim and a.shape[0] == keep[tv].size:
            a = a[keep[tv]]
        out[n] = a
    return out


def _store_arrays(res, interval, follows_of, max_samples=None, omitted=None) -> dict:
    """The arrays of a results store (cut to ``interval``); with ``max_samples`` histories longer
    than that are left out (names appended to ``omitted``)."""
    names = set(res)
    lengths = {n: (res.shapes[n][0] if res.shapes[n] else None) for n in res}
    arrays = {}
    for n in sorted(res):
        if max_samples is not None and (lengths[n] or 0) > max_samples:
            omitted.append(f"{n} ({lengths[n]} samples)")
            continue
        arrays[n] = res[n]
    return _cut(arrays, lambda n: follows_of(n, names, lengths), interval)


def _measurements(ddir: Path, interval, max_samples: int, omitted: list) -> dict:
    """The D.2 measurement arrays of ``ddir`` (guide names, (N, k)), cut to ``interval``."""
    out = {}
    for sensor in present_sensors(ddir):
        tv_file, files = registry.get(sensor).files
        tv_name = Path(tv_file).stem
        n = read_tv(find_file_ci(ddir, tv_file)).size
        if n > max_samples:
            names = (tv_file,) + tuple(f for f, _ in files)
            omitted += [f"{Path(f).stem} ({n} samples)" for f in names]
            continue
        m = read_sensor(ddir, sensor)
        arrays = {tv_name: m.tv, **m.values}
        out.update(_cut(arrays, lambda _n, tv=tv_name: tv, interval))
    return out


def _same(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a, b)


def _first_nonfinite(a) -> int | None:
    """The first epoch (row) of ``a`` holding NaN or inf, or None; a memory-mapped ``a`` is
    read a block of rows at a time with the pages handed back (bounded memory)."""
    a = np.asarray(a) if not isinstance(a, np.ndarray) else a
    if a.dtype.kind not in "fc" or not a.size:
        return None
    if a.ndim == 0:
        return None if np.isfinite(a) else 0
    for k0 in range(0, a.shape[0], BLOCK_ROWS):
        blk = np.asarray(a[k0:k0 + BLOCK_ROWS])
        ok = np.isfinite(blk.reshape(blk.shape[0], -1)).all(axis=1)
        release_rows(a, k0, k0 + blk.shape[0])
        if not ok.all():
            return k0 + int(np.argmin(ok))
    return None


def _variables(workdir: Path, interval, max_samples: int) -> dict:
    """name -> array, time along axis 0 (as the stores and data/ hold them), checked finite:
    what :func:`mat_variables` returns before the column-per-time layout, without start_time."""
    ddir = data_dir(workdir)
    omitted: list[str] = []
    out = _store_arrays(load_results(workdir, store="est"), interval, time_vector_of)
    if ddir.is_dir():
        for n, a in _measurements(ddir, interval, max_samples, omitted).items():
            out.setdefault(n, a)
    if results_exist(workdir, "sim"):
        sim = _store_arrays(load_results(workdir, store="sim"), interval, sim_time_vector_of,
                            max_samples, omitted)
        for n, a in sim.items():
            if n not in out:
                out[n] = a
            elif not _same(out[n], a):
                out[f"{n}_sim"] = a
    if omitted:
        warn(f"{MAT_FILE}: {len(omitted)} histories with more than {max_samples} samples left out "
             f"(size limit): {', '.join(omitted)}", file=workdir / MAT_FILE)
    if "start_time" in out:
        raise ConfigError("the results store holds a variable named start_time")
    for n, a in out.items():                       # no export holds nan (a diverged estimate)
        k = _first_nonfinite(a)
        if k is not None:
            raise ConfigError(f"{n} is NaN or infinite from epoch {k}: the estimate is not "
                              f"valid there and {MAT_FILE} is not written (see estimator_log.txt)")
    return out


def mat_variables(workdir: str | Path, interval: tuple[float, float] | None = None, *,
                  max_samples: int = MAT_MAX_SAMPLES) -> dict:
    """name -> array (column-per-time) of everything :data:`MAT_FILE` holds (module docstring),
    cut to ``interval`` (s after start_time).  Warns (NavlabWarning) naming the histories left out
    because they have more than ``max_samples`` samples."""
    workdir = Path(workdir)
    out = {n: column_per_time(a) for n, a in _variables(workdir, interval, max_samples).items()}
    out["start_time"] = np.array([[read_start_time(data_dir(workdir))[0]]])
    return out


def write_mat(workdir: str | Path, interval: tuple[float, float] | None = None) -> list[Path]:
    """Write ``matlab.mat`` into ``workdir`` atomically; returns [path].

    The file is streamed into its temporary one variable at a time (``scipy.io.savemat`` on the
    open file writes the header once, at its start), and the pages of a memory-mapped history
    are handed back after it is written: the memory needed is that of the largest variable, not
    of the file."""
    workdir = Path(workdir)
    arrays = _variables(workdir, interval, MAT_MAX_SAMPLES)
    start = np.array([[read_start_time(data_dir(workdir))[0]]])

    def write(fh):
        for n, a in arrays.items():
            scipy.io.savemat(fh, {n: column_per_time(a)}, format="5", do_compression=False,
                             oned_as="row")
            if isinstance(a, np.ndarray) and a.ndim:
                release_rows(a, 0, a.shape[0])
        scipy.io.savemat(fh, {"start_time": start}, format="5", do_compression=False,
                         oned_as="row")
    return write_many([(workdir / MAT_FILE, write)])
