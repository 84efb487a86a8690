"""navlab.core.datafiles: exact text round trips, validation naming file and line, atomic writes.

References we did not write: Python's correctly rounded ``float()`` and ``'%.17g' %`` (C printf),
the guide's example files (5.2.1, 5.2.2, 5.3).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from navlab.sensors import files as sensor_files
from navlab.core import datafiles as D
from navlab.core import textfiles
from navlab.core import textcodec as C
from navlab.core.errors import DataFileError

FINITE = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True, width=64)
SPECIAL = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 2.225073858507201e-308,
           1.7976931348623157e308, -1.7976931348623157e308, 1e-300, 1e300, 0.1, 1 / 3,
           9007199254740993.0, 1e16, 1e17, 99999999999999999.0, 123456789012345678.0, 0.5, 1e23]


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def ref_text(a):
    a = np.asarray(a, dtype=float)
    a = a.reshape(len(a), -1)
    return "".join(" ".join("%.17g" % v for v in row) + "\n" for row in a).encode()


# ------------------------------------------------------------------------------ round trips ----
@settings(max_examples=150, deadline=None)
@given(hnp.arrays(np.float64, st.tuples(st.integers(1, 40), st.integers(1, 4)),
                  elements=FINITE | st.sampled_from(SPECIAL)))
def test_write_read_round_trip_is_bit_exact(tmp_path_factory, a):
    path = tmp_path_factory.mktemp("rt") / "m.txt"
    D.write_matrix(path, a)
    text = ref_text(a)
    assert path.read_bytes() == text                 # same text as C's %.17g
    assert C._format_fast(a) == text                 # the numba kernel (used for large arrays)
    b = D.read_matrix(path, a.shape[1])
    b = b.reshape(a.shape)
    assert np.array_equal(bits(b), bits(a))          # incl. -0.0 and subnormals
    assert np.array_equal(bits(C._parse_fast(text, path, a.shape[1], True)), bits(a))


def test_special_values_and_one_column_is_1d(tmp_path):
    a = np.array(SPECIAL)
    D.write_matrix(tmp_path / "s.txt", a)
    b = D.read_matrix(tmp_path / "s.txt")
    assert b.shape == (len(SPECIAL),)
    assert np.array_equal(bits(b), bits(a))
    assert (tmp_path / "s.txt").read_text().splitlines()[1] == "-0"


def test_random_bit_patterns_round_trip_and_match_printf():
    rng = np.random.default_rng(7)
    x = rng.integers(-2**63, 2**63 - 1, size=60000, dtype=np.int64).view(np.float64)
    x = x[np.isfinite(x)]
    x = np.concatenate([x, rng.standard_normal(60000) * 10.0 ** rng.integers(-30, 30, 60000)])
    text = D.format_matrix(x)
    assert text == ref_text(x)
    assert np.array_equal(bits(D.parse_matrix(text, ncols=1).ravel()), bits(x))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["", "-", "+"]), st.text("0123456789", min_size=1, max_size=25),
                          st.one_of(st.none(), st.text("0123456789", max_size=25)),
                          st.one_of(st.none(), st.integers(-400, 400))), min_size=1, max_size=30))
def test_parser_agrees_with_python_float(parts):
    tokens = [s + i + ("" if f is None else "." + f) + ("" if e is None else f"e{e}")
              for s, i, f, e in parts]
    data = "\n".join(tokens).encode()
    want = np.array([float(t) for t in tokens])
    for parse in (D.parse_matrix, C._parse_fast):
        got = parse(data, "x", 1, False).ravel()
        assert np.array_equal(bits(got), bits(want))


def test_comments_blank_lines_crlf_bom_tabs(tmp_path):
    p = tmp_path / "c.txt"
    p.write_bytes(b"\xef\xbb\xbf% header\r\n1\t2 3\r\n\r\n  4 5 6 # trailing\r\n# end\n")
    assert np.array_equal(D.read_matrix(p, 3), [[1, 2, 3], [4, 5, 6]])
    assert np.array_equal(C._parse_fast(p.read_bytes()[3:], p, 3, True), [[1, 2, 3], [4, 5, 6]])


LINE = st.one_of(
    st.lists(FINITE | st.sampled_from(SPECIAL), min_size=1, max_size=3).map(
        lambda r: " ".join("%.17g" % v for v in r)),
    st.sampled_from(["", "% a comment 1 2 3", "# 4 5", "  \t", "1 x2", "nan 1", "7 8 9 10"]))


@settings(max_examples=200, deadline=None)
@given(st.lists(LINE, min_size=1, max_size=40), st.integers(2, 7), st.sampled_from([None, 1, 2, 3]))
def test_parsing_in_pieces_gives_the_whole_text_parse(lines, pieces, ncols):
    """The text cut into pieces of whole lines, parsed by threads into one array: the same
    numbers, or the same error (file and line), as the text parsed in one piece and in Python."""
    data = "\n".join(lines).encode() + b"\n"

    def outcome(parse):
        try:
            return "ok", bits(parse())
        except DataFileError as e:
            return "error", str(e)

    whole = outcome(lambda: C._slow_parse(data, "p.txt", ncols, True))
    for k in (1, pieces):
        got = outcome(lambda: C._parse_fast(data, "p.txt", ncols, True, pieces=k))
        assert got[0] == whole[0]
        if got[0] == "ok":
            assert np.array_equal(got[1], whole[1])
        else:
            assert got[1] == whole[1]


def test_a_large_text_is_parsed_in_pieces_by_threads(monkeypatch):
    rng = np.random.default_rng(3)
    a = rng.standard_normal((30000, 3)) * [1e-4, 1.0, 1e3]
    text = b"% t x y\n" + D.format_matrix(a)
    monkeypatch.setattr(C, "PARSE_PIECE_BYTES", len(text) // 5)
    monkeypatch.setattr(C.numba.config, "NUMBA_NUM_THREADS", 3)
    assert C._parse_threads(len(text)) == 3
    assert len(C._pieces(text, 3)) == 3
    assert all(text[b - 1:b] == b"\n" for _, b in C._pieces(text, 3))
    assert np.array_equal(bits(D.parse_matrix(text, ncols=3)), bits(a))


# ---------------------------------------------------------------------- bad input -> file:line ----
def _err(path, fn=None, **kw):
    with pytest.raises(DataFileError) as ei:
        (fn or D.read_matrix)(path, **kw)
    return ei.value


@pytest.mark.parametrize("text, line, words", [
    ("1 2 3\n4 5 6\n7 8\n", 3, "2 columns"),
    ("1 2 3\n\n% c\n4 x5 6\n", 4, "'x5'"),
    ("1 2 3\n4 nan 6\n", 2, "NaN"),
    ("1 2 3\n4 5 -inf\n", 2, "infinite"),
    ("1 2 3\n4 5 1e999\n", 2, "infinite"),
    ("1 2 3\n4 5 6,\n", 2, "'6,'"),
    ("1 2 3\n4 5 0x10\n", 2, "'0x10'"),
])
def test_bad_content_names_file_and_line(tmp_path, text, line, words):
    p = tmp_path / "bad.txt"
    p.write_text(text)
    e = _err(p, ncols=3)
    assert e.file == str(p) and e.line == line
    assert words in str(e) and f"bad.txt:{line}" in str(e)
    with pytest.raises(DataFileError) as ei:                 # the kernel hands over to Python
        C._parse_fast(text.encode(), p, 3, True)
    assert str(ei.value) == str(e)


def test_bad_line_found_in_a_large_file(tmp_path):
    rows = [f"{i * 0.01!r} {i}.5 {-i}e-3" for i in range(50000)]
    rows[31234] = "1 2"
    p = tmp_path / "big.txt"
    p.write_text("\n".join(rows) + "\n")
    e = _err(p)
    assert e.line == 31235 and "2 columns, expected 3" in str(e)


@pytest.mark.parametrize("text", ["", "\n\n  \n", "% only a comment\n"])
def test_empty_file(tmp_path, text):
    p = tmp_path / "IMU_tv.txt"
    p.write_text(text)
    e = _err(p)
    assert "empty" in str(e) and e.file == str(p)


def test_missing_file(tmp_path):
    assert "not found" in str(_err(tmp_path / "nope.txt"))


def test_time_vector_not_increasing_names_first_offending_line(tmp_path):
    p = tmp_path / "posm_tv.txt"
    p.write_text("% times\n0.5\n1.5\n\n2.5\n2.5\n2\n")
    e = _err(p, D.read_tv)
    assert e.line == 6 and "not strictly increasing" in str(e)


def _write_imu(d, n=5, **override):
    tv = 0.01 * np.arange(1, n + 1)
    arrays = dict(sav_delta_theta_gyro_m=np.arange(3 * n).reshape(n, 3) * 1e-4,
                  sav_delta_v_acc_m=np.ones((n, 3)) * -0.0981)
    arrays.update(override)
    return tv, arrays, sensor_files.write_sensor(d, "IMU", tv, **arrays)


def test_sensor_round_trip_and_present_sensors(tmp_path):
    d = tmp_path / "data"
    tv, arrays, paths = _write_imu(d)
    assert sorted(p.name for p in paths) == ["IMU_tv.txt", "sav_delta_theta_gyro_m.txt",
                                             "sav_delta_v_acc_m.txt"]
    sensor_files.write_sensor(d, "depthm", [1.0, 2.0], sav_z_depthm_m=[10.0, 10.5])
    assert sensor_files.present_sensors(d) == ["IMU", "depthm"]
    s = sensor_files.read_sensor(d, "IMU")
    assert s.sensor == "IMU" and len(s) == 5 and np.array_equal(s.tv, tv)
    for k, a in arrays.items():
        assert np.array_equal(s.values[k], a) and s.files[k].name == k + ".txt"
    z = sensor_files.read_sensor(d, "depthm").values["sav_z_depthm_m"]
    assert z.shape == (2,) and z[1] == 10.5
    assert sensor_files.read_sensor(d, "DVL") is None


def test_sensor_files_case_insensitive(tmp_path):
    d = tmp_path / "data"
    d.mkdir()
    (d / "dvl_TV.txt").write_text("1\n2\n")
    (d / "SAV_v_EB_B_DVL_m.TXT").write_text("1 0 0\n1 0 0.1\n")
    assert sensor_files.present_sensors(d) == ["DVL"]
    assert sensor_files.read_sensor(d, "dvl").values["sav_v_EB_B_DVL_m"][1, 2] == 0.1
    sensor_files.write_sensor(d, "DVL", [1.0, 2.0, 3.0], sav_v_EB_B_DVL_m=np.zeros((3, 3)))
    assert sorted(os.listdir(d)) == ["SAV_v_EB_B_DVL_m.TXT", "dvl_TV.txt"]   # rewritten in place


def test_row_count_mismatch_names_both_files_and_the_line(tmp_path):
    d = tmp_path / "data"
    _write_imu(d)
    p = d / "sav_delta_v_acc_m.txt"
    p.write_text(p.read_text() + "1 2 3\n")
    e = _err(d, lambda path: sensor_files.read_sensor(path, "IMU"))
    assert e.file == str(p) and e.line == 6
    assert "6 rows" in str(e) and "IMU_tv.txt has 5" in str(e)
    t = d / "IMU_tv.txt"
    t.write_text(t.read_text() + "0.06\n0.07\n")
    p.write_text("\n".join(p.read_text().splitlines()[:5]) + "\n")
    e = _err(d, lambda path: sensor_files.read_sensor(path, "IMU"))
    assert e.file == str(t) and e.line == 6


def test_one_of_the_pair_missing_names_both(tmp_path):
    d = tmp_path / "data"
    _write_imu(d)
    (d / "sav_delta_v_acc_m.txt").unlink()
    e = _err(d, lambda path: sensor_files.read_sensor(path, "IMU"))
    assert "IMU_tv.txt" in str(e) and "sav_delta_v_acc_m.txt" in str(e)
    (d / "IMU_tv.txt").unlink()
    e = _err(d, lambda path: sensor_files.read_sensor(path, "IMU"))
    assert "IMU_tv.txt" in str(e) and "sav_delta_theta_gyro_m.txt" in str(e)


def test_write_sensor_rejects_bad_arrays(tmp_path):
    with pytest.raises(TypeError):
        sensor_files.write_sensor(tmp_path, "posm", [1.0], sav_n_E_posm=np.ones((1, 3)))
    with pytest.raises(ValueError):
        sensor_files.write_sensor(tmp_path, "posm", [1.0, 2.0], sav_n_E_posm_m=np.ones((2, 2)))
    with pytest.raises(DataFileError):
        sensor_files.write_sensor(tmp_path, "posm", [1.0, 1.0], sav_n_E_posm_m=np.ones((2, 3)))
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------------ atomic writes ----
def _no_temps(folder):
    return [p.name for p in Path(folder).iterdir() if p.name.endswith(".tmp")] == []


def test_crash_mid_write_keeps_old_file(tmp_path, monkeypatch):
    p = tmp_path / "x.txt"
    D.write_matrix(p, [1.0, 2.0])
    old = p.read_bytes()

    def crash(fd):
        raise OSError("disk on fire")
    monkeypatch.setattr(os, "fsync", crash)
    with pytest.raises(OSError):
        D.write_matrix(p, np.arange(1000.0))
    assert p.read_bytes() == old and _no_temps(tmp_path)


def test_write_many_replaces_none_unless_all_written(tmp_path, monkeypatch):
    d = tmp_path / "data"
    _write_imu(d)
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    real = textfiles._write_temp
    calls = []

    def flaky(path, data):
        calls.append(path.name)
        if len(calls) == 3:
            raise KeyboardInterrupt  # killed while writing the third temporary
        return real(path, data)
    monkeypatch.setattr(textfiles, "_write_temp", flaky)
    with pytest.raises(KeyboardInterrupt):
        _write_imu(d, n=7)
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before


# ---------------------------------------------------------------------- guide 5.1-5.3, D.2.6 ----
def test_guide_quality_intervals_example(tmp_path):
    p = tmp_path / D.sim_quality_intervals_name("DVL")
    p.write_text("50 70 0.1 0.1 0.1 0.05 0.05 0.05 600 600 600\n"
                 "100 130 0.3 0.3 0.3 0.05 0.05 0.05 60 60 60\n")       # guide 5.2.1
    q = D.read_quality_intervals(p, 3)
    assert np.array_equal(q.t0, [50, 100]) and np.array_equal(q.t1, [70, 130])
    assert np.array_equal(q.std_w, [[0.1] * 3, [0.3] * 3])
    assert np.array_equal(q.std_bias, [[0.05] * 3] * 2) and np.array_equal(q.T, [[600] * 3, [60] * 3])
    p.write_text("50 70 0.1 0.1\n")                                     # posm: noise only
    q = D.read_quality_intervals(p, 2)
    assert q.std_bias is None and q.T is None and q.std_w.shape == (1, 2)


@pytest.mark.parametrize("text, line, words", [
    ("50 70 0.1 0.1 0.1 0.05\n", 1, "expected 5, 8, 11"),
    ("50 70 0.1 0.1 0.1\n80 80 0.2 0.2 0.2\n", 2, "not after its start"),
    ("50 70 0.1 -0.1 0.1\n", 1, "negative"),
    ("50 70 0.1 0.1 0.1 1 1 1 600 0 600\n", 1, "time constant"),
])
def test_bad_quality_intervals(tmp_path, text, line, words):
    p = tmp_path / "DVL_sim_quality_intervals.txt"
    p.write_text(text)
    e = _err(p, D.read_quality_intervals, n_dim=3)
    assert e.line == line and words in str(e)


def test_guide_est_quality_example_and_writer(tmp_path):
    p = tmp_path / D.est_quality_name("DVL")
    rows = ["0.1 0.1 0.1 0.05 0.05 0.05 600 600 600"] * 3 + ["0.3 0.3 0.3 0.05 0.05 0.05 60 60 60"] * 2
    p.write_text("\n".join(rows) + "\n")                                # guide 5.2.2
    q = D.read_est_quality(p, 5, 3)
    assert q.std_w[3, 0] == 0.3 and q.T[0, 2] == 600 and q.t0 is None
    D.write_quality(tmp_path / "c.txt", q.std_w, q.std_bias, q.T)
    assert np.array_equal(np.loadtxt(tmp_path / "c.txt"), np.loadtxt(p))
    e = _err(p, D.read_est_quality, n_rows=6, n_dim=3)
    assert "5 rows" in str(e) and "6 measurements" in str(e)
    D.write_quality(tmp_path / "cmps_est_quality.txt", [0.01, 0.02])
    assert D.read_est_quality(tmp_path / "cmps_est_quality.txt", 2, 1).std_w.shape == (2, 1)
    with pytest.raises(ValueError):
        D.write_quality(tmp_path / "x.txt", [0.1], T=[60.0])


def test_zupt_intervals(tmp_path):
    p = tmp_path / D.ZUPT_FILE
    D.write_intervals(p, [[0, 60], [300, 360.5]])
    assert np.array_equal(D.read_intervals(p), [[0, 60], [300, 360.5]])
    p.write_text("0 60\n300 200\n")
    assert _err(p, D.read_intervals).line == 2
    p.write_text("0 60 1\n")
    assert _err(p, D.read_intervals).line == 1


def test_covariance(tmp_path):
    p = tmp_path / D.COVARIANCE_FILE
    rng = np.random.default_rng(1)
    A = rng.standard_normal((15, 15))
    P = A @ A.T
    D.write_covariance(p, P)
    assert np.array_equal(D.read_covariance(p), P)
    Q = P.copy()
    Q[3, 7] += 1e-3
    D.write_matrix(p, Q)
    e = _err(p, D.read_covariance)
    assert e.line == 4 and "P[4,8]" in str(e)
    D.write_matrix(p, np.ones((2, 3)))
    assert "square" in str(_err(p, D.read_covariance))
    D.write_matrix(p, np.array([[1.0, 2.0], [2.0, 1.0]]))              # eigenvalues 3, -1
    assert "semi-definite" in str(_err(p, D.read_covariance))


def test_start_time(tmp_path):
    d = tmp_path / "data"
    assert D.read_start_time(d) == (0.0, False)
    t = 1_069_234_567.123456789
    D.write_start_time(d, t)
    assert D.read_start_time(d) == (t, True)
    (d / "start_time.txt").write_text("1 2\n")
    assert "one number" in str(_err(d, D.read_start_time))


def test_tv_desired_and_truth_tables(tmp_path):
    p = tmp_path / D.tv_desired_name("posm")
    D.write_tv_desired(p, [0.0, 1.0, 2.5])
    assert np.array_equal(D.read_tv_desired(p), [0, 1, 2.5])
    truth = np.column_stack([np.arange(4.0), np.full(4, 1.1), np.full(4, 0.2), np.arange(4.0)])
    D.write_matrix(tmp_path / "true_position.txt", truth)
    assert np.array_equal(D.read_timed(tmp_path / "true_position.txt"), truth)
    D.write_matrix(tmp_path / "true_attitude.txt", truth[:, :3])
    assert "3 columns, expected 4" in str(_err(tmp_path / "true_attitude.txt", D.read_timed))
    assert set(D.EXPORT_FILES) == {f"{k}_{s}.txt" for k in ("position", "attitude", "velocity")
                                   for s in ("smooth", "realtime")}
    assert all(len(f.columns) == len(f.units) == 4 for f in {**D.EXPORT_FILES, **D.TRUTH_FILES}.values())


def test_write_text_atomic(tmp_path):
    p = D.write_text_atomic(tmp_path / "sub" / "a.txt", "héllo\n")
    assert p.read_text(encoding="utf-8") == "héllo\n" and _no_temps(p.parent)


def test_written_files_have_the_ordinary_mode(tmp_path):
    """Atomic writes must not leave files readable only by their owner (mkstemp's 0600)."""
    mask = os.umask(0o022)
    try:
        path = D.write_matrix(tmp_path / "x.txt", np.arange(6.0).reshape(2, 3))
    finally:
        os.umask(mask)
    assert (path.stat().st_mode & 0o777) == 0o644
