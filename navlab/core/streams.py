"""Files written piece by piece: a long run's data files and ``.npy`` histories in bounded memory.

A :class:`TextStream` is one data file (``%.17g`` text, :mod:`navlab.core.textcodec`) and a
:class:`NpyStream` one ``.npy`` array of known shape, each filled with row blocks in time order
into a temporary file beside its target.  :class:`OutputGroup` collects finished temporaries (and
small files written whole) and replaces all their targets at the end, or none when anything
failed: the all-or-nothing rule of :func:`navlab.core.datafiles.write_many`, for files that never
exist whole in memory.  Text written in pieces is byte for byte the text of the whole array.

Every block appended is handed to the disk at once (:func:`start_writeback`: Linux's
``sync_file_range``, which starts the write-out without waiting for it), so the disk writes while
the next block is computed and the one ``fsync`` per file at the end waits only for the last
blocks; durability is still that fsync's, before anything is renamed.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from navlab.core.textfiles import _prepare_and_write, _target
from navlab.core.staging import checkpoint, fsync_dir, open_temp
from navlab.core.textcodec import format_matrix_buffer

__all__ = ["TextStream", "NpyStream", "OutputGroup", "DiscardOnError", "start_writeback"]

_SYNC_FILE_RANGE_WRITE = 2
_sync_file_range = None


def _writeback_call():
    """libc's sync_file_range (Linux), or False where there is none."""
    global _sync_file_range
    if _sync_file_range is None:
        _sync_file_range = False
        try:
            import ctypes
            f = ctypes.CDLL(None, use_errno=True).sync_file_range
            f.argtypes = [ctypes.c_int, ctypes.c_int64, ctypes.c_int64, ctypes.c_uint]
            f.restype = ctypes.c_int
            _sync_file_range = f
        except (OSError, AttributeError):
            pass
    return _sync_file_range


def start_writeback(fh, offset: int, nbytes: int) -> None:
    """Start writing ``nbytes`` of the open file ``fh`` from ``offset`` to the disk, without
    waiting (the data are flushed from Python's buffer first).  A hint: nothing happens where
    the system has no such call, and an fsync is still needed for durability.

    Parameters
    ----------
    fh : binary file object
        Open for writing.
    offset, nbytes : int
        The byte range just written.
    """
    f = _writeback_call()
    if not f or nbytes <= 0:
        return
    fh.flush()
    f(fh.fileno(), offset, nbytes, _SYNC_FILE_RANGE_WRITE)    # errors ignored: only a hint


class DiscardOnError:
    """A writer used as a context manager: leaving the ``with`` block by an exception calls
    ``self.discard()`` (nothing it wrote replaces anything)."""

    def discard(self) -> None:  # pragma: no cover - every subclass has its own
        raise NotImplementedError

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.discard()
        return False


class TextStream:
    """A data file (``path``) written as text rows, block by block, into a temporary beside it.

    ``append(rows)``: (m,) or (m, k) numbers (any unit; k fixed per file); ``finish()`` flushes,
    fsyncs and closes, returning ``(temporary, target)``; ``discard()`` removes the temporary.
    """

    def __init__(self, path):
        self.target = _target(path)
        self._fh, self.temp = open_temp(self.target)
        self.rows = 0
        self.bytes = 0

    def append(self, rows) -> None:
        """Append rows to the file.

        Parameters
        ----------
        rows : (m,) or (m, k) array_like
            The next rows (any unit; k fixed per file), written as ``%.17g`` text.
        """
        a = np.asarray(rows, dtype=float)
        if a.shape[0]:
            n = self._fh.write(format_matrix_buffer(a))
            start_writeback(self._fh, self.bytes, n)
            self.bytes += n
        self.rows += a.shape[0]

    def finish(self) -> tuple[Path, Path]:
        """Flush, fsync and close the temporary.

        Returns
        -------
        temporary, target : Path
            The finished temporary and the file it is to replace.
        """
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        return self.temp, self.target

    def discard(self) -> None:
        if not self._fh.closed:
            self._fh.close()
        self.temp.unlink(missing_ok=True)


class NpyStream:
    """A ``.npy`` file of a known ``shape`` (time along axis 0) filled with row blocks in order.

    The header is written first, then each block's bytes (no memory map, so the pages written
    are the page cache's, not the process's).  ``finish()`` checks that every row was given.
    The file is created at ``path`` itself (inside a results store's temporary folder).
    """

    def __init__(self, path, shape, dtype=np.float64):
        self.path = Path(path)
        self.shape = tuple(int(s) for s in shape)
        self.dtype = np.dtype(dtype)
        self.rows = 0
        self._fh = open(self.path, "wb")
        np.lib.format.write_array_header_2_0(
            self._fh, {"descr": np.lib.format.dtype_to_descr(self.dtype),
                       "fortran_order": False, "shape": self.shape})
        self.bytes = self._fh.tell()

    def append(self, rows) -> None:
        """Append rows (the next rows of the array, in order).

        Parameters
        ----------
        rows : (m, ...) array_like
            Rows of the array's row shape; more rows than the shape holds are refused
            (ValueError).
        """
        a = np.ascontiguousarray(rows, dtype=self.dtype)
        if a.shape[1:] != self.shape[1:] or self.rows + a.shape[0] > self.shape[0]:
            raise ValueError(f"{self.path.name}: block of shape {a.shape} does not continue "
                             f"an array of shape {self.shape} at row {self.rows}")
        n = self._fh.write(a.data)
        start_writeback(self._fh, self.bytes, n)
        self.bytes += n
        self.rows += a.shape[0]

    def finish(self) -> Path:
        """Check that every row was given, flush, fsync and close.

        Returns
        -------
        Path
            The finished ``.npy`` file.
        """
        if self.rows != self.shape[0]:
            raise ValueError(f"{self.path.name}: {self.rows} rows written of {self.shape[0]}")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        return self.path

    def discard(self) -> None:
        if not self._fh.closed:
            self._fh.close()
        self.path.unlink(missing_ok=True)


class OutputGroup(DiscardOnError):
    """Files that replace their targets together: streams and whole files (``add``).

    ``commit()`` renames every temporary over its target (after all were written and fsynced)
    and returns the targets; ``discard()`` (also on leaving a ``with`` block by an exception)
    removes every temporary and replaces nothing.
    """

    def __init__(self):
        self._streams: list[TextStream] = []
        self._done: list[tuple[Path, Path]] = []

    def text(self, path) -> TextStream:
        """A data file of the group written in pieces.

        Parameters
        ----------
        path : str or os.PathLike
            The file it replaces at :meth:`commit` (existing spelling kept, case-insensitive).

        Returns
        -------
        TextStream
            Fill it with ``append(rows)``.
        """
        s = TextStream(path)
        self._streams.append(s)
        return s

    def add(self, path, content) -> None:
        """A whole file of the group, written to its temporary now.

        Parameters
        ----------
        path : str or os.PathLike
            The file it replaces at :meth:`commit`.
        content : array_like, bytes or str
            An array (``%.17g`` text), ``bytes`` or ``str`` (UTF-8).
        """
        self._done.append(_prepare_and_write(path, content))

    def commit(self) -> list[Path]:
        """Finish the streams and rename every temporary over its target.

        Returns
        -------
        list of Path
            The files replaced.
        """
        for s in self._streams:
            self._done.append(s.finish())
        self._streams = []
        for tmp, target in self._done:
            checkpoint(f"replace {target.name}")
            os.replace(tmp, target)
        for folder in {t.parent for _, t in self._done}:
            fsync_dir(folder)
        out = [t for _, t in self._done]
        self._done = []
        return out

    def discard(self) -> None:
        for s in self._streams:
            s.discard()
        for tmp, _ in self._done:
            tmp.unlink(missing_ok=True)
        self._streams, self._done = [], []
