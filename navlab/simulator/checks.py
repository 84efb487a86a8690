"""Plausibility checks of a simulated run that do not stop it (warnings in the run log)."""

from __future__ import annotations

import numpy as np

from navlab.core.errors import warn

__all__ = ["above_surface_spans", "warn_above_surface"]

MAX_SPANS_LISTED = 3


def above_surface_spans(t: np.ndarray, z: np.ndarray) -> list[tuple[float, float]]:
    """(first, last) times [s] of each run of epochs with depth ``z`` < 0 (above the surface);
    ``t``, ``z`` (N,) [s, m, positive down]."""
    above = np.asarray(z, float) < 0.0
    if not above.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], above.astype(np.int8), [0]])))
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


def warn_above_surface(t: np.ndarray, z: np.ndarray) -> None:
    """Warn (NavlabWarning) when a vehicle that starts in the water (``z[0] >= 0``) goes above the
    sea surface (z < 0), naming the time spans and the highest point.  A run that starts above the
    surface (a land or air vehicle) gives no warning."""
    t = np.asarray(t, float)
    z = np.asarray(z, float)
    if z.size == 0 or z[0] < 0.0:
        return
    spans = above_surface_spans(t, z)
    if not spans:
        return
    k = int(np.argmin(z))
    listed = ", ".join(f"{a:g} to {b:g} s" for a, b in spans[:MAX_SPANS_LISTED])
    more = f" and {len(spans) - MAX_SPANS_LISTED} more" if len(spans) > MAX_SPANS_LISTED else ""
    warn(f"the simulated vehicle leaves the water: depth z < 0 (above the sea surface) from "
         f"{listed}{more}, highest z = {z[k]:.3g} m at t = {t[k]:g} s; check trajrate.py (or "
         "Trajrate.m) and the initial depth z in simulator.ini (the raw logs of --raw-logs take "
         "positions at depths < 1 m as the vehicle's own GPS)")
