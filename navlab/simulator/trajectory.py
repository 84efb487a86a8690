"""Trajectory simulator (guide 2.2, 4.1.3): the true motion and the true (error-free) IMU output.

The trajectory is driven by the user's ``Trajrate`` (guide 4.1.3): for every simulator step
``[t_k, t_k + h]`` it gives the interval averages ``omg_LB_B_a`` (angular velocity of B relative to
L, in B, rad/s) and ``v_EB_B_d_a`` (time derivative of ``v_EB_B``, m/s^2).  Inside a step both are
held constant, which defines the motion exactly:

* ``R_LB(t) = R_LB(t_k) exp([omg_LB_B_a (t - t_k)]x)``  (exact, Rodrigues),
* ``v_EB_B(t) = v_EB_B(t_k) + v_EB_B_d_a (t - t_k)``      (exact),
* ``dR_EL/dt = R_EL [omg_EL_L]x`` and ``dz/dt = v_EB_L_z`` with ``v_EB_L = R_LB v_EB_B`` and the
  wander-azimuth transport rate ``omg_EL_L(R_EL, v_EB_L, z)`` (navigation-reference section 3),
  integrated by 3-stage Gauss-Legendre collocation (predictor + one corrector sweep) and a
  4th-order Magnus update ``R_EL <- R_EL exp([phi]x)``, ``phi = int omg_EL_L dt - 1/2 int int
  omg_EL_L(t1) x omg_EL_L(t2)`` (the commutator matters for fast, turning vehicles).

The true IMU output over a step is the Gauss-Legendre quadrature (same 3 nodes, exact for
polynomials of degree 5) of

* ``omg_IB_B = R_LB^T (R_EL^T omg_IE_E + omg_EL_L) + omg_LB_B``,
* ``f_IB_B = v_EB_B_d + (omg_EB_B + 2 omg_IE_B) x v_EB_B - g_B``, ``omg_EB_B = R_LB^T omg_EL_L +
  omg_LB_B``, ``g_B = R_LB^T [0, 0, gamma]`` (WGS-84 normal gravity incl. centrifugal),

integrated component-wise in the instantaneous body frame B(t), as a real strapdown IMU does
(``delta_theta = int omg_IB_B dt``, ``delta_v = int f_IB_B dt``; the navigation equations apply
coning and sculling).  No latitude, longitude or Euler angle is used inside the loop, so the
poles, the date line and pitch +-90 deg are not special.

Frames: E (NavLab axes, x to the North Pole), L (wander azimuth, z down), B (x fwd, y stbd, z down).
Units: s, m, rad, m/s, m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from navlab.core.config.initial import InitialState
from navlab.core.errors import ConfigError
from navlab.core.kernels import (expm_skew_jit, mat3mul, normal_gravity_jit, omg_EL_L_jit,
                            orthonormalize_jit)
from navlab.core.earth import OMEGA_IE

__all__ = ["InitialState", "Trajectory", "TrajectoryCarry", "time_grid", "simulate_trajectory",
           "integrate_piece", "complete_angles", "check_rates", "grid_steps", "imu_increments",
           "initial_frames"]

# 3-stage Gauss-Legendre (order 6): nodes c, weights b, collocation matrix A.
_S15 = math.sqrt(15.0)
GL_C = np.array([0.5 - _S15 / 10.0, 0.5, 0.5 + _S15 / 10.0])
GL_B = np.array([5.0 / 18.0, 4.0 / 9.0, 5.0 / 18.0])
GL_A = np.array([[5.0 / 36.0, 2.0 / 9.0 - _S15 / 15.0, 5.0 / 36.0 - _S15 / 30.0],
                 [5.0 / 36.0 + _S15 / 24.0, 2.0 / 9.0, 5.0 / 36.0 - _S15 / 24.0],
                 [5.0 / 36.0 + _S15 / 30.0, 2.0 / 9.0 + _S15 / 15.0, 5.0 / 36.0]])
#: re-orthonormalise R_EL and R_LB every this many steps (round-off drift ~1e-16 per step)
ORTHO_EVERY = 16
#: Magnus commutator coefficient sqrt(15)/36 for the Gauss nodes (linear trend of w between nodes)
MAGNUS_C = _S15 / 36.0


@dataclass
class Trajectory:
    """True trajectory on the simulator grid ``t`` (N+1 epochs, N steps).

    Epoch histories, (N+1, ...): ``t`` [s]; ``n_EB_E`` (n-vector, E) [-]; ``z`` depth [m];
    ``R_EL`` (L to E), ``R_LB`` (B to L) [-]; ``v_EB_B``, ``v_EB_L`` [m/s]; ``lat``, ``lon``, ``wa``
    (wander azimuth), ``roll``, ``pitch``, ``yaw_north`` [rad].
    Step histories, (N, 3), step k covers ``[t_k, t_k+1]``: ``omg_LB_B_a`` [rad/s],
    ``v_EB_B_d_a`` [m/s^2] (the Trajrate output), ``delta_theta`` [rad] and ``delta_v`` [m/s]
    (exact integrals of ``omg_IB_B`` and ``f_IB_B`` over the step, components in B(t)).
    With a base motion (:mod:`navlab.simulator.basemotion`) every history is the true,
    disturbed one except ``omg_LB_B_a`` and ``v_EB_B_d_a`` (still the Trajrate output).
    """

    t: np.ndarray
    n_EB_E: np.ndarray
    z: np.ndarray
    R_EL: np.ndarray
    R_LB: np.ndarray
    v_EB_B: np.ndarray
    v_EB_L: np.ndarray
    omg_LB_B_a: np.ndarray
    v_EB_B_d_a: np.ndarray
    delta_theta: np.ndarray
    delta_v: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    wa: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw_north: np.ndarray

    @property
    def h(self) -> float:
        """Simulator step length [s]."""
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0


def time_grid(t_start: float, t_stop: float, h: float, *, file=None) -> np.ndarray:
    """Simulator epochs ``t_k = t_start + k h``, k = 0..N, N = floor((t_stop - t_start)/h) [s].

    A stop time that is not on the grid (beyond a relative 1e-9 of h) is rounded down to the last
    whole step.  Raises ConfigError for h <= 0 or t_stop <= t_start (naming ``file``).
    """
    n = grid_steps(t_start, t_stop, h, file=file)
    return t_start + h * np.arange(n + 1, dtype=float)


def grid_steps(t_start: float, t_stop: float, h: float, *, file=None) -> int:
    """N, the number of steps of :func:`time_grid` (same checks), without the grid."""
    if not (np.isfinite(h) and h > 0):
        raise ConfigError(f"the simulator step must be positive, got {h!r}", file=file, key="h")
    if not (np.isfinite(t_start) and np.isfinite(t_stop) and t_stop > t_start):
        raise ConfigError(f"sim_stoptime ({t_stop!r}) must be after sim_starttime ({t_start!r})",
                          file=file, key="sim_stoptime")
    n = int(math.floor((t_stop - t_start) / h + 1e-9))
    if n < 1:
        raise ConfigError(f"the run ({t_stop - t_start!r} s) is shorter than one step h = {h!r} s",
                          file=file, key="h")
    return n


def initial_frames(init: InitialState):
    """(R_EL, z, R_LB, v_EB_B) at the start from lat/long/wander azimuth, depth, roll/pitch/yaw.

    ``R_EL = R_EN Rz(wa)`` (navigation-reference section 2); ``R_LB = Rz(-wa) R_NB`` with
    ``R_NB = zyx2R(yaw_north, pitch, roll)``.  Frames as in the module docstring, units SI.
    """
    from navlab.core import nvector, rotation
    n_E = nvector.lat_long2n_E(init.lat, init.lon)
    R_EL = np.asarray(nvector.n_E_and_wa2R_EL(n_E, init.wa), dtype=float).reshape(3, 3)
    R_LB = np.asarray(rotation.rpy_north_and_wa2R_LB(init.roll, init.pitch, init.yaw_north,
                                                     init.wa), dtype=float).reshape(3, 3)
    v = np.asarray(init.v_EB_B, dtype=float).reshape(3)
    return np.ascontiguousarray(R_EL), float(init.z), np.ascontiguousarray(R_LB), v.copy()


@numba.njit(cache=True, inline="always")
def _transport(R_EL, z, R_LB, v_B, omg_EL, v_L):
    """v_L = R_LB v_B and omg_EL = omg_EL_L(R_EL, v_L, z) [rad/s]; returns v_L_z [m/s]."""
    for i in range(3):
        v_L[i] = R_LB[i, 0] * v_B[0] + R_LB[i, 1] * v_B[1] + R_LB[i, 2] * v_B[2]
    omg_EL_L_jit(R_EL, v_L, z, omg_EL)
    return v_L[2]


@numba.njit(cache=True, inline="always")
def _imu_rates(R_EL, z, R_LB, v_B, vd, w, omg_EL, omg_IB_B, f_IB_B, tmp):
    """omg_IB_B [rad/s] and f_IB_B [m/s^2] at one instant (module docstring), given omg_EL_L."""
    # omg_IE_L = R_EL^T [OMEGA, 0, 0]
    eLx = OMEGA_IE * R_EL[0, 0]
    eLy = OMEGA_IE * R_EL[0, 1]
    eLz = OMEGA_IE * R_EL[0, 2]
    gamma = normal_gravity_jit(R_EL[0, 2] * R_EL[0, 2], z)
    # L-frame vectors: omg_EL + omg_IE (-> omg_IB), omg_EL + 2 omg_IE (-> Coriolis + transport)
    a0 = omg_EL[0] + eLx
    a1 = omg_EL[1] + eLy
    a2 = omg_EL[2] + eLz
    c0 = a0 + eLx
    c1 = a1 + eLy
    c2 = a2 + eLz
    for i in range(3):
        omg_IB_B[i] = R_LB[0, i] * a0 + R_LB[1, i] * a1 + R_LB[2, i] * a2 + w[i]
        tmp[i] = R_LB[0, i] * c0 + R_LB[1, i] * c1 + R_LB[2, i] * c2 + w[i]
    # f = vd + (omg_EB_B + 2 omg_IE_B) x v_B - R_LB^T [0, 0, gamma]
    f_IB_B[0] = vd[0] + tmp[1] * v_B[2] - tmp[2] * v_B[1] - R_LB[2, 0] * gamma
    f_IB_B[1] = vd[1] + tmp[2] * v_B[0] - tmp[0] * v_B[2] - R_LB[2, 1] * gamma
    f_IB_B[2] = vd[2] + tmp[0] * v_B[1] - tmp[1] * v_B[0] - R_LB[2, 2] * gamma


@numba.njit(cache=True, nogil=True)
def _integrate(R_EL0, z0, R_LB0, v0, h, omg_a, vd_a, gl_c, gl_b, gl_a,
               R_EL, z, R_LB, v_B, v_L, dtheta, dv, k_first, n_total):
    """Propagate the trajectory over the n steps of omg_a (see module docstring); fills the out
    arrays (epoch arrays n+1 rows, row 0 the given start).  The steps are the run's steps
    ``k_first .. k_first + n - 1`` of ``n_total`` (the re-orthonormalisation schedule counts the
    run's steps, so a run integrated in pieces is bit-identical to one integrated at once).

    Per step: exact R_LB and v_EB_B at the 3 Gauss nodes; omg_EL_L at the nodes with R_EL, z at
    t_k (predictor), then R_EL, z at the nodes from the collocation sums (corrector; the
    dependence of omg_EL_L on R_EL is so weak, |omg_EL| h < 1e-6, that one sweep converges to
    round-off); final node evaluation and the quadrature of omg_EL_L, v_EB_L_z, omg_IB_B, f_IB_B.
    """
    n = omg_a.shape[0]
    for i in range(3):
        z[0] = z0
        for j in range(3):
            R_EL[0, i, j] = R_EL0[i, j]
            R_LB[0, i, j] = R_LB0[i, j]
        v_B[0, i] = v0[i]
    E = np.empty((3, 3))
    Eh = np.empty((3, 3))
    Ed = np.empty((3, 3))
    RLBi = np.empty((3, 3, 3))
    RELi = np.empty((3, 3, 3))
    vBi = np.empty((3, 3))
    vLi = np.empty((3, 3))
    vLzi = np.empty(3)
    zi = np.empty(3)
    wEL = np.empty((3, 3))
    phi = np.empty(3)
    om = np.empty(3)
    ff = np.empty(3)
    tmp = np.empty(3)
    for k in range(n):
        w = omg_a[k]
        vd = vd_a[k]
        Rk = R_LB[k]
        Ek = R_EL[k]
        zk = z[k]
        # exact body attitude at the nodes (same rotation axis all step, so with
        # E_half = exp(w h/2), E_d = exp(w (1/2 - c_1) h): nodes R E_half E_d^T, R E_half,
        # R E_half E_d and the step end R E_half E_half), velocity at the nodes
        for j in range(3):
            phi[j] = w[j] * 0.5 * h
        expm_skew_jit(phi, Eh)
        for j in range(3):
            phi[j] = w[j] * (0.5 - gl_c[0]) * h
        expm_skew_jit(phi, Ed)
        mat3mul(Rk, Eh, RLBi[1])
        for a in range(3):
            for b in range(3):
                s1 = 0.0
                s3 = 0.0
                for c in range(3):
                    s1 += RLBi[1, a, c] * Ed[b, c]
                    s3 += RLBi[1, a, c] * Ed[c, b]
                RLBi[0, a, b] = s1
                RLBi[2, a, b] = s3
        # predictor omg_EL_L with R_EL, z at t_k
        for i in range(3):
            tau = gl_c[i] * h
            for j in range(3):
                vBi[i, j] = v_B[k, j] + vd[j] * tau
            vLzi[i] = _transport(Ek, zk, RLBi[i], vBi[i], wEL[i], vLi[i])
        # corrector: R_EL, z at the nodes from the collocation sums, then omg_EL_L again
        for i in range(3):
            for j in range(3):
                phi[j] = h * (gl_a[i, 0] * wEL[0, j] + gl_a[i, 1] * wEL[1, j]
                              + gl_a[i, 2] * wEL[2, j])
            expm_skew_jit(phi, E)
            mat3mul(Ek, E, RELi[i])
            zi[i] = zk + h * (gl_a[i, 0] * vLzi[0] + gl_a[i, 1] * vLzi[1] + gl_a[i, 2] * vLzi[2])
        for i in range(3):
            omg_EL_L_jit(RELi[i], vLi[i], zi[i], wEL[i])
        # quadrature over the step
        dz = 0.0
        for j in range(3):
            phi[j] = 0.0
            dtheta[k, j] = 0.0
            dv[k, j] = 0.0
        for i in range(3):
            _imu_rates(RELi[i], zi[i], RLBi[i], vBi[i], vd, w, wEL[i], om, ff, tmp)
            bh = gl_b[i] * h
            dz += bh * vLzi[i]
            for j in range(3):
                phi[j] += bh * wEL[i, j]
                dtheta[k, j] += bh * om[j]
                dv[k, j] += bh * ff[j]
        # step end: 4th-order Magnus term for dR/dt = R [w]x, -(h^2 sqrt(15)/36) (w3 - w1) x w2
        d0 = wEL[2, 0] - wEL[0, 0]
        d1 = wEL[2, 1] - wEL[0, 1]
        d2 = wEL[2, 2] - wEL[0, 2]
        cm = -h * h * MAGNUS_C
        phi[0] += cm * (d1 * wEL[1, 2] - d2 * wEL[1, 1])
        phi[1] += cm * (d2 * wEL[1, 0] - d0 * wEL[1, 2])
        phi[2] += cm * (d0 * wEL[1, 1] - d1 * wEL[1, 0])
        expm_skew_jit(phi, E)
        mat3mul(Ek, E, R_EL[k + 1])
        z[k + 1] = zk + dz
        for j in range(3):
            v_B[k + 1, j] = v_B[k, j] + vd[j] * h
        mat3mul(RLBi[1], Eh, R_LB[k + 1])
        if (k_first + k + 1) % ORTHO_EVERY == 0 or k_first + k + 1 == n_total:
            orthonormalize_jit(R_EL[k + 1])
            orthonormalize_jit(R_LB[k + 1])
    # v_EB_L at the epochs
    for k in range(n + 1):
        for i in range(3):
            v_L[k, i] = (R_LB[k, i, 0] * v_B[k, 0] + R_LB[k, i, 1] * v_B[k, 1]
                         + R_LB[k, i, 2] * v_B[k, 2])


def check_rates(name: str, arr, n: int, k_first: int = 0) -> np.ndarray:
    """``arr`` as a contiguous (n, 3) float array of finite values (else ConfigError naming the
    run's step, ``k_first`` + the row)."""
    a = np.ascontiguousarray(arr, dtype=float)
    if a.shape != (n, 3):
        raise ConfigError(f"{name} must have shape ({n}, 3), got {a.shape}", key=name)
    if not np.all(np.isfinite(a)):
        k = int(np.argmax(~np.all(np.isfinite(a), axis=1)))
        raise ConfigError(f"{name} is not finite at step {k_first + k}", key=name)
    return a


def simulate_trajectory(init: InitialState, t: np.ndarray, omg_LB_B_a, v_EB_B_d_a,
                        motion=None) -> Trajectory:
    """Integrate the true trajectory over the grid ``t`` (N+1 epochs, constant step h).

    Parameters
    ----------
    init : initial position, attitude and velocity (see :class:`InitialState`).
    t : (N+1,) simulator epochs [s] (from :func:`time_grid`).
    omg_LB_B_a : (N, 3) angular velocity of B relative to L in B, constant over step k [rad/s].
    v_EB_B_d_a : (N, 3) time derivative of v_EB_B, constant over step k [m/s^2].
    motion : optional base motion superposed on the trajectory
        (:class:`navlab.simulator.basemotion.BaseMotion`, its phases counted from ``t[0]``).

    Returns
    -------
    Trajectory with the epoch and step histories (frames and units in its docstring).  Method:
    module docstring (exact body motion, Gauss-Legendre collocation/quadrature of order 6).
    """
    t = np.asarray(t, dtype=float)
    n = len(t) - 1
    w = check_rates("omg_LB_B_a", omg_LB_B_a, n)
    vd = check_rates("v_EB_B_d_a", v_EB_B_d_a, n)
    R_EL0, z0, R_LB0, v0 = initial_frames(init)
    return integrate_piece(TrajectoryCarry(R_EL0, z0, R_LB0, v0, 0), t, w, vd, n,
                           float(t[1] - t[0]), motion=motion)


@dataclass
class TrajectoryCarry:
    """The true state at the start of a piece of the run: ``R_EL``, ``R_LB`` (3, 3), ``z`` [m],
    ``v_EB_B`` (3,) [m/s], at the run's epoch ``k`` (what :func:`integrate_piece` continues from)."""

    R_EL: np.ndarray
    z: float
    R_LB: np.ndarray
    v_EB_B: np.ndarray
    k: int


def integrate_piece(carry: TrajectoryCarry, t: np.ndarray, w: np.ndarray, vd: np.ndarray,
                    n_total: int, h: float, *, angles: bool = True, motion=None) -> Trajectory:
    """Integrate the steps ``carry.k .. carry.k + n - 1`` of a run of ``n_total`` steps.

    Parameters
    ----------
    carry : the state at epoch ``carry.k`` (updated in place to the piece's last epoch).
    t : (n+1,) the piece's epochs [s]; w, vd : (n, 3) the checked trajectory rates of its steps
        [rad/s, m/s^2] (:func:`simulate_trajectory`).
    n_total : the number of steps of the whole run; h : its step [s] (``t_1 - t_0`` of the whole
        run's grid: the difference of a piece's epochs may differ from it in the last bit).
    angles : False leaves ``n_EB_E``, ``lat``, ``lon``, ``wa``, ``roll``, ``pitch`` and
        ``yaw_north`` None, for :func:`complete_angles` (in another thread).
    motion : navlab.simulator.basemotion.BaseMotion or None
        A base motion superposed on the trajectory (its epoch and step histories are then the
        true, disturbed ones; ``carry`` keeps continuing the undisturbed trajectory); None:
        the trajectory alone, exactly as without it.

    Returns
    -------
    Trajectory of the piece (epoch histories n+1 rows, the first the carried epoch; step
    histories n rows).  Pieces integrated one after the other give bit for bit the histories of
    the whole run integrated at once.
    """
    n = len(t) - 1
    R_EL = np.empty((n + 1, 3, 3))
    R_LB = np.empty((n + 1, 3, 3))
    z = np.empty(n + 1)
    v_B = np.empty((n + 1, 3))
    v_L = np.empty((n + 1, 3))
    dtheta = np.empty((n, 3))
    dv = np.empty((n, 3))
    _integrate(carry.R_EL, carry.z, carry.R_LB, carry.v_EB_B, h, w, vd, GL_C, GL_B, GL_A,
               R_EL, z, R_LB, v_B, v_L, dtheta, dv, carry.k, n_total)
    k0 = carry.k
    carry.R_EL, carry.z, carry.R_LB = R_EL[-1].copy(), float(z[-1]), R_LB[-1].copy()
    carry.v_EB_B, carry.k = v_B[-1].copy(), carry.k + n
    if motion is not None:
        R_EL, z, R_LB, v_B, v_L = _disturb(motion, k0, h, R_EL, z, R_LB, v_B, v_L, w, vd,
                                           dtheta, dv)
    traj = Trajectory(t=t, n_EB_E=None, z=z, R_EL=R_EL, R_LB=R_LB, v_EB_B=v_B, v_EB_L=v_L,
                      omg_LB_B_a=w, v_EB_B_d_a=vd, delta_theta=dtheta, delta_v=dv, lat=None,
                      lon=None, wa=None, roll=None, pitch=None, yaw_north=None)
    return complete_angles(traj) if angles else traj


def _disturb(motion, k0, h, R_EL, z, R_LT, v_T, v_L, w, vd, dtheta, dv):
    """The true epoch histories with the base motion ``motion`` (new arrays) and its true
    increments (into ``dtheta``, ``dv``), from the trajectory's (navlab.simulator.basemotion)."""
    from navlab.simulator import basemotion as BM
    comps = motion.arrays()
    BM.true_increments(k0, h, motion.substeps(h), GL_C, GL_B, R_EL, z, R_LT, v_T, v_L, w, vd,
                       *comps, dtheta, dv)
    out = (np.empty_like(R_EL), np.empty_like(z), np.empty_like(R_LT), np.empty_like(v_T),
           np.empty_like(v_L))
    BM.true_epochs(k0, h, R_EL, z, R_LT, v_T, *comps, motion.horizontal, *out)
    return out


def complete_angles(traj: Trajectory) -> Trajectory:
    """Fill (in place, once) the epoch fields derived from ``R_EL`` and ``R_LB``: ``n_EB_E``,
    ``lat``, ``lon``, ``wa``, ``roll``, ``pitch``, ``yaw_north`` (yaw in [0, 2 pi)) [rad].

    Parameters
    ----------
    traj : Trajectory
        From :func:`integrate_piece` with ``angles=False`` (or complete: unchanged).

    Returns
    -------
    Trajectory
        ``traj``.
    """
    if traj.yaw_north is not None:
        return traj
    from navlab.core import nvector, rotation
    n_EB_E = np.ascontiguousarray(-traj.R_EL[:, :, 2])
    lat, lon = nvector.n_E2lat_long(n_EB_E)
    wa = np.asarray(nvector.R_EL2n_E_and_wa(traj.R_EL)[1], dtype=float)
    roll, pitch, yaw = rotation.R_LB_and_wa2rpy_north(traj.R_LB, wa)
    traj.n_EB_E, traj.lat, traj.lon, traj.wa = n_EB_E, np.asarray(lat, float), \
        np.asarray(lon, float), wa
    traj.roll, traj.pitch = np.asarray(roll, float), np.asarray(pitch, float)
    traj.yaw_north = np.asarray(rotation.wrap_2pi(yaw), float)
    return traj


def imu_increments(traj: Trajectory, h_IMU: float, *, file=None):
    """True IMU samples: sums of the step increments over each IMU interval.

    ``h_IMU`` must be a whole multiple m of the simulator step h (else ConfigError naming
    ``h_IMU``).  Sample j (j = 1..floor(N/m)) is at ``t_{jm}`` and covers ``(t_{jm} - h_IMU,
    t_{jm}]``, so ``IMU_tv`` starts at ``sim_starttime + h_IMU``.

    Returns
    -------
    (IMU_tv (M,) [s], delta_theta (M, 3) [rad], delta_v (M, 3) [m/s]) with components in B(t)
    integrated over the interval (the strapdown IMU convention, see module docstring).
    """
    h = traj.h
    m_f = h_IMU / h
    m = int(round(m_f))
    if not (np.isfinite(h_IMU) and m >= 1 and abs(m_f - m) <= 1e-9 * max(1.0, m_f)):
        raise ConfigError(f"h_IMU = {h_IMU!r} s must be a whole multiple of the simulator step "
                          f"h = {h!r} s", file=file, key="h_IMU")
    n = len(traj.t) - 1
    M = n // m
    if M < 1:
        raise ConfigError(f"h_IMU = {h_IMU!r} s is longer than the run", file=file, key="h_IMU")
    dth = traj.delta_theta[:M * m].reshape(M, m, 3).sum(axis=1)
    dv = traj.delta_v[:M * m].reshape(M, m, 3).sum(axis=1)
    tv = traj.t[m::m][:M]
    return tv, dth, dv
