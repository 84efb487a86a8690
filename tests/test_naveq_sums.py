"""The block integrals the navigation kernel returns for the error dynamics (naveq ``sums``):
the L-frame specific-force integral ``int R_LB(t) f_IB_B(t) dt`` and ``int R_LB(t) dt``,
against scipy quadrature of the closed-form attitude of a body turning at a constant rate.

Why it matters (docs/estimator.md section 2): the Kalman filter's F needs the L-frame specific
force averaged over the KF interval.  The block-mean body force rotated by the mean of the
start and end attitudes is wrong when the attitude changes within the interval (the guide's
pitch oscillation): it has a spurious horizontal part that made the yaw look observable.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad_vec
from scipy.spatial.transform import Rotation

from navlab.core.earth import OMEGA_IE
from navlab.estimator import naveq as nq

D = math.pi / 180.0


def _block(omega, f_B, T=1.0, h=0.01, lat=60 * D, rpy=(3 * D, -5 * D, 40 * D)):
    """Stationary start (v = 0) at lat, body turning at the constant rate omega (B, rad/s)
    relative to inertial space with the constant specific force f_B (B, m/s^2): the kernel's
    sums and the closed forms R_LB(t) = exp(-[w_IL t]x) R_LB0 exp([omega t]x)."""
    s = nq.init_nav_state(lat, 0.4, 0.3, 10.0, *rpy, np.zeros(3))
    R_LB0 = s.R_LB.copy()
    w_IL = s.R_EL.T @ np.array([OMEGA_IE, 0.0, 0.0])    # NavLab E: x is the Earth's axis
    n = int(round(T / h))
    tv = h * np.arange(1, n + 1)
    dtheta = np.tile(np.asarray(omega, float) * h, (n, 1))
    dv = np.tile(np.asarray(f_B, float) * h, (n, 1))
    sums = np.zeros(nq.N_SUMS)
    nq._nav_kernel(s.arrays(), nq.ImuArrays(tv, dtheta, dv), 0, n, 0.0, np.zeros(3), np.zeros(3),
                   nq.no_compensation(),
                   nq.no_record(), sums)

    def R_LB(t):
        return (Rotation.from_rotvec(-w_IL * t).as_matrix() @ R_LB0
                @ Rotation.from_rotvec(np.asarray(omega, float) * t).as_matrix())

    f_ref = quad_vec(lambda t: R_LB(t) @ f_B, 0.0, T, epsabs=1e-13, epsrel=1e-13)[0]
    R_ref = quad_vec(R_LB, 0.0, T, epsabs=1e-13, epsrel=1e-13)[0]
    return sums, f_ref, R_ref, R_LB0, s.R_LB


def test_L_frame_force_and_attitude_integrals_of_a_turning_body():
    """Pitching at 0.5 rad/s for 1 s (28.6 deg) with a tilted specific force: the kernel's
    integral of R_LB f_B equals the quadrature to 5e-7 m/s (the exact rotation term of the
    velocity update; what remains is the transport rate of the velocity reached, which the
    closed form leaves out: |f| a T^3 / (6 R) = 2.3e-7 m/s for a = 0.9 m/s^2), the
    trapezoid integral of R_LB to the trapezoid error h^2 omega^2 / 12 ~ 2e-6; the time sum is
    the interval.  The endpoint approximation is wrong by 0.016 m/s^2 horizontally here."""
    omega = np.array([0.0, 0.5, 0.0])
    f_B = np.array([1.0, 0.2, -9.8])
    sums, f_ref, R_ref, R0, R1 = _block(omega, f_B)
    assert abs(sums[nq.SUM_DT] - 1.0) < 1e-12
    np.testing.assert_allclose(sums[nq.SUM_U_L:nq.SUM_U_L + 3], f_ref, rtol=0, atol=5e-7)
    R_int = sums[nq.SUM_R_LB:nq.SUM_R_LB + 9].reshape(3, 3)
    np.testing.assert_allclose(R_int, R_ref, rtol=0, atol=3e-6)
    # the body-frame sums are the plain increments
    np.testing.assert_allclose(sums[nq.SUM_DV:nq.SUM_DV + 3], f_B * 1.0, rtol=1e-12)
    np.testing.assert_allclose(sums[nq.SUM_DTHETA:nq.SUM_DTHETA + 3], omega * 1.0, rtol=1e-12)
    # the former approximation (mean body force rotated by the endpoint-mean attitude) is
    # far outside these tolerances: the test can tell the two apart
    old = 0.5 * (R0 + R1) @ f_B
    assert np.linalg.norm(old - f_ref) > 1e4 * 5e-7
    assert np.linalg.norm(old[:2] - f_ref[:2]) > 0.01              # 0.016 m/s^2
