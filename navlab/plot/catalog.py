"""Every numbered figure of the plot menu, collected from the figure modules (figure number -> spec).

The figure modules each list their fixed figures (``FIGURES``, a
:class:`navlab.plot.registry.FigureList`) and make the figures of every registered sensor
(``sensor_figures()``: bias estimates, errors, quality control, innovations, with the numbers the
sensor definitions give); this module merges them once per registry state, refusing a number used
twice.
"""

from __future__ import annotations

from navlab.plot import (figures_consistency, figures_errors, figures_kf, figures_qc,
                         figures_states, figures_summary)
from navlab.plot.registry import FigureSpec
from navlab.sensors import registry

__all__ = ["all_figures", "get", "available_numbers"]

_MODULES = (figures_states, figures_kf, figures_errors, figures_qc, figures_summary,
            figures_consistency)


_CACHE: dict = {}


def _catalog() -> dict[int, FigureSpec]:
    key = registry.version()
    if key not in _CACHE:
        _CACHE.clear()
        _CACHE[key] = _collect()
    return _CACHE[key]


def _collect() -> dict[int, FigureSpec]:
    out: dict[int, FigureSpec] = {}
    for mod in _MODULES:
        made = mod.sensor_figures() if hasattr(mod, "sensor_figures") else []
        for spec in list(mod.FIGURES) + list(made):
            if spec.number in out:
                raise RuntimeError(f"figure {spec.number} defined twice: {out[spec.number].short} "
                                   f"and {spec.short}")
            out[spec.number] = spec
    return dict(sorted(out.items()))


def all_figures() -> dict[int, FigureSpec]:
    """Every figure, number -> :class:`~navlab.plot.registry.FigureSpec`, in number order."""
    return dict(_catalog())


def get(number: int) -> FigureSpec:
    """The FigureSpec of ``number`` (KeyError when there is none)."""
    return _catalog()[number]


def available_numbers(data) -> list[int]:
    """Sorted numbers of the figures that have data in ``data`` (a PlotData)."""
    return [n for n, spec in _catalog().items() if spec.available(data)]
