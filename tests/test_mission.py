"""mission.ini -> trajectory, availability from the geometry, navlab-plan
(docs/mission-planning.md).

The references are analytic: a lawn-mower's length is n L + (n - 1)(pi R + s - 2 R), a steered
track is compared with the planned lines and arcs, the IMU increments' steps with the bounds the
vehicle's rate and jerk limits set, the availability switches with the thresholds applied to the
simulator's own truth.
"""

from __future__ import annotations

import math
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ini_helpers import set_keys
from navlab.core.config.initial import InitialState
from navlab.core.errors import NavlabError, NavlabWarning
from navlab.simulator.mission import availability as AV
from navlab.simulator.mission.path import PathBuilder, map_from_geodetic, MapOrigin
from navlab.simulator.mission.plan import build_track, leg_length
from navlab.simulator.mission.run import plan_from_spec, plan_mission
from navlab.simulator.mission.spec import parse_mission, read_mission

DATA = Path(__file__).parent / "data" / "mission"
LAT0, LON0 = math.radians(60.0), math.radians(10.0)


def _init(yaw_deg=0.0, speed=2.0, z=0.0):
    return InitialState(LAT0, LON0, 0.0, z, 0.0, 0.0, math.radians(yaw_deg),
                        np.array([speed, 0.0, 0.0]))


def _mission(text: str):
    return parse_mission(text, "mission.ini")


LAWN = """
[vehicle]
max_turn_rate_deg_s = 8
[seabed]
depth_m = 120
[leg lines]
type = 'lawnmower'
altitude_m = 50
line_length_m = {L}
line_spacing_m = {s}
n_lines = {n}
turn_radius_m = {R}
heading_deg = 0
"""


# ---- the track --------------------------------------------------------------------------------
@pytest.mark.parametrize("L, s, n, R", [(1000, 60, 4, 25), (500, 40, 5, 20), (800, 100, 2, 30)])
def test_lawnmower_distance_is_lines_times_length_plus_turns(L, s, n, R):
    spec = _mission(LAWN.format(L=L, s=s, n=n, R=R))
    track = build_track(spec, LAT0, LON0, 0.0)
    want = n * L + (n - 1) * (math.pi * R + (s - 2 * R))
    assert abs(track.length - want) <= 1e-9 * want
    if L == 1000:   # the steered vehicle flies it too: distance travelled within 0.5 %
        plan = plan_from_spec(spec, _init(), 0.0, 0.1, int(4300 / 2 / 0.1))
        r = plan.run
        k = np.searchsorted(r.t, r.t_end_mission)
        flown = np.hypot(np.diff(r.north[:k]), np.diff(r.east[:k])).sum()
        assert abs(flown - want) <= 0.005 * want


def test_fly_over_waypoints_are_on_the_track():
    b = PathBuilder(0.0, 0.0, 0.0)
    pts = [(500.0, 0.0), (500.0, 700.0), (-200.0, 300.0)]
    for n, e in pts:
        b.line_to(n, e, 25.0)
        assert (b.north, b.east) == (n, e)
    ends = [s.end()[:2] for s in b.segments if s.kappa == 0.0]
    for p in pts:
        assert min(math.hypot(p[0] - q[0], p[1] - q[1]) for q in ends) < 1e-6
    with pytest.raises(ValueError, match="inside the turning circle"):
        b.line_to(b.north - 10.0, b.east + 5.0, 25.0)


def test_map_round_trip_and_radii():
    o = MapOrigin.at(LAT0, LON0)
    n, e = map_from_geodetic(o, LAT0 + 1e-3, LON0 + 2e-3)
    assert n == pytest.approx(o.R_M * 1e-3) and e == pytest.approx(o.R_N * math.cos(LAT0) * 2e-3)


# ---- steering --------------------------------------------------------------------------------
WAYPOINTS = """
[vehicle]
max_turn_rate_deg_s = 6
[seabed]
depth_m = 300
[leg square]
type = 'waypoints'
lat_deg = [60.02 60.02 59.99]
lon_deg = [10.00 10.06 10.03]
speed_mps = 2.5
depth_m = 40
turn_radius_m = 30
"""


@pytest.fixture(scope="module")
def waypoint_plan():
    spec = _mission(WAYPOINTS)
    return spec, plan_from_spec(spec, _init(yaw_deg=30.0, z=40.0, speed=2.5), 0.0, 0.1, 40000)


def test_waypoints_hit_within_1_m_and_lines_followed(waypoint_plan):
    spec, plan = waypoint_plan
    r = plan.run
    o = plan.track.origin
    leg = spec.legs[0]
    wn, we = map_from_geodetic(o, np.radians(leg.lat_deg), np.radians(leg.lon_deg))
    for n, e in zip(wn, we):        # km apart, over Earth curvature and transport rate
        assert np.hypot(r.north - n, r.east - e).min() < 1.0
    # on the straight segments (past the first 100 m after a turn) the cross-track stays below 1 m
    lines = [i for i, s in enumerate(plan.track.segments) if s.kappa == 0.0 and s.length > 200]
    assert len(lines) >= 3
    sel = np.isin(r.segment, lines) & (r.leg >= 0) & (r.along > 100.0)
    assert sel.sum() > 1000
    assert np.abs(r.cross_track[sel]).max() < 1.0


def test_turn_rates_and_accelerations_within_the_limits(waypoint_plan):
    spec, plan = waypoint_plan
    r, v, h = plan.run, spec.vehicle, plan.h
    w = r.omg_LB_B_a
    assert np.abs(w[:, 2]).max() <= math.radians(v.max_turn_rate_deg_s) * (1 + 1e-12)
    assert np.abs(w[:, :2]).max() == 0.0
    assert np.abs(np.diff(w[:, 2])).max() <= math.radians(v.max_yaw_accel_deg_s2) * h * (1 + 1e-9)
    a = r.v_EB_B_d_a
    assert np.abs(a[:, 0]).max() <= v.max_accel_mps2 * (1 + 1e-12)
    assert np.abs(np.diff(a, axis=0)).max() <= v.max_jerk_mps3 * h * (1 + 1e-9)
    assert np.abs(a[:, 1]).max() == 0.0


def test_imu_increments_continuous_at_leg_changes():
    """True IMU increments of the simulator's own integrator: between consecutive samples they
    change by no more than the rate, yaw-acceleration and jerk limits allow (a step at a leg
    change, e.g. an acceleration switched on at once, would be ~100 times larger)."""
    from navlab.simulator.trajectory import imu_increments, simulate_trajectory, time_grid
    spec = read_mission(DATA / "mission.ini")
    h, n = 0.1, 16000
    plan = plan_from_spec(spec, _init(yaw_deg=90.0, z=0.0), 0.0, h, n)
    r = plan.run
    traj = simulate_trajectory(_init(yaw_deg=90.0, z=0.0), time_grid(0.0, n * h, h),
                               r.omg_LB_B_a, r.v_EB_B_d_a)
    assert np.array_equal(traj.z, r.z)          # the simulator flies exactly the steered run
    tv, dth, dv = imu_increments(traj, h)
    v = spec.vehicle
    u = np.abs(traj.v_EB_B[:, 0]).max()
    alpha, jerk = math.radians(v.max_yaw_accel_deg_s2), v.max_jerk_mps3
    rmax, amax = math.radians(v.max_turn_rate_deg_s), v.max_accel_mps2
    changes = np.flatnonzero(np.diff(r.leg) != 0) + 1
    assert len(changes) == 3                    # transit -> survey -> wait -> run-out
    d_th = np.abs(np.diff(dth, axis=0)).max(axis=1)
    d_v = np.abs(np.diff(dv, axis=0)).max(axis=1)
    assert d_th.max() <= alpha * h * h + 1e-9
    bound_v = (2 * jerk + u * alpha + rmax * amax) * h * h + 1e-6
    assert d_v.max() <= bound_v
    step_if_jumped = amax * h
    assert bound_v < step_if_jumped / 5
    for c in changes:
        k = int(r.tc[c] / h)
        window = slice(max(0, k - 50), k + 50)
        assert d_v[window].max() <= bound_v and d_th[window].max() <= alpha * h * h + 1e-9


# ---- availability -----------------------------------------------------------------------------
def test_bottom_lock_switches_at_the_thresholds():
    alt = np.array([0.4, 0.5, 30.0, 100.0, 100.0000001, 150.0])
    ok, why = AV.bottom_lock_mask(alt, 100.0, 0.5)
    assert ok.tolist() == [False, True, True, True, False, False]
    assert why.tolist() == [AV.TOO_LOW, 0, 0, 0, AV.TOO_HIGH, AV.TOO_HIGH]


def test_surface_fix_after_the_delay():
    t = np.arange(0.0, 100.0, 1.0)
    z = np.where((t >= 20) & (t < 60), 0.2, 10.0)
    z[70:80] = 0.3                              # a second, shorter surfacing
    ok, why = AV.surface_mask(t, z, 0.5, 30.0)
    assert np.flatnonzero(ok).tolist() == list(range(50, 60))
    assert (why[20:50] == AV.FIX_DELAY).all() and (why[70:80] == AV.FIX_DELAY).all()
    assert (why[:20] == AV.SUBMERGED).all()
    ok0, _ = AV.surface_mask(t, np.full(len(t), 5.0), 0.5, 0.0)
    assert not ok0.any()


def test_ranges_and_usbl_cone():
    p_T = np.array([[0.0, 0.0, 100.0], [3000.0, 4000.0, 100.0]])
    p_B = np.array([[0.0, 0.0, 100.0], [3000.0, 0.0, 100.0], [3000.0, 4000.0, 100.0]])
    ok, rho = AV.range_mask(p_B, p_T, 3000.0)
    assert rho[2, 0] == pytest.approx(5000.0)
    assert ok.tolist() == [[True, False], [True, False], [False, True]]
    ship = np.array([0.0, 0.0, 0.0])
    p = np.array([[99.0, 0.0, 100.0], [101.0, 0.0, 100.0], [0.0, 0.0, -1.0], [0, 3000, 3000]])
    ok, why = AV.usbl_mask(p, ship, 4000.0, math.radians(45.0))
    assert ok.tolist() == [True, False, False, False]
    assert why.tolist() == [0, AV.OUTSIDE_CONE, AV.OUTSIDE_CONE, AV.OUT_OF_RANGE]


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    """navlab-sim on a small working directory with the test mission (15 min at h = 0.1 s)."""
    from navlab.simulator.run import run_simulator
    from navlab.templates import new_workdir
    wd = tmp_path_factory.mktemp("mission") / "wd"
    new_workdir("sim", wd)
    shutil.copy(DATA / "mission.ini", wd / "mission.ini")
    set_keys(wd / "simulator.ini", sim_stoptime=900, yaw_deg=90, z=0)
    set_keys(wd / "posm_sim.ini", h_posm=1)
    return wd, run_simulator(wd, quiet=True, plot=False)


def test_simulator_flies_the_mission_and_keeps_what_the_geometry_allows(sim_run):
    from navlab.core.datafiles import read_matrix, read_tv
    wd, res = sim_run
    log = (wd / "simulator_log.txt").read_text()
    assert "trajectory: mission.ini (mission plan: 3 legs" in log
    assert "trajrate.py also present and ignored" in log
    plan = plan_mission(wd)
    r, av = plan.run, plan.spec.availability
    assert np.array_equal(res.truth.z, r.z)
    # DVL: exactly the epochs whose altitude is within the range
    h = plan.h
    k_all = np.arange(0, len(r.t), int(round(1.0 / h)))       # h_DVL = 1 s
    alt = r.seabed[k_all] - r.z[k_all]
    want = k_all[(alt <= av.DVL_max_altitude_m) & (alt >= av.DVL_min_altitude_m)]
    got = np.rint(read_tv(wd / "data" / "DVL_tv.txt") / h).astype(np.int64)
    assert 0 < len(got) < len(k_all) and np.array_equal(got, want)
    # posm: at the surface, from the fix delay on
    tv = read_tv(wd / "data" / "posm_tv.txt")
    assert len(r.surfacings) == 1 and len(tv) > 0
    up = r.z <= av.gnss_max_depth_m
    k0 = int(round((tv[0] - r.t[0]) / h))
    j = k0
    while up[j - 1]:
        j -= 1                                  # the start of that surfaced stretch
    t_s = r.t[j]
    assert r.surfacings[0] == pytest.approx(t_s, abs=1.0)
    h_posm = 1.0
    assert t_s + av.gnss_fix_delay_s <= tv[0] < t_s + av.gnss_fix_delay_s + h_posm
    k = np.rint((tv - r.t[0]) / h).astype(np.int64)
    assert up[k].all()
    assert np.all(r.t[k] - t_s >= av.gnss_fix_delay_s)
    # the transponder list for the LBL sensor
    tp = read_matrix(wd / "LBL_transponders.txt", ncols=4)
    n, e = map_from_geodetic(plan.track.origin, np.radians(tp[0, 1]), np.radians(tp[0, 2]))
    assert tp[0, 0] == 1 and n == pytest.approx(500.0) and e == pytest.approx(200.0)
    assert tp[0, 3] == pytest.approx(90 + 0.02 * 500)


def test_navlab_plan_writes_the_figure_headless(sim_run, tmp_path, capsys):
    from navlab.cli import main_plan
    wd, _ = sim_run
    assert main_plan(["-C", str(wd), "--save", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "mission_plan.png").stat().st_size > 10000
    assert "leg survey: lawnmower, " in out and "DVL: available" in out
    assert "LBL transponder 1: in range" in out


def test_navlab_plan_bad_file_is_one_line(tmp_path, capsys):
    from navlab.cli import main_plan
    from navlab.templates import new_workdir
    new_workdir("sim", tmp_path / "wd")
    (tmp_path / "wd" / "mission.ini").write_text("[leg 1]\ntype = 'lawnmower'\ndepth_m = 5\n"
                                                 "line_lenght_m = 4\n")
    assert main_plan(["-C", str(tmp_path / "wd"), "--no-plot"]) == 2
    err = capsys.readouterr().err
    assert "mission.ini:4: line_lenght_m: [leg] has no key 'line_lenght_m'; did you mean " \
           "'line_length_m'?" in err
    assert "Traceback" not in err


# ---- the parser ------------------------------------------------------------------------------
@pytest.mark.parametrize("text, where", [
    ("depth_m = 3\n[leg 1]\n", ":1: a key before the first section"),
    ("[mision]\n", ":1: unknown section [mision]"),
    ("[leg]\ntype='loiter'\n", ":1: section [leg] needs a name"),
    ("[mission]\n[mission]\n", ":2: section [mission] given twice"),
    ("[mission]\nsurface_every_min = -1\n[leg a]\ntype='loiter'\ndepth_m=1\n",
     ":2: surface_every_min: must be >= 0"),
    ("[leg a]\ntype = 'zigzag'\ndepth_m = 1\n", ":2: type: [leg a]: type must be one of"),
    ("[leg a]\ntype = 'loiter'\n", ":1: depth_m: [leg a]: give exactly one of depth_m"),
    ("[leg a]\ntype='waypoints'\ndepth_m=1\nnorth_m=[1 2]\neast_m=[1]\n", ":5: east_m:"),
    ("[leg a]\ntype='lawnmower'\ndepth_m=1\nn_lines = 2.5\n", ":4: n_lines: must be a whole"),
    ("[seabed]\n\ntype = 'grid'\n[leg a]\ntype='loiter'\ndepth_m=1\n", ":1: file:"),
    ("[mission]\n", "the mission has no leg"),
])
def test_errors_name_file_line_key(text, where):
    with pytest.raises(NavlabError) as info:
        _mission(text)
    assert str(info.value).startswith("mission.ini")
    assert where in str(info.value)


def test_the_fixture_and_the_example_parse():
    spec = read_mission(DATA / "mission.ini")
    assert [leg.name for leg in spec.legs] == ["transit", "survey", "wait"]
    assert spec.seabed.slope_north == 0.02 and spec.transponders[0].north_m == 500
    ex = Path(__file__).parent.parent / "examples" / "survey_planning" / "mission.ini"
    assert read_mission(ex).legs[0].type == "lawnmower"


_LINES = (DATA / "mission.ini").read_text().splitlines()
_JUNK = st.sampled_from(["[leg]", "[", "]", "=", "type = ", "[leg x]", "n_lines = [1 2",
                         "depth_m = 'a", "altitude_m = 5", "heading_deg = x", "[seabed]",
                         "speed_mps = 0", "north_m = [1 nan]", "\x00", "é = 1", "[usbl]",
                         "lat_deg = 60", "type = 'grid'"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(0, len(_LINES)), st.booleans(), _JUNK), max_size=4))
def test_damaged_files_give_located_errors_never_tracebacks(edits):
    warnings.simplefilter("ignore", NavlabWarning)      # a key given twice: warned, last wins
    lines = list(_LINES)
    for pos, delete, junk in edits:
        if delete and pos < len(lines):
            del lines[pos]
        else:
            lines.insert(min(pos, len(lines)), junk)
    text = "\n".join(lines)
    try:
        spec = _mission(text)
    except NavlabError as exc:
        msg = str(exc)
        assert msg.startswith("mission.ini")
        assert "\n" not in msg
        m = re.match(r"mission\.ini(:(\d+))?: ", msg)
        assert m is not None
        if m.group(2):
            assert 1 <= int(m.group(2)) <= len(lines)
        return
    try:
        track = build_track(spec, LAT0, LON0, 0.0)
    except NavlabError as exc:
        assert str(exc).startswith("mission.ini")
        return
    assert track.length > 0 and leg_length(track, 0) >= 0


def test_the_key_reference_in_the_docs_is_in_sync():
    from navlab.simulator.mission.spec import reference_markdown
    doc = (Path(__file__).parent.parent / "docs" / "mission-planning.md").read_text()
    body = doc.split("<!-- mission-keys: navlab.simulator.mission.spec.reference_markdown() -->\n",
                     1)[1].split("<!-- /mission-keys -->", 1)[0]
    assert body == reference_markdown().rstrip() + "\n"


def test_a_turn_tighter_than_the_turn_rate_allows_is_refused():
    spec = _mission("[vehicle]\nmax_turn_rate_deg_s = 6\n[leg a]\ntype = 'loiter'\n"
                    "depth_m = 5\nspeed_mps = 2\nturn_radius_m = 5\n")
    with pytest.raises(NavlabError, match=r"mission.ini:7: turn_radius_m: \[leg a\]: a turn of "
                                          r"radius 5 m at 2 m/s needs 22.9 deg/s"):
        build_track(spec, LAT0, LON0, 0.0)
    spec = _mission(LAWN.format(L=100, s=30, n=2, R=20))
    with pytest.raises(NavlabError, match="line_spacing_m = 30 m is less than 2 turn_radius_m"):
        build_track(spec, LAT0, LON0, 0.0)


def test_seabed_grid_is_interpolated_and_checked(tmp_path):
    from navlab.core.errors import ConfigError
    n, e = np.meshgrid([-1000.0, 0.0, 1000.0, 2000.0], [-500.0, 500.0, 1500.0], indexing="ij")
    depth = 100 + 0.01 * n - 0.02 * e                   # a plane: bilinear is exact
    rows = np.column_stack((n.ravel(), e.ravel(), depth.ravel()))
    np.savetxt(tmp_path / "seabed.txt", rows[::-1])     # any row order
    text = "[seabed]\ntype = 'grid'\nfile = 'seabed.txt'\n[leg a]\ntype='loiter'\ndepth_m=1\n"
    (tmp_path / "mission.ini").write_text(text)
    model = AV.seabed_model(read_mission(tmp_path / "mission.ini"))
    pn, pe = np.array([0.0, 333.0, 1999.0, -20.0]), np.array([0.0, -400.0, 1200.0, 700.0])
    assert np.allclose(model(pn, pe), 100 + 0.01 * pn - 0.02 * pe, atol=1e-9)
    np.savetxt(tmp_path / "seabed.txt", rows[1:])
    with pytest.raises(ConfigError, match="regular grid"):
        AV.seabed_model(read_mission(tmp_path / "mission.ini"))
    (tmp_path / "seabed.txt").unlink()
    with pytest.raises(ConfigError, match=r"mission.ini:3: file: the seabed grid file"):
        AV.seabed_model(read_mission(tmp_path / "mission.ini"))


def test_plan_usbl_and_transponders_from_lat_lon():
    text = WAYPOINTS + """
[availability]
LBL_max_range_m = 1500
[usbl]
north_m = 0
east_m = 0
depth_m = 5
max_range_m = 2500
cone_half_angle_deg = 80
[transponder far]
lat_deg = 60.02
lon_deg = 10.03
depth_m = 250
number = 7
"""
    spec = _mission(text)
    plan = plan_from_spec(spec, _init(yaw_deg=30.0, z=40.0, speed=2.5), 0.0, 0.1, 20000)
    k = np.arange(0, 20001, 10)
    p = plan.positions(k)
    ok, why = plan.available("usbl", k)
    d = p - np.array([0.0, 0.0, 5.0])
    rho = np.linalg.norm(d, axis=1)
    off = np.degrees(np.arctan2(np.hypot(d[:, 0], d[:, 1]), d[:, 2]))
    assert np.array_equal(ok, (rho <= 2500) & (off <= 80))
    assert ok.any() and (~ok).any() and (why == AV.OUT_OF_RANGE).any()
    tn, te = map_from_geodetic(plan.track.origin, math.radians(60.02), math.radians(10.03))
    lbl, _ = plan.available("range", k)
    want = np.linalg.norm(p - np.array([tn, te, 250.0]), axis=1) <= 1500
    assert np.array_equal(lbl, want) and lbl.any() and (~lbl).any()
    assert plan.numbers == [7]


def test_navlab_plan_without_a_display_saves_into_the_directory(sim_run, monkeypatch, capsys):
    from navlab.cli import main_plan
    monkeypatch.setattr("navlab.core.terminal.may_open_window", lambda: False)
    wd, _ = sim_run
    (wd / "mission_plan.png").unlink(missing_ok=True)
    assert main_plan(["-C", str(wd), "-q"]) == 0
    assert (wd / "mission_plan.png").is_file() and capsys.readouterr().out == ""
