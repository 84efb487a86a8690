"""Two estimator.ini keys for a handheld device (docs/real-data.md "The walk"): the accelerometer
density that grows with the speed (``pd_mn_acc_per_speed``: the Q term it adds, analytically) and
the ZUPT at a lower rate (``ZUPT_rate_hz``: which KF steps get a ZUPT event)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from navlab.estimator import blocks
from navlab.estimator.kalman import FilterOptions, make_schedule
from navlab.sensors import configs
from navlab.sensors.zupt import ZUPT


def _lin(v_L, yaw: float) -> np.ndarray:
    """A linearisation point at 60 deg latitude on the surface, R_LB a rotation by ``yaw``."""
    lin = np.zeros(blocks.LIN_N)
    lat = np.radians(60.0)
    R_EL = np.array([[-np.sin(lat), 0.0, -np.cos(lat)], [0.0, 1.0, 0.0],
                     [np.cos(lat), 0.0, -np.sin(lat)]])
    lin[blocks.LIN_R_EL:blocks.LIN_R_EL + 9] = R_EL.ravel()
    c, s = np.cos(yaw), np.sin(yaw)
    lin[blocks.LIN_R_LB:blocks.LIN_R_LB + 9] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]).ravel()
    lin[blocks.LIN_V:blocks.LIN_V + 3] = v_L
    lin[blocks.LIN_F_L:blocks.LIN_F_L + 3] = [0.0, 0.0, -9.8]
    return lin


def _q(lin, par) -> np.ndarray:
    F, Q = np.zeros((9, 9)), np.zeros((9, 9))
    blocks._nav_fill(lin, np.asarray(par, dtype=float), 0, F, Q)
    return Q


@settings(max_examples=40, deadline=None)
@given(v=st.lists(st.floats(-5, 5), min_size=3, max_size=3), yaw=st.floats(-3.2, 3.2),
       pd=st.floats(1e-5, 1e-2), k=st.floats(1e-4, 5e-2))
def test_speed_term_adds_k_speed_squared_on_every_axis(v, yaw, pd, k):
    """Q_dv = R_LB diag(pd^2 + (k |v|)^2) R_LB^T: the term added is (k |v|)^2 I for an orthonormal
    R_LB, whatever the heading; gyro noise and F untouched; k = 0 gives the 6-parameter Q bit for
    bit (every run without the key unchanged)."""
    lin = _lin(v, yaw)
    pg = [1e-4, 2e-4, 3e-4]
    q0 = _q(lin, pg + [pd] * 3)
    q0_7 = _q(lin, pg + [pd] * 3 + [0.0])
    assert np.array_equal(q0, q0_7)
    q = _q(lin, pg + [pd] * 3 + [k])
    extra = k * k * float(np.dot(v, v))
    np.testing.assert_allclose(q[3:6, 3:6] - q0[3:6, 3:6], extra * np.eye(3),
                               atol=1e-12 * (1 + extra) + 1e-15)
    np.testing.assert_array_equal(q[6:9, 6:9], q0[6:9, 6:9])


def test_key_default_is_off():
    """The defaults: no speed term, ZUPT at every KF step inside its intervals."""
    keys = {name: d for name, d in configs.estimator_config().__dataclass_fields__.items()}
    assert keys["pd_mn_acc_per_speed"].default == 0.0
    assert keys["ZUPT_rate_hz"].default == 0.0


def test_zupt_rate_takes_the_first_step_of_each_interval():
    """ZUPT_rate_hz = 0.5 inside [1, 9] s with KF steps every 0.1 s: one event per 2 s interval
    of the time after start (at 1.0, 2.0, 4.0, 6.0, 8.0 s); without a rate every step inside."""
    tv = np.round(np.arange(0.0, 10.0001, 0.01), 6)
    iv = {"ZUPT": np.array([[1.0, 9.0]])}
    full = make_schedule(tv, -1, tv.size - 1, 0.0, {},
                         FilterOptions(max_KF_interval_s=0.1, intervals=iv))
    dec = make_schedule(tv, -1, tv.size - 1, 0.0, {},
                        FilterOptions(max_KF_interval_s=0.1, intervals=iv,
                                      interval_rates={"ZUPT": 0.5}))
    t_full = full.t[full.ev_step]
    t_dec = dec.t[dec.ev_step]
    assert np.all((t_full >= 1.0) & (t_full <= 9.0)) and t_full.size == 81
    np.testing.assert_allclose(t_dec, [1.0, 2.0, 4.0, 6.0, 8.0])
    np.testing.assert_array_equal(full.t, dec.t)              # the same KF steps


def test_zupt_definition_reads_its_rate():
    """The definition passes its key on (absent in an old configuration object: 0)."""
    assert ZUPT.rate_hz(SimpleNamespace(ZUPT_rate_hz=0.5)) == 0.5
    assert ZUPT.rate_hz(SimpleNamespace()) == 0.0
