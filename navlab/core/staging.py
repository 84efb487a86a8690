"""Outputs that replace the old ones as one unit: one file (:func:`atomic_write`) or a whole folder
(:func:`replace_folder`).  docs/data-files.md, "How outputs replace the old ones", is the user's view.

A file is written to a temporary file beside it (the mode an ordinary ``open`` gives, fsynced) and
renamed over the target.  A folder (``data/`` of navlab-sim, ``data/results/est`` of navlab-est, a
results store) is written completely into a hidden sibling ``.<name>.tmp-<tag>`` and swapped in:

1. the caller writes everything into ``stage.path``; files that belong beside the folder (the
   simulator's ``<sensor>_sim_quality.txt`` in the working directory) go to ``stage.outside(dest)``;
2. ``commit(marker)``: the entries of the old folder that the new run did not write are carried over
   (hard links, or copies where the file system has none) when ``carry_over`` is set (not the
   text cache ``.navlab-cache``: its entries describe the old files, navlab.core.textcache); the marker
   ``navlab_run.json`` (which run the folder holds) is written last, so a staged folder with a
   marker is complete;
3. the swap: one ``renameat2(RENAME_EXCHANGE)`` on Linux (the old and the new folder trade places
   atomically), else two renames (old aside, new in);
4. the files for outside the folder are renamed into place, then the old folder is deleted.

An interrupt (Ctrl-C, SIGKILL, power cut) leaves the old folder complete or the new one complete.
Ctrl-C during steps 3-4 is held back until they are done.  What a kill can leave behind is
finished by :func:`recover` (called by every writer before it starts and by the results readers):
a missing folder is put back from its complete staged copy (or else the old one), staged files for
outside the folder are moved to their places, and left-over temporaries are deleted.  One writer
per folder at a time: the folder's parent is locked (``flock``) while a writer runs.

A full disk, a quota or a folder that may not be written (``ENOSPC``, ``EDQUOT``, ``EACCES``,
``EPERM``, ``EROFS``, ...) anywhere in :func:`replace_folder`'s block becomes one user error naming
the folder (:func:`navlab.core.space.plain_os_error`), after the staging folder is deleted.

For tests, :func:`checkpoint` marks every file operation; the environment variable
``NAVLAB_FAULT_INJECT`` (``kill:N`` or ``sigint:N``) sends that signal to the process at the N-th,
and ``NAVLAB_FAULT_LOG=path`` appends one line per operation to ``path``.
"""

from __future__ import annotations

import contextlib
import ctypes
import datetime as _dt
import errno
import json
import os
import shutil
import signal
import tempfile
import threading
import time
import uuid
from pathlib import Path

from navlab.core.errors import NavlabError
from navlab.core.space import plain_os_errors
from navlab.core.textcache import CACHE_DIR

__all__ = ["MARKER", "atomic_write", "write_temp", "open_temp", "replace_folder", "Stage", "recover",
           "read_marker", "drop_marker", "new_run_id", "checkpoint", "copy_file", "fsync_dir"]

#: The file in a replaced folder that says which run it holds (JSON; written last).
MARKER = "navlab_run.json"
#: Inside a staged folder: files that go outside it after the swap.
_PENDING = ".navlab-pending"
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


# ------------------------------------------------------------------------- fault injection ----
_FAULT_LOCK = threading.Lock()
_FAULT_COUNT = 0


def checkpoint(what: str) -> None:
    """Mark one file operation (a no-op unless ``NAVLAB_FAULT_INJECT``/``NAVLAB_FAULT_LOG`` is set;
    see the module docstring).

    Parameters
    ----------
    what : str
        The operation, e.g. ``'write IMU_tv.txt'`` (the fault log's text).
    """
    spec = os.environ.get("NAVLAB_FAULT_INJECT")
    log = os.environ.get("NAVLAB_FAULT_LOG")
    if not spec and not log:
        return
    global _FAULT_COUNT
    with _FAULT_LOCK:
        _FAULT_COUNT += 1
        n = _FAULT_COUNT
        if log:
            with open(log, "a", encoding="utf-8") as fh:
                fh.write(f"{n} {what}\n")
    if spec:
        action, _, at = spec.partition(":")
        if at.strip().isdigit() and n == int(at):
            os.kill(os.getpid(), signal.SIGKILL if action == "kill" else signal.SIGINT)
            if action == "kill":           # pragma: no cover - the process is gone
                time.sleep(10)


# ------------------------------------------------------------------------------- one file ----
def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_path(path) -> None:
    """fsync a file or a folder by name (a no-op where that is impossible: folders on Windows)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def fsync_dir(folder) -> None:
    """Make a rename in ``folder`` durable (fsync the directory; a no-op where that is impossible).

    Parameters
    ----------
    folder : str or os.PathLike
        The directory.
    """
    _fsync_path(folder)


def open_temp(path):
    """A new temporary file beside ``path`` opened for binary writing, with the mode
    ``open(path, 'w')`` would give (0666 & ~umask), for a file written in pieces.

    Parameters
    ----------
    path : str or os.PathLike
        The file the temporary will replace (its folder is made if missing).

    Returns
    -------
    file object, Path
        The open binary file and the temporary's path; the caller fsyncs, closes and renames
        it over ``path``, or deletes it.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    checkpoint(f"open {path.name}")
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
    except BaseException:
        os.close(fd)
        Path(tmp).unlink(missing_ok=True)
        raise
    return os.fdopen(fd, "wb"), Path(tmp)


def write_temp(path, data) -> Path:
    """Write ``data`` (bytes-like, or a function that writes the content into the binary file
    object it is given: a large file streamed, never whole in memory) to a new temporary file
    beside ``path`` and fsync it; returns the temporary's path.  Its mode is what ``open(path, 'w')`` would give (0666 & ~umask), not
    mkstemp's 0600.  The caller renames it over ``path`` (or deletes it).

    Parameters
    ----------
    path : str or os.PathLike
        The file the temporary is for (its folder is made if missing).
    data : bytes-like or callable
        The content, or ``write(fh)`` that writes it to ``fh`` (open for binary writing).

    Returns
    -------
    Path
        The temporary file ``.<name>.<random>.tmp`` beside ``path`` (deleted again if the
        write fails).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    checkpoint(f"write {path.name}")
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        try:
            os.fchmod(fd, 0o666 & ~_umask())
        except (AttributeError, OSError):          # Windows: no fchmod
            os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as fh:
            if callable(data):
                data(fh)
            else:
                fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return Path(tmp)


def atomic_write(path, data: bytes | str) -> Path:
    """Replace ``path`` by ``data`` atomically (temporary file beside it, fsync, ``os.replace``):
    a reader sees the old file or the new one, never a part.  ``str`` is written as UTF-8.

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    data : bytes or str
        Its new content.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    tmp = write_temp(path, data)
    try:
        checkpoint(f"replace {path.name}")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)
    return path


def copy_file(src, dst) -> Path:
    """``shutil.copy2`` marked as one file operation (for staged folders).

    Parameters
    ----------
    src : str or os.PathLike
        The file to copy.
    dst : str or os.PathLike
        The destination file or folder.

    Returns
    -------
    Path
        The copy.
    """
    checkpoint(f"copy {Path(src).name}")
    return Path(shutil.copy2(src, dst))


def new_run_id() -> str:
    """A run id: UTC time and 8 random hex digits, e.g. ``20250301T101500Z-3f9a0c1b``.

    Returns
    -------
    str
        ``YYYYmmddTHHMMSSZ-<8 hex digits>``.
    """
    return time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + "-" + uuid.uuid4().hex[:8]


# ------------------------------------------------------------------------------ a folder ----
def _siblings(target: Path, kind: str) -> list[Path]:
    """``.<name>.<kind>-*`` folders beside ``target``, oldest name first."""
    parent = target.parent
    if not parent.is_dir():
        return []
    pre = f".{target.name}.{kind}-"
    return sorted(p for p in parent.iterdir() if p.name.startswith(pre) and p.is_dir()
                  and not p.is_symlink())


def _is_temp_name(name: str) -> bool:
    return name.startswith(".") and (".tmp-" in name or ".old-" in name or name.endswith(".tmp"))


def read_marker(folder) -> dict | None:
    """The marker of a replaced folder (``navlab_run.json``) as a dict, or None.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder (``data/``, a results store).

    Returns
    -------
    dict or None
        The marker's JSON object; None when it is missing, unreadable or not an object.
    """
    try:
        data = json.loads((Path(folder) / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def drop_marker(folder) -> bool:
    """Delete ``folder``'s marker (another command wrote files into it, so the marker no longer
    says what it holds).

    Parameters
    ----------
    folder : str or os.PathLike
        The folder.

    Returns
    -------
    bool
        True when there was a marker.
    """
    path = Path(folder) / MARKER
    try:
        path.unlink()
    except FileNotFoundError:
        return False
    return True


def _real(target: Path) -> Path:
    """The folder to rename: ``target`` itself, or what it points to when it is a symlink."""
    return Path(os.path.realpath(target)) if target.is_symlink() else target


@contextlib.contextmanager
def _locked(folder: Path, *, wait: bool):
    """Hold an exclusive flock on ``folder`` (a directory) while the block runs.  Yields True when
    locked (or locking is impossible here), False when another process holds it and not ``wait``."""
    try:
        import fcntl
    except ImportError:                        # Windows: no flock; one writer is the user's job
        yield True
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        yield True
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except OSError as exc:
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                yield False
                return
            yield True                           # a file system without locks
            return
        yield True
    finally:
        os.close(fd)


def _recover_unlocked(target: Path) -> None:
    real = _real(target)
    if not real.exists():
        staged = [p for p in _siblings(real, "tmp") if (p / MARKER).is_file()]
        olds = _siblings(real, "old")
        if staged:                             # killed between the two renames: roll forward
            os.replace(staged[-1], real)
        elif olds:                             # (from before navlab had markers) roll back
            os.replace(olds[-1], real)
        fsync_dir(real.parent)
    if real.is_dir():
        _finish_outside(target, real)
    for stale in _siblings(real, "tmp") + _siblings(real, "old"):   # what is left is garbage
        shutil.rmtree(stale, ignore_errors=True)


def recover(target) -> None:
    """Finish or undo what an interrupted replacement of ``target`` left (module docstring).

    Does nothing while another process is writing ``target``.

    Parameters
    ----------
    target : str or os.PathLike
        The folder that may have been being replaced (``data/``, a results store).
    """
    target = Path(target)
    parent = _real(target).parent
    if not parent.is_dir():
        return
    with _locked(parent, wait=False) as mine:
        if mine:
            _recover_unlocked(target)


def _finish_outside(target: Path, real: Path) -> None:
    """Move the files a committed run staged for outside the folder into place."""
    pending = real / _PENDING
    if not pending.is_dir():
        return
    marker = read_marker(real) or {}
    dests = marker.get("outside", {})
    for name in sorted(os.listdir(pending)):
        dest = dests.get(name)
        if isinstance(dest, str) and dest and not os.path.isabs(dest) and ".." not in Path(dest).parts:
            checkpoint(f"outside {name}")
            os.replace(pending / name, target.parent / dest)
    fsync_dir(target.parent)
    shutil.rmtree(pending, ignore_errors=True)


@contextlib.contextmanager
def _sigint_held():
    """Hold Ctrl-C back while the block runs (main thread only); raise it afterwards."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []
    try:
        old = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    except (ValueError, OSError):
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if got:
            if old is signal.default_int_handler or old is None:
                raise KeyboardInterrupt
            if callable(old):
                old(signal.SIGINT, None)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two directory entries atomically (Linux renameat2 RENAME_EXCHANGE); False where the
    system or file system cannot."""
    if os.name != "posix":
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    fn.restype = ctypes.c_int
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EPERM):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _link_or_copy(src: str, dst: Path) -> None:
    checkpoint(f"carry {Path(src).name}")
    if os.path.islink(src):
        os.symlink(os.readlink(src), dst)
        return
    try:
        os.link(src, dst)
    except OSError:                            # no hard links here (FAT, some network shares)
        shutil.copy2(src, dst)


def _carry(old: Path, new: Path, owned: set, rel: str = "") -> list[str]:
    """Hard-link (or copy) into ``new`` every entry of ``old`` that ``new`` does not have (names
    compared ignoring case; folders merged unless ``owned``).  Returns the paths carried."""
    carried = []
    have = {e.lower() for e in os.listdir(new)}
    for entry in sorted(os.scandir(old), key=lambda e: e.name):
        name, r = entry.name, rel + entry.name
        if _is_temp_name(name) or (not rel and name in (MARKER, _PENDING)) or name == CACHE_DIR:
            continue                           # the text cache belongs to the old folder's files
        dst = new / name
        if entry.is_dir(follow_symlinks=False):
            if r.lower() in owned:
                continue
            if name.lower() in have:
                if dst.is_dir() and not dst.is_symlink():
                    carried += _carry(Path(entry.path), dst, owned, r + "/")
                continue
            dst.mkdir()
            carried.append(r + "/")
            _carry(Path(entry.path), dst, set(), r + "/")
        elif name.lower() not in have:
            _link_or_copy(entry.path, dst)
            carried.append(r)
    return carried


def _fsync_tree(folder: Path, files_too: bool = True) -> None:
    """fsync every file (``files_too``) and every folder below ``folder``."""
    for root, dirs, files in os.walk(folder):
        for f in files if files_too else ():
            p = os.path.join(root, f)
            if not os.path.islink(p):
                _fsync_path(p)
        fsync_dir(root)


def _files_below(folder: Path) -> list[str]:
    out = []
    for root, dirs, files in os.walk(folder):
        dirs[:] = sorted(d for d in dirs if d != _PENDING)
        rel = os.path.relpath(root, folder)
        out += sorted(f if rel == "." else f"{rel}/{f}".replace(os.sep, "/") for f in files)
    return out


class Stage:
    """A folder being written as one unit (made by :func:`replace_folder`).

    ``path``: the staging folder to write into (its final name is ``target``).  ``own(rel)``: a
    sub-folder that replaces the old one as a whole (not merged with the old one's entries when
    carrying over).  ``outside(dest)``: where to write a file that goes to ``dest`` (beside the
    folder: in its parent or below) after the swap.  ``commit(marker)``: carry over, mark, swap.

    Parameters
    ----------
    target : Path
        The folder the stage replaces.
    path : Path
        The staging folder (an empty hidden sibling of the target).
    carry_over : bool
        On commit, keep the old folder's entries that the stage lacks.
    """

    def __init__(self, target: Path, path: Path, carry_over: bool):
        self.target = target
        self.path = path
        self.carry_over = carry_over
        self.committed = False
        self._owned: set[str] = set()
        self._outside: dict[str, str] = {}
        self.carried: list[str] = []

    def own(self, rel: str) -> Path:
        """Make (and return) the sub-folder ``rel`` of the stage, replacing the old one whole.

        Parameters
        ----------
        rel : str
            The sub-folder, relative to the stage (``'/'``-separated, case-insensitive when
            carrying over).

        Returns
        -------
        Path
            The sub-folder in the stage.
        """
        p = self.path / rel
        p.mkdir(parents=True, exist_ok=True)
        self._owned.add(Path(rel).as_posix().lower())
        return p

    def outside(self, dest) -> Path:
        """The staged path of a file that goes to ``dest`` (in the target's parent folder or below
        it) when the stage is committed; ``dest`` keeps its existing spelling (case-insensitive).

        Parameters
        ----------
        dest : str or os.PathLike
            Where the file goes: in the target's parent folder or below it, not inside the
            target.

        Returns
        -------
        Path
            The path to write the file to now (inside the stage).

        Raises
        ------
        ValueError
            ``dest`` is not beside the target.
        """
        base = self.target.parent
        rel = Path(os.path.relpath(os.path.abspath(dest), os.path.abspath(base)))
        if ".." in rel.parts or rel == Path(".") or rel.parts[0] == self.target.name:
            raise ValueError(f"{dest} is not beside {self.target}")
        if len(rel.parts) == 1:                  # keep the spelling of an existing file
            for e in os.listdir(base):
                if e.lower() == rel.name.lower() and (base / e).is_file():
                    rel = Path(e)
                    break
        key = f"{len(self._outside)}_{rel.name}"
        self._outside[key] = rel.as_posix()
        pending = self.path / _PENDING
        pending.mkdir(exist_ok=True)
        return pending / key

    def written(self) -> list[str]:
        """The files written into the stage so far (relative, '/'-separated).

        Returns
        -------
        list of str
            Sorted per folder; the staged files for outside are left out.
        """
        return _files_below(self.path)

    def commit(self, marker: dict | None = None) -> Path:
        """Carry over (if asked), write the marker, swap the stage in, place the outside files,
        delete the old folder.

        Parameters
        ----------
        marker : dict, optional
            Extra entries of the marker ``navlab_run.json`` (besides ``run_id``, ``time``,
            ``files``, ``carried_over`` and ``outside``, which are set here).

        Returns
        -------
        Path
            The target.
        """
        real = _real(self.target)
        info = {"navlab_run": 1, "run_id": new_run_id(),
                "time": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
        info.update(marker or {})
        info["files"] = self.written()
        _fsync_tree(self.path)
        if self.carry_over and real.is_dir():
            self.carried = _carry(real, self.path, self._owned)
            info["carried_over"] = self.carried
            _fsync_tree(self.path, files_too=False)    # carried files are durable already
        if self._outside:
            info["outside"] = dict(self._outside)
        checkpoint("marker")
        with open(self.path / MARKER, "w", encoding="utf-8") as fh:
            json.dump(info, fh, indent=1, default=str)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        fsync_dir(self.path)
        old = real.parent / f".{real.name}.old-{uuid.uuid4().hex[:12]}"
        self.marker = info
        try:
            with _sigint_held():
                checkpoint("swap")
                if not real.exists():
                    os.replace(self.path, real)
                    self.committed = True
                elif _exchange(self.path, real):
                    self.committed = True
                    checkpoint("exchanged")
                    os.replace(self.path, old)       # the old folder now has the staging name
                else:
                    os.replace(real, old)
                    checkpoint("old aside")
                    os.replace(self.path, real)
                    self.committed = True
                fsync_dir(real.parent)
                _finish_outside(self.target, real)
        finally:                                     # also when a held Ctrl-C is raised now
            if self.committed:
                checkpoint("delete old")
                shutil.rmtree(old, ignore_errors=True)
        return self.target

    def abort(self) -> None:
        """Delete the staging folder; the target stays as it was (put back if an error came
        between the two renames of a swap)."""
        shutil.rmtree(self.path, ignore_errors=True)
        _recover_unlocked(self.target)


@contextlib.contextmanager
def replace_folder(target, *, carry_over: bool = False):
    """Write a new version of the folder ``target`` as one unit (module docstring).

    ``with replace_folder(data_dir) as stage: ...write into stage.path...; stage.commit(marker)``.
    ``carry_over``: entries of the old folder that the new one lacks are kept (hard-linked) in the
    new one (navlab-sim: preproc output, the estimator's results, a user's files in ``data/``);
    without it the new folder replaces the old one whole.  Leaving the block without ``commit``
    (or with an exception) deletes the staging folder and leaves ``target`` as it was.

    Parameters
    ----------
    target : str or os.PathLike
        The folder to replace (a symlink is followed; the folder need not exist).
    carry_over : bool
        Keep the old folder's entries that the new one lacks.

    Yields
    ------
    Stage
        The stage to write into (``stage.path``) and to commit.

    Raises
    ------
    navlab.core.errors.NavlabError
        Another process is writing ``target``, or ``target`` exists and is not a folder; a
        full disk, a quota or a folder that may not be written (during the block too) as
        :class:`navlab.core.space.NoRoomError` / ``NotWritableError`` (one line; the stage
        is deleted and ``target`` is as it was).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as workdir:
    ...     data = Path(workdir) / "data"
    ...     with replace_folder(data) as stage:
    ...         _ = (stage.path / "posm_tv.txt").write_text("0\\n")
    ...         _ = stage.commit({"writer": "example"})
    ...     print(sorted(p.name for p in data.iterdir()), read_marker(data)["files"])
    ['navlab_run.json', 'posm_tv.txt'] ['posm_tv.txt']
    """
    target = Path(target)
    real = _real(target)
    with plain_os_errors(real.parent, f"write {target.name}/ (staged beside it in "
                         f"{real.parent}, then swapped in)"):
        real.parent.mkdir(parents=True, exist_ok=True)
        with _locked(real.parent, wait=False) as mine:
            if not mine:
                raise NavlabError("another navlab command is writing this folder now; wait for "
                                  "it to finish (one writer at a time)", file=target)
            _recover_unlocked(target)
            if real.exists() and not real.is_dir():
                raise NavlabError("exists and is not a folder", file=target)
            path = real.parent / f".{real.name}.tmp-{uuid.uuid4().hex[:12]}"
            path.mkdir()
            stage = Stage(target, path, carry_over)
            try:
                yield stage
            finally:
                if not stage.committed:
                    stage.abort()
