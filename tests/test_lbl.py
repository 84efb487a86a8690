"""LBL acoustic ranges (navlab/sensors/lbl.py): the model's H against finite differences of the
predicted range through the feedback operator, the Earth-fixed position against FFI's nvector
package, the transponder file's parser (damaged lines: file:line errors), the travel-time
reader, and a short simulated LBL + depth + compass run (no DVL, no position fixes): horizontal
error within 3 claimed std, every wild range rejected by the innovation gate."""

from __future__ import annotations

import math
import re

import nvector as nv
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navlab.core.errors import DataFileError, NavlabError
from navlab.core.errorstate import apply_error_jit
from navlab.core.nvector import lat_long2n_E, n_E_and_wa2R_EL
from navlab.core.rotation import zyx2R
from navlab.sensors.context import NAV_N, NAV_R_EL, NAV_R_LB, NAV_V_L, NAV_Z
from navlab.sensors.lbl import LBL, p_EB_E_jit, read_transponders

LAT0, LON0 = 60.0, 10.0


def _ctx(R_EL, z, R_LB, v_L):
    c = np.zeros(NAV_N)
    c[NAV_R_EL:NAV_R_EL + 9] = R_EL.reshape(-1)
    c[NAV_Z] = z
    c[NAV_R_LB:NAV_R_LB + 9] = R_LB.reshape(-1)
    c[NAV_V_L:NAV_V_L + 3] = v_L
    return c


def _run_model(ctx, val, par, n=12, o=9, b=None):
    zv, H, R = np.zeros(1), np.zeros((1, n)), np.zeros((1, 1))
    sw = np.array([0.1, 0, 0, 0])
    b = np.zeros(n) if b is None else b
    offs = np.array([o, -1, -1, -1], dtype=np.int64)   # its own bias block only
    rows = LBL.compiled_model()(ctx, val, sw, par, offs, b, zv, H, R, 0)
    return rows, zv[0], H[0], R[0, 0]


@pytest.mark.parametrize("wa_deg", [0.0, 37.0])
def test_H_row_is_the_derivative_of_the_predicted_range(wa_deg):
    """-d zv / d dx (zv = rho_m - rho(corrected state)) equals H for dp_L, eps_L; H[bias] = 1."""
    R_EL = np.ascontiguousarray(n_E_and_wa2R_EL(lat_long2n_E(math.radians(LAT0),
                                                             math.radians(LON0)),
                                                math.radians(wa_deg)))
    R_LB = np.ascontiguousarray(zyx2R(0.7, 0.1, -0.2))
    z, v_L = 40.0, np.array([1.5, -0.4, 0.1])
    p_T = np.empty(3)
    R_EL_T = np.ascontiguousarray(n_E_and_wa2R_EL(lat_long2n_E(math.radians(LAT0 + 0.003),
                                                               math.radians(LON0 - 0.004)), 0.0))
    p_EB_E_jit(R_EL_T, 150.0, p_T)
    par = np.array([2e-4, 1.2, -0.3, 0.8, 0, 0, 0, 0])
    val = np.array([*p_T, 500.0])
    rows, z0, H, R = _run_model(_ctx(R_EL, z, R_LB, v_L), val, par)
    assert rows == 1
    assert R == pytest.approx((0.1 + 2e-4 * 500.0) ** 2)
    assert H[9] == 1.0
    for i in (0, 1, 2, 6, 7, 8):
        d = 1e-3 if i < 3 else 1e-6
        fd = []
        for s in (1.0, -1.0):
            Rel, zz, Rlb, vl = R_EL.copy(), np.array([z]), R_LB.copy(), v_L.copy()
            dx = np.zeros(9)
            dx[i] = s * d
            apply_error_jit(Rel, zz, Rlb, vl, dx)
            fd.append(_run_model(_ctx(Rel, zz[0], Rlb, vl), val, par)[1])
        deriv = -(fd[0] - fd[1]) / (2 * d)
        assert deriv == pytest.approx(H[i], abs=1e-6), (i, deriv, H[i])
    assert np.all(H[3:6] == 0.0)
    # the bias enters with +1: zv = rho_m - rho - b
    b = np.zeros(12)
    b[9] = 0.3
    assert _run_model(_ctx(R_EL, z, R_LB, v_L), val, par, b=b)[1] == pytest.approx(z0 - 0.3)


def test_earth_fixed_position_matches_ffi_nvector():
    """p_EB_E_jit (the model's compiled Gade eq. 22) against nvector.n_EB_E2p_EB_E."""
    R_Ee = nv.E_rotation("E")
    rng = np.random.default_rng(3)
    for _ in range(20):
        lat, lon = rng.uniform(-89, 89), rng.uniform(-180, 180)
        z, wa = rng.uniform(-100, 5000), rng.uniform(-3, 3)
        n = lat_long2n_E(math.radians(lat), math.radians(lon))
        R_EL = np.ascontiguousarray(n_E_and_wa2R_EL(n, wa))
        ref = nv.n_EB_E2p_EB_E(np.asarray(n).reshape(3, 1), depth=z, R_Ee=R_Ee).ravel()
        got = p_EB_E_jit(R_EL, z, np.empty(3))
        assert np.allclose(got, ref, rtol=0, atol=1e-6)


def _write_transponders(path, rows, extra=()):
    lines = ["% LBL transponders: number lat lon depth"]
    lines += [f"{n} {la:.9f} {lo:.9f} {d:g}" for n, la, lo, d in rows]
    lines += list(extra)
    path.write_text("\n".join(lines) + "\n")


_GOOD = [(1, 60.0, 10.0, 150.0), (2, 60.01, 10.0, 150.0), (7, 60.0, 10.02, 149.5)]


def test_transponder_file_is_read(tmp_path):
    p = tmp_path / "LBL_transponders.txt"
    _write_transponders(p, _GOOD, ["", "  % a comment", "9, 60.005, 10.01, 151 % trailing"])
    tr = read_transponders(p)
    assert list(tr.number) == [1, 2, 7, 9]
    assert list(tr.line) == [2, 3, 4, 7]
    ref = nv.n_EB_E2p_EB_E(nv.lat_lon2n_E(np.radians(60.01), np.radians(10.0),
                                          nv.E_rotation("E")), depth=150.0,
                           R_Ee=nv.E_rotation("E")).ravel()
    assert np.allclose(tr.p_E[1], ref, atol=1e-6)
    assert list(tr.index([7, 1, 9])) == [2, 0, 3]
    with pytest.raises(DataFileError) as e:
        tr.index([1, 3], path=tmp_path / "data" / "x.txt")
    assert e.value.line == 2 and "transponder number 3" in str(e.value)


_DAMAGE = {
    "missing field": lambda n: f"{n} 60.0 10.0",
    "extra field": lambda n: f"{n} 60.0 10.0 150 3",
    "not a number": lambda n: f"{n} 60.0 ten 150",
    "nan": lambda n: f"{n} nan 10.0 150",
    "number zero": lambda n: "0 60.0 10.0 150",
    "fractional number": lambda n: f"{n}.5 60.0 10.0 150",
    "duplicate": lambda n: "1 60.0 10.0 150",
    "latitude": lambda n: f"{n} 91.0 10.0 150",
    "longitude": lambda n: f"{n} 60.0 400.0 150",
    "depth": lambda n: f"{n} 60.0 10.0 20000",
}


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-80, 80), st.floats(-179, 179), st.floats(-5, 6000)),
                min_size=1, max_size=6),
       st.sampled_from(sorted(_DAMAGE)), st.integers(0, 6), st.integers(0, 2))
def test_damaged_transponder_line_names_file_and_line(tmp_path_factory, rows, kind, where,
                                                      comments):
    path = tmp_path_factory.mktemp("tr") / "LBL_transponders.txt"
    lines = ["% header"] * comments
    lines += [f"{i + 1} {la!r} {lo!r} {d!r}" for i, (la, lo, d) in enumerate(rows)]
    k = min(where, len(lines))
    bad = _DAMAGE[kind](len(rows) + 1)
    if kind == "duplicate" and k <= comments:
        k = comments + 1                        # after transponder 1's own line
    lines.insert(k, bad)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFileError) as e:
        read_transponders(path)
    assert e.value.line == k + 1, (lines, str(e.value))
    assert e.value.file.endswith("LBL_transponders.txt")


def test_empty_transponder_file_is_an_error(tmp_path):
    p = tmp_path / "LBL_transponders.txt"
    p.write_text("% nothing\n\n")
    with pytest.raises(DataFileError, match="no transponder"):
        read_transponders(p)


# ---- a short simulated run --------------------------------------------------------------------
_TRAJ = '''
import math

def trajrate(t, h):
    """Straight at 2 m/s, then a 90 deg turn to starboard at 3 deg/s from 60 s."""
    r = math.radians(3.0) if 60.0 <= t < 90.0 else 0.0
    return (0.0, 0.0, r), (0.0, 0.0, 0.0)
'''


def _set(path, **kv):
    text = path.read_text()
    for k, v in kv.items():
        text, n = re.subn(rf"^{k}\s*=\s*[^%\n]*", f"{k} = {v} ", text, flags=re.M)
        assert n == 1, k
    path.write_text(text)


def _square(half_m, depth):
    dlat = math.degrees(half_m / 6.36e6)
    dlon = dlat / math.cos(math.radians(LAT0))
    return [(i, LAT0 + a * dlat, LON0 + b * dlon, depth)
            for i, (a, b) in enumerate([(-1, -1), (1, -1), (1, 1), (-1, 1)], start=1)]


def _lbl_workdir(wd, stop=150.0):
    from navlab.templates import new_workdir
    new_workdir("sim", wd)
    (wd / "trajrate.py").write_text(_TRAJ)
    _write_transponders(wd / "LBL_transponders.txt", _square(500.0, 150.0))
    _set(wd / "simulator.ini", LBL_available=1, posm_available=0, DVL_available=0,
         sim_stoptime=stop, yaw_deg=30, random_seed=11)
    _set(wd / "LBL_sim.ini", LBL_wild_fraction=0.1, LBL_dropout_prob=0.1,
         LBL_max_range_m=1200, LBL_lever_arm_z=0.5, LBL_sound_speed_mps=1490,
         LBL_turnaround_delay_s=0.01)
    _set(wd / "estimator.ini", yaw_deg=30, innov_gate_LBL_pct=99.99, std_w_LBL_m=0.1,
         std_w_LBL_rel=2e-4, std_Drho_LBL_bias=0.05, LBL_lever_arm_z=0.5,
         LBL_sound_speed_mps=1490, LBL_turnaround_delay_s=0.01)


def test_simulated_lbl_run_positions_and_gates_wild_ranges(tmp_path):
    from navlab.core.results import load_results
    from navlab.core.trueerrors import run_errors
    from navlab.estimator.run import run_estimator
    from navlab.plot.data import load_plot_data
    from navlab.plot.figures_qc import meas_minus_estimate
    from navlab.simulator.run import run_simulator
    wd = tmp_path / "lbl"
    _lbl_workdir(wd)
    run_simulator(wd, quiet=True, plot=False)
    assert (wd / "data" / "sim_ini_used" / "LBL_transponders.txt").is_file()
    from navlab.batch.rundir import base_inputs
    assert "LBL_transponders.txt" in base_inputs(wd, wd / "study.ini")    # every batch run
    sim = load_results(wd, store="sim")
    rho = np.asarray(sim["rho_LBL_true"])
    wild = np.asarray(sim["LBL_wild"]) > 0
    tv = np.asarray(sim["LBL_tv"])
    assert rho.max() <= 1200.0                          # only transponders within range
    assert 100 <= tv.size <= 145                        # 151 epochs less ~10 % dropouts
    assert set(np.asarray(sim["LBL_transponder"]).astype(int)) <= {1, 2, 3, 4}
    assert wild.sum() >= 5
    est = run_estimator(wd, quiet=True, plot=False)
    assert "LBL" in est.summary["sensors_used"]
    store = load_results(wd)
    rej = np.asarray(store["LBL_innov_rejected_tv"])
    near = lambda t, ts: bool(np.any(np.abs(ts - t) < 1e-6))        # noqa: E731
    assert all(near(t, rej) for t in tv[wild])          # every wild range rejected
    assert sum(not near(t, tv[wild]) for t in rej) <= 2  # hardly a good one
    for src in ("KF_u", "smooth"):
        r = run_errors(wd, src)
        late = r.t > 10.0
        inside = np.mean(r.abs_err["h"][late] <= 3.0 * r.std["h"][late])
        assert inside >= 0.99, (src, inside)
        assert np.sqrt(np.mean(r.abs_err["h"][late] ** 2)) < 1.0
    # QC: measured minus estimated range; small except at the wild ranges
    mme = meas_minus_estimate(load_plot_data(wd), "LBL", "smooth")
    assert mme is not None and mme[1].shape == (tv.size, 1)
    assert np.abs(mme[1][~wild, 0]).max() < 1.5
    assert np.abs(mme[1][wild, 0]).min() > 10.0


def test_travel_time_reader_names_file_and_line(tmp_path):
    """read_values: unknown transponder numbers and impossible travel times are file:line
    errors; the range is c (t - delay) / 2 at the transponder's position."""
    from navlab.sensors.configs import estimator_config
    from navlab.core.config.base import write_config
    wd = tmp_path / "wd"
    (wd / "data").mkdir(parents=True)
    _write_transponders(wd / "LBL_transponders.txt", _GOOD)
    cfg = estimator_config()(LBL_sound_speed_mps=1480.0, LBL_turnaround_delay_s=0.02,
                             **_required_est())
    write_config(cfg, wd / "estimator.ini")
    path = wd / "data" / LBL.value_file
    out = LBL.read_values(np.array([[1.0, 0.5], [7.0, 1.02]]), path)
    assert out.shape == (2, 4)
    assert out[:, 3] == pytest.approx([0.5 * 1480 * 0.48, 1480 * 0.5])
    tr = read_transponders(wd / "LBL_transponders.txt")
    assert np.allclose(out[1, :3], tr.p_E[2])
    for vals, line, what in (([[1.0, 0.5], [3.0, 0.5]], 2, "transponder number 3"),
                             ([[1.0, 0.01]], 1, "travel time"),
                             ([[1.0, 0.5], [2.0, 0.6], [1.0, 55.0]], 3, "travel time")):
        with pytest.raises(NavlabError) as e:
            LBL.read_values(np.array(vals), path)
        assert e.value.line == line and what in str(e.value), str(e.value)
    (wd / "LBL_transponders.txt").unlink()
    with pytest.raises(NavlabError, match="LBL_transponders.txt not found"):
        LBL.read_values(np.array([[1.0, 0.5]]), path)


def _required_est():
    """Values of estimator.ini's required keys (the template's)."""
    from navlab.core.config.base import key_specs
    from navlab.sensors.configs import estimator_config
    return {k: s.template_value for k, s in key_specs(estimator_config()).items() if s.required}
