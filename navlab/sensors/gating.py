"""Innovation gating: the filter's own defence against a wild point preproc missed.

Every measurement (aiding sensor or pseudo-measurement) has one estimator.ini key
``innov_gate_<name>_pct`` (default 0: no gate, the 2003 NavLab's behaviour).  With a probability
P [%] set, each of its measurement events (its rows at one KF step) is tested before the update:
the normalised innovation squared ``d2 = nu^T S_s^-1 nu`` (``nu = z - H x`` its innovation,
``S_s`` its block of ``S = H P- H^T + R``) is compared with the chi-square quantile of P with as
many degrees of freedom as the event has rows; above it, the event is rejected: not processed,
counted in the log and the summary, and stored with the results (docs/results.md,
docs/estimator.md section 4).  A correct model exceeds the 99.99 % quantile once in 10 000
events.  ``innov_gate_max_in_row`` (default 0: no limit) bounds the rejections of one
measurement in a row: the next one is processed whatever its innovation, so a filter that has
drifted away (after an outage, a wrong initial heading) is pulled back instead of locking out
every later measurement.
"""

from __future__ import annotations

import numpy as np

from navlab.core.config.base import KeyFields, Section, key_fields

__all__ = ["gate_key", "gate_keys", "gate_thresholds", "gate_max_run", "MAX_IN_ROW"]

#: the estimator.ini key of the limit of rejections in a row
MAX_IN_ROW = "innov_gate_max_in_row"

_S = Section("Innovation gating (chi-square test of each measurement's innovation, navlab "
             "extension)")


def gate_key(name: str) -> str:
    """The estimator.ini key of the gate of measurement ``name``."""
    return f"innov_gate_{name}_pct"


def gate_keys(measurements) -> KeyFields:
    """One gate key per measurement (module docstring), default 0 (off), and the limit of
    rejections in a row."""
    keys = {gate_key(m.name): _S.key(
        "%", f"reject a {m.name} measurement whose innovation is beyond the chi-square quantile "
        "of this probability; 0: no gate", "nonneg", default=0.0, ext=True)
        for m in measurements}
    keys[MAX_IN_ROW] = _S.key(
        "-", "after this many rejections of a measurement in a row its next one is processed "
        "anyway (0: no limit)", "count0", default=0, ext=True)
    return key_fields(**keys)


def gate_max_run(cfg) -> int:
    """``innov_gate_max_in_row`` of estimator.ini ``cfg`` (0: no limit; 0 without cfg)."""
    return int(getattr(cfg, MAX_IN_ROW, 0)) if cfg is not None else 0


def gate_thresholds(cfg, measurements, max_rows: int) -> np.ndarray:
    """(C, max_rows + 1) thresholds on ``d2``: row c = measurement code c, column m = events of m
    rows (chi-square quantile of the key's probability, m degrees of freedom); inf where the gate
    is off (key 0, or ``cfg`` None).  A probability of 100 % or more is a ConfigError naming the
    key."""
    out = np.full((len(measurements), max_rows + 1), np.inf)
    if cfg is None:
        return out
    from scipy.special import chdtri        # chi-square quantile (scipy.stats: +0.6 s import)
    for c, m in enumerate(measurements):
        key = gate_key(m.name)
        p = float(getattr(cfg, key, 0.0))
        if p == 0.0:
            continue
        if not p < 100.0:
            raise cfg.error(key, f"{key} = {p:g} %: a gate probability must be below 100 % "
                            "(0: no gate)")
        for k in range(1, max_rows + 1):
            out[c, k] = float(chdtri(k, 1.0 - p / 100.0))
    return out
