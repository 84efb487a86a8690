"""The results store: a part's histories under ``data/results/<store>/`` (``sim`` or ``est``).

One ``.npy`` file per variable, named as in the guide (``sav_n_E_smooth.npy``), plus ``index.json``
with each variable's shape, dtype and unit and free ``meta`` (state names, start_time, config values,
creation time).  Loading memory-maps the arrays, so opening a long run costs nothing until a variable
is used::

    >>> from navlab.core.results import load_results
    >>> load_results('.')['sav_n_E_smooth']          # (N, 3) n-vectors in E  # doctest: +SKIP

Saving replaces the store as one unit (navlab.core.staging.replace_folder): everything is written
into a temporary sibling folder and swapped in, so a crash leaves either the old or the new store,
never a mix.  One writer per store at a time.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from types import MappingProxyType

import numpy as np

from navlab.core.datafiles import format_matrix, write_many
from navlab.core.errors import DataFileError
from navlab.core.staging import checkpoint, fsync_dir, recover, replace_folder
from navlab.core.streams import DiscardOnError, start_writeback
from navlab.core.workdir import results_dir

INDEX = "index.json"
FORMAT = "navlab-results"
VERSION = 1
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (Path, os.PathLike)):
        return os.fspath(obj)
    if isinstance(obj, (_dt.datetime, _dt.date)):
        return obj.isoformat()
    if isinstance(obj, (set, frozenset, tuple)):
        return list(obj)
    raise TypeError(f"meta value of type {type(obj).__name__} cannot be stored in index.json")


def _fsync_file(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def _check_variable(name, value) -> np.ndarray:
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"variable name {name!r} is not an identifier")
    a = np.asarray(value)
    if a.dtype.hasobject or a.dtype.kind not in "biufc":
        raise ValueError(f"{name}: dtype {a.dtype} cannot be stored (numbers and booleans only)")
    return a


class StoreWriter(DiscardOnError):
    """A results store written variable by variable into the new or empty ``folder`` (a staged
    folder of :func:`navlab.core.staging.replace_folder`: the stage's own ``results/<store>``, or
    the stage itself), for histories that never exist whole in memory.

    ``add(name, array, unit)`` saves an array at once (its writeback to the disk started, the
    fsync left to ``commit``, so the disk writes the files while the next are made);
    ``stream(name, shape, unit, dtype)`` returns a :class:`navlab.core.streams.NpyStream` to
    fill with row blocks.  ``commit(meta)`` finishes the streams, fsyncs the added files,
    writes ``index.json`` (everything fsynced) and returns ``folder``;
    the stage's commit then swaps it in.  :meth:`discard` (or leaving a ``with`` block by an
    exception) closes the streams; the stage's abort deletes what was written.
    """

    def __init__(self, folder, store: str = "est"):
        self.store = store
        self.root = Path(folder)
        self.root.mkdir(parents=True, exist_ok=True)
        self._vars: dict[str, dict] = {}
        self._streams: dict = {}
        self._unsynced: list[Path] = []

    def _claim(self, name, shape, dtype, unit) -> Path:
        if name in self._vars:
            raise ValueError(f"variable {name!r} saved twice")
        self._vars[name] = {"shape": list(shape), "dtype": np.dtype(dtype).str, "unit": str(unit)}
        return self.root / f"{name}.npy"

    def add(self, name: str, value, unit: str = "") -> None:
        """Save the whole array ``value`` as the variable ``name``.

        Parameters
        ----------
        name : str
            The variable's name (a Python identifier, the guide's names).
        value : array_like
            Its history (numbers or booleans; time along axis 0).
        unit : str
            Its unit text ('' for none).
        """
        a = _check_variable(name, value)
        path = self._claim(name, a.shape, a.dtype, unit)
        checkpoint(f"save {path.name}")
        with open(path, "wb") as fh:
            np.save(fh, a, allow_pickle=False)
            start_writeback(fh, 0, fh.tell())       # to the disk now; fsynced in commit
        self._unsynced.append(path)

    def stream(self, name: str, shape, unit: str = "", dtype=np.float64):
        """A variable written in row blocks (a history that never exists whole in memory).

        Parameters
        ----------
        name : str
            The variable's name (a Python identifier).
        shape : tuple of int
            Its whole shape (time along axis 0).
        unit : str
            Its unit text.
        dtype : numpy dtype
            Its element type.

        Returns
        -------
        navlab.core.streams.NpyStream
            Fill it with ``append(rows)`` in time order; :meth:`commit` finishes it.
        """
        from navlab.core.streams import NpyStream
        _check_variable(name, np.zeros(0, dtype))
        checkpoint(f"stream {name}.npy")
        s = NpyStream(self._claim(name, shape, dtype, unit), shape, dtype)
        self._streams[name] = s
        return s

    def commit(self, meta: Mapping | None = None) -> Path:
        """Finish every stream and write ``index.json`` (fsynced).

        Parameters
        ----------
        meta : mapping, optional
            Free metadata for the index (JSON-serialisable; numpy values and paths converted).

        Returns
        -------
        Path
            The store folder.
        """
        for s in self._streams.values():
            s.finish()
        self._streams = {}
        for path in self._unsynced:             # their writeback started in add()
            _fsync_file(path)
        self._unsynced = []
        index = {
            "format": FORMAT, "version": VERSION, "store": self.store,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "variables": self._vars, "meta": dict(meta or {}),
        }
        checkpoint(f"save {INDEX}")
        (self.root / INDEX).write_text(json.dumps(index, indent=1, default=_json_default),
                                       encoding="utf-8")
        _fsync_file(self.root / INDEX)
        fsync_dir(self.root)
        return self.root

    def discard(self) -> None:
        for s in self._streams.values():
            s.discard()
        self._streams = {}


def _prepare(variables: Mapping[str, np.ndarray], units: Mapping[str, str] | None,
             meta: Mapping | None) -> tuple[dict, dict]:
    """Checked arrays and units of a store (errors before anything is written)."""
    units = dict(units or {})
    unknown = set(units) - set(variables)
    if unknown:
        raise ValueError(f"units for variables that are not saved: {sorted(unknown)}")
    arrays = {name: _check_variable(name, value) for name, value in variables.items()}
    json.dumps(dict(meta or {}), default=_json_default)      # fail before writing anything
    return arrays, units


def write_store(folder, variables: Mapping[str, np.ndarray], units: Mapping[str, str] | None = None,
                meta: Mapping | None = None, store: str = "est") -> Path:
    """Write a results store (``.npy`` per variable + ``index.json``, fsynced) into the new or
    empty ``folder`` (a staged folder of :func:`navlab.core.staging.replace_folder`).

    Parameters
    ----------
    folder : str or os.PathLike
        The store folder (made if missing).
    variables, units, meta, store
        As for :func:`save_results`.

    Returns
    -------
    Path
        ``folder``.

    Raises
    ------
    ValueError
        A variable name that is not an identifier, a dtype that is not numeric or bool, units
        for variables that are not saved.
    TypeError
        A ``meta`` value that JSON cannot hold.
    """
    arrays, units = _prepare(variables, units, meta)
    with StoreWriter(folder, store) as w:
        for name, a in arrays.items():
            w.add(name, a, units.get(name, ""))
        return w.commit(meta)


def save_results(workdir, variables: Mapping[str, np.ndarray], units: Mapping[str, str] | None = None,
                 meta: Mapping | None = None, store: str = "est") -> Path:
    """Replace the results store ``data/results/<store>/`` of ``workdir`` by ``variables``.

    ``variables``: name -> array (any shape and numeric/bool dtype, time along axis 0; names are
    Python identifiers, the guide's names).  ``units``: name -> unit string ('' when absent).
    ``meta``: JSON-serialisable extras (numpy values and paths are converted).  The store is
    replaced as one unit (navlab.core.staging.replace_folder).

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory.
    variables : mapping of str to array_like
        Name -> history (time along axis 0), SI units.
    units : mapping of str to str, optional
        Name -> unit text (``'m'``, ``'rad/s'``); '' for the others.
    meta : mapping, optional
        Free metadata (state names, start_time, config values).
    store : str
        ``est`` (estimator) or ``sim`` (simulator).

    Returns
    -------
    Path
        The store folder ``data/results/<store>``.

    Raises
    ------
    ValueError, TypeError
        Bad input (as :func:`write_store`), before anything is written.
    navlab.core.errors.NavlabError
        Another process is writing the store.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as workdir:
    ...     store = save_results(workdir, {"KF_tv": np.array([0.0, 1.0, 2.0]),
    ...                                    "sav_z_KF_u": np.array([50.0, 50.5, 51.0])},
    ...                          units={"KF_tv": "s", "sav_z_KF_u": "m"})
    ...     res = load_results(workdir)
    ...     print(store.relative_to(workdir).as_posix(), res["sav_z_KF_u"], res.units["KF_tv"])
    data/results/est [50.  50.5 51. ] s
    """
    root = results_dir(workdir, store)
    _prepare(variables, units, meta)                   # refuse bad input before touching disk
    with replace_folder(root) as stage:
        write_store(stage.path, variables, units, meta, store)
        stage.commit({"store": store})
    return root


def results_exist(workdir, store: str = "est") -> bool:
    """True when ``data/results/<store>/index.json`` exists (after recovering an interrupted save).

    Parameters
    ----------
    workdir, store
        As for :func:`load_results`.

    Returns
    -------
    bool
        The store has an index.
    """
    root = results_dir(workdir, store)
    recover(root)
    return (root / INDEX).is_file()


class Results(Mapping):
    """A read-only mapping name -> array of one results store (arrays memory-mapped, read-only).

    ``.units`` name -> unit, ``.meta`` the free metadata, ``.created`` ISO time, ``.path`` the store
    folder, ``.shapes`` name -> shape.  A variable is opened on first use and then kept.
    """

    def __init__(self, path: Path, index: dict):
        self.path = Path(path)
        self._vars = index["variables"]
        self.units = MappingProxyType({n: v.get("unit", "") for n, v in self._vars.items()})
        self.shapes = MappingProxyType({n: tuple(v["shape"]) for n, v in self._vars.items()})
        self.meta = MappingProxyType(dict(index.get("meta", {})))
        self.created = index.get("created", "")
        self.store = index.get("store", self.path.name)
        self._cache: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self._cache:
            return self._cache[name]
        if name not in self._vars:
            raise KeyError(f"{name!r} is not in the results store {self.path} "
                           f"(it holds: {', '.join(self._vars) or 'nothing'})")
        path = self.path / f"{name}.npy"
        try:
            a = np.load(path, mmap_mode="r", allow_pickle=False)
        except (ValueError, OSError) as exc:
            if isinstance(exc, FileNotFoundError):
                raise DataFileError("listed in index.json but the file is missing", file=path) from None
            try:  # numpy cannot memory-map an empty array
                a = np.load(path, allow_pickle=False)
            except (ValueError, OSError) as exc2:
                raise DataFileError(f"cannot read: {exc2}", file=path) from None
            a.flags.writeable = False
        want = self._vars[name]
        if list(a.shape) != list(want["shape"]) or a.dtype.str != want["dtype"]:
            raise DataFileError(f"shape {a.shape} / dtype {a.dtype.str} disagree with index.json "
                                f"({tuple(want['shape'])} / {want['dtype']})", file=path)
        a = a.view(np.ndarray)  # plain read-only array, still backed by the mapped file
        self._cache[name] = a
        return a

    def __iter__(self):
        return iter(self._vars)

    def __len__(self) -> int:
        return len(self._vars)

    def __contains__(self, name) -> bool:
        return name in self._vars

    def __repr__(self) -> str:
        items = ", ".join(f"{n}{tuple(v['shape'])}" for n, v in self._vars.items())
        return f"<Results {self.path}: {items}>"


def load_results(workdir, store: str = "est") -> Results:
    """Open ``data/results/<store>/`` of ``workdir`` (after recovering an interrupted save).

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory.
    store : str
        ``est`` or ``sim``.

    Returns
    -------
    Results
        Name -> read-only memory-mapped array (``.units``, ``.meta``, ``.shapes``).

    Raises
    ------
    navlab.core.errors.DataFileError
        The store is missing, the index is unreadable or newer than this navlab, or index and
        ``.npy`` files disagree (a file missing or unlisted).
    """
    root = results_dir(workdir, store)
    recover(root)
    return open_store(root, store)


def open_store(root, store: str = "est") -> Results:
    """Open the results store in the folder ``root`` (as :func:`load_results`, which finds it in a
    working directory; this also opens a staged store before it is swapped in).

    Parameters
    ----------
    root : str or os.PathLike
        The store folder (holding ``index.json``).
    store : str
        ``est`` or ``sim`` (for the message when there is none).

    Returns
    -------
    Results
        As :func:`load_results`.

    Raises
    ------
    navlab.core.errors.DataFileError
        As :func:`load_results`.
    """
    root = Path(root)
    index_path = root / INDEX
    if not index_path.is_file():
        who = "navlab-sim" if store == "sim" else "navlab-est"
        raise DataFileError(f"no results store '{store}' here (run {who} first)", file=index_path)
    try:
        index = json.loads(index_path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise DataFileError(f"not valid JSON: {exc.msg}", file=index_path, line=exc.lineno) from None
    if not isinstance(index, dict) or index.get("format") != FORMAT or "variables" not in index:
        raise DataFileError("not a navlab results index", file=index_path)
    if index.get("version", 0) > VERSION:
        raise DataFileError(f"results store version {index['version']} is newer than this navlab "
                            f"understands ({VERSION})", file=index_path)
    on_disk = {p.stem for p in root.glob("*.npy")}
    listed = set(index["variables"])
    if on_disk != listed:
        missing, extra = sorted(listed - on_disk), sorted(on_disk - listed)
        parts = ([f"missing files for {', '.join(missing)}"] if missing else []) + \
                ([f"files not in the index: {', '.join(e + '.npy' for e in extra)}"] if extra else [])
        raise DataFileError("index and files disagree: " + "; ".join(parts), file=index_path)
    return Results(root, index)


def export_text(workdir, store: str = "est") -> list[Path]:
    """Write every variable of the store as text under ``data/results/<store>/txt/<name>.txt``.

    Rows along axis 0, '%.17g'; (N, a, b, ...) arrays are flattened row-major to (N, a*b*...)
    columns (an (N, 3, 3) R_EL history becomes 9 columns R11 R12 R13 R21 ...), 0-d to one number.
    Units and original shapes go to ``txt/index.txt``.

    Parameters
    ----------
    workdir, store
        As for :func:`load_results`.

    Returns
    -------
    list of Path
        The files written: one per variable, then ``txt/index.txt``.

    Raises
    ------
    navlab.core.errors.DataFileError
        The store cannot be opened (:func:`load_results`).
    ValueError
        A complex variable (no text export).
    """
    return export_store_text(load_results(workdir, store).path, store)


def export_store_text(root, store: str = "est") -> list[Path]:
    """:func:`export_text` of the store in the folder ``root`` (e.g. a staged one).

    Parameters
    ----------
    root, store
        As for :func:`open_store`.

    Returns
    -------
    list of Path
        As :func:`export_text`.
    """
    res = open_store(root, store)
    folder = res.path / "txt"
    items, lines = [], ["# name  shape  unit  (text columns = the shape after axis 0, row-major)"]
    for name in res:
        a = np.asarray(res[name])
        if a.dtype.kind == "c":
            raise ValueError(f"{name}: complex values have no text export")
        flat = a.reshape(1, 1) if a.ndim == 0 else a.reshape(a.shape[0], int(np.prod(a.shape[1:])))
        items.append((folder / f"{name}.txt", format_matrix(flat.astype(float))))
        lines.append(f"{name}  {'x'.join(map(str, a.shape)) or 'scalar'}  {res.units[name] or '-'}")
    items.append((folder / "index.txt", "\n".join(lines) + "\n"))
    return write_many(items)
