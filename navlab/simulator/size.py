"""The size of a simulation before it runs: bytes on disk, memory, time; and the refusals.

:func:`estimate_run` counts what ``navlab-sim`` will write from the steps, the IMU's rate and
every aiding sensor's measurement count (docs/simulator.md lists the files): the text files of
Appendix D at :data:`TEXT_BYTES_PER_NUMBER` (``%.17g``), the results store ``sim`` at 8 bytes per
number, plus :data:`FIXED_BYTES` (ini copies, index, marker).  :func:`check_run` refuses, before
anything is computed or written, a run of more than ``max_sim_steps`` steps (simulator.ini), one
whose files do not fit the free space of the working directory's disk, or one whose measurement
times do not fit in memory; runs above :data:`ANNOUNCE_BYTES` or :data:`ANNOUNCE_SECONDS` are
announced (``about 1.3 GB on disk, 40 s``).  The figures were measured on the project machine
(docs/performance.md: 795 bytes per step of a 24 h run at 100 Hz, 5-8 us per step of trajectory
and IMU, about 250 MB/s of writes); the estimate is within +-50 % of the bytes written
(tests/test_reliability_space.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from navlab.core.space import check_room, format_bytes, format_seconds
from navlab.sensors import registry

__all__ = ["RunEstimate", "estimate_run", "check_run", "sensor_count", "TEXT_BYTES_PER_NUMBER",
           "FIXED_BYTES", "ANNOUNCE_BYTES", "ANNOUNCE_SECONDS"]

#: Mean length of a number in the D.2 and truth text files, separator included [bytes].
TEXT_BYTES_PER_NUMBER = 19.0
#: Numbers per epoch in the truth text files (true_position, true_attitude, true_velocity).
TRUTH_TEXT_NUMBERS = 12
#: Numbers per epoch and per step in the store ``sim`` (navlab.simulator.sinks TRUTH_UNITS,
#: STEP_UNITS) and per IMU sample (IMU_UNITS).
STORE_NUMBERS_EPOCH, STORE_NUMBERS_STEP, STORE_NUMBERS_IMU = 35, 7, 13
#: IMU text numbers per sample: IMU_tv, delta_theta (3), delta_v (3).
IMU_TEXT_NUMBERS = 7
#: Everything else a run writes: index.json, the marker, sim_ini_used/, constants [bytes].
FIXED_BYTES = 60e3
#: Memory per aiding measurement while the run holds it (truth rows, errors, output) [bytes]
#: (measured 316 bytes when the sensors share their steps: 800 000 measurements, +253 MB).
MEMORY_PER_MEASUREMENT = 500.0
#: Memory of the process before the run's histories (Python, numpy, numba) [bytes].
BASE_MEMORY = 250e6
#: Seconds per step (trajectory and IMU), written bytes per second and the start (imports,
#: compiled kernels) of the project machine under the load of several jobs.
SECONDS_PER_STEP, BYTES_PER_SECOND, START_SECONDS = 8e-6, 250e6, 1.5
#: Runs above these are announced before they start.
ANNOUNCE_BYTES, ANNOUNCE_SECONDS = 200e6, 20.0


@dataclass(frozen=True)
class RunEstimate:
    """What a simulation will take: ``n`` steps, ``imu_samples``, ``counts`` (aiding sensor ->
    measurements), ``disk_bytes`` written into data/, ``memory_bytes`` at the peak and
    ``seconds`` on the project machine."""

    n: int
    imu_samples: int
    counts: dict
    disk_bytes: float
    memory_bytes: float
    seconds: float

    def text(self) -> str:
        """``'about 1.3 GB on disk, 40 s'``."""
        return f"about {format_bytes(self.disk_bytes)} on disk, {format_seconds(self.seconds)}"


def sensor_count(t_start: float, t_stop: float, h_sensor: float) -> int:
    """Measurements of a sensor at the constant step ``h_sensor`` [s] over ``[t_start, t_stop]``
    (as :func:`navlab.simulator.timevectors.constant_rate_times`, without making them).

    Parameters
    ----------
    t_start, t_stop : float
        The run's first and last epoch [s].
    h_sensor : float
        The sensor's time step [s] (> 0).

    Returns
    -------
    int
        ``floor((t_stop - t_start) / h_sensor) + 1`` (0 for a step that is not positive).
    """
    if not (h_sensor > 0 and math.isfinite(h_sensor)):
        return 0
    q = (t_stop - t_start) / h_sensor + 1e-9
    return int(math.floor(q)) + 1 if math.isfinite(q) else 2 ** 62


def estimate_run(workdir, cfgs, n: int, imu_m: int | None, keep: bool = False) -> RunEstimate:
    """Estimate the files, memory and time of a simulation of ``n`` steps (module docstring).

    Parameters
    ----------
    workdir : str or Path
        The working directory (for ``<sensor>_tv_desired.txt``).
    cfgs : navlab.sensors.configs.SimConfigs
        simulator.ini and the sensors' ini files.
    n : int
        Simulator steps.
    imu_m : int or None
        Simulator steps per IMU sample (None: no IMU).
    keep : bool
        The whole run is held in memory too.

    Returns
    -------
    RunEstimate
        Bytes written into data/, peak memory [bytes], seconds.
    """
    from navlab.simulator.timevectors import desired_tv_path, read_desired_tv
    sim = cfgs.simulator
    t0 = float(sim.sim_starttime)
    t_end = t0 + n * float(sim.h)
    M = n // imu_m if imu_m else 0
    counts = {}
    aiding = 0.0
    imu = registry.imu().name
    for s, cfg in cfgs.sensors.items():
        if cfg is None or s == imu:
            continue
        defn = registry.get(s)
        if getattr(cfg, f"{s}_tv_from_file", 0) == 1:
            path = desired_tv_path(workdir, s)
            k = min(n + 1, len(read_desired_tv(path)) if path.is_file() else 0)
        else:
            k = min(n + 1, sensor_count(t0, t_end, float(getattr(cfg, f"h_{s}"))))
        counts[s] = k
        cols = sum(c for _, c in defn.files[1])
        aiding += k * ((1 + cols) * TEXT_BYTES_PER_NUMBER + (1 + 3 * defn.dim) * 8.0)
    write = int(sim.save_sim_data_to_files) == 1
    text = ((n + 1) * TRUTH_TEXT_NUMBERS + M * IMU_TEXT_NUMBERS) * TEXT_BYTES_PER_NUMBER
    store = ((n + 1) * STORE_NUMBERS_EPOCH + n * STORE_NUMBERS_STEP + M * STORE_NUMBERS_IMU) * 8.0
    disk = (text + store + aiding + FIXED_BYTES) if write else 0.0
    from navlab.simulator.stream import BYTES_PER_STEP, default_budget, piece_steps
    piece = piece_steps(default_budget(sim), imu_m or 1)
    memory = BASE_MEMORY + piece * BYTES_PER_STEP + sum(counts.values()) * MEMORY_PER_MEASUREMENT
    if keep or not write:
        memory += (n + 1) * BYTES_PER_STEP / 2
    seconds = START_SECONDS + n * SECONDS_PER_STEP + disk / BYTES_PER_SECOND
    return RunEstimate(n, M, counts, disk, memory, seconds)


def check_run(workdir, cfgs, n: int, imu_m: int | None, log, keep: bool = False) -> RunEstimate:
    """Refuse a simulation that is too long, does not fit the disk or the memory; announce a
    large one (module docstring).  Nothing is computed or written before.

    Parameters
    ----------
    workdir : str or Path
        The working directory.
    cfgs : navlab.sensors.configs.SimConfigs
        The ini files.
    n : int
        Simulator steps.
    imu_m : int or None
        Simulator steps per IMU sample.
    log : navlab.core.log.RunLog
        Where the announcement goes.
    keep : bool
        The run is held in memory too.

    Returns
    -------
    RunEstimate
        The estimate.

    Raises
    ------
    navlab.core.errors.ConfigError
        More than ``max_sim_steps`` steps.
    navlab.core.space.NoRoomError
        The files need more than the free space, or the run more than the available memory.
    """
    from navlab.core.errors import ConfigError
    from navlab.core.workdir import data_dir
    sim = cfgs.simulator
    cap = float(sim.max_sim_steps)
    file = sim.where("sim_stoptime")[0]
    if n > cap:
        raise ConfigError(f"the run has {n:.3g} steps ((sim_stoptime - sim_starttime) / h), "
                          f"more than max_sim_steps = {cap:.3g}: make h larger or the run "
                          "shorter, or raise max_sim_steps (simulator.ini) if you mean it",
                          file=file, key="sim_stoptime")
    est = estimate_run(workdir, cfgs, n, imu_m, keep)
    import os
    where = Path(os.path.realpath(data_dir(workdir))).parent     # data/ may be a symlink
    check_room(where, est.disk_bytes, what=f"this simulation ({n} steps)",
               file=file, key="sim_stoptime", memory_bytes=est.memory_bytes,
               advice=" (sim_stoptime, h, the sensors' h_<sensor>)")
    if est.disk_bytes > ANNOUNCE_BYTES or est.seconds > ANNOUNCE_SECONDS:
        log.info(f"this run writes {est.text()} (estimate)")
    return est
