"""Everything a working directory holds for plotting, loaded into one typed object (guide 2.6, 3.5).

:func:`load_plot_data` reads, when present:

* the truth written by the simulator: ``data/true_position.txt`` (t, lat, long, depth [rad, m]),
  ``data/true_attitude.txt`` (t, roll, pitch, yaw north [rad]), ``data/true_velocity.txt``
  (t, v_EB_B [m/s]) and the simulator's results store ``data/results/sim`` (true sensor errors);
* the D.2 measurement files in ``data/`` (:func:`navlab.sensors.files.read_sensor`);
* the estimator's results store ``data/results/est`` (naveq, KF, smoother, std devs, timing,
  innovations; the KF sensor models in its meta);
* ``<sensor>_est_quality.txt`` files (parameters given per measurement: "varying" in the summary).

Nothing is required: a simulation alone, simulation + estimation, real data without truth and
``naveq_only`` runs all load; each figure asks :class:`PlotData` whether it has what it needs.

Loading is lazy, so that a 5 h run at 100 Hz opens at once: the results stores are memory-mapped;
the truth is taken from the sim store (``t``, ``n_EB_E``, ``z``, ``roll``, ``pitch``,
``yaw_north``, ``v_EB_B``, memory-mapped; written by the simulator together with the truth files)
when it holds it, else parsed from the truth files on first use; each sensor's D.2 files are parsed
on first use (:class:`LazySensors`; the summary's sample counts read only the time vector).
Derived series (interpolated states, errors, drift) are computed once and kept in the PlotData
(:meth:`PlotData.cached`), so drawing a figure again costs only the drawing.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Callable

import numpy as np

from navlab.core import geo
from navlab.core.workdir import data_dir, find_file_ci
from navlab.plot import reduce
from navlab.plot.lazy import LazySensors
from navlab.sensors import registry

#: estimate sources in the est store, in drawing order (smooth last = on top)
EST_SOURCES = ("KF_u", "smooth")
#: the role (colour) of each estimate source
SOURCE_ROLE = {"KF_u": "KF", "smooth": "smooth", "naveq_c": "naveq", "true": "true"}

DEG = 180.0 / np.pi


def bias_spec(group: str):
    """The bias block ``group`` (``gyro``, ``acc`` or an aiding sensor) of the sensor registry:
    its store name ``state``, axis labels ``axes``, display ``display_unit``/``display_scale``,
    estimator.ini keys (``std_keys``, ``white_keys`` and their scales to SI)."""
    return registry.bias_model(group)


def block_spec(data, group: str):
    """The state block ``group`` as the estimate in ``data``'s est store has it: the
    registry's definition sized to the estimate's components
    (:meth:`navlab.sensors.base.StateBlock.with_dim`; e.g. ``DVL_sf_components = 1``, a
    2-component current)."""
    spec = registry.bias_model(group)
    def compute():
        for src in data.sources:
            a = data.est_get(f"sav_{spec.state}_{src}")
            if a is not None:
                k = int(np.prod(np.shape(a)[1:], dtype=int))
                try:
                    return spec.with_dim(k)
                except ValueError:
                    return spec
        return spec
    return data.cached(("block_spec", group), compute)


def bias_groups() -> tuple[str, ...]:
    """Every bias group of the registry, in state order (gyro, acc, posm, depthm, DVL, cmps)."""
    return tuple(b.group for b in registry.bias_models())


#: the fields of a State that can be interpolated
STATE_FIELDS = ("n_E", "z", "roll", "pitch", "yaw", "v_EB_B")
_ANGLES = ("roll", "pitch", "yaw")


@dataclass
class State:
    """Total navigation state history of one source (truth, naveq, KF, smoother).

    ``tv`` [s] (N,); ``n_E`` (N, 3) n-vector in E; ``z`` depth [m, down]; ``roll``, ``pitch``,
    ``yaw`` (relative north) [rad]; ``v_EB_B`` (N, 3) [m/s] or None when the source has none.
    """

    tv: np.ndarray
    n_E: np.ndarray
    z: np.ndarray
    roll: np.ndarray | None = None
    pitch: np.ndarray | None = None
    yaw: np.ndarray | None = None
    v_EB_B: np.ndarray | None = None
    _unwrapped: dict = field(default_factory=dict, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self.tv)

    def rows(self, s0: int, s1: int, fields=STATE_FIELDS) -> "State":
        """Samples ``s0 .. s1-1`` of this state (copies; the pages of a memory-mapped history
        are handed back, :func:`navlab.plot.reduce.read_rows`); only ``fields`` (the others
        None)."""
        vals = {f: (None if f not in fields or getattr(self, f) is None
                    else reduce.read_rows(getattr(self, f), s0, s1)) for f in STATE_FIELDS}
        return State(reduce.read_rows(self.tv, s0, s1), **vals)

    def unwrapped(self, name: str) -> np.ndarray:
        """The angle history ``name`` (roll, pitch, yaw) [rad] unwrapped (computed once)."""
        a = getattr(self, name)
        kept = self._unwrapped.get(name)
        if kept is None or kept[0] is not a:      # computed once per array (fields may be reset)
            kept = self._unwrapped[name] = (a, np.unwrap(np.asarray(a, dtype=float)))
        return kept[1]

    def interp_field(self, name: str, interpolator: "geo.Interpolator"):
        """Field ``name`` (one of :data:`STATE_FIELDS`) at the interpolator's times, or None:
        n-vectors renormalised, angles through their unwrapped history, wrapped to (-pi, pi]."""
        a = getattr(self, name)
        if a is None:
            return None
        if name in _ANGLES:
            return geo.wrap_pi(interpolator(self.unwrapped(name)))
        out = interpolator(a)
        if name == "n_E":
            out /= np.linalg.norm(out, axis=1, keepdims=True)
        return out

    def at(self, t, fields=STATE_FIELDS) -> "State":
        """This state interpolated to the times ``t`` (NaN outside its time span); only
        ``fields`` are computed (the others are None)."""
        t = np.asarray(t, dtype=float)
        ip = geo.Interpolator(t, self.tv)
        vals = {f: (self.interp_field(f, ip) if f in fields else None) for f in STATE_FIELDS}
        return State(t, **vals)


def state_at_long(st: State, t, fields) -> dict:
    """``fields`` of a long State interpolated linearly to the times ``t``, reading only the
    samples around each time (:class:`navlab.plot.reduce.Bracket`; angles through the pair of
    samples unwrapped, then wrapped to (-pi, pi]; n-vectors renormalised): name -> array or
    None."""
    bracket = reduce.Bracket(t, st.tv)
    out = {}
    for f in fields:
        a = getattr(st, f)
        if a is None:
            out[f] = None
            continue
        v = bracket(lambda idx, a=a: reduce.take_rows(a, idx), angle=f in _ANGLES)
        if f in _ANGLES:
            v = geo.wrap_pi(v)
        elif f == "n_E":
            v /= np.linalg.norm(v, axis=1, keepdims=True)
        out[f] = v
    return out


def interp_state(st: State, t, fields) -> dict:
    """``fields`` of ``st`` at the times ``t`` (:func:`state_at_long` when ``st`` is long):
    name -> array or None."""
    if len(st) > reduce.CHUNK_ROWS:
        return state_at_long(st, t, fields)
    ip = geo.Interpolator(np.asarray(t, dtype=float), st.tv)
    return {f: st.interp_field(f, ip) for f in fields}


#: sim-store names of the truth (docs/simulator.md) -> State fields
SIM_TRUTH = {"t": "tv", "n_EB_E": "n_E", "z": "z", "roll": "roll", "pitch": "pitch",
             "yaw_north": "yaw", "v_EB_B": "v_EB_B"}


class TruthSource:
    """Where the simulator's truth is, loaded only by :meth:`load`: the sim store (memory-mapped,
    when it holds ``t``, ``n_EB_E`` and ``z`` of equal length) else the truth files of ``data/``."""

    def __init__(self, data_dir: Path | None, sim=None):
        self.sim = None
        self.files = {}
        if sim is not None and all(n in sim for n in ("t", "n_EB_E", "z")):
            n = sim.shapes["t"][0] if hasattr(sim, "shapes") else len(sim["t"])
            shapes = getattr(sim, "shapes", None)
            if shapes is None or all(shapes[k][:1] == (n,) for k in SIM_TRUTH if k in sim):
                self.sim = sim
        if self.sim is None and data_dir is not None and Path(data_dir).is_dir():
            for key, name in (("pos", "true_position.txt"), ("att", "true_attitude.txt"),
                              ("vel", "true_velocity.txt")):
                path = find_file_ci(data_dir, name)
                if path is not None:
                    self.files[key] = path

    @property
    def exists(self) -> bool:
        return self.sim is not None or "pos" in self.files

    def has(self, attr: str) -> bool:
        """True when the truth has State field ``attr`` (without loading it)."""
        if not self.exists:
            return False
        if self.sim is not None:
            return any(f == attr and n in self.sim for n, f in SIM_TRUTH.items())
        return {"roll": "att", "pitch": "att", "yaw": "att", "v_EB_B": "vel"}.get(attr, "pos") \
            in self.files

    def load(self) -> State | None:
        if self.sim is not None:
            vals = {f: (np.asarray(self.sim[n], dtype=float) if n in self.sim else None)
                    for n, f in SIM_TRUTH.items()}
            vals["z"] = vals["z"].reshape(-1)
            return State(**vals)
        return _read_truth_files(self.files) if "pos" in self.files else None


_UNLOADED = object()


class PlotData:
    """What a working directory holds, for the figures.

    ``truth``: simulator truth (State) or None (loaded on first use from ``truth_source``);
    ``meas``: sensor -> SensorData (D.2 files; a :class:`LazySensors` from
    :func:`load_plot_data`); ``est``/``sim``: the results stores (mapping name -> array) or None;
    ``models``: KF sensor model values keyed by estimator.ini key (SI as in the ini, e.g. rad/s,
    m, deg for ``_deg``); ``varying``: sensor -> number of columns of its
    ``<sensor>_est_quality.txt``.
    """

    def __init__(self, workdir=None, truth: State | None = None, meas=None, est=None, sim=None,
                 models=None, varying=None, *, truth_source: TruthSource | None = None):
        self.workdir = None if workdir is None else Path(workdir)
        self._truth = _UNLOADED if truth is None and truth_source is not None else truth
        self.truth_source = truth_source
        self.meas = {} if meas is None else meas
        self.est = est
        self.sim = sim
        self.models = {} if models is None else models
        self.varying = {} if varying is None else varying
        self._cache: dict = {}

    def __repr__(self) -> str:
        return (f"PlotData({self.workdir}, kind={self.kind!r}, meas={list(self.meas)}, "
                f"est={self.est is not None}, sim={self.sim is not None})")

    @property
    def truth(self) -> State | None:
        """The simulator's truth (State) or None; loaded on first use."""
        if self._truth is _UNLOADED:
            self._truth = self.truth_source.load()
        return self._truth

    @truth.setter
    def truth(self, value):
        self._truth = value
        self._cache.clear()

    @property
    def has_truth(self) -> bool:
        """True when there is a truth (without loading it)."""
        if self._truth is _UNLOADED:
            return self.truth_source.exists
        return self._truth is not None

    def truth_has(self, attr: str) -> bool:
        """True when the truth has State field ``attr`` (``roll``, ``v_EB_B``, ...), cheaply."""
        if self._truth is _UNLOADED:
            return self.truth_source.has(attr)
        return self._truth is not None and getattr(self._truth, attr) is not None

    # ---- derived series, computed once ----------------------------------------------------
    def cached(self, key, compute: Callable):
        """``compute()`` the first time ``key`` is asked for, the kept result afterwards."""
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]

    def times(self, name: str) -> np.ndarray:
        """A time vector [s] by name: ``KF`` (KF_tv), ``naveq`` (naveq_tv) or a sensor (its D.2
        time vector)."""
        if name == "KF":
            return self.cached(("tv", "KF"), lambda: np.asarray(self.est_get("KF_tv"), dtype=float))
        if name == "naveq":
            return self.cached(("tv", "naveq"),
                               lambda: np.asarray(self.est_get("naveq_tv"), dtype=float))
        return self.meas_tv(name)

    def state_at(self, src: str, times: str, fields=STATE_FIELDS) -> State:
        """The State of ``src`` interpolated to the time vector ``times`` (see :meth:`times`),
        NaN outside its span; each field is computed once and kept (only ``fields`` now)."""
        entry = self._cache.setdefault(("at", src, times), {})
        st = self.state(src)
        if "_tv" not in entry:
            entry["_tv"] = self.times(times)
        todo = [f for f in fields if f not in entry]
        if todo and len(st) > reduce.CHUNK_ROWS:
            entry.update(state_at_long(st, entry["_tv"], todo))       # only the samples needed
        elif todo:
            if "_ip" not in entry:
                entry["_ip"] = geo.Interpolator(entry["_tv"], st.tv)
            for f in todo:
                entry[f] = st.interp_field(f, entry["_ip"])
        return State(entry["_tv"], **{f: entry.get(f) for f in STATE_FIELDS})

    def state_envelopes(self, src: str, key: str, fn: Callable, ncols: int, fields,
                        overlap: int = 0) -> list:
        """The drawn points of ``fn`` of the State of ``src`` (one
        :class:`navlab.plot.reduce.Envelope` per column), computed once.

        ``fn(state) -> (x (m,), Y (m, ncols))`` is evaluated on the whole State when it has at
        most ``reduce.CHUNK_ROWS`` samples, else block by block on copies of ``fields``
        (``overlap`` samples before each block are included and their rows dropped, for
        quantities that look at the sample before)."""
        def compute():
            st = self.state(src)
            n = len(st)
            if n <= reduce.CHUNK_ROWS:
                x, Y = fn(st)
                return reduce.reduce_rows(n, lambda s0, s1: (x, Y), ncols)

            def rows(s0, s1):
                a = max(0, s0 - overlap)
                x, Y = fn(st.rows(a, s1, fields))
                x = [v[s0 - a:] for v in x] if isinstance(x, (list, tuple)) else x[s0 - a:]
                return x, np.asarray(Y)[s0 - a:]
            return reduce.reduce_rows(n, rows, ncols)
        return self.cached(("envelopes", src, key), compute)

    def meas_tv(self, sensor: str) -> np.ndarray:
        """Time vector [s] of a sensor's D.2 files (only that file is parsed when needed)."""
        if isinstance(self.meas, LazySensors):
            return self.meas.tv(sensor)
        return np.asarray(self.meas[sensor].tv, dtype=float)

    def meas_count(self, sensor: str) -> int:
        """Number of measurements of ``sensor`` (0 when absent)."""
        return len(self.meas_tv(sensor)) if sensor in self.meas else 0

    # ---- estimates -------------------------------------------------------------------------
    def est_has(self, name: str) -> bool:
        """True when the est store holds ``name``."""
        return self.est is not None and name in self.est

    def sim_has(self, name: str) -> bool:
        """True when the sim store holds ``name``."""
        return self.sim is not None and name in self.sim

    def est_get(self, name: str):
        """The est-store array ``name`` as a numpy array (None when absent)."""
        return np.asarray(self.est[name]) if self.est_has(name) else None

    def sim_get(self, name: str):
        """The sim-store array ``name`` as a numpy array (None when absent)."""
        return np.asarray(self.sim[name]) if self.sim_has(name) else None

    @property
    def sources(self) -> list[str]:
        """Estimate sources present (``KF_u``, ``smooth``) in drawing order."""
        return [s for s in EST_SOURCES if self.est_has(f"sav_n_E_{s}") and self.est_has("KF_tv")]

    @property
    def has_naveq(self) -> bool:
        return self.est_has("naveq_tv") and self.est_has("sav_n_E_naveq_c")

    @cached_property
    def _states(self) -> dict:
        out = {}
        for src in self.sources:
            g = lambda n: self.est_get(f"sav_{n}_{src}")  # noqa: E731
            out[src] = State(self.times("KF"), g("n_E"), g("z"),
                             g("roll"), g("pitch"), g("yaw"), g("v_EB_B"))
        if self.has_naveq:
            g = lambda n: self.est_get(f"sav_{n}_naveq_c")  # noqa: E731
            z = g("z")
            tv = self.times("naveq")
            out["naveq_c"] = State(tv, g("n_E"), np.zeros(tv.shape) if z is None else z,
                                   g("roll"), g("pitch"), g("yaw"), g("v_EB_B"))
        return out

    def state(self, src: str) -> State | None:
        """The State of ``src`` (``KF_u``, ``smooth``, ``naveq_c``, ``true``) or None."""
        if src == "true":
            return self.truth
        return self._states.get(src)

    def best_source(self) -> str | None:
        """The best estimate available: smooth, else KF_u, else None."""
        s = self.sources
        return s[-1] if s else None

    def bias(self, sensor: str, src: str):
        """Bias estimate history of ``sensor`` from ``src`` as (N, k) SI, or None."""
        a = self.est_get(f"sav_{bias_spec(sensor).state}_{src}")
        return None if a is None else a.reshape(a.shape[0], -1).astype(float)

    def bias_std(self, sensor: str, src: str):
        """KF std history of the bias state of ``sensor`` from ``src`` (N, k) SI, or None."""
        a = self.est_get(f"sav_std_{bias_spec(sensor).state}_{src}")
        return None if a is None else a.reshape(a.shape[0], -1).astype(float)

    def sensor_config(self, sensor: str):
        """The ``<sensor>_sim.ini`` configuration of ``sensor`` in the working directory (what
        its definition's ``residual`` may read), or None when it has none or it does not load."""
        from navlab.core.config.base import load_config
        from navlab.core.errors import NavlabError

        def compute():
            try:
                cls = getattr(registry.get(sensor), "sim_config", None)
                return None if cls is None else load_config(cls, self.workdir, required=False)
            except (KeyError, NavlabError, OSError):
                return None
        return self.cached(("sensor_config", sensor), compute)

    # ---- models ---------------------------------------------------------------------------
    def _meta_model(self, sensor: str):
        """The estimator's meta model entry ``{"std": [...] | "varying", "T": ...}`` or None."""
        m = self.models.get(bias_spec(sensor).state)
        return m if isinstance(m, dict) else None

    def bias_model(self, sensor: str):
        """Modelled bias std per axis (k,) in SI, or None when unknown or varying.

        Read from the est store's meta (``models[<state>]["std"]``, SI, written by the
        estimator), else from estimator.ini keys (``std_Dv_DVL_bias_x`` ...).  A model that varies
        (per-measurement quality file, depth-dependent posm bias) returns None: see
        :meth:`is_varying`.
        """
        spec = bias_spec(sensor)
        if self.is_varying(sensor):
            return None
        meta = self._meta_model(sensor)
        if meta is not None:
            return np.atleast_1d(np.asarray(meta["std"], dtype=float))
        vals = [self.models.get(k) for k in spec.std_keys]
        if any(v is None for v in vals):
            return None
        return np.array([float(v) for v in vals]) * spec.ini_scale

    def white_model(self, sensor: str):
        """Modelled white-noise std per axis (k,) SI, "varying", or None (aiding sensors)."""
        spec = registry.get(sensor)
        m = self.models.get(f"std_w_{sensor}")
        if isinstance(m, str) or self.varying.get(sensor, 0) >= 1:
            return "varying"
        if m is not None:
            return np.atleast_1d(np.asarray(m, dtype=float))
        vals = [self.models.get(k) for k in spec.white_keys]
        if not vals or any(v is None for v in vals):
            return None
        return np.array([float(v) for v in vals]) * spec.ini_scale

    def is_varying(self, sensor: str) -> bool:
        """True when the KF bias model of ``sensor`` varies along the run (guide 5.2.2, C.2.1.2):
        the estimator says so (meta ``"varying"``, ``sav_model_std_<state>``), an
        ``<sensor>_est_quality.txt`` has bias columns, or the posm bias is depth dependent."""
        spec = bias_spec(sensor)
        meta = self._meta_model(sensor)
        if (meta is not None and isinstance(meta.get("std"), str)) or \
                self.est_has(f"sav_model_std_{spec.state}"):
            return True
        if meta is not None:
            return False
        if self.varying.get(sensor, 0) > len(spec.axes):
            return True
        return self._depth_coefficient(sensor) is not None

    def _depth_coefficient(self, sensor: str):
        """``d std / d depth`` of the sensor's bias model from the estimator.ini values in
        ``models`` (the registry's ``bias_depth_coefficient``), None when constant or unknown."""
        try:
            defn = registry.get(sensor)
        except KeyError:
            return None
        if not hasattr(defn, "bias_depth_coefficient"):
            return None
        try:
            return defn.bias_depth_coefficient(_Keys(self.models))
        except (AttributeError, TypeError, ValueError):
            return None

    def bias_model_history(self, sensor: str, t):
        """Modelled bias std (len(t), k) SI at times ``t``: the estimator's ``sav_model_std_<state>``
        (on KF_tv), else constant, else from the est_quality file (rows = measurements, held
        until the next one), else depth * tan(angle) for a depth-dependent posm bias.  None when
        unknown."""
        spec = bias_spec(sensor)
        n = len(spec.axes)
        t = np.asarray(t, dtype=float)
        hist = self.est_get(f"sav_model_std_{spec.state}")
        kf = self.est_get("KF_tv")
        if hist is not None and kf is not None and len(hist) == len(kf):
            hist = np.asarray(hist, dtype=float).reshape(len(kf), -1)
            idx = np.clip(np.searchsorted(kf, t, side="right") - 1, 0, len(kf) - 1)
            return hist[idx]
        if not self.is_varying(sensor):
            c = self.bias_model(sensor)
            return None if c is None else np.broadcast_to(c, (t.size, n))
        if self.varying.get(sensor, 0) > n:
            q = self.quality(sensor)
            m = self.meas.get(sensor)
            if q is not None and m is not None and q.shape[0] == len(m.tv):
                cols = q[:, n:2 * n] * spec.ini_scale
                idx = np.clip(np.searchsorted(np.asarray(m.tv), t, side="right") - 1, 0, len(m.tv) - 1)
                return cols[idx]
            return None
        coef = self._depth_coefficient(sensor)
        src = self.best_source()
        if coef is None or src is None:
            return None
        z = geo.interp(t, self.state(src).tv, self.state(src).z)
        return np.repeat((np.abs(z) * coef)[:, None], n, axis=1)

    def quality(self, sensor: str):
        """The rows of ``<sensor>_est_quality.txt`` (n_meas, n_cols) or None."""
        path = find_file_ci(self.workdir, f"{sensor}_est_quality.txt")
        if path is None:
            return None
        from navlab.core.datafiles import read_matrix
        q = read_matrix(path)
        return np.asarray(q, dtype=float).reshape(len(q), -1)

    # ---- kind of working directory -------------------------------------------------------
    @property
    def kind(self) -> str:
        """``sim`` (truth only), ``sim+est``, ``real`` (estimates without truth), ``naveq_only``
        (navigation equations without KF), ``meas`` (measurements only) or ``empty``."""
        if self.sources:
            return "sim+est" if self.has_truth else "real"
        if self.has_naveq:
            return "naveq_only"
        if self.has_truth:
            return "sim"
        return "meas" if self.meas else "empty"

    @property
    def t_span(self):
        """(first, last) time [s] of whatever is loaded."""
        ts = [s.tv for s in ([self.truth] if self.truth is not None else []) + list(self._states.values())]
        ts += [self.meas_tv(s) for s in self.meas]
        ts = [t for t in ts if len(t)]
        if not ts:
            return (0.0, 0.0)
        return (min(float(t[0]) for t in ts), max(float(t[-1]) for t in ts))

    @cached_property
    def n_M0_E(self):
        """Origin of the M frame: the first position of the run (truth, else the best estimate,
        else naveq, else the first position measurement)."""
        for s in ("true", "smooth", "KF_u", "naveq_c"):
            st = self.state(s)
            if st is not None and len(st.tv):
                return st.n_E[0]
        for s in registry.aiding_sensors():
            if s.overlay == "n_E":
                p = self.meas_values(s.name)
                if p is not None:
                    return p[1][0]
        return None

    def meas_values(self, sensor: str):
        """(tv, values) of a sensor's measurement as stored (posm: n_E (N,3); depthm: z (N,);
        DVL: v_EB_B (N,3); cmps: yaw north (N,); ``gyro``/``acc``: the IMU increments), or
        None."""
        imu = registry.imu()
        if sensor in imu.parts:
            owner, name = imu.name, imu.parts[sensor][1]
        else:
            try:
                defn = registry.get(sensor)
            except KeyError:
                return None
            if not defn.has_files:
                return None
            owner, name = defn.name, defn.value_stem
        m = self.meas.get(owner)
        if m is None:
            return None
        vals = m.values
        if name not in vals:
            return None
        return np.asarray(m.tv, dtype=float), np.asarray(vals[name], dtype=float)


def residual_input(data, sensor: str):
    """(tv, values) of an aiding sensor's measurement as its definition's ``residual`` reads
    them (:meth:`navlab.sensors.base.AidingSensor.residual_values` of the stored values), or
    None."""
    m = data.meas_values(sensor)
    if m is None:
        return None
    defn = registry.get(sensor)
    sd = data.meas.get(defn.name)
    path = None if sd is None else getattr(sd, "files", {}).get(defn.value_stem)
    vals = defn.residual_values(m[1], path)
    return None if vals is None else (m[0], vals)


def meas_part(data, sensor: str):
    """(tv, values) of a measurement of ``sensor`` as :meth:`PlotData.meas_values`, reading
    only its own file when the sensor's files are not loaded yet (an IMU part: ``gyro`` or
    ``acc``, one of the IMU's two 100 Hz files)."""
    imu = registry.imu()
    if sensor in imu.parts and isinstance(data.meas, LazySensors) and imu.name in data.meas \
            and not data.meas.is_loaded(imu.name):
        got = data.meas.values(imu.name, imu.parts[sensor][1])
        return None if got is None else (got[0], np.asarray(got[1], dtype=float))
    return data.meas_values(sensor)


class _Keys:
    """Attribute access to a dict of estimator.ini values (for the registry's model hooks)."""

    def __init__(self, values: dict):
        self._v = values

    def __getattr__(self, key):
        try:
            return float(self._v[key])
        except KeyError:
            raise AttributeError(key) from None


# ---- loading ------------------------------------------------------------------------------
def _read_truth_files(files: dict) -> State:
    """The truth files (``files``: pos/att/vel -> path; guide's true_position.txt (t, lat, long,
    depth [rad, m]), true_attitude.txt (t, roll, pitch, yaw north [rad]), true_velocity.txt
    (t, v_EB_B [m/s])) as a State on the position file's times."""
    from navlab.core.datafiles import read_timed
    p = read_timed(files["pos"], 4)
    tv = p[:, 0]
    st = State(tv, geo.lat_long2n_E(p[:, 1], p[:, 2]), p[:, 3])
    if "att" in files:
        a = read_timed(files["att"], 4)
        st.roll, st.pitch, st.yaw = (geo.interp_angle(tv, a[:, 0], a[:, j]) if len(a) != len(tv)
                                     else a[:, j] for j in (1, 2, 3))
    if "vel" in files:
        v = read_timed(files["vel"], 4)
        st.v_EB_B = v[:, 1:4] if len(v) == len(tv) else geo.interp(tv, v[:, 0], v[:, 1:4])
    return st


def _read_models(workdir: Path, est) -> dict:
    """KF sensor models: the est store's meta (``models`` or top level), else estimator.ini."""
    models: dict = {}
    if est is not None:
        meta = dict(getattr(est, "meta", {}) or {})
        if isinstance(meta.get("models"), dict):
            models.update(meta["models"])
    if not models:
        ini = find_file_ci(workdir, "estimator.ini")
        if ini is not None:
            from navlab.core.ini import read_ini
            models.update({k: e.value for k, e in read_ini(ini).entries.items()})
    return models


def _varying(workdir: Path) -> dict:
    """sensor -> number of columns of its ``<sensor>_est_quality.txt``."""
    from navlab.core.datafiles import read_matrix
    out = {}
    for sensor in registry.aiding_names():
        path = find_file_ci(workdir, f"{sensor}_est_quality.txt")
        if path is not None:
            q = np.asarray(read_matrix(path), dtype=float)
            out[sensor] = 1 if q.ndim == 1 else q.shape[1]
    return out


def load_plot_data(workdir: str | os.PathLike) -> PlotData:
    """Open what ``workdir`` holds (see the module docstring); missing parts are simply absent.
    Large files are read only when a figure needs them."""
    from navlab.core import results
    from navlab.sensors.files import present_sensors
    workdir = Path(workdir)
    ddir = data_dir(workdir)
    meas = LazySensors(ddir, present_sensors(ddir) if ddir.is_dir() else ())
    est = results.load_results(workdir, store="est") if results.results_exist(workdir, "est") else None
    sim = results.load_results(workdir, store="sim") if results.results_exist(workdir, "sim") else None
    return PlotData(workdir, None, meas, est, sim, _read_models(workdir, est), _varying(workdir),
                    truth_source=TruthSource(ddir, sim))
