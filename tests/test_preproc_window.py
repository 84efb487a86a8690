"""The wild-point edit window (guide C.1 step 11, C.1.1) driven through matplotlib's event API on
Agg: the buttons are pressed by button press/release events at their centres, points by a press
on their display position.  Expected marks and decisions follow the guide's own example (C.1.1,
figure C.2: a wild point after a long gap; the forward pass rejects the four good points after
it, accepts the fifth "because too many in a row", the backward pass finds the wild point),
worked out by hand below, not by running the detector."""

import matplotlib

matplotlib.use("Agg")


import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backend_bases import MouseEvent  # noqa: E402
from matplotlib.colors import same_color  # noqa: E402
from ini_helpers import set_keys  # noqa: E402

from navlab.core.config import PreprocConfig, load_config
from navlab.preproc import interactive as I  # noqa: E402
from navlab.preproc.figures import FIG_DIR, draw_positions, plot_positions  # noqa: E402
from navlab.templates import new_workdir  # noqa: E402

K = 40
ISOLATED = 8          # a wild point both passes see
GAP_WILD = 20         # the guide's example: a wild point after a 61 s gap
POOR = (3, 30)        # HiPAP quality 5 against a median of 1 (> 3 x median)


def series():
    """2 m/s north, 1 Hz; +60 s gap before index 20 (the track goes on, 120 m further north)."""
    t = np.arange(float(K))
    ne = np.column_stack([2.0 * t, np.zeros(K)])
    t[GAP_WILD:] += 60.0
    ne[GAP_WILD:, 0] += 120.0
    ne[ISOLATED] += (30.0, 20.0)
    ne[GAP_WILD] += (30.0, 20.0)
    q2 = np.ones(K)
    q2[list(POOR)] = 5.0
    return t, ne, np.ones(K, int), np.ones(K), q2


class Log:
    def __init__(self):
        self.lines = []

    def info(self, msg):
        self.lines.append(msg)

    warning = info


@pytest.fixture
def wd(tmp_path):
    new_workdir("real", tmp_path / "w")
    return tmp_path / "w"


def make_window(wd, log=None):
    """The window as run.py builds it: tuning read from preproc.ini at every detection."""
    def tuning():
        c = load_config(PreprocConfig, wd)
        return c.wp_posm_velocity_limit, c.wp_posm_n_of_consecutive_wp_limit
    ed = I.WildpointEditor(*series(), tuning, log or Log())
    saved = []

    def save():
        saved.append(plot_positions(wd / FIG_DIR, ed))
    return I.WildpointWindow(ed, draw_positions, save), ed, saved


def press_at(fig, x, y):
    for name in ("button_press_event", "button_release_event"):
        MouseEvent(name, fig.canvas, x, y, button=1)._process()


def click(win, label):
    """Left press and release at the centre of the button's axes (display pixels)."""
    win.fig.canvas.draw()
    bb = win.buttons[label].ax.get_window_extent()
    press_at(win.fig, (bb.x0 + bb.x1) / 2, (bb.y0 + bb.y1) / 2)


def click_point(win, i):
    win.fig.canvas.draw()
    x, y = win.ax.transData.transform((win.editor.ne[i, 1], win.editor.ne[i, 0]))
    press_at(win.fig, x, y)


def marks(ax, ne):
    """label -> (marker, edge colour, sorted indices into ``ne`` of the marked positions) of
    the marker-only lines (east on x, north on y)."""
    out = {}
    for line in ax.get_lines():
        if line.get_linestyle() not in ("None", "none", ""):
            continue
        pts = np.column_stack([line.get_ydata(), line.get_xdata()])
        idx = sorted(int(np.flatnonzero((ne == p).all(1))[0]) for p in pts)
        out[line.get_label()] = (line.get_marker(), line.get_markeredgecolor(), idx)
    return out


@pytest.fixture(autouse=True)
def _close_all():
    yield
    plt.close("all")


def test_layout_and_first_draw(wd):
    win, ed, saved = make_window(wd)
    assert list(win.buttons) == list(I.BUTTON_LABELS) == [
        "Detect wild-points", "Remove poor quality", "Undo", "Done"]
    assert [b.label.get_text() for b in win.buttons.values()] == list(I.BUTTON_LABELS)
    assert win.fig.get_label() == I.WINDOW_TITLE
    # buttons side by side below the plot, not overlapping it
    boxes = [b.ax.get_position() for b in win.buttons.values()]
    assert all(a.x1 < b.x0 for a, b in zip(boxes, boxes[1:]))
    assert max(b.y1 for b in boxes) < win.ax.get_position().y0
    pts = [c for c in win.ax.collections if hasattr(c, "navlab_index")]
    assert len(pts) == 1 and list(pts[0].navlab_index) == list(range(K))
    assert all(same_color(c, "tab:blue") for c in pts[0].get_facecolors())
    assert saved and saved[-1].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert win.ax.get_title() == f"positions: {K} of {K} kept"


def test_poor_quality_detect_marks(wd):
    win, ed, saved = make_window(wd)
    click(win, "Remove poor quality")
    assert list(np.flatnonzero(ed.reason == I.REASON_POOR)) == list(POOR)
    m = marks(win.ax, ed.ne)
    assert m["removed"][0] == "x" and m["removed"][2] == list(POOR)
    pts = next(c for c in win.ax.collections if hasattr(c, "navlab_index"))
    fc = pts.get_facecolors()
    assert all(same_color(fc[i], "0.6") for i in POOR) and same_color(fc[0], "tab:blue")
    png_before = saved[-1].read_bytes()

    click(win, "Detect wild-points")       # preproc.ini: 5 m/s, at most 4 in a row
    m = marks(win.ax, ed.ne)
    # forward: red circles on the isolated wild point and on the 4 good points after the gap
    # wild point (the gap makes it look fine: 158 m in 61 s); the 5th is accepted: green circle
    assert m["forward: wild point"][:2] == ("o", "red")
    assert m["forward: wild point"][2] == [ISOLATED, 21, 22, 23, 24]
    assert m["forward: accepted, too many in a row"] == ("o", "green", [25])
    # backward: red squares on both wild points, nothing forced
    assert m["backward: wild point"] == ("s", "red", [ISOLATED, GAP_WILD])
    assert "backward: accepted, too many in a row" not in m
    # decision: both passes (8), and the disputed 20 fails against the undisputed 25
    assert list(np.flatnonzero(ed.reason == I.REASON_WILD)) == [ISOLATED, GAP_WILD]
    assert m["removed"][2] == sorted([*POOR, ISOLATED, GAP_WILD])
    np.testing.assert_allclose(ed.result.total[[ISOLATED, GAP_WILD, 21, 25, 0]],
                               [3.8, 1.8, 2.0, 0.3, 0.0])
    assert np.isnan(ed.result.total[list(POOR)]).all()   # removed before: not evaluated
    assert win.ax.get_title() == f"positions: {K - 4} of {K} kept"
    assert saved[-1].read_bytes() != png_before          # posm_track.png redrawn and saved
    assert not win.done and plt.fignum_exists(win.fig.number)


def test_detect_rereads_preproc_ini_at_every_press(wd):
    log = Log()
    win, ed, _ = make_window(wd, log)
    ini = wd / "preproc.ini"
    click(win, "Detect wild-points")
    assert list(np.flatnonzero(~ed.kept)) == [ISOLATED, GAP_WILD]
    # a looser limit: 37.7 m in 1 s and 34.4 m in 1 s are below 100 m/s -> the earlier
    # detection's wild points are given back
    set_keys(ini, wp_posm_velocity_limit=100)
    click(win, "Detect wild-points")
    assert ed.kept.all() and not (ed.result.forward > 0).any()
    assert not any(k.startswith(("forward", "backward")) for k in marks(win.ax, ed.ne))
    # 5 m/s again, at most 2 in a row: the forced acceptance (green circle) moves to 23
    set_keys(ini, wp_posm_velocity_limit=5, wp_posm_n_of_consecutive_wp_limit=2)
    click(win, "Detect wild-points")
    m = marks(win.ax, ed.ne)
    assert m["forward: wild point"][2] == [ISOLATED, 21, 22]
    assert m["forward: accepted, too many in a row"][2] == [23]
    assert list(np.flatnonzero(~ed.kept)) == [ISOLATED, GAP_WILD]
    text = "\n".join(log.lines)
    assert text.count("velocity limit 5 m/s, at most 4 in a row") == 1
    assert text.count("velocity limit 100 m/s, at most 4 in a row") == 1
    assert text.count("velocity limit 5 m/s, at most 2 in a row") == 1


def test_bad_ini_at_a_press_is_reported_in_the_window(wd):
    win, ed, _ = make_window(wd)
    click(win, "Detect wild-points")
    reason, n_hist = ed.reason.copy(), len(ed.history)
    set_keys(wd / "preproc.ini", wp_posm_velocity_limit="fast")
    click(win, "Detect wild-points")          # no exception out of the callback
    assert (ed.reason == reason).all() and len(ed.history) == n_hist
    msg = win.status.get_text()
    assert "preproc.ini" in msg and "wp_posm_velocity_limit" in msg
    set_keys(wd / "preproc.ini", wp_posm_velocity_limit=100)   # fixed: the next press works
    click(win, "Detect wild-points")
    assert ed.kept.all()


def test_undo_steps_back_through_the_actions(wd):
    win, ed, _ = make_window(wd)
    click(win, "Remove poor quality")
    click(win, "Detect wild-points")
    assert (~ed.kept).sum() == 4
    click(win, "Undo")
    assert list(np.flatnonzero(~ed.kept)) == list(POOR) and ed.result is None
    assert set(marks(win.ax, ed.ne)) == {"removed"}               # detection marks gone
    click(win, "Undo")
    assert ed.kept.all()
    assert marks(win.ax, ed.ne) == {}
    click(win, "Undo")                                     # nothing left: no change
    assert ed.kept.all() and win.messages[-1].startswith("Undo")


def test_click_on_a_point_removes_and_restores_it(wd):
    win, ed, _ = make_window(wd)
    win.fig.canvas.draw()
    x, y = win.ax.transData.transform(ed.ne[12, ::-1])
    pts = next(c for c in win.ax.collections if hasattr(c, "navlab_index"))
    # neighbours are inside the pick radius too: the nearest point must be the one toggled
    hit, info = pts.contains(MouseEvent("button_press_event", win.fig.canvas, x, y, button=1))
    assert hit and {11, 12} <= set(info["ind"])
    click_point(win, 12)
    assert ed.reason[12] == I.REASON_MANUAL and (~ed.kept).sum() == 1
    click_point(win, 12)
    assert ed.kept.all()
    click_point(win, 30)
    click(win, "Undo")
    assert ed.kept.all()
    # a press outside the plot (on the figure margin) picks nothing
    press_at(win.fig, 2, 2)
    assert ed.kept.all()
    # a manual removal survives a new detection
    click_point(win, 12)
    click(win, "Detect wild-points")
    assert ed.reason[12] == I.REASON_MANUAL and ed.reason[ISOLATED] == I.REASON_WILD


def test_done_returns_the_edited_selection(wd, monkeypatch):
    seen = {}

    def user(win):                       # the person at the window, during wait()
        seen["win"] = win
        click(win, "Remove poor quality")
        click(win, "Detect wild-points")
        click_point(win, 12)
        click(win, "Done")
        seen["open_after_done"] = plt.fignum_exists(win.fig.number)
    monkeypatch.setattr(I.WildpointWindow, "wait", user)

    def tuning():
        c = load_config(PreprocConfig, wd)
        return c.wp_posm_velocity_limit, c.wp_posm_n_of_consecutive_wp_limit
    ed = I.WildpointEditor(*series(), tuning)
    saved = []
    sel = I.edit_in_window(ed, draw_positions, lambda: saved.append(1))
    expected = np.ones(K, bool)
    expected[[*POOR, ISOLATED, GAP_WILD, 12]] = False
    assert sel.dtype == bool and (sel == expected).all()
    assert seen["win"].done and not seen["open_after_done"]
    assert ed.reason[12] == I.REASON_MANUAL and list(ed.reason[list(POOR)]) == [2, 2]
    sel[:] = False                       # a copy: the editor is not changed through it
    assert ed.kept.sum() == K - 5
    assert len(saved) == 4               # first draw + 3 edits; Done draws nothing


def test_wait_returns_at_once_on_agg(wd):
    win, ed, _ = make_window(wd)
    win.wait()                           # no GUI event loop: must not block
    assert not win.done and plt.fignum_exists(win.fig.number)
