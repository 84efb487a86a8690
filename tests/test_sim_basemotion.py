"""The simulator's base motion (navlab/simulator/basemotion.py, docs/alignment.md "Base motion in the simulator"):
off = the run as before; on = the true attitude and depth are the keys' sinusoids (analytic),
the true increments integrate (navlab's strapdown) to the true motion, pieces change nothing."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navlab.core.errors import ConfigError
from navlab.estimator import naveq as nq
from navlab.simulator import trajectory as T
from navlab.simulator.basemotion import BaseMotion, base_motion_from_config
from navlab.simulator.moored import MOORED_VESSEL, moored_workdir
from navlab.simulator.run import run_simulator

D = math.pi / 180.0
Z3 = np.zeros(3)
MOTION_KEYS = ("base_", "vib_")


def motion(seed=7, **keys):
    """A BaseMotion from simulator.ini keys (the others at their defaults)."""
    cfg = SimpleNamespace(sim_starttime=0.0, **keys)
    return base_motion_from_config(cfg, seed)


def at_rest(lat=60.0, yaw=30.0, z=5.0, v=(0.0, 0.0, 0.0), wa=0.3):
    return T.InitialState(lat=lat * D, lon=10 * D, wa=wa, z=z, roll=0.0, pitch=0.0,
                          yaw_north=yaw * D, v_EB_B=v)


def simulate(init, m, T_end, h, w=None):
    t = T.time_grid(0.0, T_end, h)
    n = len(t) - 1
    w = np.zeros((n, 3)) if w is None else w(t[:-1] + 0.5 * h)
    return T.simulate_trajectory(init, t, w, np.zeros((n, 3)), motion=m)


def strapdown_errors(truth, h_imu):
    """Max attitude [rad], horizontal position [m], velocity [m/s] errors of the strapdown
    (navlab.estimator.naveq) of the true increments, started from the true initial state."""
    tv, dth, dv = T.imu_increments(truth, h_imu)
    m = int(round(h_imu / truth.h))
    s = nq.init_nav_state(truth.lat[0], truth.lon[0], truth.wa[0], truth.z[0], truth.roll[0],
                          truth.pitch[0], truth.yaw_north[0], truth.v_EB_B[0])
    att, hor, vel = 0.0, 0.0, 0.0
    block = int(round(1.0 / h_imu))
    for k in range(0, len(tv), block):
        k1 = min(k + block, len(tv))
        nq.propagate(s, dth, dv, tv, k, k1, Z3, Z3)
        j = k1 * m
        dR = truth.R_LB[j].T @ np.asarray(s.R_LB)
        att = max(att, np.max(np.abs([dR[2, 1], dR[0, 2], dR[1, 0]])))
        n_c, n_t = -np.asarray(s.R_EL)[:, 2], truth.n_EB_E[j]
        hor = max(hor, 6.4e6 * np.linalg.norm(np.cross(n_c, n_t)))
        vel = max(vel, np.max(np.abs(np.asarray(s.v_EB_L) - truth.v_EB_L[j])))
    return att, hor, vel


def test_keys_off_is_no_motion_and_the_run_is_unchanged(tmp_path):
    off = {k: 0.0 for k in ("base_roll_amplitude_deg", "base_heave_amplitude_m",
                            "vib_std_rate_deg_s", "vib_std_acc_vertical")}
    assert motion(**off) is None and motion() is None
    a = moored_workdir(tmp_path / "a", duration_s=20.0, h=0.05, motion={})
    b = moored_workdir(tmp_path / "b", duration_s=20.0, h=0.05, motion={})
    ini = b / "simulator.ini"       # b: a simulator.ini of before (no base-motion key at all)
    ini.write_text("".join(line for line in ini.read_text().splitlines(True)
                           if not line.startswith(MOTION_KEYS)))
    assert "base_" not in ini.read_text()
    for d in (a, b):
        run_simulator(d, quiet=True)
    for name in ("true_attitude.txt", "true_position.txt", "true_velocity.txt",
                 "sav_delta_theta_gyro_m.txt", "sav_delta_v_acc_m.txt"):
        assert (a / "data" / name).read_bytes() == (b / "data" / name).read_bytes(), name


def test_simulated_attitude_and_heave_are_the_keys_sinusoids():
    """Level trajectory at rest: R_NB = Rz(yaw0 + e_yaw) Ry(e_pitch) Rx(e_roll) exactly, so the
    true roll/pitch/yaw are the sinusoids of the keys (and their means the trajectory's)."""
    keys = dict(base_roll_amplitude_deg=5.0, base_roll_period_s=8.0, base_roll_phase_deg=30.0,
                base_pitch_amplitude_deg=2.0, base_pitch_period_s=6.0,
                base_yaw_amplitude_deg=1.0, base_yaw_period_s=20.0, base_yaw_phase_deg=-90.0,
                base_heave_amplitude_m=0.5, base_heave_period_s=7.0, base_heave_phase_deg=45.0)
    tr = simulate(at_rest(yaw=30.0, z=5.0), motion(**keys), 840.0, 0.05)
    t = tr.t
    sin = lambda A, P, ph: A * np.sin(2 * np.pi * t / P + ph * D)  # noqa: E731
    assert np.max(np.abs(tr.roll - sin(5 * D, 8.0, 30.0))) < 1e-12
    assert np.max(np.abs(tr.pitch - sin(2 * D, 6.0, 0.0))) < 1e-12
    dyaw = np.angle(np.exp(1j * (tr.yaw_north - 30 * D - sin(1 * D, 20.0, -90.0))))
    assert np.max(np.abs(dyaw)) < 1e-12
    assert np.max(np.abs(tr.z - 5.0 - sin(0.5, 7.0, 45.0))) < 1e-9
    w_h = 2 * np.pi / 7.0
    assert np.max(np.abs(tr.v_EB_L[:, 2] - 0.5 * w_h * np.cos(w_h * t + 45 * D))) < 1e-9
    assert np.max(np.abs(tr.v_EB_L[:, :2])) < 1e-12
    # 840 s = whole periods of all four: the means are the trajectory's
    for x, mean in ((tr.roll, 0.0), (tr.pitch, 0.0), (tr.yaw_north, 30 * D), (tr.z, 5.0)):
        assert abs(np.mean(x[:-1]) - mean) < 1e-12 + 1e-9 * (x is tr.z)
    assert np.ptp(tr.roll) == pytest.approx(10 * D, rel=1e-3)   # sampled at h = 0.05 s


def test_moored_vessel_strapdown_reproduces_the_truth():
    """The documented moored vessel (+ its random phases) at 60 deg: navlab's strapdown of the
    true 100 Hz increments stays on the true attitude / position / velocity."""
    m = motion(**MOORED_VESSEL)
    tr = simulate(at_rest(), m, 120.0, 0.01)
    assert np.ptp(tr.roll) > 9.9 * D and np.ptp(tr.z) > 0.99
    att, hor, vel = strapdown_errors(tr, 0.01)
    # measured 2.0e-10 rad, 2.8e-6 m, 5.1e-8 m/s (at rest without base motion: 1.6e-13 rad,
    # 0 m, 1.8e-10 m/s): the strapdown's own truncation for the oscillation, which falls as
    # h_IMU^3 (ratios 8.0 / 8.1 at 20, 10, 5, 2.5 ms), so the truth is consistent to below it
    assert att < 1e-9 and hor < 2e-5 and vel < 3e-7, (att, hor, vel)
    att2, _, vel2 = strapdown_errors(simulate(at_rest(), m, 120.0, 0.005), 0.005)
    assert att2 < att / 6.0 and vel2 < vel / 6.0


def test_manoeuvring_trajectory_with_base_motion_strapdown():
    """A 180 deg turn at 3 deg/s with a 2 deg pitch oscillation at 2 m/s (test_naveq_sim's
    manoeuvres) under the moored vessel's motion: the strapdown errors are those of the
    manoeuvre alone (its rates jump at every simulator step: O(h_sim^2), ratio 4 per halving),
    measured 2.4e-9 rad, 2.3e-5 m, 6.2e-7 m/s with or without the base motion."""
    from test_naveq_sim import manoeuvres
    m = motion(**MOORED_VESSEL)
    errs = []
    for h_sim in (0.005, 0.0025):
        tr = simulate(at_rest(v=(2.0, 0.0, 0.0)), m, 60.0, h_sim,
                      w=lambda tm: manoeuvres(tm + 100.0)[0])
        errs.append(strapdown_errors(tr, 2 * h_sim))
    assert np.ptp(np.unwrap(tr.yaw_north)) > 3.1 and np.ptp(tr.pitch) > 7.9 * D
    for e1, e2 in zip(*errs):
        assert 3.0 < e1 / e2 < 5.0, errs
    assert errs[0][0] < 5e-9 and errs[0][1] < 5e-5 and errs[0][2] < 1.3e-6, errs


def test_vibration_strapdown_error_vanishes_with_the_imu_step():
    """Moored vessel + 1-10 Hz angular and linear vibration while moving at 2 m/s: the strapdown
    of the true increments differs from the truth only by its own coning/sculling truncation,
    which falls at least as h_IMU^2 (measured ~h^3): the truth is consistent to below it."""
    keys = dict(MOORED_VESSEL, vib_std_rate_deg_s=0.5, vib_std_acc_horizontal=0.2,
                vib_std_acc_vertical=0.2, vib_freq_low_Hz=1.0, vib_freq_high_Hz=10.0,
                vib_components=8)
    m = motion(**keys)
    assert m.horizontal and m.substeps(0.01) == 4
    errs = [strapdown_errors(simulate(at_rest(v=(2.0, 0.0, 0.0)), m, 30.0, h), h)
            for h in (0.01, 0.005)]
    for e1, e2 in zip(*errs):
        assert e2 < e1 / 4.0, errs
    assert errs[1][0] < 2e-9 and errs[1][1] < 1e-5 and errs[1][2] < 2e-7, errs


def test_vibration_has_the_keys_std_and_band():
    m = motion(vib_std_rate_deg_s=0.3, vib_std_acc_vertical=0.5, vib_freq_low_Hz=2.0,
               vib_freq_high_Hz=20.0, vib_components=16)
    assert len(m.ang_amp) == 48 and len(m.lin_amp) == 16 and np.all(m.lin_axis == 2)
    f = np.concatenate([m.ang_w, m.lin_w]) / (2 * np.pi)
    assert np.all((f >= 2.0) & (f <= 20.0))
    t = np.arange(0.0, 400.0, 0.002)
    _, rate = m.euler(t)
    _, _, acc = m.displacement(t)
    assert np.sqrt(np.mean(rate ** 2, axis=0)) == pytest.approx([0.3 * D] * 3, rel=0.03)
    assert np.sqrt(np.mean(acc[:, 2] ** 2)) == pytest.approx(0.5, rel=0.03)
    assert np.all(acc[:, :2] == 0)


def test_random_phases_come_from_the_seed_only_and_leave_the_imu_errors(tmp_path):
    keys = dict(MOORED_VESSEL)
    a, b, c = motion(3, **keys), motion(3, **keys), motion(4, **keys)
    assert np.array_equal(a.ang_phase, b.ang_phase) and not np.array_equal(a.ang_phase,
                                                                          c.ang_phase)
    fixed = motion(3, **dict(keys, base_random_phase=0, base_roll_phase_deg=90.0))
    assert fixed.ang_phase[0] == pytest.approx(np.pi / 2) and fixed.ang_phase[1] == 0.0
    runs = []
    for name, mo in (("static", {}), ("moored", keys)):
        runs.append(run_simulator(moored_workdir(tmp_path / name, duration_s=10.0, h=0.05,
                                                 seed=5, motion=mo), quiet=True))
    e0, e1 = (r.sensors["IMU"].errors for r in runs)
    assert np.array_equal(e0.sav_Domg_gyro_bias, e1.sav_Domg_gyro_bias)
    assert np.array_equal(e0.Domg_gyro_sf, e1.Domg_gyro_sf)


def test_vibration_band_is_checked(tmp_path):
    d = moored_workdir(tmp_path, duration_s=5.0, h=0.05,
                       motion=dict(vib_std_rate_deg_s=0.1, vib_freq_low_Hz=10.0))
    ini = d / "simulator.ini"
    ini.write_text(ini.read_text().replace("vib_freq_high_Hz            = 30",
                                           "vib_freq_high_Hz = 10"))
    with pytest.raises(ConfigError, match="vib_freq_high_Hz = 10 Hz must be above") as exc:
        run_simulator(d, quiet=True)
    assert str(exc.value).startswith(str(ini))


def _pieces(init, m, n, h, cuts):
    """The run of n steps integrated in pieces ending at ``cuts`` (+ n)."""
    R_EL0, z0, R_LB0, v0 = T.initial_frames(init)
    carry = T.TrajectoryCarry(R_EL0, z0, R_LB0, v0, 0)
    out, a = [], 0
    for b in sorted(set(cuts) | {n}):
        if b <= a:
            continue
        t = h * np.arange(a, b + 1, dtype=float)
        out.append(T.integrate_piece(carry, t, np.zeros((b - a, 3)), np.zeros((b - a, 3)), n, h,
                                     motion=m))
        a = b
    return out


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(amp=st.lists(st.floats(0.0, 30.0), min_size=4, max_size=4),
       per=st.lists(st.floats(0.5, 60.0), min_size=4, max_size=4),
       vib=st.floats(0.0, 2.0), f_hi=st.floats(1.0, 80.0),
       cuts=st.lists(st.integers(1, 199), max_size=4), seed=st.integers(0, 2 ** 31))
def test_any_motion_is_finite_and_pieces_change_nothing(amp, per, vib, f_hi, cuts, seed):
    keys = {f"base_{n}_amplitude_{'m' if n == 'heave' else 'deg'}": a
            for n, a in zip(("roll", "pitch", "yaw", "heave"), amp)}
    keys.update({f"base_{n}_period_s": p for n, p in zip(("roll", "pitch", "yaw", "heave"), per)})
    keys.update(base_random_phase=1, vib_std_rate_deg_s=vib, vib_std_acc_horizontal=vib,
                vib_std_acc_vertical=vib, vib_freq_low_Hz=0.5, vib_freq_high_Hz=f_hi,
                vib_components=3)
    m = motion(seed, **keys)
    if m is None:
        return
    init, n, h = at_rest(v=(1.0, 0.5, 0.0)), 200, 0.02
    whole = _pieces(init, m, n, h, [])[0]
    parts = _pieces(init, m, n, h, cuts)
    for f in ("R_EL", "R_LB", "z", "v_EB_B", "v_EB_L", "roll", "yaw_north"):
        w = getattr(whole, f)
        assert np.all(np.isfinite(w)), f
        joined = np.concatenate([getattr(p, f)[:-1] for p in parts] + [getattr(parts[-1], f)[-1:]])
        assert np.array_equal(joined, w), f
    for f in ("delta_theta", "delta_v"):
        joined = np.concatenate([getattr(p, f) for p in parts])
        assert np.array_equal(joined, getattr(whole, f)), f
    assert np.all(np.isfinite(whole.delta_theta)) and np.all(np.isfinite(whole.delta_v))


def test_base_motion_is_a_frozen_dataclass():
    m = motion(base_heave_amplitude_m=1.0)
    assert isinstance(m, BaseMotion) and not m.horizontal and len(m.ang_amp) == 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.t0 = 1.0


def test_body_rate_is_the_derivative_of_the_oscillation_scipy():
    """omg_TB_B from the Euler rates against scipy's rotations differentiated numerically:
    [omg]x = R_osc^T dR_osc/dt, R_osc = Rotation.from_euler('ZYX', [yaw, pitch, roll])."""
    from scipy.spatial.transform import Rotation
    m = motion(base_roll_amplitude_deg=25.0, base_roll_period_s=3.0, base_pitch_amplitude_deg=40.0,
               base_pitch_period_s=5.0, base_yaw_amplitude_deg=60.0, base_yaw_period_s=4.0,
               base_random_phase=1)
    t = np.linspace(0.0, 10.0, 41)
    dt = 1e-5

    def R(tt):
        e, _ = m.euler(tt)
        return Rotation.from_euler("ZYX", e[:, ::-1]).as_matrix()
    Rdot = (R(t + dt) - R(t - dt)) / (2 * dt)
    W = np.einsum("nji,njk->nik", R(t), Rdot)
    omg_ref = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=-1)
    # at rest on the equator, wander azimuth 0: R_LB = R_NB = R_osc, omg_IE_N = [OMEGA, 0, 0]
    tr = simulate(at_rest(lat=0.0, yaw=0.0, z=0.0, wa=0.0), m, 10.0, 0.002)
    assert np.max(np.abs(tr.R_LB[::125] - R(t))) < 1e-12
    e, ed = m.euler(t)
    cr, sr, cp, sp = np.cos(e[:, 0]), np.sin(e[:, 0]), np.cos(e[:, 1]), np.sin(e[:, 1])
    omg = np.stack([ed[:, 0] - ed[:, 2] * sp, ed[:, 1] * cr + ed[:, 2] * cp * sr,
                    -ed[:, 1] * sr + ed[:, 2] * cp * cr], axis=-1)
    assert np.max(np.abs(omg - omg_ref)) < 1e-8
    # the kernel's increments minus the Earth rate seen in B: the integral of this rate
    dth = tr.delta_theta.reshape(40, 125, 3).sum(axis=1)
    tm = np.linspace(0.0, 10.0, 40 * 1000 + 1)
    Rm = R(tm)
    e_m, ed_m = m.euler(tm)
    c0, s0, c1, s1 = np.cos(e_m[:, 0]), np.sin(e_m[:, 0]), np.cos(e_m[:, 1]), np.sin(e_m[:, 1])
    om_m = np.stack([ed_m[:, 0] - ed_m[:, 2] * s1, ed_m[:, 1] * c0 + ed_m[:, 2] * c1 * s0,
                     -ed_m[:, 1] * s0 + ed_m[:, 2] * c1 * c0], axis=-1)
    from navlab.core.earth import OMEGA_IE
    om_m += OMEGA_IE * Rm[:, 0, :]              # omg_IE_B = R_LB^T [OMEGA, 0, 0] (L = N here)
    from scipy.integrate import simpson
    ref_dth = np.array([simpson(om_m[i * 1000:(i + 1) * 1000 + 1],
                                x=tm[i * 1000:(i + 1) * 1000 + 1], axis=0) for i in range(40)])
    assert np.max(np.abs(dth - ref_dth)) < 1e-11


def test_heave_specific_force_is_analytic_at_the_equator():
    """Heave alone at rest on the equator, B = N (level, yaw 0):
    f_IB_B = [0, -2 OMEGA z', z'' - gamma(z)]
    (Coriolis of the vertical velocity; gamma: WGS-84 normal gravity at the true depth)."""
    from navlab.core.earth import OMEGA_IE, normal_gravity
    x, wq = np.polynomial.legendre.leggauss(12)
    A, P, ph = 0.5, 7.0, 0.3
    m = motion(base_heave_amplitude_m=A, base_heave_period_s=P, base_heave_phase_deg=ph / D)
    tr = simulate(at_rest(lat=0.0, yaw=0.0, z=2.0), m, 20.0, 0.1)
    w = 2 * np.pi / P
    z = lambda t: 2.0 + A * np.sin(w * t + ph)             # noqa: E731
    zd = lambda t: A * w * np.cos(w * t + ph)              # noqa: E731
    for k in (0, 37, 123, 199):
        t0, t1 = tr.t[k], tr.t[k + 1]
        tq = 0.5 * (t0 + t1) + 0.5 * (t1 - t0) * x
        g = 0.5 * (t1 - t0) * np.sum(wq * normal_gravity(0.0, z(tq)))
        assert tr.delta_v[k, 2] == pytest.approx(zd(t1) - zd(t0) - g, abs=1e-12)
        assert tr.delta_v[k, 1] == pytest.approx(-2 * OMEGA_IE * (z(t1) - z(t0)), abs=1e-15)
        assert abs(tr.delta_v[k, 0]) < 1e-15
        assert tr.delta_theta[k] == pytest.approx([OMEGA_IE * 0.1, 0.0, 0.0], abs=1e-18)


def test_navlab_sim_in_pieces_gives_the_same_files(tmp_path):
    """The moored vessel with a vibration through run_simulator: pieces of 277 steps
    (max_memory_MB = 2) write the same bytes as one piece."""
    mo = dict(MOORED_VESSEL, vib_std_rate_deg_s=0.1, vib_std_acc_vertical=0.1,
              vib_components=4)
    runs = [moored_workdir(tmp_path / str(mb), duration_s=20.0, h=0.01, seed=11, motion=mo,
                           simulator={"max_memory_MB": mb}) for mb in (1000.0, 2.0)]
    for d in runs:
        run_simulator(d, quiet=True)
    from navlab.simulator.stream import piece_steps
    assert piece_steps(2.0, 1) == 277                 # 2000 steps: 8 pieces
    for name in ("true_attitude.txt", "true_position.txt", "true_velocity.txt",
                 "sav_delta_theta_gyro_m.txt", "sav_delta_v_acc_m.txt"):
        assert (runs[0] / "data" / name).read_bytes() == (runs[1] / "data" / name).read_bytes()


def test_heaving_at_the_surface_is_not_leaving_the_water(tmp_path):
    from navlab.core.errors import NavlabWarning
    from navlab.simulator.checks import warn_above_surface
    d = moored_workdir(tmp_path, duration_s=10.0, h=0.05,
                       motion={"base_heave_amplitude_m": 0.5, "base_heave_period_s": 7.0})
    r = run_simulator(d, quiet=True)
    assert r.truth.z[0] == 0.0 and np.min(r.truth.z) < -0.49
    with pytest.warns(NavlabWarning, match="leaves the water"):
        warn_above_surface(r.truth.t, r.truth.z)            # the true depth alone would warn
    assert "leaves the water" not in (d / "simulator_log.txt").read_text()
