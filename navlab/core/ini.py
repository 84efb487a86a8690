"""Reading and writing NavLab's ini files (guide 3.3.2, 4.1 and Appendix E): syntax only.

The ini files are Matlab-flavoured text: one ``name = value`` per line, ``%`` starts a comment,
banner and free-text lines are ignored.  This module knows nothing about which keys exist (that is
:mod:`navlab.core.config`); it turns a file into ``key -> IniEntry`` and back.

Values (``IniEntry.value``):

- numbers (``2.91e-5``, ``-3.620``, ``100e-6``, ``Inf``, ``NaN``) -> ``float``;
- Matlab vectors (``[1 2 3]``, ``[1, 2, 3]``, ``[1;2;3]``, transposed ``[1 2 3]'``) -> 1-D
  ``numpy.ndarray`` of float (matrices are refused);
- quoted strings (``'text'`` or ``"text"``; a doubled quote inside is one quote) -> ``str``; a ``%``
  inside the quotes is part of the string;
- any other text (``G:\\RecordedData\\Run20010710_2\\data\\``) -> ``str``.

A trailing ``;`` is allowed.  Lines that are empty, start with ``%`` or ``#`` (banners) or contain no
``=`` before any ``%`` (free text such as ``Current values: Honeywell HG 1700``) are ignored, and so
is the example line ``variable = value`` that every legacy file carries under ``% Syntax:``.  Files
may use CRLF, tabs and latin-1 bytes (decoded as UTF-8, falling back to latin-1), and UTF-16
(Notepad's "Unicode"); a file that is not text (control characters) is an IniError.

Errors: ``key =`` without a value, a key that is not an identifier, or a malformed vector/quoted
string raise :class:`navlab.core.errors.IniError` with file and line.  A key given twice gives a
:class:`navlab.core.errors.NavlabWarning` naming both lines; the last one wins.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from navlab.core.errors import IniError, warn
from navlab.core.staging import atomic_write

__all__ = ["IniEntry", "IniFile", "IniItem", "IniSection", "read_ini", "parse_ini_text",
           "write_ini", "format_ini", "format_value", "format_float", "decode_ini_bytes",
           "KEY_RE"]

#: What an ini key must look like (an ASCII Matlab/Python identifier).
KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_NUMBER_RE = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf|nan)\Z", re.IGNORECASE)
_BANNER_WIDTH = 72


@dataclass
class IniEntry:
    """One ``key = value`` line.

    ``value`` is float, 1-D ndarray or str; ``raw`` is the value text as written (without the comment
    and the trailing ``;``); ``line`` is 1-based; ``comment`` is the text after ``%`` (stripped).
    """

    key: str
    value: Any
    raw: str
    line: int
    comment: str = ""


@dataclass
class IniFile:
    """A parsed ini file: ``entries`` in file order (last duplicate wins), ``warnings`` as text."""

    path: Path
    entries: dict[str, IniEntry] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    def __getitem__(self, key: str) -> Any:
        return self.entries[key].value

    def __contains__(self, key: str) -> bool:
        return key in self.entries

    def get(self, key: str, default: Any = None) -> Any:
        """The value of ``key``, or ``default`` when the file does not give it.

        Parameters
        ----------
        key : str
            The ini key (case-sensitive, as written in the file).
        default : object
            Returned when the file has no such key.

        Returns
        -------
        float or ndarray or str or object
            The parsed value (module docstring), or ``default``.
        """
        entry = self.entries.get(key)
        return default if entry is None else entry.value


@dataclass
class IniItem:
    """One line for :func:`write_ini`: ``key = value % unit: comment``."""

    key: str
    value: Any
    unit: str = ""
    comment: str = ""


@dataclass
class IniSection:
    """A ``%`` banner for :func:`write_ini` (a section title between two rows of ``%``)."""

    title: str


# ----------------------------------------------------------------------------------------- reading

def read_ini(path: str | os.PathLike) -> IniFile:
    """Parse the ini file at ``path`` (see the module docstring for the syntax).

    Duplicate keys give a NavlabWarning (the last one is used).

    Parameters
    ----------
    path : str or os.PathLike
        The ini file.

    Returns
    -------
    IniFile
        Its entries in file order (``.entries[key].value``, ``.raw``, ``.line``).

    Raises
    ------
    navlab.core.errors.IniError
        The file cannot be read, is not text (:func:`decode_ini_bytes`), or has a syntax error
        (naming file and line).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise IniError(f"cannot read the ini file: {exc.strerror or exc}", file=path) from None
    return parse_ini_text(decode_ini_bytes(data, path)[0], path)


#: C0 control characters a text file never holds (tab, line feed, vertical tab, form feed and
#: carriage return are text; Ctrl-Z ends old DOS files and is allowed at the very end).
_CONTROL_RE = re.compile("[\x00-\x08\x0e-\x1f\x7f]")


def _utf16_without_bom(data: bytes) -> str | None:
    """'utf-16-le' or 'utf-16-be' when ``data`` looks like UTF-16 text without a byte-order mark
    (mostly ASCII: every other byte zero), else None."""
    n = len(data) // 2
    if n < 2 or len(data) % 2:
        return None
    zero_odd = data[1::2].count(0)
    zero_even = data[0::2].count(0)
    if zero_odd >= 0.9 * n and zero_even <= 0.1 * n:
        return "utf-16-le"
    if zero_even >= 0.9 * n and zero_odd <= 0.1 * n:
        return "utf-16-be"
    return None


def decode_ini_bytes(data: bytes, path: str | os.PathLike = "<bytes>") -> tuple[str, str]:
    """(text, encoding) of an ini file's bytes.

    UTF-8 (with or without a byte-order mark) and latin-1 (legacy Windows files) as before; UTF-16
    (Windows Notepad's "Unicode", with a byte-order mark, or without one when the text is mostly
    ASCII) is decoded too.  Bytes that are no text (control characters other than tab, line breaks
    and form feed, e.g. a binary or random file) raise IniError "not a text file" naming the line.
    A Ctrl-Z at the very end (old DOS files) is dropped; line ends are kept as they are.

    Parameters
    ----------
    data : bytes
        The file's content.
    path : str or os.PathLike
        Its path, for messages.

    Returns
    -------
    text : str
        The decoded text.
    encoding : str
        ``'utf-8'``, ``'latin-1'``, ``'utf-16-le'`` or ``'utf-16-be'``.

    Raises
    ------
    navlab.core.errors.IniError
        UTF-16 that does not decode, or control characters (not a text file).

    Examples
    --------
    >>> decode_ini_bytes("h = 0.1\\n".encode("utf-16"))
    ('h = 0.1\\n', 'utf-16-le')
    >>> text, encoding = decode_ini_bytes(b"z = 50 % \\xb0C\\n")
    >>> encoding, text == "z = 50 % \\u00b0C\\n"
    ('latin-1', True)
    """
    enc = None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        enc = "utf-16"
    else:
        enc = _utf16_without_bom(data)
    if enc is not None:
        try:
            text = data.decode(enc)
        except UnicodeDecodeError:
            raise IniError("a UTF-16 file that does not decode: save it as ANSI or UTF-8 "
                           "(in Notepad: Save as, Encoding)", file=path) from None
        if enc == "utf-16":
            enc = "utf-16-be" if data.startswith(b"\xfe\xff") else "utf-16-le"
    else:
        try:
            text, enc = data.decode("utf-8-sig"), "utf-8"
        except UnicodeDecodeError:
            text, enc = data.decode("latin-1"), "latin-1"
    if text.endswith("\x1a"):
        text = text[:-1]
    bad = _CONTROL_RE.search(text)
    if bad is not None:
        line = text.count("\n", 0, bad.start()) + 1
        raise IniError(f"not a text file (control character 0x{ord(bad.group()):02x} on this line): "
                       "an ini file is plain text; is this the right file?", file=path, line=line)
    return text, enc


def parse_ini_text(text: str, path: str | os.PathLike = "<string>") -> IniFile:
    """Parse ini text as if read from ``path`` (used for messages only).

    Parameters
    ----------
    text : str
        The file's text (LF or CRLF line ends).
    path : str or os.PathLike
        The file name used in messages and ``IniFile.path``.

    Returns
    -------
    IniFile
        Its entries in file order; a key given twice keeps the last value (and warns).

    Raises
    ------
    navlab.core.errors.IniError
        ``key =`` without a value, a key that is not an identifier, a malformed vector or
        quoted string (naming file, line and key).

    Examples
    --------
    >>> ini = parse_ini_text("% General parameters\\nh = 0.1  % s: time step\\n"
    ...                      "p = [1 2 3]'\\nname = 'Run 7'\\n", "simulator.ini")
    >>> ini["h"], ini["p"], ini["name"], ini.entries["h"].line, ini.entries["h"].comment
    (0.1, array([1., 2., 3.]), 'Run 7', 2, 's: time step')
    """
    path = Path(path)
    ini = IniFile(path=path)
    for lineno, line in enumerate(text.split("\n"), start=1):
        entry = _parse_line(line.rstrip("\r"), path, lineno)
        if entry is None:
            continue
        old = ini.entries.pop(entry.key, None)
        if old is not None:
            msg = (f"{entry.key} is given twice, at {path}:{old.line} and {path}:{lineno}; "
                   f"the last one ({path}:{lineno}) is used")
            ini.warnings.append(msg)
            warn(msg, file=path, line=lineno, key=entry.key)
        ini.entries[entry.key] = entry
    return ini


def _parse_line(line: str, path: Path, lineno: int) -> IniEntry | None:
    """The entry on one line, or None for banners, comments, free text and blank lines."""
    s = line.strip()
    if not s or s[0] in "%#":
        return None
    code = s.split("%", 1)[0]
    if "=" not in code:
        return None  # free text ("Current values: ...", "posm_sim_init.m")
    key, rest = s.split("=", 1)
    key = key.strip()
    if not KEY_RE.match(key):
        raise IniError(f"'{key}' is not a valid ini key (letters, digits and _, not starting "
                       "with a digit)", file=path, line=lineno)
    raw, comment = _split_comment(rest, path, lineno, key)
    if key == "variable" and raw == "value":
        return None  # the "% Syntax:" example line of every legacy file
    if raw.endswith(";"):
        raw = raw[:-1].rstrip()
    if not raw:
        raise IniError("no value after '='", file=path, line=lineno, key=key)
    value = _parse_value(raw, path, lineno, key)
    return IniEntry(key=key, value=value, raw=raw, line=lineno, comment=comment)


def _split_comment(rest: str, path: Path, lineno: int, key: str) -> tuple[str, str]:
    """Split the text after '=' into (value text, comment); quotes protect a '%'."""
    body = rest.strip()
    if body[:1] in ("'", '"'):
        end = _closing_quote(body)
        if end < 0:
            raise IniError("quoted string without a closing quote", file=path, line=lineno, key=key)
        raw, after = body[:end + 1], body[end + 1:].strip()
        if after.startswith(";"):
            after = after[1:].strip()
        if after and not after.startswith("%"):
            raise IniError(f"unexpected text after the closing quote: {after!r}", file=path,
                           line=lineno, key=key)
        return raw, after[1:].strip()
    raw, _, comment = body.partition("%")
    return raw.strip(), comment.strip()


def _closing_quote(body: str) -> int:
    """Index of the quote closing ``body[0]`` (a doubled quote is an escaped quote), or -1."""
    q, i = body[0], 1
    while i < len(body):
        if body[i] == q:
            if i + 1 < len(body) and body[i + 1] == q:
                i += 2
                continue
            return i
        i += 1
    return -1


def _parse_value(raw: str, path: Path, lineno: int, key: str) -> Any:
    """float, 1-D ndarray or str for the value text ``raw`` (comment and ';' removed)."""
    if raw[0] in ("'", '"'):
        q = raw[0]
        return raw[1:-1].replace(q + q, q)
    if _NUMBER_RE.match(raw):
        return float(raw)
    if raw.startswith("["):
        return _parse_vector(raw, path, lineno, key)
    return raw


def _parse_vector(raw: str, path: Path, lineno: int, key: str) -> np.ndarray:
    """A Matlab row/column vector ``[1 2 3]``, ``[1, 2, 3]``, ``[1;2;3]`` or ``[1 2 3]'``."""
    body = raw
    for tail in (".'", "'"):
        if body.endswith(tail):
            body = body[:-len(tail)].rstrip()
            break
    if not body.endswith("]"):
        raise IniError(f"vector without a closing ']': {raw!r}", file=path, line=lineno, key=key)
    rows = [r.replace(",", " ").split() for r in body[1:-1].split(";")]
    rows = [r for r in rows if r]
    if len(rows) > 1 and any(len(r) > 1 for r in rows):
        raise IniError(f"only vectors are supported, not matrices: {raw!r}", file=path,
                       line=lineno, key=key)
    tokens = [t for r in rows for t in r]
    bad = [t for t in tokens if not _NUMBER_RE.match(t)]
    if bad:
        raise IniError(f"vector element {bad[0]!r} is not a number", file=path, line=lineno,
                       key=key)
    return np.array([float(t) for t in tokens], dtype=float)


# ----------------------------------------------------------------------------------------- writing

def format_float(x: float) -> str:
    """Text for a float that reads back exactly: integers without '.0', otherwise ``repr``.

    Parameters
    ----------
    x : float
        Any float (or int).

    Returns
    -------
    str
        ``str(int(x))`` for integral values below 1e15 (not -0.0), else ``repr(float(x))``.

    Examples
    --------
    >>> format_float(2.0), format_float(0.1), format_float(-0.0), format_float(float("inf"))
    ('2', '0.1', '-0.0', 'inf')
    """
    x = float(x)
    if math.isfinite(x) and x.is_integer() and abs(x) < 1e15 and not (x == 0 and
                                                                      math.copysign(1, x) < 0):
        return str(int(x))
    return repr(x)


def format_value(value: Any) -> str:
    """Ini text for a value: number, 1-D vector ``[a b c]`` or quoted string.

    Parameters
    ----------
    value : float or int or str or (n,) array_like
        A number, a 1-D vector (list, tuple or ndarray) or a string.

    Returns
    -------
    str
        The value as it reads back exactly (:func:`format_float`; strings in single quotes with
        a doubled quote inside).

    Raises
    ------
    ValueError
        A string with a line break or a control character, an array that is not 1-D.
    TypeError
        Any other type.

    Examples
    --------
    >>> format_value(2.91e-5), format_value([1.0, 2.0, 3.5]), format_value("it's")
    ('2.91e-05', '[1 2 3.5]', "'it''s'")
    """
    if isinstance(value, str):
        if "\n" in value or "\r" in value:
            raise ValueError("an ini string value cannot contain a line break")
        if _CONTROL_RE.search(value):
            raise ValueError("an ini string value cannot contain control characters")
        return "'" + value.replace("'", "''") + "'"
    if isinstance(value, (int, float, np.integer, np.floating)):
        return format_float(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value, dtype=float)
        if arr.ndim != 1:
            raise ValueError(f"only 1-D vectors can be written to an ini file, got shape "
                             f"{arr.shape}")
        return "[" + " ".join(format_float(v) for v in arr) + "]"
    raise TypeError(f"cannot write a {type(value).__name__} to an ini file")


def _as_item(item: Any) -> IniItem | IniSection:
    if isinstance(item, (IniItem, IniSection)):
        return item
    if isinstance(item, str):
        return IniSection(item)
    if isinstance(item, tuple) and 2 <= len(item) <= 4:
        return IniItem(*item)
    raise TypeError(f"not an ini item: {item!r}")


def _banner(title: str) -> list[str]:
    if _CONTROL_RE.search(title):
        raise ValueError("a header or section title cannot contain control characters")
    rule = "%" * _BANNER_WIDTH
    return [rule, *(("% " + t).rstrip() for t in title.splitlines()), rule]


def _render(items: list[IniItem | IniSection], header: Iterable[str] | str | None) -> str:
    keys = [it for it in items if isinstance(it, IniItem)]
    for it in keys:
        if not KEY_RE.match(it.key):
            raise ValueError(f"not a valid ini key: {it.key!r}")
    texts = [format_value(it.value) for it in keys]
    kw = min(max((len(it.key) for it in keys), default=0), 40)
    vw = min(max((len(t) for t in texts), default=0), 24)
    out: list[str] = []
    if header is not None:
        lines = header.splitlines() if isinstance(header, str) else list(header)
        out += _banner("\n".join(lines)) + [""]
    values = iter(texts)
    for it in items:
        if isinstance(it, IniSection):
            if out and out[-1] != "":
                out.append("")
            out += _banner(it.title)
            continue
        line = f"{it.key:<{kw}} = {next(values)}"
        note = ": ".join(p for p in (it.unit, it.comment) if p)
        if "\n" in note or "\r" in note or _CONTROL_RE.search(note):
            raise ValueError(f"a comment cannot contain a line break or a control character "
                             f"({it.key})")
        if note:
            line = f"{line:<{kw + 3 + vw}}  % {note}"
        out.append(line.rstrip())
    return "\n".join(out) + "\n"


def write_ini(path: str | os.PathLike, items: Iterable[Any],
              header: Iterable[str] | str | None = None) -> Path:
    """Write ``items`` as an ini file at ``path``, atomically (temporary file + ``os.replace``).

    The file gets the mode an ordinary ``open`` gives (0666 & ~umask), as every navlab output
    (navlab.core.staging.atomic_write).
    ``items``: :class:`IniItem` (or a tuple ``(key, value[, unit[, comment]])``) for a line
    ``key = value % unit: comment``, :class:`IniSection` (or a str) for a ``%`` banner.
    ``header``: lines written in a banner at the top.  Floats are written so that they read back
    exactly (``repr``), vectors as ``[a b c]``, strings quoted.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write (replaced as a whole).
    items : iterable
        :class:`IniItem` / ``(key, value[, unit[, comment]])`` tuples and :class:`IniSection` /
        str banners, in file order.
    header : iterable of str or str or None
        The lines of the top banner; None for none.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        A key that is not an identifier, a value that cannot be written (:func:`format_value`),
        or a comment or title with a line break or a control character.
    TypeError
        An item that is neither an IniItem/IniSection, a str nor a 2- to 4-tuple, or a value
        of a type :func:`format_value` cannot write.
    """
    return atomic_write(Path(path), format_ini(items, header).encode("utf-8"))


def format_ini(items: Iterable[Any], header: Iterable[str] | str | None = None) -> str:
    """The text :func:`write_ini` writes for ``items`` and ``header``.

    Parameters
    ----------
    items : iterable
        As for :func:`write_ini`.
    header : iterable of str or str or None
        As for :func:`write_ini`.

    Returns
    -------
    str
        The ini text, ending with a line break.

    Examples
    --------
    >>> print(format_ini([("h", 0.1, "s", "time step"), ("random_seed", 1977)]), end="")
    h           = 0.1  % s: time step
    random_seed = 1977
    """
    return _render([_as_item(it) for it in items], header)


# ------------------------------------------------------------------------------ changing values
def replace_values(text: str, values: dict[str, str]) -> tuple[str, list[str]]:
    """``text`` of an ini file with the value texts of ``values`` replaced, all else as it was.

    Only the value of each ``key = value`` line changes (its spacing and its ``%`` comment stay);
    key names match ignoring case, as the reader does.  A key given twice in the file gets the new
    value on its last line (the one the reader uses).

    Parameters
    ----------
    text : str
        The file's text.
    values : dict of str to str
        ``{key: value text}``; the text is written as given (``'1'``, ``'[1 2 3]'``,
        ``"'imu.csv'"``).

    Returns
    -------
    text : str
        The new text.
    missing : list of str
        The keys of ``values`` that are not in ``text`` (nothing is added for them).
    """
    missing = []
    for key, value in values.items():
        pattern = re.compile(rf"(?im)^([ \t]*{re.escape(key)}[ \t]*=[ \t]*)"
                             r"('(?:[^']|'')*'|\"(?:[^\"]|\"\")*\"|\[[^\]\n]*\]'?|[^%#;\s]+)")
        found = list(pattern.finditer(text))
        if not found:
            missing.append(key)
            continue
        m = found[-1]
        text = text[:m.start(2)] + value + text[m.end(2):]
    return text, missing


def update_values(path: str | os.PathLike, values: dict[str, str], *, backup: bool = True,
                  append_note: str | dict[str, str] = "") -> Path:
    """Change value texts of an ini file in place (:func:`replace_values`), atomically.

    The file keeps its encoding (UTF-16 with its byte-order mark; UTF-8 or latin-1 bytes outside
    the changed values byte for byte).  Keys not in the file are appended as ``key = value``
    lines (with ``% append_note``), ending as the file's lines end (CRLF or LF).  With
    ``backup`` the old file is copied to ``<name>.bak`` first.  This is the one writer of ini
    values: navlab-set, navlab-init --write, navlab-tune --write and navlab-allan --write use
    it.

    Parameters
    ----------
    path : str or os.PathLike
        The ini file.
    values : dict of str to str
        ``{key: value text}``.
    backup : bool
        Keep the old file as ``<name>.bak``.
    append_note : str or dict of str to str
        The comment of appended lines, or one per key (``{key: comment}``; a key without one
        gets none).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    navlab.core.errors.IniError
        The file is not a text file.
    """
    import shutil
    path = Path(path)
    raw = path.read_bytes()
    enc = decode_ini_bytes(raw, path)[1]
    utf16 = enc.startswith("utf-16")
    src = raw.decode(enc) if utf16 else raw.decode("utf-8", errors="surrogateescape")
    bom = src.startswith("\ufeff")
    src, missing = replace_values(src.lstrip("\ufeff"), values)
    if missing:
        nl = "\r\n" if "\r\n" in src else "\n"
        notes = append_note if isinstance(append_note, dict) else dict.fromkeys(missing,
                                                                                append_note)
        src = src + ("" if not src or src.endswith(("\n", "\r")) else nl) + "".join(
            f"{k} = {values[k]}{'   % ' + notes[k] if notes.get(k) else ''}{nl}"
            for k in missing)
    if bom or utf16:
        src = "\ufeff" + src
    out = src.encode(enc) if utf16 else src.encode("utf-8", errors="surrogateescape")
    if backup:
        shutil.copy2(path, path.with_name(path.name + ".bak"))
    return atomic_write(path, out)
