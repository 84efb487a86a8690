"""A binary sidecar cache of large text data files: the numbers of ``data/IMU_tv.txt`` once parsed,
kept in ``data/.navlab-cache/IMU_tv.txt.cache`` and used instead of parsing the text again while
the text file is unchanged (docs/data-files.md, "The read cache").

The text file stays the source of truth: an entry is used only when it matches the text file as
it is now, else the text is parsed (and the entry written anew).  A match needs

* the text file's size, modification and status-change times (``st_mtime_ns``, ``st_ctime_ns``:
  any write, truncation, ``touch``, rename over it or ``chmod`` changes one of them; the status
  change time cannot be set back by a program) and its inode and device as recorded when the
  entry was made;
* the CRC-32 of sampled blocks of the text (its first and last 64 KiB and 30 blocks of 4 KiB
  spread over it; the whole file below 256 KiB) equal to the recorded one; for an entry made
  within ``RACY_NS`` of the text file's last change ("racy": a change in the same tick of a coarse
  file-system clock would not show in its times) the CRC-32 of the whole text instead, after
  which the entry is marked not racy;
* the CRC-32 of the cached numbers equal to the one in the entry's header (a damaged or cut-off
  entry is never used);
* what the reader asks for (number of columns, finite values, a final line break) being what the
  text gave; otherwise the text is parsed, which raises the right error.

Anything that goes wrong with the cache (no entry, a damaged or foreign file, a read-only
``data/``, a full disk) makes the reader parse the text, with a debug line on the ``navlab.core.
textcache`` logger and nothing else.  Files smaller than ``MIN_BYTES`` are not cached (parsing
them is as fast as checking an entry).  ``NAVLAB_TEXT_CACHE=0`` in the environment turns the cache
off.  The simulator's replacement of ``data/`` does not carry the old folder's cache over
(``navlab.core.staging``): its entries belong to the old files.
"""

from __future__ import annotations

import json
import logging
import os
import time
import uuid
import zlib
from pathlib import Path

import numpy as np

__all__ = ["CACHE_DIR", "MIN_BYTES", "RACY_NS", "enabled", "entry_path", "lookup", "remember",
           "remove"]

_log = logging.getLogger(__name__)

#: The cache folder, beside the text files it caches.
CACHE_DIR = ".navlab-cache"
#: Text files smaller than this [bytes] are not cached.
MIN_BYTES = 4 << 20
#: An entry made less than this [ns] after its text file's last change is "racy" (see above).
RACY_NS = 3_000_000_000

_MAGIC = b"NAVLABTC"
_FORMAT = 1
_HEADER_BYTES = 4096                  # magic, header length, JSON header, padding; then the numbers
_EDGE = 64 << 10                      # sampled: the first and last 64 KiB ...
_BLOCK = 4 << 10                      # ... and blocks of 4 KiB
_INNER_BLOCKS = 30
_WHOLE_BELOW = 256 << 10              # files below this are sampled whole
_DTYPE = np.dtype("<f8")


def enabled() -> bool:
    """Whether the cache is on (``NAVLAB_TEXT_CACHE`` is not ``0``).

    Returns
    -------
    bool
        False when the environment variable ``NAVLAB_TEXT_CACHE`` is ``0``, ``no`` or ``off``.
    """
    return os.environ.get("NAVLAB_TEXT_CACHE", "1").strip().lower() not in ("0", "no", "off")


def entry_path(path) -> Path:
    """Where the entry of the text file ``path`` is kept.

    Parameters
    ----------
    path : str or os.PathLike
        The text file (e.g. ``data/IMU_tv.txt``).

    Returns
    -------
    Path
        ``<folder>/.navlab-cache/<name>.cache``.

    Examples
    --------
    >>> entry_path("data/IMU_tv.txt").as_posix()
    'data/.navlab-cache/IMU_tv.txt.cache'
    """
    path = Path(path)
    return path.parent / CACHE_DIR / f"{path.name}.cache"


def remove(folder) -> None:
    """Delete the cache of the text files in ``folder`` (nothing when there is none).

    Parameters
    ----------
    folder : str or os.PathLike
        The folder of the text files (``data/``).
    """
    import shutil
    shutil.rmtree(Path(folder) / CACHE_DIR, ignore_errors=True)


# ------------------------------------------------------------------------------ fingerprint ----
def _identity(st: os.stat_result) -> dict:
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns, "ctime_ns": st.st_ctime_ns,
            "ino": st.st_ino, "dev": st.st_dev}


def _sample_ranges(size: int) -> list[tuple[int, int]]:
    """(offset, length) of the sampled blocks of a file of ``size`` bytes."""
    if size <= _WHOLE_BELOW:
        return [(0, size)]
    inner = [((size * k) // (_INNER_BLOCKS + 1), _BLOCK) for k in range(1, _INNER_BLOCKS + 1)]
    return [(0, _EDGE)] + inner + [(size - _EDGE, _EDGE)]


def _sample_crc_of_bytes(data) -> int:
    view = memoryview(data)
    crc = 0
    for off, n in _sample_ranges(len(view)):
        crc = zlib.crc32(view[off:off + n], crc)
    return crc


def _sample_crc_of_file(fd: int, size: int) -> int | None:
    crc = 0
    for off, n in _sample_ranges(size):
        block = os.pread(fd, n, off)
        if len(block) != n:
            return None
        crc = zlib.crc32(block, crc)
    return crc


def _whole_crc_of_file(fd: int, size: int) -> int | None:
    crc, off, step = 0, 0, 16 << 20
    while off < size:
        block = os.pread(fd, min(step, size - off), off)
        if not block:
            return None
        crc = zlib.crc32(block, crc)
        off += len(block)
    return crc if off == size else None


# ---------------------------------------------------------------------------------- entries ----
def _read_header(fh) -> dict | None:
    head = fh.read(_HEADER_BYTES)
    if len(head) != _HEADER_BYTES or head[:8] != _MAGIC:
        return None
    n = int.from_bytes(head[8:12], "little")
    if not 0 < n <= _HEADER_BYTES - 12:
        return None
    try:
        info = json.loads(head[12:12 + n].decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        return None
    return info if isinstance(info, dict) and info.get("format") == _FORMAT else None


def _header_bytes(info: dict) -> bytes:
    text = json.dumps(info, separators=(",", ":")).encode("utf-8")
    if len(text) > _HEADER_BYTES - 12:
        raise ValueError("cache header too long")
    head = _MAGIC + len(text).to_bytes(4, "little") + text
    return head + b" " * (_HEADER_BYTES - len(head))


def lookup(path, ncols: int | None = None, finite: bool = True,
           complete: bool = True) -> np.ndarray | None:
    """The numbers of the text file ``path`` from its cache entry, or None (parse the text).

    None when the cache is off, the file is small, there is no valid entry matching the text
    file as it is now (module docstring), or the entry's numbers would not pass the reader's
    checks (``ncols``, ``finite``, ``complete``: the text parser then raises the error).

    Parameters
    ----------
    path : str or os.PathLike
        The text file.
    ncols : int, optional
        The number of columns the reader requires.
    finite : bool
        The reader refuses NaN and infinite values.
    complete : bool
        The reader refuses a last line without a line break.

    Returns
    -------
    (N, k) ndarray or None
        float64, exactly the numbers the text parser gives for the file (a new array).
    """
    if not enabled():
        return None
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if st.st_size < MIN_BYTES:
            return None
        return _lookup_open(path, fd, st, ncols, finite, complete)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        _log.debug("text cache of %s not used: %s", path, exc)
        return None
    finally:
        os.close(fd)


def _lookup_open(path: Path, fd: int, st, ncols, finite, complete):
    entry = entry_path(path)
    try:
        fh = open(entry, "rb")
    except FileNotFoundError:
        return None
    with fh:
        entry_ino = os.fstat(fh.fileno()).st_ino
        info = _read_header(fh)
        if info is None or info.get("name") != path.name or info.get("identity") != _identity(st):
            _log.debug("text cache of %s: no matching entry", path)
            return None
        rows, cols = int(info["rows"]), int(info["cols"])
        if (ncols is not None and cols != ncols) or (finite and not info["finite"]) or \
                (complete and not info["complete"]):
            return None
        if info["racy"]:
            if _whole_crc_of_file(fd, st.st_size) != info["whole_crc"]:
                _log.debug("text cache of %s: the text changed", path)
                return None
        elif _sample_crc_of_file(fd, st.st_size) != info["sample_crc"]:
            _log.debug("text cache of %s: the text changed", path)
            return None
        out = np.empty((rows, cols), dtype=_DTYPE)
        buf = memoryview(out).cast("B")
        if fh.readinto(buf) != len(buf) or fh.read(1) != b"" or \
                zlib.crc32(buf) != info["payload_crc"]:
            _log.debug("text cache of %s: damaged entry", path)
            return None
    if info["racy"]:
        _settle(entry, entry_ino, info, st)
    return out if out.dtype == np.float64 else out.astype(np.float64)


def _settle(entry: Path, entry_ino: int, info: dict, st) -> None:
    """Mark a racy entry (just checked against the whole text) as not racy once the text's last
    change is RACY_NS in the past: from now on a change of the text shows in its times.  Only
    the header of the entry file that was checked is rewritten (``entry_ino``: not one another
    process has put in its place meanwhile)."""
    if max(st.st_mtime_ns, st.st_ctime_ns) + RACY_NS > time.time_ns():
        return
    new = dict(info, racy=False, whole_crc=None)
    try:
        with open(entry, "r+b") as fh:
            if os.fstat(fh.fileno()).st_ino != entry_ino:
                return
            fh.write(_header_bytes(new))
    except OSError as exc:
        _log.debug("text cache entry %s not updated: %s", entry, exc)


def remember(path, st_before: os.stat_result, read_ns: int, data, m: np.ndarray,
             complete: bool) -> None:
    """Write the cache entry of the text file ``path`` after it was read and parsed.

    Nothing is written when the cache is off, the file is small, or the file changed while it was
    read (its identity differs from ``st_before`` now); failures are ignored (debug log).

    Parameters
    ----------
    path : str or os.PathLike
        The text file.
    st_before : os.stat_result
        Its ``os.stat`` taken before reading it.
    read_ns : int
        ``time.time_ns()`` taken before ``st_before``.
    data : bytes-like
        The file's content as read.
    m : (N, k) ndarray
        The numbers the text parser gave for ``data`` (float64).
    complete : bool
        Whether ``data`` passes the final-line-break check.
    """
    if not enabled() or st_before.st_size < MIN_BYTES:
        return
    path = Path(path)
    try:
        if len(data) != st_before.st_size or _identity(os.stat(path)) != _identity(st_before):
            return
        _write_entry(path, st_before, read_ns, data, m, complete)
    except (OSError, ValueError) as exc:
        _log.debug("text cache of %s not written: %s", path, exc)


def _write_entry(path: Path, st, read_ns: int, data, m: np.ndarray, complete: bool) -> None:
    m = np.ascontiguousarray(m, dtype=_DTYPE)
    if m.ndim != 2:
        raise ValueError("expected an (N, k) array")
    payload = memoryview(m).cast("B")
    racy = max(st.st_mtime_ns, st.st_ctime_ns) + RACY_NS > read_ns
    info = {"format": _FORMAT, "name": path.name, "identity": _identity(st),
            "rows": m.shape[0], "cols": m.shape[1], "finite": bool(np.isfinite(m).all()),
            "complete": bool(complete), "racy": racy,
            "sample_crc": _sample_crc_of_bytes(data),
            "whole_crc": zlib.crc32(data) if racy else None,
            "payload_crc": zlib.crc32(payload)}
    entry = entry_path(path)
    entry.parent.mkdir(exist_ok=True)
    tmp = entry.parent / f".{entry.name}.tmp-{uuid.uuid4().hex[:12]}"
    try:
        with open(tmp, "wb") as fh:
            fh.write(_header_bytes(info))
            fh.write(payload)
        os.replace(tmp, entry)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
