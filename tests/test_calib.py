"""navlab-calib and the DVL lever-arm block (docs/marine.md "Calibration (navlab-calib)")."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
from ini_helpers import set_keys

from navlab.core.errors import NavlabWarning
from navlab.core.rotation import rotvec2R, zyx2R
from navlab.estimator.calib import run_calib
from navlab.sensors.context import MAX_READS, NAV_N, NAV_OMG_B, NAV_R_EL, NAV_R_LB, NAV_V_L
from navlab.sensors.dvl import DVL


def _ctx(R_EL, R_LB, v_L, omg_B):
    c = np.zeros(NAV_N)
    c[NAV_R_EL:NAV_R_EL + 9] = R_EL.ravel()
    c[NAV_R_LB:NAV_R_LB + 9] = R_LB.ravel()
    c[NAV_V_L:NAV_V_L + 3] = v_L
    c[NAV_OMG_B:NAV_OMG_B + 3] = omg_B
    return c


def _h(model, ctx, b, offs, n, par):
    """The model's prediction h = val - zv at val = 0, and its H."""
    zv, H, R = np.zeros(3), np.zeros((3, n)), np.zeros((3, 3))
    model(ctx, np.zeros(4), np.full(4, 0.01), par, offs, b, zv, H, R, 0)
    return -zv, H


def test_dvl_lever_arm_H_matches_finite_differences():
    """H of the calibrated DVL model (bias, 3 scale factors, misalignment, lever arm) against
    central differences of its own prediction: the blocks additively, dv as v_L + dv, eps as
    R_LB -> exp([eps]x) R_LB (the convention of body_velocity_row)."""
    rng = np.random.default_rng(4)
    model = DVL.compiled_model()
    o_bias, o_sf, o_mis, o_lev = 9, 12, 15, 18
    n = 21
    offs = np.full(MAX_READS, -1, np.int64)
    offs[:4] = (o_bias, o_sf, o_mis, o_lev)
    b = np.zeros(n)
    b[o_bias:o_bias + 3] = [0.01, -0.02, 0.005]
    b[o_sf:o_sf + 3] = [0.004, -0.003, 0.002]
    b[o_mis:o_mis + 3] = np.radians([0.5, 0.3, 1.0])
    b[o_lev:o_lev + 3] = [-2.0, 0.1, 0.4]
    R_EL = zyx2R(0.3, -1.0, 0.2)
    R_LB = zyx2R(1.1, 0.05, -0.03)
    v_L = np.array([1.2, -0.8, 0.1])
    omg_B = np.array([0.02, -0.03, 0.15])
    par = np.zeros(8)
    par[0] = 3.0
    ctx = _ctx(R_EL, R_LB, v_L, omg_B)
    h0, H = _h(model, ctx, b, offs, n, par)
    Hfd = np.zeros((3, n))
    d = 1e-6
    for j in range(n):
        hs = []
        for s in (1.0, -1.0):
            if 3 <= j < 6:                     # dv
                dv = np.zeros(3); dv[j - 3] = s * d
                hs.append(_h(model, _ctx(R_EL, R_LB, v_L + dv, omg_B), b, offs, n, par)[0])
            elif 6 <= j < 9:                   # eps
                e = np.zeros(3); e[j - 6] = s * d
                hs.append(_h(model, _ctx(R_EL, rotvec2R(e) @ R_LB, v_L, omg_B), b, offs, n,
                             par)[0])
            elif j >= 9:
                bb = b.copy(); bb[j] += s * d
                hs.append(_h(model, ctx, bb, offs, n, par)[0])
            else:
                hs.append(h0)
        Hfd[:, j] = (hs[0] - hs[1]) / (2 * d)
    np.testing.assert_allclose(H[:, 3:], Hfd[:, 3:], rtol=1e-6, atol=1e-9)
    # the lever arm's own columns are D S [omg_EB_B]x, not zero, and its eps terms are there
    assert np.abs(H[:, o_lev:o_lev + 3]).max() > 0.1
    offs2 = offs.copy(); offs2[3] = -1
    _, H2 = _h(model, ctx, b, offs2, n, par)
    assert np.abs(H[:, 6:9] - H2[:, 6:9]).max() > 0           # Earth-rate term of the lever


def test_dvl_calibration_columns_at_the_given_velocity(tmp_path):
    """``par[1] = 1``: the scale-factor and misalignment columns are those of the model at a
    state whose body velocity is ``val[3:6]`` (the lever-arm term added), z and every other
    column those at the prior; the linearisation file is checked (missing: the key named;
    wrong row count: the file named)."""
    from navlab.core.errors import ConfigError, DataFileError
    from navlab.core.workdir import Workdir
    from navlab.sensors.configs import load_estimator_config
    from navlab.sensors.dvl import read_calib_velocity
    model = DVL.compiled_model()
    o_bias, o_sf, o_mis, o_lev, n = 9, 12, 13, 16, 19
    offs = np.full(MAX_READS, -1, np.int64)
    offs[:4] = (o_bias, o_sf, o_mis, o_lev)
    b = np.zeros(n)
    b[o_sf] = 0.004
    b[o_mis:o_mis + 3] = np.radians([0.5, 0.3, 1.0])
    b[o_lev:o_lev + 3] = [-2.0, 0.1, 0.4]
    R_EL, R_LB = zyx2R(0.3, -1.0, 0.2), zyx2R(1.1, 0.05, -0.03)
    v_L, v_lin = np.array([1.2, -0.8, 0.1]), np.array([1.5, 0.2, -0.05])
    omg = np.array([0.02, -0.03, 0.15])
    par = np.zeros(8)
    par[0] = 1.0

    def rows(ctx, val, par):
        zv, H, R = np.zeros(3), np.zeros((3, n)), np.zeros((3, 3))
        model(ctx, val, np.full(6, 0.01), par, offs, b, zv, H, R, 0)
        return zv, H
    val = np.r_[1.0, -0.5, 0.2, v_lin]
    z0, H0 = rows(_ctx(R_EL, R_LB, v_L, omg), val, par)
    par1 = par.copy()
    par1[1] = 1.0
    z1, H1 = rows(_ctx(R_EL, R_LB, v_L, omg), val, par1)
    _, Hr = rows(_ctx(R_EL, R_LB, R_LB @ v_lin, omg), val, par)
    cal = np.r_[o_sf, np.arange(o_mis, o_mis + 3)]
    other = np.setdiff1d(np.arange(n), cal)
    np.testing.assert_array_equal(z1, z0)
    np.testing.assert_array_equal(H1[:, other], H0[:, other])
    np.testing.assert_allclose(H1[:, cal], Hr[:, cal], rtol=0, atol=1e-12)
    assert np.abs(H1[:, cal] - H0[:, cal]).max() > 0.1
    # the file: missing, wrong shape, right
    from navlab.templates import new_workdir
    wd = tmp_path / "w"
    new_workdir("sim", wd)
    set_keys(wd / "estimator.ini", DVL_calib_lin_from_file=1)
    cfg = load_estimator_config(wd)
    with pytest.raises(ConfigError, match="DVL_calib_lin_from_file"):
        read_calib_velocity(Workdir.open(wd), 4, cfg)
    np.savetxt(wd / "DVL_calib_velocity.txt", np.ones((3, 3)))
    with pytest.raises(DataFileError, match="expected 4 rows"):
        read_calib_velocity(Workdir.open(wd), 4, cfg)
    np.savetxt(wd / "DVL_calib_velocity.txt", np.ones((4, 3)))
    np.testing.assert_array_equal(DVL.linearisation_values(cfg, Workdir.open(wd), np.zeros(4)),
                                  np.ones((4, 3)))


def test_dvl_model_without_calibration_blocks_is_the_guides():
    """Every calibration block absent: z = v_m - b - R_BL v_L exactly, H as body_velocity_row."""
    model = DVL.compiled_model()
    offs = np.full(MAX_READS, -1, np.int64)
    offs[0] = 9
    b = np.zeros(12); b[9:12] = [0.01, 0.02, -0.03]
    R_LB = zyx2R(0.4, 0.1, 0.2)
    v_L = np.array([1.0, 2.0, 0.5])
    ctx = _ctx(np.eye(3), R_LB, v_L, np.array([0.1, 0.2, 0.3]))
    h, H = _h(model, ctx, b, offs, 12, np.zeros(8))
    np.testing.assert_allclose(h, R_LB.T @ v_L + b[9:12], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(H[:, 9:12], np.eye(3))


# ------------------------------------------ simulate, calibrate, write, re-import, calibrate ----
KNOWN_DEG = (0.5, 0.3, 1.0)


@pytest.mark.slow
def test_calibrate_write_reimport_leaves_no_misalignment(tmp_path):
    """A simulated AUV whose DVL has scale factor 1.005 and misalignment (0.5, 0.3, 1.0) deg
    beyond what preproc.ini compensates (tests/csv_helpers.py, through the CSV import): the
    observable components come out within 3 std of the truth with its sign; --write composes
    them with preproc.ini's DVL_*_deg; after the re-import the residual estimates are within
    3 std of zero.  The user's estimator.ini and results store
    are not touched (the run is in navlab-calib/)."""
    from csv_helpers import make_csv_run

    from navlab.cli import main_calib
    from navlab.core.ini import read_ini
    from navlab.preproc.run import run_preproc
    dvl = {**{f"std_Dv_DVL_sf_{a}": 0.0 for a in "xyz"}, **{f"DVL_sf_known_{a}": 0.005
                                                          for a in "xyz"},
           **{f"DVL_misalign_known_deg_{a}": m for a, m in zip("xyz", KNOWN_DEG)},
           **{f"std_Dv_DVL_bias_{a}": 3e-4 for a in "xyz"}}
    posm = dict(std_Dp_posm_bias_x=0.0, std_Dp_posm_bias_y=0.0)
    sim, raw, real, wd, info = make_csv_run(tmp_path, stop=150.0, h_imu=0.02,
                                            sim_keys={"DVL_sim.ini": dvl, "posm_sim.ini": posm})
    set_keys(wd / "estimator.ini", DVL_sf_components=1, std_Dp_posm_bias_x=0.01,
             std_Dp_posm_bias_y=0.01, **{f"std_Dv_DVL_bias_{a}": 3e-4 for a in "xyz"})
    run_preproc(wd, import_format="csv", batch=True, quiet=True)
    ini_before = (wd / "estimator.ini").read_bytes()
    pp_before = read_ini(wd / "preproc.ini").entries
    # a straight run without sideways velocity leaves the roll misalignment at its prior
    with pytest.warns(NavlabWarning, match="DVL_misalign x: not observable"):
        r1 = run_calib(wd, ("DVL_sf", "DVL_misalign"), plot=False, quiet=True)
    truth = np.array([0.005, *np.radians(KNOWN_DEG)])
    obs = np.array([v.observable for v in r1.values])
    x1 = np.array([v.value for v in r1.values])
    s1 = np.array([v.std for v in r1.values])
    assert obs[0] and obs[3]                   # scale factor and yaw seen on this run
    assert np.all(np.abs(x1 - truth)[obs] < 3 * s1[obs])
    assert (wd / "estimator.ini").read_bytes() == ini_before
    assert not (wd / "data" / "results" / "est").exists()
    assert (wd / "navlab-calib" / "data" / "results" / "est").is_dir()
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main_calib(["-C", str(wd), "--blocks", "DVL_sf,DVL_misalign", "--write",
                           "--save", str(tmp_path / "conv.png"), "-q"]) == 0
    assert (tmp_path / "conv.png").stat().st_size > 1000
    assert (wd / "preproc.ini.bak").is_file()
    pp = read_ini(wd / "preproc.ini").entries
    assert float(pp["DVL_sf_x"].value) == pytest.approx(x1[0], rel=1e-4)
    # composition: R_BS(new) = exp([e]x) R_BS(old); yaw: old 1.0 deg + about e_z
    assert float(pp["DVL_yaw_deg"].value) == pytest.approx(
        float(pp_before["DVL_yaw_deg"].value) + np.degrees(x1[3]), abs=0.05)
    run_preproc(wd, import_format="csv", batch=True, quiet=True)
    with pytest.warns(NavlabWarning, match="DVL_misalign x: not observable"):
        r2 = run_calib(wd, ("DVL_sf", "DVL_misalign"), plot=False, quiet=True)
    x2 = np.array([v.value for v in r2.values])
    s2 = np.array([v.std for v in r2.values])
    assert np.all(np.abs(x2)[obs] < 3 * s2[obs])
    # a sign or composition error would leave about twice the truth: well-determined
    # components (std < truth / 4) are down to below half of it
    sharp = obs & (s1 < 0.25 * np.abs(truth))
    assert sharp.sum() >= 2
    assert np.all(np.abs(x2)[sharp] < 0.5 * np.abs(truth)[sharp])


def test_compensate_DVL_divides_the_scale_factor_before_the_rotation():
    """preproc's DVL compensation with DVL_sf: R_BS diag(1 + sf)^-1 v_S - omg x l, and no
    change at all (bit for bit) with sf zero."""
    from navlab.preproc.leverarms import compensate_DVL
    rng = np.random.default_rng(2)
    v_B = rng.normal(size=(5, 3))
    R_BS = zyx2R(0.02, -0.01, 0.005)
    sf = np.array([0.004, -0.002, 0.001])
    omg, l = rng.normal(size=(5, 3)) * 0.1, np.array([-2.0, 0.1, 0.3])
    v_S = (v_B + np.cross(omg, l)) @ R_BS * (1 + sf)           # what the DVL reports
    np.testing.assert_allclose(compensate_DVL(v_S, R_BS, omg, l, sf), v_B, atol=1e-14)
    np.testing.assert_array_equal(compensate_DVL(v_S, R_BS, omg, l, np.zeros(3)),
                                  compensate_DVL(v_S, R_BS, omg, l))


def test_calib_user_errors_are_one_line(tmp_path, capsys):
    """Unknown block, --write without preproc.ini, a navlab-calib/ folder that is not ours:
    one line on stderr, exit 2, nothing run."""
    from navlab.cli import main_calib
    from navlab.templates import new_workdir
    wd = tmp_path / "w"
    new_workdir("sim", wd)                          # a simulation: no preproc.ini
    assert main_calib(["-C", str(wd), "--blocks", "DVL_sf,DVL_nonsense", "-q"]) == 2
    err = capsys.readouterr().err
    assert "DVL_nonsense" in err and "DVL_lever" in err and len(err.strip().splitlines()) == 1
    assert main_calib(["-C", str(wd), "--write", "-q"]) == 2
    assert "preproc.ini" in capsys.readouterr().err
    (wd / "navlab-calib").mkdir()
    (wd / "navlab-calib" / "mine.txt").write_text("keep me")
    assert main_calib(["-C", str(wd), "-q"]) == 2
    assert "not made by navlab-calib" in capsys.readouterr().err
    assert (wd / "navlab-calib" / "mine.txt").read_text() == "keep me"


def test_preproc_lines_compose_with_what_preproc_applied():
    """Lever arm adds, misalignment R_BS(new) = exp([e]x) R_BS(old), scale factors multiply;
    an unobservable component is left at preproc.ini's value (misalignment: 0 in e)."""
    from navlab.core.rotation import R2zyx
    from navlab.estimator.calib import CalibValue, preproc_lines
    V = lambda g, a, x, ok=True: CalibValue(g, a, x, 0.1, 1.0, "-", 1.0, ok)
    cur = {"p_Bref_BDVL_Bx": -3.0, "p_Bref_BDVL_By": 0.1, "p_Bref_BDVL_Bz": 0.4,
           "DVL_roll_deg": 0.5, "DVL_pitch_deg": -0.3, "DVL_yaw_deg": 1.0,
           "DVL_sf_x": 0.001, "DVL_sf_y": 0.001, "DVL_sf_z": 0.001}
    e = np.radians([0.2, -0.1, 0.3])
    vals = [V("DVL_lever", "x", 0.5), V("DVL_lever", "y", -0.2), V("DVL_lever", "z", 9.0, False),
            V("DVL_misalign", "x", e[0], False), V("DVL_misalign", "y", e[1]),
            V("DVL_misalign", "z", e[2]), V("DVL_sf", "common", 0.004)]
    out = preproc_lines(vals, cur)
    np.testing.assert_allclose([out[f"p_Bref_BDVL_B{a}"] for a in "xyz"], [-2.5, -0.1, 0.4],
                               atol=1e-15)
    R = rotvec2R(np.array([0.0, e[1], e[2]])) @ zyx2R(*np.radians([1.0, -0.3, 0.5]))
    yaw, pitch, roll = np.degrees(R2zyx(R))
    np.testing.assert_allclose([out["DVL_roll_deg"], out["DVL_pitch_deg"], out["DVL_yaw_deg"]],
                               [roll, pitch, yaw], atol=1e-12)
    for a in "xyz":
        assert out[f"DVL_sf_{a}"] == pytest.approx(1.001 * 1.004 - 1.0, abs=1e-15)
    assert preproc_lines([V("DVL_sf", "common", 0.004, False)], cur) == {}


# ------------------------------------------ the scale factor is not biased by the iteration ----
_LAWN = '''import math


def trajrate(t, h):
    n = int(t // 360.0)
    r = math.radians(3.0) * (1.0 if n % 2 == 0 else -1.0) if t - 360.0 * n >= 300.0 else 0.0
    ay = 0.3 * 2 * math.pi / 720.0 * math.cos(2 * math.pi * t / 720.0)
    az = 0.15 * 2 * math.pi / 300.0 * math.cos(2 * math.pi * t / 300.0)
    return (0.0, 0.0, r), (0.0, ay, az)
'''


def _lawn_mission(wd, seed, dvl_keys: dict, perfect_imu: bool = False,
                  init_from_posm: bool = False, before_sim=None):
    """15 min of the lawn-mower (_LAWN) at 0.1 s with DVL_sim.ini's ``dvl_keys``, position fixes
    every 60 s (1 m white, no bias) and the estimator told so (a 1 cm posm bias, one common
    scale factor); ``perfect_imu``: no simulated IMU error; ``init_from_posm``: the initial
    position from the first fix; ``before_sim(wd)``: more ini changes before the simulation."""
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    new_workdir("sim", wd)
    (wd / "trajrate.py").write_text(_LAWN)
    set_keys(wd / "simulator.ini", sim_stoptime=900.0, random_seed=seed,
             skip_simulation_plot=1, h=0.1, yaw_deg=0.0)
    if perfect_imu:
        set_keys(wd / "IMU_sim.ini", **{f"{p}_{a}": 0.0 for a in "xyz" for p in (
            "pd_mn_gyro", "std_Domg_gyro_bias", "std_Domg_gyro_sf", "pd_mn_acc",
            "std_Df_acc_bias", "std_Df_acc_sf")})
    set_keys(wd / "DVL_sim.ini", **dvl_keys)
    set_keys(wd / "posm_sim.ini", h_posm=60.0, std_w_posm_dp_x=1.0, std_w_posm_dp_y=1.0,
             std_Dp_posm_bias_x=0.0, std_Dp_posm_bias_y=0.0)
    set_keys(wd / "estimator.ini", skip_estimation_plot=1, make_smoothed_estimates=1,
             yaw_deg=0.0, std_w_posm_dp_x=1.0, std_w_posm_dp_y=1.0, std_Dp_posm_bias_x=0.01,
             std_Dp_posm_bias_y=0.01, DVL_sf_components=1)
    if init_from_posm:
        set_keys(wd / "cov_matrix.ini", posm_was_used_for_init=1)
    if before_sim is not None:
        before_sim(wd)
    run_simulator(wd, quiet=True, plot=False)


def _sf_mission(wd, seed):
    """15 min of benchmarks/bench_calib.py's lawn mower: DVL scale factor 1.005 (no other DVL
    error but its white noise), a perfect IMU, position fixes every 60 s."""
    _lawn_mission(wd, seed, {**{f"std_Dv_DVL_sf_{a}": 0.0 for a in "xyz"},
                             **{f"std_Dv_DVL_bias_{a}": 0.0 for a in "xyz"},
                             **{f"DVL_sf_known_{a}": 0.005 for a in "xyz"}}, perfect_imu=True)


@pytest.mark.slow
def test_scale_factor_unbiased_by_the_iterated_update(tmp_path):
    """The DVL scale factor over 3 seeds of a 15-min mission: the mean error within 0.8 of its
    smoothed std (the prior's shrinkage towards 0 is 0.1 std).  Linearised at the iterated
    posterior, H's scale-factor column (the velocity) already leans towards the measurement's
    own noise and the Gauss-Newton step drove the factor up (mean +1.11 std on these seeds;
    -0.47 with the prior's rows, navlab-calib's first pass; +0.16 after its second pass, the
    columns at the first pass's smoothed velocity; docs/estimator.md section 4)."""
    z = []
    for seed in (1, 2, 3):
        wd = tmp_path / f"m{seed}"
        _sf_mission(wd, 1000 + seed)
        r = run_calib(wd, ("DVL_sf",), plot=False, quiet=True)
        (v,) = r.values
        z.append((v.value - 0.005) / v.std)
    assert abs(np.mean(z)) < 0.8, z


# ------------------------------ the scale factor is not biased by the prior's linearisation ----
def _bench_mission(wd, seed):
    """15 min of benchmarks/bench_calib.py's mission with every error of the template
    simulated as the estimator models it: scale factor 1.005, misalignment (0.5, 0.3, 1.0) deg,
    position fixes every 60 s (1 m)."""
    known = {f"DVL_misalign_known_deg_{a}": m for a, m in zip("xyz", KNOWN_DEG)}
    _lawn_mission(wd, seed, {**{f"std_Dv_DVL_sf_{a}": 0.0 for a in "xyz"},
                             **{f"DVL_sf_known_{a}": 0.005 for a in "xyz"}, **known},
                  init_from_posm=True)


@pytest.mark.slow
def test_calibration_matches_the_filter_linearised_at_the_true_velocity(tmp_path):
    """navlab-calib's estimates against an independent reference: the same filter with the DVL's
    scale-factor and misalignment columns taken at the simulated true velocity (a linear
    Kalman filter in those states, unbiased; its other columns and the innovations as navlab's).
    The extended filter (first pass, columns at the prior velocity, whose error the innovation
    contains) is 0.5 std low on this seed (-1 std on average over 1 h missions,
    docs/marine.md); the second pass (columns at the first pass's smoothed velocity) is within
    0.1 std of the reference in every component."""
    from navlab.core.ini import update_values
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    wd = tmp_path / "m"
    _bench_mission(wd, 1001)
    r = run_calib(wd, ("DVL_sf", "DVL_misalign"), plot=False, quiet=True)
    assert r.first_pass and (r.scratch / "DVL_calib_velocity.txt").is_file()
    sim = load_results(wd, "sim")
    t = np.asarray(sim["t"])
    tv = np.asarray(sim["DVL_tv"])
    v_true = np.asarray(sim["v_EB_B"])[np.searchsorted(t, tv - 1e-9)]
    np.savetxt(r.scratch / "DVL_calib_velocity.txt", v_true, fmt="%.17g")
    update_values(r.scratch / "estimator.ini", {"DVL_calib_lin_from_file": "1"}, backup=False)
    run_estimator(r.scratch, quiet=True, plot=False)
    res = load_results(r.scratch)
    ref = np.r_[np.asarray(res["sav_Dv_DVL_sf_smooth"]).reshape(-1)[-1],
                np.asarray(res["sav_DVL_misalign_smooth"])[-1]]
    std = np.array([v.std for v in r.values])
    z2 = (np.array([v.value for v in r.values]) - ref) / std
    z1 = (np.array([v.value for v in r.first_pass]) - ref) / std
    assert np.all(np.abs(z2) < 0.1), z2
    assert z1[0] < -0.4, z1                     # what the extended filter alone gives


# ------------------------- the misalignment about y is the DVL z channel's exact estimate ----
def _gls_misalign_y(tv, v_x, y, std_b, T, std_w, std_prior):
    """Exact linear estimate (and std) of ``e_y`` from ``y = v_x e_y + b + w``, ``b`` a
    stationary first-order Markov process (std_b, T), ``w`` white (std_w), prior std_prior:
    generalised least squares with the full covariance ``std_b^2 exp(-|dt|/T) + std_w^2 I``."""
    C = std_b ** 2 * np.exp(-np.abs(tv[:, None] - tv[None, :]) / T) + std_w ** 2 * np.eye(len(tv))
    L = np.linalg.cholesky(C)
    h, r = np.linalg.solve(L, v_x), np.linalg.solve(L, y)
    info = h @ h + std_prior ** -2
    return (h @ r) / info, info ** -0.5


@pytest.mark.slow
@pytest.mark.parametrize("T_est", [800.0, 200.0])
def test_misalignment_y_is_the_exact_estimate_of_the_dvl_z_channel(tmp_path, T_est):
    """The pitch misalignment shows in the DVL's z row as ``e_y v_x``, a constant at the
    mission's 2 m/s, which only the DVL's Markov z bias (3 mm/s, T 800 s) mimics: navlab-calib's
    smoothed e_y and std against the exact estimate from that channel alone, fed the
    simulator's own bias and white-noise series of the seed (written here without navlab's
    filter code).  With the estimator's model the simulator's: the std within 10 % and the
    errors within 0.3 reference std of each other (measured: std ratio 1.044, errors 0.06 std
    apart on this seed).  With the estimator's bias time constant 200 s instead (a model that is
    not the simulator's) the claimed std is 26 % too small (ratio 0.74): the check sees it.  benchmarks/bench_calib.py makes the same
    comparison per seed (docs/marine.md: over its 20 seeds the reference itself is at RMS
    error/std 1.58, an unlucky block of seeds)."""
    from navlab.core.results import load_results
    from navlab.sensors.configs import load_simulator_configs
    from navlab.sensors.dvl import DVL
    wd = tmp_path / "m"
    _bench_mission(wd, 1001)
    set_keys(wd / "estimator.ini", **{f"T_Dv_DVL_bias_{a}": T_est for a in "xyz"})
    r = run_calib(wd, ("DVL_sf", "DVL_misalign"), plot=False, quiet=True)
    (v,) = [v for v in r.values if (v.group, v.axis) == ("DVL_misalign", "y")]
    sim = load_results(wd, "sim")
    t, tv = np.asarray(sim["t"]), np.asarray(sim["DVL_tv"])
    v_x = np.asarray(sim["v_EB_B"])[np.searchsorted(t, tv - 1e-9), 0]
    y = np.asarray(sim["sav_Dv_DVL_bias"])[:, 2] + np.asarray(sim["sav_w_DVL"])[:, 2]
    std_w, std_b, T = (a[2] for a in DVL.sim_model(load_simulator_configs(wd).DVL, None))
    err, std = _gls_misalign_y(tv, v_x, y, std_b, T, std_w, np.radians(1.0))
    e_true = float(np.asarray(sim["DVL_misalign"])[1])
    if T_est == 800.0:
        assert 0.9 < v.std / std < 1.1, (v.std, std)
        assert abs((v.value - e_true) - err) < 0.3 * std, (v.value - e_true, err, std)
    else:
        assert v.std / std < 0.8, (v.std, std)
