"""The size of an estimation before the filter runs: the results store it writes, the temporary
history files, the time; a run that cannot fit is refused before any work (docs/guarantees.md).

The KF steps are known exactly from the schedule (:func:`navlab.estimator.kalman.make_schedule`,
cheap next to the filter); the store holds per KF step about :data:`FLOATS_PER_STATE_STEP`
numbers per state without the smoother and :data:`FLOATS_PER_STATE_STEP_SMOOTH` with it
(navigation, biases, standard deviations and covariance blocks of the KF, the navigation
equations and the smoother; measured 43 and 167 numbers per step for 22 states), plus
:data:`FLOATS_PER_MEASUREMENT` per measurement (innovations); ``save_est_data_to_files`` adds the
same numbers as text.  With the smoother, the history P-, P+, Phi (3 N n^2 doubles) goes to
temporary files in the system's temporary folder once it exceeds ``max_memory_MB``.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass

from navlab.core.space import check_room, format_bytes, format_seconds

__all__ = ["EstEstimate", "estimate_est_run", "check_est_run", "FLOATS_PER_STATE_STEP",
           "FLOATS_PER_STATE_STEP_SMOOTH", "FLOATS_PER_MEASUREMENT"]

#: Store numbers per KF step and per state without / with the smoother (measured: 43 / 167
#: numbers per step for 22 states).
FLOATS_PER_STATE_STEP, FLOATS_PER_STATE_STEP_SMOOTH = 2.0, 7.6
#: Store numbers per processed measurement (innovation, its std, standardised; time; sensor).
FLOATS_PER_MEASUREMENT = 5.2
#: Text bytes per number of the optional text copy (``%.17g``).
TEXT_BYTES_PER_NUMBER = 19.0
#: Fixed part of a store: index.json, ini copies, marker [bytes].
FIXED_BYTES = 30e3
#: Seconds per KF step at 22 states (scaled with n^2), per IMU sample, and the start.
SECONDS_PER_KF_STEP, SECONDS_PER_IMU_SAMPLE, START_SECONDS = 60e-6, 0.5e-6, 2.0
#: Runs above these are announced before they start.
ANNOUNCE_BYTES, ANNOUNCE_SECONDS = 200e6, 20.0


@dataclass(frozen=True)
class EstEstimate:
    """What an estimation takes: ``n_KF`` steps, ``disk_bytes`` of the store (data/results/est),
    ``temp_bytes`` of the history's temporary files, ``seconds``."""

    n_KF: int
    disk_bytes: float
    temp_bytes: float
    seconds: float

    def text(self) -> str:
        """``'about 1.3 GB on disk, 40 s'``."""
        return (f"about {format_bytes(self.disk_bytes + self.temp_bytes)} on disk, "
                f"{format_seconds(self.seconds)}")


def estimate_est_run(inp, opts, cfg) -> EstEstimate:
    """Estimate the store, the temporary files and the time of the run (module docstring).

    Parameters
    ----------
    inp : navlab.estimator.inputs.EstimatorInputs
        The inputs read (IMU times, sensor series, layout).
    opts : navlab.estimator.kalman.FilterOptions
        The filter options (``keep_history``, ``memmap_limit_bytes``).
    cfg : EstimatorConfig
        estimator.ini (``make_smoothed_estimates``, ``save_est_data_to_files``).

    Returns
    -------
    EstEstimate
        KF steps, bytes of the store and of the temporary history, seconds.
    """
    from navlab.estimator.kalman import make_schedule
    sch = make_schedule(inp.imu_tv, inp.k_start, inp.k_stop, inp.t_start, inp.series, opts)
    N, n = int(sch.t.size), int(inp.layout.n)
    smooth = bool(cfg.make_smoothed_estimates)
    per = FLOATS_PER_STATE_STEP_SMOOTH if smooth else FLOATS_PER_STATE_STEP
    floats = N * per * n + sch.ev_step.size * FLOATS_PER_MEASUREMENT
    disk = floats * 8.0 + FIXED_BYTES
    if int(cfg.save_est_data_to_files) == 1:
        disk += floats * TEXT_BYTES_PER_NUMBER
    hist = 3 * 8.0 * N * n * n if opts.keep_history else 0.0
    temp = hist if hist > opts.memmap_limit_bytes else 0.0
    seconds = (START_SECONDS + N * SECONDS_PER_KF_STEP * (n / 22.0) ** 2 * (2 if smooth else 1)
               + (inp.k_stop - inp.k_start) * SECONDS_PER_IMU_SAMPLE)
    return EstEstimate(N, disk, temp, seconds)


def check_est_run(workdir, inp, opts, cfg, log) -> EstEstimate:
    """Refuse an estimation whose store (or temporary history) does not fit the free space;
    announce a large one.  Nothing is computed or written before.

    Parameters
    ----------
    workdir : str or Path
        The working directory.
    inp, opts, cfg
        As :func:`estimate_est_run`.
    log : navlab.core.log.RunLog
        Where the announcement goes.

    Returns
    -------
    EstEstimate
        The estimate.

    Raises
    ------
    navlab.core.space.NoRoomError
        The store or the temporary history needs more than the free space.
    """
    from navlab.core.workdir import results_dir
    est = estimate_est_run(inp, opts, cfg)
    what = f"this estimation ({est.n_KF} KF steps, {inp.layout.n} states)"
    check_room(results_dir(workdir, "est").parent, est.disk_bytes, what=what,
               advice=" (a shorter interval, fewer measurements, save_est_data_to_files = 0)")
    if est.temp_bytes:
        check_room(tempfile.gettempdir(), est.temp_bytes, what=f"{what}'s smoother history",
                   key="max_memory_MB", advice=" (raise max_memory_MB, or set TMPDIR to a "
                   "disk with room)")
    if est.disk_bytes + est.temp_bytes > ANNOUNCE_BYTES or est.seconds > ANNOUNCE_SECONDS:
        log.info(f"this run writes {est.text()} (estimate)")
    return est
