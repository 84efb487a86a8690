"""The command-line entry points: --help for every command, user errors as one line and exit 2."""

import subprocess
import sys

import pytest

from navlab import cli

COMMANDS = ["sim", "est", "preproc", "export", "plot", "cov", "init", "new", "demo", "tv"]


@pytest.mark.parametrize("name", COMMANDS)
def test_help_exits_zero(name, capsys):
    main = getattr(cli, f"main_{name}")
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert f"navlab-{name}" in out and "usage" in out


@pytest.mark.parametrize("name", ["sim", "est", "export", "cov", "init"])
def test_missing_workdir_is_one_line_exit_2(name, tmp_path, capsys):
    main = getattr(cli, f"main_{name}")
    rc = main(["-C", str(tmp_path / "no-such-dir")])
    assert rc == cli.EXIT_USER_ERROR
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith(f"navlab-{name}: error:") and "does not exist" in err[0]
    assert "Traceback" not in err[0]


def test_debug_shows_traceback(tmp_path):
    from navlab.core.errors import ConfigError
    with pytest.raises(ConfigError):
        cli.main_est(["-C", str(tmp_path / "missing"), "--debug"])


def test_console_script_exit_code(tmp_path):
    """The installed wrapper turns the return value into the process exit code."""
    proc = subprocess.run([sys.executable, "-c", "import sys, navlab.cli as c; "
                           "sys.exit(c.main_est(['-C', sys.argv[1]]))", str(tmp_path / "nope")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_tv_needs_an_interval(tmp_path, capsys):
    rc = cli.main_tv(["posm", "-C", str(tmp_path)])
    assert rc == 2
    assert "--interval" in capsys.readouterr().err
