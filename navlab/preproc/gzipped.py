"""Reading log files that may be gzip-compressed (``imu.csv.gz``, ``solution.pos.gz``, ``.tag.gz``).

A file is taken as gzip when it starts with the gzip magic bytes ``1f 8b`` (whatever its name),
and is then decompressed in memory, as a whole, before it is parsed exactly like the plain file.
The decompressed size is bounded (:data:`MAX_BYTES`), so a damaged or hostile file cannot fill the
memory; a truncated or corrupt gzip stream is a :class:`navlab.core.errors.DataFileError` naming the
file.
"""

from __future__ import annotations

import gzip
import zlib
from pathlib import Path

from navlab.core.errors import DataFileError

__all__ = ["GZIP_MAGIC", "MAX_BYTES", "read_bytes", "read_first_line", "companion_file",
           "companion_candidates"]

GZIP_MAGIC = b"\x1f\x8b"
#: largest decompressed size accepted [bytes] (a day of 1 kHz IMU text is about 4 GB)
MAX_BYTES = 8 << 30
_CHUNK = 1 << 20


def _gunzip(path: Path, data: bytes, limit: int) -> bytes:
    """Decompress gzip ``data`` (several members allowed); at most ``limit`` bytes out."""
    out, total = [], 0
    while data:
        d = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
        buf = data
        while not d.eof:        # each pass consumes input or gives output: bounded by both
            try:
                chunk = d.decompress(buf, _CHUNK)
            except zlib.error as exc:
                raise DataFileError(f"damaged gzip file: {exc}", file=path) from exc
            total += len(chunk)
            if total > limit:
                raise DataFileError(f"gzip file expands to more than {limit} bytes", file=path)
            out.append(chunk)
            buf = d.unconsumed_tail
            if not chunk and not buf and not d.eof:
                raise DataFileError("truncated gzip file (the compressed stream ends early)",
                                    file=path)
        data = d.unused_data.lstrip(b"\x00")      # another member, or the padding after one
        if data and not data.startswith(GZIP_MAGIC):
            raise DataFileError("trailing bytes after the gzip data", file=path)
    return b"".join(out)


def read_bytes(path, limit: int = MAX_BYTES) -> bytes:
    """All bytes of ``path``, decompressed when it is a gzip file (module docstring).

    Raises DataFileError naming the file when it cannot be read or the gzip data is damaged."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DataFileError(f"cannot read: {exc.strerror}", file=path) from exc
    if data[:2] == GZIP_MAGIC:
        return _gunzip(path, data, limit)
    return data


def read_first_line(path, limit: int = 1 << 16) -> str:
    """The first line of ``path`` (decompressed when gzip), decoded as UTF-8 with replacement;
    at most ``limit`` bytes are read.  DataFileError when the file cannot be read."""
    path = Path(path)
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise DataFileError(f"cannot read: {exc.strerror}", file=path) from exc
    with fh:
        head = fh.read(limit)
        if head[:2] == GZIP_MAGIC:
            fh.seek(0)
            try:
                with gzip.GzipFile(fileobj=fh) as gz:       # reads only what it needs
                    head = gz.read(limit)
            except (OSError, EOFError, zlib.error) as exc:
                raise DataFileError(f"damaged gzip file: {exc}", file=path) from exc
    return head.split(b"\n", 1)[0].decode("utf-8", errors="replace")


def companion_candidates(path, suffix: str) -> list[Path]:
    """The names :func:`companion_file` tries, in order."""
    path = Path(path)
    names = [path.name + suffix]
    if path.name.endswith(".gz"):
        names.append(path.name[:-3] + suffix)
    names += [n + ".gz" for n in names]
    return [path.with_name(n) for n in dict.fromkeys(names)]


def companion_file(path, suffix: str) -> Path | None:
    """The file that belongs to the log ``path`` with ``suffix`` appended (``.tag`` of an IMU
    log), with or without ``.gz`` on either name: for ``imu.csv`` the first that exists of
    ``imu.csv.tag``, ``imu.csv.tag.gz``; for ``imu.csv.gz`` of ``imu.csv.gz.tag``,
    ``imu.csv.tag``, ``imu.csv.gz.tag.gz``, ``imu.csv.tag.gz``.  When none exists, None."""
    return next((c for c in companion_candidates(path, suffix) if c.is_file()), None)
