"""Lineage: which data a result was computed from, and the refusal to use it with other data.

Every results store of the estimator (``data/results/est``), every export and every folder of
saved figures records the *lineage* of its inputs: a small JSON object (:func:`data_lineage`)

``data_run_id``
    the run id of the simulation ``data/`` holds (``data/navlab_run.json``, written by
    navlab-sim; None when ``data/`` has no marker, e.g. after navlab-preproc, which drops it);
``data_hash``
    a fingerprint of the data files: for every regular file at the top of ``data/`` (the D.2
    files, ``start_time.txt``, the truth files; not the marker, not hidden files, not the
    sub-folders ``results/`` and ``sim_ini_used/``) its name, its size and a BLAKE2b hash of its
    content (the whole file up to :data:`FULL_HASH_BYTES`, above that three samples of
    :data:`SAMPLE_BYTES` at its start, middle and end), combined into one hash;
``files``
    the per-file ``[size, hash]`` pairs, so a refusal can name the files that changed.

File times are not part of it: a copied working directory (``cp -r``) keeps its lineage.  A file
rewritten with the same size and the same bytes at the sampled places is not noticed above
FULL_HASH_BYTES (a new simulation or preprocessing changes the first bytes of every file).
Files deleted from ``data/`` since (navlab-batch keeps only the stores of a run) do not make a
store stale; a file new or changed does.

:func:`check_lineage` compares a store's record with what ``data/`` holds now and raises
:class:`StaleResultsError` (one line, exit 2 on the command line) when they differ, unless
``stale`` (the commands' ``--stale``) turns that into a warning.  A store written before navlab
recorded lineage gives a warning (it cannot be checked), never a refusal.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from navlab.core.errors import NavlabError, warn

__all__ = ["LINEAGE_KEY", "FULL_HASH_BYTES", "SAMPLE_BYTES", "StaleResultsError", "data_lineage",
           "store_lineage", "compare", "check_lineage", "write_lineage_file", "LINEAGE_FILE", "EXPORT_LINEAGE_FILE"]

#: The key of the lineage record in a store's ``index.json`` meta and in a marker.
LINEAGE_KEY = "lineage"
#: Files up to this size are hashed whole [bytes].
FULL_HASH_BYTES = 64 * 2 ** 20
#: Above FULL_HASH_BYTES: the size of each of the three hashed samples [bytes].
SAMPLE_BYTES = 4 * 2 ** 20
#: The lineage file written beside exported files and into a folder of saved figures.
LINEAGE_FILE = "navlab_lineage.json"
#: The lineage file navlab-export writes into the working directory beside its files.
EXPORT_LINEAGE_FILE = "export_lineage.json"
_SKIP = {"navlab_run.json"}


class StaleResultsError(NavlabError):
    """Results computed from other data than ``data/`` holds now."""


def _file_hash(path: Path, size: int) -> str:
    h = hashlib.blake2b(digest_size=16)
    with open(path, "rb") as fh:
        if size <= FULL_HASH_BYTES:
            for block in iter(lambda: fh.read(2 ** 20), b""):
                h.update(block)
        else:
            for at in (0, (size - SAMPLE_BYTES) // 2, size - SAMPLE_BYTES):
                fh.seek(at)
                h.update(fh.read(SAMPLE_BYTES))
    return h.hexdigest()


def data_lineage(workdir) -> dict:
    """The lineage of what ``<workdir>/data`` holds now (module docstring).

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory.

    Returns
    -------
    dict
        ``{"data_run_id": str or None, "data_hash": str, "files": {name: [size_bytes, hash]}}``
        (JSON-serialisable).
    """
    from navlab.core.staging import read_marker
    from navlab.core.workdir import data_dir
    d = data_dir(workdir)
    files = {}
    if d.is_dir():
        for e in sorted(os.scandir(d), key=lambda e: e.name):
            if e.name.startswith(".") or e.name in _SKIP or not e.is_file():
                continue
            size = e.stat().st_size
            files[e.name] = [size, _file_hash(Path(e.path), size)]
    total = hashlib.blake2b(json.dumps(files, sort_keys=True).encode(), digest_size=16)
    marker = read_marker(d) or {}
    run_id = marker.get("run_id") if marker.get("command") == "navlab-sim" else None
    return {"data_run_id": run_id, "data_hash": total.hexdigest(), "files": files}


def store_lineage(workdir, store: str = "est") -> dict | None:
    """The lineage recorded in the results store ``data/results/<store>`` (its ``index.json``
    meta), or None when the store has none (written before navlab recorded lineage) or is
    missing.

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory.
    store : str
        The store's name.

    Returns
    -------
    dict or None
        The record of :func:`data_lineage` made when the store was written.
    """
    from navlab.core.workdir import results_dir
    try:
        index = json.loads((results_dir(workdir, store) / "index.json").read_text("utf-8"))
    except (OSError, ValueError):
        return None
    rec = index.get("meta", {}).get(LINEAGE_KEY) if isinstance(index, dict) else None
    return rec if isinstance(rec, dict) and "data_hash" in rec else None


def compare(recorded: dict, now: dict, what: str) -> str | None:
    """Why ``recorded`` (a lineage record of ``what``) does not belong to ``now``; None when it
    does: the same simulation run (or no run id on one side) and no file of ``now`` new or
    different (files deleted since, e.g. the text files navlab-batch does not keep, are no
    contradiction).

    Parameters
    ----------
    recorded, now : dict
        Records of :func:`data_lineage`.
    what : str
        The result, for the message (e.g. ``'data/results/est'``).

    Returns
    -------
    str or None
        The sentence naming both runs (or the files that changed), without the advice.
    """
    r_id, n_id = recorded.get("data_run_id"), now.get("data_run_id")
    if r_id and n_id and r_id != n_id:
        return f"{what} was computed from simulation run {r_id}; data/ now holds run {n_id}"
    if recorded.get("data_hash") == now.get("data_hash"):
        return None
    old, new = recorded.get("files") or {}, now.get("files") or {}
    changed = sorted(n for n in new if old.get(n) != new[n])
    if not changed:                  # files deleted since (navlab-batch keeps only the stores)
        return None
    names = ", ".join(changed[:4]) + (" ..." if len(changed) > 4 else "")
    src = f"simulation run {r_id}" if r_id else "other data"
    held = f"data/ now holds run {n_id}, " if n_id else ""
    return f"{what} was computed from {src}; {held}data/ files changed since: {names}"


def check_lineage(workdir, store: str = "est", *, stale: bool = False,
                  redo: str = "navlab-est") -> None:
    """Refuse a results store that was computed from other data than ``data/`` holds now.

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory.
    store : str
        The results store (``est``).
    stale : bool
        Use it anyway: a warning instead of the refusal (the commands' ``--stale``).
    redo : str
        The command that makes the store anew (named in the message).

    Raises
    ------
    StaleResultsError
        The store's lineage differs from ``data/`` now, and not ``stale``.  A missing store
        passes (the caller says what is missing); a store without lineage gives a warning.
    """
    from navlab.core.workdir import results_dir
    what = f"data/results/{store}"
    if not (results_dir(workdir, store) / "index.json").is_file():
        return
    rec = store_lineage(workdir, store)
    if rec is None:
        warn(f"{what} records no lineage (written by an older navlab): it cannot be checked "
             f"against data/; run {redo} to be sure it belongs to the data")
        return
    why = compare(rec, data_lineage(workdir), what)
    if why is None:
        return
    if stale:
        warn(f"{why}: used anyway (--stale)")
        return
    raise StaleResultsError(f"{why}: run {redo}, or pass --stale to use it anyway")


def write_lineage_file(folder, workdir, store: str = "est", extra: dict | None = None,
                       name: str = LINEAGE_FILE) -> Path:
    """Write :data:`LINEAGE_FILE` into ``folder`` (exported files, saved figures): the lineage of
    the store they were made from and of ``data/`` at that time.

    Parameters
    ----------
    folder : str or os.PathLike
        Where the exported files or figures are.
    workdir : str or os.PathLike
        The working directory.
    store : str
        The results store they were made from.
    extra : dict, optional
        More entries (e.g. ``{"command": "navlab-export", "files": [...]}``).
    name : str
        The file's name (:data:`LINEAGE_FILE`; navlab-export: :data:`EXPORT_LINEAGE_FILE`).

    Returns
    -------
    Path
        The file written (atomically).
    """
    from navlab.core.staging import atomic_write, read_marker
    from navlab.core.workdir import results_dir
    rec = {"store": store, "store_run_id": (read_marker(results_dir(workdir, store)) or {})
           .get("run_id"), "store_lineage": store_lineage(workdir, store),
           LINEAGE_KEY: data_lineage(workdir)}
    rec.update(extra or {})
    path = Path(folder) / name
    atomic_write(path, json.dumps(rec, indent=1, default=str) + "\n")
    return path
