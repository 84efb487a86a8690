"""True navigation errors of an estimate against the simulator's truth, and the NEES.

Shared by navlab-batch's scores (:mod:`navlab.batch.metrics`) and the estimator's consistency
check (:mod:`navlab.estimator.consistency`): the true errors are computed in exactly the
estimator's error-state definitions (``dp_L``, ``dv_L``, ``eps_L`` in L_c, docs/estimator.md
section 1) by :func:`navlab.core.errorstate.nav_error_many` from the simulator's truth (the
results store ``data/results/sim``) and the estimate's saved variables (``data/results/est``
or the same names in memory); the NEES uses the saved covariance blocks ``sav_P_pos_<src>`` /
``sav_P_att_<src>`` of the same states.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navlab.core.errors import DataFileError
from navlab.core.errorstate import I_DP, nav_error_many
from navlab.core.pages import release_rows, take_rows_blocked

__all__ = ["RunErrors", "true_errors", "run_errors", "nees", "TIME_TOL_S"]

#: largest difference [s] between a KF time and the simulator step it is compared with
TIME_TOL_S = 1e-6


@dataclass
class RunErrors:
    """Per KF step: times t (N,) [s], the true 9 navigation error states e (N, 9) (dp_L m,
    dv_L m/s, eps_L rad), absolute errors (N,) per quantity in ``abs_err`` (``h`` horizontal,
    ``depth`` [m], ``roll``/``pitch``/``yaw`` [rad], ``vel`` [m/s]), predicted std (N,) per
    quantity in ``std`` (same units), and the covariance blocks P_pos (N, 3, 3) [m^2] and
    P_att (N, 3, 3) [rad^2]."""

    t: np.ndarray
    e: np.ndarray
    abs_err: dict
    std: dict
    P_pos: np.ndarray
    P_att: np.ndarray


def _truth_index(t_sim: np.ndarray, t: np.ndarray, store: Path) -> np.ndarray:
    i = np.clip(np.searchsorted(t_sim, t - TIME_TOL_S), 0, t_sim.size - 1)
    bad = np.abs(t_sim[i] - t) > TIME_TOL_S
    if bad.any():
        raise DataFileError(f"KF time {t[bad][0]:.9g} s is not a simulator time step: the "
                            "truth cannot be compared (was data/ rewritten after navlab-sim?)",
                            file=store)
    return i


def true_errors(est, sim, src: str = "KF_u", where=None) -> RunErrors:
    """True errors, predicted std and covariance blocks of the estimate ``src``.

    Parameters
    ----------
    est : mapping
        The estimator's variables (a :class:`navlab.core.results.Results` or a dict of the
        same names): ``KF_tv`` (N,) [s], ``sav_n_E_<src>`` (N, 3), ``sav_z_<src>`` [m],
        ``sav_wander_azimuth_<src>``, ``sav_roll/pitch/yaw_<src>`` [rad],
        ``sav_v_EB_B_<src>`` (N, 3) [m/s], ``sav_std_<q>_<src>``, ``sav_P_pos_<src>``,
        ``sav_P_att_<src>`` (N, 3, 3).
    sim : mapping
        The simulator's truth (``data/results/sim``): ``t`` [s], ``n_EB_E``, ``z``, ``R_EL``,
        ``R_LB``, ``v_EB_L``, ``roll``, ``pitch``, ``yaw_north``, ``v_EB_B``.
    src : str
        ``"KF_u"`` (real-time) or ``"smooth"``.
    where : path-like, optional
        Named in the error message (the working directory's data folder).

    Returns
    -------
    RunErrors
        Per KF step (N): the true error states, absolute errors, predicted stds, P blocks.

    Raises
    ------
    navlab.core.errors.DataFileError
        No covariance blocks of ``src``, or a KF time that is not a simulator step.
    """
    from navlab.core.nvector import n_E_and_wa2R_EL
    from navlab.core.rotation import rpy_north_and_wa2R_LB, wrap_pi
    where = Path(where) if where is not None else Path("data")
    g = lambda name: np.asarray(est[f"sav_{name}_{src}"], dtype=float)  # noqa: E731
    if f"sav_P_pos_{src}" not in est:
        raise DataFileError(f"the estimator results have no sav_P_pos_{src} (no {src} estimate, "
                            "or made by an older navlab-est)", file=where)
    t = np.asarray(est["KF_tv"], dtype=float)
    t_sim = sim["t"]
    i = _truth_index(np.asarray(t_sim, dtype=float), t, where / "results" / "sim")
    release_rows(t_sim, 0, len(t_sim))
    # the truth at the KF steps, read block by block with the pages handed back: a day at
    # 100 Hz would otherwise keep most of the simulator store's pages resident
    truth = lambda name: take_rows_blocked(sim[name], i)  # noqa: E731
    wa = g("wander_azimuth")
    R_EL = np.ascontiguousarray(n_E_and_wa2R_EL(g("n_E"), wa))
    R_LB = np.ascontiguousarray(rpy_north_and_wa2R_LB(g("roll"), g("pitch"), g("yaw"), wa))
    v_B = g("v_EB_B")
    v_L = np.ascontiguousarray(np.einsum("nij,nj->ni", R_LB, v_B))
    z = np.ascontiguousarray(g("z"))
    R_EL_t = truth("R_EL")
    R_EB_t = np.ascontiguousarray(R_EL_t @ truth("R_LB"))
    v_E_t = np.ascontiguousarray(np.einsum("nij,nj->ni", R_EL_t, truth("v_EB_L")))
    n_t = truth("n_EB_E")
    z_t = truth("z")
    e = nav_error_many(R_EL, z, R_LB, v_L, n_t, z_t, R_EB_t, v_E_t)
    P_pos, P_att = g("P_pos"), g("P_att")
    abs_err = {"h": np.hypot(e[:, I_DP], e[:, I_DP + 1]), "depth": np.abs(e[:, I_DP + 2])}
    for q, name in (("roll", "roll"), ("pitch", "pitch"), ("yaw", "yaw_north")):
        abs_err[q] = np.abs(wrap_pi(truth(name) - g(q)))
    abs_err["vel"] = np.linalg.norm(truth("v_EB_B") - v_B, axis=1)
    std = {"h": np.sqrt(P_pos[:, 0, 0] + P_pos[:, 1, 1]), "depth": np.sqrt(P_pos[:, 2, 2]),
           "roll": g("std_roll"), "pitch": g("std_pitch"), "yaw": g("std_yaw"),
           "vel": np.linalg.norm(g("std_v_EB_B"), axis=1)}
    return RunErrors(t=t, e=e, abs_err=abs_err, std=std, P_pos=P_pos, P_att=P_att)


def run_errors(workdir, src: str = "KF_u") -> RunErrors:
    """True errors of estimate ``src`` in ``workdir``, from its two results stores.

    Parameters
    ----------
    workdir : path-like
        A working directory holding ``data/results/est`` and ``data/results/sim``.
    src : str
        ``"KF_u"`` or ``"smooth"``.

    Returns
    -------
    RunErrors
        As :func:`true_errors`.

    Raises
    ------
    navlab.core.errors.DataFileError
        A missing store or variable, or KF times that are not simulator steps.
    """
    from navlab.core.results import load_results
    return true_errors(load_results(workdir, "est"), load_results(workdir, "sim"), src,
                       Path(workdir) / "data")


def nees(e: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Normalised estimation error squared per step.

    Parameters
    ----------
    e : (N, d) array_like
        True errors (state units).
    P : (N, d, d) array_like
        Their covariances (state units squared).

    Returns
    -------
    (N,) ndarray
        ``e_k^T P_k^-1 e_k``; chi-square with d degrees of freedom for a consistent filter.

    Examples
    --------
    >>> import numpy as np
    >>> float(nees(np.array([[1.0, 2.0]]), np.array([np.diag([1.0, 4.0])]))[0])
    2.0
    """
    e = np.asarray(e, dtype=float)
    x = np.linalg.solve(np.asarray(P, dtype=float), e[..., None])[..., 0]
    return np.einsum("ni,ni->n", e, x)
