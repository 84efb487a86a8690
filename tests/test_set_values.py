"""navlab-set and navlab.core.ini.replace_values / update_values: change values, keep the rest."""

from __future__ import annotations

import string

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navlab.cli import main_set
from navlab.core.errors import ConfigError
from navlab.core.ini import parse_ini_text, replace_values, update_values
from navlab.templates import new_workdir
from navlab.templates.setvalues import parse_assignments, set_values

KEYS = st.text(alphabet=string.ascii_letters + "_", min_size=1, max_size=8).filter(
    lambda k: k[0] != "_")
NUMBERS = st.floats(allow_nan=False, allow_infinity=False, width=32).map(lambda v: f"{v:.6g}")
VALUES = st.one_of(NUMBERS, st.lists(NUMBERS, min_size=1, max_size=3).map(
    lambda v: "[" + " ".join(v) + "]"), st.text(alphabet=string.ascii_letters + " %_./", max_size=6)
    .map(lambda s: "'" + s + "'"))


def _parse(text: str) -> dict:
    return {k.lower(): e.value for k, e in parse_ini_text(text, "t.ini").entries.items()}


@settings(max_examples=80, deadline=None)
@given(st.dictionaries(KEYS, VALUES, min_size=1, max_size=5).filter(
    # ini keys are case-insensitive: "N" and "n" are one key given twice, not two keys
    lambda d: len({k.lower() for k in d}) == len(d)), st.data())
def test_replace_changes_only_the_values_asked_for(entries, data):
    keys = list(entries)
    lines = ["% a banner", ""] + [f"{k} = {v}    % comment of {k}" for k, v in entries.items()]
    text = "\n".join(lines) + "\n"
    chosen = data.draw(st.lists(st.sampled_from(keys), unique=True, min_size=1))
    new = {k: data.draw(VALUES) for k in chosen}
    out, missing = replace_values(text, new)
    assert missing == []
    before, after = _parse(text), _parse(out)
    expect = _parse("\n".join(f"{k} = {v}" for k, v in new.items()))
    for k in keys:
        want = expect[k.lower()] if k in new else before[k.lower()]
        got = after[k.lower()]
        if isinstance(want, np.ndarray):
            np.testing.assert_array_equal(got, want)
        else:
            assert got == want
    for k in keys:                           # every comment and banner stays
        assert f"% comment of {k}" in out
    assert out.startswith("% a banner\n\n")


def test_a_key_twice_changes_the_line_the_reader_uses():
    out, _ = replace_values("a = 1\nA = 2   % later\n", {"a": "3"})
    assert out == "a = 1\nA = 3   % later\n"


def test_update_keeps_utf16_and_appends_missing(tmp_path):
    p = tmp_path / "x.ini"
    p.write_bytes("\ufeffa = 1 % é\n".encode("utf-16-le"))
    update_values(p, {"a": "2", "b": "[1 2]"}, append_note="test")
    raw = p.read_bytes()
    assert raw[:2] in (b"\xff\xfe", b"\xfe\xff") and raw[2:4] not in (b"\xff\xfe", b"\xfe\xff")
    assert raw.decode("utf-16") == "a = 2 % é\nb = [1 2]   % test\n"
    assert (tmp_path / "x.ini.bak").read_bytes() == "\ufeffa = 1 % é\n".encode("utf-16-le")


def test_a_path_to_the_file_names_its_folder(tmp_path):
    new_workdir("real", tmp_path / "wd")
    set_values(tmp_path, "wd/estimator.ini", ["use_NHC=1"])
    set_values(tmp_path / "elsewhere", str(tmp_path / "wd" / "ESTIMATOR.INI"), ["n_of_k_KF_per_reset=3"])
    text = (tmp_path / "wd" / "estimator.ini").read_text()
    assert "use_NHC                          = 1" in text
    assert "n_of_k_KF_per_reset              = 3" in text


def test_update_appends_in_the_file_line_ending_with_a_note_per_key(tmp_path):
    path = tmp_path / "e.ini"
    path.write_bytes(b"a = 1   % keep\r\nb = 2")
    update_values(path, {"b": "3", "c": "4", "d": "5"}, backup=False,
                  append_note={"c": "m (navlab-init)"})
    assert path.read_bytes() == (b"a = 1   % keep\r\nb = 3\r\nc = 4   % m (navlab-init)\r\n"
                                 b"d = 5\r\n")
    path.write_bytes(b"")
    update_values(path, {"x": "1"}, backup=False, append_note="n")
    assert path.read_bytes() == b"x = 1   % n\n"


def test_set_values_checks_keys_and_values_and_writes_nothing_when_wrong(tmp_path):
    wd = tmp_path / "wd"
    new_workdir("real", wd, "walker")
    est = wd / "estimator.ini"
    before = est.read_bytes()
    with pytest.raises(ConfigError, match="did you mean use_NHC"):
        set_values(wd, "estimator.ini", ["use_NHCC=1"])
    with pytest.raises(ConfigError, match="estimator.ini:.*use_NHC.*flag"):
        set_values(wd, "estimator.ini", ["use_NHC=2"])
    with pytest.raises(ConfigError, match="did you mean estimator.ini"):
        set_values(wd, "estimater.ini", ["use_NHC=1"])
    assert est.read_bytes() == before and not (wd / "estimator.ini.bak").exists()
    set_values(wd, "Estimator.ini", ["use_nhc=1", "std_w_NHC_y = 0.2"])
    lines = est.read_text().splitlines()
    changed = [a for a, b in zip(lines, before.decode().splitlines()) if a != b]
    assert len(changed) == 2 and changed[0].startswith("std_w_NHC_y") is False
    assert (wd / "estimator.ini.bak").read_bytes() == before


def test_parse_assignments():
    assert parse_assignments(["a=1", "v=[1 2 3]", "s='x=y'"]) == {
        "a": "1", "v": "[1 2 3]", "s": "'x=y'"}
    for bad in ("a", "=1", "a=", "1a=2"):
        with pytest.raises(ConfigError):
            parse_assignments([bad])


def test_command(tmp_path, capsys):
    wd = tmp_path / "wd"
    new_workdir("real", wd, "car")
    assert main_set(["-C", str(wd), "cov_matrix.ini", "std_dp_L_x=0.5"]) == 0
    assert "set std_dp_L_x" in capsys.readouterr().out
    assert main_set(["-C", str(wd), "cov_matrix.ini", "std_dp_L_q=0.5"]) == 2
    assert "no key std_dp_L_q" in capsys.readouterr().err
