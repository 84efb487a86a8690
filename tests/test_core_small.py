"""errors, workdir and log: the small core modules."""

import pytest

from navlab.core.errors import ConfigError, DataFileError, NavlabError, NavlabWarning, warn
from navlab.core.log import RunLog
from navlab.core.workdir import data_dir, find_file_ci, results_dir


def test_error_names_file_line_key():
    err = DataFileError("time vector not increasing", file="data/IMU_tv.txt", line=7, key="t")
    assert str(err) == "data/IMU_tv.txt:7: t: time vector not increasing"
    assert isinstance(err, NavlabError)
    assert str(NavlabError("plain")) == "plain"
    assert str(NavlabError("m", key="h")) == "h: m"


def test_warning_names_location():
    with pytest.warns(NavlabWarning, match=r"^x.ini:3: h_DVL: odd$"):
        warn("odd", file="x.ini", line=3, key="h_DVL")


def test_find_file_ci(tmp_path):
    assert find_file_ci(tmp_path, "simulator.ini") is None
    (tmp_path / "Simulator.ini").write_text("h = 0.1\n")
    assert find_file_ci(tmp_path, "simulator.ini").name == "Simulator.ini"
    assert find_file_ci(tmp_path / "missing", "simulator.ini") is None
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ConfigError, match="not a folder"):
        find_file_ci(tmp_path / "afile", "simulator.ini")


def test_two_spellings_is_an_error(tmp_path):
    (tmp_path / "Simulator.ini").write_text("h = 0.1\n")
    (tmp_path / "simulator.ini").write_text("h = 0.2\n")
    try:
        (tmp_path / "SIMULATOR.INI").stat()
        case_insensitive_fs = True
    except FileNotFoundError:
        case_insensitive_fs = False
    if case_insensitive_fs:
        pytest.skip("file system is case-insensitive: two spellings cannot coexist")
    with pytest.raises(ConfigError) as exc:
        find_file_ci(tmp_path, "simulator.ini")
    assert "Simulator.ini" in str(exc.value) and "simulator.ini" in str(exc.value)


def test_dirs(tmp_path):
    assert data_dir(tmp_path) == tmp_path / "data"
    assert results_dir(tmp_path, "sim") == tmp_path / "data" / "results" / "sim"


def test_runlog_appends_and_quiet(tmp_path, capsys):
    path = tmp_path / "run_log.txt"
    with RunLog(path, quiet=True, title="t") as log:
        log.info("first\nsecond")
        log.warning("careful")
    with RunLog(path) as log:
        log.info("again")
    text = path.read_text()
    assert text.count("===== t") == 1 and "first\nsecond\n" in text
    assert "WARNING: careful" in text and text.rstrip().endswith("again")
    captured = capsys.readouterr()
    assert "first" not in captured.out and "again" in captured.out
    assert "WARNING: careful" in captured.err
