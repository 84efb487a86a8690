"""Make the repository's cut of the rtk-drive data set (CUT.md): the first ~300 s of the drive.

    python make_cut.py FULL_DATASET_DIR [OUT_DIR] [SECONDS]

Keeps, byte for byte, the first lines of each file up to the cut time and writes them gzip
compressed (level 9, no name, mtime 0: the same bytes on every run).  The cut ends at the IMU
sample, at or before SECONDS after the whole GPST second of the first sample, at whose SI time a
time-tag record falls (to 0.05 ms): the raw reader's linear tick stretching over the cut (first
sample to last tag record) then equals the SI file's over the whole log.
"""

from __future__ import annotations

import calendar
import gzip
import struct
import sys
from pathlib import Path

FILES = ("imu_gpst_si.csv", "imu_1934.csv", "imu_1934.csv.tag", "gnss_1934_sf.pos")


def _pos_time(line: bytes) -> float:
    date, time = line.split()[:2]
    y, mo, d = (int(x) for x in date.split(b"/"))
    h, mi, s = time.split(b":")
    return calendar.timegm((y, mo, d, int(h), int(mi), 0, 0, 0, 0)) + float(s)


def cut(src: Path, dst: Path, seconds: float = 300.0) -> dict:
    si = (src / "imu_gpst_si.csv").read_bytes().splitlines(keepends=True)
    raw = (src / "imu_1934.csv").read_bytes().splitlines(keepends=True)
    tag = (src / "imu_1934.csv.tag").read_bytes()
    t_si = [float(x.split(b",", 1)[0]) for x in si[1:]]
    tick_si = [int(x.rsplit(b",", 1)[1]) for x in si[1:]]
    t_tag0 = sum(struct.unpack("<Id", tag[64:76]))         # log start [GPST calendar s]
    rec = [struct.unpack("<II", tag[i:i + 8]) for i in range(76, len(tag) - 7, 8)]
    rec_ticks = {r[0] for r in rec}
    start = int(t_si[0])
    k = max(i for i, t in enumerate(t_si) if t - start <= seconds)
    while k > 0:                      # the last sample at whose time a tag record falls
        ms = (t_si[k] - t_tag0) * 1000.0
        if round(ms) in rec_ticks and abs(ms - round(ms)) <= 0.05:
            break
        k -= 1
    n_rec = sum(1 for r in rec if r[0] <= round((t_si[k] - t_tag0) * 1000.0))
    n_raw = next(i for i, x in enumerate(raw) if x.rstrip().endswith(b",%d" % tick_si[k])) + 1
    t_end = t_si[k]
    pos = (src / "gnss_1934_sf.pos").read_bytes().splitlines(keepends=True)
    keep_pos = [x for x in pos if x.startswith(b"%") or _pos_time(x) <= t_end]
    out = {"imu_gpst_si.csv": b"".join(si[:k + 2]), "imu_1934.csv": b"".join(raw[:n_raw]),
           "imu_1934.csv.tag": tag[:76 + 8 * n_rec], "gnss_1934_sf.pos": b"".join(keep_pos)}
    dst.mkdir(parents=True, exist_ok=True)
    for name, data in out.items():
        (dst / f"{name}.gz").write_bytes(gzip.compress(data, 9, mtime=0))
    return {"samples": k + 1, "raw_lines": n_raw, "tag_records": n_rec,
            "epochs": sum(1 for x in keep_pos if not x.startswith(b"%")),
            "end_s_after_start": t_end - start}


if __name__ == "__main__":
    here = Path(__file__).parent
    print(cut(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else here,
              float(sys.argv[3]) if len(sys.argv) > 3 else 300.0))
