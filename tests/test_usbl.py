"""USBL position fixes from a surface vessel (navlab/sensors/usbl.py): the model against posm's
(same z and H, R growing with the slant range), the reader's horizontal distance against FFI's
nvector package and its file:line errors, and a short simulated DVL + depth + compass + USBL run
(fixes 200 m off the vessel at 500 m depth): consistent innovations, horizontal error within 3
claimed std."""

from __future__ import annotations

import math
import shutil

import nvector as nv
import numpy as np
import pytest

from navlab.core.errors import DataFileError
from navlab.core.nvector import lat_long2n_E, n_E_and_wa2R_EL
from navlab.sensors.context import NAV_N, NAV_R_EL, NAV_Z
from navlab.sensors.posm import POSM
from navlab.sensors.usbl import USBL

R_EE = nv.E_rotation("E")


def _rows(model, ctx, val, sw, par, o=9):
    zv, H, R = np.zeros(2), np.zeros((2, 11)), np.zeros((2, 2))
    b = np.zeros(11)
    b[9:11] = [0.2, -0.1]
    offs = np.array([o, -1, -1, -1], dtype=np.int64)   # its own bias block only
    assert model(ctx, val, sw, par, offs, b, zv, H, R, 0) == 2
    return zv, H, R


def test_model_is_posm_with_a_slant_range_std():
    R_EL = np.ascontiguousarray(n_E_and_wa2R_EL(lat_long2n_E(math.radians(60.0),
                                                             math.radians(10.0)), 0.3))
    ctx = np.zeros(NAV_N)
    ctx[NAV_R_EL:NAV_R_EL + 9] = R_EL.reshape(-1)
    ctx[NAV_Z] = 400.0
    n_m = np.asarray(lat_long2n_E(math.radians(60.0001), math.radians(10.0002)), float)
    sw = np.array([0.5, 0.5, 0.0, 0.0])
    zp, Hp, _ = _rows(POSM.compiled_model(), ctx, np.array([*n_m, 0.0]), sw, np.zeros(8))
    par = np.zeros(8)
    par[:2] = [0.003, 3.0]
    zu, Hu, Ru = _rows(USBL.compiled_model(), ctx, np.array([*n_m, 300.0]), sw, par)
    assert np.array_equal(zp, zu) and np.array_equal(Hp, Hu)
    s = math.hypot(300.0, 400.0 - 3.0)
    assert np.allclose(np.diag(Ru), (0.5 + 0.003 * s) ** 2, rtol=1e-14)
    assert Ru[0, 1] == 0.0


def test_reader_distance_matches_ffi_nvector(tmp_path):
    rng = np.random.default_rng(2)
    lat_f, lon_f = np.radians(rng.uniform(-70, 70, 6)), np.radians(rng.uniform(-179, 179, 6))
    lat_v = lat_f + rng.uniform(-3e-5, 3e-5, 6)
    lon_v = lon_f + rng.uniform(-3e-5, 3e-5, 6)
    n_f = np.asarray(lat_long2n_E(lat_f, lon_f), float)
    out = USBL.read_values(np.column_stack([n_f, lat_v, lon_v]), tmp_path / "x.txt")
    assert out.shape == (6, 4) and np.allclose(out[:, :3], n_f, atol=1e-15)
    ref = nv.n_EA_E_and_n_EB_E2p_AB_N(nv.lat_lon2n_E(lat_v, lon_v, R_EE), n_f.T, 0, 0,
                                      R_Ee=R_EE)
    assert np.allclose(out[:, 3], np.hypot(ref[0], ref[1]), rtol=0, atol=1e-6)
    bad = np.column_stack([n_f, lat_v, lon_v])
    bad[3, 0] += 1e-3
    with pytest.raises(DataFileError) as e:
        USBL.read_values(bad, tmp_path / "x.txt")
    assert e.value.line == 4 and "n-vector" in str(e.value)
    deg = np.column_stack([n_f, np.degrees(lat_v), lon_v])
    deg[:, 3] = 60.0
    with pytest.raises(DataFileError) as e:
        USBL.read_values(deg, tmp_path / "x.txt")
    assert e.value.line == 1 and "degrees" in str(e.value)


def test_simulated_usbl_run_is_consistent(tmp_path):
    from test_lbl import _TRAJ, _set
    from navlab.core.results import load_results
    from navlab.core.trueerrors import run_errors
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    wd = tmp_path / "usbl"
    new_workdir("sim", wd)
    (wd / "trajrate.py").write_text(_TRAJ)
    _set(wd / "simulator.ini", USBL_available=1, posm_available=0, sim_stoptime=300,
         yaw_deg=30, z=500, random_seed=5)
    _set(wd / "USBL_sim.ini", USBL_vessel_north_m=200, USBL_dropout_prob=0.1, h_USBL=2)
    _set(wd / "estimator.ini", yaw_deg=30, z=500, std_w_USBL_m=0.5, std_w_USBL_rel=0.003,
         std_Dp_USBL_bias_x=0.3, std_Dp_USBL_bias_y=0.3, innov_gate_USBL_pct=99.99)
    run_simulator(wd, quiet=True, plot=False)
    sim = load_results(wd, store="sim")
    s = np.asarray(sim["rho_USBL_true"])
    assert np.all(np.abs(s - math.hypot(200.0, 497.0)) < 20.0)   # vessel 200 m north, 3 m deep
    assert 120 <= s.size <= 145                                   # 151 epochs less ~10 %
    est = run_estimator(wd, quiet=True, plot=False)
    rms = est.summary["innovation_rms_standardized"]["USBL"]
    assert all(0.8 < x < 1.2 for x in rms), rms
    for src in ("KF_u", "smooth"):
        r = run_errors(wd, src)
        assert np.mean(r.abs_err["h"] <= 3.0 * r.std["h"]) >= 0.99, src
    shutil.rmtree(wd / "data" / "results")
