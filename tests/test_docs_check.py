"""The docs check (tests/docs_check.py): the pages pass, and a planted wrong name fails it."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from docs_check import ROOT, check_repo, check_text, command_options, ini_keys


def _messages(text: str) -> list[str]:
    return [p.message for p in check_text(text, "planted.md", ROOT / "docs")]


def test_readme_and_docs_name_only_what_exists():
    problems = check_repo()
    assert not problems, "\n".join(map(str, problems))


def test_a_module_path_that_does_not_exist_fails():
    assert _messages("The codec is `navlab.core.textcodec.parse_matrix`.") == []
    bad = _messages("The codec is `navlab.textcodec.parse_matrix`.")
    assert len(bad) == 1 and "navlab.textcodec" in bad[0]
    bad = _messages("`navlab.core.textcodec.parse_matrixx` parses.")
    assert len(bad) == 1 and "parse_matrixx" in bad[0]


def test_a_source_path_or_link_that_does_not_exist_fails():
    assert _messages("See core/textcodec.py and [the results](results.md).") == []
    assert len(_messages("See navlab/textcodec.py.")) == 1
    assert len(_messages("See simulator/matlab.py.")) == 1
    assert len(_messages("See [the results](resultz.md).")) == 1


def test_an_option_that_does_not_exist_fails():
    assert "--save" in command_options("navlab-plot")
    assert _messages("Run `navlab-plot -C run --save figs --all`.") == []
    bad = _messages("Run `navlab-preproc -C run --no-plotting`.")
    assert bad == ["navlab-preproc has no option --no-plotting (its --help)"]
    block = "```\nnavlab-est -C run -q --fast   # quick\n```\n"
    assert _messages(block) == ["navlab-est has no option --fast (its --help)"]


def test_a_subcommand_option_is_known():
    assert _messages("```\nnavlab-batch plot study.ini --save figures\n```") == []


def test_a_command_that_does_not_exist_fails():
    assert _messages("Run `navlab-frobnicate -C run`.") == [
        "command navlab-frobnicate does not exist (pyproject.toml [project.scripts])"]


def test_an_ini_key_that_does_not_exist_fails():
    assert "std_w_dvl_x" in ini_keys()["dvl_sim.ini"]
    assert _messages("vary `DVL_sim.ini:std_w_DVL_x`; set `use_NHC = 1` in estimator.ini") == []
    assert _messages("vary `DVL_sim.ini:std_w_DVL_q`") == ["DVL_sim.ini has no key std_w_DVL_q"]
    assert _messages("set `use_NHCC = 1` in estimator.ini") == [
        "estimator.ini has no key use_NHCC"]
    block = "```\n% estimator.ini\nuse_NHC = 1\nuse_NHCC = 1\n```\n"
    assert _messages(block) == ["ini block: no ini file has the key use_NHCC"]


def test_an_error_message_shown_as_an_example_is_not_checked():
    text = ("```\nnavlab-batch: error: study.ini:3: DVL_sim.ini:std_w_DLV_y: DVL_sim.ini has no "
            "key 'std_w_DLV_y'\n```\n")
    assert _messages(text) == []


@settings(max_examples=60, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("navlab-.:_=`/ \n#[]()estimator.inix-C--q")),
               max_size=120))
def test_any_text_is_checked_without_crashing(text):
    for p in check_text(text, "random.md"):
        assert p.line >= 1 and p.message
