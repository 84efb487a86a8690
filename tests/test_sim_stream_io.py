"""The simulator's writing side (issue 15): every block appended is handed to the disk at once
(a hint, the bytes unchanged), and an error found in a writer thread stops the run without
replacing anything."""

from __future__ import annotations

import numpy as np
import pytest

from navlab.core import streams
from navlab.core.errors import DataFileError
from navlab.simulator.run import run_simulator

from kf_helpers import set_key
from test_sim_run import make_workdir


def _run_files(wd):
    return {p.name: p.read_bytes() for p in sorted((wd / "data").glob("*.txt"))} | \
        {p.name: p.read_bytes() for p in sorted((wd / "data" / "results" / "sim").glob("*.npy"))}


def test_blocks_are_handed_to_the_disk_as_they_are_written(tmp_path, monkeypatch):
    """With the hint recorded: each streamed file gets one call per block, the ranges follow
    each other from the header to the end of the file (a variable saved whole gets one call
    from its start); the files are those written without the hint."""
    wd = make_workdir(tmp_path / "a", stop=60, h=0.02, h_IMU=0.1)
    set_key(wd / "simulator.ini", "max_memory_MB", 2.0)         # pieces of 275 steps
    monkeypatch.setattr(streams, "_sync_file_range", False)      # no hint
    run_simulator(wd, quiet=True, plot=False, keep=False)
    plain = _run_files(wd)
    calls = []

    def record(fd, offset, nbytes, flags):
        import os
        calls.append((os.readlink(f"/proc/self/fd/{fd}"), offset, nbytes, flags))
        return 0
    monkeypatch.setattr(streams, "_sync_file_range", record)
    run_simulator(wd, quiet=True, plot=False, keep=False)
    assert _run_files(wd) == plain
    by_file: dict = {}
    for path, off, n, flags in calls:
        assert flags == streams._SYNC_FILE_RANGE_WRITE
        by_file.setdefault(path, []).append((off, n))
    streamed = {p: r for p, r in by_file.items() if len(r) > 1}
    whole = [r for r in by_file.values() if len(r) == 1]
    assert all(r[0][0] == 0 for r in whole)      # saved at once (StoreWriter.add): one call
    names = {p.rsplit("/", 1)[-1] for p in streamed}
    assert any(n.startswith(".sav_delta_theta_gyro_m.txt.") for n in names)
    assert any(n.startswith(".true_position.txt.") for n in names)
    assert sum(n.endswith(".npy") for n in names) >= 20
    for ranges in streamed.values():
        assert len(ranges) >= 10                                  # one per block (11 pieces)
        for (o1, n1), (o2, _) in zip(ranges, ranges[1:]):
            assert o2 == o1 + n1


def test_hint_missing_is_harmless(tmp_path, monkeypatch):
    monkeypatch.setattr(streams, "_sync_file_range", False)
    p = tmp_path / "x.txt"
    s = streams.TextStream(p)
    s.append(np.arange(12.0).reshape(4, 3))
    tmp, target = s.finish()
    assert tmp.read_bytes() == b"0 1 2\n3 4 5\n6 7 8\n9 10 11\n" and target == p
    tmp.unlink()


@pytest.mark.parametrize("keep", [True, False])
def test_imu_range_error_stops_the_run_and_replaces_nothing(tmp_path, keep):
    """An IMU measurement beyond the gyro's range (a 1000 rad/s turn-on bias), found while a
    piece is written (in the IMU's writer thread when the run is not kept in memory): the
    error names the file and time; data/ and the store are as before, no temporary is left."""
    wd = make_workdir(tmp_path / "w", stop=60, h=0.02, h_IMU=0.1)
    set_key(wd / "simulator.ini", "max_memory_MB", 2.0)
    run_simulator(wd, quiet=True, plot=False)
    before = _run_files(wd)
    for ax in "xyz":
        set_key(wd / "IMU_sim.ini", f"std_Domg_gyro_const_{ax}", 1000.0)
    with pytest.raises(DataFileError, match="sav_delta_theta_gyro_m.txt"):
        run_simulator(wd, quiet=True, plot=False, keep=keep)
    assert _run_files(wd) == before
    assert not [p for p in (wd / "data").rglob(".*") if p.is_file()]
