"""posm quality model (navlab.preproc.quality) against numbers worked out by hand, and the
wild-point figure marks (navlab.preproc.figures)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navlab.core.config import PreprocConfig
from navlab.preproc.quality import STD_FLOOR, posm_quality


def test_guide_example_values():
    """preproc.ini of the guide (E.3): DGPS-HiPAP with DGPS_qlty 1 m, HiPAP_qlty 2 m at 1000 m:
    white^2 = (0.2*1)^2 + (0.9*2)^2, bias^2 = 1.4^2 + (1000 tan 0.1 deg)^2, T = 120 s.
    GPS_qlty 3 m: white 0.2*3, bias 0.8*3, T 60.  ShipGPS (factor 0): the fixed 1 m / 5 m."""
    cfg = PreprocConfig.example()
    sw, sb, T = posm_quality(cfg, np.array([1, 2, 3]), np.array([1.0, 3.0, 7.0]),
                             np.array([2.0, 0.0, 0.0]), np.array([1000.0, 0.0, 0.0]))
    d = 1000 * math.tan(math.radians(0.1))
    np.testing.assert_allclose(sw[0], [math.hypot(0.2, 1.8)] * 2, rtol=1e-12)
    np.testing.assert_allclose(sb[0], [math.hypot(1.4, d)] * 2, rtol=1e-12)
    np.testing.assert_allclose(T[0], [120, 120])
    np.testing.assert_allclose(sw[1], [0.6, 0.6], rtol=1e-12)
    np.testing.assert_allclose(sb[1], [2.4, 2.4], rtol=1e-12)
    np.testing.assert_allclose(T[1], [60, 60])
    np.testing.assert_allclose(sw[2], [1.0, 1.0])
    np.testing.assert_allclose(sb[2], [5.0, 5.0])


def test_zero_white_noise_gets_the_floor_and_unknown_source_fails():
    cfg = PreprocConfig.example()
    sw, _, _ = posm_quality(cfg, np.array([1]), np.array([0.0]), np.array([0.0]), np.array([0.0]))
    assert np.all(sw == STD_FLOOR)
    with pytest.raises(ValueError, match="unknown position source 7"):
        posm_quality(cfg, np.array([7]), np.array([1.0]), np.array([1.0]), np.array([0.0]))


def test_track_figure_marks(tmp_path):
    import matplotlib
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    from navlab.preproc.figures import draw_positions, plot_positions
    from navlab.preproc.interactive import WildpointEditor
    t = np.arange(30.0)
    ne = np.column_stack([2 * t, 0 * t])
    t[20:] += 60
    ne[20:, 0] += 120
    ne[20] += (30, 20)
    ed = WildpointEditor(t, ne, np.ones(30, int), np.ones(30), np.ones(30), lambda: (5.0, 4))
    ed.detect()
    fig, ax = plt.subplots()
    draw_positions(ax, ed)
    labels = ax.get_legend_handles_labels()[1]
    for lab in ("forward: wild point", "forward: accepted, too many in a row",
                "backward: wild point", "removed"):
        assert lab in labels
    # red circles on the 4 good points the forward pass rejected, a square on the wild point
    lines = {l.get_label(): l for l in ax.get_lines()}
    assert len(lines["forward: wild point"].get_xdata()) == 4
    assert lines["backward: wild point"].get_marker() == "s"
    assert list(lines["removed"].get_ydata()) == [ne[20, 0]]
    plt.close(fig)
    assert plot_positions(tmp_path, ed).exists()
    ed.toggle(3)
    assert ed.reason[3] == 3 and ed.undo() and ed.reason[3] == 0
