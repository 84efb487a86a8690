"""navlab-allan's printed report: per axis the IEEE 952 readings of the Allan deviation, its joint
fit, the maximum-likelihood estimate with its spectrum test and the Cramer-Rao bound, which
estimate the ini lines take; then the ini lines with their units (navlab.preproc.allan_run)."""

from __future__ import annotations

import math

from navlab.preproc.allan_bound import noise_model_bound
from navlab.preproc.allan_ml import P_MISFIT
from navlab.sensors import registry

__all__ = ["format_report", "axis_keys"]

_DEG_SQRT_H = 180.0 / math.pi * 60.0      # rad/sqrt(s) -> deg/sqrt(h)
_DEG_H = 180.0 / math.pi * 3600.0         # rad/s -> deg/h


def axis_keys(a) -> tuple:
    """The ini keys of one analysed axis.

    Parameters
    ----------
    a : navlab.preproc.allan_run.AxisResult
        The axis (``name`` ``gyro_x`` .. ``acc_z``, ``group`` ``gyro`` or ``acc``).

    Returns
    -------
    tuple of str
        Its (white-noise, Markov std, time constant) keys, e.g. ``pd_mn_gyro_x``,
        ``std_Domg_gyro_bias_x``, ``T_Domg_gyro_bias_x``.
    """
    bias = registry.imu().parts[a.group][0]
    j = "xyz".index(a.name[-1])
    return bias.white_keys[j], bias.std_keys[j], bias.T_keys[j]


def _q_text(group: str, q: float) -> str:
    if group == "gyro":
        return f"q = {q:.4g} rad/s = {q * _DEG_H:.4g} deg/h"
    return f"q = {q:.4g} m/s^2 = {q / 9.80665e-3:.4g} mg"


def _ml_lines(a) -> list[str]:
    """The ML estimate, its spectrum test and the Cramer-Rao bound of the record."""
    ml = a.ml
    r = ml.rel_std
    verdict = "fits" if ml.p_fit >= P_MISFIT else "DOES NOT FIT"
    lines = [f"%   ML (Whittle likelihood) white + Markov: N = {ml.N:.4g} (+-{100 * r['N']:.2g} "
             f"%), {_q_text(a.group, ml.q)} (+-{100 * r['q']:.2g} %), T = {ml.T:.4g} s "
             f"(+-{100 * r['T']:.2g} %); spectrum test over {ml.dof + 3} bands: p = "
             f"{ml.p_fit:.2g}, {verdict}; likelihood ratio over white noise alone "
             f"{ml.lr_white:.3g}, over a random walk {ml.lr_rw:.3g}"]
    b = noise_model_bound(ml.N, ml.q, ml.T, a.curve.h, a.curve.duration)
    used = ("" if ml.m == 1 else f"; the fit used averages of {ml.m} samples (memory), whose own "
            f"bound is its +- above")
    lines.append(f"%   Cramer-Rao bound of a record this long at the ML estimate (no estimator "
                 f"does better): N +-{100 * b.N:.2g} %, q +-{100 * b.q:.2g} %, T +-"
                 f"{100 * b.T:.2g} % (T within 10 % with probability {b.within(0.1):.2f})"
                 f"{used}")
    return lines + [f"%   NOTE (ML): {n}" for n in ml.notes]


def _axis_lines(a) -> list[str]:
    f, r = a.fit, a.fit.rel_std
    if a.group == "gyro":
        n = f"ARW N = {f.N:.4g} rad/sqrt(s) = {f.N * _DEG_SQRT_H:.4g} deg/sqrt(h)"
        b = f"bias instability B = {f.B:.4g} rad/s = {f.B * _DEG_H:.4g} deg/h"
        k = f"RRW K = {f.K:.4g} rad/s/sqrt(s) = {f.K * _DEG_H * 60:.4g} deg/h/sqrt(h)"
    else:
        n = f"VRW N = {f.N:.4g} m/s^(3/2) = {f.N * 60:.4g} m/s/sqrt(h)"
        b = f"bias instability B = {f.B:.4g} m/s^2 = {f.B / 9.80665e-3:.4g} mg"
        k = f"RRW K = {f.K:.4g} m/s^(5/2)"
    bound = " (no floor; the longest tau: an upper bound)" if f.B_at_end else ""
    lines = [f"% {a.name}: {n}; {b} at tau = {f.tau_B:.4g} s{bound}; "
             + (k if math.isfinite(f.K) else "no +1/2 slope (RRW) region"),
             f"%   Allan fit white + Markov{' + RRW' if f.K_fit > 0 else ''}: N = {f.N_fit:.4g} "
             f"(+-{100 * r['N']:.2g} %), {_q_text(a.group, f.q)} (+-{100 * r['q']:.2g} %), "
             f"T = {f.T:.4g} s (+-{100 * r['T']:.2g} %), chi2/point {f.chi2:.2g}"]
    lines += [f"%   NOTE (Allan fit): {n}" for n in f.notes]
    if a.ml is not None:
        lines += _ml_lines(a)
    elif f.N_fit > 0 and f.q > 0 and f.T > 0:
        b = noise_model_bound(f.N_fit, f.q, f.T, a.curve.h, a.curve.duration)
        lines.append(f"%   Cramer-Rao bound of a record this long for that model (no "
                     f"estimator does better): N +-{100 * b.N:.2g} %, q +-{100 * b.q:.2g} %, "
                     f"T +-{100 * b.T:.2g} %")
    lines.append(f"%   ini lines of {a.name}: {_source(a)}")
    return lines


def _source(a) -> str:
    """Which estimate the ini lines of an axis take, and why."""
    if a.uses_ml:
        return "the ML estimate"
    if a.ml is None:
        return "the Allan fit"
    return ("the Allan fit (the ML model does not fit this axis: see its NOTE; these values "
            "are a curve fit of a model the data do not follow, check the figure)")


def format_report(rec, axes: list, values: dict) -> str:
    """The printed report.

    Parameters
    ----------
    rec : navlab.preproc.allan_run.ImuRecord
        The record analysed.
    axes : list of navlab.preproc.allan_run.AxisResult
        The analysed axes.
    values : dict of str to float
        :func:`ini_values` of them.

    Returns
    -------
    str
        A comment block per axis (IEEE readings in ini and datasheet units, the Allan joint
        fit and the ML estimate with their relative stds, the spectrum test, the Cramer-Rao
        bound, notes, which estimate the ini lines take), then the ini lines with their units
        and that estimate's name.
    """
    from navlab.sensors import configs
    specs = {**_key_units(registry.imu().sim_config), **_key_units(configs.estimator_config())}
    lines = [f"% navlab-allan: {rec.source}, {rec.duration:.6g} s at {1.0 / rec.h:.6g} Hz "
             f"({rec.omg_IB_B.shape[0]} samples)"]
    for a in axes:
        lines += _axis_lines(a)
    lines.append("% estimator.ini and IMU_sim.ini (the same keys in both):")
    width = max((len(k) for k in values), default=0)
    label = {key: ("ML" if a.uses_ml else "Allan fit") for a in axes for key in axis_keys(a)}
    for key, v in values.items():
        lines.append(f"{key:<{width}} = {v:.4g}   % {specs.get(key, '')}{_display(key, v)}"
                     f"; {label.get(key, '')}")
    return "\n".join(lines)


def _display(key: str, v: float) -> str:
    """The datasheet unit of an ini value, as a comment tail."""
    if key.startswith("pd_mn_gyro"):
        return f" = {v * _DEG_SQRT_H:.4g} deg/sqrt(h)"
    if key.startswith("pd_mn_acc"):
        return f" = {v * 60:.4g} m/s/sqrt(h)"
    if key.startswith("std_Domg_gyro"):
        return f" = {v * _DEG_H:.4g} deg/h"
    if key.startswith("std_Df_acc"):
        return f" = {v / 9.80665e-3:.4g} mg"
    return ""


def _key_units(cls) -> dict:
    """{ini key: unit} of an ini dataclass (its KeySpecs)."""
    from navlab.core.config.base import key_specs
    return {k: spec.unit for k, spec in key_specs(cls).items()}
