"""The real wild-point edit window under an X server (Xvfb, TkAgg): real X button events through
Detect wild-points -> Undo -> a point -> Done, with a sensor figure left open beside it (Done must
return although another window is still open), then a second window closed by the window
manager instead of Done.

Needs the Debian package ``xvfb`` and tkinter; skipped, saying why, only where no X server can be
started.
"""

import textwrap

import pytest
from xvfb_helpers import run_tk_script

SCRIPT = textwrap.dedent(r'''
    import json, sys
    from pathlib import Path
    import matplotlib
    matplotlib.use("TkAgg")
    import matplotlib.pyplot as plt
    import numpy as np
    from navlab.core.config import PreprocConfig, load_config
    from navlab.preproc import interactive as I
    from navlab.preproc.figures import FIG_DIR, draw_positions, plot_positions

    wd = Path(sys.argv[1])
    K = 30
    t = np.arange(float(K))
    ne = np.column_stack([3.0 * t, np.zeros(K)])
    ne[10] += (40.0, 25.0)                         # wild for 5 m/s in both passes
    ne[20] += (40.0, 25.0)

    def tuning():
        c = load_config(PreprocConfig, wd)
        return c.wp_posm_velocity_limit, c.wp_posm_n_of_consecutive_wp_limit

    log = {"backend": plt.get_backend(), "steps": []}
    other = plt.figure("preproc: IMU")              # a sensor figure shown before the editor
    other.add_subplot().plot([0, 1])
    plt.show(block=False)
    plt.pause(0.1)
    state = {}

    def draw(ax, ed):
        draw_positions(ax, ed)
        if "fig" not in state:                      # first draw: the window exists; start
            state["fig"] = ax.figure                # the person's clicks once it is mapped
            ax.figure.canvas.get_tk_widget().after(800, run, 0)

    def widget():
        return state["fig"].canvas.get_tk_widget()

    def xy_click(x, y):
        """A real X press/release at display point (x, y) of the edit window (y up).  Display
        and Tk widget coordinates are both physical pixels (no division by the device pixel
        ratio, which is not 1 under Xvfb's 100 dpi: the figure dpi is scaled instead)."""
        fig = state["fig"]
        X, Y = int(round(x)), int(round(fig.bbox.height - y))
        w = widget()
        w.event_generate("<Motion>", x=X, y=Y, warp=True)
        w.event_generate("<ButtonPress-1>", x=X, y=Y)
        w.event_generate("<ButtonRelease-1>", x=X, y=Y)

    def button(label):
        fig = state["fig"]
        fig.canvas.draw()
        ax = next(a for a in fig.axes if a.texts and a.texts[0].get_text() == label)
        bb = ax.get_window_extent()
        xy_click((bb.x0 + bb.x1) / 2, (bb.y0 + bb.y1) / 2)

    def point(i):
        fig = state["fig"]
        fig.canvas.draw()
        x, y = fig.axes[0].transData.transform((ed.ne[i, 1], ed.ne[i, 0]))
        xy_click(x, y)

    steps = [lambda: button("Detect wild-points"), lambda: button("Undo"),
             lambda: point(5), lambda: button("Done")]

    def run(i):
        if i > 0:
            log["steps"].append({"removed": np.flatnonzero(~ed.kept).tolist(),
                                 "reason": ed.reason.tolist(),
                                 "title": state["fig"].axes[0].get_title()})
        steps[i]()
        if i + 1 < len(steps):
            widget().after(400, run, i + 1)

    guard = other.canvas.get_tk_widget().after(60000, lambda: plt.close("all"))
    ed = I.WildpointEditor(t, ne, np.ones(K, int), np.ones(K), np.ones(K), tuning)
    sel = I.edit_in_window(ed, draw, lambda: plot_positions(wd / FIG_DIR, ed))
    log["selection_removed"] = np.flatnonzero(~sel).tolist()
    log["open_after_done"] = [plt.figure(n).get_label() for n in plt.get_fignums()]

    # a second editor window, closed by the window manager (the title bar's close button)
    state.clear()
    def wm_close(_i):
        w = state["fig"].canvas.manager.window
        w.tk.eval(w.protocol("WM_DELETE_WINDOW"))
    run = wm_close
    ed = I.WildpointEditor(t, ne, np.ones(K, int), np.ones(K), np.ones(K), tuning)
    sel = I.edit_in_window(ed, draw, lambda: None)
    log["closed_selection_all_kept"] = bool(sel.all())
    log["open_after_close"] = [plt.figure(n).get_label() for n in plt.get_fignums()]
    log["png"] = (wd / FIG_DIR / "posm_track.png").is_file()
    other.canvas.get_tk_widget().after_cancel(guard)
    plt.close("all")
    print("RESULT " + json.dumps(log))
''')


@pytest.mark.slow
def test_edit_window_under_xvfb(tmp_path):
    pytest.importorskip("tkinter", reason="tkinter is not in this Python build")
    from navlab.templates import new_workdir
    wd = tmp_path / "w"
    new_workdir("real", wd)
    log = run_tk_script(tmp_path, SCRIPT, wd, (180, 220))
    assert log["backend"].lower() == "tkagg"
    detect, undo, click = log["steps"]
    assert detect["removed"] == [10, 20] and detect["reason"][10] == detect["reason"][20] == 1
    assert detect["title"] == "positions: 28 of 30 kept"
    assert undo["removed"] == [] and undo["title"] == "positions: 30 of 30 kept"
    assert click["removed"] == [5] and click["reason"][5] == 3
    assert log["selection_removed"] == [5]                 # what Done returned
    assert log["open_after_done"] == ["preproc: IMU"]      # the editor closed, the other stays
    assert log["closed_selection_all_kept"] is True
    assert log["open_after_close"] == ["preproc: IMU"]
    assert log["png"] is True
