"""navlab-tune: maximum-likelihood noise parameters from a run's innovations (docs/tuning.md).

The Kalman filter's innovations ``nu_k`` with their predicted covariances ``S_k`` factor the
likelihood of all measurements given the noise parameters theta (the prediction-error
decomposition; Schweppe 1965, Harvey 1989 ch. 3, Saerkkae 2013 sec. 12.1):

    ``-ln L(theta) = sum_k 0.5 (ln det S_k + nu_k^T S_k^-1 nu_k + m_k ln 2 pi)``

over the KF steps k with m_k > 0 processed measurement rows.  The compiled filter records each
step's term (:attr:`navlab.estimator.kalman.FilterResult.nll`), so one evaluation of -ln L is
one forward pass of the filter (no history, no smoother, nothing written).  The parameters are
estimator.ini keys named by the user; each is estimated as a scale ``exp(theta_i)`` of its
start value (the estimator.ini value), so an axis-triple name (``pd_mn_gyro``: the keys
``pd_mn_gyro_x/_y/_z``) keeps the ratio of its axes and one axis is tuned by its own key
(``pd_mn_gyro_z``).  theta is bounded to ``+- ln(MAX_FACTOR)`` and minimised with L-BFGS-B
(scipy.optimize, forward-difference gradients of step ``GRAD_STEP``) within a number of filter
passes; the 95 % interval of each parameter is ``exp(theta +- 1.96 sqrt(diag(H^-1)))`` times the
start value, H the Hessian of -ln L in theta by central differences of step ``HESS_STEP``
(``2 p^2 + 1`` passes more for p parameters).

The innovation gate makes -ln L discontinuous (an event enters or leaves it when its innovation
crosses the threshold): with ``gate="freeze"`` (default) a first pass at the start values with
the gates of estimator.ini decides, the aiding-sensor measurements it rejects are left out of
every later pass and the gates are off in them (a pseudo-measurement's rejected events cannot be
left out: its gate is simply off); ``gate="off"`` turns every gate off and uses every
measurement.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.core import datafiles
from navlab.core.config.base import key_specs
from navlab.core.errors import ConfigError, NavlabError
from navlab.core.workdir import find_file_ci
from navlab.estimator.covariance import make_cov_matrix
from navlab.estimator.inputs import EstimatorInputs, bias_model, read_inputs
from navlab.estimator.kalman import FilterOptions, run_filter
from navlab.estimator.tune_search import (GRAD_STEP, HESS_STEP, MAX_FACTOR, hessian_ci,
                                          minimise)
from navlab.sensors import configs, registry
from navlab.sensors.gating import gate_key

__all__ = ["TuneParam", "Evaluation", "TuneResult", "Tuner", "resolve_params", "tune",
           "result_table", "write_estimates", "run_tune", "MAX_FACTOR", "GRAD_STEP",
           "HESS_STEP", "TUNABLE_CHECKS"]

TUNABLE_CHECKS = ("std", "T", "positive", "nonneg")     # ini checks of a noise parameter


@dataclass(frozen=True)
class TuneParam:
    """One tuned parameter: the ``name`` the user gave, the estimator.ini ``keys`` it scales
    (one key, or an axis triple/pair), their ``start`` values (ini units, e.g. rad/sqrt(s),
    m, deg, s) and ``unit``."""

    name: str
    keys: tuple
    start: tuple
    unit: str

    def values(self, scale: float) -> tuple:
        """The keys' values [ini units] at ``scale`` times the start values."""
        return tuple(float(v) * scale for v in self.start)


@dataclass(frozen=True)
class Evaluation:
    """-ln L at one parameter vector: ``nll`` (the sum over the steps in the window), ``n_rows``
    measurement rows in it, per measurement ``nis`` (mean normalised innovation squared per
    row, from the standardized innovations: 1 when the model fits) and ``rows``; with
    ``verdict=True`` also ``verdicts`` {measurement: the consistency verdict of
    navlab.estimator.consistency, e.g. "consistent"} of the pass (over the whole run)."""

    nll: float
    n_rows: int
    nis: dict
    rows: dict
    verdicts: dict = dataclasses.field(default_factory=dict)


@dataclass
class TuneResult:
    """Result of :func:`tune`: the ``params``; ``theta`` (p,) the estimates as ln(value /
    start); ``hessian`` (p, p) of -ln L in theta (NaN when not made); ``ci`` (p, 2) the 95 %
    interval of each scale (NaN: not determined); ``before``/``after`` (:class:`Evaluation`
    at the start values and at the estimates); ``n_evals`` filter passes; ``converged`` and
    the optimiser's ``message``; ``notes`` (gate, window)."""

    params: list
    theta: np.ndarray
    hessian: np.ndarray
    ci: np.ndarray
    before: Evaluation
    after: Evaluation
    n_evals: int
    converged: bool
    message: str
    notes: list

    @property
    def scale(self) -> np.ndarray:
        """The estimated scale of each parameter's start values."""
        return np.exp(self.theta)

    def estimates(self) -> dict:
        """{ini key: estimated value [ini units]} of every tuned key."""
        out = {}
        for p, s in zip(self.params, self.scale):
            out.update(zip(p.keys, p.values(float(s))))
        return out


def _axis_keys(cfg, name: str) -> tuple:
    """The axis keys ``name_x, name_y[, name_z]`` of cfg, or () when it has none."""
    keys = tuple(f"{name}_{a}" for a in "xyz" if hasattr(cfg, f"{name}_{a}"))
    return keys if len(keys) >= 2 and keys[0].endswith("_x") else ()


def resolve_params(cfg, names) -> list:
    """The :class:`TuneParam` of each name: an estimator.ini key, or the common name of an axis
    triple (``pd_mn_gyro`` for ``pd_mn_gyro_x/_y/_z``).

    Raises
    ------
    navlab.core.errors.ConfigError
        An unknown name, a key that is no noise parameter (std, power density, time constant),
        a start value that is not finite and > 0, or a key named twice.
    """
    specs = key_specs(cfg)
    if not names:
        raise ConfigError("name at least one estimator.ini key to tune (e.g. pd_mn_gyro "
                          "std_w_posm_dp std_w_DVL; docs/tuning.md)")
    out, seen = [], set()
    for name in names:
        keys = (name,) if name in specs else _axis_keys(cfg, name)
        if not keys:
            raise ConfigError(f"{name} is not an estimator.ini key (nor the common name of an "
                              "axis triple such as pd_mn_gyro); see docs/ini-reference.md",
                              key=name)
        for k in keys:
            sp = specs[k]
            if sp.check not in TUNABLE_CHECKS:
                raise ConfigError(f"{k} is not a noise parameter (its check is "
                                  f"'{sp.check}'): navlab-tune estimates stds, power densities "
                                  "and time constants", key=k)
            v = float(getattr(cfg, k))
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{k} = {v:g}: the start value of a tuned key must be finite "
                                  "and > 0 (it is tuned as a scale of it)", key=k)
            if k in seen:
                raise ConfigError(f"{k} is named twice", key=k)
            seen.add(k)
        out.append(TuneParam(name, keys, tuple(float(getattr(cfg, k)) for k in keys),
                             specs[keys[0]].unit))
    return out


def _gates_off(cfg):
    """cfg with every measurement's innovation gate off."""
    ch = {gate_key(m.name): 0.0 for m in registry.measurements()
          if hasattr(cfg, gate_key(m.name))}
    return dataclasses.replace(cfg, **ch)


class Tuner:
    """-ln L of a working directory's data as a function of the tuned parameters.

    The inputs are read once (:func:`navlab.estimator.inputs.read_inputs`); each call of
    :meth:`evaluate` puts the parameter values into a copy of estimator.ini's configuration,
    rebuilds what depends on it (IMU power densities, the bias models, the white-noise stds of
    the sensors without a quality file, the models' parameters, P0 when navlab-est would make
    it from cov_matrix.ini) and runs the forward filter without history.

    Parameters
    ----------
    workdir : path
        The working directory (estimator.ini, data/, cov_matrix.ini ...).
    names : sequence of str
        The parameters (:func:`resolve_params`).
    window : (t0, t1) or None
        Only the steps with ``t0 <= t <= t1`` [s] count; the filter runs from the start to t1.
    gate : {"freeze", "off"}
        The innovation gate during tuning (module docstring).
    """

    def __init__(self, workdir, names, *, window=None, gate: str = "freeze"):
        self.workdir = Path(workdir)
        inp = read_inputs(self.workdir)
        cfg = inp.cfg
        if cfg.naveq_only:
            raise ConfigError("naveq_only = 1: there is no filter, so no likelihood to tune",
                              key="naveq_only")
        if gate not in ("freeze", "off"):
            raise ConfigError(f"gate must be 'freeze' or 'off', not {gate!r}", key="--gate")
        self.params = resolve_params(cfg, names)
        self.window = None if window is None else (float(window[0]), float(window[1]))
        self.notes = []
        if int(getattr(cfg, "yaw_search_hypotheses", 1)) > 1:
            self.notes.append(f"yaw_search_hypotheses = {int(cfg.yaw_search_hypotheses)}: the "
                              "filter starts at estimator.ini's yaw_deg (no initial-yaw search "
                              "while tuning)")
        if self.window is not None:
            inp = self._cut(inp)
        self._check_quality_files(inp)
        self.opts = FilterOptions(n_reset=int(cfg.n_of_k_KF_per_reset),
                                  max_KF_interval_s=float(cfg.max_KF_interval_s),
                                  intervals=inp.intervals, continuous=inp.continuous,
                                  interval_rates=inp.interval_rates,
                                  keep_history=False)
        self._cov = None
        self._P0_file = None
        if cfg.initial_P_KF_from_file:
            if cfg.auto_create_cov_matrix:
                self._cov = configs.load_cov_matrix_config(self.workdir)
            else:
                from navlab.estimator.inputs import initial_covariance
                self._P0_file = initial_covariance(self.workdir, inp)[0]
        self.base = inp
        self.n_evals = 0
        gated = [m.name for m in registry.measurements()
                 if float(getattr(cfg, gate_key(m.name), 0.0) or 0.0) > 0]
        if gated and gate == "freeze":
            self.base = self._freeze(inp, gated)
        elif gated:
            self.notes.append(f"innovation gates of {', '.join(gated)} off while tuning "
                              "(--gate off): every measurement is in the likelihood")
        self.base = dataclasses.replace(self.base, cfg=_gates_off(self.base.cfg))

    # ---------------------------------------------------------------------- set-up --------
    def _cut(self, inp: EstimatorInputs) -> EstimatorInputs:
        t0, t1 = self.window
        if not t1 > t0:
            raise ConfigError(f"the window {t0:g} .. {t1:g} s is empty", key="--window")
        k_stop = int(np.searchsorted(inp.imu_tv, t1, side="right")) - 1
        k_stop = min(k_stop, inp.k_stop)
        if k_stop <= inp.k_start + 1 or t0 > float(inp.imu_tv[k_stop]):
            raise ConfigError(f"the window {t0:g} .. {t1:g} s holds no KF steps of the run "
                              f"({inp.t_start:g} .. {float(inp.imu_tv[inp.k_stop]):g} s)",
                              key="--window")
        self.notes.append(f"likelihood of the steps in {t0:g} .. {t1:g} s (filter from "
                          f"{inp.t_start:g} s)")
        return dataclasses.replace(inp, k_stop=k_stop)

    def _check_quality_files(self, inp: EstimatorInputs) -> None:
        """A tuned key whose value a quality file overrides is an error (it would change
        nothing); which series' white noise and bias model come from a file is kept."""
        self._from_file = {}
        keys = {k for p in self.params for k in p.keys}
        for s, ser in inp.series.items():
            if find_file_ci(self.workdir, datafiles.est_quality_name(s)) is None:
                continue
            defn = registry.get(s)
            fixed = set(defn.white_keys)
            if ser.quality_varies and defn.bias is not None:
                fixed |= set(defn.bias.std_keys) | set(defn.bias.T_keys)
            self._from_file[s] = ser.quality_varies
            bad = sorted(keys & fixed)
            if bad:
                raise ConfigError(f"{', '.join(bad)}: {datafiles.est_quality_name(s)} gives "
                                  f"{s}'s noise per measurement, the estimator.ini value is not "
                                  "used; remove the file to tune the key", key=bad[0])

    def _freeze(self, inp: EstimatorInputs, gated) -> EstimatorInputs:
        """The first pass with the gates; its rejected aiding-sensor measurements left out."""
        fr = self._run(inp, self._P0(inp.cfg, inp))
        series = dict(inp.series)
        n_rej = 0
        for name, rej in fr.rejected.items():
            if rej[0].size == 0:
                continue
            n_rej += rej[0].size
            ser = series.get(name)
            if ser is None:
                self.notes.append(f"{name}: {rej[0].size} event(s) rejected at the start values; "
                                  "its gate is off while tuning (a pseudo-measurement)")
                continue
            keep = ~np.isin(ser.tv, rej[0])
            series[name] = dataclasses.replace(ser, tv=ser.tv[keep], values=ser.values[keep],
                                               std_w=ser.std_w[keep], std_b=ser.std_b[keep],
                                               T_b=ser.T_b[keep])
            self.notes.append(f"{name}: the {int((~keep).sum())} measurement(s) its gate "
                              "rejected at the start values are left out while tuning")
        if n_rej == 0:
            self.notes.append(f"gates of {', '.join(gated)}: nothing rejected at the start "
                              "values; off while tuning")
        return dataclasses.replace(inp, series=series)

    # ---------------------------------------------------------------------- one pass ------
    def config(self, theta):
        """estimator.ini's configuration with each parameter at ``exp(theta_i)`` times its
        start value (the gates off)."""
        ch = {}
        for p, th in zip(self.params, np.asarray(theta, dtype=float)):
            ch.update(zip(p.keys, p.values(math.exp(th))))
        return dataclasses.replace(self.base.cfg, **ch)

    def inputs(self, cfg) -> EstimatorInputs:
        """The inputs with everything that depends on estimator.ini taken from ``cfg``."""
        base = self.base
        layout = base.layout
        bstd, bT = bias_model(cfg, layout)
        series = {}
        for s, ser in base.series.items():
            defn = registry.get(s)
            n = ser.tv.size
            ch = {}
            if s not in self._from_file:
                ch["std_w"] = np.tile(defn.white_std(cfg), (n, 1))
            if not self._from_file.get(s, False):
                sl = layout.bias_slice(s)
                ch["std_b"] = np.tile(bstd[sl], (n, 1))
                ch["T_b"] = np.tile(bT[sl], (n, 1))
            series[s] = dataclasses.replace(ser, **ch)
        return dataclasses.replace(base, cfg=cfg, series=series, pd_gyro=cfg.vec("pd_mn_gyro"),
                                   pd_acc=cfg.vec("pd_mn_acc"), bias_std=bstd, bias_T=bT,
                                   pd_acc_per_speed=float(cfg.pd_mn_acc_per_speed))

    def _P0(self, cfg, inp) -> np.ndarray:
        """P0 as navlab-est would use it with ``cfg`` (initial_covariance, nothing written)."""
        if self._P0_file is not None:
            return self._P0_file
        if self._cov is not None:
            return make_cov_matrix(cfg, self._cov, inp.layout)
        P0 = np.zeros((inp.layout.n, inp.layout.n))
        b = inp.layout.n_nav
        P0[b:, b:] = np.diag(inp.bias_std ** 2)
        return P0

    def _run(self, inp, P0):
        self.n_evals += 1
        return run_filter(inp, inp.nav0(), P0, self.opts)

    def evaluate(self, theta, verdict: bool = False) -> Evaluation:
        """-ln L and the mean NIS per measurement at ``theta`` (one filter pass); a filter
        whose state stops being finite gives ``nll = inf``; ``verdict``: also each
        measurement's consistency verdict."""
        cfg = self.config(theta)
        inp = self.inputs(cfg)
        try:
            fr = self._run(inp, self._P0(cfg, inp))
        except NavlabError as exc:
            if "no longer finite" not in str(exc):
                raise
            return Evaluation(math.inf, 0, {}, {})
        t = fr.schedule.t
        inwin = np.ones(t.size, dtype=bool) if self.window is None else \
            (t >= self.window[0]) & (t <= self.window[1])
        nll = float(np.sum(fr.nll[inwin]))
        nis, rows = {}, {}
        for s, rec in fr.innov.items():
            tv, w, sig = rec[0], rec[2], rec[3]        # t, standardized, predicted std, ...
            sel = np.ones(tv.size, dtype=bool) if self.window is None else \
                (tv >= self.window[0]) & (tv <= self.window[1])
            ok = sig[sel] > 0
            k = int(np.count_nonzero(ok))
            if k:
                rows[s] = k
                nis[s] = float(np.sum(w[sel][ok] ** 2) / k)
        verdicts = {}
        if verdict:
            from navlab.estimator.consistency import assess_measurement
            verdicts = {m: assess_measurement(m, rec, cfg=cfg).verdict
                        for m, rec in fr.innov.items() if rec[0].size}
        return Evaluation(nll if math.isfinite(nll) else math.inf, sum(rows.values()), nis,
                          rows, verdicts)


def tune(workdir, names, *, max_evals: int = 100, window=None, gate: str = "freeze",
         progress=None, hessian: bool = True) -> TuneResult:
    """Maximum-likelihood estimates of the named estimator.ini parameters (module docstring).

    Parameters
    ----------
    workdir : path
        The working directory.
    names : sequence of str
        estimator.ini keys, or axis-triple names (``pd_mn_gyro``); see :func:`resolve_params`.
    max_evals : int
        Filter passes the optimiser may use at most (the Hessian takes ``2 p^2 + 1`` more).
    window : (t0, t1) or None
        Tune on the measurements of this time window [s] only.
    gate : {"freeze", "off"}
        The innovation gate while tuning.
    progress : callable, optional
        ``progress(n_evals, nll)`` after each filter pass.
    hessian : bool
        Make the Hessian and the 95 % intervals (False: NaN).

    Returns
    -------
    TuneResult
        Estimates, intervals, the before/after evaluations.

    Raises
    ------
    navlab.core.errors.NavlabError
        Bad names, inputs or window (before any filter pass of the search).
    """
    if int(max_evals) < 1:
        raise ConfigError(f"--max-evals must be >= 1, not {max_evals}", key="--max-evals")
    tuner = Tuner(workdir, names, window=window, gate=gate)
    p = len(tuner.params)
    before = tuner.evaluate(np.zeros(p), verdict=True)
    if not math.isfinite(before.nll):
        raise NavlabError("the filter diverges at the start values of estimator.ini: make it "
                          "run with navlab-est first")
    if progress is not None:
        progress(tuner.n_evals, before.nll)
    theta, ok, message = minimise(tuner, p, int(max_evals), progress)
    after = tuner.evaluate(theta, verdict=True)
    H = np.full((p, p), np.nan)
    ci = np.full((p, 2), np.nan)
    if hessian:
        H, ci = hessian_ci(tuner, theta, after.nll, progress)
    return TuneResult(tuner.params, theta, H, ci, before, after, tuner.n_evals, ok, message,
                      tuner.notes)


# ------------------------------------------------------------------ table, estimator.ini -------
def _fmt_values(vals) -> str:
    vals = [float(v) for v in vals]
    return f"{vals[0]:.4g}" if all(v == vals[0] for v in vals) else \
        "/".join(f"{v:.4g}" for v in vals)


def result_table(res: TuneResult) -> str:
    """The before/after table navlab-tune prints (docs/tuning.md): each parameter's start value,
    estimate and 95 % interval [ini units], then -ln L, the measurement rows and each
    measurement's mean NIS per row (1 when the noise model fits) at the start and at the
    estimate."""
    w = max([len(p.name) for p in res.params] + [14])
    lines = [f"{'parameter':<{w}}  {'unit':<12} {'start':>10}  {'estimate':>10}  95 % interval"]
    for p, s, ci in zip(res.params, res.scale, res.ci):
        iv = "not determined" if not np.all(np.isfinite(ci)) else \
            f"{_fmt_values(p.values(ci[0]))} .. {_fmt_values(p.values(ci[1]))}"
        lines.append(f"{p.name:<{w}}  {p.unit:<12} {_fmt_values(p.start):>10}  "
                     f"{_fmt_values(p.values(float(s))):>10}  {iv}")
    lines.append("")
    lines.append(f"{'':<{w}}  {'':<12} {'before':>10}  {'after':>10}")
    b, a = res.before, res.after
    lines.append(f"{'-ln L':<{w}}  {'':<12} {b.nll:>10.6g}  {a.nll:>10.6g}")
    for s in sorted(set(b.nis) | set(a.nis)):
        name = f"NIS/d {s}"
        lines.append(f"{name:<{w}}  {f'{b.rows.get(s, 0)} rows':<12} "
                     f"{b.nis.get(s, math.nan):>10.3f}  {a.nis.get(s, math.nan):>10.3f}")
    for s in sorted(set(b.verdicts) | set(a.verdicts)):
        lines.append(f"{'verdict ' + s:<{w}}  {'':<12} {b.verdicts.get(s, '-'):>10}  "
                     f"{a.verdicts.get(s, '-'):>10}")
    lines.append("")
    lines.append(f"{res.n_evals} filter passes; "
                 + ("converged" if res.converged else f"not converged: {res.message}"))
    lines += res.notes
    return "\n".join(lines)


def write_estimates(workdir, res: TuneResult) -> Path:
    """Put the estimates into estimator.ini: only the value texts of the tuned keys change (a key
    the file lacks is appended), the old file is kept as ``estimator.ini.bak``; the new file
    is written atomically in its own encoding (:func:`navlab.core.ini.update_values`).
    Returns its path."""
    from navlab.core.ini import update_values
    path = find_file_ci(workdir, configs.estimator_config().FILENAME)
    if path is None:
        raise ConfigError("estimator.ini not found", file=Path(workdir) / "estimator.ini")
    values = {key: f"{v:.6g}" for key, v in res.estimates().items()}
    return update_values(path, values, backup=True, append_note="(navlab-tune)")


def run_tune(workdir, names, *, max_evals: int = 100, window=None, gate: str = "freeze",
             write: bool = False, quiet: bool = False) -> tuple:
    """navlab-tune: :func:`tune` with a progress bar, the table (:func:`result_table`) and, with
    ``write``, the estimates into estimator.ini (:func:`write_estimates`).

    Parameters
    ----------
    workdir : path
        The working directory.
    names : sequence of str
        The parameters (estimator.ini keys or axis-triple names).
    max_evals : int
        Filter passes of the search at most.
    window : (t0, t1) or None
        Time window of the likelihood [s].
    gate : {"freeze", "off"}
        The innovation gate while tuning.
    write : bool
        Write the estimates into estimator.ini (whether the search converged or not: the
        table says which).
    quiet : bool
        No progress bar.

    Returns
    -------
    (TuneResult, str)
        The result and its table.
    """
    from navlab.plot.progress import progress_bar
    p = len(names)
    total = int(max_evals) + 2 * p * p + 3
    bar = progress_bar(total, "navlab-tune", not quiet, unit="pass", delay=1.0)

    def prog(n, nll):
        if bar is not None:
            bar.total = max(bar.total, n)
            bar.update(n - bar.n)
            bar.set_postfix_str(f"-ln L {nll:.8g}")
    try:
        res = tune(workdir, names, max_evals=max_evals, window=window, gate=gate,
                   progress=prog)
    finally:
        if bar is not None:
            bar.close()
    text = result_table(res)
    if write:
        path = write_estimates(workdir, res)
        text += f"\nwritten to {path.name} (the old file: {path.name}.bak)"
    return res, text
