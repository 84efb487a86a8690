"""navlab-init says why it gives no roll/pitch or no heading (not only "no sensor value")."""

from __future__ import annotations

import numpy as np

from navlab.estimator.init import _why_not_level


def test_a_magnitude_error_names_the_accelerometer_constant():
    line = _why_not_level(np.array([0.07, 0.17, -9.9204]), 9.7968, 0.01)
    assert "|mean f| = 9.9221 m/s^2" in line and "normal gravity is 9.7968" in line
    # measured - true along B z: -(9.9221 - 9.7968) m/s^2 = -12.8 mg
    assert "-12.8 mg along B z" in line and "Df_acc_constant_mg_z = -12.8" in line


def test_an_upward_axis_gets_the_sign_of_its_reading():
    line = _why_not_level(np.array([9.70, 0.0, 0.0]), 9.7968, 0.01)   # x up, reading short
    assert "-9.9 mg along B x" in line
    line = _why_not_level(np.array([-9.90, 0.0, 0.0]), 9.7968, 0.01)  # x down, reading long
    assert "-10.5 mg along B x" in line


def test_motion_is_named_as_motion():
    line = _why_not_level(np.array([0.0, 0.0, -9.80]), 9.7968, 0.2)
    assert "the vehicle moves" in line and "Df_acc" not in line
