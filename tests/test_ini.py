"""navlab.core.ini: the legacy ini syntax (the guide's Appendix E files as printed, and the same files
as a 2003 Windows working directory: CRLF, latin-1 comments; tests/data/legacy/) and the writer."""

from __future__ import annotations

import math
import os
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navlab.core.errors import IniError, NavlabWarning
from navlab.core.ini import IniItem, IniSection, format_value, parse_ini_text, read_ini, write_ini

from legacy_fixtures import APPENDIX_E, CMPS_LOST_KEYS, WORKDIR_2003

LEGACY_FILES = sorted(APPENDIX_E.glob("*.ini")) + sorted(WORKDIR_2003.glob("*.ini"))


def legacy(name: str) -> Path:
    return APPENDIX_E / name


def key_lines(path: Path) -> dict[str, int]:
    """Independent scan: first-column identifiers followed by '=' (what a human sees as a key)."""
    out = {}
    for i, line in enumerate(path.read_text(encoding="latin-1").splitlines(), 1):
        m = re.match(r"([A-Za-z_]\w*)\s*=", line)
        if m and m.group(1) != "variable":
            out[m.group(1)] = i
    return out


# ------------------------------------------------------------------------------ legacy files

def test_the_fixtures_are_there():
    """Nine ini files in each fixture folder (the guide's E.1.1-E.3); the 2003 copies CRLF."""
    assert len(LEGACY_FILES) == 18
    for p in WORKDIR_2003.glob("*.ini"):
        data = p.read_bytes()
        assert data.count(b"\r\n") == data.count(b"\n") > 0, p.name


@pytest.mark.parametrize("path", LEGACY_FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_every_legacy_file_parses(path, recwarn):
    ini = read_ini(path)
    assert ini.warnings == []
    assert not [w for w in recwarn if issubclass(w.category, NavlabWarning)]
    expected = key_lines(path)
    assert {k: e.line for k, e in ini.entries.items()} == expected
    assert "variable" not in ini.entries
    for e in ini.entries.values():
        assert isinstance(e.value, (float, str, np.ndarray))


def test_legacy_spot_values():
    est = read_ini(legacy("Estimator.ini"))
    assert est["pd_mn_gyro_x"] == 2.91e-5
    assert est["std_Domg_gyro_bias_z"] == 4.85e-6
    assert est["std_Dyaw_cmps_bias_deg"] == 0.9
    assert est.entries["z"].comment == "m, positive below sea level"
    pre = read_ini(legacy("preproc.ini"))
    assert pre["alternative_sequentialfile_location"] == "G:\\RecordedData\\Run20010710_2\\data\\"
    assert pre["p_Bref_BIMU_Bx"] == -3.620
    assert pre["p_Bref_Bposm_Bz"] == -0.3967       # the 324 transducer; 331 is commented out
    assert pre["decimate_depthm"] == 2.0           # continuation comment lines are ignored
    assert pre["wht_part_HiPAP"] == 0.9
    posm = read_ini(legacy("posm_sim.ini"))
    e = posm.entries["std_posm_bias_is_depth_dependent"]
    assert e.value == 0.0 and e.raw == "0"         # despite the trailing ';'
    dvl = read_ini(legacy("DVL_sim.ini"))
    assert dvl["std_Dv_DVL_sf_x"] == 100e-6 and dvl["h_DVL"] == 1.0
    assert dvl.entries["h_DVL"].comment == "DVL time-step length, sec"
    sim = read_ini(legacy("Simulator.ini"))
    assert sim["random_seed"] == 1977 and sim["h"] == 0.1
    assert len(read_ini(legacy("cmps_sim.ini")).entries) == 2


@pytest.mark.parametrize("name", [p.name for p in sorted(APPENDIX_E.glob("*.ini"))])
def test_2003_workdir_reads_as_the_guide(name):
    """CRLF and latin-1 comments change nothing: every key of the 2003 copy has the value, the
    raw text and the comment of the guide's file; cmps_sim.ini has the three lost keys more."""
    guide, old = read_ini(APPENDIX_E / name), read_ini(WORKDIR_2003 / name)
    extra = set(CMPS_LOST_KEYS) if name == "cmps_sim.ini" else set()
    assert set(old.entries) == set(guide.entries) | extra
    for key, e in guide.entries.items():
        o = old.entries[key]
        assert (o.raw, o.comment) == (e.raw, e.comment), key
        assert type(o.value) is type(e.value) and o.value == e.value, key
    for key, value in CMPS_LOST_KEYS.items() if extra else ():
        assert old[key] == value
    if name in ("Simulator.ini", "Estimator.ini", "IMU_sim.ini", "preproc.ini"):
        assert b"\r\n% " in (WORKDIR_2003 / name).read_bytes()
        assert any(b > 127 for b in (WORKDIR_2003 / name).read_bytes())   # latin-1 comment


# ------------------------------------------------------------------------------ syntax

def parse(text: str):
    return parse_ini_text(text, "t.ini")


@pytest.mark.parametrize("text, expected", [
    ("[1 2 3]", [1, 2, 3]), ("[1, 2, 3]", [1, 2, 3]), ("[1;2;3]", [1, 2, 3]),
    ("[1 2 3]'", [1, 2, 3]), ("[1;2;3].'", [1, 2, 3]), ("[ -1e-3 ,+.5 6. ]", [-1e-3, 0.5, 6.0]),
    ("[1;2;3;]", [1, 2, 3]), ("[]", []), ("[7]", [7]),
])
def test_vectors(text, expected):
    v = parse(f"a = {text} % c\n")["a"]
    assert isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype == float
    np.testing.assert_array_equal(v, expected)


@pytest.mark.parametrize("text, expected", [
    ("2.91e-5", 2.91e-5), ("-3.620", -3.62), ("100e-6", 1e-4), ("+7", 7.0), (".5", 0.5),
    ("5.", 5.0), ("1E3", 1000.0), ("Inf", math.inf), ("-inf", -math.inf),
])
def test_numbers(text, expected):
    assert parse(f"x = {text};  % note\n")["x"] == expected


def test_nan_number():
    assert math.isnan(parse("x = NaN\n")["x"])


def test_strings_and_comments():
    ini = parse("a = 'x % not a comment' % real comment\n"
                "b = \"it's\";\n"
                "c = 'it''s' ; % q\n"
                "d = C:\\data\\run 1\\ % path\n"
                "e = some text;\n"
                "f = '5'\n"
                "g = b=c\n")
    assert ini["a"] == "x % not a comment" and ini.entries["a"].comment == "real comment"
    assert ini["b"] == "it's"
    assert ini["c"] == "it's" and ini.entries["c"].comment == "q"
    assert ini["d"] == "C:\\data\\run 1\\"
    assert ini["e"] == "some text"
    assert ini["f"] == "5"
    assert ini["g"] == "b=c"


def test_ignored_lines():
    ini = parse("%%%%% banner %%%%%\n# hash banner\nCurrent values: Honeywell HG 1700\n"
                "posm_sim_init.m\n% Syntax:\nvariable = value\n   \t\n"
                "Note: free text (no equals sign) % x = 3\nk = 1\n")
    assert list(ini.entries) == ["k"] and ini.entries["k"].line == 9


def test_crlf_tabs_latin1_bom(tmp_path):
    p = tmp_path / "x.ini"
    p.write_bytes(b"% Kj\xf8ller\r\n\tk1\t=\t4\t% m\xb2\r\nk2 = 'bl\xe5'\r\n")
    ini = read_ini(p)
    assert ini["k1"] == 4.0 and ini.entries["k1"].comment == "m\u00b2"
    assert ini["k2"] == "bl\u00e5" and ini.entries["k2"].line == 3
    p.write_bytes("\ufeffk = 'æøå' % ok\r\n".encode("utf-8"))
    assert read_ini(p)["k"] == "æøå"


def test_duplicate_key_warns_and_last_wins():
    with pytest.warns(NavlabWarning) as rec:
        ini = parse("a = 1\nb = 2\na = 3\n")
    assert ini["a"] == 3.0 and ini.entries["a"].line == 3
    msg = str(rec[0].message)
    assert "t.ini:1" in msg and "t.ini:3" in msg and "a" in msg
    assert len(ini.warnings) == 1 and msg.endswith(ini.warnings[0])


@pytest.mark.parametrize("text, line, what", [
    ("a = 1\nkey =\n", 2, "no value"),
    ("a = 1\nkey = ;  % nothing\n", 2, "no value"),
    ("2x = 1\n", 1, "not a valid ini key"),
    ("my key = 1\n", 1, "not a valid ini key"),
    ("k = [1 2; 3 4]\n", 1, "matrices"),
    ("k = [1 2\n", 1, "closing"),
    ("k = [1 a 3]\n", 1, "not a number"),
    ("\n\nk = 'abc\n", 3, "closing quote"),
    ("k = 'abc' def\n", 1, "after the closing quote"),
])
def test_syntax_errors_name_file_and_line(text, line, what):
    with pytest.raises(IniError) as exc:
        parse(text)
    assert exc.value.file == "t.ini" and exc.value.line == line
    assert what in str(exc.value) and str(exc.value).startswith(f"t.ini:{line}: ")


def test_missing_file_is_ini_error(tmp_path):
    with pytest.raises(IniError):
        read_ini(tmp_path / "nope.ini")


# ------------------------------------------------------------------------------ writer

def test_write_ini_format_and_atomic(tmp_path):
    p = tmp_path / "out.ini"
    write_ini(p, [IniSection("General"), IniItem("h", 0.1, "s", "time step"),
                  ("v", np.array([1.0, -2.5, 3e-7]), "m/s"), "Text", ("name", "G:\\a b\\")],
              header=["out.ini", "test file"])
    text = p.read_text()
    assert "h    = 0.1" in text and "% s: time step" in text
    assert "[1 -2.5 3e-07]" in text and "'G:\\a b\\'" in text
    assert "% General" in text and text.startswith("%" * 72 + "\n% out.ini\n% test file\n")
    assert os.listdir(tmp_path) == ["out.ini"]
    ini = read_ini(p)
    assert ini["h"] == 0.1 and ini["name"] == "G:\\a b\\" and ini.entries["h"].comment == \
        "s: time step"
    np.testing.assert_array_equal(ini["v"], [1.0, -2.5, 3e-7])


def test_write_ini_failure_leaves_old_file(tmp_path):
    p = tmp_path / "out.ini"
    write_ini(p, [("a", 1.0)])
    with pytest.raises(TypeError):
        write_ini(p, [("a", 1.0), ("b", object())])
    assert read_ini(p)["a"] == 1.0 and os.listdir(tmp_path) == ["out.ini"]
    with pytest.raises(ValueError):
        write_ini(p, [("bad key", 1.0)])
    with pytest.raises(ValueError):
        format_value(np.zeros((2, 2)))


def test_format_value_exact():
    for x in (0.1, 1 / 3, -0.0, 1e16, 5e-324, 2.91e-5, 1e300, -7.0):
        assert float(format_value(x)) == x and math.copysign(1, float(format_value(x))) == \
            math.copysign(1, x)


# ------------------------------------------------------------------------------ property tests

keys = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,24}", fullmatch=True)
text_no_newline = st.text(st.characters(blacklist_characters="\r\n",
                                        blacklist_categories=("Cs", "Cc")), max_size=30)
values = st.one_of(
    st.floats(allow_nan=False),
    st.lists(st.floats(allow_nan=False), max_size=6).map(lambda v: np.array(v, dtype=float)),
    text_no_newline,
)


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.dictionaries(keys, st.tuples(values, text_no_newline), max_size=8),
       st.lists(text_no_newline, max_size=3))
def test_round_trip(tmp_path, data, header):
    p = tmp_path / "rt.ini"
    write_ini(p, [IniItem(k, v, "", c) for k, (v, c) in data.items()],
              header=[h for h in header] or None)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ini = read_ini(p)
    assert list(ini.entries) == list(data)
    for k, (v, c) in data.items():
        got = ini.entries[k]
        if isinstance(v, np.ndarray):
            assert isinstance(got.value, np.ndarray)
            np.testing.assert_array_equal(got.value, v)
        else:
            assert type(got.value) is type(v) and got.value == v
        assert got.comment == c.strip()


tricky = st.text(st.sampled_from(list("=%'\"[];,. \t\r\n#aZ_9e-+\x00\xff\u00e6")), max_size=80)


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.one_of(st.binary(max_size=200), tricky.map(lambda s: s.encode("utf-8"))))
def test_garbage_only_raises_ini_error(tmp_path, blob):
    p = tmp_path / "g.ini"
    p.write_bytes(blob)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NavlabWarning)
        try:
            ini = read_ini(p)
        except IniError as exc:
            assert exc.line is not None and exc.file == str(p)
            return
    for e in ini.entries.values():
        assert isinstance(e.value, (float, str, np.ndarray)) and e.line >= 1
