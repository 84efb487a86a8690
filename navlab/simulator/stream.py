"""The simulation run piece by piece: bounded memory for missions of any length.

The run's N steps are simulated in pieces of :func:`piece_steps` steps (a few tens of thousands;
fewer when simulator.ini's ``max_memory_MB`` is small): the trajectory function, the exact
trajectory integration (:func:`navlab.simulator.trajectory.integrate_piece`, which continues the
state bit for bit), the true IMU increments and the IMU's errors
(:class:`navlab.simulator.sensors.IMUStream`, the random numbers of the whole run in the order of
earlier versions).  The main thread evaluates the trajectory function and integrates; each
:class:`Piece` is then finished and written by two writer threads while the next one is
computed (:class:`navlab.simulator.sinks.RunSink`): one derives the angles and writes the truth
files and truth histories, the other simulates the IMU's errors and writes its files and
histories (:mod:`navlab.core.streams`, :class:`navlab.core.results.StoreWriter`); the aiding
sensors (a few measurements per second) keep the truth at their own steps and are simulated at
the end.  Every file replaces its old version
only when the whole run succeeded.  Memory: two pieces and the aiding sensors' rows, whatever
the run's length.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, fields

import numpy as np

from navlab.core.config.simulator import DEFAULT_MAX_MEMORY_MB
from navlab.core.errors import ConfigError
from navlab.sensors import registry
from navlab.simulator import sensors as S
from navlab.simulator.trajectory import (Trajectory, TrajectoryCarry, check_rates,
                                         complete_angles, initial_frames, integrate_piece)

__all__ = ["piece_steps", "imu_multiple", "RunGrid", "Piece", "PieceSink", "simulate_pieces",
           "BYTES_PER_STEP", "MAX_PIECE_STEPS", "TRAJRATE_CALL_STEPS"]

#: steps per call of the trajectory function (calls start at multiples of this, as before)
TRAJRATE_CALL_STEPS = 20000
#: the longest piece [steps]: longer pieces gain nothing (numpy's per-call cost is amortised)
MAX_PIECE_STEPS = 3 * TRAJRATE_CALL_STEPS
#: memory per step of a piece in flight [bytes] (trajectory, IMU, text and store rows; measured
#: 1.6-1.8 kB), times two pieces (one computed, one written)
BYTES_PER_STEP = 2 * 1800


def piece_steps(max_memory_MB: float, m: int) -> int:
    """Steps per piece: at most MAX_PIECE_STEPS, at most half the budget ``max_memory_MB`` [MB]
    at BYTES_PER_STEP, a whole multiple of the IMU's step multiple ``m`` (at least one IMU
    step)."""
    budget = max(float(max_memory_MB), 1.0) * 1e6 / 2
    n = min(MAX_PIECE_STEPS, int(budget // BYTES_PER_STEP))
    return max(m, (n // m) * m)


def imu_multiple(h: float, h_IMU: float, n: int, *, file=None) -> tuple[int, int]:
    """(m, M): ``h_IMU = m h`` and the number of IMU samples M = floor(n / m) of a run of n steps
    (ConfigError naming ``h_IMU`` otherwise, as :func:`navlab.simulator.trajectory.imu_increments`)."""
    m_f = h_IMU / h
    m = int(round(m_f)) if np.isfinite(m_f) else 0
    if not (np.isfinite(h_IMU) and m >= 1 and abs(m_f - m) <= 1e-9 * max(1.0, m_f)):
        raise ConfigError(f"h_IMU = {h_IMU!r} s must be a whole multiple of the simulator step "
                          f"h = {h!r} s", file=file, key="h_IMU")
    if n // m < 1:
        raise ConfigError(f"h_IMU = {h_IMU!r} s is longer than the run", file=file, key="h_IMU")
    return m, n // m


@dataclass(frozen=True)
class RunGrid:
    """The simulator grid ``t_k = t0 + k h``, k = 0..n (time_grid's values, computed per piece)."""
    t0: float
    h: float
    n: int

    def epochs(self, a: int, b: int) -> np.ndarray:
        """t_a .. t_b (b - a + 1,) [s], bit for bit time_grid's."""
        return self.t0 + self.h * np.arange(a, b + 1, dtype=float)

    @property
    def step(self) -> float:
        """The step the integration uses: ``t_1 - t_0`` of the grid [s]."""
        e = self.epochs(0, 1)
        return float(e[1] - e[0])

    def at(self, k: np.ndarray) -> np.ndarray:
        return self.t0 + self.h * np.asarray(k, dtype=np.int64).astype(float)


class Piece:
    """One piece of the run as integrated: its Trajectory ``traj`` (angles not yet derived),
    the number of its epoch rows that are new (``rows``: all but the last, except in the run's
    last piece), its first step ``a``.  :meth:`truth` and :meth:`imu` finish it (each once, in
    whichever thread calls it first; the pieces must be finished in order)."""

    def __init__(self, traj: Trajectory, rows: int, a: int, imu, gathered: "Gathered"):
        self.traj, self.rows, self.a = traj, rows, a
        self._imu, self._gathered = imu, gathered
        self._truth_done = False
        self._imu_out = None

    def truth(self) -> Trajectory:
        """The Trajectory with its angles, its rows at the aiding sensors' steps gathered."""
        if not self._truth_done:
            complete_angles(self.traj)
            self._gathered.take(self.traj, self.a, self.rows)
            self._truth_done = True
        return self.traj

    def imu(self):
        """The IMU over the piece (:class:`IMUOut`, its errors simulated), or None."""
        if self._imu is None or self._imu_out is not None:
            return self._imu_out
        m, stream = self._imu
        traj = self.traj
        n = len(traj.t) - 1
        M_p = min(n // m, stream.M - stream.done)
        dth = traj.delta_theta[:M_p * m].reshape(M_p, m, 3).sum(axis=1)
        dv = traj.delta_v[:M_p * m].reshape(M_p, m, 3).sum(axis=1)
        tv = traj.t[m::m][:M_p]
        self._imu_out = IMUOut(tv, dth, dv, stream.piece(tv, dth, dv))
        return self._imu_out


class PieceSink:
    """Where the pieces go: ``piece(p)`` per :class:`Piece` (the base finishes it and keeps
    nothing); ``close()`` at the end (waits for pending work)."""

    def piece(self, p: Piece) -> None:
        p.truth()
        p.imu()

    def close(self) -> None:
        pass


@dataclass
class IMUOut:
    """The IMU over one piece: times ``tv`` (m,) [s], true increments ``dth``, ``dv`` (m, 3)
    [rad, m/s] and the simulated :class:`navlab.simulator.sensors.IMUPiece`."""
    tv: np.ndarray
    dth: np.ndarray
    dv: np.ndarray
    sim: S.IMUPiece


@dataclass
class Gathered:
    """The truth at the aiding sensors' steps: the union of their steps ``k`` (sorted) and the
    epoch fields of Trajectory at them (filled piece by piece)."""
    k: np.ndarray
    parts: dict = field(default_factory=dict)

    def take(self, traj: Trajectory, a: int, rows: int) -> None:
        lo, hi = np.searchsorted(self.k, [a, a + rows])
        if hi <= lo:
            return
        i = self.k[lo:hi] - a
        for f in _EPOCH_FIELDS:
            self.parts.setdefault(f, []).append(np.asarray(getattr(traj, f))[i])

    def trajectory(self) -> Trajectory:
        """A Trajectory whose epoch rows are the gathered ones (row j = step k[j]); its step
        fields are None."""
        kw = {f: (np.concatenate(self.parts[f]) if f in self.parts else None)
              for f in _EPOCH_FIELDS}
        kw.update({f: None for f in _STEP_FIELDS})
        return Trajectory(**kw)


_STEP_FIELDS = ("omg_LB_B_a", "v_EB_B_d_a", "delta_theta", "delta_v")
_EPOCH_FIELDS = tuple(f.name for f in fields(Trajectory) if f.name not in _STEP_FIELDS)


def _rates(func, file, grid: RunGrid, a: int, b: int):
    """The trajectory function on steps a..b-1, called on the same step ranges as one whole-run
    evaluation (starting at multiples of TRAJRATE_CALL_STEPS); checked (n, 3) arrays."""
    from navlab.core.errors import NavlabError
    from navlab.simulator.trajrate import evaluate_trajrate
    t = grid.epochs(a, b)[:-1]
    omg = np.empty((b - a, 3))
    vd = np.empty((b - a, 3))
    i = a
    while i < b:
        j = min(b, (i // TRAJRATE_CALL_STEPS + 1) * TRAJRATE_CALL_STEPS)
        tt = t[i - a:j - a]
        try:
            o, v = evaluate_trajrate(func, tt, grid.h)
        except NavlabError:
            raise
        except Exception as exc:  # noqa: BLE001 - the user's code: report it as a user error
            raise ConfigError(f"the trajectory function failed: {type(exc).__name__}: {exc}",
                              file=file) from exc
        for name, arr in (("omg_LB_B_a", o), ("v_EB_B_d_a", v)):
            arr = np.asarray(arr, float)
            if arr.shape != (len(tt), 3):
                raise ConfigError(f"the trajectory function returned {name} of shape "
                                  f"{arr.shape}, expected a 3-vector per step", file=file,
                                  key=name)
        omg[i - a:j - a] = check_rates("omg_LB_B_a", o, j - i, i)
        vd[i - a:j - a] = check_rates("v_EB_B_d_a", v, j - i, i)
        i = j
    return omg, vd


def simulate_pieces(func, file, init, grid: RunGrid, imu, sink: PieceSink, gathered: Gathered,
                    piece: int, bar=None, motion=None) -> None:
    """Simulate the run piece by piece into ``sink`` (module docstring).

    func, file : the trajectory function and its file; init : InitialState; grid : RunGrid;
    imu : None or (m, IMUStream); gathered : the aiding sensors' steps (filled); piece : steps
    per piece (a multiple of m); bar : a tqdm bar counting steps, or None; motion : the base
    motion (navlab.simulator.basemotion.BaseMotion) or None.
    """
    R_EL0, z0, R_LB0, v0 = initial_frames(init)
    carry = TrajectoryCarry(R_EL0, z0, R_LB0, v0, 0)
    n = grid.n
    for a in range(0, n, piece):
        b = min(n, a + piece)
        omg, vd = _rates(func, file, grid, a, b)
        traj = integrate_piece(carry, grid.epochs(a, b), omg, vd, n, grid.step, angles=False,
                               motion=motion)
        sink.piece(Piece(traj, b - a + (1 if b == n else 0), a, imu, gathered))
        if bar is not None:
            bar.update(b - a)
    sink.close()


def default_budget(cfg) -> float:
    """simulator.ini's ``max_memory_MB`` (the default when absent) [MB]."""
    v = getattr(cfg, "max_memory_MB", DEFAULT_MAX_MEMORY_MB)
    return float(v) if v is not None and math.isfinite(float(v)) else DEFAULT_MAX_MEMORY_MB


class WriterThread:
    """Runs one write job at a time in a background thread: ``submit(fn)`` waits for the job
    before (so at most one piece waits to be written) and re-raises its error."""

    def __init__(self):
        self._ex = ThreadPoolExecutor(1)
        self._fut = None

    def submit(self, fn) -> None:
        self.wait()
        self._fut = self._ex.submit(fn)

    def wait(self) -> None:
        if self._fut is not None:
            f, self._fut = self._fut, None
            f.result()

    def shutdown(self) -> None:
        try:
            self.wait()
        finally:
            self._ex.shutdown(wait=True)


def truth_rows(traj: Trajectory, rows: int) -> list:
    """(file name, (rows, 4) table) of the three truth files for the piece's new epoch rows."""
    r = slice(0, rows)
    return [("true_position.txt", np.column_stack((traj.t[r], traj.lat[r], traj.lon[r],
                                                   traj.z[r]))),
            ("true_attitude.txt", np.column_stack((traj.t[r], traj.roll[r], traj.pitch[r],
                                                   traj.yaw_north[r]))),
            ("true_velocity.txt", np.column_stack((traj.t[r], traj.v_EB_B[r])))]


def registry_imu_name() -> str:
    return registry.imu().name
