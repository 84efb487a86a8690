"""Coarse alignment in the inertial frame: roll, pitch and heading on a swaying or static base.

Averaging body-frame rates and forces (:mod:`navlab.estimator.gyrocompass`) is right only when the
body does not rotate: the sway of a moored vessel or a parked car with its engine running puts
its own rotation into both means (a real record: 7.3 deg off, 131 claimed sigma).  Here the
gyros instead track the body attitude relative to the body frame **frozen in inertial space** at
t0 (B0), and the specific force is integrated in that frame (the velocity loci of Silson 2011;
the inertial-frame / indirect coarse alignment of Gu, El-Sheimy, Hassan and Syed, PLANS 2008;
Titterton & Weston 2004 ch. 10; Groves 2013 sec. 5.6):

    R_B0B(t_k) = R_B0B(t_k-1) exp([dtheta_k]x)          exact rotation-vector composition
    V_B0(t)    = sum R_B0B(t_k-1) (dv_k + dtheta_k x dv_k / 2)     (first-order rotation term)

For a vehicle held at a known position the same integral in the local north-east-down frame
frozen at t0 (N0) is known analytically: the plumb-line gravity ``g_N = [0, 0, g(lat, z)]``
turns with the Earth, ``R_N0N(s) = exp(s [omg_IE_N]x)``, ``omg_IE_N = Omega [cos lat, 0,
-sin lat]``, so

    V_N0(t) = -A(t) g_N,  A(t) = t I + (1 - cos Omega t) / Omega K + (t - sin(Omega t) / Omega) K^2

with ``K = [omg_IE_N / Omega]x``.  The attitude between the frozen frames, ``R_N0B0`` (= R_NB at
t0, **the attitude navlab-init reports at t0**, the start of the interval), is found from the
vector pairs at M epochs: Wahba's problem solved by SVD (scipy ``Rotation.align_vectors``; the
many-vector form of Wu, Wu, Hu and Hu 2011, "Optimization-based alignment for inertial navigation
systems"), then refined by generalised least squares with a velocity offset ``c`` (the vehicle's
velocity at t0 relative to the Earth: heave, sway) as a nuisance parameter:

    R_hat V_B0(t_k) - V_N0(t_k) = [V_N0(t_k)]x eps + c + e_k,    R_N0B0 = exp([eps]x) R_hat.

The **velocity** formulation is chosen over the specific force (whose sway accelerations are
g sin(5 deg) = 0.9 m/s^2) because the disturbance becomes the vehicle's bounded velocity about
its mean, which the fit against the smooth ``t``, ``t^2`` growth of the gravity and Earth-rate
terms averages out (Silson 2011).

**Error covariance of e_k** (3M x 3M), what the claimed std is made of:

* sensor part, from estimator.ini's models (white noise and first-order Markov bias, as
  :func:`navlab.estimator.gyrocompass.expected_yaw_std`): a gyro error ``dtheta(s)`` (in N0)
  gives ``dV(t) = g [d]x int_0^t dtheta``; white noise ``pd^2 (t_i^2 t_j / 2 - t_i^3 / 6)``
  (t_i <= t_j), a bias (std s, time constant Tc) ``s^2 int int (t_i - u)(t_j - w)
  exp(-|u - w| / Tc)`` (``s^2 t_i^2 t_j^2 / 4`` for a random constant); an accelerometer error
  gives ``pd^2 min(t_i, t_j)`` and ``s^2 int int exp(-|u - w| / Tc)`` (``s^2 t_i t_j``);
* residual-motion part, estimated from the data: the residuals of a first (ordinary) fit, per
  N0 axis, give a stationary autocovariance (Parzen lag window over M/2 epochs: a kernel HAC
  estimate) that is added.

The covariance of the estimate is ``(J^T S^-1 J)^-1``; its heading, roll and pitch stds follow
through the Jacobian of the zyx angles.  The alignment refuses (``accepted = False``) when the
gyros cannot see the Earth rate (:func:`~navlab.estimator.gyrocompass.expected_yaw_std` above
the limit), when the interval is too short, when the vehicle turns (net rotation beyond
:data:`MAX_ROTATION_DEG`) or moves (residual velocity beyond :data:`MAX_SPEED` or displacement
beyond :data:`MAX_DISPLACEMENT`: not a moored or parked vehicle), and when the heading std
exceeds the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve
from scipy.spatial.transform import Rotation

from navlab.core.earth import OMEGA_IE
from navlab.core.kernels import (cross3, jit, mat3copy, mat3mul, matvec3, normal_gravity_jit,
                                 orthonormalize_jit, rotvec2R_jit)
from navlab.core.rotation import R2zyx, rotvec2R, skew
from navlab.estimator import gyrocompass as GC
from navlab.estimator.gyrocompass import ImuErrorModel

__all__ = ["ImuErrorModel", "FitResult", "frozen_frame_integrals", "earth_frame_velocity",
           "sensor_covariance", "fit_attitude", "inertial_align", "hausman_choice",
           "MAX_ROTATION_DEG", "MAX_SPEED", "MAX_DISPLACEMENT", "MAX_AIDED_SPEED", "MIN_ALIGN_S",
           "ALIGN_WINDOW_S", "N_EPOCHS", "METHOD"]

METHOD = "inertial-frame coarse alignment (velocity loci)"
N_EPOCHS = 150              # epochs of the vector fit (at most; fewer samples: fewer epochs)
ALIGN_WINDOW_S = 600.0      # s: default longest swaying interval (navlab-init)
MIN_ALIGN_S = 60.0          # s: shortest swaying interval (a static one: gyrocompass.MIN_STATIC_S)
MAX_ROTATION_DEG = 30.0     # deg: net rotation from t0 a moored / parked vehicle stays within
MAX_SPEED = 2.0             # m/s: residual velocity a moored / parked vehicle stays within
MAX_DISPLACEMENT = 20.0     # m: displacement (integral of the residual velocity) limit
MAX_AIDED_SPEED = 1.0       # m/s: navlab-init aligns on no vehicle faster at t (DVL, GNSS)
FLOOR_V = 1e-5              # m/s: white floor added to the error covariance (regularisation)
MOTION_LAG_FRACTION = 0.5  # HAC lag window: M / 2 epochs
_N_GRID = 600               # quadrature points of the Markov kernels over the interval
_DEG = math.pi / 180.0


@jit
def _integrate(dtheta, dv, k0, ends, R_out, V_out):
    R = np.eye(3)
    Rn = np.empty((3, 3))
    dR = np.empty((3, 3))
    V = np.zeros(3)
    c = np.empty(3)
    w = np.empty(3)
    j = 0
    for k in range(k0, ends[-1]):
        cross3(dtheta[k], dv[k], c)
        for i in range(3):
            c[i] = dv[k, i] + 0.5 * c[i]
        matvec3(R, c, w)
        for i in range(3):
            V[i] += w[i]
        rotvec2R_jit(dtheta[k], dR)
        mat3mul(R, dR, Rn)
        mat3copy(Rn, R)
        if (k - k0) % 64 == 63:
            orthonormalize_jit(R)
        if k + 1 == ends[j]:
            mat3copy(R, R_out[j])
            for i in range(3):
                V_out[j, i] = V[i]
            j += 1
    return j


def frozen_frame_integrals(dtheta, dv, k0: int, ends) -> tuple[np.ndarray, np.ndarray]:
    """(R_B0B (M, 3, 3), V_B0 (M, 3) [m/s]) after the increments ``k0 .. ends[m] - 1``.

    Parameters
    ----------
    dtheta, dv : (N, 3) ndarray
        Gyro [rad] and accelerometer [m/s] increments in B (the D.2 IMU files).
    k0 : int
        First increment (the frozen frame B0 is the body frame at its start).
    ends : (M,) int array_like
        Increasing sample indices (exclusive) of the epochs, ``k0 < ends[0]``.

    Returns
    -------
    R_B0B : (M, 3, 3) ndarray
        Body attitude at each epoch relative to B0 [-] (exact rotation-vector composition).
    V_B0 : (M, 3) ndarray
        Integral of the specific force in B0 [m/s] up to each epoch.
    """
    ends = np.ascontiguousarray(ends, dtype=np.int64)
    R = np.empty((ends.size, 3, 3))
    V = np.empty((ends.size, 3))
    _integrate(np.ascontiguousarray(dtheta, float), np.ascontiguousarray(dv, float), int(k0),
               ends, R, V)
    return R, V


def earth_frame_velocity(tau, lat: float, z: float = 0.0) -> np.ndarray:
    """(M, 3) integral of the specific force [m/s] in N0 (north-east-down at t0, frozen in
    inertial space) of a point held at latitude ``lat`` [rad], depth ``z`` [m], over ``tau``
    (M,) [s] from t0 (module docstring: ``-A(t) g_N``)."""
    tau = np.asarray(tau, float)
    u = np.array([math.cos(lat), 0.0, -math.sin(lat)])
    K = skew(u)
    g_N = np.array([0.0, 0.0, normal_gravity_jit(math.sin(lat) ** 2, z)])
    Om = OMEGA_IE
    a1 = (1.0 - np.cos(Om * tau)) / Om
    a2 = tau - np.sin(Om * tau) / Om
    return -(tau[:, None] * g_N + a1[:, None] * (K @ g_N) + a2[:, None] * (K @ K @ g_N))


def _markov_kernel(tau, Tc: float, T: float, double: bool) -> tuple[np.ndarray, float]:
    """(K (M, M), white equivalent) of a unit-std Markov process integrated with the weight
    ``(t_i - u)_+`` (double) or ``1(u < t_i)`` (single) over [0, t_i].  A process much faster
    than the grid is returned as white noise of intensity ``2 Tc`` instead (O(Tc/T) error)."""
    ti = tau[:, None]
    tj = tau[None, :]
    if not math.isfinite(Tc):
        return ((ti * tj) ** 2 / 4.0 if double else ti * tj), 0.0
    du = T / _N_GRID
    if Tc < 10.0 * du:
        return np.zeros((tau.size, tau.size)), 2.0 * Tc
    u = (np.arange(_N_GRID) + 0.5) * du
    W = np.clip(tau[:, None] - (u[None, :] - 0.5 * du), 0.0, du)    # overlap of cell, [0, t]
    if double:
        W = W * np.clip(tau[:, None] - u[None, :], 0.0, None)
    P = np.exp(-np.abs(u[:, None] - u[None, :]) / Tc)
    return W @ P @ W.T, 0.0


def _white_kernel(tau, double: bool) -> np.ndarray:
    a = np.minimum(tau[:, None], tau[None, :])
    if not double:
        return a
    b = np.maximum(tau[:, None], tau[None, :])
    return a * a * b / 2.0 - a ** 3 / 6.0


def sensor_covariance(model: ImuErrorModel, tau, R_N0B0, g: float) -> dict:
    """{"gyro noise", "gyro bias", "accelerometer": (3M, 3M) covariance} of the errors e_k of
    the vector fit (index ``3 k + axis``, N0 axes, [m^2/s^2]) at the epochs ``tau`` (M,) [s]
    from estimator.ini's models (module docstring); R_N0B0 (3, 3) the attitude at t0, g [m/s^2].
    """
    tau = np.asarray(tau, float)
    T = float(tau[-1])
    D = skew(np.array([0.0, 0.0, 1.0]))
    M = tau.size
    out = {"gyro noise": np.zeros((3 * M, 3 * M)), "gyro bias": np.zeros((3 * M, 3 * M)),
           "accelerometer": np.zeros((3 * M, 3 * M))}
    for a in range(3):
        r = R_N0B0[:, a]
        Cg = g * g * D @ np.outer(r, r) @ D.T
        Ca = np.outer(r, r)
        Kb, white_eq = _markov_kernel(tau, model.gyro_T[a], T, True)
        q = model.gyro_white[a] ** 2
        out["gyro noise"] += np.kron(q * _white_kernel(tau, True), Cg)
        out["gyro bias"] += np.kron(model.gyro_bias[a] ** 2 * (Kb + white_eq * _white_kernel(
            tau, True)), Cg)
        Kb, white_eq = _markov_kernel(tau, model.acc_T[a], T, False)
        out["accelerometer"] += np.kron(model.acc_white[a] ** 2 * _white_kernel(tau, False) +
                                        model.acc_bias[a] ** 2 * (
                                            Kb + white_eq * _white_kernel(tau, False)), Ca)
    return out


def _parzen(x: np.ndarray) -> np.ndarray:
    """Parzen lag window w(|x|), x = lag / L (0 beyond 1): its spectral window is non-negative
    and its sidelobes fall as f^-4 (a sinusoidal sway leaks little to low frequency)."""
    a = np.abs(x)
    return np.where(a <= 0.5, 1 - 6 * a ** 2 + 6 * a ** 3, np.where(a <= 1, 2 * (1 - a) ** 3, 0.0))


def _motion_covariance(resid: np.ndarray) -> np.ndarray:
    """(3M, 3M) stationary covariance per N0 axis from the residuals (M, 3) of a fit: the
    sample autocovariance up to lag M/2 with the Parzen lag window (a kernel HAC estimate,
    Newey and West 1987, Gallant 1987), Toeplitz."""
    M = resid.shape[0]
    L = max(1, int(MOTION_LAG_FRACTION * M))
    lag = np.abs(np.arange(M)[:, None] - np.arange(M)[None, :])
    w = _parzen(lag / (L + 1.0))
    out = np.zeros((3 * M, 3 * M))
    for c in range(3):
        r = resid[:, c] - resid[:, c].mean()
        gam = np.array([r[:M - h] @ r[h:] / M for h in range(M)])
        E = np.zeros((3, 3))
        E[c, c] = 1.0
        out += np.kron(w * gam[lag], E)
    return out


def _detrend(resid: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(M, 3) residuals less their least-squares quadratic in time per axis: the slow part is
    what the sensor errors make (a gyro bias grows as t^2, an accelerometer bias as t), the
    rest is the vehicle's motion."""
    x = tau / tau[-1]
    B = np.column_stack([np.ones_like(x), x, x * x])
    coef, *_ = np.linalg.lstsq(B, resid, rcond=None)
    return resid - B @ coef


def _design(V_N0: np.ndarray) -> np.ndarray:
    M = V_N0.shape[0]
    J = np.zeros((3 * M, 6))
    for k in range(M):
        J[3 * k:3 * k + 3, :3] = skew(V_N0[k])
        J[3 * k:3 * k + 3, 3:] = np.eye(3)
    return J


def _gls(J, z, S):
    """(theta (6,), P (6, 6), G (6, 3M)) of ``z = J theta + e``, Cov(e) = S (None: ordinary)."""
    if S is None:
        theta, *_ = np.linalg.lstsq(J, z, rcond=None)
        return theta, None, None
    cf = cho_factor(S, lower=True)
    SJ = cho_solve(cf, J)
    P = np.linalg.inv(J.T @ SJ)
    G = P @ SJ.T
    return G @ z, P, G


def _angles_jacobian(R: np.ndarray) -> np.ndarray:
    """(3, 3) d(yaw, pitch, roll) / d eps of exp([eps]x) R (central differences)."""
    Jd = np.zeros((3, 3))
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        p = np.array(R2zyx(rotvec2R(e) @ R))
        m = np.array(R2zyx(rotvec2R(-e) @ R))
        d = p - m
        d = (d + math.pi) % (2 * math.pi) - math.pi
        Jd[:, i] = d / (2 * h)
    return Jd


@dataclass
class FitResult:
    """One vector fit: attitude ``R_N0B0``, velocity offset ``c`` (3,) [m/s, N0], covariance P
    (6, 6) of (eps, c), its parts {name: (6, 6)}, residuals (M, 3) [m/s, N0] less their slow
    (quadratic) part: the vehicle's motion about its mean."""
    R_N0B0: np.ndarray
    c: np.ndarray
    P: np.ndarray
    parts: dict
    resid: np.ndarray


def fit_attitude(V_B0, V_N0, tau, model: ImuErrorModel, g: float) -> FitResult:
    """Wahba (SVD) then GLS with the velocity offset (module docstring) of the vector pairs
    V_B0, V_N0 (M, 3) [m/s] at tau (M,) [s] from t0; model: the IMU error model; g [m/s^2]."""
    rot, _ = Rotation.align_vectors(V_N0, V_B0)
    R = rot.as_matrix()
    J = _design(V_N0)
    M = tau.size
    floor = FLOOR_V ** 2 * np.eye(3 * M)
    S = S_parts = None
    c = np.zeros(3)
    for it in range(5):
        z = ((R @ V_B0.T).T - V_N0).reshape(-1)
        theta, P, G = _gls(J, z, S)
        if it == 2:
            resid = _detrend((z - J @ theta).reshape(M, 3), tau)
            S_parts = sensor_covariance(model, tau, R, g)
            S_parts["residual motion"] = _motion_covariance(resid)
            S = sum(S_parts.values()) + floor
        R = rotvec2R(theta[:3]) @ R
        c = theta[3:]
    resid = _detrend((z - J @ theta).reshape(M, 3), tau)
    parts = {k: G @ v @ G.T for k, v in S_parts.items()}
    return FitResult(R, c, P, parts, resid)


def _epochs(tv: np.ndarray, t0: float, t1: float) -> tuple[int, np.ndarray, np.ndarray, float]:
    """(k0, ends (M,), tau (M,) [s], t_start [s]) of the samples in (t0, t1]."""
    idx = np.flatnonzero((tv > t0) & (tv <= t1))
    if idx.size < 2:
        return 0, np.zeros(0, np.int64), np.zeros(0), t0
    k0, n = int(idx[0]), int(idx.size)
    step = tv[k0] - tv[k0 - 1] if k0 > 0 else tv[k0 + 1] - tv[k0]
    t_start = float(tv[k0] - step)
    M = min(N_EPOCHS, n)
    ends = np.unique(k0 + np.round(np.linspace(0, n, M + 1)[1:]).astype(np.int64))
    return k0, ends, tv[ends - 1] - t_start, t_start


def _motion_violation(R_B0B, resid, tau) -> tuple[int, str]:
    """(first epoch index beyond the moored / parked limits or -1, what)."""
    ang = np.degrees(np.arccos(np.clip((np.trace(R_B0B, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    speed = np.linalg.norm(resid, axis=1) if resid is not None else np.zeros(tau.size)
    disp = np.zeros(tau.size)
    if resid is not None:
        dtau = np.diff(tau, prepend=0.0)
        p = np.cumsum(0.5 * (resid + np.vstack([resid[:1], resid[:-1]])) * dtau[:, None], axis=0)
        disp = np.linalg.norm(p - p[0], axis=1)
    for arr, lim, what in ((ang, MAX_ROTATION_DEG, "net rotation {:.3g} deg > {:g} deg"),
                           (speed, MAX_SPEED, "residual velocity {:.3g} m/s > {:g} m/s"),
                           (disp, MAX_DISPLACEMENT, "displacement {:.3g} m > {:g} m")):
        bad = np.flatnonzero(arr > lim)
        if bad.size:
            return int(bad[0]), what.format(arr[bad[0]], lim)
    return -1, ""


def inertial_align(cfg, tv, dtheta, dv, t0: float, t1: float, lat: float, source: str = "",
                   z: float = 0.0, max_std_deg: float = GC.MAX_STD_DEG,
                   min_s: float = MIN_ALIGN_S) -> GC.GyrocompassResult:
    """Roll, pitch and heading at t0 by the inertial-frame coarse alignment (module docstring).

    Parameters
    ----------
    cfg : EstimatorConfig or ImuErrorModel
        The IMU's white-noise and bias models (the sensor part of the claimed std).
    tv : (N,) array_like
        IMU time vector [s].
    dtheta, dv : (N, 3) array_like
        Gyro [rad] and accelerometer [m/s] increments in B (Earth rate included).
    t0, t1 : float
        Interval [s]; cut earlier where the vehicle turns or moves beyond the limits.
    lat : float
        Latitude [rad] of the (held) position.
    source : str
        Where the interval came from (for the output lines).
    z : float
        Depth [m] (gravity).
    max_std_deg : float
        No heading when its std is larger [deg].
    min_s : float
        Shortest usable interval [s].

    Returns
    -------
    GyrocompassResult
        ``method`` :data:`METHOD`; yaw, roll, pitch [rad] of R_NB at t0; std [rad] of the
        heading (sensor parts and ``residual motion``); ``notes`` the fit's figures;
        ``reason`` when refused for motion or length.
    """
    tv = np.asarray(tv, float)
    model = GC.ImuErrorModel.from_config(cfg)
    max_std = max_std_deg * _DEG
    g = normal_gravity_jit(math.sin(lat) ** 2, z)
    res = GC.GyrocompassResult(t0, t1, source, 0.0, math.inf, 0.0, 0.0, lat, False, max_std,
                               method=METHOD)
    res.formula = ("sqrt(sensor^2 + residual motion^2) through the vector fit, the sensor part "
                   "from estimator.ini's gyro/accelerometer noise and bias models, the motion "
                   "part from the residual velocity of the interval")
    grade, grade_parts = GC.expected_yaw_std(model, lat, max(t1 - t0, min_s), 0.0, z)
    if grade > max_std:                      # MEMS: no interval length gives a heading
        res.std, res.parts = grade, grade_parts
        res.formula = ("the gyro and accelerometer errors alone (estimator.ini's models, over "
                       "the interval or the shortest usable one)")
        return res
    fit = cut = None
    for _ in range(4):                       # bounded: each round cuts the interval
        k0, ends, tau, t_start = _epochs(tv, t0, t1)
        if tau.size < 10 or tau[-1] < min_s:
            res.t1 = t1
            res.reason = (f"the interval is too short ({max(t1 - t0, 0.0):.4g} s < {min_s:g} s"
                          + (f"; cut where the {cut}" if cut else "") + ")")
            return res
        R_B0B, V_B0 = frozen_frame_integrals(dtheta, dv, k0, ends)
        V_N0 = earth_frame_velocity(tau, lat, z)
        k, what = _motion_violation(R_B0B, None, tau)
        if k < 0:
            fit = fit_attitude(V_B0, V_N0, tau, model, g)
            k, what = _motion_violation(R_B0B, fit.resid, tau)
        if k < 0:
            break
        cut = f"{what} at t = {t_start + tau[k]:.6g} s"
        t1 = t_start + (tau[k - 1] if k > 0 else 0.0)
        fit = None
    if fit is None:
        res.reason = f"the vehicle turns or moves ({cut}): not a moored or parked vehicle"
        return res
    _fill(res, fit, float(t_start + tau[-1]), model, z, cut)
    return res


def _fill(res: GC.GyrocompassResult, fit: FitResult, t1: float, model, z: float,
          cut) -> None:
    """The result of an accepted fit over [res.t0, t1]: angles, stds, parts, notes, verdict."""
    res.t1 = t1
    yaw, pitch, roll = (float(a) for a in R2zyx(fit.R_N0B0))
    Jd = _angles_jacobian(fit.R_N0B0)
    Pa = Jd @ fit.P[:3, :3] @ Jd.T
    res.yaw, res.pitch, res.roll = yaw, pitch, roll
    res.std = math.sqrt(Pa[0, 0])
    res.pitch_std, res.roll_std = math.sqrt(Pa[1, 1]), math.sqrt(Pa[2, 2])
    res.parts = {k: math.sqrt(max((Jd @ v[:3, :3] @ Jd.T)[0, 0], 0.0))
                 for k, v in fit.parts.items()}
    grade, _ = GC.expected_yaw_std(model, res.lat, t1 - res.t0, yaw, z)
    rms = math.sqrt(float(np.mean(np.sum(fit.resid ** 2, axis=1))))
    res.notes = [f"{METHOD}: Wahba (SVD) then GLS over {fit.resid.shape[0]} epochs in the "
                 f"frames frozen at t0; roll {math.degrees(roll):.4f} deg, pitch "
                 f"{math.degrees(pitch):.4f} deg (std {math.degrees(res.roll_std):.2g}, "
                 f"{math.degrees(res.pitch_std):.2g} deg) at t0; residual velocity rms "
                 f"{rms:.3g} m/s, offset {np.linalg.norm(fit.c):.3g} m/s"
                 + (f"; interval cut where the {cut}" if cut else "")]
    res.accepted = grade <= res.max_std and res.std <= res.max_std
    if grade > res.max_std:
        res.std = max(res.std, grade)


def hausman_choice(body: GC.GyrocompassResult, inertial: GC.GyrocompassResult,
                   k: float = 2.0) -> tuple[GC.GyrocompassResult, str]:
    """(the result to use, why) on an interval detected as static.

    The body-frame average is the efficient heading when the body does not rotate relative to
    the Earth, the inertial-frame alignment is right also when it sways.  Under "static" the
    difference of an efficient and a consistent estimator has the variance ``std_i^2 - std_b^2``
    (Hausman 1978, the specification test): the body-frame heading is kept when both are
    accepted over the same interval and differ by less than ``k`` times that std; otherwise
    the inertial-frame one (the body was not static enough for averaging).  k = 2: at rest the
    body-frame heading is kept for 95 % of the records (the inertial-frame one, used for the
    rest, is only ~7 % less precise there), a disturbance that biases the average (sway,
    aliased engine vibration) is caught from 2 stds of the difference.
    """
    if not inertial.accepted:
        return inertial, "inertial-frame alignment refused"
    d = math.remainder(body.yaw - inertial.yaw, 2 * math.pi)
    var = inertial.std ** 2 - body.std ** 2
    if not body.accepted or inertial.t1 < body.t1 - 1e-9 or var <= 0.0:
        return inertial, "the inertial-frame alignment is used"
    z = abs(d) / math.sqrt(var)
    why = (f"body-frame minus inertial-frame heading {math.degrees(d):.3g} deg = {z:.3g} x its "
           f"std {math.degrees(math.sqrt(var)):.3g} deg (Hausman test, limit {k:g})")
    if z < k:
        return body, why + ": static confirmed, the body-frame average (more precise) is used"
    return inertial, why + ": the body sways, the inertial-frame alignment is used"
