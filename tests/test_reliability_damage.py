"""Random damage (truncation, bit flips, huge values, NaN/inf, swapped lines, random bytes) fed to
every D.2 reader and to the ini reader: the answer is a NavlabError naming the file, or data that
passes every documented check; never another exception, never a hang (each case runs under a time
limit: an interval timer raises in Python code, and the elapsed time is checked)."""

from __future__ import annotations

import contextlib
import signal
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navlab.core import datafiles as D
from navlab.core.errors import NavlabError
from navlab.sensors import files as sensor_files

TIME_LIMIT_S = 10.0
_SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                     suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@contextlib.contextmanager
def time_limit(seconds: float):
    """Raise TimeoutError when the block runs longer than ``seconds`` (checked again at exit)."""
    def stop(signum, frame):
        raise TimeoutError(f"took more than {seconds} s")
    old = signal.signal(signal.SIGALRM, stop)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    t0 = time.perf_counter()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert time.perf_counter() - t0 < seconds


# ------------------------------------------------------------------------ valid base files ----
def _sensor_arrays(sensor: str, n: int, rng) -> tuple[np.ndarray, dict]:
    """A valid time vector (N,) and the measurement arrays of ``sensor``."""
    h = {"IMU": 0.01, "posm": 5.0, "depthm": 0.5, "DVL": 1.0, "cmps": 0.4}[sensor]
    tv = h * np.arange(1, n + 1) + 0.003 * rng.random()
    if sensor == "IMU":
        return tv, {"sav_delta_theta_gyro_m": rng.normal(0, 1e-3, (n, 3)),
                    "sav_delta_v_acc_m": np.column_stack([rng.normal(0, 1e-3, (n, 2)),
                                                          -9.81 * h + rng.normal(0, 1e-3, n)])}
    if sensor == "posm":
        lat, lon = 1.0 + rng.normal(0, 1e-6, n), 0.2 + rng.normal(0, 1e-6, n)
        n_E = np.column_stack([np.sin(lat), np.cos(lat) * np.sin(lon), -np.cos(lat) * np.cos(lon)])
        return tv, {"sav_n_E_posm_m": n_E}
    if sensor == "depthm":
        return tv, {"sav_z_depthm_m": 50 + rng.normal(0, 0.1, n)}
    if sensor == "DVL":
        return tv, {"sav_v_EB_B_DVL_m": np.column_stack([2 + rng.normal(0, 0.01, n),
                                                          rng.normal(0, 0.01, (n, 2))])}
    return tv, {"sav_yaw_north_cmps_m": np.mod(1.5 + rng.normal(0, 0.01, n), 2 * np.pi)}


def _base_files(sensor: str, n: int) -> dict:
    """{file name: bytes} of a valid sensor (``n`` rows)."""
    with tempfile.TemporaryDirectory() as d:
        tv, arrays = _sensor_arrays(sensor, n, np.random.default_rng(n))
        sensor_files.write_sensor(d, sensor, tv, **arrays)
        return {p.name: p.read_bytes() for p in Path(d).iterdir()}


#: (sensor, rows): small files take the Python parser, the IMU at 3000 rows (> 64 KB per file)
#: the compiled one.
CASES = [("IMU", 40), ("IMU", 3000), ("posm", 30), ("depthm", 50), ("DVL", 40), ("cmps", 50)]
BASES = {c: _base_files(*c) for c in CASES}

_BAD_TOKENS = (b"1e300", b"-1e308", b"1e999", b"nan", b"NaN", b"inf", b"-inf", b"1e-400",
               b"0x1p3", b"1_000", b"--1", b".", b"e5", b"1e", b"\x00", b"\xff\xfe")


@st.composite
def damage(draw, data: bytes) -> bytes:
    """``data`` after 1-3 random damages."""
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["truncate", "flip", "token", "swap", "insert", "delete"]))
        n = len(data)
        if n == 0:
            break
        if kind == "truncate":
            data = data[:draw(st.integers(0, n - 1))]
        elif kind == "flip":
            i = draw(st.integers(0, n - 1))
            data = data[:i] + bytes([data[i] ^ (1 << draw(st.integers(0, 7)))]) + data[i + 1:]
        elif kind == "token":
            toks = data.split(b" ")
            i = draw(st.integers(0, len(toks) - 1))
            tail = b"\n" if toks[i].endswith(b"\n") else b""
            toks[i] = draw(st.sampled_from(_BAD_TOKENS)) + tail
            data = b" ".join(toks)
        elif kind == "swap":
            lines = data.split(b"\n")
            i, j = (draw(st.integers(0, len(lines) - 1)) for _ in range(2))
            lines[i], lines[j] = lines[j], lines[i]
            data = b"\n".join(lines)
        elif kind == "insert":
            i = draw(st.integers(0, n))
            data = data[:i] + draw(st.binary(min_size=1, max_size=8)) + data[i:]
        else:
            i = draw(st.integers(0, n - 1))
            data = data[:i] + data[i + draw(st.integers(1, 40)):]
    return data


def _check_valid(sd: D.SensorData) -> None:
    """Everything docs/data-files.md promises about data read without an error."""
    tv = sd.tv
    assert tv.ndim == 1 and tv.size > 0 and np.isfinite(tv).all()
    assert (np.diff(tv) > 0).all() and np.abs(tv).max() <= D.TIME_LIMIT_S
    limits = sensor_files.sensor_limits(sd.sensor)
    for stem, m in sd.values.items():
        assert m.shape[0] == tv.size and np.isfinite(m).all()
        lim = limits[stem + ".txt"]            # every D.2 measurement file has its range
        q = D.limit_quantity(m, tv, lim)
        assert ((q >= lim.low) & (q <= lim.high)).all()


@pytest.mark.parametrize("case", CASES, ids=[f"{s}-{n}" for s, n in CASES])
@_SETTINGS
@given(data=st.data())
def test_damaged_D2_files_give_a_clear_error_or_valid_data(case, data):
    sensor, _ = case
    files = dict(BASES[case])
    name = data.draw(st.sampled_from(sorted(files)), label="file")
    files[name] = data.draw(damage(files[name]), label="damaged")
    with tempfile.TemporaryDirectory() as d:
        for n, b in files.items():
            (Path(d) / n).write_bytes(b)
        with time_limit(TIME_LIMIT_S):
            try:
                sd = sensor_files.read_sensor(d, sensor)
            except NavlabError as err:
                assert err.file is not None and Path(err.file).name in files, err
                return
        _check_valid(sd)


def _other_bases() -> dict:
    """start_time.txt (D.2 with the sensors in data/) and initial_P_KF_u.txt (D.2.6)."""
    rng = np.random.default_rng(5)
    a = rng.normal(size=(9, 9))
    with tempfile.TemporaryDirectory() as d:
        D.write_start_time(d, 1.7e9 + 0.25)
        D.write_covariance(Path(d) / D.COVARIANCE_FILE, a @ a.T + 9 * np.eye(9))
        return {p.name: p.read_bytes() for p in Path(d).iterdir()}


OTHER = _other_bases()


@pytest.mark.parametrize("name", sorted(OTHER))
@_SETTINGS
@given(data=st.data())
def test_damaged_start_time_and_covariance_give_a_clear_error_or_valid_data(name, data):
    raw = data.draw(damage(OTHER[name]), label="damaged")
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / name).write_bytes(raw)
        with time_limit(TIME_LIMIT_S):
            try:
                if name == D.START_TIME_FILE:
                    t, found = D.read_start_time(d)
                    assert found and np.isfinite(t)
                else:
                    P = D.read_covariance(Path(d) / name)
                    assert np.isfinite(P).all() and (np.abs(P - P.T) <= 1e-12 * np.abs(P).max()).all()
            except NavlabError as err:
                assert err.file is not None and Path(err.file).name == name, err


# ----------------------------------------------------------------------------- ini files ----
def _ini_base() -> bytes:
    from navlab.sensors.configs import SimulatorConfig
    from navlab.core.config.base import header_lines, template_items
    from navlab.core.ini import format_ini
    return format_ini(template_items(SimulatorConfig), header_lines(SimulatorConfig)).encode()


INI_BASE = _ini_base()
INI_BASES = {"utf-8": INI_BASE, "utf-16": INI_BASE.decode().encode("utf-16"),
             "utf-16-le": INI_BASE.decode().encode("utf-16-le")}


@pytest.mark.parametrize("encoding", sorted(INI_BASES))
@_SETTINGS
@given(data=st.data())
def test_damaged_ini_gives_a_clear_error_or_a_checked_config(encoding, data):
    import warnings
    from navlab.sensors.configs import SimulatorConfig
    from navlab.core.config.base import config_from_ini
    from navlab.core.ini import read_ini
    raw = data.draw(st.one_of(damage(INI_BASES[encoding]), st.binary(max_size=600)),
                    label="damaged")
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "simulator.ini"
        p.write_bytes(raw)
        with time_limit(TIME_LIMIT_S), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                cfg = config_from_ini(SimulatorConfig, read_ini(p))
            except NavlabError as err:
                assert err.file is not None and Path(err.file).name == "simulator.ini", err
                return
    assert np.isfinite(cfg.h) and cfg.h > 0          # "step" check held


def test_the_damage_strategy_reaches_both_outcomes():
    """The tests above are not vacuous: the damages give errors and also valid data."""
    outcomes = set()

    @settings(max_examples=80, deadline=None, derandomize=True)
    @given(data=st.data())
    def run(data):
        files = dict(BASES[("DVL", 40)])
        name = data.draw(st.sampled_from(sorted(files)))
        files[name] = data.draw(damage(files[name]))
        with tempfile.TemporaryDirectory() as d:
            for n, b in files.items():
                (Path(d) / n).write_bytes(b)
            try:
                sensor_files.read_sensor(d, "DVL")
                outcomes.add("valid")
            except NavlabError:
                outcomes.add("error")
    run()
    assert outcomes == {"valid", "error"}
