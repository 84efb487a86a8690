"""Every console script of pyproject.toml answers --version with navlab's version, exit 0."""

from __future__ import annotations

import contextlib
import importlib
import io

import pytest

import navlab
from docs_check import console_scripts


@pytest.mark.parametrize("command", sorted(console_scripts()))
def test_every_command_has_version(command):
    module, func = console_scripts()[command].split(":")
    main = getattr(importlib.import_module(module), func)
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert out.getvalue().strip() == f"{command} (navlab) {navlab.__version__}"
