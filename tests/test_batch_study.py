"""study.ini: the vary/link/window lines, the study's keys, every error with study.ini:line and
the key, case expansion; hypothesis round trips and fuzzing of the parser."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navlab.batch.study import (expand_cases, parse_study_text, variable_files)

VARIABLE_FILES = variable_files()
from navlab.core.config.base import key_specs
from navlab.core.errors import ConfigError, NavlabError
from navlab.core.ini import format_float


def _error(text: str) -> str:
    with pytest.raises(ConfigError) as exc:
        parse_study_text(text, "/w/study.ini")
    return str(exc.value)


def test_a_study_with_every_kind_of_line():
    s = parse_study_text("""%%%%%%%%%%%%%%%%
% a study
%%%%%%%%%%%%%%%%
seeds = 4         % per case
first_seed = 100
grid = Zip
VARY DVL_sim.ini:std_w_DVL_x = 3e-3, 6e-3 1.2e-2   % noise
vary dvl_SIM.ini:h_DVL = 1 2 4
link DVL_sim.ini:std_w_DVL_x = estimator.ini:std_w_DVL_x estimator.ini:std_w_DVL_y
window = 100 200
window = 200, 400   % second window
estimate = smooth
""")
    assert s.seeds == [100, 101, 102, 103]
    assert s.config.grid == "zip" and s.config.estimate == "smooth"
    assert s.config.keep == "results" and s.config.initial_error == "ini"
    assert [(v.name, v.values, v.line) for v in s.varies] == [
        ("DVL_sim.ini:std_w_DVL_x", (3e-3, 6e-3, 1.2e-2), 7), ("DVL_sim.ini:h_DVL", (1, 2, 4), 8)]
    assert s.windows == [(100.0, 200.0), (200.0, 400.0)]
    cases = expand_cases(s)
    assert [c.case_id for c in cases] == ["case000", "case001", "case002"]
    assert cases[1].values == {"DVL_sim.ini:std_w_DVL_x": 6e-3, "DVL_sim.ini:h_DVL": 2}
    assert cases[1].settings[("estimator.ini", "std_w_DVL_y")] == 6e-3


def test_full_grid_order_and_no_vary():
    s = parse_study_text("vary posm_sim.ini:h_posm = 1 5\nvary estimator.ini:n_of_k_KF_per_reset"
                         " = 1 2 3\n")
    cases = expand_cases(s)
    assert len(cases) == 6 and s.seeds == list(range(1, 11))
    assert [tuple(c.values.values()) for c in cases[:4]] == [(1, 1), (1, 2), (1, 3), (5, 1)]
    assert isinstance(cases[0].values["estimator.ini:n_of_k_KF_per_reset"], int)
    assert [c.case_id for c in expand_cases(parse_study_text("seeds = 3\n"))] == ["case000"]


@pytest.mark.parametrize("text, line, parts", [
    ("seeds = 2\nvary DVL_sim.ini:std_w_DLV_x = 1 2\n", 2,
     ["DVL_sim.ini:std_w_DLV_x", "did you mean 'DVL_sim.ini:std_w_DVL_x'"]),
    ("vary DVL_sm.ini:std_w_DVL_x = 1\n", 1, ["unknown ini file 'DVL_sm.ini'",
                                              "did you mean 'DVL_sim.ini'"]),
    ("vary estimator.ini:h_DVL = 1\n", 1, ["estimator.ini:h_DVL",
                                           "it is a key of DVL_sim.ini"]),
    ("vary DVL_sim.ini std_w_DVL_x = 1\n", 1, ["expected FILE:KEY"]),
    ("vary DVL_sim.ini:std_w_DVL_x\n", 1, ["expected 'vary FILE:KEY = v1 v2 ...'"]),
    ("vary DVL_sim.ini:std_w_DVL_x =\n", 1, ["no values"]),
    ("vary DVL_sim.ini:std_w_DVL_x = 1 two\n", 1, ["'two' is not a number"]),
    ("vary DVL_sim.ini:std_w_DVL_x = 1 -1\n", 1, ["standard deviation, >= 0", "got -1"]),
    ("vary DVL_sim.ini:std_w_DVL_x = 1 1.0\n", 1, ["value given twice: 1"]),
    ("vary simulator.ini:random_seed = 1 2\n", 1, ["cannot be varied", "seeds"]),
    ("vary simulator.ini:IMU_available = 0.5\n", 1, ["flag 0 or 1"]),
    ("vary DVL_sim.ini:h_DVL = 1\nvary DVL_sim.ini:h_DVL = 2\n", 2, ["varied twice", "line 1"]),
    ("link DVL_sim.ini:h_DVL = estimator.ini:std_w_DVL_x\n", 1, ["not varied"]),
    ("vary DVL_sim.ini:h_DVL = 1\nvary DVL_sim.ini:std_w_DVL_x = 1\n"
     "link DVL_sim.ini:h_DVL = DVL_sim.ini:std_w_DVL_x\n", 3, ["already set (line 2)"]),
    ("vary DVL_sim.ini:std_w_DVL_x = 1 0.5\nlink DVL_sim.ini:std_w_DVL_x = "
     "simulator.ini:IMU_available\n", 2, ["flag 0 or 1", "simulator.ini:IMU_available"]),
    ("vary DVL_sim.ini:std_w_DVL_x = 1\nlink DVL_sim.ini:std_w_DVL_x =\n", 2,
     ["expected 'link FILE:KEY = FILE:KEY"]),
    ("window = 200 100\n", 1, ["later than its start"]),
    ("window = 1 2 3\n", 1, ["expected 'window = T0 T1'"]),
    ("sedes = 20\n", 1, ["unknown study key", "did you mean 'seeds'"]),
    ("seeds = 0\n", 1, ["integer >= 1"]),
    ("grid = diagonal\n", 1, ["full | zip"]),
    ("keep = everything\n", 1, ["results | figures | none | all"]),
    ("grid = zip\nvary DVL_sim.ini:h_DVL = 1 2\nvary posm_sim.ini:h_posm = 1\n", 1,
     ["same number of values", "DVL_sim.ini:h_DVL 2 (line 2)"]),
])
def test_errors_name_study_ini_the_line_and_the_key(text, line, parts):
    msg = _error(text)
    assert msg.startswith(f"/w/study.ini:{line}: "), msg
    for p in parts:
        assert p in msg, msg


# ------------------------------------------------------------------------------ hypothesis ---
_FILES = sorted(VARIABLE_FILES)
_NUMERIC = {f: [k for k, s in key_specs(VARIABLE_FILES[f]).items()
                if s.check in ("std", "positive", "nonneg", "number", "step", "T")]
            for f in _FILES}
_pos = st.floats(min_value=1e-6, max_value=1e6, allow_nan=False, allow_infinity=False)
_key = st.sampled_from([(f, k) for f in _FILES for k in _NUMERIC[f]
                        if (f, k) != ("simulator.ini", "sim_stoptime")])
_blank = st.sampled_from(["", " ", "\t", "  "])
_comment = st.sampled_from(["", "% comment", "%", "   % 50 % of it"])


@st.composite
def _studies(draw):
    keys = draw(st.lists(_key, min_size=0, max_size=4, unique=True))
    n = draw(st.integers(1, 4))
    zipped = draw(st.booleans())
    varies = []
    for f, k in keys:
        vals = draw(st.lists(_pos, min_size=n if zipped else 1, max_size=n if zipped else 4,
                             unique_by=format_float))
        varies.append((f, k, vals))
    lines, expect_lines = [], []
    seeds = draw(st.integers(1, 50))
    lines.append(f"seeds = {seeds} {draw(_comment)}")
    if zipped:
        lines.append("grid = zip")
    for f, k, vals in varies:
        fname = draw(st.sampled_from([f, f.lower(), f.upper()]))
        sep = draw(st.sampled_from([" ", ", ", "  ,"]))
        lines.append(f"{draw(_blank)}{draw(st.sampled_from(['vary', 'VARY', 'Vary']))} "
                     f"{fname}:{k}{draw(_blank)}={draw(_blank)}"
                     + sep.join(format_float(v) for v in vals) + f" {draw(_comment)}")
        expect_lines.append(len(lines))
        if draw(st.booleans()):
            lines.append(draw(st.sampled_from(["", "% free text", "#####", "   "])))
    windows = draw(st.lists(st.tuples(st.integers(0, 1000), st.integers(1, 1000)), max_size=3))
    windows = [(a, a + b) for a, b in windows]
    for a, b in windows:
        lines.append(f"window = {a} {b}")
    return "\r\n".join(lines) if draw(st.booleans()) else "\n".join(lines), \
        (seeds, zipped, varies, expect_lines, windows, n)


@settings(max_examples=150, deadline=None)
@given(_studies())
def test_generated_studies_parse_to_what_was_written(generated):
    text, (seeds, zipped, varies, lines, windows, n) = generated
    s = parse_study_text(text, "study.ini")
    assert s.config.seeds == seeds and s.config.grid == ("zip" if zipped else "full")
    assert [(v.file, v.key, list(v.values), v.line) for v in s.varies] == \
        [(f, k, vals, ln) for (f, k, vals), ln in zip(varies, lines)]
    assert s.windows == [(float(a), float(b)) for a, b in windows]
    cases = expand_cases(s)
    count = 1
    for _, _, vals in varies:
        count *= len(vals)
    assert len(cases) == ((n if varies else 1) if zipped else count)
    assert len({c.fingerprint() for c in cases}) == len(cases)


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("vary link window=:%;,.[]'\"\n\t -+e0123456789"
                                             "DVL_sim.ini:std_w_DVL_xestimatorseedsgrid")),
               max_size=200))
def test_any_text_parses_or_gives_a_navlab_error(text):
    try:
        s = parse_study_text(text, "study.ini")
    except NavlabError as exc:
        assert "study.ini" in str(exc)
    else:
        assert len(expand_cases(s)) >= 1
