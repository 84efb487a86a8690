"""Questions to the user and the wild-point edit menu (guide C.1 steps 9-11, C.1.1).

Questions are asked in the terminal with the default shown (``[default]``; an empty answer takes
it).  In batch mode (``--batch``, no terminal, or the environment variable ``CI`` set) nothing
waits for input: the default is used and the log says so.

The wild-point editor (:class:`WildpointEditor`) holds the position measurements and which are
removed, with an undo history.  Its actions are the guide's menu buttons: "Detect wild-points"
(re-reads the tuning from preproc.ini at every press), "Remove poor quality", "Undo", "Done";
clicking a point in the window toggles it.  Two front ends: a matplotlib window with buttons
(:func:`edit_in_window`, when a display exists) and a numbered text menu (:func:`edit_in_terminal`).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from navlab.core.errors import NavlabError
from navlab.preproc.wildpoints import WildpointResult, detect_wildpoints, poor_quality
from navlab.core.terminal import has_display  # re-exported: the display check preproc uses

__all__ = ["is_batch", "has_display", "Prompter", "WildpointEditor", "edit_in_terminal",
           "WildpointWindow", "edit_in_window", "WINDOW_TITLE", "BUTTON_LABELS", "REASON_KEPT", "REASON_WILD", "REASON_POOR", "REASON_MANUAL"]

REASON_KEPT, REASON_WILD, REASON_POOR, REASON_MANUAL = 0, 1, 2, 3


def is_batch(batch: bool) -> tuple[bool, str]:
    """(batch, why): ``--batch``, no terminal on stdin, or ``CI`` in the environment."""
    if batch:
        return True, "--batch"
    if os.environ.get("CI"):
        return True, "CI environment"
    try:
        tty = sys.stdin is not None and sys.stdin.isatty()
    except (AttributeError, ValueError):
        tty = False
    if not tty:
        return True, "no terminal"
    return False, ""




class Prompter:
    """Ask questions with defaults; in batch mode answer them with the default and log it.

    ``log`` has ``.info``; ``input_fn`` reads one answer (``input`` by default)."""

    def __init__(self, log, batch: bool, input_fn: Callable[[str], str] | None = None):
        self.log = log
        self.batch = batch
        self.input_fn = input if input_fn is None else input_fn

    def _ask(self, question: str, default_text: str):
        if self.batch:
            self.log.info(f"{question} [{default_text}]: {default_text} (batch: default used)")
            return None
        answer = self.input_fn(f"{question} [{default_text}]: ").strip()
        self.log.info(f"{question} [{default_text}]: {answer or default_text}")
        return answer or None

    def ask_float(self, question: str, default: float, lo: float | None = None,
                  hi: float | None = None) -> float:
        """A number in [lo, hi]; asked again after a bad answer."""
        while True:
            a = self._ask(question, f"{default:g}")
            if a is None:
                return float(default)
            try:
                x = float(a)
            except ValueError:
                self.log.info(f"  not a number: {a!r}")
                continue
            if (lo is not None and x < lo) or (hi is not None and x > hi):
                self.log.info(f"  must be between {lo:g} and {hi:g}")
                continue
            return x

    def ask_yes_no(self, question: str, default: bool) -> bool:
        """y/n."""
        while True:
            a = self._ask(question, "y" if default else "n")
            if a is None:
                return default
            if a.lower() in ("y", "yes", "1"):
                return True
            if a.lower() in ("n", "no", "0"):
                return False
            self.log.info(f"  answer y or n, not {a!r}")

    def ask_interval(self, what: str, t0: float, t1: float) -> tuple[float, float]:
        """A sub-interval [start, stop] of [t0, t1] (s after start_time)."""
        if not self.ask_yes_no(f"Reduce the {what} interval {t0:.3f}..{t1:.3f} s?", False):
            return t0, t1
        while True:
            a = self.ask_float("  start [s after start_time]", t0, t0, t1)
            b = self.ask_float("  stop  [s after start_time]", t1, t0, t1)
            if b > a:
                return a, b
            self.log.info("  stop must be after start")


@dataclass
class WildpointEditor:
    """Position measurements under edit: times ``t`` (K,) [s], local north/east ``ne`` (K, 2)
    [m], reported quality (``source``, ``qlty1``, ``qlty2``) and ``tuning()`` returning
    (velocity limit [m/s], consecutive limit) read afresh from preproc.ini at each detection.

    ``reason`` (K,) per measurement: REASON_KEPT, _WILD, _POOR or _MANUAL; ``result`` the last
    detection (statuses over all K, NaN where a measurement was already removed)."""
    t: np.ndarray
    ne: np.ndarray
    source: np.ndarray
    qlty1: np.ndarray
    qlty2: np.ndarray
    tuning: Callable[[], tuple[float, int]]
    log: object = None
    reason: np.ndarray = None
    result: WildpointResult | None = None
    history: list = field(default_factory=list)

    def __post_init__(self):
        if self.reason is None:
            self.reason = np.zeros(len(self.t), int)

    @property
    def kept(self) -> np.ndarray:
        return self.reason == REASON_KEPT

    def _say(self, msg: str) -> None:
        if self.log is not None:
            self.log.info(msg)

    def _push(self) -> None:
        self.history.append((self.reason.copy(), self.result))

    def undo(self) -> bool:
        """Restore the state before the last action; False when there is nothing to undo."""
        if not self.history:
            self._say("nothing to undo")
            return False
        self.reason, self.result = self.history.pop()
        self._say(f"undone: {int(self.kept.sum())} of {len(self.t)} positions kept")
        return True

    def remove_poor_quality(self) -> int:
        """Remove DGPS-HiPAP fixes of poor HiPAP quality (wildpoints.poor_quality)."""
        bad = poor_quality(self.source, self.qlty1, self.qlty2) & self.kept
        self._push()
        self.reason[bad] = REASON_POOR
        self._say(f"removed {int(bad.sum())} positions of poor quality")
        return int(bad.sum())

    def detect(self) -> int:
        """Run both passes with the tuning read now (``tuning()``, guide C.1.1: preproc.ini is
        read at every press) and remove the wild points (wildpoints.decide_wildpoints).

        The candidates are the kept positions and those an earlier detection removed: a new
        tuning replaces the earlier detection's decision, so loosening the limit gives points
        back (guide: "tune the algorithm and watch the result until the tuning is OK").
        Positions removed for poor quality or by hand stay removed.  Returns the number of
        wild points.  A bad ini raises NavlabError before anything changes."""
        limit, n_limit = self.tuning()
        idx = np.flatnonzero((self.reason == REASON_KEPT) | (self.reason == REASON_WILD))
        res = detect_wildpoints(self.t[idx], self.ne[idx], limit, n_limit)
        full = lambda a: _scatter(len(self.t), idx, a)
        self._push()
        self.result = WildpointResult(full(res.forward), full(res.backward), full(res.total),
                                      _scatter(len(self.t), idx, res.wild, False).astype(bool))
        self.reason[idx] = np.where(res.wild, REASON_WILD, REASON_KEPT)
        n = int(res.wild.sum())
        nf = int((res.forward == 2.0).sum())
        nb = int((res.backward == 1.8).sum())
        self._say(f"wild-point detection (velocity limit {limit:g} m/s, at most {n_limit} in a "
                  f"row): forward {nf}, backward {nb}, removed {n} of {idx.size}")
        return n

    def toggle(self, i: int) -> None:
        """Remove a kept measurement by hand, or restore a removed one."""
        self._push()
        self.reason[i] = REASON_MANUAL if self.reason[i] == REASON_KEPT else REASON_KEPT


def _scatter(n, idx, values, fill=np.nan):
    out = np.full(n, fill, dtype=float)
    out[idx] = values
    return out


def edit_in_terminal(editor: WildpointEditor, input_fn: Callable[[str], str] = input,
                     redraw: Callable[[], None] | None = None) -> None:
    """Text version of the menu: 1 Detect wild-points, 2 Remove poor quality, 3 Undo, 4 Done."""
    actions = {"1": editor.detect, "2": editor.remove_poor_quality, "3": editor.undo}
    while True:
        a = input_fn("wild-point edit: 1 Detect wild-points, 2 Remove poor quality, 3 Undo, "
                     "4 Done [4]: ").strip() or "4"
        if a == "4":
            return
        if a in actions:
            try:
                actions[a]()
            except NavlabError as err:      # e.g. preproc.ini edited into a bad state
                editor._say(f"  {err}")
                continue
            if redraw is not None:
                redraw()
        else:
            editor._say(f"  unknown choice {a!r}")



WINDOW_TITLE = "navlab-preproc: wild-point edit"
#: the guide's menu buttons (C.1 step 11), left to right
BUTTON_LABELS = ("Detect wild-points", "Remove poor quality", "Undo", "Done")


class WildpointWindow:
    """The edit menu as a matplotlib figure: the position plot ``draw(ax, editor)`` above the
    buttons :data:`BUTTON_LABELS` (``matplotlib.widgets.Button``, ``self.buttons[label]``); a
    click on a point (the artist carrying ``navlab_index``) removes or restores it.  After every
    action the plot is redrawn and ``save()`` is called (posm_track.png).

    ``done`` is set by Done, ``closed`` when the window is closed; a NavlabError of an action
    (a bad preproc.ini when detecting) is shown in the window and logged, nothing changes.
    :meth:`wait` runs the GUI event loop until Done or close (returns at once on a non-GUI
    backend such as Agg, where the buttons are pressed through the event API)."""

    def __init__(self, editor: WildpointEditor, draw: Callable, save: Callable[[], None]):
        import matplotlib.pyplot as plt
        from matplotlib.widgets import Button
        self.editor, self.draw, self.save = editor, draw, save
        self.fig = plt.figure(WINDOW_TITLE, figsize=(10, 8), clear=True)
        self.ax = self.fig.add_axes((0.08, 0.2, 0.88, 0.74))
        self.status = self.fig.text(0.08, 0.13, "", fontsize=9, va="center")
        self.done = self.closed = False
        self._loop_canvas = None        # the GUI canvas whose event loop wait() runs
        self.messages: list[str] = []
        self._actions = dict(zip(BUTTON_LABELS, (editor.detect, editor.remove_poor_quality,
                                                  editor.undo, self.finish)))
        self.buttons = {}
        for k, label in enumerate(BUTTON_LABELS):
            b = Button(self.fig.add_axes((0.08 + 0.22 * k, 0.03, 0.2, 0.07)), label)
            b.on_clicked(lambda _e, label=label: self.press(label))
            self.buttons[label] = b
        self.fig.canvas.mpl_connect("pick_event", self._on_pick)
        self.fig.canvas.mpl_connect("close_event", self._on_close)
        self.refresh()

    def _tell(self, msg: str) -> None:
        self.messages.append(msg)
        self.status.set_text(msg)

    def refresh(self) -> None:
        """Redraw the position plot and save it."""
        self.ax.clear()
        self.draw(self.ax, self.editor)
        self.fig.canvas.draw_idle()
        self.save()

    def press(self, label: str) -> None:
        """What the button ``label`` does (also called by its click)."""
        action = self._actions[label]
        if label == "Done":
            action()
            return
        try:
            action()
        except NavlabError as err:
            self.editor._say(f"{label}: {err}")
            self._tell(f"{label}: {err}")
            self.fig.canvas.draw_idle()
            return
        self._tell(f"{label}: {int(self.editor.kept.sum())} of {len(self.editor.t)} kept")
        self.refresh()

    def finish(self) -> None:
        """Done: stop waiting and close the window (after the event loop when inside it)."""
        import matplotlib.pyplot as plt
        self.done = True
        if self._loop_canvas is not None:
            self._loop_canvas.stop_event_loop()
        else:
            plt.close(self.fig)

    def _on_close(self, _event) -> None:
        # by now pyplot may have given the figure a plain canvas: stop the loop's own canvas
        self.closed = True
        if self._loop_canvas is not None:
            self._loop_canvas.stop_event_loop()

    def _on_pick(self, event) -> None:
        idx = getattr(event.artist, "navlab_index", None)
        toolbar = getattr(self.fig.canvas, "toolbar", None)
        if (idx is None or not len(event.ind) or event.mouseevent.inaxes is not self.ax
                or getattr(toolbar, "mode", "") != ""):       # zoom/pan drags are no edits
            return
        # the nearest of the points within the pick radius (pixels)
        xy = self.ax.transData.transform(event.artist.get_offsets()[event.ind])
        d = np.hypot(xy[:, 0] - event.mouseevent.x, xy[:, 1] - event.mouseevent.y)
        i = int(idx[event.ind[int(np.argmin(d))]])
        self.editor.toggle(i)
        what = "removed" if self.editor.reason[i] == REASON_MANUAL else "restored"
        self.editor._say(f"position {i} (t = {self.editor.t[i]:.3f} s) {what} by hand")
        self._tell(f"position {i} {what}")
        self.refresh()

    def wait(self) -> None:
        """Show the window and run the GUI event loop until Done or the window is closed; other
        open figures stay responsive meanwhile.  Returns at once on a non-GUI backend."""
        import matplotlib.pyplot as plt
        from matplotlib.backend_bases import FigureCanvasBase
        if type(self.fig.canvas).start_event_loop is FigureCanvasBase.start_event_loop:
            return                      # Agg & co: no event loop to run
        self.fig.show()
        self._loop_canvas = canvas = self.fig.canvas
        try:
            while not (self.done or self.closed) and plt.fignum_exists(self.fig.number):
                canvas.start_event_loop(0)
        finally:
            self._loop_canvas = None
        if plt.fignum_exists(self.fig.number):
            plt.close(self.fig)


def edit_in_window(editor: WildpointEditor, draw: Callable,
                   save: Callable[[], None]) -> np.ndarray:
    """The wild-point edit menu as a window (:class:`WildpointWindow`), blocking until Done or
    the window is closed.  Returns the edited selection: (K,) bool, True = position kept
    (``editor.kept``; ``editor.reason`` says why the others were removed)."""
    WildpointWindow(editor, draw, save).wait()
    return editor.kept.copy()
