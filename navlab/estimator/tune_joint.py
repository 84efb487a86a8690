"""navlab-tune over several runs at once (docs/tuning.md "Several runs at once").

Independent runs of one vehicle and its sensors (sections of a mission, missions of a survey)
have independent innovations, so their likelihoods multiply: the sum of each run's -ln L
(:class:`navlab.estimator.tune.Tuner`) is minimised over one set of parameter values, with the
search and the Hessian intervals of :mod:`navlab.estimator.tune_search`.  Each run keeps its own
data, gate and initial state; every run's estimator.ini must hold the same start values.
"""

from __future__ import annotations

import math

import numpy as np

from navlab.core.errors import ConfigError, NavlabError
from navlab.estimator.tune import Evaluation, TuneResult, Tuner
from navlab.estimator.tune_search import hessian_ci, minimise

__all__ = ["JointTuner", "tune_joint"]


class JointTuner:
    """-ln L of several working directories (independent runs of one vehicle and its sensors:
    their likelihoods multiply) as one function of the same parameters: the sum of each one's
    :class:`Tuner`.  Each directory's estimator.ini must hold the same start values.

    Parameters
    ----------
    workdirs : sequence of path
        Two or more working directories.
    names : sequence of str
        The parameters (:func:`resolve_params`).
    gate : {"freeze", "off"}
        The innovation gate while tuning, per directory.
    """

    def __init__(self, workdirs, names, *, gate: str = "freeze"):
        self.tuners = [Tuner(wd, names, gate=gate) for wd in workdirs]
        if not self.tuners:
            raise ConfigError("name at least one working directory to tune")
        self.params = self.tuners[0].params
        self.notes = []
        for t in self.tuners:
            if [p.start for p in t.params] != [p.start for p in self.params]:
                names_ = ", ".join(p.name for p in t.params)
                raise ConfigError(f"{t.workdir}: the start values of {names_} differ from "
                                  f"those of {self.tuners[0].workdir}; joint tuning starts "
                                  "every run from the same estimator.ini values")
            self.notes += [f"{t.workdir.name}: {n}" for n in t.notes]
        self.last = []

    @property
    def n_evals(self) -> int:
        """Filter passes so far (all directories)."""
        return sum(t.n_evals for t in self.tuners)

    def evaluate(self, theta, verdict: bool = False) -> Evaluation:
        """The summed -ln L and rows, each measurement's NIS pooled over the runs (weighted by
        rows); the per-run evaluations in :attr:`last`; verdicts are per run (in ``last``)."""
        evs = [t.evaluate(theta, verdict) for t in self.tuners]
        self.last = evs
        rows = {}
        for e in evs:
            for m, k in e.rows.items():
                rows[m] = rows.get(m, 0) + k
        nis = {m: sum(e.nis.get(m, 0.0) * e.rows.get(m, 0) for e in evs) / k
               for m, k in rows.items()}
        nll = sum(e.nll for e in evs)
        return Evaluation(nll if math.isfinite(nll) else math.inf,
                          sum(e.n_rows for e in evs), nis, rows)


def tune_joint(workdirs, names, *, max_evals: int = 100, gate: str = "freeze",
               progress=None, hessian: bool = True) -> tuple:
    """Maximum-likelihood estimates of the named parameters from several runs at once (the sum
    of their -ln L, :class:`JointTuner`; otherwise as :func:`tune`).

    Parameters
    ----------
    workdirs : sequence of path
        The working directories (same start values in each estimator.ini).
    names : sequence of str
        estimator.ini keys or axis-triple names.
    max_evals : int
        Joint evaluations (one filter pass per directory each) the search may use at most.
    gate : {"freeze", "off"}
        The innovation gate while tuning.
    progress : callable, optional
        ``progress(n_evals, nll)`` after each joint evaluation.
    hessian : bool
        Make the Hessian and the 95 % intervals.

    Returns
    -------
    (TuneResult, list of (Evaluation, Evaluation))
        The joint result (its ``before``/``after`` summed, NIS pooled) and each run's own
        evaluations with their consistency verdicts at the start values and at the estimates.

    Raises
    ------
    navlab.core.errors.NavlabError
        Bad names, inputs, different start values, or a filter diverging at the start.
    """
    if int(max_evals) < 1:
        raise ConfigError(f"--max-evals must be >= 1, not {max_evals}", key="--max-evals")
    jt = JointTuner(workdirs, names, gate=gate)
    p = len(jt.params)
    before = jt.evaluate(np.zeros(p), verdict=True)
    parts_before = jt.last
    if not math.isfinite(before.nll):
        raise NavlabError("the filter diverges at the start values in one of the working "
                          "directories: make each run with navlab-est first")
    theta, ok, message = minimise(jt, p, int(max_evals), progress)
    after = jt.evaluate(theta, verdict=True)
    parts = list(zip(parts_before, jt.last))
    H = np.full((p, p), np.nan)
    ci = np.full((p, 2), np.nan)
    if hessian:
        H, ci = hessian_ci(jt, theta, after.nll, progress)
    res = TuneResult(jt.params, theta, H, ci, before, after, jt.n_evals, ok, message, jt.notes)
    return res, parts
