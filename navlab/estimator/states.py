"""Error-state layout, error dynamics F, G Q G^T, exact discretisation and the feedback operator.

Error-state definitions (true minus computed; docs/estimator.md derives everything below).
Computed navigation state: ``R_EL_c, z_c, R_LB_c, v_EB_L_c`` (navlab.estimator.naveq.NavState).

* ``dp`` (3, m, in L_c): position error ``R_EL_c^T (p_EB_E_true - p_EB_E_c)`` to first order:
  x/y horizontal metres along L_c x/y (north/east when the wander azimuth is 0), z = depth error.
  Non-singular: horizontally the true n-vector is ``n_c`` rotated by ``rho = [C dp_xy, 0]`` about
  L_c (``R_EL_true = R_EL_c exp([rho]x)``), with ``C`` the transport-rate matrix
  (``omg_EL_L = C v_EB_L_xy``).
* ``dv`` (3, m/s, in L_c): ``R_EL_c^T (v_EB_E_true - v_EB_E_c)``.
* ``eps`` (3, rad, in L_c): attitude error of B relative to E:
  ``R_EB_true = R_EL_c exp([eps]x) R_EL_c^T R_EB_c``.
* sensor biases: ``true bias - current bias estimate`` (first-order Markov each).

State order (sensor states only for the sensors present):
``dp(3) dv(3) eps(3) Domg_gyro_bias(3) Df_acc_bias(3) [Dp_posm_bias(2)] [Dz_depthm_bias(1)]
[Dv_DVL_bias(3)] [Dyaw_cmps_bias(1)]`` -- 22 states with every sensor.

Continuous error dynamics (E-frame mechanisation decomposed in L_c, docs/estimator.md section 2):
``dp_d  = -[omg_EL_L]x dp + dv``
``dv_d  = G_g dp - [f_IB_L]x eps - [2 omg_IE_L + omg_EL_L]x dv - R_LB (Df_acc_bias + w_acc)``
``eps_d = -[omg_IE_L + omg_EL_L]x eps - R_LB (Domg_gyro_bias + w_gyro)``
``b_d   = -b/T + w_b`` (``E[w_b^2] = 2 std^2 / T``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from navlab.core.kernels import (expm_skew_jit, normal_gravity_jit, omg_EL_L_jit, omg_IE_L_jit,
                            R2rotvec_jit)
from navlab.core.earth import WGS84_A, WGS84_E2, WGS84_F, WGS84_M, GAMMA_E, SOMIGLIANA_K

jit = numba.njit(cache=True)

AIDING_SENSORS = ("posm", "depthm", "DVL", "cmps")
#: bias name and dimension of each sensor, in state order
BIAS_NAMES = {"gyro": ("Domg_gyro_bias", 3), "acc": ("Df_acc_bias", 3),
              "posm": ("Dp_posm_bias", 2), "depthm": ("Dz_depthm_bias", 1),
              "DVL": ("Dv_DVL_bias", 3), "cmps": ("Dyaw_cmps_bias", 1)}
BIAS_UNITS = {"gyro": "rad/s", "acc": "m/s^2", "posm": "m", "depthm": "m", "DVL": "m/s",
              "cmps": "rad"}
NAV_STATE_NAMES = ("dp_L_x", "dp_L_y", "dz", "dv_L_x", "dv_L_y", "dv_L_z",
                   "eps_L_x", "eps_L_y", "eps_L_z")
NAV = slice(0, 9)
P = slice(0, 3)
V = slice(3, 6)
E = slice(6, 9)
BG = slice(9, 12)
BA = slice(12, 15)


@dataclass
class StateLayout:
    """Indices of the error states for a given set of aiding sensors (see module docstring)."""
    sensors: tuple = ()                       # aiding sensors present, in AIDING_SENSORS order
    n: int = 15
    slices: dict = field(default_factory=dict)   # bias group -> slice ('gyro', 'acc', 'posm', ...)
    names: tuple = ()

    @classmethod
    def for_sensors(cls, present) -> "StateLayout":
        """Layout with sensor bias states only for the aiding sensors in ``present``."""
        sensors = tuple(s for s in AIDING_SENSORS if s in present)
        slices = {"gyro": BG, "acc": BA}
        names = list(NAV_STATE_NAMES)
        for g in ("gyro", "acc"):
            names += [f"{BIAS_NAMES[g][0]}_{a}" for a in "xyz"]
        n = 15
        for s in sensors:
            name, d = BIAS_NAMES[s]
            slices[s] = slice(n, n + d)
            names += [name] if d == 1 else [f"{name}_{a}" for a in "xyz"[:d]]
            n += d
        return cls(sensors=sensors, n=n, slices=slices, names=tuple(names))

    @property
    def bias_groups(self) -> tuple:
        """('gyro', 'acc', *aiding sensors present), in state order."""
        return ("gyro", "acc") + self.sensors

    def offset(self, group: str) -> int:
        """First state index of a bias group, -1 if absent (for the numba kernels)."""
        return self.slices[group].start if group in self.slices else -1


# --- small dense helpers (numba) -------------------------------------------------------------
@jit
def _mm(A, B, out):
    """out = A B (BLAS through numba)."""
    out[:, :] = A @ B
    return out


@jit
def _mmt(A, B, out):
    """out = A B^T."""
    out[:, :] = A @ B.T
    return out


@jit
def sandwich(A, X, out, tmp):
    """out = A X A^T (symmetrised); tmp is scratch of the same shape."""
    tmp[:, :] = A @ X
    out[:, :] = tmp @ A.T
    n = out.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = s
            out[j, i] = s
    return out


@jit
def transport_matrix(R_EL, z, C):
    """C (2x2, 1/m): ``omg_EL_L_xy = C v_EB_L_xy`` (rad/s per m/s); also ``rho_xy = C dp_xy``.

    Built from the singular-free transport rate (navlab.core.kernels.omg_EL_L_jit), which is linear
    in the velocity.
    """
    e = np.zeros(3)
    w = np.zeros(3)
    for j in range(2):
        e[:] = 0.0
        e[j] = 1.0
        omg_EL_L_jit(R_EL, e, z, w)
        C[0, j] = w[0]
        C[1, j] = w[1]
    return C


@jit
def gravity_dz(sin2_lat, z):
    """d gamma / d z [1/s^2]: vertical gradient of normal gravity (TR8350.2 height series)."""
    h = -z
    gamma0 = GAMMA_E * (1.0 + SOMIGLIANA_K * sin2_lat) / math.sqrt(1.0 - WGS84_E2 * sin2_lat)
    return gamma0 * ((2.0 / WGS84_A) * (1.0 + WGS84_F + WGS84_M - 2.0 * WGS84_F * sin2_lat)
                     - 6.0 * h / (WGS84_A * WGS84_A))


@jit
def build_F_Q(R_EL, z, R_LB, v_L, f_L, pd_gyro, pd_acc, b_off, b_std, b_T, F, Q):
    """Fill the continuous error dynamics F and spectral density G Qc G^T = Q (module docstring).

    R_EL, z, v_L: linearisation point (computed state) of the position and velocity terms.
    R_LB: attitude B to L in the bias couplings ``-R_LB Db`` and the IMU noise ``R_LB Qc R_LB^T``:
    over a KF interval the time average of the computed attitude (not orthonormal).
    f_L (m/s^2, in L): specific force of ``-[f_L]x eps``: over a KF interval the time average of
    ``R_LB(t) f_IB_B(t)`` (the integral the navigation equations accumulate, naveq ``sums``),
    which is not the average body force rotated by an average attitude when the attitude
    changes within the interval (docs/estimator.md section 2).
    pd_gyro (rad/sqrt(s)), pd_acc (m/s^(3/2)): white-noise power densities (3,).
    b_off: first state index of the bias states (9); b_std, b_T: std and time constant of every
    bias state from b_off on (T = inf or <= 0: random constant).
    """
    n = F.shape[0]
    F[:, :] = 0.0
    Q[:, :] = 0.0
    wie = np.zeros(3)
    wel = np.zeros(3)
    omg_IE_L_jit(R_EL, wie)
    omg_EL_L_jit(R_EL, v_L, z, wel)
    # dp_d = -[wel]x dp + dv
    F[0, 1] = wel[2]
    F[0, 2] = -wel[1]
    F[1, 0] = -wel[2]
    F[1, 2] = wel[0]
    F[2, 0] = wel[1]
    F[2, 1] = -wel[0]
    for i in range(3):
        F[i, 3 + i] = 1.0
    # dv_d: gravity gradient
    sin2 = R_EL[0, 2] * R_EL[0, 2]
    gam = normal_gravity_jit(sin2, z)
    C = np.zeros((2, 2))
    transport_matrix(R_EL, z, C)
    # horizontal: dg_xy = gamma [rho_y, -rho_x], rho = C dp_xy
    F[3, 0] = gam * C[1, 0]
    F[3, 1] = gam * C[1, 1]
    F[4, 0] = -gam * C[0, 0]
    F[4, 1] = -gam * C[0, 1]
    F[5, 2] = gravity_dz(sin2, z)
    # -[f_L]x eps
    F[3, 7] = f_L[2]
    F[3, 8] = -f_L[1]
    F[4, 6] = -f_L[2]
    F[4, 8] = f_L[0]
    F[5, 6] = f_L[1]
    F[5, 7] = -f_L[0]
    # -[2 wie + wel]x dv
    a = 2.0 * wie + wel
    F[3, 4] = a[2]
    F[3, 5] = -a[1]
    F[4, 3] = -a[2]
    F[4, 5] = a[0]
    F[5, 3] = a[1]
    F[5, 4] = -a[0]
    # eps_d = -[wie + wel]x eps
    w = wie + wel
    F[6, 7] = w[2]
    F[6, 8] = -w[1]
    F[7, 6] = -w[2]
    F[7, 8] = w[0]
    F[8, 6] = w[1]
    F[8, 7] = -w[0]
    # bias couplings and IMU white noise (through -R_LB)
    for i in range(3):
        for j in range(3):
            F[3 + i, 12 + j] = -R_LB[i, j]
            F[6 + i, 9 + j] = -R_LB[i, j]
            qa = 0.0
            qg = 0.0
            for k in range(3):
                qa += R_LB[i, k] * R_LB[j, k] * pd_acc[k] * pd_acc[k]
                qg += R_LB[i, k] * R_LB[j, k] * pd_gyro[k] * pd_gyro[k]
            Q[3 + i, 3 + j] = qa
            Q[6 + i, 6 + j] = qg
    # first-order Markov biases
    for i in range(b_std.shape[0]):
        T = b_T[i]
        k = b_off + i
        if k >= n:
            break
        if T > 0.0 and T < 1e15:
            F[k, k] = -1.0 / T
            Q[k, k] = 2.0 * b_std[i] * b_std[i] / T
    return F, Q


@jit
def discretize(F, Q, dt, Phi, Qd):
    """Exact discretisation of ``x_d = F x + w``, ``E[w w^T] = Q delta``, over dt (Van Loan).

    ``Phi = expm(F dt)``, ``Qd = int_0^dt expm(F s) Q expm(F s)^T ds``, computed without the
    2n x 2n exponential: Taylor series over ``h = dt / 2^s`` (``Phi_h = sum (F h)^k/k!``,
    ``Qd_h = sum h^(k+1)/(k+1)! L^k(Q)``, ``L(X) = F X + X F^T``), summed until the terms are
    below round-off (and past the norm, so the tail is bounded geometrically), then ``s`` exact
    doublings ``Qd_2h = Phi_h Qd_h Phi_h^T + Qd_h``, ``Phi_2h = Phi_h^2``.  Equal to Van Loan's
    ``M = expm([[-F, Q], [0, F^T]] dt)``, ``Phi = M22^T``, ``Qd = Phi M12`` to ~1e-15 relative.
    The products with the sparse F (about a third of its entries are non-zero) run over F's
    non-zeros only (``(F h)^k = (F h) (F h)^(k-1)``, row-wise), without temporaries.
    """
    n = F.shape[0]
    norm = 0.0
    for j in range(n):
        s = 0.0
        for i in range(n):
            s += abs(F[i, j])
        norm = max(norm, s)
    norm *= dt
    s = 0
    while norm > 4.0:
        norm *= 0.5
        s += 1
    h = dt / (2.0 ** s)
    # F's non-zeros by row (CSR)
    ptr = np.zeros(n + 1, np.int64)
    col = np.empty(n * n, np.int64)
    val = np.empty(n * n)
    nz = 0
    for i in range(n):
        for j in range(n):
            if F[i, j] != 0.0:
                col[nz] = j
                val[nz] = F[i, j]
                nz += 1
        ptr[i + 1] = nz
    term = np.eye(n)
    nxt = np.empty((n, n))
    tmp = np.empty((n, n))
    Y = np.empty((n, n))
    X = Q.copy()
    for i in range(n):
        for j in range(n):
            Phi[i, j] = 1.0 if i == j else 0.0
            Qd[i, j] = Q[i, j] * h
    coef = h
    for k in range(1, 60):
        hk = h / k
        tmax = 0.0
        for i in range(n):               # term <- (F h / k) term;  Y = F X
            for c in range(n):
                nxt[i, c] = 0.0
                Y[i, c] = 0.0
            for p in range(ptr[i], ptr[i + 1]):
                f = val[p]
                r = col[p]
                a = f * hk
                for c in range(n):
                    nxt[i, c] += a * term[r, c]
                    Y[i, c] += f * X[r, c]
        for i in range(n):
            for c in range(n):
                t = nxt[i, c]
                term[i, c] = t
                Phi[i, c] += t
                tmax = max(tmax, abs(t))
        coef *= h / (k + 1)
        xmax = 0.0
        qdmax = 0.0
        for i in range(n):               # X <- F X + X F^T = Y + Y^T
            for j in range(n):
                v = Y[i, j] + Y[j, i]
                X[i, j] = v
                xmax = max(xmax, abs(v))
                q = Qd[i, j] + coef * v
                Qd[i, j] = q
                qdmax = max(qdmax, abs(q))
        qmax = xmax * coef
        # tail bounded by the last term times 1/(1 - norm/(k+2)) <= 2 once k + 2 >= 2 norm
        if k + 2 >= 2.0 * norm and tmax <= 1e-17 and qmax <= 1e-17 * max(qdmax, 1e-300):
            break
    for _ in range(s):
        sandwich(Phi, Qd, tmp, Y)
        for i in range(n):
            for j in range(n):
                Qd[i, j] += tmp[i, j]
        _mm(Phi, Phi, tmp)
        Phi[:, :] = tmp
    return Phi, Qd


# --- feedback operator and true errors ---------------------------------------------------------
@jit
def apply_error_jit(R_EL, z, R_LB, v_L, dx):
    """Correct one computed state in place with the error estimate dx[0:9] (true = computed + dx).

    ``R_EL <- R_EL exp([rho]x)``, ``rho = [C dp_xy, 0]``; ``z <- z + dz``;
    ``R_LB <- exp(-[rho]x) exp([eps]x) R_LB``; ``v_L <- exp(-[rho]x) (v_L + dv)``.
    z is a (1,) array.
    """
    C = np.zeros((2, 2))
    transport_matrix(R_EL, z[0], C)
    rho = np.zeros(3)
    rho[0] = C[0, 0] * dx[0] + C[0, 1] * dx[1]
    rho[1] = C[1, 0] * dx[0] + C[1, 1] * dx[1]
    Rr = np.empty((3, 3))
    expm_skew_jit(rho, Rr)
    Re = np.empty((3, 3))
    expm_skew_jit(dx[6:9].copy(), Re)
    newR = R_EL @ Rr
    R_EL[:, :] = newR
    z[0] += dx[2]
    M = Rr.T @ Re
    newB = M @ R_LB
    R_LB[:, :] = newB
    vv = Rr.T @ (v_L + dx[3:6])
    v_L[:] = vv


@jit
def apply_error_many(R_EL, z, R_LB, v_L, dx):
    """Vectorised :func:`apply_error_jit` over N epochs ((N,3,3), (N,), (N,3,3), (N,3), (N,>=9));
    returns corrected copies."""
    N = R_EL.shape[0]
    R1 = R_EL.copy()
    z1 = z.copy()
    B1 = R_LB.copy()
    v1 = v_L.copy()
    zz = np.zeros(1)
    for k in range(N):
        zz[0] = z1[k]
        Ra = R1[k].copy()
        Ba = B1[k].copy()
        va = v1[k].copy()
        apply_error_jit(Ra, zz, Ba, va, dx[k].copy())
        R1[k] = Ra
        B1[k] = Ba
        v1[k] = va
        z1[k] = zz[0]
    return R1, z1, B1, v1


@jit
def nav_error_many(R_EL_c, z_c, R_LB_c, v_L_c, n_E_t, z_t, R_EB_t, v_E_t):
    """True navigation error dx[0:9] (module docstring) of computed states against the truth.

    Truth: n-vector n_E_t (N,3), depth z_t (N,), attitude R_EB_t (N,3,3), velocity v_E_t (N,3)
    (v_EB_E).  Horizontal: exact inversion of ``n_t = R_EL_c exp([rho]x) (-e_z)``; the rest from
    the definitions.  Returns (N, 9).
    """
    N = R_EL_c.shape[0]
    out = np.zeros((N, 9))
    C = np.zeros((2, 2))
    r = np.zeros(3)
    for k in range(N):
        R = R_EL_c[k]
        dn = R.T @ n_E_t[k]
        s = math.sqrt(dn[0] * dn[0] + dn[1] * dn[1])
        th = math.atan2(s, -dn[2])
        f = th / s if s > 1e-300 else 1.0
        rx = f * dn[1]
        ry = -f * dn[0]
        transport_matrix(R, z_c[k], C)
        det = C[0, 0] * C[1, 1] - C[0, 1] * C[1, 0]
        out[k, 0] = (C[1, 1] * rx - C[0, 1] * ry) / det
        out[k, 1] = (-C[1, 0] * rx + C[0, 0] * ry) / det
        out[k, 2] = z_t[k] - z_c[k]
        R_EB_c = R @ R_LB_c[k]
        out[k, 3:6] = R.T @ (v_E_t[k] - R @ v_L_c[k])
        M = R.T @ R_EB_t[k] @ R_EB_c.T @ R
        R2rotvec_jit(M, r)
        out[k, 6:9] = r
    return out


def horizontal_dp_from_n(R_EL_c, z_c, n_E):
    """Horizontal position difference [m, L_c x/y] of n-vector n_E from the computed position.

    Non-singular (exact inversion of the horizontal rotation, module docstring); (N,3,3), (N,),
    (N,3) -> (N,2).
    """
    N = R_EL_c.shape[0]
    eye = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
    zero3 = np.zeros((N, 3))
    d = nav_error_many(R_EL_c, z_c, eye, zero3, n_E, z_c, eye, zero3)
    return d[:, 0:2]
