"""Where things live in a working directory (guide 3.3.2).

A working directory holds the ini files the user edits and a ``data/`` folder with the data files
(Appendix D.2), the truth files written by the simulator and the results store ``data/results/``.
File names are matched case-insensitively, as NavLab on Windows did (``Simulator.ini`` is
``simulator.ini``).  :class:`Workdir` is a working directory opened once (its folders, its files,
the sensors present), handed down to the readers.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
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


@dataclass(frozen=True, eq=False)
class Workdir:
    """A working directory opened once: its folder, ``data/``, the results stores, its files
    (found case-insensitively) and the sensors whose D.2 files ``data/`` holds.

    It is an ``os.PathLike`` of the working directory, so every reader that takes a working
    directory takes it; those that need what was resolved ask it (:meth:`of`) instead of
    resolving it again.  ``present``: the sensors present in ``data/`` (``IMU`` first, then the
    registry's order) when the opener knew them (``navlab.sensors.files.open_workdir``), else
    None.

    Examples
    --------
    >>> import os, tempfile
    >>> wd = Workdir.open(tempfile.gettempdir())
    >>> os.fspath(wd) == os.fspath(wd.path) and wd.data == wd.path / "data"
    True
    >>> Workdir.of(wd) is wd
    True
    """

    path: Path
    present: tuple[str, ...] | None = None

    @classmethod
    def open(cls, workdir: str | os.PathLike,
             present: tuple[str, ...] | None = None) -> "Workdir":
        """Open ``workdir`` (a path, or a Workdir whose ``present`` is kept unless given).

        Parameters
        ----------
        workdir : str or os.PathLike
            The working directory.
        present : tuple of str, optional
            The sensors whose D.2 files are in ``data/``.

        Returns
        -------
        Workdir
            The opened working directory.

        Raises
        ------
        navlab.core.errors.ConfigError
            ``workdir`` exists and is not a folder.
        """
        if isinstance(workdir, Workdir):
            return workdir if present is None else cls(workdir.path, tuple(present))
        path = Path(workdir)
        if path.exists() and not path.is_dir():
            raise ConfigError("the working directory is not a folder", file=path)
        return cls(path, None if present is None else tuple(present))

    @classmethod
    def of(cls, workdir: str | os.PathLike) -> "Workdir":
        """``workdir`` itself when it is a Workdir, else :meth:`open` of it.

        Parameters
        ----------
        workdir : str or os.PathLike
            A working directory, opened or not.

        Returns
        -------
        Workdir
            The opened working directory.
        """
        return workdir if isinstance(workdir, Workdir) else cls.open(workdir)

    def __fspath__(self) -> str:
        return os.fspath(self.path)

    def __truediv__(self, other) -> Path:
        return self.path / other

    def __str__(self) -> str:
        return str(self.path)

    @property
    def data(self) -> Path:
        """``<workdir>/data`` (:func:`data_dir`).

        Returns
        -------
        Path
            The data folder (it need not exist).
        """
        return data_dir(self.path)

    def results(self, store: str = "est") -> Path:
        """The results store folder of ``store`` (:func:`results_dir`).

        Parameters
        ----------
        store : str
            ``sim`` or ``est``.

        Returns
        -------
        Path
            ``<workdir>/data/results/<store>``.
        """
        return results_dir(self.path, store)

    def file(self, name: str) -> Path | None:
        """The working-directory file ``name`` (an ini or quality file), found ignoring case
        (:func:`find_file_ci`), or None.

        Parameters
        ----------
        name : str
            The file name, e.g. ``estimator.ini``.

        Returns
        -------
        Path or None
            Its path as spelled on disk.
        """
        return find_file_ci(self.path, name)

    def data_file(self, name: str) -> Path | None:
        """The file ``name`` in ``data/``, found ignoring case, or None.

        Parameters
        ----------
        name : str
            The file name, e.g. ``DVL_tv.txt``.

        Returns
        -------
        Path or None
            Its path as spelled on disk.
        """
        return find_file_ci(self.data, name)
