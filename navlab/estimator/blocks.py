"""State blocks: each owns its slice of the error state, its part of F and Q, and its reset.

The error state (docs/estimator.md) is a sequence of blocks (:mod:`navlab.estimator.layout` puts
them in order):

* :data:`NAV`: the navigation errors ``dp, dv, eps`` (9, :mod:`navlab.core.errorstate`), the
  strapdown error dynamics in L_c and the IMU white noise; reset into the navigation equations
  (``apply_error_jit``) every ``n_of_k_KF_per_reset`` steps;
* the IMU bias blocks (gyro, accelerometer; ``coupling`` ``rate``/``force``): ``-R_LB b`` in the
  attitude / velocity error rate;
* the IMU scale-factor blocks (``rate_sf``/``force_sf``, when estimator.ini switches them on):
  ``-R_LB diag(omg_IB_B) s`` / ``-R_LB diag(f_IB_B) s``, and the triad misalignment blocks
  (``rate_mis``/``force_mis``): ``-R_LB [omg_IB_B]x e`` / ``-R_LB [f_IB_B]x e``, each with the
  time average over the KF interval of the product (``LIN_R_W``, ``LIN_R_F``);
* every sensor's bias block (``coupling`` ``none``): seen only through the measurements' H.

Every state after the navigation block is a first-order Markov process (``b_d = -b/T + w_b``,
``E[w_b^2] = 2 std^2 / T``; ``T = inf`` or ``<= 0``: a random constant), its estimate is kept as a
total value (``b_hat``) and fed back at every step (``b_hat += x``, ``x = 0``).  A block whose
dynamics couple it to others (``coupled``: the navigation and IMU blocks) is discretised with the
others by the series of :func:`navlab.estimator.dynamics.discretize`; an uncoupled block exactly as
independent scalars.

The coupling terms are compiled functions of one signature, :data:`BLOCK_SIG`::

    fill(lin, par, o, F, Q)

with ``lin`` (:data:`LIN_N`,) the linearisation point packed at the ``LIN_*`` offsets below, ``par``
the block's parameters, ``o`` its first state index; they write their own entries of F and Q
(nothing else).  The filter calls them through a tuple of compiled functions, so a coupled block
(scale factors, a lever arm) is one more definition here and no change of the filter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numba import types

from navlab.core.earth import GAMMA_E, SOMIGLIANA_K, WGS84_A, WGS84_E2, WGS84_F, WGS84_M
from navlab.core.errorstate import transport_matrix
from navlab.core.kernels import normal_gravity_jit, omg_EL_L_jit, omg_IE_L_jit

__all__ = ["LIN_R_EL", "LIN_Z", "LIN_R_LB", "LIN_V", "LIN_F_L", "LIN_R_W", "LIN_R_F", "LIN_N",
           "BLOCK_SIG", "Block",
           "NAV", "COUPLINGS", "coupling_functions", "gravity_dz"]

#: offsets of the linearisation point ``lin`` of the F/Q functions: ``R_EL`` (row major) and
#: ``z`` [m] at the end of the interval, the time average of ``R_LB`` over it, the mean velocity
#: ``v_EB_L`` [m/s] and the time-average L-frame specific force [m/s^2]; the time averages of
#: ``R_LB[a, b] omg_IB_B[c]`` [rad/s] and ``R_LB[a, b] f_IB_B[c]`` [m/s^2] (index ``9 a + 3 b + c``;
#: filled only when the state has scale-factor or misalignment blocks, zero otherwise)
LIN_R_EL = 0
LIN_Z = 9
LIN_R_LB = 10
LIN_V = 19
LIN_F_L = 22
LIN_R_W = 25
LIN_R_F = 52
LIN_N = 79

_V = types.float64[::1]
_M = types.float64[:, ::1]
#: ``fill(lin, par, o, F, Q)`` (module docstring)
BLOCK_SIG = types.none(_V, _V, types.int64, _M, _M)

_njit = numba.njit(cache=True)


@_njit
def _neg_skew_block(F, r0, c0, a0, a1, a2):
    """``F[r0:r0+3, c0:c0+3] = -[a]x`` off its diagonal (the diagonal is left alone), for
    ``a = (a0, a1, a2)``: ``-[a]x e = e x a``."""
    F[r0, c0 + 1] = a2
    F[r0, c0 + 2] = -a1
    F[r0 + 1, c0] = -a2
    F[r0 + 1, c0 + 2] = a0
    F[r0 + 2, c0] = a1
    F[r0 + 2, c0 + 1] = -a0

@_njit
def gravity_dz(sin2_lat, z):
    """d gamma / d z [1/s^2]: vertical gradient of normal gravity (TR8350.2 height series)."""
    h = -z
    gamma0 = GAMMA_E * (1.0 + SOMIGLIANA_K * sin2_lat) / math.sqrt(1.0 - WGS84_E2 * sin2_lat)
    return gamma0 * ((2.0 / WGS84_A) * (1.0 + WGS84_F + WGS84_M - 2.0 * WGS84_F * sin2_lat)
                     - 6.0 * h / (WGS84_A * WGS84_A))


def _nav_fill(lin, par, o, F, Q):
    """The navigation block (docs/estimator.md section 2), ``par`` = pd_gyro (3) [rad/sqrt(s)],
    pd_acc (3) [m/s^(3/2)], pd_acc_per_speed (1, optional) [m/s^(3/2) per m/s]:

    ``dp_d  = -[omg_EL_L]x dp + dv``
    ``dv_d  = G_g dp - [f_IB_L]x eps - [2 omg_IE_L + omg_EL_L]x dv - R_LB w_acc``
    ``eps_d = -[omg_IE_L + omg_EL_L]x eps - R_LB w_gyro``
    with the IMU noise ``R_LB diag(pd^2) R_LB^T`` (R_LB the time average over the interval, not
    orthonormal; the accelerometer's ``pd_acc^2 + (pd_acc_per_speed |v_L|)^2`` on every axis,
    ``|v_L|`` the mean speed over the interval) and the L-frame specific force of ``-[f_L]x eps`` the time average of
    ``R_LB(t) f_IB_B(t)`` (the integral the navigation equations accumulate)."""
    R_EL = lin[LIN_R_EL:LIN_R_EL + 9].reshape((3, 3))
    z = lin[LIN_Z]
    R_LB = lin[LIN_R_LB:LIN_R_LB + 9].reshape((3, 3))
    v_L = lin[LIN_V:LIN_V + 3]
    f_L = lin[LIN_F_L:LIN_F_L + 3]
    wie = np.zeros(3)
    wel = np.zeros(3)
    omg_IE_L_jit(R_EL, wie)
    omg_EL_L_jit(R_EL, v_L, z, wel)
    _neg_skew_block(F, np.int64(0), np.int64(0), wel[0], wel[1], wel[2])  # dp_d = -[wel]x dp + dv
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
    _neg_skew_block(F, np.int64(3), np.int64(6), f_L[0], f_L[1], f_L[2])  # dv_d: -[f_L]x eps
    _neg_skew_block(F, np.int64(3), np.int64(3), 2.0 * wie[0] + wel[0], 2.0 * wie[1] + wel[1],
                    2.0 * wie[2] + wel[2])                          # -[2 wie + wel]x dv
    _neg_skew_block(F, np.int64(6), np.int64(6), wie[0] + wel[0], wie[1] + wel[1],
                    wie[2] + wel[2])                                # eps_d = -[wie + wel]x eps
    # IMU white noise (through -R_LB); the speed term only when switched on (bit-identical off)
    k_v = par[6] if par.size > 6 else 0.0
    s2 = k_v * k_v * (v_L[0] * v_L[0] + v_L[1] * v_L[1] + v_L[2] * v_L[2])
    for i in range(3):
        for j in range(3):
            qa = 0.0
            qg = 0.0
            qs = 0.0
            for k in range(3):
                qa += R_LB[i, k] * R_LB[j, k] * par[3 + k] * par[3 + k]
                qg += R_LB[i, k] * R_LB[j, k] * par[k] * par[k]
                qs += R_LB[i, k] * R_LB[j, k]
            if s2 > 0.0:
                qa += s2 * qs
            Q[3 + i, 3 + j] = qa
            Q[6 + i, 6 + j] = qg


def _rate_bias_fill(lin, par, o, F, Q):
    """A gyro bias block: ``eps_d += -R_LB b``."""
    R_LB = lin[LIN_R_LB:LIN_R_LB + 9].reshape((3, 3))
    for i in range(3):
        for j in range(3):
            F[6 + i, o + j] = -R_LB[i, j]


def _force_bias_fill(lin, par, o, F, Q):
    """An accelerometer bias block: ``dv_d += -R_LB b``."""
    R_LB = lin[LIN_R_LB:LIN_R_LB + 9].reshape((3, 3))
    for i in range(3):
        for j in range(3):
            F[3 + i, o + j] = -R_LB[i, j]


@_njit
def _diag_fill(lin, base, row, o, F):
    """``F[row + a, o + c] = -mean(R_LB[a, c] x_c)`` from the tensor at ``lin[base:]``: the
    coupling ``-R_LB diag(x) s`` of a scale-factor block (x the body rate or specific force)."""
    for a in range(3):
        for c in range(3):
            F[row + a, o + c] = -lin[base + 9 * a + 3 * c + c]


@_njit
def _skew_fill(lin, base, row, o, F):
    """``F[row:row+3, o:o+3] = -mean(R_LB [x]x)`` from the tensor at ``lin[base:]``
    (``T[a, b, c] = mean(R_LB[a, b] x_c)``): the coupling ``-R_LB [x]x e`` of a misalignment
    block.  ``(R [x]x)[a, :] = [T[a,1,2] - T[a,2,1], T[a,2,0] - T[a,0,2], T[a,0,1] - T[a,1,0]]``."""
    for a in range(3):
        t = base + 9 * a
        F[row + a, o + 0] = -(lin[t + 5] - lin[t + 7])
        F[row + a, o + 1] = -(lin[t + 6] - lin[t + 2])
        F[row + a, o + 2] = -(lin[t + 1] - lin[t + 3])


def _rate_sf_fill(lin, par, o, F, Q):
    """A gyro scale-factor block: ``eps_d += -R_LB diag(omg_IB_B) s`` (docs/estimator.md 2)."""
    _diag_fill(lin, np.int64(LIN_R_W), np.int64(6), o, F)


def _force_sf_fill(lin, par, o, F, Q):
    """An accelerometer scale-factor block: ``dv_d += -R_LB diag(f_IB_B) s``."""
    _diag_fill(lin, np.int64(LIN_R_F), np.int64(3), o, F)


def _rate_mis_fill(lin, par, o, F, Q):
    """A gyro triad misalignment block: ``eps_d += -R_LB [omg_IB_B]x e``."""
    _skew_fill(lin, np.int64(LIN_R_W), np.int64(6), o, F)


def _force_mis_fill(lin, par, o, F, Q):
    """An accelerometer triad misalignment block: ``dv_d += -R_LB [f_IB_B]x e``."""
    _skew_fill(lin, np.int64(LIN_R_F), np.int64(3), o, F)


#: coupling kind -> its fill function (the index is the kind's code in the compiled filter)
COUPLINGS = {"nav": _nav_fill, "rate": _rate_bias_fill, "force": _force_bias_fill,
             "rate_sf": _rate_sf_fill, "force_sf": _force_sf_fill,
             "rate_mis": _rate_mis_fill, "force_mis": _force_mis_fill}
_COMPILED: dict = {}


def coupling_functions(used=None) -> tuple:
    """The fill functions of :data:`COUPLINGS`, compiled with :data:`BLOCK_SIG` (numba, cached),
    in the order of the codes :attr:`Block.kind` refers to.  ``used``: the codes the state
    layout has (default all); the others are stood in for by the navigation block's function
    (same signature, never called: no block has their code), so that a run compiles only the
    fill functions of its own blocks and the tuple's type stays the same."""
    need = set(range(len(COUPLINGS))) if used is None else {int(k) for k in used if k >= 0}
    need.add(0)                                     # the navigation block: always there
    out = []
    for code, fn in enumerate(COUPLINGS.values()):
        if code not in need:
            fn = _nav_fill
        c = _COMPILED.get(fn)
        if c is None:
            c = _COMPILED[fn] = numba.njit(BLOCK_SIG, cache=True)(fn)
        out.append(c)
    return tuple(out)


@dataclass(frozen=True)
class Block:
    """One block of the error state.

    ``name``: ``nav`` or the bias group (``gyro``, ``acc``, a sensor); ``start``/``size``: its
    slice; ``names``: its states' names; ``unit``: SI unit of its states; ``coupling``: a key of
    :data:`COUPLINGS` or ``none``; ``bias``: the :class:`navlab.sensors.base.BiasModel` of a bias
    block (None for the navigation block).
    """

    name: str
    start: int
    size: int
    names: tuple[str, ...]
    unit: str
    coupling: str = "none"
    bias: object = None

    @property
    def stop(self) -> int:
        return self.start + self.size

    @property
    def slice(self) -> slice:
        return slice(self.start, self.stop)

    @property
    def coupled(self) -> bool:
        """Its dynamics couple it to other blocks (series discretisation)."""
        return self.coupling != "none"

    @property
    def kind(self) -> int:
        """Code of its fill function in :func:`coupling_functions`, -1 when it has none."""
        return list(COUPLINGS).index(self.coupling) if self.coupled else -1


NAV_STATE_NAMES = ("dp_L_x", "dp_L_y", "dz", "dv_L_x", "dv_L_y", "dv_L_z",
                   "eps_L_x", "eps_L_y", "eps_L_z")
#: the navigation block (always first)
NAV = Block("nav", 0, 9, NAV_STATE_NAMES, "", coupling="nav")
