"""navlab-allan's CSV input and argument parsing (hypothesis): --columns, delimiters, header or
not, units, bad lines, irregular steps; --help and the missing working directory."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from navlab import cli
from navlab.core.errors import NavlabError
from navlab.preproc.allan_run import (ACC_UNITS, GYRO_UNITS, TIME_UNITS, parse_axes,
                                      parse_columns, read_csv_record)

_NAME = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_XYZ", min_size=1, max_size=8)
_SETTINGS = settings(max_examples=40, deadline=None,
                     suppress_health_check=[HealthCheck.function_scoped_fixture])


@given(st.lists(_NAME, min_size=7, max_size=7, unique_by=str.lower), st.booleans())
@_SETTINGS
def test_parse_columns_names_round_trip(names, blanks):
    spec = (" " if blanks else ", ").join(names)
    assert parse_columns(spec) == names


@given(st.permutations(list(range(1, 8))), st.booleans())
@_SETTINGS
def test_parse_columns_numbers_are_zero_based(nums, brackets):
    spec = " ".join(map(str, nums))
    assert parse_columns(f"[{spec}]" if brackets else spec) == [n - 1 for n in nums]


@given(st.text(max_size=40))
@_SETTINGS
def test_parse_columns_any_text_is_seven_columns_or_a_user_error(text):
    try:
        cols = parse_columns(text)
    except NavlabError as err:
        assert "--columns" in str(err)
    else:
        assert len(cols) == 7


@given(st.text(max_size=20))
@_SETTINGS
def test_parse_axes_any_text_is_axes_or_a_user_error(text):
    try:
        axes = parse_axes(text)
    except NavlabError as err:
        assert "unknown axis" in str(err)
    else:
        assert set(axes) <= {"gyro_x", "gyro_y", "gyro_z", "acc_x", "acc_y", "acc_z"}


@given(delim=st.sampled_from([",", ";", "\t", " "]), order=st.permutations(list(range(7))),
       header=st.booleans(), n=st.integers(3, 15), h=st.sampled_from([0.01, 0.005, 0.1]),
       tu=st.sampled_from(sorted(TIME_UNITS)), gu=st.sampled_from(sorted(GYRO_UNITS)),
       au=st.sampled_from(sorted(ACC_UNITS)), seed=st.integers(0, 2**16))
@_SETTINGS
def test_csv_round_trip(tmp_path, delim, order, header, n, h, tu, gu, au, seed):
    rng = np.random.default_rng(seed)
    omg = rng.normal(0, 0.01, (n, 3))                   # rad/s
    f = rng.normal(0, 0.1, (n, 3)) + [0, 0, -9.81]     # m/s^2
    t = 1000.0 + np.arange(n) * h
    table = np.column_stack([t / TIME_UNITS[tu], omg / GYRO_UNITS[gu], f / ACC_UNITS[au]])
    names = ["time", "wx", "wy", "wz", "fx", "fy", "fz"]
    file_cols = [names[i] for i in order]               # the file's column order
    lines = [delim.join(file_cols)] if header else []
    lines += [delim.join(repr(float(row[names.index(c)])) for c in file_cols) for row in table]
    path = tmp_path / f"imu_{seed}.csv"
    path.write_text("\n".join(lines) + "\n")
    cols = names if header else [file_cols.index(c) for c in names]
    rec = read_csv_record(path, cols, delimiter="auto" if delim != " " else "space",
                          time_unit=tu, gyro_unit=gu, acc_unit=au)
    assert rec.h == pytest.approx(h, rel=1e-9)
    np.testing.assert_allclose(rec.omg_IB_B, omg, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(rec.f_IB_B, f, rtol=1e-12)


def _si_file(path, t, rows_extra=()):
    lines = ["t_gpst_unix_s,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_radps,gyro_y_radps,"
             "gyro_z_radps,temp"]
    lines += [f"{float(ti)!r},0.01,0.02,-9.8,0.001,0.002,0.003,25" for ti in t]
    lines[3:3] = list(rows_extra)
    path.write_text("\n".join(lines) + "\n")


def test_si_header_default_bad_lines_and_irregular_steps(tmp_path):
    path = tmp_path / "si.csv"
    _si_file(path, np.arange(10) * 0.01, ["garbage,line", "1,2,3,4,5,6,x,8"])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = read_csv_record(path)
    assert "2 lines skipped (first: line 4" in str(w[0].message)
    assert rec.omg_IB_B.shape == (10, 3) and rec.f_IB_B[0, 2] == -9.8
    t = np.arange(10) * 0.01
    t[6:] += 0.5                                          # a gap
    _si_file(path, t)
    with pytest.raises(NavlabError, match="the step is not constant: 0.51 s at t = 0.05 s"):
        read_csv_record(path)
    with pytest.raises(NavlabError, match="no column 'omega'"):
        read_csv_record(path, ["t_gpst_unix_s", "omega", "b", "c", "d", "e", "f"])
    with pytest.raises(NavlabError, match="column 9 asked for, the file has 8"):
        read_csv_record(path, [8, 1, 2, 3, 4, 5, 6])
    with pytest.raises(NavlabError, match="unknown unit 'rpm'"):
        read_csv_record(path, gyro_unit="rpm")
    (tmp_path / "empty.csv").write_text("\n\n")
    with pytest.raises(NavlabError, match="no data line"):
        read_csv_record(tmp_path / "empty.csv")


def test_help_and_missing_workdir(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main_allan(["--help"])
    assert exc.value.code == 0 and "navlab-allan" in capsys.readouterr().out
    assert cli.main_allan(["-C", str(tmp_path / "nope")]) == cli.EXIT_USER_ERROR
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("navlab-allan: error:") and "does not exist" \
        in err[0]


def test_columns_option_of_the_command(tmp_path, capsys):
    assert cli.main_allan(["-C", str(tmp_path), "--imu-csv", str(tmp_path / "x.csv"),
                           "--columns", "1,2,3"]) == cli.EXIT_USER_ERROR
    assert "--columns needs 7 columns" in capsys.readouterr().err
    assert math.isclose(GYRO_UNITS["deg/h"] * 3600 * 180 / math.pi, 1.0)
