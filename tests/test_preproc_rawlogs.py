"""Raw-log cleaning (navlab.preproc.rawlogs, docs/raw-logs.md): a record re-sent later with the
time stamp of an earlier row is dropped (the first row kept), never "repaired" into an extra
sample."""

from __future__ import annotations

import numpy as np

from navlab.preproc import rawlogs as R

T0 = 1234567890


def _imu_lines(n=200, dt=0.01):
    return [f"{T0 + k * dt:.6f} {k}e-6 {2 * k}e-6 0 0 0 -0.098" for k in range(1, n + 1)]


def _table(lines, key="IMU", name="IMUInertialData0001.txt"):
    tb, iss = R.parse_raw_text("\n".join(lines) + "\n", R.RAW_FORMATS[key], name)
    assert not iss
    return tb


def test_non_adjacent_exact_repeat_is_dropped_not_repaired():
    lines = _imu_lines()
    lines.insert(110, lines[59])                     # line 60 re-sent 50 lines later (line 111)
    out, iss = R.order_rows(_table(lines), repair_time=True)
    assert len(out) == 200                           # no extra sample
    np.testing.assert_allclose(out.t_after(T0), 0.01 * np.arange(1, 201), rtol=0, atol=1e-9)
    assert out.values[:, 0].tolist() == [float(f"{k}e-6") for k in range(1, 201)]  # each once
    assert [(i.kind, i.line) for i in iss] == [("duplicate", 111)]
    assert "IMUInertialData0001.txt:60" in iss[0].text and "repeated line" in iss[0].text
    assert str(iss[0]).startswith("IMUInertialData0001.txt:111: duplicate")


def test_repeated_time_with_other_values_keeps_the_first_row():
    lines = _imu_lines()
    t60, rest = lines[59].split(None, 1)
    lines.insert(110, f"{t60} 9e-3 9e-3 9e-3 0 0 -0.098")   # same time as line 60, other values
    lines.insert(5, lines[4])                                 # plus an adjacent exact repeat
    out, iss = R.order_rows(_table(lines), repair_time=True)
    assert len(out) == 200
    assert out.values[59, 0] == 60e-6 and not np.any(out.values[:, 0] == 9e-3)
    assert sorted((i.kind, i.line) for i in iss) == [("duplicate", 6), ("duplicate", 112)]
    other = next(i for i in iss if i.line == 112)
    assert "other values" in other.text and "IMUInertialData0001.txt:61" in other.text


def test_repeat_across_files_names_both_files():
    a = _table(_imu_lines(100), name="IMUInertialData0001.txt")
    later = _imu_lines(150)[100:]
    later.insert(20, _imu_lines(100)[10])            # file 2 re-sends a row of file 1
    b = _table(later, name="IMUInertialData0002.txt")
    out, iss = R.order_rows(R.concat_tables(R.RAW_FORMATS["IMU"], [a, b]), repair_time=True)
    assert len(out) == 150 and np.all(np.diff(out.t_after(T0)) > 0)
    assert [(i.kind, i.line) for i in iss] == [("duplicate", 21)]
    assert iss[0].file == "IMUInertialData0002.txt" and "IMUInertialData0001.txt:11" in iss[0].text


def test_backwards_stamp_is_still_repaired_for_the_imu():
    lines = _imu_lines(20)
    lines[9] = f"{T0 - 5:.6f} " + lines[9].split(None, 1)[1]   # clock glitch: a new, wrong time
    out, iss = R.order_rows(_table(lines), repair_time=True)
    assert len(out) == 20 and [i.kind for i in iss] == ["repaired"]
    np.testing.assert_allclose(out.t_after(T0)[9], 0.10, atol=1e-9)


def test_first_of_time():
    tb = _table(["1234567890.5 1", "1234567891.0 2", "1234567890.5 3", "1234567890.5 1",
                 "1234567892.0 4"], key="depthm", name="d")
    np.testing.assert_array_equal(R.first_of_time(tb), [-1, -1, 0, 0, -1])
