"""Where things live in a working directory (guide 3.3.2).

A working directory holds the ini files the user edits and a ``data/`` folder with the data files
(Appendix D.2), the truth files written by the simulator and the results store ``data/results/``.
File names are matched case-insensitively, as NavLab on Windows did (``Simulator.ini`` is
``simulator.ini``).
"""

from __future__ import annotations

import os
from pathlib import Path

from navlab.core.errors import ConfigError

DATA_DIR = "data"
RESULTS_DIR = "results"


def find_file_ci(folder: str | os.PathLike, name: str) -> Path | None:
    """The file in ``folder`` whose name equals ``name`` ignoring case, or None.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder to look in (a missing folder holds nothing).
    name : str
        File name, e.g. ``simulator.ini``.

    Returns
    -------
    Path or None
        ``folder / <the spelling on disk>``, or None when there is no such file (folders of
        that name do not count).

    Raises
    ------
    navlab.core.errors.ConfigError
        Two spellings exist at once (``Simulator.ini`` and ``simulator.ini``), naming both,
        because navlab cannot know which one the user edited; ``folder`` is a file, or cannot
        be listed.
    """
    folder = Path(folder)
    exact = folder / name
    try:
        entries = os.listdir(folder)
    except FileNotFoundError:
        return None
    except NotADirectoryError:
        raise ConfigError("exists and is not a folder", file=folder) from None
    except PermissionError:
        raise ConfigError("cannot list the folder (permission denied)", file=folder) from None
    matches = sorted(e for e in entries if e.lower() == name.lower() and (folder / e).is_file())
    if len(matches) > 1:
        raise ConfigError(
            "two spellings of the same file are present: "
            + " and ".join(str(folder / m) for m in matches)
            + "; keep one of them", file=exact)
    return folder / matches[0] if matches else None


def data_dir(workdir: str | os.PathLike) -> Path:
    """``<workdir>/data``, where the D.2 data files live.

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory.

    Returns
    -------
    Path
        The data folder (it need not exist).
    """
    return Path(workdir) / DATA_DIR


def results_dir(workdir: str | os.PathLike, store: str = "est") -> Path:
    """``<workdir>/data/results/<store>``: the results store of one part (``sim`` or ``est``).

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory.
    store : str
        The store's name: ``sim`` (simulator) or ``est`` (estimator).

    Returns
    -------
    Path
        The store folder (it need not exist).
    """
    return data_dir(workdir) / RESULTS_DIR / store
