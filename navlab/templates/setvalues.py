"""``navlab-set``: change keys of a working directory's ini files from the command line.

``navlab-set -C DIR estimator.ini use_NHC=0 std_w_NHC_y=0.2`` changes only the value texts of
those keys (comments, spacing and every other line stay byte for byte: navlab.core.ini
:func:`~navlab.core.ini.update_values`), after checking that the file's dataclass has each key
(a did-you-mean for a typo) and that the file with the new values loads (the key's own check:
a flag 0 or 1, a std >= 0, ...). The old file is kept as ``<name>.bak``. Nothing is written when
any assignment is wrong. It is what a tutorial or a script uses instead of an editor.
"""

from __future__ import annotations

import difflib
import os
import shutil
import tempfile
import warnings
from pathlib import Path

from navlab.core.config import load_config
from navlab.core.config.base import key_specs
from navlab.core.errors import ConfigError, NavlabWarning
from navlab.core.ini import KEY_RE, update_values
from navlab.core.workdir import find_file_ci
from navlab.sensors import configs

__all__ = ["parse_assignments", "set_values"]


def parse_assignments(assignments) -> dict[str, str]:
    """``["key=value", ...]`` -> ``{key: value text}`` (the text as given, stripped).

    Parameters
    ----------
    assignments : iterable of str
        ``key=value`` words (a value may hold spaces and ``=``: ``"v=[1 2 3]"``).

    Returns
    -------
    dict of str to str

    Raises
    ------
    ConfigError
        A word without ``=``, an empty key or value, or a key that is not an identifier.
    """
    out: dict[str, str] = {}
    for word in assignments:
        key, sep, value = word.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value or not KEY_RE.fullmatch(key):
            raise ConfigError(f"{word!r} is not key=value (e.g. use_NHC=0)")
        out[key] = value
    return out


def _ini_class(name: str):
    for cls in configs.config_classes():
        if cls.FILENAME.lower() == name.lower():
            return cls
    names = [c.FILENAME for c in configs.config_classes()]
    close = difflib.get_close_matches(name, names, n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]}?" if close else ""
    raise ConfigError(f"navlab has no ini file {name}{hint} (one of {', '.join(names)})")


def set_values(workdir: str | os.PathLike, filename: str, assignments) -> Path:
    """Set ``key=value`` assignments in ``filename`` (e.g. estimator.ini) of ``workdir``.

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory.
    filename : str
        One of navlab's ini files (any spelling of its name), or a path to one
        (``run3/estimator.ini``: relative to ``workdir``, or absolute).
    assignments : iterable of str
        ``key=value`` words; keys match ignoring case and are written as the dataclass spells
        them when the file does not have them yet.

    Returns
    -------
    Path
        The file changed (its old text in ``<name>.bak``).

    Raises
    ------
    ConfigError
        An unknown file or key, a malformed assignment, a missing file, or a value the key's
        check refuses (the message names the file, the line and the key).
    """
    given = Path(filename)
    if given.name != str(filename):
        workdir, filename = Path(workdir) / given.parent, given.name
    cls = _ini_class(filename)
    values = parse_assignments(assignments)
    specs = {k.lower(): k for k in key_specs(cls)}
    named = {}
    for key, value in values.items():
        if key.lower() not in specs:
            close = difflib.get_close_matches(key, list(specs.values()), n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]}?" if close else ""
            raise ConfigError(f"{cls.FILENAME} has no key {key}{hint}", key=key)
        named[specs[key.lower()]] = value
    path = find_file_ci(workdir, cls.FILENAME)
    if path is None:
        raise ConfigError(f"no {cls.FILENAME} in {workdir} (navlab-new makes one)")
    with tempfile.TemporaryDirectory(prefix="navlab-set-") as tmp:
        trial = Path(tmp) / path.name
        shutil.copy2(path, trial)
        update_values(trial, named, backup=False, append_note="navlab-set")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NavlabWarning)      # the real file's own warnings
            try:
                load_config(cls, tmp)
            except ConfigError as err:
                raise ConfigError(str(err).replace(str(trial), str(path))) from None
    return update_values(path, named, backup=True, append_note="navlab-set")
