"""navlab-preproc's bottom lock from a seabed depth file (preproc.ini ``DVL_seabed_depth_file``,
navlab.preproc.seabed): the CSV fixture import (tests/data/csv/) with seabed files written here
whose depths put known DVL rows above the DVL's range, its combination with the DVL's status and
altitude columns, rows outside the file's span, and bad input (the reader under hypothesis:
damaged lines and unsorted times name the line).  The HUGIN raw-log path is in
tests/test_preproc_run.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_csv_import import DATA, DEPTH, DVL, GNSS, HRP, INS, T0, _workdir

from navlab.core.datafiles import read_seabed_depth
from navlab.core.errors import ConfigError, DataFileError
from navlab.preproc.run import run_preproc
from navlab.sensors import files as sensor_files

# the fixture's DVL rows are at T0 + 0, 0.5, ... 2.5 s (UTC): 1.0 has the -32768 marker and
# 2.0 a high figure of merit (dropped), 1.5 two good beams (no bottom lock by its status)
COMMON = dict(**INS, **GNSS, **DVL, **HRP, IMU_orientation_roll_deg=180.0,
              wp_posm_velocity_limit=50, std_w_GPS_fxd_x=0.0, std_w_GPS_fxd_y=0.0,
              wht_part_GPS=1.0, col_part_GPS=0.0, csv_DVL_max_altitude_m=100.0)


def _depth_file(tmp_path):
    """Depth 50 m .. 50.35 m every 0.5 s over T0 - 0.25 .. T0 + 3.25 (relative ms)."""
    p = tmp_path / "depth.txt"
    ms = np.arange(-500, 3001, 500)
    p.write_text("".join(f"{m}\t{50 + 1e-4 * (m + 500):.3f}\n" for m in ms))
    return dict(DEPTH, csv_depthm_file=str(p))


def _seabed(tmp_path, rows, name="seabed.txt"):
    p = tmp_path / name
    p.write_text("% UNIX time [s], seabed depth [m]\n"
                 + "".join(f"{T0 + t:.3f} {d}\n" for t, d in rows))
    return p.name


# seabed 120 m (altitude ~70 m) except 200 m around T0 + 0.5 (altitude ~150 m > 100 m)
DEEP_AT_05 = [(-10, 120), (0.3, 120), (0.4, 200), (0.6, 200), (0.7, 120), (10, 120)]


def _run(wd):
    run_preproc(wd, import_format="csv", batch=True, quiet=True)
    d = wd / "data"
    have = sensor_files.present_sensors(d)
    tv = {k: sensor_files.read_sensor(d, k).tv.tolist() for k in ("DVL", "DVLwt") if k in have}
    return tv, (wd / "preproc_log.txt").read_text()


@pytest.mark.slow
def test_seabed_file_puts_rows_above_range_to_water_track_or_drops_them(tmp_path):
    for wt in (1, 0):
        wd = _workdir(tmp_path / f"wt{wt}", **COMMON, **_depth_file(tmp_path),
                      DVL_water_track=wt, DVL_seabed_depth_file="seabed.txt")
        _seabed(wd, DEEP_AT_05)
        tv, log = _run(wd)
        assert tv["DVL"] == pytest.approx([0.0, 2.5])
        what = "written as water track" if wt else "dropped"
        assert ("DVL: 1 row(s) with altitude above 100 m (seabed depth file seabed.txt) "
                + what) in log
        if wt:   # 0.5 by the seabed, 1.5 by its status
            assert tv["DVLwt"] == pytest.approx([0.5, 1.5])
        else:
            assert "DVLwt" not in tv


def test_without_the_key_nothing_changes(tmp_path):
    wd = _workdir(tmp_path, **COMMON, **_depth_file(tmp_path), DVL_water_track=1)
    _seabed(wd, DEEP_AT_05)                      # present but not named in preproc.ini
    tv, log = _run(wd)
    assert tv == {"DVL": pytest.approx([0.0, 0.5, 2.5]), "DVLwt": pytest.approx([1.5])}
    assert "seabed depth file" not in log


@pytest.mark.slow
def test_seabed_combines_with_the_altitude_column_and_rows_outside_its_span(tmp_path):
    """A row is bottom lock only if the status, the altitude column and the seabed file all say
    so; rows outside the file's span keep the column's and status's verdict (counted)."""
    rows = (DATA / "dvl_rdi.csv").read_text().splitlines()
    alt = ["Alt (m)", "50", "60", "70", "80", "250", "150.5"]   # 2.5 above 100 m by the column
    p = tmp_path / "dvl_alt.csv"
    p.write_text("\n".join(f"{r},{a}" for r, a in zip(rows, alt)) + "\n")
    kw = dict(COMMON, csv_DVL_file=str(p), csv_DVL_altitude_column="Alt (m)")
    wd = _workdir(tmp_path / "a", **kw, **_depth_file(tmp_path), DVL_water_track=1,
                  DVL_seabed_depth_file="sb.txt")
    _seabed(wd, DEEP_AT_05, "sb.txt")           # the seabed: 0.5 high, 2.5 low (70 m)
    tv, log = _run(wd)
    assert tv == {"DVL": pytest.approx([0.0]), "DVLwt": pytest.approx([0.5, 1.5, 2.5])}
    # a file spanning T0 + 0.2 .. 2.2 only: 0 and 2.5 are outside (kept as their flags say)
    wd = _workdir(tmp_path / "b", **kw, **_depth_file(tmp_path), DVL_water_track=1,
                  DVL_seabed_depth_file="sb.txt")
    _seabed(wd, [(0.2, 200), (2.2, 200)], "sb.txt")
    tv, log = _run(wd)
    assert tv == {"DVL": pytest.approx([0.0]), "DVLwt": pytest.approx([0.5, 1.5, 2.5])}
    assert "DVL: 2 row(s) outside the span of the seabed depth file sb.txt" in log
    assert "DVL: 1 row(s) with altitude above 100 m (seabed depth file sb.txt)" in log
    # times after start_time instead of UNIX times: no row inside, a warning
    wd = _workdir(tmp_path / "c", **kw, **_depth_file(tmp_path), DVL_water_track=1,
                  DVL_seabed_depth_file="sb.txt")
    (wd / "sb.txt").write_text("0 200\n3 200\n")
    tv, log = _run(wd)
    assert tv == {"DVL": pytest.approx([0.0, 0.5]), "DVLwt": pytest.approx([1.5, 2.5])}
    assert "WARNING: DVL: no row within the span of sb.txt" in log


def test_bad_input_is_one_error_naming_file_line_and_key(tmp_path):
    wd = _workdir(tmp_path / "missing", **COMMON, **DEPTH, DVL_seabed_depth_file="nope.txt")
    with pytest.raises(ConfigError, match=r"preproc\.ini:\d+: DVL_seabed_depth_file: file not "
                       r"found: .*nope\.txt"):
        run_preproc(wd, import_format="csv", batch=True, quiet=True)
    wd = _workdir(tmp_path / "bad", **COMMON, **DEPTH, DVL_seabed_depth_file="sb.txt")
    (wd / "sb.txt").write_text(f"{T0} 120\n{T0 + 1} 12O\n")
    with pytest.raises(DataFileError, match=r"sb\.txt:2: DVL_seabed_depth_file: "):
        run_preproc(wd, import_format="csv", batch=True, quiet=True)
    # no depth rows in the import (no depth log, no posm height column)
    wd = _workdir(tmp_path / "nodepth", **dict(COMMON, csv_posm_height_column=""),
                  DVL_seabed_depth_file="sb.txt")
    _seabed(wd, DEEP_AT_05, "sb.txt")
    with pytest.raises(ConfigError, match=r"DVL_seabed_depth_file: the vehicle's depth is "
                       "needed"):
        run_preproc(wd, import_format="csv", batch=True, quiet=True)
    assert not (wd / "data" / "DVL_tv.txt").exists()


_GOOD = st.lists(st.tuples(st.floats(0, 1e3), st.floats(0, 1e4)), min_size=2, max_size=12)


@settings(max_examples=60, deadline=None)
@given(rows=_GOOD, k=st.integers(0, 11), damage=st.sampled_from(
    ["x", "1 2 3", "nan", "1e400", "12,5", "-"]))
def test_reader_names_the_damaged_line(tmp_path_factory, rows, k, damage):
    t = np.cumsum([1.0 + a for a, _ in rows])
    lines = [f"{float(ti)!r} {d!r}" for ti, (_, d) in zip(t, rows)]
    k = k % len(lines)
    lines[k] = (f"{float(t[k])!r} {damage}" if damage not in ("1 2 3",) else damage)
    p = tmp_path_factory.mktemp("sb") / "sb.txt"
    p.write_text("% header comment\n" + "\n".join(lines) + "\n")
    with pytest.raises(DataFileError) as err:
        read_seabed_depth(p)
    assert err.value.line == k + 2 and err.value.file == str(p)


@settings(max_examples=60, deadline=None)
@given(rows=_GOOD, k=st.integers(1, 11), back=st.floats(0, 10))
def test_reader_refuses_times_not_increasing_at_their_line(tmp_path_factory, rows, k, back):
    t = np.cumsum([1.0 + a for a, _ in rows])
    k = 1 + (k - 1) % (len(t) - 1)
    t[k] = t[k - 1] - back                       # not after the one before
    p = tmp_path_factory.mktemp("sb") / "sb.txt"
    p.write_text("".join(f"{float(ti)!r} {d!r}\n" for ti, (_, d) in zip(t, rows)))
    with pytest.raises(DataFileError, match="not strictly increasing") as err:
        read_seabed_depth(p)
    assert err.value.line == k + 1


@settings(max_examples=40, deadline=None)
@given(rows=_GOOD)
def test_reader_round_trip(tmp_path_factory, rows):
    t = np.cumsum([1.0 + a for a, _ in rows])
    p = tmp_path_factory.mktemp("sb") / "sb.txt"
    p.write_text("".join(f"{float(ti)!r} {d!r}\n" for ti, (_, d) in zip(t, rows))[:-1])   # no final \n
    m = read_seabed_depth(p)
    assert m.shape == (len(t), 2) and np.array_equal(m[:, 0], t)
    assert np.array_equal(m[:, 1], [d for _, d in rows])
    one = p.with_name("one.txt")
    one.write_text("1 2\n")
    with pytest.raises(DataFileError, match="at least two"):
        read_seabed_depth(one)
    assert not math.isnan(m[0, 1])
