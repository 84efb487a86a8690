"""The plot menu (guide 2.6 Figure 2.4, 3.4 step 6, 5.4): ``plot_general`` as a matplotlib window of
buttons, a text menu, programmable selections (``menu_preselection``) and headless saving.

Menu tree: the main menu keeps the guide's known positions (5.4): button 6 is *Summary*, whose
button 4 is *Real Data Quality Control*, whose button 5 is *DVL*; button 7 shows the graph colours.
The other positions are navlab's (docs/figures.md).  Buttons count from the top, from 1; the last
button of every menu is Back (Close in the main menu) and has no number.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from navlab.core.errors import ConfigError, NavlabError, warn


@dataclass(frozen=True)
class Entry:
    """A menu button: shows figure ``figure`` or opens ``submenu`` (exactly one is set)."""

    label: str
    figure: int | None = None
    submenu: "Menu | None" = None


@dataclass(frozen=True)
class Menu:
    """A menu: a title and its buttons, counted from the top starting at 1."""

    title: str
    entries: tuple[Entry, ...]


def _figs(*numbers: int) -> tuple[Entry, ...]:
    from navlab.plot import catalog
    figs = catalog.all_figures()
    return tuple(Entry(figs[n].title, figure=n) for n in numbers)


def _sensor_menu(title: str, numbers: dict) -> Menu:
    from navlab.plot import catalog
    figs = catalog.all_figures()
    return Menu(title, tuple(Entry(f"{s}: {figs[n].title}", figure=n) for s, n in numbers.items()))


def build_main_menu() -> Menu:
    """The menu tree (see the module docstring and docs/figures.md)."""
    from navlab.plot.figures_errors import bias_err_figures, true_err_figures
    from navlab.plot.figures_kf import bias_figures, innov_figures
    from navlab.plot.figures_qc import qc_figures
    qc = Menu("Real Data Quality Control", tuple(
        Entry(s, figure=n) for s, n in qc_figures().items()))
    summary = Menu("Summary", _figs(45, 46, 47) + (
        Entry("Real Data Quality Control", submenu=qc),
        Entry("Innovations", submenu=_sensor_menu("Innovations", innov_figures())),
        Entry("Consistency (windowed NIS, NEES)", figure=93)))
    return Menu("NavLab plot menu", (
        Entry("Position", submenu=Menu("Position", _figs(1, 2, 5, 13))),
        Entry("Attitude and velocity", submenu=Menu("Attitude and velocity", _figs(3, 4, 11))),
        Entry("True estimation errors", submenu=Menu("True estimation errors", _figs(22, 24, 26) + (
            Entry("Bias estimation errors",
                  submenu=_sensor_menu("Bias estimation errors", bias_err_figures())),))),
        Entry("Kalman filter standard deviations",
              submenu=Menu("Kalman filter standard deviations", _figs(21, 23, 25))),
        Entry("Sensor errors", submenu=Menu("Sensor errors", (
            Entry("Bias estimates", submenu=_sensor_menu("Bias estimates", bias_figures())),
            Entry("True measurement errors",
                  submenu=_sensor_menu("True measurement errors", true_err_figures()))))),
        Entry("Summary", submenu=summary),
        Entry("Graph colours", figure=48),
    ))


def resolve(menu: Menu, path: Sequence[int]) -> int:
    """The figure number that pressing buttons ``path`` (1-based, guide 5.4) selects.

    Raises ConfigError (key ``--select``) when a number is not a button of its menu or the path
    stops at a submenu.
    """
    path = [int(p) for p in path]
    node = menu
    for depth, b in enumerate(path):
        if not 1 <= b <= len(node.entries):
            raise ConfigError(f"button {b} does not exist in menu '{node.title}' "
                              f"(it has {len(node.entries)}); selection {path}", key="--select")
        entry = node.entries[b - 1]
        if entry.figure is not None:
            if depth != len(path) - 1:
                raise ConfigError(f"button {b} of '{node.title}' is a figure, not a submenu; "
                                  f"selection {path}", key="--select")
            return entry.figure
        node = entry.submenu
    raise ConfigError(f"selection {path} stops at submenu '{node.title}': add a button number",
                      key="--select")


def all_paths(menu: Menu, prefix=()) -> dict[int, tuple[int, ...]]:
    """Figure number -> the button path that selects it (first occurrence)."""
    out: dict[int, tuple[int, ...]] = {}
    for i, e in enumerate(menu.entries, start=1):
        if e.figure is not None:
            out.setdefault(e.figure, prefix + (i,))
        else:
            for n, p in all_paths(e.submenu, prefix + (i,)).items():
                out.setdefault(n, p)
    return out


# ---- rendering ------------------------------------------------------------------------------
def render(spec, data, fig=None):
    """Draw figure ``spec`` of ``data`` into ``fig`` (a new off-screen Figure when None):
    :meth:`navlab.plot.registry.FigureSpec.render`."""
    return spec.render(data, fig)


def save_figures(data, numbers: Sequence[int], directory, fmt: str = "png",
                 progress: bool = False, jobs: int | None = None) -> list[Path]:
    """Write figures ``numbers`` of ``data`` to ``directory/figNN_<short>.<fmt>`` headless (no
    pyplot, no display), each through a temporary file renamed when complete.  Figures without
    data are skipped with a warning.  ``progress``: a bar with the time remaining on a terminal
    (:func:`navlab.plot.progress.progress_bar`).  ``jobs``: worker processes drawing figures at
    the same time (:mod:`navlab.plot.parallel`; the same files byte for byte); None: automatic
    (one per core within the memory budget, :func:`navlab.plot.parallel.auto_jobs`), 1: one
    after the other in this process.  Returns the paths, in the order of ``numbers``."""
    from navlab.core.workdir import data_dir
    from navlab.plot.progress import progress_bar
    from navlab.plot import catalog, parallel
    if fmt not in ("png", "pdf", "svg"):
        raise ConfigError(f"unknown figure format '{fmt}' (use png, pdf or svg)", key="--format")
    if jobs is not None and int(jobs) < 1:
        raise ConfigError(f"--jobs must be >= 1, got {jobs}", key="--jobs")
    figs = catalog.all_figures()
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    specs = []
    for n in dict.fromkeys(numbers):
        spec = figs[n]
        if spec.available(data):
            specs.append(spec)
        else:
            warn(f"figure {n} ({spec.title}) has no data in {data.workdir}: not written",
                 key="--select")
    if jobs is None:
        per_worker = (parallel.worker_bytes_estimate(data_dir(data.workdir))
                      if data.workdir is not None else parallel.WORKER_BASE_BYTES)
        jobs = parallel.auto_jobs(len(specs), per_worker, cpus=parallel.cpu_count())
    jobs = min(int(jobs), len(specs))
    if jobs > 1 and not parallel.fork_is_safe()[0]:
        jobs = 1
    bar = progress_bar(len(specs), "navlab-plot", progress, unit="figure", delay=1.0)
    try:
        if jobs > 1:
            return parallel.save_parallel(data, specs, directory, fmt, jobs, bar)
        written = []
        for spec in specs:
            try:
                written.append(parallel.write_figure(render(spec, data),
                                                     directory / spec.file_name(fmt), fmt))
            except NavlabError as exc:
                raise parallel.figure_error(spec, exc) from exc
            except Exception as exc:
                exc.add_note(f"while drawing figure {spec.number} ({spec.title})")
                raise
            if bar is not None:
                bar.update(1)
        return written
    finally:
        if bar is not None:
            bar.close()


def can_show_windows() -> bool:
    """True when pyplot has an interactive backend and (on Linux) an X or Wayland display."""
    from navlab.core.terminal import has_display
    if not has_display():
        return False
    import matplotlib.pyplot as plt
    backend = plt.get_backend().lower()
    return backend not in {"agg", "pdf", "svg", "ps", "cairo", "pgf", "template"} \
        and "inline" not in backend


def show_figure(spec, data):
    """Open figure ``spec`` in a pyplot window numbered like the figure (reused if open)."""
    import matplotlib.pyplot as plt
    fig = plt.figure(num=spec.number, figsize=spec.size, clear=True)
    try:
        fig.canvas.manager.set_window_title(f"Fig. {spec.number}: {spec.title}")
    except AttributeError:
        pass
    render(spec, data, fig)
    fig.canvas.draw_idle()
    try:
        fig.show()
    except (AttributeError, UserWarning):  # non-GUI backend (tests)
        pass
    return fig


# ---- the button window -------------------------------------------------------------------------
#: pyplot number of the menu window (above every figure number, so figure 1 is never the menu)
MENU_FIGURE_NUMBER = 1000


class ButtonMenu:
    """The menu as a matplotlib figure with one ``matplotlib.widgets.Button`` per entry.

    Clicking a submenu entry replaces the buttons by the submenu's (with Back); a figure entry
    opens that figure (``on_figure(number)``, default :func:`show_figure`); entries without data
    are greyed and only print a note.  Close closes the menu window.
    """

    def __init__(self, data, menu: Menu | None = None, on_figure: Callable | None = None):
        import matplotlib.pyplot as plt
        from navlab.plot import catalog
        self.data = data
        self.figs = catalog.all_figures()
        self.root = menu or build_main_menu()
        self.stack: list[Menu] = [self.root]
        self.on_figure = on_figure or (lambda n: show_figure(self.figs[n], self.data))
        self.fig = plt.figure(num=MENU_FIGURE_NUMBER, figsize=(4.2, 5.2), clear=True)
        self.fig.set_label("NavLab plot menu")
        try:
            self.fig.canvas.manager.set_window_title("NavLab plot menu")
        except AttributeError:
            pass
        self.buttons = []
        self.opened: list[int] = []
        self.messages: list[str] = []
        self._build()

    @property
    def current(self) -> Menu:
        return self.stack[-1]

    def _has_data(self, entry: Entry) -> bool:
        if entry.figure is not None:
            return self.figs[entry.figure].available(self.data)
        return any(self._has_data(e) for e in entry.submenu.entries)

    def _build(self):
        from matplotlib.widgets import Button
        for b in self.buttons:
            b.disconnect_events()
        self.fig.clear()
        self.buttons = []
        menu = self.current
        n = len(menu.entries) + 1
        self.fig.text(0.5, 0.97, menu.title, ha="center", va="top", fontweight="bold")
        h = min(0.1, 0.86 / n)
        for i, entry in enumerate(menu.entries + (None,)):
            ax = self.fig.add_axes((0.06, 0.9 - (i + 1) * h, 0.88, 0.85 * h))
            if entry is None:
                label = "Close" if len(self.stack) == 1 else "Back"
                btn = Button(ax, label, color="0.8")
                btn.on_clicked(lambda _e: self.back())
            else:
                ok = self._has_data(entry)
                num = f" [{entry.figure}]" if entry.figure is not None else " ..."
                btn = Button(ax, f"{i + 1}. {entry.label}{num}", color="0.95" if ok else "0.88")
                btn.label.set_fontsize(8)
                if not ok:
                    btn.label.set_color("0.55")
                btn.on_clicked(lambda _e, k=i + 1: self.press(k))
            self.buttons.append(btn)
        self.fig.canvas.draw_idle()

    def press(self, k: int):
        """Press button ``k`` (1-based) of the current menu."""
        entry = self.current.entries[k - 1]
        if entry.submenu is not None:
            self.stack.append(entry.submenu)
            self._build()
            return
        spec = self.figs[entry.figure]
        if not spec.available(self.data):
            msg = f"figure {spec.number} ({spec.title}): no data in this working directory"
            self.messages.append(msg)
            print(msg)
            return
        self.opened.append(entry.figure)
        self.on_figure(entry.figure)

    def back(self):
        """Back to the parent menu; in the main menu: close the menu window."""
        if len(self.stack) > 1:
            self.stack.pop()
            self._build()
        else:
            import matplotlib.pyplot as plt
            for b in self.buttons:
                b.disconnect_events()
            plt.close(self.fig)
            self.closed = True

    closed = False


# ---- the text menu ----------------------------------------------------------------------------
def text_menu(data, menu: Menu | None = None, *, input_fn: Callable = input, output=print,
              on_figure: Callable | None = None) -> list[int]:
    """The same menu in the terminal: numbered choices, 0 = Back/Close, EOF closes.
    ``on_figure(number)`` shows (or saves) a figure.  Returns the figure numbers chosen."""
    from navlab.plot import catalog
    figs = catalog.all_figures()
    stack = [menu or build_main_menu()]
    chosen = []
    while stack:
        node = stack[-1]
        output(f"\n{node.title}")
        for i, e in enumerate(node.entries, start=1):
            tag = f" [fig {e.figure}]" if e.figure is not None else " ..."
            nodata = "" if e.submenu is not None or figs[e.figure].available(data) else " (no data)"
            output(f"  {i:2d}. {e.label}{tag}{nodata}")
        output(f"   0. {'Close' if len(stack) == 1 else 'Back'}")
        try:
            answer = input_fn("choice: ").strip()
        except EOFError:
            break
        if answer == "":
            continue
        if answer in ("0", "q"):
            if answer == "0":
                stack.pop()
            else:
                stack.clear()
            continue
        if not answer.isdigit() or not 1 <= int(answer) <= len(node.entries):
            output(f"no button {answer!r}: choose 0-{len(node.entries)}")
            continue
        e = node.entries[int(answer) - 1]
        if e.submenu is not None:
            stack.append(e.submenu)
        elif not figs[e.figure].available(data):
            output(f"figure {e.figure} has no data in this working directory")
        else:
            chosen.append(e.figure)
            if on_figure is not None:
                on_figure(e.figure)
    return chosen


# ---- entry point ----------------------------------------------------------------------------
#: the one-line note printed instead of showing figures when there is no display
NO_DISPLAY_NOTE = "navlab-plot: no display to show {what} on; use --save DIR to write them"


def run_plot(workdir, select=(), save=None, all_figures=False, text=False,
             fmt="png", progress=False, jobs=None, stale=False) -> list[Path]:
    """``navlab-plot``: load ``workdir`` and show its figures (guide 2.6, 5.4, C.2.1).

    ``select``: list of button-number paths (``--select 6 4 5``, may repeat) shown without the
    menu; ``save``: directory to write the selected figures (or with ``all_figures`` every figure
    that has data) as ``figNN_<short>.<fmt>`` headless; ``text``: the terminal menu (also used
    when there is no display).  Never blocks without a terminal or display: without a display,
    ``select``/``all_figures`` without ``save`` print a one-line note and return [].
    ``progress``: a progress bar for ``save`` on a terminal; ``jobs``: worker processes for
    ``save`` (:func:`save_figures`; None automatic, 1 serial).  Returns the files written.
    The estimator's results must belong to the data in ``data/``
    (:func:`navlab.core.lineage.check_lineage`: StaleResultsError otherwise, a warning with
    ``stale``); ``save`` also writes ``navlab_lineage.json`` into the folder (which store and
    data the figures show).
    (``navlab-plot --exported`` is
    :func:`navlab.export.plot_exported.plot_exported`.)
    """
    from navlab.core.lineage import check_lineage, write_lineage_file
    from navlab.plot.data import load_plot_data
    from navlab.plot import catalog
    check_lineage(workdir, "est", stale=stale)
    data = load_plot_data(workdir)
    menu = build_main_menu()
    numbers = [resolve(menu, p) for p in (select or ())]
    if save is not None:
        if all_figures:
            numbers = numbers + [n for n in catalog.available_numbers(data) if n not in numbers]
        if not numbers:
            raise ConfigError("--save needs --select or --all", key="--save")
        written = save_figures(data, numbers, save, fmt, progress, jobs)
        write_lineage_file(save, workdir, "est", {"command": "navlab-plot", "stale": bool(stale),
                                                  "files": [p.name for p in written]})
        return written
    if all_figures:
        numbers = numbers + [n for n in catalog.available_numbers(data) if n not in numbers]
    display = can_show_windows()
    if numbers:
        if not display:
            print(NO_DISPLAY_NOTE.format(what="figures"))
            return []
        import matplotlib.pyplot as plt
        figs = catalog.all_figures()
        for n in numbers:
            if figs[n].available(data):
                show_figure(figs[n], data)
            else:
                warn(f"figure {n} ({figs[n].title}) has no data in {data.workdir}", key="--select")
        plt.show()
        return []
    if text or not display:
        if not sys.stdin or not sys.stdin.isatty():
            print("navlab-plot: no display and no terminal for the menu; "
                  "use --save DIR --all (or --select ...) to write the figures")
            return []
        out_dir = Path(workdir) / "figures"
        written: list[Path] = []

        def on_figure(n):
            if display:
                import matplotlib.pyplot as plt
                show_figure(catalog.all_figures()[n], data)
                plt.pause(0.1)
            else:
                written.extend(save_figures(data, [n], out_dir, fmt, jobs=1))
                print(f"written {written[-1]}")
        text_menu(data, menu, on_figure=on_figure)
        return written
    import matplotlib.pyplot as plt
    ButtonMenu(data, menu)
    plt.show()
    return []


def open_plot_menu_after_run(workdir, skip_ini: int, plot: bool | None, log) -> None:
    """The end of ``navlab-sim`` / ``navlab-est``: open the plot menu (guide 3.4 step 6) or say how.

    ``skip_ini``: the ini's ``skip_simulation_plot`` / ``skip_estimation_plot``; ``plot``: None lets
    the ini decide, False never opens, True opens whenever a window can be shown. The menu opens only
    with a display and a person at a terminal; otherwise the log says how to plot later.
    """
    import shlex
    from navlab.core.lineage import StaleResultsError, check_lineage
    from navlab.core.terminal import has_display, may_open_window
    want = (int(skip_ini) != 1) if plot is None else bool(plot)
    if want and (may_open_window() or (plot is True and has_display())):
        try:
            check_lineage(workdir, "est")
        except StaleResultsError as err:       # after navlab-sim: the old estimate is stale
            log.info(f"plot menu not opened: {err}")
            return
        run_plot(workdir)
        return
    if not want:
        why = "--no-plot" if plot is False else "skipped in the ini file"
    else:
        why = "no display" if not has_display() else "not run from a terminal"
    log.info(f"plot later with: navlab-plot -C {shlex.quote(str(workdir))}  ({why})")
