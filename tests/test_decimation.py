"""An aiding sensor used at a lower rate: estimator.ini ``<sensor>_rate_hz`` (navlab.sensors.decimation).

The mask against its definition (the first measurement in each ``[j / r, (j + 1) / r)``
interval of the time) on drawn time vectors; the keys with their default; the estimator's
inputs keep the chosen measurements with their quality-file rows and nothing else."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from legacy_fixtures import legacy_workdir, set_key
from navlab.core.errors import ConfigError
from navlab.core.textfiles import write_matrix
from navlab.estimator.inputs import read_inputs
from navlab.sensors import configs, files as sensor_files, registry
from navlab.sensors.decimation import decimation_mask, rate_key, sensor_rate


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1e4, allow_nan=False), min_size=0, max_size=60),
       st.sampled_from([0.1, 0.5, 1.0, 2.0, 3.0]))
def test_mask_keeps_the_first_of_each_interval(times, rate):
    """Exactly one measurement kept per occupied 1/rate interval, the first one in it."""
    tv = np.array(sorted(set(times)))
    keep = decimation_mask(tv, rate)
    bins = [math.floor(t * rate + 1e-9) for t in tv]
    first = {}
    for i, b in enumerate(bins):
        first.setdefault(b, i)
    assert sorted(np.flatnonzero(keep).tolist()) == sorted(first.values())


def test_rate_zero_keeps_everything_and_the_grid_is_fixed_in_time():
    """0 (the default) keeps every measurement; removing epochs (an outage) does not move the
    ones kept outside it."""
    tv = np.arange(0.0, 20.0, 0.25)
    assert decimation_mask(tv, 0.0).all()
    kept = tv[decimation_mask(tv, 0.5)]
    assert np.allclose(kept, np.arange(0.0, 20.0, 2.0))
    cut = tv[(tv < 5.3) | (tv > 9.1)]
    assert np.allclose(cut[decimation_mask(cut, 0.5)], [0, 2, 4, 9.25, 10, 12, 14, 16, 18])


def test_every_aiding_sensor_has_a_rate_key_with_default_0(tmp_path):
    """``<name>_rate_hz`` for each aiding sensor, none for the IMU; a pseudo-measurement's rate
    (``ZUPT_rate_hz``, ``NHC_rate_hz``) is its own definition's key, not a decimation key;
    default 0; a negative rate is a ConfigError naming the key."""
    fields = configs.estimator_config().__dataclass_fields__
    for s in registry.aiding_sensors():
        spec = fields[rate_key(s.name)].metadata["navlab"]
        assert spec.default == 0.0 and spec.unit == "Hz"
    assert rate_key("IMU") not in fields
    from navlab.sensors.decimation import rate_keys
    from navlab.sensors.zupt import ZUPT
    own = {k for k, _, _ in ZUPT.est_keys}
    assert rate_key("ZUPT") in own and rate_key("ZUPT") not in {
        k for k, _, _ in rate_keys(registry.aiding_sensors())}
    wd = legacy_workdir(tmp_path / "wd")
    cfg = configs.load_estimator_config(wd)              # a 2003 file without the keys loads
    assert sensor_rate(cfg, "posm") == 0.0
    set_key(wd / "Estimator.ini", "posm_rate_hz", -1)
    with pytest.raises(ConfigError, match="posm_rate_hz"):
        configs.load_estimator_config(wd)


def test_inputs_keep_the_decimated_rows_with_their_quality(tmp_path):
    """depthm at 4 Hz with a quality file, used at 1 Hz: the filter's inputs hold every fourth
    measurement, each with its own quality row."""
    wd = legacy_workdir(tmp_path / "wd")
    ini = wd / "Estimator.ini"
    set_key(ini, "use_entire_IMU_interval", 1)
    set_key(ini, "initial_P_KF_from_file", 0)
    d = wd / "data"
    d.mkdir()
    t_imu = np.arange(0.0, 10.0001, 0.01)
    sensor_files.write_sensor(d, "IMU", t_imu,
                              sav_delta_theta_gyro_m=np.zeros((t_imu.size, 3)),
                              sav_delta_v_acc_m=np.tile([0.0, 0.0, -0.0981], (t_imu.size, 1)))
    tv = np.arange(0.25, 9.9, 0.25)
    z = 100.0 + tv
    sensor_files.write_sensor(d, "depthm", tv, sav_z_depthm_m=z)
    std = 0.01 + 0.001 * np.arange(tv.size)
    write_matrix(wd / "depthm_est_quality.txt", std[:, None])
    full = read_inputs(wd).series["depthm"]
    assert full.tv.size == tv.size and np.allclose(full.std_w[:, 0], std)
    set_key(ini, "depthm_rate_hz", 1)
    ser = read_inputs(wd).series["depthm"]
    keep = np.isclose(tv % 1.0, 0.0) | (tv == 0.25)    # 0.25, 1, 2, ...: first in each second
    assert np.allclose(ser.tv, tv[keep]) and ser.tv.size == 10
    assert np.allclose(ser.values[:, 0], z[keep])
    assert np.allclose(ser.std_w[:, 0], std[keep])
    assert ser.std_b.shape[0] == ser.T_b.shape[0] == ser.tv.size
