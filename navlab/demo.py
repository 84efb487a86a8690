"""``navlab-demo``: the whole simulation workflow on the bundled example, headless.

Makes a simulation working directory from the template (or reuses one made earlier), simulates,
estimates with smoothing, exports the guide's D.1 files, saves the standard figures as PNG, and prints
how far the smoothed and real-time positions are from the truth.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

from navlab.core.datafiles import read_matrix
from navlab.core.log import RunLog
from navlab.core.nvector import lat_long2n_E, n_EA_E_and_n_EB_E2p_AB_N
from navlab.core.results import load_results
from navlab.core.workdir import data_dir

def horizontal_error_rms(workdir: Path, source: str) -> float:
    """RMS horizontal distance (m) between the estimate ``source`` (``smooth``/``KF_u``) and the truth.

    The truth (``data/true_position.txt``, one row per simulator step) is interpolated in latitude and
    longitude to the Kalman filter times; the difference is taken in the north-east plane.
    """
    truth = read_matrix(data_dir(workdir) / "true_position.txt", 4)
    res = load_results(workdir, store="est")
    t = np.asarray(res["KF_tv"])
    lat = np.interp(t, truth[:, 0], truth[:, 1])
    lon = np.interp(t, truth[:, 0], np.unwrap(truth[:, 2]))
    n_true = lat_long2n_E(lat, lon)
    p_N = n_EA_E_and_n_EB_E2p_AB_N(n_true, np.asarray(res[f"sav_n_E_{source}"]))
    return float(np.sqrt(np.mean(np.sum(np.asarray(p_N)[..., :2] ** 2, axis=-1))))


def run_demo(directory: str | Path = "navlab-demo", quiet: bool = False) -> dict:
    """Run the demo in ``directory`` (created from the ``sim`` template when it has no simulator.ini).

    Returns a summary dict with the files written and the RMS horizontal errors (m).
    """
    from navlab.estimator.run import run_estimator
    from navlab.export.run import run_export
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir

    wd = Path(directory)
    if not (wd / "simulator.ini").exists():
        new_workdir("sim", wd)
    run_simulator(wd, quiet=quiet, plot=False)
    run_estimator(wd, quiet=quiet, plot=False)
    exported = run_export(wd, formats=("txt",))
    figures: list = []
    if importlib.util.find_spec("navlab.plot.menu") is not None:
        from navlab.plot.menu import run_plot
        figures = list(run_plot(wd, save=wd / "figures", all_figures=True) or [])
    summary = {
        "workdir": wd,
        "exported": exported,
        "figures": figures,
        "rms_horizontal_smooth_m": horizontal_error_rms(wd, "smooth"),
        "rms_horizontal_KF_m": horizontal_error_rms(wd, "KF_u"),
    }
    with RunLog(wd / "demo_log.txt", quiet=quiet, title="navlab-demo") as log:
        log.info(f"demo working directory: {wd.resolve()}")
        log.info(f"exported: {', '.join(p.name for p in exported)}")
        if figures:
            log.info(f"figures: {len(figures)} PNG files in {wd / 'figures'}")
        else:
            log.info("figures: the plot menu is not available in this installation")
        log.info(f"horizontal position error RMS: smoothed {summary['rms_horizontal_smooth_m']:.3f} m, "
                 f"real-time KF {summary['rms_horizontal_KF_m']:.3f} m")
    return summary
