"""``navlab-demo``: the whole simulation workflow on the guide's example, headless.

Makes a simulation working directory from the template (or reuses one made earlier), simulates,
estimates with smoothing, exports the guide's D.1 files, saves the standard figures as PNG, and
prints how far the real-time (Kalman filter) and the smoothed positions are from the truth, each
with the std the estimator predicted for it.

The demo's own working directory is the ``sim`` template (the guide's example: an AUV at 60 deg N,
240 s, posm every 5 s, depth, DVL and compass; the initial pitch set so that the guide's pitch
oscillation runs about a level path) with one change that shows what the smoother is for:
the vehicle loses both its position fixes and its DVL bottom lock from 80 s to 170 s
(``posm_tv_desired.txt`` and ``DVL_tv_desired.txt``, guide 5.1.2). In that gap the real-time
solution is IMU + depth + compass only and drifts (about 11 m RMS with the template's seed); the
smoother, with the fixes on both sides, bridges it to the accuracy of the fixes themselves (about
2 m, the posm bias of posm_sim.ini). A directory made earlier is used as it is (edit it and run
again).
"""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np

from navlab.core.datafiles import read_matrix, read_tv
from navlab.core.log import RunLog
from navlab.core.nvector import lat_long2n_E, n_EA_E_and_n_EB_E2p_AB_N
from navlab.core.results import load_results
from navlab.core.workdir import data_dir

__all__ = ["run_demo", "horizontal_error_rms", "horizontal_errors", "sensor_gaps", "DEMO_GAP",
           "DEMO_GAP_SENSORS"]

#: the demo's initial pitch [deg]: minus the mean of the guide's pitch oscillation,
#: -7 / (2 pi 0.17) deg (trajrate.py's 7 deg/s at 0.17 Hz, integrated from pitch 0)
DEMO_PITCH_DEG = -7.0 / (0.17 * 2.0 * 3.141592653589793)
#: the demo's sensor outage [s]: no posm and no DVL measurement strictly inside it
DEMO_GAP = (80.0, 170.0)
DEMO_GAP_SENSORS = ("posm", "DVL")


@dataclasses.dataclass(frozen=True)
class HorizontalError:
    """RMS horizontal error [m] of an estimate against the truth over some KF steps, and the RMS
    of the horizontal std the estimator predicted, sqrt(std_north^2 + std_east^2), over the same
    steps [m]; ``n`` steps."""
    rms: float
    std: float
    n: int


def horizontal_errors(workdir: Path, source: str):
    """KF times t (N,) [s], north/east error (N, 2) [m] of the estimate ``source`` (``smooth`` or
    ``KF_u``) against the truth, and its predicted horizontal std (N,) [m].

    The truth (``data/true_position.txt``, one row per simulator step) is interpolated in latitude
    and longitude to the Kalman filter times; the difference is taken in the north-east plane."""
    truth = read_matrix(data_dir(workdir) / "true_position.txt", 4)
    res = load_results(workdir, store="est")
    t = np.asarray(res["KF_tv"])
    lat = np.interp(t, truth[:, 0], truth[:, 1])
    lon = np.interp(t, truth[:, 0], np.unwrap(truth[:, 2]))
    p_N = n_EA_E_and_n_EB_E2p_AB_N(lat_long2n_E(lat, lon), np.asarray(res[f"sav_n_E_{source}"]))
    std = np.hypot(np.asarray(res[f"sav_std_north_{source}"]),
                   np.asarray(res[f"sav_std_east_{source}"]))
    return t, np.asarray(p_N)[:, :2], std


def horizontal_error_rms(workdir: Path, source: str, interval=None) -> HorizontalError:
    """:class:`HorizontalError` of ``source`` over the whole run, or over the KF steps strictly
    inside ``interval`` = (t0, t1) [s]."""
    t, e, std = horizontal_errors(workdir, source)
    m = np.ones(t.size, bool) if interval is None else (t > interval[0]) & (t < interval[1])
    if not m.any():
        return HorizontalError(float("nan"), float("nan"), 0)
    return HorizontalError(float(np.sqrt(np.mean(np.sum(e[m] ** 2, axis=1)))),
                           float(np.sqrt(np.mean(std[m] ** 2))), int(m.sum()))


def sensor_gaps(tv, factor: float = 3.0) -> list[tuple[float, float]]:
    """Gaps (t0, t1) [s] between consecutive measurement times tv (N,) [s] longer than
    ``factor`` times the median step, longest first."""
    tv = np.asarray(tv, float)
    if tv.size < 3:
        return []
    d = np.diff(tv)
    k = np.flatnonzero(d > factor * np.median(d))
    return [(float(tv[i]), float(tv[i + 1])) for i in k[np.argsort(-d[k], kind="stable")]]


def _gap_covered(wd: Path, sensor: str, gap) -> bool:
    """True when ``sensor`` has no measurement strictly inside ``gap`` = (t0, t1) [s]."""
    path = data_dir(wd) / f"{sensor}_tv.txt"
    if not path.exists():
        return True
    tv = read_tv(path)
    return not np.any((tv > gap[0] + 1e-9) & (tv < gap[1] - 1e-9))


def _make_demo_workdir(wd: Path) -> None:
    """The ``sim`` template in ``wd`` with the demo's posm and DVL gap (module docstring)."""
    from navlab.core.config import load_config, write_config
    from navlab.sensors import configs, registry
    from navlab.simulator.timevectors import make_and_save_sensor_tv
    from navlab.templates import new_workdir

    new_workdir("sim", wd)
    # the guide's pitch oscillation (7 deg/s at 0.17 Hz) starts at its lowest pitch, so that the
    # vehicle oscillates about a level path (as the simulator's truth and the estimator's initial
    # value say) instead of climbing out of the water at 0.5 m/s
    for cls in (configs.simulator_config(), configs.estimator_config()):
        cfg = load_config(cls, wd)
        write_config(dataclasses.replace(cfg, pitch_deg=DEMO_PITCH_DEG), wd / cls.FILENAME)
    sim = load_config(configs.simulator_config(), wd)
    a, b = DEMO_GAP
    for sensor in DEMO_GAP_SENSORS:
        cls = registry.get(sensor).sim_config
        cfg = load_config(cls, wd)
        h = getattr(cfg, f"h_{sensor}")
        make_and_save_sensor_tv(wd, sensor, [(sim.sim_starttime, a, 1.0 / h),
                                             (b, sim.sim_stoptime, 1.0 / h)])
        write_config(dataclasses.replace(cfg, **{f"{sensor}_tv_from_file": 1}),
                     wd / cls.FILENAME)


def run_demo(directory: str | Path = "navlab-demo", quiet: bool = False,
             after_simulation=None) -> dict:
    """Run the demo in ``directory`` (made as the module docstring says when it has no
    simulator.ini; used as it is otherwise).  ``after_simulation``: called with the working
    directory between the simulation and the estimator (navlab-demo compiles the filter loop
    there and waits for the warm-up's workers, which compile the estimator's other kernels
    while the simulator runs).

    Returns a summary dict: ``workdir``, ``exported`` and ``figures`` (paths), ``KF`` and
    ``smooth`` (:class:`HorizontalError` over the whole run), ``gap`` ((t0, t1) [s], the longest
    posm gap, or None) with ``KF_gap`` and ``smooth_gap`` over it, and, as before,
    ``rms_horizontal_smooth_m`` / ``rms_horizontal_KF_m`` [m].
    """
    from navlab.estimator.run import run_estimator
    from navlab.export.run import run_export
    from navlab.simulator.run import run_simulator

    wd = Path(directory)
    if not (wd / "simulator.ini").exists():
        _make_demo_workdir(wd)
    run_simulator(wd, quiet=quiet, plot=False)
    if after_simulation is not None:
        after_simulation(wd)
    run_estimator(wd, quiet=quiet, plot=False)
    exported = run_export(wd, formats=("txt",))
    figures: list = []
    if importlib.util.find_spec("navlab.plot.menu") is not None:
        from navlab.plot.menu import run_plot
        figures = list(run_plot(wd, save=wd / "figures", all_figures=True) or [])
    posm_tv = data_dir(wd) / "posm_tv.txt"
    gaps = sensor_gaps(read_tv(posm_tv)) if posm_tv.exists() else []
    gap = gaps[0] if gaps else None
    summary = {"workdir": wd, "exported": exported, "figures": figures, "gap": gap}
    for src, name in (("KF_u", "KF"), ("smooth", "smooth")):
        summary[name] = horizontal_error_rms(wd, src)
        summary[f"{name}_gap"] = horizontal_error_rms(wd, src, gap) if gap else None
    summary["rms_horizontal_smooth_m"] = summary["smooth"].rms
    summary["rms_horizontal_KF_m"] = summary["KF"].rms

    def row(what, kf, sm):
        return f"  {what:<32}{kf.rms:7.2f} ({kf.std:5.2f}){sm.rms:10.2f} ({sm.std:5.2f})"

    with RunLog(wd / "demo_log.txt", quiet=quiet, title="navlab-demo") as log:
        log.info(f"demo working directory: {wd.resolve()}")
        log.info(f"exported: {', '.join(p.name for p in exported)}")
        if figures:
            log.info(f"figures: {len(figures)} PNG files in {wd / 'figures'}")
        else:
            log.info("figures: the plot menu is not available in this installation")
        log.info("horizontal position error against the truth, RMS [m] (in brackets the std the "
                 "estimator predicted, RMS):")
        log.info(f"  {'':<32}{'real-time (KF)':>15}{'smoothed':>18}")
        log.info(row("whole run", summary["KF"], summary["smooth"]))
        if gap:
            off = [s for s in DEMO_GAP_SENSORS if _gap_covered(wd, s, gap)] or ["posm"]
            what = f"without {' and '.join(off)}"
            log.info(row(f"{what} {gap[0]:g}-{gap[1]:g} s", summary["KF_gap"],
                         summary["smooth_gap"]))
            kf, sm = summary["KF_gap"], summary["smooth_gap"]
            log.info(f"the smoother bridged the {gap[1] - gap[0]:g} s {what}: {sm.rms:.2f} m "
                     f"against {kf.rms:.2f} m in real time (predicted {sm.std:.2f} m and "
                     f"{kf.std:.2f} m)")
    return summary
