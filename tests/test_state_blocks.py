"""State blocks that belong to no sensor (navlab/sensors/base.py StateBlock, registry.state_blocks).

The layout with the blocks switched on and off, the table of the blocks each measurement reads,
the checks at registration, menu paths that appending a definition leaves alone, the DVL model
with its calibration blocks (H against a finite-difference Jacobian of its prediction, the
guide's model bit for bit with them off), a block's simulated truth on its own axes, and a
default run that the registered blocks leave unchanged.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest

from navlab.core.config.base import Section, key_fields
from navlab.core.errors import ConfigError
from navlab.core.errorstate import N_NAV, apply_error_jit
from navlab.core.rotation import rotvec2R
from navlab.estimator.layout import StateLayout
from navlab.sensors import configs, registry
from navlab.sensors.base import BiasFigures, StateBlock
from navlab.sensors.context import MAX_PARAMS, MAX_READS, MAX_VALUES, NAV_N, NAV_R_EL, NAV_R_LB, \
    NAV_V_L, NAV_Z
from navlab.sensors.current import CURRENT
from navlab.sensors.dvl import DVL, DVL_MISALIGN, DVL_SF
from navlab.simulator.sensors import block_generator, simulate_block
from navlab.templates import new_workdir
from toy_sensor import SOG, WIND

matplotlib.use("Agg")

GUIDE = ("posm", "depthm", "DVL", "cmps")


def _set(path, **kv):
    lines = [f"{ln.split('=')[0].strip()} = {kv[ln.split('=')[0].strip()]}"
             if ln.split("=")[0].strip() in kv else ln for ln in path.read_text().splitlines()]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def est_dir(tmp_path_factory):
    wd = tmp_path_factory.mktemp("blocks") / "wd"
    new_workdir("sim", wd)
    return wd


def _cfg(wd, **kv):
    _set(wd / "estimator.ini", **{k: 0 for k in ("estimate_current", "estimate_DVL_sf",
                                                 "estimate_DVL_misalignment")},
         DVL_sf_components=3, current_components=2)
    _set(wd / "estimator.ini", **kv)
    return configs.load_estimator_config(wd)


# ---- layout and offsets -------------------------------------------------------------------
def test_layout_blocks_switched_on_and_off(est_dir):
    base = StateLayout.for_sensors(GUIDE, _cfg(est_dir))
    assert base.n == 22 and base.bias_groups[-1] == "cmps"
    lay = StateLayout.for_sensors(GUIDE, _cfg(est_dir, estimate_current=1, estimate_DVL_sf=1,
                                              estimate_DVL_misalignment=1))
    assert lay.n == 22 + 2 + 3 + 3
    assert lay.bias_groups[-3:] == ("current", "DVL_sf", "DVL_misalign")
    assert lay.names[22:24] == ("current_N", "current_E")
    assert lay.names[:22] == base.names                   # appended after the guide's state
    # a calibration block only with its sensor present; an environment block always
    nodvl = StateLayout.for_sensors(("posm", "cmps"), _cfg(est_dir, estimate_current=1,
                                                          estimate_DVL_sf=1))
    assert nodvl.bias_groups[-1] == "current" and nodvl.offset("DVL_sf") == -1
    three = StateLayout.for_sensors(GUIDE, _cfg(est_dir, estimate_current=1,
                                                current_components=3))
    assert three.names[22:] == ("current_N", "current_E", "current_D")
    with pytest.raises(ConfigError, match="current_components = 1: the ocean current has 2 or 3"):
        StateLayout.for_sensors(GUIDE, _cfg(est_dir, estimate_current=1, current_components=1))
    one = StateLayout.for_sensors(GUIDE, _cfg(est_dir, estimate_DVL_sf=1, DVL_sf_components=1))
    assert one.block("DVL_sf").size == 1 and one.block("DVL_sf").names == ("Dv_DVL_sf",)
    with pytest.raises(ConfigError, match="DVL_sf_components = 2"):
        StateLayout.for_sensors(GUIDE, _cfg(est_dir, estimate_DVL_sf=1, DVL_sf_components=2))


def test_offsets_table_lists_the_blocks_each_measurement_reads(est_dir):
    lay = StateLayout.for_sensors(GUIDE, _cfg(est_dir, estimate_DVL_sf=1,
                                              estimate_DVL_misalignment=1))
    ms = registry.measurements()
    tab = lay.offsets_table(ms)
    assert tab.shape == (len(ms), MAX_READS) and tab.dtype == np.int64
    row = {m.name: tab[c] for c, m in enumerate(ms)}
    assert list(row["DVL"]) == [lay.offset("DVL"), lay.offset("DVL_sf"),
                                lay.offset("DVL_misalign"), -1]
    assert list(row["posm"]) == [lay.offset("posm"), -1, -1, -1]
    assert list(row["ZARU"]) == [lay.offset("gyro"), -1, -1, -1]
    assert list(row["ZUPT"]) == [-1] * MAX_READS
    assert list(row["velm"]) == [-1] * MAX_READS                 # not present
    off = StateLayout.for_sensors(GUIDE, _cfg(est_dir)).offsets_table(ms)
    assert list(off[[m.name for m in ms].index("DVL")]) == [lay.offset("DVL"), -1, -1, -1]


# ---- registration checks -------------------------------------------------------------------
_T = Section("toy block")


def _block(**kw):
    args = dict(group="toyblk", state="toyblk", axes=("a", "b"), state_axes=("a", "b"),
                unit="m", display_unit="m", display_scale=1.0, std_keys=("std_t", "std_t"),
                T_keys=("T_t", "T_t"), figures=BiasFigures(121, 122, None, None),
                kind="environment", switch="estimate_toyblk",
                est_keys=key_fields(
                    estimate_toyblk=_T.key("-", "estimate the toy block", "flag01", default=0),
                    std_t=_T.key("m", "toy std", "std", default=1.0),
                    T_t=_T.key("s", "toy time constant", "T", default=10.0)))
    args.update(kw)
    return StateBlock(**args)


@pytest.mark.parametrize("kw, match", [
    (dict(std_keys=("std_t",)), "1 std_keys for 2 axes"),
    (dict(state_axes=()), "need state_axes"),
    (dict(kind="weather"), "kind 'weather'"),
    (dict(switch="estimate_other"), "switch key 'estimate_other'"),
    (dict(figures=BiasFigures(35, 122, None, None)), "figure 35 is declared by"),
    (dict(group="ZUPT"), "the name is a sensor's"),
    (dict(group="current"), "registered already"),
    (dict(sim_const_keys=("c", "c")), "simulator key 'c'"),
    (dict(dim_mode="half"), "dim_mode 'half'"),
    (dict(T_keys=("T_t", "T_other")), "estimator.ini keys T_other are not declared"),
    (dict(sim_file="DVL", sim_keys=key_fields(x_t=_T.key("m", "x", "std", default=0.0))),
     "its sim_keys x_t are not in the ini file of DVL"),
])
def test_a_bad_block_is_refused_at_registration(kw, match):
    v = registry.version()
    with pytest.raises(ValueError, match=match):
        registry.register_block(_block(**kw))
    assert registry.version() == v and "toyblk" not in {b.group for b in registry.state_blocks()}


def test_a_good_block_registers_and_brings_its_keys():
    with registry.registered_block(_block()):
        assert "toyblk" in {b.group for b in registry.state_blocks()}
        assert {"estimate_toyblk", "std_t", "T_t"} <= set(
            configs.estimator_config().__dataclass_fields__)
    assert "std_t" not in configs.estimator_config().__dataclass_fields__


def test_a_measurement_reading_an_unknown_block_is_refused():
    class Reader(type(SOG)):
        name = "sog2"
        innov_figure = 125
        bias = None
        reads = ("sog2", "no_such_block")
    with pytest.raises(ValueError, match="reads state block 'no_such_block'"):
        registry.register(Reader())
    with pytest.raises(ValueError, match="reads state block 'wind'"):
        registry.register(SOG)                    # its wind block is not registered
    assert "sog" not in registry.aiding_names()


def test_registered_blocks_pass_their_checks():
    registry.check_definitions()
    nums = registry.figure_numbers()
    assert nums[111] == "current estimate" and nums[116] == "DVL_misalign estimate error"


def _paths(menu, prefix=()):
    out = {}
    for i, e in enumerate(menu.entries, start=1):
        if e.figure is not None:
            out.setdefault(e.figure, prefix + (i,))
        else:
            out.update({k: v for k, v in _paths(e.submenu, prefix + (i,)).items()
                        if k not in out})
    return out


def test_appending_a_sensor_and_a_block_moves_no_menu_path():
    from navlab.plot.catalog import all_figures
    from navlab.plot.menu import build_main_menu
    before = _paths(build_main_menu())
    nums = set(all_figures())
    assert {111, 112, 113, 114, 115, 116} <= set(before)
    with registry.registered_block(WIND), registry.registered(SOG):
        after = _paths(build_main_menu())
        new = set(all_figures()) - nums
    assert {k: after[k] for k in before} == before
    assert new == {101, 102, 103, 104, 105, 106, 107} and new <= set(after)
    assert _paths(build_main_menu()) == before


# ---- the DVL model with its calibration blocks ------------------------------------------------
def _dvl_inputs(sf=None, mis=None, one=False):
    """A state with the DVL's three blocks at 9, 12 (sf), 15 (misalignment) (n = 18)."""
    rng = np.random.default_rng(4)
    R_EL = np.ascontiguousarray(rotvec2R(np.array([0.3, -0.5, 0.2])))
    R_LB = np.ascontiguousarray(rotvec2R(np.array([0.1, -0.05, 1.2])))
    v_L = np.array([1.5, -2.0, 0.3])
    n = 18
    b = np.zeros(n)
    b[9:12] = [0.01, -0.02, 0.005]
    offs = np.full(MAX_READS, -1, dtype=np.int64)
    offs[0] = 9
    if sf is not None:
        offs[1] = 12
        b[12:12 + len(sf)] = sf
    if mis is not None:
        offs[2] = 15
        b[15:18] = mis
    par = np.zeros(MAX_PARAMS)
    par[0] = 1.0 if one else 3.0
    val = np.zeros(MAX_VALUES)
    val[:3] = rng.normal(size=3)
    sw = np.zeros(MAX_VALUES)
    sw[:3] = 0.01
    return R_EL, R_LB, v_L, b, offs, par, val, sw


def _dvl_eval(model, R_EL, R_LB, v_L, b, offs, par, val, sw, x):
    """(prediction h (3,), H (3, n)) at the state ``c (+) x`` (biases b + x)."""
    n = b.size
    A, B, v, z = R_EL.copy(), R_LB.copy(), v_L.copy(), np.array([10.0])
    apply_error_jit(A, z, B, v, x)
    ctx = np.zeros(NAV_N)
    ctx[NAV_R_EL:NAV_R_EL + 9] = A.ravel()
    ctx[NAV_R_LB:NAV_R_LB + 9] = B.ravel()
    ctx[NAV_V_L:NAV_V_L + 3] = v
    ctx[NAV_Z] = z[0]
    bb = b.copy()
    bb[N_NAV:] += x[N_NAV:]
    zv, H, R = np.zeros(3), np.zeros((3, n)), np.zeros((3, 3))
    assert model(ctx, val, sw, par, offs, bb, zv, H, R, 0) == 3
    return val[:3] - zv, H


@pytest.mark.parametrize("sf, mis, one", [
    (None, None, False), ([0.004, -0.003, 0.002], None, False), (None, [0.02, -0.01, 0.03], False),
    ([0.004, -0.003, 0.002], [0.02, -0.01, 0.03], False), ([0.006], [0.02, -0.01, 0.03], True)])
def test_dvl_H_is_the_jacobian_of_its_prediction(sf, mis, one):
    model = DVL.compiled_model()
    inp = _dvl_inputs(sf, mis, one)
    n = inp[3].size
    h0, H = _dvl_eval(model, *inp, np.zeros(n))
    used = [j for j in range(n) if j < N_NAV or j in range(9, 12)
            or (sf is not None and 12 <= j < 12 + len(sf)) or (mis is not None and j >= 15)]
    d = 1e-6
    for j in range(n):
        x = np.zeros(n)
        x[j] = d
        hp, _ = _dvl_eval(model, *inp, x)
        x[j] = -d
        hm, _ = _dvl_eval(model, *inp, x)
        fd = (hp - hm) / (2 * d)
        if j in used:
            np.testing.assert_allclose(H[:, j], fd, atol=2e-7, err_msg=f"state {j}")
        else:
            assert not H[:, j].any() and np.allclose(fd, 0.0, atol=1e-9), j


def test_dvl_model_is_the_guides_without_calibration_blocks():
    model = DVL.compiled_model()
    R_EL, R_LB, v_L, b, offs, par, val, sw = _dvl_inputs()
    h, H = _dvl_eval(model, R_EL, R_LB, v_L, b, offs, par, val, sw, np.zeros(b.size))
    np.testing.assert_array_equal(h, val[:3] - (val[:3] - R_LB.T @ v_L - b[9:12]))
    # the calibration blocks at zero estimates give the same prediction
    h2, _ = _dvl_eval(model, *_dvl_inputs([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]), np.zeros(b.size))
    np.testing.assert_allclose(h2, h, rtol=0, atol=1e-15)
    # and with estimates: diag(1 + sf) R_SB v_B + bias, R_SB = exp([e]x)^T
    sf, e = np.array([0.004, -0.003, 0.002]), np.array([0.02, -0.01, 0.03])
    h3, _ = _dvl_eval(model, *_dvl_inputs(sf, e), np.zeros(b.size))
    expect = (1 + sf) * (rotvec2R(e).T @ (R_LB.T @ v_L)) + b[9:12]
    np.testing.assert_allclose(h3, expect, rtol=0, atol=1e-14)


# ---- simulated truth ---------------------------------------------------------------------------
def test_block_truth_on_its_own_axes_from_its_own_keys():
    cfg = SimpleNamespace(std_current=0.05, T_current_s=3600.0, std_current_const=0.2,
                          h_current=10.0, current_components=2)
    horizontal = CURRENT.for_config(cfg)
    assert horizontal.axes == ("north", "east") and horizontal.sim_const_keys == (
        "std_current_const",) * 2
    bt = simulate_block(horizontal, cfg, 0.0, 100.0, block_generator(7, "current"))
    assert bt.tv.tolist() == [10.0 * k for k in range(11)] and bt.values.shape == (11, 2)
    assert simulate_block(CURRENT, cfg, 0.0, 100.0, block_generator(7, "current")
                          ).values.shape == (11, 3)
    np.testing.assert_allclose(bt.at([5.0])[0], 0.5 * (bt.values[0] + bt.values[1]))
    # the first sample over many seeds: std sqrt(0.05^2 + 0.2^2) per component
    first = np.array([simulate_block(horizontal, cfg, 0.0, 0.0, block_generator(s, "current"))
                      .values[0] for s in range(3000)])
    assert abs(first.std(axis=0) / math.hypot(0.05, 0.2) - 1).max() < 0.06
    assert abs(np.corrcoef(first.T)[0, 1]) < 0.06
    # its own generator: not a sensor's, and the same for the same seed and name
    assert not np.array_equal(block_generator(7, "current").standard_normal(3),
                              block_generator(7, "wind").standard_normal(3))
    np.testing.assert_array_equal(block_generator(7, "current").standard_normal(3),
                                  block_generator(7, "current").standard_normal(3))


def test_dvl_calibration_truth_keys_are_declared_once():
    sim = set(DVL.sim_config.__dataclass_fields__)
    assert {f"std_Dv_DVL_sf_{a}" for a in "xyz"} <= sim
    assert DVL_SF.sim_const_keys == tuple(f"std_Dv_DVL_sf_{a}" for a in "xyz")
    assert DVL_MISALIGN.sim_scale == math.pi / 180.0
    spec = DVL.sim_config.__dataclass_fields__["std_Dv_DVL_sf_x"].metadata["navlab"]
    assert spec == DVL_SF.sim_keys[0][2].metadata["navlab"]


# ---- runs ----------------------------------------------------------------------------------------
@pytest.mark.slow
def test_blocks_off_change_nothing_and_on_estimate_the_dvl_calibration(tmp_path):
    from navlab.core.results import load_results
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    wd = tmp_path / "wd"
    new_workdir("sim", wd)
    _set(wd / "DVL_sim.ini", **{f"std_Dv_DVL_sf_{a}": 0.01 for a in "xyz"},
         **{f"std_DVL_misalign_deg_{a}": 1.0 for a in "xyz"})
    run_simulator(wd, quiet=True, plot=False)
    run_estimator(wd, quiet=True, plot=False)
    with_blocks = load_results(wd)
    ref = {k: np.array(with_blocks[k]) for k in with_blocks.keys()}
    own = list(registry.state_blocks())
    for b in own:
        registry.unregister_block(b.group)
    try:
        run_estimator(wd, quiet=True, plot=False)
        without = load_results(wd)
        assert set(without.keys()) == set(ref)
        for k in ref:
            assert np.array_equal(np.asarray(without[k]), ref[k], equal_nan=True), k
    finally:
        registry._BLOCKS[:] = own
        registry._version[0] += 1
    _set(wd / "estimator.ini", estimate_DVL_sf=1, estimate_DVL_misalignment=1,
         **{f"std_Dv_DVL_sf_{a}": 0.01 for a in "xyz"})
    est = run_estimator(wd, quiet=True, plot=False)
    assert est.summary["n_states"] == 28
    st, sim = load_results(wd), load_results(wd, store="sim")
    for state, prior in (("Dv_DVL_sf", 0.01), ("DVL_misalign", math.radians(1.0))):
        e = np.asarray(st[f"sav_{state}_smooth"])
        s = np.asarray(st[f"sav_std_{state}_smooth"])
        err = e - np.asarray(sim[state])
        assert np.all(np.abs(err) <= 3 * s), (state, err, s)
        assert s[0].min() < 0.4 * prior, (state, s[0])      # some axis observable
    # the plots draw each block by its own axes: estimate and estimate minus truth
    from navlab.plot.menu import run_plot
    files = run_plot(wd, select=[(5, 1, 13), (3, 4, 13), (5, 1, 14), (3, 4, 14)],
                     save=tmp_path / "figs", jobs=1)
    assert sorted(p.name for p in files) == [
        "fig113_bias_DVL_sf.png", "fig114_bias_err_DVL_sf.png", "fig115_bias_DVL_misalign.png",
        "fig116_bias_err_DVL_misalign.png"]
