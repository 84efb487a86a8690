"""Base motion: an oscillation and a random vibration superposed on any trajectory.

Moored ships, AUVs at the surface and cars with the engine running move about their mean
trajectory.  :class:`BaseMotion` is that disturbance, from simulator.ini's ``base_*`` and
``vib_*`` keys (docs/alignment.md, "Base motion in the simulator"); it is part of the true motion: the true
attitude, position, velocity and the true IMU increments all include it.

Definition (T: the trajectory's body frame, from ``trajrate``; B: the true body frame;
L: the trajectory's wander-azimuth frame; ``s = t - sim_starttime``):

* attitude ``R_LB = R_LT R_osc(s)``, ``R_osc = zyx2R(e_yaw, e_pitch, e_roll)``, each Euler angle a
  sum of sinusoids ``e = sum_j A_j sin(w_j s + phi_j)`` (the roll/pitch/yaw oscillation keys and
  the angular vibration); ``omg_TB_B`` from the Euler-angle rates (exact, analytic);
* displacement ``d_L(s)`` in L (the heave key on the depth axis, the linear vibration on all
  three), ``d = sum_j A_j sin(w_j s + phi_j)`` with its analytic velocity and acceleration:
  depth ``z = z_T + d_z``, velocity ``v_EB_L = R_LT v_T + d_L'``, horizontal position offset by
  the rotation vector ``omg_EL_L(R_EL, [d_x, d_y, 0], z) * 1 s`` (exact to first order in
  ``d / R``, a few 1e-17 for millimetre vibration);
* IMU: ``omg_IB_B = R_osc^T (R_LT^T (omg_IE_L + omg_EL_L) + omg_LT_T) + omg_TB_B`` and
  ``f_IB_B = R_LB^T (R_LT (v_T' + omg_LT_T x v_T) + d_L''
  + (2 omg_IE_L + omg_EL_L) x v_EB_L - g_L)``,
  integrated over each simulator step by 3-node Gauss-Legendre quadrature on ``S`` equal
  sub-steps, ``S = ceil(w_max h / 0.2)`` (relative quadrature error below 5e-7 (w delta)^6 =
  3e-11), components in B(t) as the strapdown convention says.

The random vibration is a sum of ``vib_components`` sinusoids per axis, frequencies uniform at
random in the K equal sub-bands of ``[vib_freq_low_Hz, vib_freq_high_Hz]``, phases uniform,
amplitudes so that the rate (angular) or acceleration (linear) std of each axis is the key's:
a flat spectrum over the band.  Its random numbers (and the random phases) come from
``SeedSequence(random_seed, spawn_key=(SPAWN_KEY,))``, independent of every sensor's; the
disturbance is a function of time alone, so it is the same whatever the pieces of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from navlab.core.earth import OMEGA_IE
from navlab.core.kernels import expm_skew_jit, mat3mul, normal_gravity_jit, omg_EL_L_jit

__all__ = ["BaseMotion", "SPAWN_KEY", "MAX_NODE_PHASE", "base_motion_from_config",
           "true_epochs", "true_increments"]

#: the spawn key of the base motion's SeedSequence (sensors use 0, 1, ... in registry order)
SPAWN_KEY = 1000
#: largest phase advance w_max * (sub-step) of the quadrature [rad]
MAX_NODE_PHASE = 0.2
_DEG = math.pi / 180.0
_AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class BaseMotion:
    """The disturbance as sums of sinusoids ``A sin(w s + phi)``, ``s = t - t0``.

    Attributes
    ----------
    t0 : float
        Phase reference, sim_starttime [s].
    ang_axis : (Ka,) int64 ndarray
        Euler angle of each angular component: 0 roll, 1 pitch, 2 yaw.
    ang_amp, ang_w, ang_phase : (Ka,) ndarray
        Its amplitude [rad], angular frequency [rad/s], phase [rad].
    lin_axis : (Kl,) int64 ndarray
        L axis of each displacement component: 0 x, 1 y (horizontal), 2 z (down, depth).
    lin_amp, lin_w, lin_phase : (Kl,) ndarray
        Its amplitude [m], angular frequency [rad/s], phase [rad].
    """

    t0: float
    ang_axis: np.ndarray
    ang_amp: np.ndarray
    ang_w: np.ndarray
    ang_phase: np.ndarray
    lin_axis: np.ndarray
    lin_amp: np.ndarray
    lin_w: np.ndarray
    lin_phase: np.ndarray

    @property
    def w_max(self) -> float:
        """The highest angular frequency of all components [rad/s] (0 if none)."""
        w = np.concatenate([self.ang_w, self.lin_w, [0.0]])
        return float(np.max(w))

    @property
    def horizontal(self) -> bool:
        """True when a component moves the position horizontally (L axis x or y)."""
        return bool(np.any(self.lin_axis < 2))

    def substeps(self, h: float) -> int:
        """Sub-steps S of a simulator step ``h`` [s] for the quadrature (module docstring)."""
        return max(1, int(math.ceil(self.w_max * h / MAX_NODE_PHASE - 1e-12)))

    def euler(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Euler angles of ``R_osc`` and their rates at the times ``t``.

        Parameters
        ----------
        t : (N,) array_like
            Times [s].

        Returns
        -------
        (e, e_dot) : (N, 3) ndarrays
            Roll, pitch, yaw offsets [rad] and their time derivatives [rad/s].
        """
        return _sums(t, self.t0, self.ang_axis, self.ang_amp, self.ang_w, self.ang_phase)[:2]

    def displacement(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Displacement ``d_L``, its velocity and acceleration at the times ``t``.

        Parameters
        ----------
        t : (N,) array_like
            Times [s].

        Returns
        -------
        (d_L, d_L_dot, d_L_ddot) : (N, 3) ndarrays
            Along L's axes (z down): [m], [m/s], [m/s^2].
        """
        return _sums(t, self.t0, self.lin_axis, self.lin_amp, self.lin_w, self.lin_phase)

    def arrays(self) -> tuple:
        """The component arrays in the order of the compiled kernels' arguments."""
        return (self.ang_axis, self.ang_amp, self.ang_w, self.ang_phase,
                self.lin_axis, self.lin_amp, self.lin_w, self.lin_phase)


def _sums(t, t0, axis, amp, w, phase):
    """(value, rate, acceleration) (N, 3) of the sums of sinusoids per axis."""
    s = np.asarray(t, dtype=float).reshape(-1) - t0
    out = [np.zeros((len(s), 3)) for _ in range(3)]
    for a, A, om, ph in zip(axis, amp, w, phase):
        arg = om * s + ph
        sn, cs = np.sin(arg), np.cos(arg)
        out[0][:, a] += A * sn
        out[1][:, a] += A * om * cs
        out[2][:, a] -= A * om * om * sn
    return tuple(out)


def _vibration(rng, std, axes, f_lo, f_hi, K, angular):
    """Components (axis, amp, w, phase) of a band-limited vibration of rate/acceleration
    std ``std`` on each of ``axes`` (module docstring)."""
    rows = []
    for a in axes:
        u = rng.random(K)
        ph = rng.uniform(0.0, 2.0 * math.pi, K)
        if std <= 0:
            continue
        w = 2.0 * math.pi * (f_lo + (np.arange(K) + u) * (f_hi - f_lo) / K)
        c = std * math.sqrt(2.0 / K)
        amp = c / w if angular else c / (w * w)
        rows += [(a, amp[j], w[j], ph[j]) for j in range(K)]
    return rows


def base_motion_from_config(cfg, seed: int) -> BaseMotion | None:
    """The :class:`BaseMotion` of a simulator.ini, or None when every key is off.

    Parameters
    ----------
    cfg : SimulatorConfig
        simulator.ini (navlab.sensors.configs.simulator_config); the ``base_*`` and ``vib_*``
        keys (docs/ini-reference.md) are read with their defaults when absent.
    seed : int
        The run's random seed (``random_seed``, already drawn when 0): the random phases and
        the vibration's frequencies and phases.

    Returns
    -------
    BaseMotion or None
        None when all amplitudes and vibration stds are 0 (the run is then exactly the
        trajectory's, bit for bit as without these keys).
    """
    g = lambda key, d=0.0: float(getattr(cfg, key, d))  # noqa: E731
    ss = np.random.SeedSequence(int(seed), spawn_key=(SPAWN_KEY,))
    rng_phase, rng_vib = (np.random.default_rng(c) for c in ss.spawn(2))
    rand = int(g("base_random_phase")) == 1
    drawn = rng_phase.uniform(0.0, 2.0 * math.pi, 4)
    ang, lin = [], []
    for i, name in enumerate(_AXES + ("heave",)):
        unit = "m" if name == "heave" else "deg"
        A = g(f"base_{name}_amplitude_{unit}")
        if A <= 0:
            continue
        w = 2.0 * math.pi / g(f"base_{name}_period_s", 10.0)
        ph = drawn[i] if rand else g(f"base_{name}_phase_deg") * _DEG
        if name == "heave":
            lin.append((2, A, w, ph))
        else:
            ang.append((i, A * _DEG, w, ph))
    f_lo, f_hi, K = g("vib_freq_low_Hz", 5.0), g("vib_freq_high_Hz", 30.0), int(
        g("vib_components", 16))
    ang += _vibration(rng_vib, g("vib_std_rate_deg_s") * _DEG, (0, 1, 2), f_lo, f_hi, K, True)
    lin += _vibration(rng_vib, g("vib_std_acc_horizontal"), (0, 1), f_lo, f_hi, K, False)
    lin += _vibration(rng_vib, g("vib_std_acc_vertical"), (2,), f_lo, f_hi, K, False)
    if not ang and not lin:
        return None

    def cols(rows):
        a = np.array(rows, dtype=float).reshape(-1, 4)
        return (np.ascontiguousarray(a[:, 0].astype(np.int64)), *(np.ascontiguousarray(a[:, j])
                                                                 for j in (1, 2, 3)))
    return BaseMotion(float(getattr(cfg, "sim_starttime", 0.0)), *cols(ang), *cols(lin))


# --- compiled kernels ---------------------------------------------------------------------
@numba.njit(cache=True, inline="always")
def _eval(s, axis, amp, w, ph, e, ed, edd):
    """e, ed, edd (3,) = per-axis sums of A sin(w s + ph) and their first two derivatives."""
    for i in range(3):
        e[i] = 0.0
        ed[i] = 0.0
        edd[i] = 0.0
    for j in range(amp.shape[0]):
        arg = w[j] * s + ph[j]
        sn = math.sin(arg)
        cs = math.cos(arg)
        a = axis[j]
        e[a] += amp[j] * sn
        ed[a] += amp[j] * w[j] * cs
        edd[a] -= amp[j] * w[j] * w[j] * sn


@numba.njit(cache=True, inline="always")
def _start_nodes(s0, hs, gl_c, w, ph, sn, cs):
    """sn, cs (K, 3) = sin, cos of w (s0 + c_i hs) + ph at the three Gauss nodes of the first
    sub-step of a step starting at phase time s0."""
    for j in range(w.shape[0]):
        for i in range(3):
            arg = w[j] * (s0 + gl_c[i] * hs) + ph[j]
            sn[j, i] = math.sin(arg)
            cs[j, i] = math.cos(arg)


@numba.njit(cache=True, inline="always")
def _advance(sn, cs, cd, sd):
    """Advance sn, cs (K, 3) by one sub-step: the angle-addition formulas with cd, sd (K,) =
    cos, sin of w hs (a rotation: round-off only, a few 1e-16 per sub-step)."""
    for j in range(cd.shape[0]):
        for i in range(3):
            a = sn[j, i]
            b = cs[j, i]
            sn[j, i] = a * cd[j] + b * sd[j]
            cs[j, i] = b * cd[j] - a * sd[j]


@numba.njit(cache=True, inline="always")
def _eval_node(i, sn, cs, axis, amp, aw, w2, e, ed, edd):
    """e, ed, edd (3,) at node i from the stored sines and cosines (as :func:`_eval`; aw =
    amp w, w2 = w^2 per component)."""
    for a in range(3):
        e[a] = 0.0
        ed[a] = 0.0
        edd[a] = 0.0
    for j in range(amp.shape[0]):
        a = axis[j]
        v = amp[j] * sn[j, i]
        e[a] += v
        ed[a] += aw[j] * cs[j, i]
        edd[a] -= w2[j] * v


@numba.njit(cache=True, inline="always")
def _osc(e, ed, R, om):
    """R = zyx2R(e[2], e[1], e[0]) and om = omg_TB_B [rad/s] from the Euler rates ed."""
    cr, sr = math.cos(e[0]), math.sin(e[0])
    cp, sp = math.cos(e[1]), math.sin(e[1])
    cy, sy = math.cos(e[2]), math.sin(e[2])
    R[0, 0] = cy * cp
    R[0, 1] = cy * sp * sr - sy * cr
    R[0, 2] = cy * sp * cr + sy * sr
    R[1, 0] = sy * cp
    R[1, 1] = sy * sp * sr + cy * cr
    R[1, 2] = sy * sp * cr - cy * sr
    R[2, 0] = -sp
    R[2, 1] = cp * sr
    R[2, 2] = cp * cr
    om[0] = ed[0] - ed[2] * sp
    om[1] = ed[1] * cr + ed[2] * cp * sr
    om[2] = -ed[1] * sr + ed[2] * cp * cr


@numba.njit(cache=True, inline="always")
def _mat_t_vec(R, v, out):
    """out = R^T v."""
    for i in range(3):
        out[i] = R[0, i] * v[0] + R[1, i] * v[1] + R[2, i] * v[2]


@numba.njit(cache=True, inline="always")
def _mat_vec(R, v, out):
    """out = R v."""
    for i in range(3):
        out[i] = R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2]


@numba.njit(cache=True)
def _traj_at(k, tau, h, w, vd, R_EL, z, R_LT, v_T, v_L, phi, E, RT, vT, REL):
    """The trajectory at ``tau`` [s] into step k: RT = R_LT (exact body motion), vT = v_T,
    row 0 of REL = R_EL (linear interpolation; only that row is used); returns the depth
    (cubic Hermite from the epochs' depth and vertical velocity) [m]."""
    for j in range(3):
        phi[j] = w[j] * tau
    expm_skew_jit(phi, E)
    mat3mul(R_LT[k], E, RT)
    x = tau / h
    for j in range(3):
        vT[j] = v_T[k, j] + vd[j] * tau
        REL[0, j] = (1.0 - x) * R_EL[k, 0, j] + x * R_EL[k + 1, 0, j]
    x2 = x * x
    x3 = x2 * x
    return ((2 * x3 - 3 * x2 + 1) * z[k] + (x3 - 2 * x2 + x) * h * v_L[k, 2]
            + (-2 * x3 + 3 * x2) * z[k + 1] + (x3 - x2) * h * v_L[k + 1, 2])


@numba.njit(cache=True)
def _imu_at(REL, zt, RT, Ro, om_TB, w, vd, vT, dd, ddd, dz, wk, omg, f):
    """omg_IB_B [rad/s] and f_IB_B [m/s^2] at one instant (module docstring) from the
    trajectory (REL row 0, depth zt, RT, rates w, vd, velocity vT), the oscillation (Ro,
    omg_TB_B om_TB) and the displacement's velocity dd, acceleration ddd and depth dz; ``wk``
    a tuple of seven (3,) work arrays."""
    vLt, vL, wEL, q, oT, fL, a = wk
    _mat_vec(RT, vT, vLt)
    for j in range(3):
        vL[j] = vLt[j] + dd[j]
    omg_EL_L_jit(REL, vLt, zt, wEL)
    # omg_IB_B = R_osc^T (R_LT^T (omg_IE_L + omg_EL_L) + w) + omg_TB_B
    for j in range(3):
        q[j] = OMEGA_IE * REL[0, j] + wEL[j]
    _mat_t_vec(RT, q, oT)
    for j in range(3):
        oT[j] += w[j]
    _mat_t_vec(Ro, oT, omg)
    for j in range(3):
        omg[j] += om_TB[j]
    # f_L = R_LT (vd + w x v_T) + d'' + (2 omg_IE_L + omg_EL_L) x v_L - g_L;  f_B = R_LB^T f_L
    a[0] = vd[0] + w[1] * vT[2] - w[2] * vT[1]
    a[1] = vd[1] + w[2] * vT[0] - w[0] * vT[2]
    a[2] = vd[2] + w[0] * vT[1] - w[1] * vT[0]
    _mat_vec(RT, a, fL)
    for j in range(3):
        q[j] += OMEGA_IE * REL[0, j]
    gamma = normal_gravity_jit(REL[0, 2] * REL[0, 2], zt + dz)
    fL[0] += ddd[0] + q[1] * vL[2] - q[2] * vL[1]
    fL[1] += ddd[1] + q[2] * vL[0] - q[0] * vL[2]
    fL[2] += ddd[2] + q[0] * vL[1] - q[1] * vL[0] - gamma
    _mat_t_vec(RT, fL, a)
    _mat_t_vec(Ro, a, f)


@numba.njit(cache=True, nogil=True)
def true_increments(k0, h, S, gl_c, gl_b, R_EL, z, R_LT, v_T, v_L, omg_a, vd_a,
                    ang_axis, ang_amp, ang_w, ang_ph, lin_axis, lin_amp, lin_w, lin_ph,
                    dtheta, dv):
    """The true IMU increments over the n steps of a piece with the base motion.

    Parameters
    ----------
    k0 : int
        The run's index of the piece's first epoch (the phase time of epoch k is (k0 + k) h).
    h : float
        Simulator step [s].  S : int, sub-steps per step (:meth:`BaseMotion.substeps`).
    gl_c, gl_b : (3,) ndarrays
        Gauss-Legendre nodes and weights on [0, 1].
    R_EL, R_LT : (n+1, 3, 3) ndarrays
        The trajectory's L-to-E and T-to-L rotations at the epochs [-].
    z : (n+1,) ndarray
        The trajectory's depth [m]; v_T (n+1, 3) its velocity in T, v_L (n+1, 3) in L [m/s].
    omg_a, vd_a : (n, 3) ndarrays
        The trajectory rates of the steps [rad/s, m/s^2].
    ang_*, lin_* : ndarrays
        The components (:meth:`BaseMotion.arrays`).
    dtheta, dv : (n, 3) ndarrays
        Output: integrals of omg_IB_B [rad] and f_IB_B [m/s] over each step, in B(t).
    """
    e, ed, edd = np.empty(3), np.empty(3), np.empty(3)
    d, dd, ddd = np.empty(3), np.empty(3), np.empty(3)
    E, RT, Ro, REL = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.zeros((3, 3))
    phi, om_TB, vT, omg, f = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    wk = (np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3),
          np.empty(3))
    hs = h / S
    snA, csA = np.empty((ang_amp.shape[0], 3)), np.empty((ang_amp.shape[0], 3))
    snL, csL = np.empty((lin_amp.shape[0], 3)), np.empty((lin_amp.shape[0], 3))
    cdA, sdA = np.cos(ang_w * hs), np.sin(ang_w * hs)
    cdL, sdL = np.cos(lin_w * hs), np.sin(lin_w * hs)
    awA, w2A, awL, w2L = ang_amp * ang_w, ang_w * ang_w, lin_amp * lin_w, lin_w * lin_w
    for k in range(omg_a.shape[0]):
        w = omg_a[k]
        vd = vd_a[k]
        for j in range(3):
            dtheta[k, j] = 0.0
            dv[k, j] = 0.0
        _start_nodes((k0 + k) * h, hs, gl_c, ang_w, ang_ph, snA, csA)
        _start_nodes((k0 + k) * h, hs, gl_c, lin_w, lin_ph, snL, csL)
        for sub in range(S):
            if sub > 0:
                _advance(snA, csA, cdA, sdA)
                _advance(snL, csL, cdL, sdL)
            for i in range(3):
                zt = _traj_at(k, (sub + gl_c[i]) * hs, h, w, vd, R_EL, z, R_LT, v_T, v_L, phi,
                              E, RT, vT, REL)
                _eval_node(i, snA, csA, ang_axis, ang_amp, awA, w2A, e, ed, edd)
                _osc(e, ed, Ro, om_TB)
                _eval_node(i, snL, csL, lin_axis, lin_amp, awL, w2L, d, dd, ddd)
                _imu_at(REL, zt, RT, Ro, om_TB, w, vd, vT, dd, ddd, d[2], wk, omg, f)
                bh = gl_b[i] * hs
                for j in range(3):
                    dtheta[k, j] += bh * omg[j]
                    dv[k, j] += bh * f[j]


@numba.njit(cache=True, nogil=True)
def true_epochs(k0, h, R_EL, z, R_LT, v_T, ang_axis, ang_amp, ang_w, ang_ph, lin_axis, lin_amp,
                lin_w, lin_ph, horizontal, R_EL_o, z_o, R_LB_o, v_B_o, v_L_o):
    """The true epoch values with the base motion (module docstring).

    Parameters
    ----------
    k0, h : the run's index of epoch 0 and the step [s] (:func:`true_increments`).
    R_EL, R_LT : (n+1, 3, 3), z : (n+1,), v_T : (n+1, 3)
        The trajectory's values at the epochs [-, m, m/s].
    ang_*, lin_* : the components (:meth:`BaseMotion.arrays`); horizontal : bool, a component
        on L's x or y axis (:attr:`BaseMotion.horizontal`).
    R_EL_o, R_LB_o : (n+1, 3, 3), z_o : (n+1,), v_B_o, v_L_o : (n+1, 3)
        Output: the true R_EL, R_LB, depth [m], v_EB_B and v_EB_L [m/s].
    """
    e = np.empty(3)
    ed = np.empty(3)
    edd = np.empty(3)
    d = np.empty(3)
    dd = np.empty(3)
    ddd = np.empty(3)
    Ro = np.empty((3, 3))
    RB = np.empty((3, 3))
    Ed = np.empty((3, 3))
    om = np.empty(3)
    phi = np.empty(3)
    vL = np.empty(3)
    for k in range(z.shape[0]):
        s = (k0 + k) * h
        _eval(s, ang_axis, ang_amp, ang_w, ang_ph, e, ed, edd)
        _osc(e, ed, Ro, om)
        mat3mul(R_LT[k], Ro, RB)
        _eval(s, lin_axis, lin_amp, lin_w, lin_ph, d, dd, ddd)
        z_o[k] = z[k] + d[2]
        _mat_vec(R_LT[k], v_T[k], vL)
        for j in range(3):
            vL[j] += dd[j]
        _mat_t_vec(RB, vL, v_B_o[k])
        if horizontal:
            phi[0] = d[0]
            phi[1] = d[1]
            phi[2] = 0.0
            omg_EL_L_jit(R_EL[k], phi, z[k], om)
            expm_skew_jit(om, Ed)
            mat3mul(R_EL[k], Ed, R_EL_o[k])
            for a in range(3):
                for b in range(3):
                    R_LB_o[k, a, b] = (Ed[0, a] * RB[0, b] + Ed[1, a] * RB[1, b]
                                       + Ed[2, a] * RB[2, b])
        else:
            for a in range(3):
                for b in range(3):
                    R_EL_o[k, a, b] = R_EL[k, a, b]
                    R_LB_o[k, a, b] = RB[a, b]
        _mat_vec(R_LB_o[k], v_B_o[k], v_L_o[k])
