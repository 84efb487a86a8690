"""Sensor error simulators (guide 2.3, 4.1.1, E.1): the IMU and the aiding sensors' error draws.

Error components, per sensor axis (guide 4.1.1, navigation-reference section 5):

* white noise ``w``: Gaussian, independent per measurement.  For the IMU the ini gives a power
  density ``pd`` and the increment noise has std ``pd sqrt(h_IMU)``;
* bias ``D*_bias``: first-order Markov process (guide eq. 4.1), sampled at the sensor's own
  measurement times with the exact discretisation ``x_k = a_k x_{k-1} + sqrt(std_k^2 (1 - a_k^2))
  n_k``, ``a_k = exp(-(t_k - t_{k-1})/T_k)``, ``x_0 ~ N(0, std_0^2)``; ``std_k``/``T_k`` are the
  values valid at measurement k (varying quality, guide 5.2.1), so the recursion is exact for
  parameters that are piecewise constant on ``(t_{k-1}, t_k]``;
* scale factor ``D*_sf``: one Gaussian draw per run and axis;
* misalignment (extension): the sensor triad S is rotated relative to B by a small rotation
  vector ``e`` (one Gaussian draw per run and axis, std in deg): ``R_BS = exp([e]x)``, and the
  sensor measures components along its own axes, ``R_SB = R_BS^T``;
* random constant bias ``D*_const`` (extension): one Gaussian draw per run and axis.

Measurement equations (the scale factor acts on each sensor axis, after the projection onto the
misaligned axes): IMU ``delta_theta_m = diag(1 + sf_g) R_SB_g delta_theta + (Domg_bias_k +
Domg_const) h_IMU + w_g``, and the same for ``delta_v`` with the accelerometer parameters; each
aiding sensor's measurement from the truth and these errors is its definition's ``measure``
(navlab/sensors/: DVL ``v_EB_B_m = diag(1 + sf) R_SB v_EB_B + bias + const + w``, depthm
``z_m = z + ...``, posm the n-vector of ``p_EB_E + R_EL [dp_x, dp_y, 0]``, cmps
``wrap_2pi(yaw_north + ...)``).

Random numbers: one ``numpy.random.Generator`` per sensor (the caller spawns them from one
``SeedSequence``); each sensor draws in a fixed order: constants (scale factor, misalignment,
constant bias), then the Markov normals, then the white-noise normals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from navlab.sensors.base import misalignment_R_SB, scale_and_misalign

__all__ = ["ErrorModel", "IMUParams", "IMUErrors", "AidingErrors", "markov_series", "simulate_imu",
           "IMUStream", "IMUPiece", "simulate_aiding_errors", "BlockTruth", "simulate_block",
           "block_generator"]


@dataclass
class ErrorModel:
    """Per-measurement error parameters of one aiding sensor with n axes (K measurements).

    std_w (K, n): white-noise std; std_bias (K, n): Markov bias std; T (K, n): bias time constant
    [s].  Units those of the sensor's measurement (m, m/s, rad).  ``n_groups`` = number of
    parameter groups given by a quality-intervals file (0 = none, constant quality from the ini).
    """

    std_w: np.ndarray
    std_bias: np.ndarray
    T: np.ndarray
    n_groups: int = 0

    @classmethod
    def constant(cls, K: int, std_w, std_bias, T) -> "ErrorModel":
        """The error model from ini values for K measurements: each (n,), (K, n) or scalar."""
        n = np.atleast_1d(np.asarray(std_w, float)).shape[-1]
        f = lambda v: np.array(np.broadcast_to(np.asarray(v, float), (K, n)))
        return cls(std_w=f(std_w), std_bias=f(std_bias), T=f(T), n_groups=0)


@numba.njit(cache=True)
def _markov_recursion(a, drive, x0_std, normals):
    """x_0 = x0_std n_0, x_k = a_k x_{k-1} + drive_k n_k (all (K, n) except x0_std (n,))."""
    K, n = normals.shape
    x = np.empty((K, n))
    for j in range(n):
        x[0, j] = x0_std[j] * normals[0, j]
    for k in range(1, K):
        for j in range(n):
            x[k, j] = a[k, j] * x[k - 1, j] + drive[k, j] * normals[k, j]
    return x


def markov_series(tv, std, T, normals) -> np.ndarray:
    """First-order Markov samples at times ``tv`` with per-sample std and time constant.

    Parameters
    ----------
    tv : (K,) sample times [s], non-decreasing.
    std : (K, n) stationary std valid at each sample (any unit); T : (K, n) time constant [s].
    normals : (K, n) standard normal draws.

    Returns
    -------
    x : (K, n), ``x_0 = std_0 n_0``, ``x_k = a_k x_{k-1} + sqrt(std_k^2 (1 - a_k^2)) n_k`` with
    ``(a_k, .) = navlab.core.stochastic.markov_coefficients(std_k, T_k, t_k - t_{k-1})`` (exact
    discretisation of guide eq. 4.1, navigation-reference section 5).
    """
    from navlab.core.stochastic import markov_coefficients
    tv = np.asarray(tv, float)
    std = np.asarray(std, float)
    T = np.asarray(T, float)
    K = std.shape[0]
    if K == 0:
        return np.zeros_like(std)
    dt = np.diff(tv, prepend=tv[0])[:, None] * np.ones((1, std.shape[1]))
    a, drive = markov_coefficients(std, T, dt)
    a = np.ascontiguousarray(np.broadcast_to(a, std.shape), dtype=float)
    drive = np.ascontiguousarray(np.broadcast_to(drive, std.shape), dtype=float)
    return _markov_recursion(a, drive, np.ascontiguousarray(std[0]),
                             np.ascontiguousarray(normals, dtype=float))


@dataclass
class IMUParams:
    """IMU error parameters (IMU_sim.ini, guide E.1.2), SI units, each (3,) over x, y, z.

    pd_mn_gyro [rad/sqrt(s)], std/T_Domg_gyro_bias [rad/s, s], std_Domg_gyro_sf [-],
    std_gyro_misalign [rad], std_Domg_gyro_const [rad/s]; the same for the accelerometers with
    pd [m/s^(3/2)], bias and const [m/s^2].
    """

    pd_mn_gyro: np.ndarray
    std_Domg_gyro_bias: np.ndarray
    T_Domg_gyro_bias: np.ndarray
    std_Domg_gyro_sf: np.ndarray
    std_gyro_misalign: np.ndarray
    std_Domg_gyro_const: np.ndarray
    pd_mn_acc: np.ndarray
    std_Df_acc_bias: np.ndarray
    T_Df_acc_bias: np.ndarray
    std_Df_acc_sf: np.ndarray
    std_acc_misalign: np.ndarray
    std_Df_acc_const: np.ndarray


@dataclass
class IMUErrors:
    """True IMU errors drawn in one run (SI units; M IMU samples).

    Domg_gyro_sf, Df_acc_sf (3,) [-]; gyro_misalign, acc_misalign (3,) rotation vectors of the
    sensor axes relative to B [rad]; Domg_gyro_const (3,) [rad/s], Df_acc_const (3,) [m/s^2];
    sav_Domg_gyro_bias (M, 3) [rad/s] and sav_Df_acc_bias (M, 3) [m/s^2] Markov biases at IMU_tv;
    sav_w_gyro (M, 3) [rad] and sav_w_acc (M, 3) [m/s] white increment noise.
    """

    Domg_gyro_sf: np.ndarray
    Df_acc_sf: np.ndarray
    gyro_misalign: np.ndarray
    acc_misalign: np.ndarray
    Domg_gyro_const: np.ndarray
    Df_acc_const: np.ndarray
    sav_Domg_gyro_bias: np.ndarray
    sav_Df_acc_bias: np.ndarray
    sav_w_gyro: np.ndarray = field(repr=False)
    sav_w_acc: np.ndarray = field(repr=False)


def simulate_imu(IMU_tv, delta_theta, delta_v, h_IMU: float, p: IMUParams,
                 rng: np.random.Generator):
    """Measured IMU increments from the true ones (module docstring for the equations).

    Parameters
    ----------
    IMU_tv : (M,) sample times [s]; delta_theta (M, 3) [rad], delta_v (M, 3) [m/s]: true
    increments in B; h_IMU : IMU interval [s]; p : error parameters; rng : the IMU's generator.

    Returns
    -------
    (delta_theta_gyro_m (M, 3) [rad], delta_v_acc_m (M, 3) [m/s], IMUErrors).
    Draw order: sf_g, sf_a, misalign_g, misalign_a, const_g, const_a (3 each), Markov normals
    gyro then acc (M, 3 each), white normals gyro then acc (M, 3 each).  The same as
    :class:`IMUStream` over one piece.
    """
    stream = IMUStream(len(IMU_tv), h_IMU, p, rng)
    piece = stream.piece(np.asarray(IMU_tv, float), delta_theta, delta_v)
    err = IMUErrors(Domg_gyro_sf=stream.sf_g, Df_acc_sf=stream.sf_a,
                    gyro_misalign=stream.mis_g, acc_misalign=stream.mis_a,
                    Domg_gyro_const=stream.c_g, Df_acc_const=stream.c_a,
                    sav_Domg_gyro_bias=piece.b_g, sav_Df_acc_bias=piece.b_a,
                    sav_w_gyro=piece.w_g, sav_w_acc=piece.w_a)
    return piece.dth_m, piece.dv_m, err


@numba.njit(cache=True)
def _markov_continue(a, drive, x_prev, normals, out):
    """out_k = a_k out_{k-1} + drive_k n_k with out_{-1} = x_prev (n,); all else (K, n).  The
    same arithmetic as :func:`_markov_recursion` after its first row."""
    K, n = normals.shape
    for j in range(n):
        out[0, j] = a[0, j] * x_prev[j] + drive[0, j] * normals[0, j]
    for k in range(1, K):
        for j in range(n):
            out[k, j] = a[k, j] * out[k - 1, j] + drive[k, j] * normals[k, j]


#: normals drawn per call when a stream is skipped ahead (bounded memory)
_SKIP_ROWS = 1 << 16


def _skip_normals(rng: np.random.Generator, rows: int) -> None:
    """Advance ``rng`` past ``rows`` x 3 standard normals (drawn and dropped in pieces)."""
    for i in range(0, rows, _SKIP_ROWS):
        rng.standard_normal((min(_SKIP_ROWS, rows - i), 3))


class _Skipper:
    """The four generators of an IMUStream's (M, 3) blocks of normals: copies of ``g`` skipped
    ahead by 0, M, 2M and 3M rows, computed in a daemon thread (:meth:`result` waits)."""

    def __init__(self, g: np.random.Generator, M: int):
        import threading
        self._out, self._err = None, None
        self._thread = threading.Thread(target=self._run, args=(g, M), daemon=True,
                                        name="navlab-imu-skip")
        self._thread.start()

    def _run(self, g, M):
        try:
            out = []
            for i in range(4):
                out.append(_copy_rng(g))
                if i < 3:
                    _skip_normals(g, M)
            self._out = out
        except BaseException as exc:  # noqa: BLE001 - handed to the caller of result()
            self._err = exc

    def result(self) -> list:
        self._thread.join()
        if self._err is not None:
            raise self._err
        return self._out


def _copy_rng(rng: np.random.Generator) -> np.random.Generator:
    bg = type(rng.bit_generator)()
    bg.state = rng.bit_generator.state
    return np.random.Generator(bg)


@dataclass
class IMUPiece:
    """The simulated IMU over a piece of the run (m samples): measured increments ``dth_m``,
    ``dv_m`` (m, 3) [rad, m/s], Markov biases ``b_g`` [rad/s], ``b_a`` [m/s^2] and white
    increment noise ``w_g`` [rad], ``w_a`` [m/s] (m, 3)."""

    dth_m: np.ndarray
    dv_m: np.ndarray
    b_g: np.ndarray
    b_a: np.ndarray
    w_g: np.ndarray
    w_a: np.ndarray


class IMUStream:
    """The IMU's errors over a run of M samples, simulated piece by piece in time order.

    The random numbers are those of :func:`simulate_imu` for the whole run, in its draw order
    (constants, Markov normals gyro then acc, white normals gyro then acc, M x 3 each): at the
    start the generator is copied and skipped ahead to where each of the four (M, 3) blocks
    begins (drawing and dropping the normals before it, in a background thread: numpy draws
    without the GIL, so the skipping overlaps the trajectory's first pieces; the first
    :meth:`piece` waits for it), so each block is then drawn piece by piece from its own copy.  A run simulated in pieces is bit for bit the run simulated at
    once, whatever the pieces (numpy fills arrays of normals in order).

    Parameters
    ----------
    M : number of IMU samples of the run; h_IMU : IMU interval [s]; p : error parameters;
    rng : the IMU's generator (its constants are drawn at once; it is left after them).
    """

    def __init__(self, M: int, h_IMU: float, p: IMUParams, rng: np.random.Generator):
        self.M, self.h, self.p = int(M), float(h_IMU), p
        self.sf_g = rng.standard_normal(3) * p.std_Domg_gyro_sf
        self.sf_a = rng.standard_normal(3) * p.std_Df_acc_sf
        self.mis_g = rng.standard_normal(3) * p.std_gyro_misalign
        self.mis_a = rng.standard_normal(3) * p.std_acc_misalign
        self.c_g = rng.standard_normal(3) * p.std_Domg_gyro_const
        self.c_a = rng.standard_normal(3) * p.std_Df_acc_const
        self.R_SB_g = misalignment_R_SB(self.mis_g)
        self.R_SB_a = misalignment_R_SB(self.mis_a)
        self._streams = None
        self._skipper = _Skipper(_copy_rng(rng), self.M)
        self.done = 0
        self._tv_prev = None
        self._x_g = None
        self._x_a = None

    def _markov(self, tv, std, T, normals, x_prev):
        from navlab.core.stochastic import markov_coefficients
        ones = np.ones((len(tv), 1))
        if x_prev is None:
            return markov_series(tv, ones * std, ones * T, normals)
        dt = np.diff(tv, prepend=self._tv_prev)[:, None] * np.ones((1, 3))
        a, drive = markov_coefficients(ones * std, ones * T, dt)
        out = np.empty((len(tv), 3))
        _markov_continue(np.ascontiguousarray(np.broadcast_to(a, out.shape), dtype=float),
                         np.ascontiguousarray(np.broadcast_to(drive, out.shape), dtype=float),
                         np.ascontiguousarray(x_prev), normals, out)
        return out

    def piece(self, tv, delta_theta, delta_v) -> IMUPiece:
        """The next m samples: times ``tv`` (m,) [s] and true increments (m, 3) [rad, m/s]."""
        m = len(tv)
        if self.done + m > self.M:
            raise ValueError(f"IMUStream: {self.done + m} samples asked of a run of {self.M}")
        p = self.p
        if self._streams is None:
            self._streams = self._skipper.result()
        nb_g, nb_a, nw_g, nw_a = (g.standard_normal((m, 3)) for g in self._streams)
        if m == 0:
            z = np.zeros((0, 3))
            return IMUPiece(z, z, z, z, z, z)
        b_g = self._markov(tv, p.std_Domg_gyro_bias, p.T_Domg_gyro_bias, nb_g, self._x_g)
        b_a = self._markov(tv, p.std_Df_acc_bias, p.T_Df_acc_bias, nb_a, self._x_a)
        sq = np.sqrt(self.h)
        w_g = nw_g * (p.pd_mn_gyro * sq)
        w_a = nw_a * (p.pd_mn_acc * sq)
        h = self.h
        dth_m = scale_and_misalign(delta_theta, self.sf_g, self.R_SB_g) + (b_g + self.c_g) * h + w_g
        dv_m = scale_and_misalign(delta_v, self.sf_a, self.R_SB_a) + (b_a + self.c_a) * h + w_a
        self.done += m
        self._tv_prev = float(tv[-1])
        self._x_g, self._x_a = b_g[-1].copy(), b_a[-1].copy()
        return IMUPiece(dth_m, dv_m, b_g, b_a, w_g, w_a)


@dataclass
class AidingErrors:
    """True errors of one aiding sensor (K measurements, n axes, the sensor's units).

    bias (K, n) Markov bias; const (n,) random constant; white (K, n) white noise; sf (n,) scale
    factor and misalign (3,) rotation vector [rad] (DVL only, else None); extra: further true
    values a sensor's simulation keeps for the sim store, ``{name: (array, unit)}`` (LBL: the
    transponder, true range and wild-point flag of each range).
    """

    bias: np.ndarray
    const: np.ndarray
    white: np.ndarray
    sf: np.ndarray | None = None
    misalign: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    @property
    def total_additive(self) -> np.ndarray:
        """bias + const + white, (K, n)."""
        return self.bias + self.const + self.white


def simulate_aiding_errors(tv, quality: ErrorModel, std_const, rng: np.random.Generator, *,
                           std_sf=None, std_misalign=None, known_sf=None,
                           known_misalign=None) -> AidingErrors:
    """Draw the errors of one aiding sensor at its measurement times ``tv`` (K,).

    Draw order: [sf (n), misalign (3) when given], const (n), Markov normals (K, n), white
    normals (K, n).  Units follow ``quality`` (module docstring for the models).  ``known_sf``
    and ``known_misalign`` (when nonzero) are added to the drawn sf and misalignment (a fixed
    truth, e.g. to test a calibration).
    """
    K, n = quality.std_w.shape
    sf = None if std_sf is None else rng.standard_normal(n) * np.asarray(std_sf, float)
    mis = None if std_misalign is None else rng.standard_normal(3) * np.asarray(std_misalign, float)
    if sf is not None and known_sf is not None and np.any(np.asarray(known_sf) != 0.0):
        sf = sf + np.asarray(known_sf, float)
    if mis is not None and known_misalign is not None and np.any(np.asarray(known_misalign) != 0.0):
        mis = mis + np.asarray(known_misalign, float)
    const = rng.standard_normal(n) * np.broadcast_to(np.asarray(std_const, float), (n,))
    nb = rng.standard_normal((K, n))
    nw = rng.standard_normal((K, n))
    bias = markov_series(tv, quality.std_bias, quality.T, nb)
    return AidingErrors(bias=bias, const=const, white=nw * quality.std_w, sf=sf, misalign=mis)


@dataclass
class BlockTruth:
    """The simulated truth of a state block of its own (e.g. the ocean current), on its own
    axes: ``tv`` (K,) [s], ``values`` (K, n) the total (Markov part + random constant) and
    ``const`` (n,) the random constant, in the block's SI unit."""

    tv: np.ndarray
    values: np.ndarray
    const: np.ndarray

    def at(self, t) -> np.ndarray:
        """The values (len(t), n) linearly interpolated at the times ``t`` [s] (the end values
        outside the time span)."""
        t = np.asarray(t, dtype=float)
        return np.column_stack([np.interp(t, self.tv, self.values[:, j])
                                for j in range(self.values.shape[1])])


def block_generator(seed: int, group: str) -> np.random.Generator:
    """The generator of the state block ``group``'s simulated truth: a child of
    ``SeedSequence(seed)`` keyed by the block's name (two entries, so it is none of the
    sensors' children of :func:`navlab.simulator.run.sensor_generators`): registering a sensor
    or a block changes no other stream."""
    import zlib
    key = (0xB10C, zlib.crc32(group.encode()))
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=key))


def simulate_block(block, cfg, t0: float, t_end: float, rng: np.random.Generator) -> BlockTruth:
    """Draw the truth of ``block`` (:class:`navlab.sensors.base.StateBlock`) from its own
    simulator keys in ``cfg`` (:meth:`~navlab.sensors.base.StateBlock.sim_model`: Markov std and
    T, random constant std per component, SI) every ``cfg.<sim_h_key>`` seconds from ``t0`` to
    ``t_end`` [s].  Draw order: the constant (n), then the Markov normals (K, n)."""
    std, T, std_c = block.sim_model(cfg)
    h = float(getattr(cfg, block.sim_h_key)) if block.sim_h_key else float(t_end - t0)
    K = int(np.floor((t_end - t0) / h + 1e-9)) + 1
    tv = t0 + h * np.arange(K, dtype=float)
    n = block.dim
    const = rng.standard_normal(n) * std_c
    normals = rng.standard_normal((K, n))
    ones = np.ones((K, 1))
    x = markov_series(tv, ones * std, ones * np.where(np.isfinite(T) & (T > 0), T, np.inf),
                      normals)
    return BlockTruth(tv=tv, values=x + const, const=const)
