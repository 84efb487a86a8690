"""Plot menu: guide 5.4 selections, every entry headless for every kind of working directory,
saving, the text menu, and the button window driven through matplotlib's event API."""

import matplotlib

matplotlib.use("Agg")

import sys  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backend_bases import MouseEvent  # noqa: E402

from navlab.core.errors import ConfigError  # noqa: E402
from navlab.plot import menu as M  # noqa: E402
from navlab.plot.data import load_plot_data  # noqa: E402
from navlab.plot.catalog import all_figures, available_numbers  # noqa: E402
from navlab.plot.synthetic import KINDS, make_synthetic_workdir  # noqa: E402

TRUTH_FIGS = {22, 24, 26, 37, 38, 39, 40, 41, 42, 63, 64, 65, 66}
KF_FIGS = {21, 23, 25, 31, 32, 33, 34, 35, 36, 47, 53, 54, 55, 56, 57, 58, 71, 72, 73, 74}


@pytest.fixture(scope="module")
def workdirs(tmp_path_factory):
    base = tmp_path_factory.mktemp("plot_kinds")
    return {k: make_synthetic_workdir(base / k.replace("+", "_"), k, duration=60.0).workdir
            for k in KINDS}


def test_guide_selections():
    menu = M.build_main_menu()
    assert menu.entries[5].label == "Summary"
    assert menu.entries[5].submenu.entries[3].label == "Real Data Quality Control"
    assert menu.entries[5].submenu.entries[3].submenu.entries[4].label == "DVL"
    assert M.resolve(menu, [6, 4, 5]) == 57
    assert M.resolve(menu, [7]) == 48
    assert M.resolve(menu, [6, 1]) == 45 and M.resolve(menu, [6, 2]) == 46
    assert [M.resolve(menu, [6, 4, k]) for k in range(1, 7)] == [53, 54, 55, 56, 57, 58]
    # after the guide's six: the GNSS velocity's QC (59), then the IMU's optional blocks (scale
    # factors, misalignments)
    assert [M.resolve(menu, [6, 4, k]) for k in range(7, 12)] == [59, 85, 86, 91, 92]
    # then the sensors added later (menu_late: LBL, USBL, the DVL water track), so the buttons
    # above keep their numbers
    assert [M.resolve(menu, [6, 4, k]) for k in (12, 13, 14)] == [60, 69, 133]
    assert [M.resolve(menu, [6, 5, k]) for k in range(1, 12)] == [71, 72, 73, 74, 76, 75, 78,
                                                                   77, 79, 80, 135]
    for bad in ([6], [9], [0], [7, 1], [6, 4, 15]):
        with pytest.raises(ConfigError, match="--select"):
            M.resolve(menu, bad)


def test_every_figure_is_in_the_menu():
    paths = M.all_paths(M.build_main_menu())
    assert set(paths) == set(all_figures())
    for n, p in paths.items():
        assert M.resolve(M.build_main_menu(), p) == n
    # the guide's numbers
    assert {1, 2, 3, 4, 11, 21, 23, 25, 45, 46, 53, 54, 55, 56, 57, 58} <= set(paths)


@pytest.mark.parametrize("kind", KINDS)
def test_every_entry_renders_headless(workdirs, kind):
    data = load_plot_data(workdirs[kind])
    assert data.kind == kind
    avail = set(available_numbers(data))
    if kind == "sim":
        assert not avail & KF_FIGS and {1, 2, 3, 4, 5, 11, 45, 48, 63} <= avail
    if kind == "real":
        assert not avail & TRUTH_FIGS and KF_FIGS <= avail
    if kind == "sim+est":
        assert KF_FIGS | {22, 24, 26, 37, 41, 13} <= avail
    if kind == "naveq_only":
        assert 13 in avail and not avail & KF_FIGS
    from matplotlib.figure import Figure
    for n, spec in all_figures().items():
        if spec.available(data):
            fig = Figure(figsize=spec.size)
            spec.draw(data, fig)
            fig.canvas.draw()  # renders text and lines: catches layout/unit errors
            assert fig.axes or fig.texts, n


@pytest.mark.slow
def test_save_selected_and_all(workdirs, tmp_path):
    wd = workdirs["sim+est"]
    files = M.run_plot(wd, select=[[6, 4, 5], [7], [1, 1]], save=tmp_path / "sel")
    assert [f.name for f in files] == ["fig57_QC_DVL.png", "fig48_colours.png", "fig01_long_lat.png"]
    assert all(f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in files)
    svg = M.run_plot(wd, select=[[2, 1]], save=tmp_path / "svg", fmt="svg")
    assert svg[0].name == "fig03_roll_pitch_yaw.svg" and b"<svg" in svg[0].read_bytes()[:500]
    pdf = M.run_plot(wd, select=[[2, 1]], save=tmp_path / "pdf", fmt="pdf")
    assert pdf[0].read_bytes()[:4] == b"%PDF"
    allf = M.run_plot(workdirs["naveq_only"], save=tmp_path / "all", all_figures=True)
    assert sorted(int(f.name[3:5]) for f in allf) == available_numbers(
        load_plot_data(workdirs["naveq_only"]))
    with pytest.raises(ConfigError, match="--format"):
        M.run_plot(wd, select=[[7]], save=tmp_path / "x", fmt="jpg")


def test_never_blocks_without_display(workdirs, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "stdin", open("/dev/null"))
    assert M.run_plot(workdirs["sim"]) == []
    assert M.run_plot(workdirs["sim"], select=[[7]]) == []
    assert "--save" in capsys.readouterr().out


def test_text_menu_walks_the_guide_path(workdirs):
    data = load_plot_data(workdirs["sim+est"])
    answers = iter(["6", "4", "5", "x", "0", "9", "0", "7", "0"])
    out, shown = [], []
    chosen = M.text_menu(data, input_fn=lambda _p: next(answers), output=out.append,
                         on_figure=shown.append)
    assert chosen == shown == [57, 48]
    text = "\n".join(out)
    assert "Real Data Quality Control" in text and "no button 'x'" in text


def test_text_menu_marks_missing_data(workdirs):
    data = load_plot_data(workdirs["sim"])
    answers = iter(["6", "3", "0", "0"])
    out, shown = [], []
    assert M.text_menu(data, input_fn=lambda _p: next(answers), output=out.append,
                       on_figure=shown.append) == []
    assert "KF timing [fig 47] (no data)" in "\n".join(out)


def _click(fig, button):
    """Press and release the left mouse button on a widget Button through the canvas."""
    fig.canvas.draw()
    bbox = button.ax.get_window_extent()
    x, y = (bbox.x0 + bbox.x1) / 2, (bbox.y0 + bbox.y1) / 2
    for name in ("button_press_event", "button_release_event"):
        ev = MouseEvent(name, fig.canvas, x, y, button=1)
        fig.canvas.callbacks.process(name, ev)


def test_button_menu_through_event_api(workdirs):
    data = load_plot_data(workdirs["sim+est"])
    opened = []
    bm = M.ButtonMenu(data, on_figure=opened.append)
    try:
        assert len(bm.buttons) == 8 and bm.buttons[-1].label.get_text() == "Close"
        _click(bm.fig, bm.buttons[5])  # Summary
        assert bm.current.title == "Summary" and bm.buttons[-1].label.get_text() == "Back"
        _click(bm.fig, bm.buttons[3])  # Real Data Quality Control
        _click(bm.fig, bm.buttons[4])  # DVL
        assert opened == [57]
        _click(bm.fig, bm.buttons[-1])  # Back
        _click(bm.fig, bm.buttons[-1])  # Back
        assert bm.current.title == "NavLab plot menu"
        _click(bm.fig, bm.buttons[6])  # graph colours
        assert opened == [57, 48]
        _click(bm.fig, bm.buttons[-1])  # Close
        assert bm.closed and not plt.fignum_exists(bm.fig.number)
    finally:
        plt.close("all")


def test_button_menu_default_opens_numbered_figure(workdirs):
    data = load_plot_data(workdirs["real"])
    bm = M.ButtonMenu(data)
    try:
        _click(bm.fig, bm.buttons[0])  # Position
        _click(bm.fig, bm.buttons[0])  # Fig. 1
        assert plt.fignum_exists(1) and plt.figure(1).axes and plt.figure(1) is not bm.fig
        assert len(bm.fig.axes) == len(bm.buttons) == 5  # the menu window is untouched
        _click(bm.fig, bm.buttons[-1])
        _click(bm.fig, bm.buttons[2])  # True estimation errors: no truth in real data
        _click(bm.fig, bm.buttons[0])  # Fig. 22 -> a note, no figure
        assert not plt.fignum_exists(22) and "no data" in bm.messages[-1]
    finally:
        plt.close("all")


def test_exported_needs_export_module(workdirs, monkeypatch, capsys):
    """`navlab-plot --exported` in an installation without the export module: one line, exit 2."""
    from navlab import cli
    monkeypatch.setitem(sys.modules, "navlab.export.plot_exported", None)
    assert cli.main_plot(["-C", str(workdirs["real"]), "--exported"]) == cli.EXIT_USER_ERROR
    assert "navlab.export.plot_exported" in capsys.readouterr().err


def test_plot_data_has_no_truth_for_real(workdirs):
    d = load_plot_data(workdirs["real"])
    assert d.truth is None and d.sim is None and d.sources == ["KF_u", "smooth"]
    assert np.asarray(d.est["KF_tv"]).size == 60


def test_exported_without_display_prints_a_note(tmp_path, monkeypatch, capsys):
    """`navlab-plot --exported` without a display and without --save: one note, like --select."""
    pytest.importorskip("navlab.export.plot_exported")
    from navlab.export.run import run_export
    from navlab.export.synthetic import make_synthetic_est_store
    make_synthetic_est_store(tmp_path, duration=60.0)
    run_export(tmp_path, formats=("csv",))
    from navlab.export import plot_exported as PE
    monkeypatch.setattr(M, "can_show_windows", lambda: False)
    monkeypatch.setattr(PE, "can_show_windows", lambda: False)
    assert PE.plot_exported(tmp_path) == []
    out = capsys.readouterr().out.strip().splitlines()
    assert out == [M.NO_DISPLAY_NOTE.format(what="the exported results")]
    assert "--save" in out[0]
    assert M.run_plot(tmp_path, select=[[7]]) == []      # the --select note is the same kind
    assert "no display" in capsys.readouterr().out
    files = PE.plot_exported(tmp_path, save=tmp_path / "figs")  # --save still works
    assert files and all(p.is_file() for p in files)


def test_docs_figures_table_lists_every_figure_with_its_menu_path():
    """docs/figures.md's table has one row per figure of the catalogue, with the `--select` path
    the menu really has and the file name it saves (a drift test: a new sensor or state block
    brings its figures, and the doc must say where they are)."""
    import re
    from pathlib import Path
    from navlab.plot import catalog as C
    text = (Path(__file__).parents[1] / "docs" / "figures.md").read_text(encoding="utf-8")
    rows = {int(m.group(1)): (m.group(2), m.group(3)) for m in re.finditer(
        r"^\| (\d+)(?: \(guide\))? \| `--select ([\d ]+)` \| `([^`]+)` \|", text, re.M)}
    paths = M.all_paths(M.build_main_menu())
    assert sorted(rows) == sorted(paths)
    for n, path in paths.items():
        assert rows[n] == (" ".join(map(str, path)), C.get(n).file_name()), n
