"""The binary sidecar cache of large text data files (navlab.core.textcache, docs/data-files.md):
the reader always returns exactly what parsing the text gives, whatever happens to the text file
or to the cache; a stale, damaged or unwritable cache is ignored; navlab-sim's replacement of
data/ does not carry an old cache over."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navlab.core import datafiles, staging, textcache
from navlab.core.errors import DataFileError
from navlab.core.textcodec import parse_matrix


@pytest.fixture(autouse=True)
def small_files_cached(monkeypatch):
    """Cache files of any size here (the default leaves out files below 4 MiB)."""
    monkeypatch.setattr(textcache, "MIN_BYTES", 1)
    monkeypatch.delenv("NAVLAB_TEXT_CACHE", raising=False)


def _table(rng, rows, cols=3):
    a = rng.standard_normal((rows, cols)) * 10.0 ** rng.integers(-8, 8, size=(rows, cols))
    a[0, 0] = -0.0
    return a


def _text_values(path: Path, **kw):
    """What parsing the text gives (no cache): the array, or the DataFileError's type and text."""
    try:
        m = parse_matrix(path.read_bytes(), path, kw.get("ncols"), kw.get("finite", True),
                         complete=kw.get("complete", True))
    except DataFileError as exc:
        return ("error", str(exc))
    return m[:, 0] if m.shape[1] == 1 else m


def _read(path: Path, **kw):
    try:
        return datafiles.read_matrix(path, **kw)
    except DataFileError as exc:
        return ("error", str(exc))


def _same(a, b) -> bool:
    if isinstance(a, tuple) or isinstance(b, tuple):
        return a == b
    return a.shape == b.shape and a.tobytes() == b.tobytes()     # bit for bit, -0 and NaN too


def test_second_read_comes_from_the_cache_bit_for_bit(tmp_path):
    rng = np.random.default_rng(1)
    a = _table(rng, 2000)
    path = datafiles.write_matrix(tmp_path / "sav_delta_theta_gyro_m.txt", a)
    first = datafiles.read_matrix(path, 3)
    entry = textcache.entry_path(path)
    assert entry.is_file() and entry.parent.name == ".navlab-cache"
    cached = textcache.lookup(path, 3)
    assert cached is not None and _same(cached, a)
    assert _same(datafiles.read_matrix(path, 3), a) and _same(first, a)
    assert np.signbit(datafiles.read_matrix(path, 3)[0, 0])


def test_small_files_and_the_switch_leave_no_cache(tmp_path, monkeypatch):
    path = datafiles.write_matrix(tmp_path / "posm_tv.txt", np.arange(1.0, 50.0))
    monkeypatch.setattr(textcache, "MIN_BYTES", 4 << 20)
    datafiles.read_matrix(path)
    assert not (tmp_path / textcache.CACHE_DIR).exists()
    monkeypatch.setattr(textcache, "MIN_BYTES", 1)
    monkeypatch.setenv("NAVLAB_TEXT_CACHE", "0")
    datafiles.read_matrix(path)
    assert not (tmp_path / textcache.CACHE_DIR).exists()


# --------------------------------------------------------------- whatever happens to the text ----
def _edit_in_place(path: Path, data: bytes, k: int, keep_times: bool):
    """Change one digit of the text (same size), optionally setting the times back."""
    st0 = path.stat()
    digits = [i for i in range(len(data)) if 48 <= data[i] <= 57]
    i = digits[k % len(digits)]
    new = bytes([48 + (data[i] - 48 + 1) % 10])
    with open(path, "r+b") as fh:
        fh.seek(i)
        fh.write(new)
    if keep_times:
        os.utime(path, ns=(st0.st_atime_ns, st0.st_mtime_ns))


def _replace_same_size(path: Path, data: bytes, k: int):
    """A new file (atomic rename, as every navlab writer) with other numbers, the same size and
    the old modification time."""
    st0 = path.stat()
    tmp = path.with_name(path.name + ".new")
    tmp.write_bytes(data)
    _edit_in_place(tmp, data, k, False)
    os.utime(tmp, ns=(st0.st_atime_ns, st0.st_mtime_ns))
    os.replace(tmp, path)


MUTATIONS = ("edit", "edit_keep_times", "replace_same_size", "truncate", "cut_last_line_break",
             "append_row", "touch", "touch_same_time", "bad_token", "chmod", "corrupt_entry",
             "truncate_entry", "garbage_entry", "empty_entry", "entry_is_folder",
             "foreign_entry")


def _mutate(path: Path, what: str, k: int, rng) -> None:
    data = path.read_bytes()
    entry = textcache.entry_path(path)
    needs_digits = ("edit", "edit_keep_times", "replace_same_size", "truncate",
                    "cut_last_line_break", "append_row", "bad_token")
    if what in needs_digits and not any(48 <= c <= 57 for c in data.split(b"\n")[0]):
        path.write_bytes(b"1 2\n" * 20)            # after a truncation: something to edit
        return
    if what == "edit":
        _edit_in_place(path, data, k, False)
    elif what == "edit_keep_times":
        _edit_in_place(path, data, k, True)
    elif what == "replace_same_size":
        _replace_same_size(path, data, k)
    elif what == "truncate":
        path.write_bytes(data[: k % len(data)])
    elif what == "cut_last_line_break":
        path.write_bytes(data[:-1])
    elif what == "append_row":
        with open(path, "ab") as fh:
            fh.write(b" ".join([b"1.5"] * len(data.splitlines()[0].split())) + b"\n")
    elif what == "touch":
        os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 10 ** 9))
    elif what == "touch_same_time":
        os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns))
    elif what == "bad_token":
        with open(path, "r+b") as fh:
            fh.seek(len(data) // 2)
            fh.write(b"x")
    elif what == "chmod":
        os.chmod(path, 0o600)
    elif what == "corrupt_entry":
        raw = bytearray(entry.read_bytes())
        if raw:                                    # an entry truncated to nothing stays empty
            j = k % len(raw)
            raw[j] ^= 1 << (k % 8)
            entry.write_bytes(bytes(raw))
    elif what == "truncate_entry":
        raw = entry.read_bytes()
        entry.write_bytes(raw[: k % len(raw)] if raw else b"")
    elif what == "garbage_entry":
        entry.write_bytes(rng.bytes(5000))
    elif what == "empty_entry":
        entry.write_bytes(b"")
    elif what == "entry_is_folder":
        entry.unlink()
        entry.mkdir()
    elif what == "foreign_entry":                  # another file's valid entry in its place
        other = datafiles.write_matrix(path.with_name("other.txt"), _table(rng, 40))
        datafiles.read_matrix(other)
        os.replace(textcache.entry_path(other), entry)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=st.integers(1, 400), cols=st.integers(1, 4), seed=st.integers(0, 2 ** 31),
       steps=st.lists(st.tuples(st.sampled_from(MUTATIONS), st.integers(0, 10 ** 6)),
                      min_size=1, max_size=4),
       racy=st.booleans())
def test_reader_always_returns_the_texts_values(tmp_path_factory, monkeypatch, rows, cols, seed,
                                                steps, racy):
    """Edit, truncate, touch, replace or chmod the text, damage or swap the cache entry, in any
    order: every read gives exactly what parsing the text gives (or the same error)."""
    if not racy:
        monkeypatch.setattr(textcache, "RACY_NS", 0)   # the entries trust the files' times
    folder = tmp_path_factory.mktemp("tc")
    rng = np.random.default_rng(seed)
    path = datafiles.write_matrix(folder / "IMU_tv.txt", _table(rng, rows, cols))
    assert _same(_read(path), _text_values(path))
    for what, k in steps:
        if "entry" in what and not textcache.entry_path(path).is_file():
            continue
        _mutate(path, what, k, rng)
        for kw in ({}, {"complete": False}, {"ncols": cols}):
            assert _same(_read(path, **kw), _text_values(path, **kw)), (what, kw)
            assert _same(_read(path, **kw), _text_values(path, **kw)), (what, kw, "again")


def test_changed_text_with_the_same_times_is_caught_by_the_sampled_blocks(tmp_path, monkeypatch):
    """On a file system whose clock ticks coarsely a change can keep every time of the file:
    an entry that is not racy then still checks the text's sampled blocks (here the times are
    ignored outright, the worst case)."""
    monkeypatch.setattr(textcache, "RACY_NS", 0)
    monkeypatch.setattr(textcache, "_identity", lambda s: {"size": s.st_size})
    rng = np.random.default_rng(3)
    path = datafiles.write_matrix(tmp_path / "sav_delta_v_acc_m.txt", _table(rng, 20000))
    assert path.stat().st_size > 4 * textcache._WHOLE_BELOW
    datafiles.read_matrix(path)
    data = path.read_bytes()
    for off, n in textcache._sample_ranges(len(data))[1:3]:         # inside two sampled blocks
        j = next(i for i in range(off, off + n) if 49 <= data[i] <= 56)
        with open(path, "r+b") as fh:
            fh.seek(j)
            fh.write(bytes([data[j] + 1]))
        assert _same(datafiles.read_matrix(path), _text_values(path))
        data = path.read_bytes()


def test_racy_entry_is_checked_whole_then_settles(tmp_path, monkeypatch):
    """An entry made right after the text was written is checked against the whole text until
    the text is RACY_NS old; then its header says so and the sampled blocks suffice."""
    rng = np.random.default_rng(4)
    path = datafiles.write_matrix(tmp_path / "IMU_tv.txt", _table(rng, 30000, 1)[:, 0])
    datafiles.read_matrix(path)
    entry = textcache.entry_path(path)
    with open(entry, "rb") as fh:
        assert textcache._read_header(fh)["racy"] is True
    monkeypatch.setattr(textcache, "RACY_NS", 0)                    # "later"
    assert textcache.lookup(path, 1) is not None
    with open(entry, "rb") as fh:
        info = textcache._read_header(fh)
    assert info["racy"] is False and info["whole_crc"] is None
    assert _same(datafiles.read_matrix(path), _text_values(path))


def test_reader_checks_still_apply_to_cached_values(tmp_path):
    """A cached file read with other requirements: the text parser gives the error."""
    path = tmp_path / "t.txt"
    path.write_bytes(b"1 2 nan\n3 4 5\n" * 50)
    m = datafiles.read_matrix(path, finite=False)
    assert np.isnan(m[0, 2]) and textcache.entry_path(path).is_file()
    with pytest.raises(DataFileError, match="NaN"):
        datafiles.read_matrix(path)
    with pytest.raises(DataFileError, match="columns"):
        datafiles.read_matrix(path, 2, finite=False)
    cut = tmp_path / "cut.txt"
    cut.write_bytes(b"1 2\n" * 100 + b"3 4")
    assert datafiles.read_matrix(cut, complete=False).shape == (101, 2)
    with pytest.raises(DataFileError, match="line break"):
        datafiles.read_matrix(cut)


def test_unwritable_cache_is_ignored(tmp_path):
    """No cache can be written (here a file stands where the folder would be; read-only data/
    folders fail the same way): the reader reads the text, every time, without a word."""
    (tmp_path / textcache.CACHE_DIR).write_text("not a folder\n")
    rng = np.random.default_rng(5)
    a = _table(rng, 500)
    path = datafiles.write_matrix(tmp_path / "x.txt", a)
    assert _same(datafiles.read_matrix(path), a) and _same(datafiles.read_matrix(path), a)
    assert (tmp_path / textcache.CACHE_DIR).read_text() == "not a folder\n"


def test_read_only_folder_is_ignored(tmp_path, monkeypatch):
    """A read-only data/ (simulated: the tests run as root, who may write anywhere): the cache
    folder cannot be made, the reader reads the text without a word."""
    rng = np.random.default_rng(6)
    a = _table(rng, 500)
    path = datafiles.write_matrix(tmp_path / "x.txt", a)

    def refuse(self, *args, **kw):
        raise PermissionError(13, "Permission denied", str(self))
    monkeypatch.setattr(Path, "mkdir", refuse)
    assert _same(datafiles.read_matrix(path), a) and _same(datafiles.read_matrix(path), a)
    assert not (tmp_path / textcache.CACHE_DIR).exists()


def test_staged_replacement_of_data_does_not_carry_the_cache(tmp_path):
    """navlab-sim replaces data/ as one unit, carrying over what it did not write: never the
    cache. A new IMU file of the same size with the old modification time (a coarse clock) is
    not matched by the old entry, even when that entry is put back beside it."""
    data = tmp_path / "data"
    rng = np.random.default_rng(7)
    old = _table(rng, 3000)
    datafiles.write_matrix(data / "sav_delta_theta_gyro_m.txt", old)
    datafiles.write_matrix(data / "user_file.txt", _table(rng, 100))
    datafiles.read_matrix(data / "sav_delta_theta_gyro_m.txt")
    datafiles.read_matrix(data / "user_file.txt")
    entry = textcache.entry_path(data / "sav_delta_theta_gyro_m.txt")
    kept_entry = entry.read_bytes()
    st_old = (data / "sav_delta_theta_gyro_m.txt").stat()
    new = old.copy()
    new[[1500, 1501]] = new[[1501, 1500]]                  # same text length, other rows
    with staging.replace_folder(data, carry_over=True) as stage:
        p = datafiles.write_matrix(stage.path / "sav_delta_theta_gyro_m.txt", new)
        assert p.stat().st_size == st_old.st_size
        os.utime(p, ns=(st_old.st_atime_ns, st_old.st_mtime_ns))
        stage.commit({"writer": "test"})
    assert (data / "user_file.txt").is_file()                     # carried over ...
    assert not (data / textcache.CACHE_DIR).exists()               # ... the cache is not
    assert "cache" not in " ".join(staging.read_marker(data)["carried_over"])
    path = data / "sav_delta_theta_gyro_m.txt"
    assert path.stat().st_mtime_ns == st_old.st_mtime_ns and path.stat().st_size == st_old.st_size
    entry.parent.mkdir()
    entry.write_bytes(kept_entry)                                  # the old entry, put back
    got = datafiles.read_matrix(path)
    assert _same(got, new) and not _same(got, old)
    assert _same(textcache.lookup(path, 3), new)                   # and the new entry is right


def test_a_file_changed_while_it_is_read_is_not_cached(tmp_path, monkeypatch):
    rng = np.random.default_rng(8)
    path = datafiles.write_matrix(tmp_path / "x.txt", _table(rng, 300))
    real = Path.read_bytes

    def read_then_change(self):
        out = real(self)
        if self == path:
            time.sleep(0.02)
            with open(path, "ab") as fh:
                fh.write(b"1 2 3\n")
        return out
    monkeypatch.setattr(Path, "read_bytes", read_then_change)
    datafiles.read_matrix(path)
    monkeypatch.setattr(Path, "read_bytes", real)
    assert not textcache.entry_path(path).exists()
    assert _same(datafiles.read_matrix(path), _text_values(path))


def test_batch_run_keeping_results_deletes_the_cache_with_the_text(tmp_path):
    from navlab.batch.rundir import tidy_run
    data = tmp_path / "data"
    rng = np.random.default_rng(9)
    datafiles.write_matrix(data / "IMU_tv.txt", np.cumsum(rng.random(5000)))
    datafiles.read_matrix(data / "IMU_tv.txt")
    assert (data / textcache.CACHE_DIR).is_dir()
    tidy_run(tmp_path, "results")
    assert sorted(p.name for p in data.iterdir()) == []
