"""Raw sensor logs: the reader's robustness (navlab.preproc.rawlogs) and the writer's format
(navlab.simulator.rawlogs) against the reader's definition."""

from __future__ import annotations

import numpy as np

from navlab.preproc import rawlogs as R
from navlab.simulator import rawlogs as W


def _imu_lines(t0=1234567890, n=10, dt=0.1):
    return [f"{t0 + k * dt:.6f} {k}e-6 0 0 0 0 -0.98" for k in range(1, n + 1)]


def test_reader_and_writer_layouts_agree():
    for key, (prefix, ncols) in W.RAW_LAYOUT.items():
        fmt = R.RAW_FORMATS[key]
        assert fmt.ncols == ncols, key
        assert (fmt.prefix or fmt.merged) == prefix, key


def test_time_split_keeps_full_precision():
    text = "1700000000.123456 1 2 3 4 5 6\n1700000000.223456 1 2 3 4 5 6\n"
    tb, iss = R.parse_raw_text(text, R.RAW_FORMATS["IMU"], "f")
    assert not iss
    t = tb.t_after(1700000000)
    # exact decimal fractions, not the 2.4e-7 s resolution of a double near 1.7e9
    assert t[0] == 0.123456 and t[1] == 0.223456
    assert W.format_unix_times(1700000000.0, [0.123456, 7.5]) == ["1700000000.123456",
                                                                   "1700000007.500000"]
    assert W.format_unix_times(1700000000.5, [0.75]) == ["1700000001.250000"]


def test_truncated_garbage_and_empty_lines_are_skipped_and_listed():
    lines = _imu_lines(n=6)
    lines.insert(2, "% a header comment")
    lines.insert(4, "1234567890.35 GARBAGE 0 0 0 0 -0.98")
    lines.append("1234567890.7 1e-6 0 0")            # truncated last line
    tb, iss = R.parse_raw_text("\n".join(lines) + "\n", R.RAW_FORMATS["IMU"], "IMU1.txt")
    assert len(tb) == 6
    kinds = {(i.kind, i.line) for i in iss}
    assert ("garbage", 5) in kinds and ("columns", 9) in kinds
    assert all(i.file == "IMU1.txt" for i in iss)
    tb, iss = R.parse_raw_text("% only a header\n\n", R.RAW_FORMATS["DVL"], "DVL1.txt")
    assert len(tb) == 0 and [i.kind for i in iss] == ["empty"]
    tb, iss = R.parse_raw_text("1234567890.0 nan\n1234567891.0 3.5\n", R.RAW_FORMATS["depthm"], "d")
    assert len(tb) == 1 and iss[0].kind == "garbage" and iss[0].line == 1


def test_order_rows_drops_duplicates_and_backwards_stamps():
    t = [0, 1, 2, 2, 3, 1.5, 4, 5, 6]
    v = [0, 1, 2, 2, 3, 9, 4, 5, 6]          # row 3 repeats row 2 exactly; row 5 is backwards
    text = "".join(f"{1234567890 + a} {b}\n" for a, b in zip(t, v))
    tb, _ = R.parse_raw_text(text, R.RAW_FORMATS["depthm"], "d.txt")
    out, iss = R.order_rows(tb)
    assert out.t_after(1234567890).tolist() == [0, 1, 2, 3, 4, 5, 6]
    assert {(i.kind, i.line) for i in iss} == {("duplicate", 4), ("backwards", 6)}


def test_order_rows_repairs_an_imu_time_stamp_without_losing_the_increment():
    lines = _imu_lines(n=8)
    toks = lines[4].split(None, 1)
    lines[4] = "1234567880.000000 " + toks[1]      # clock glitch on one sample
    tb, _ = R.parse_raw_text("\n".join(lines), R.RAW_FORMATS["IMU"], "i")
    out, iss = R.order_rows(tb, repair_time=True)
    assert len(out) == 8
    np.testing.assert_allclose(out.t_after(1234567890), 0.1 * np.arange(1, 9), atol=1e-9)
    assert [i.kind for i in iss] == ["repaired"]
    assert out.text[4].startswith("1234567890.500000")
    # a far-forward stamp is one bad row too: the long run of good times wins
    lines = _imu_lines(n=8)
    lines[2] = "1234569999.000000 " + lines[2].split(None, 1)[1]
    tb, _ = R.parse_raw_text("\n".join(lines), R.RAW_FORMATS["IMU"], "i")
    out, iss = R.order_rows(tb)
    assert len(out) == 7 and iss[0].kind == "backwards" and iss[0].line == 3


def test_lis_is_longest():
    rng = np.random.default_rng(1)
    for _ in range(50):
        t = rng.integers(0, 20, size=rng.integers(1, 15)).astype(float)
        keep = R._lis_mask(t)
        kept = t[keep]
        assert np.all(np.diff(kept) > 0)
        # brute force longest strictly increasing subsequence length (DP)
        best = [1] * len(t)
        for i in range(len(t)):
            for j in range(i):
                if t[j] < t[i]:
                    best[i] = max(best[i], best[j] + 1)
        assert keep.sum() == max(best)


def test_gaps_are_reported_with_both_files(tmp_path):
    a = tmp_path / "DepthData0001.txt"
    b = tmp_path / "DepthData0002.txt"
    a.write_text("".join(f"{1234567890 + k} 10\n" for k in range(10)))
    b.write_text("".join(f"{1234567990 + k} 10\n" for k in range(10)))
    fmt = R.RAW_FORMATS["depthm"]
    tb = R.concat_tables(fmt, [R.read_raw_file(a, fmt, 0)[0], R.read_raw_file(b, fmt, 0)[0]])
    gaps = R.find_gaps(tb)
    assert len(gaps) == 1 and gaps[0].line == 1 and gaps[0].file == str(b)
    assert "91.000 s" in gaps[0].text and "DepthData0001.txt:10" in gaps[0].text


def test_find_sequential_files_case_and_range(tmp_path):
    for n in (1, 2, 3, 10):
        (tmp_path / f"dvldata{n:04d}.TXT").write_text("")
    (tmp_path / "DVLData_bad.txt").write_text("")
    found = R.find_sequential_files(tmp_path, "DVLData")
    assert [n for n, _ in found] == [1, 2, 3, 10]
    assert [n for n, _ in R.find_sequential_files(tmp_path, "DVLData", 2, 3)] == [2, 3]


def test_quality_numbers_invert_the_preproc_model():
    from navlab.core.config import PreprocConfig
    from navlab.preproc.quality import posm_quality, posm_quality_coefficients
    cfg = PreprocConfig.example()
    # the writer repeats the model's coefficients: they must be the same numbers
    for s in (1, 2, 3):
        a = posm_quality_coefficients(cfg, s)
        b = W._coefficients(cfg, s)
        for x, y in zip((a[0], a[1], a[3], a[4]), b):
            np.testing.assert_array_equal(x, y)
    rng = np.random.default_rng(3)
    K = 200
    source = np.where(rng.random(K) < 0.3, 2, 1)
    depth = rng.uniform(0, 500, K)
    # quality that the example model can express: draw numbers, compute stds, invert
    q1, q2 = rng.uniform(0.1, 3, K), rng.uniform(0.1, 3, K)
    q2[source == 2] = 0
    sw, sb, _ = posm_quality(cfg, source, q1, q2, depth)
    r1, r2 = W.quality_numbers(cfg, source, sw, sb, depth)
    sw2, sb2, _ = posm_quality(cfg, source, r1, r2, depth)
    np.testing.assert_allclose(sw2, sw, rtol=1e-9)
    # bias: the example model has no DGPS/HiPAP coloured part, so only the GPS rows depend on q
    np.testing.assert_allclose(sb2, sb, rtol=1e-9)
    assert np.all(r1 >= 0) and np.all(r2 >= 0)
