"""The numbered figures of the plot menu: one :class:`FigureSpec` per figure number.

Figure modules register their draw functions with :func:`figure`; the menu, ``--select``, ``--save``
and ``--all`` find them here by number.  Numbers are the guide's where it gives them (C.2.1 table:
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

    def file_name(self, fmt: str = "png") -> str:
        """``figNN_<short>.<fmt>``."""
        return f"fig{self.number:02d}_{self.short}.{fmt}"


FIGURES: dict[int, FigureSpec] = {}


def figure(number: int, short: str, title: str, available: Callable, size: tuple = FIG_SIZE):
    """Decorator registering ``draw(data, fig)`` as figure ``number`` (duplicates are a bug)."""
    def deco(draw: Callable) -> Callable:
        if number in FIGURES:
            raise RuntimeError(f"figure {number} registered twice")
        FIGURES[number] = FigureSpec(number, short, title, draw, available, size)
        return draw
    return deco


def load_all() -> dict[int, FigureSpec]:
    """Import every figure module (which registers its figures) and return :data:`FIGURES`."""
    from navlab.plot import (figures_errors, figures_kf, figures_qc,  # noqa: F401
                             figures_states, figures_summary)
    return FIGURES


def get(number: int) -> FigureSpec:
    """The FigureSpec of ``number`` (KeyError when there is none)."""
    return load_all()[number]


def available_numbers(data) -> list[int]:
    """Sorted numbers of the figures that have data in ``data``."""
    return sorted(n for n, spec in load_all().items() if spec.available(data))
