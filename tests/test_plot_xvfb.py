"""The real menu window under an X server (Xvfb, TkAgg): click through a submenu with X events.

Needs the Debian package ``xvfb`` (``apt-get install -y xvfb``) and tkinter (in the Python build).
Skipped, saying why, only where no X server can be started.
"""

import textwrap

import pytest
from xvfb_helpers import run_tk_script

SCRIPT = textwrap.dedent(r'''
    import json, sys
    import matplotlib
    matplotlib.use("TkAgg")
    import matplotlib.pyplot as plt
    from navlab.plot import menu as M
    from navlab.plot.data import load_plot_data

    log = {"titles": [], "figures": [], "backend": plt.get_backend()}
    bm = M.ButtonMenu(load_plot_data(sys.argv[1]))
    widget = bm.fig.canvas.get_tk_widget()

    def click(k):
        """A real X button press/release at the centre of button k (0-based)."""
        bm.fig.canvas.draw()
        bb = bm.buttons[k].ax.get_window_extent()
        x = (bb.x0 + bb.x1) / 2        # display pixels: the figure dpi already holds the scaling
        y = bm.fig.bbox.height - (bb.y0 + bb.y1) / 2
        widget.event_generate("<Motion>", x=int(x), y=int(y), warp=True)
        widget.event_generate("<ButtonPress-1>", x=int(x), y=int(y))
        widget.event_generate("<ButtonRelease-1>", x=int(x), y=int(y))

    steps = [lambda: click(5), lambda: click(3), lambda: click(4),  # Summary > QC > DVL
             lambda: click(len(bm.buttons) - 1), lambda: click(len(bm.buttons) - 1)]  # Back x2

    def run(i=0):
        log["titles"].append(bm.current.title)
        log["figures"].append(sorted(n for n in plt.get_fignums() if n != M.MENU_FIGURE_NUMBER))
        if i < len(steps):
            steps[i]()
            widget.after(300, run, i + 1)
        else:  # Close destroys the menu window (and its timers): finish here
            click(len(bm.buttons) - 1)
            log["menu_closed"] = bm.closed and M.MENU_FIGURE_NUMBER not in plt.get_fignums()
            plt.close("all")

    widget.after(800, run)
    widget.after(60000, lambda: plt.close("all"))  # guard
    plt.show()
    print("RESULT " + json.dumps(log))
''')


@pytest.mark.slow
def test_menu_window_under_xvfb(tmp_path):
    pytest.importorskip("tkinter", reason="tkinter is not in this Python build")
    from navlab.plot.synthetic import make_synthetic_workdir
    wd = make_synthetic_workdir(tmp_path / "w", "sim+est", duration=60.0).workdir
    log = run_tk_script(tmp_path, SCRIPT, wd, (140, 180))
    assert log["backend"].lower() == "tkagg"
    assert log["titles"] == ["NavLab plot menu", "Summary", "Real Data Quality Control",
                             "Real Data Quality Control", "Summary", "NavLab plot menu"]
    assert log["figures"][3] == [57]  # DVL quality control opened by the click
    assert log["menu_closed"] is True
