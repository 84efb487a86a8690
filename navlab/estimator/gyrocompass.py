"""Gyrocompassing: the heading of a vehicle at rest from the Earth rate (used by navlab-init).

At rest the gyros measure only the Earth rate, ``omg_IB_B = R_BN omg_IE_N`` with
``omg_IE_N = Omega [cos(lat), 0, -sin(lat)]`` (north-east-down), and the accelerometers only
``f_B = -R_BN g_N``.  Over a static interval [t0, t1] of the IMU increments (D.2 files):

1. **levelling**: mean specific force ``f = sum(dv) / T`` -> ``roll = atan2(-f_y, -f_z)``,
   ``pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))`` (as navlab-init's levelling);
2. **heading**: mean rate ``w = sum(dtheta) / T`` rotated into the levelled frame H (B turned
   back by roll and pitch, ``R_HB = zyx2R(0, pitch, roll)``): ``w_H = Rz(yaw)^T omg_IE_N =
   Omega [cos(lat) cos(yaw), -cos(lat) sin(yaw), -sin(lat)]``, so
   ``yaw = atan2(-w_H,y, w_H,x)``.

**Expected accuracy** (first order, derived here as in Titterton & Weston, *Strapdown Inertial
Navigation Technology*, 2nd ed. 2004, ch. 10, alignment on a stationary platform, and Groves,
*Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems*, 2nd ed. 2013,
sec. 5.6, attitude initialization; tests/test_gyrocompass.py checks it by Monte Carlo with the
simulator): an error ``d_w_E`` of the
east component of the mean rate turns the horizontal Earth rate by ``d_w_E / (Omega cos(lat))``,
and a levelling error about north, ``d_f_E / g`` from an east accelerometer error, puts
``Omega sin(lat)`` of the vertical Earth rate into east, so

    std_yaw^2 = sigma_w_E^2 / (Omega cos(lat))^2 + (sigma_f_E tan(lat) / g)^2

with the errors of the **means over the averaging time T** from estimator.ini's models (the
Kalman filter's, guide 3.6), per body axis ``a`` and projected on east with the yaw found
(``e = [sin(yaw), cos(yaw)]`` in H for x, y):

* white noise: ``pd_mn_gyro_a^2 / T`` (``pd_mn_acc_a^2 / T``);
* first-order Markov bias (std ``s``, time constant ``Tc``; inf: random constant): the variance
  of its mean over T is ``s^2 f(T / Tc)``, ``f(x) = 2 (x - 1 + exp(-x)) / x^2`` (-> 1 for
  ``Tc >> T``: a bias the interval cannot average out).

Gyrocompassing is refused (``accepted = False``, no heading) when ``std_yaw`` exceeds
``max_std_deg`` (default :data:`MAX_STD_DEG`): a MEMS gyro's bias (hundreds of deg/h) is many times
the horizontal Earth rate (15 deg/h cos(lat)).  The increments must hold the Earth rate: preproc's
``IMU_gyro_bias_from_static = 1`` removes the static mean and with it the heading information.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from navlab.core.earth import OMEGA_IE
from navlab.core.kernels import normal_gravity_jit
from navlab.core.rotation import zyx2R
from navlab.sensors import registry

__all__ = ["GyrocompassResult", "ImuErrorModel", "BODY_METHOD", "MAX_STD_DEG",
           "markov_mean_factor", "expected_yaw_std",
           "static_interval", "gyrocompass"]

MAX_STD_DEG = 10.0         # deg: no gyrocompass heading when its expected std is larger
MIN_STATIC_S = 5.0         # s: shortest averaging interval
BLOCK_S = 1.0              # s: block length of the static-start detection
STILL_F = 0.05             # m/s^2: block mean force within this of the first block's
STILL_W = 0.01             # rad/s: block mean rate within this of the first block's
_DEG = math.pi / 180.0


BODY_METHOD = "gyrocompass (body-frame averaging)"


@dataclass(frozen=True)
class ImuErrorModel:
    """IMU error model (SI, per body axis, (3,) arrays): white noise ``gyro_white`` [rad/sqrt(s)],
    ``acc_white`` [m/s^1.5]; first-order Markov bias std ``gyro_bias`` [rad/s], ``acc_bias``
    [m/s^2] with time constants ``gyro_T``, ``acc_T`` [s] (inf: random constant)."""
    gyro_white: np.ndarray
    gyro_bias: np.ndarray
    gyro_T: np.ndarray
    acc_white: np.ndarray
    acc_bias: np.ndarray
    acc_T: np.ndarray

    @classmethod
    def from_config(cls, cfg) -> "ImuErrorModel":
        """The model of estimator.ini ``cfg`` (EstimatorConfig): the IMU's bias blocks."""
        if isinstance(cfg, cls):
            return cfg
        imu = registry.imu()
        out = []
        for bias in (imu.gyro, imu.acc):
            out.append(np.array([float(getattr(cfg, k)) for k in bias.white_keys]))
            out.extend(bias.std_T(cfg))
        return cls(*out)


@dataclass
class GyrocompassResult:
    """Heading over [t0, t1] [s] (``source``: where the interval came from), at t0.

    yaw [rad] relative to north (the value also when refused), std [rad] expected, roll, pitch
    [rad] (levelling), lat [rad] used, accepted (std <= max_std and no other refusal), max_std
    [rad], parts {name: std [rad]} of the contributions (gyro noise, gyro bias, accelerometer;
    residual motion for the inertial-frame method), method (its name in the output lines),
    formula (how std was found), notes (extra output lines), reason (why refused, when not
    the std), roll_std, pitch_std [rad] (inertial-frame method; nan: not estimated)."""
    t0: float
    t1: float
    source: str
    yaw: float
    std: float
    roll: float
    pitch: float
    lat: float
    accepted: bool
    max_std: float
    parts: dict = field(default_factory=dict)
    method: str = BODY_METHOD
    formula: str = ("sqrt(sigma_w_E^2 / (omega_ie cos lat)^2 + (sigma_f_E tan lat / g)^2) from "
                    "estimator.ini's gyro/accelerometer noise and bias models over T "
                    "(Titterton & Weston 2004 ch. 10)")
    notes: list = field(default_factory=list)
    reason: str = ""
    roll_std: float = math.nan
    pitch_std: float = math.nan

    def lines(self) -> list[str]:
        """Comment lines for navlab-init's output (method, formula, figures, verdict)."""
        T = self.t1 - self.t0
        parts = ", ".join(f"{k} {v / _DEG:.3g} deg" for k, v in self.parts.items())
        std = ("not estimated" if not math.isfinite(self.std) else
               f"{self.std / _DEG:.3g} deg" if self.std < math.pi else
               f"beyond 180 deg (first order {self.std / _DEG:.3g} deg: the gyro errors exceed "
               f"the horizontal Earth rate, {OMEGA_IE * math.cos(self.lat) / _DEG * 3600:.3g} "
               "deg/h here)")
        head = (f"{self.method} over {self.t0:.6g}..{self.t1:.6g} s ({T:.4g} s, {self.source}) "
                f"at latitude {math.degrees(self.lat):.4g} deg: expected heading std "
                f"{std} = {self.formula}; parts: {parts}")
        out = [head] + list(self.notes)
        if self.accepted:
            return out + [f"{self.method}: heading {math.degrees(self.yaw):.4f} deg at "
                          f"t = {self.t0:.6g} s; put cov_matrix.ini std_e_LB_L_z_deg >= "
                          f"{self.std / _DEG:.3g}"]
        if self.reason:
            return out + [f"{self.method} refused: {self.reason}; no heading from the IMU; use "
                          "the GNSS course (navlab-preproc's data/initial_yaw.txt) or a compass"]
        return out + [f"the gyros are NOT good enough for gyrocompassing (expected heading std "
                      f"{min(self.std / _DEG, 180.0):.3g} deg > {self.max_std / _DEG:g} deg): "
                      "no gyrocompass heading; use the GNSS course (navlab-preproc's "
                      "data/initial_yaw.txt) or a compass"]


def markov_mean_factor(T: float, Tc: float) -> float:
    """Var(mean over T) / std^2 of a stationary first-order Markov process with time constant
    Tc [s] (inf: random constant): ``2 (x - 1 + exp(-x)) / x^2``, x = T / Tc."""
    if not math.isfinite(Tc):
        return 1.0
    x = T / Tc
    if x < 1e-4:
        return 1.0 - x / 3.0
    return 2.0 * (x - 1.0 + math.exp(-x)) / (x * x)


def _mean_error_var(white, std, Tc, T: float) -> np.ndarray:
    """(3,) variance of the error of a mean over T [s] per body axis: white noise intensity
    ``white`` (3,) + Markov bias of std ``std`` (3,) and time constant ``Tc`` (3,) [s]."""
    return np.asarray(white) ** 2 / T + np.asarray(std) ** 2 * np.array(
        [markov_mean_factor(T, t) for t in Tc])


def expected_yaw_std(cfg, lat: float, T: float, yaw: float,
                     z: float = 0.0) -> tuple[float, dict]:
    """(std [rad], parts {name: std [rad]}) of the gyrocompass heading over T [s] at latitude
    ``lat`` [rad] for heading ``yaw`` [rad] (module docstring; cfg: EstimatorConfig or
    :class:`ImuErrorModel`)."""
    m = ImuErrorModel.from_config(cfg)
    e2 = np.array([math.sin(yaw) ** 2, math.cos(yaw) ** 2])
    w_h = OMEGA_IE * math.cos(lat)
    g = normal_gravity_jit(math.sin(lat) ** 2, z)
    pd_g = np.asarray(m.gyro_white)[:2] ** 2 / T
    var_g = _mean_error_var(m.gyro_white, m.gyro_bias, m.gyro_T, T)[:2]
    var_a = _mean_error_var(m.acc_white, m.acc_bias, m.acc_T, T)[:2]
    parts = {"gyro noise": math.sqrt(float(e2 @ pd_g)) / w_h,
             "gyro bias": math.sqrt(max(float(e2 @ (var_g - pd_g)), 0.0)) / w_h,
             "accelerometer": math.sqrt(float(e2 @ var_a)) * abs(math.tan(lat)) / g}
    return math.sqrt(sum(v * v for v in parts.values())), parts


def _means(tv, dtheta, dv, t0, t1):
    sel = (tv > t0) & (tv <= t1)
    dt = np.diff(tv, prepend=2 * tv[0] - tv[1])[sel]
    T = float(dt.sum())
    return np.asarray(dtheta)[sel].sum(axis=0) / T, np.asarray(dv)[sel].sum(axis=0) / T, T


def static_interval(tv, dtheta, dv, t: float, zupt=None) -> tuple[float, float, str] | None:
    """(t0, t1, source) of the static interval to average from t [s]: the ZUPT interval (M, 2)
    holding t (or starting within one second after it), else the static start detected from the
    IMU (1-s block means of force and rate within :data:`STILL_F` / :data:`STILL_W` of the first
    block's).  None when shorter than :data:`MIN_STATIC_S`."""
    tv = np.asarray(tv, float)
    if zupt is not None:
        for a, b in np.asarray(zupt, float).reshape(-1, 2):
            if a - 1.0 <= t < b:
                a = max(a, t)
                return (a, b, "ZUPT_intervals.txt") if b - a >= MIN_STATIC_S else None
    dt = np.diff(tv, prepend=2 * tv[0] - tv[1])
    blocks = np.floor((tv - t) / BLOCK_S).astype(np.int64)
    ok = (tv > t) & (blocks >= 0)
    if not ok.any():
        return None
    b = blocks[ok]
    n = int(b.max()) + 1
    T = np.bincount(b, weights=dt[ok], minlength=n)
    full = T > 0.5 * BLOCK_S
    w = np.column_stack([np.bincount(b, weights=np.asarray(dtheta)[ok, j], minlength=n)
                         for j in range(3)])
    f = np.column_stack([np.bincount(b, weights=np.asarray(dv)[ok, j], minlength=n)
                         for j in range(3)])
    with np.errstate(invalid="ignore", divide="ignore"):
        w, f = w / T[:, None], f / T[:, None]
    still = full & (np.abs(f - f[0]).max(axis=1) < STILL_F) & (np.abs(w - w[0]).max(axis=1)
                                                               < STILL_W)
    moving = np.flatnonzero(~still)
    k_end = int(moving[0]) if moving.size else n
    t1 = min(t + k_end * BLOCK_S, float(tv[-1]))
    return (t, t1, "static start detected from the IMU") if t1 - t >= MIN_STATIC_S else None


def gyrocompass(cfg, tv, dtheta, dv, t0: float, t1: float, lat: float, source: str = "",
                z: float = 0.0, max_std_deg: float = MAX_STD_DEG) -> GyrocompassResult:
    """Gyrocompass by body-frame averaging over [t0, t1] [s] (right only when the body does not
    rotate: :mod:`navlab.estimator.coarse_align` for a swaying base).

    Parameters
    ----------
    cfg : EstimatorConfig or ImuErrorModel
        Noise and bias models for the expected std.
    tv : (N,) array_like
        IMU time vector [s].
    dtheta, dv : (N, 3) array_like
        Gyro [rad] and accelerometer [m/s] increments in B.
    t0, t1 : float
        Averaging interval [s].
    lat : float
        Latitude [rad].
    source : str
        Where the interval came from (for the output lines).
    z : float
        Depth [m] (gravity).
    max_std_deg : float
        Refused above this expected heading std [deg].

    Returns
    -------
    GyrocompassResult
    """
    w, f, T = _means(np.asarray(tv, float), dtheta, dv, t0, t1)
    roll = math.atan2(-f[1], -f[2])
    pitch = math.atan2(f[0], math.hypot(f[1], f[2]))
    w_H = np.asarray(zyx2R(0.0, pitch, roll)) @ w
    yaw = math.atan2(-w_H[1], w_H[0])
    std, parts = expected_yaw_std(cfg, lat, T, yaw, z)
    max_std = max_std_deg * _DEG
    return GyrocompassResult(t0, t1, source, yaw, std, roll, pitch, lat, std <= max_std,
                             max_std, parts)
