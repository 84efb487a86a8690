"""The numbered figures of the plot menu: one :class:`FigureSpec` per figure number.

Each figure module lists its figures in a :class:`FigureList`; :mod:`navlab.plot.catalog` collects
them, and the menu, ``--select``, ``--save`` and ``--all`` find them there by number.  Numbers are the guide's where it gives them (C.2.1 table:
1-4, 11, 21/23/25, 45/46, 53-58); the others are listed in ``docs/figures.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from navlab.plot.style import FIG_SIZE


@dataclass(frozen=True)
class FigureSpec:
    """A numbered figure.

    ``number``: figure number (also the matplotlib figure number on screen); ``short``: short name
    used in file names ``figNN_<short>.png``; ``title``: menu label and window title;
    ``draw(data, fig)``: fills a matplotlib Figure from a PlotData; ``available(data)``: whether
    the working directory holds what the figure shows.
    """

    number: int
    short: str
    title: str
    draw: Callable
    available: Callable
    size: tuple = FIG_SIZE

    def render(self, data, fig=None):
        """Draw this figure of ``data`` (a PlotData) into ``fig`` (a new off-screen
        matplotlib Figure of :attr:`size` when None) and return it."""
        if fig is None:
            from matplotlib.figure import Figure
            fig = Figure(figsize=self.size)
        self.draw(data, fig)
        return fig

    def file_name(self, fmt: str = "png") -> str:
        """``figNN_<short>.<fmt>``."""
        return f"fig{self.number:02d}_{self.short}.{fmt}"


class FigureList:
    """The numbered figures of one figure module, in definition order.

    ``_FIGS = FigureList()`` then ``@_FIGS.figure(21, "std_attitude", "KF std of attitude", available)``
    above ``draw(data, fig)``; the module exposes ``FIGURES = _FIGS.specs``.  The catalog
    (:mod:`navlab.plot.catalog`) collects every module's list and checks the numbers are unique.
    """

    def __init__(self):
        self.specs: list[FigureSpec] = []

    def figure(self, number: int, short: str, title: str, available: Callable,
               size: tuple = FIG_SIZE):
        """Decorator adding ``draw(data, fig)`` as figure ``number``."""
        def deco(draw: Callable) -> Callable:
            self.specs.append(FigureSpec(number, short, title, draw, available, size))
            return draw
        return deco
