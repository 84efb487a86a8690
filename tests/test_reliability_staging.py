"""navlab.core.staging: a folder replaced as one unit (what is carried over, the marker, files
for outside the folder, recovery after a kill, one writer) and the one atomic file writer."""

from __future__ import annotations

import json
import os
import signal
import stat
from pathlib import Path

import pytest

from navlab.core import staging
from navlab.core.errors import NavlabError
from navlab.core.staging import atomic_write, read_marker, recover, replace_folder


def _tree(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_text() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _old_data(wd: Path) -> Path:
    d = wd / "data"
    for rel, text in {"imu_tv.txt": "old imu\n", "DVL_tv.txt": "old dvl (disabled now)\n",
                      "my_notes.txt": "user\n", "results/est/index.json": "est\n",
                      "results/est/ini/estimator.ini": "x = 1\n",
                      "results/sim/gone.npy": "old sim var\n",
                      "sim_ini_used/DVL_tv_desired.txt": "from the old run\n",
                      "sim_ini_used/simulator.ini": "old\n"}.items():
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).write_text(text)
    return d


def _write_new(stage) -> None:
    (stage.path / "IMU_tv.txt").write_text("new imu\n")
    (stage.own("results/sim") / "t.npy").write_text("new sim var\n")
    (stage.own("sim_ini_used") / "simulator.ini").write_text("new\n")


def test_carry_over_keeps_what_the_run_does_not_write_and_replaces_what_it_owns(tmp_path):
    d = _old_data(tmp_path)
    with replace_folder(d, carry_over=True) as stage:
        _write_new(stage)
        stage.commit({"command": "test", "random_seed": 5})
    assert _tree(d) == {
        "IMU_tv.txt": "new imu\n",                       # replaced (old spelling imu_tv.txt gone)
        "DVL_tv.txt": "old dvl (disabled now)\n",        # kept (guide 4.1.2)
        "my_notes.txt": "user\n",
        "results/est/index.json": "est\n", "results/est/ini/estimator.ini": "x = 1\n",
        "results/sim/t.npy": "new sim var\n",            # owned folders replaced whole
        "sim_ini_used/simulator.ini": "new\n",
        "navlab_run.json": (d / "navlab_run.json").read_text()}
    m = read_marker(d)
    assert m["command"] == "test" and m["random_seed"] == 5 and m["navlab_run"] == 1
    assert m["files"] == ["IMU_tv.txt", "results/sim/t.npy", "sim_ini_used/simulator.ini"]
    assert set(m["carried_over"]) == {"DVL_tv.txt", "my_notes.txt", "results/est/"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data"]        # no temporaries left


def test_carried_files_are_hard_links_not_copies(tmp_path):
    d = _old_data(tmp_path)
    inode = (d / "my_notes.txt").stat().st_ino
    with replace_folder(d, carry_over=True) as stage:
        _write_new(stage)
        stage.commit()
    assert (d / "my_notes.txt").stat().st_ino == inode


def test_without_carry_over_the_folder_is_replaced_whole(tmp_path):
    d = _old_data(tmp_path)
    with replace_folder(d) as stage:
        (stage.path / "a.txt").write_text("a\n")
        stage.commit()
    assert sorted(_tree(d)) == ["a.txt", "navlab_run.json"]


def test_an_error_or_no_commit_leaves_the_folder_as_it_was(tmp_path):
    d = _old_data(tmp_path)
    before = _tree(d)
    with pytest.raises(RuntimeError):
        with replace_folder(d, carry_over=True) as stage:
            _write_new(stage)
            raise RuntimeError("disk full")
    with replace_folder(d, carry_over=True) as stage:
        _write_new(stage)                                # left without commit
    assert _tree(d) == before and sorted(p.name for p in tmp_path.iterdir()) == ["data"]


def test_files_for_outside_go_to_the_working_directory_after_the_swap(tmp_path):
    d = _old_data(tmp_path)
    (tmp_path / "dvl_SIM_quality.txt").write_text("old quality\n")       # another spelling
    with replace_folder(d, carry_over=True) as stage:
        _write_new(stage)
        stage.outside(tmp_path / "DVL_sim_quality.txt").write_text("new quality\n")
        with pytest.raises(ValueError):
            stage.outside(tmp_path.parent / "elsewhere.txt")
        stage.commit()
    assert (tmp_path / "dvl_SIM_quality.txt").read_text() == "new quality\n"
    assert not (tmp_path / "DVL_sim_quality.txt").exists()
    assert not (d / ".navlab-pending").exists()
    assert list(read_marker(d)["outside"].values()) == ["dvl_SIM_quality.txt"]


def test_recover_finishes_a_kill_after_the_swap(tmp_path, monkeypatch):
    d = _old_data(tmp_path)
    (tmp_path / "DVL_sim_quality.txt").write_text("old quality\n")
    monkeypatch.setattr(staging, "_finish_outside", lambda target, real: None)   # "killed"
    with replace_folder(d, carry_over=True) as stage:
        _write_new(stage)
        stage.outside(tmp_path / "DVL_sim_quality.txt").write_text("new quality\n")
        stage.commit()
    monkeypatch.undo()
    assert (d / ".navlab-pending").is_dir()
    assert (tmp_path / "DVL_sim_quality.txt").read_text() == "old quality\n"
    recover(d)
    assert (tmp_path / "DVL_sim_quality.txt").read_text() == "new quality\n"
    assert not (d / ".navlab-pending").exists()


def test_recover_rolls_a_complete_staged_folder_forward_else_the_old_one_back(tmp_path):
    d = tmp_path / "data"
    (tmp_path / ".data.old-1").mkdir()
    (tmp_path / ".data.old-1" / "f").write_text("old\n")
    (tmp_path / ".data.tmp-2").mkdir()
    (tmp_path / ".data.tmp-2" / "f").write_text("new, incomplete\n")    # no marker
    recover(d)
    assert _tree(d) == {"f": "old\n"} and sorted(os.listdir(tmp_path)) == ["data"]
    os.replace(d, tmp_path / ".data.old-3")
    (tmp_path / ".data.tmp-4").mkdir()
    (tmp_path / ".data.tmp-4" / "f").write_text("new\n")
    (tmp_path / ".data.tmp-4" / staging.MARKER).write_text("{}")
    recover(d)
    assert _tree(d)["f"] == "new\n" and sorted(os.listdir(tmp_path)) == ["data"]


def test_one_writer_at_a_time(tmp_path):
    d = _old_data(tmp_path)
    with replace_folder(d) as stage:
        with pytest.raises(NavlabError, match="another navlab command is writing"):
            with replace_folder(d):
                pass
        recover(d)                                       # a reader leaves the writer alone
        assert stage.path.is_dir()
        stage.commit()


def test_a_symlinked_data_folder_is_replaced_behind_the_link(tmp_path):
    real = tmp_path / "disk" / "navdata"
    real.mkdir(parents=True)
    (real / "my_notes.txt").write_text("user\n")
    (tmp_path / "wd").mkdir()
    link = tmp_path / "wd" / "data"
    link.symlink_to(real)
    with replace_folder(link, carry_over=True) as stage:
        (stage.path / "IMU_tv.txt").write_text("new\n")
        stage.commit()
    assert link.is_symlink() and _tree(real).keys() == {"IMU_tv.txt", "my_notes.txt",
                                                         "navlab_run.json"}


def test_ctrl_c_during_the_swap_is_held_until_it_is_done(tmp_path, monkeypatch):
    d = _old_data(tmp_path)
    real = staging._exchange

    def exchange_with_ctrl_c(a, b):
        os.kill(os.getpid(), signal.SIGINT)
        return real(a, b)
    monkeypatch.setattr(staging, "_exchange", exchange_with_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        with replace_folder(d, carry_over=True) as stage:
            _write_new(stage)
            stage.commit()
    assert (d / "IMU_tv.txt").read_text() == "new imu\n"      # the swap completed
    assert sorted(os.listdir(tmp_path)) == ["data"]            # and the old folder is gone


def test_fallback_two_renames_give_the_same_result(tmp_path, monkeypatch):
    monkeypatch.setattr(staging, "_exchange", lambda a, b: False)
    d = _old_data(tmp_path)
    with replace_folder(d, carry_over=True) as stage:
        _write_new(stage)
        stage.commit()
    assert (d / "IMU_tv.txt").read_text() == "new imu\n" and (d / "my_notes.txt").exists()
    assert sorted(os.listdir(tmp_path)) == ["data"]


def test_atomic_write_gives_the_umask_mode_and_replaces(tmp_path):
    old = os.umask(0o027)
    try:
        p = atomic_write(tmp_path / "a.ini", "x = 1\n")
        assert stat.S_IMODE(p.stat().st_mode) == 0o640
        atomic_write(p, b"x = 2\n")
    finally:
        os.umask(old)
    assert p.read_text() == "x = 2\n" and sorted(os.listdir(tmp_path)) == ["a.ini"]


def test_marker_is_json_with_a_run_id(tmp_path):
    d = tmp_path / "data"
    with replace_folder(d) as stage:
        stage.commit({"random_seed": 7})
    m = json.loads((d / staging.MARKER).read_text())
    assert m["random_seed"] == 7 and len(m["run_id"]) == 25 and m["run_id"][8] == "T"


def test_drop_marker(tmp_path):
    from navlab.core.staging import drop_marker
    d = tmp_path / "data"
    with replace_folder(d) as stage:
        stage.commit()
    assert drop_marker(d) and read_marker(d) is None and not drop_marker(d)


def test_recover_deletes_what_a_first_run_killed_while_staging_left(tmp_path):
    (tmp_path / ".data.tmp-1").mkdir()
    (tmp_path / ".data.tmp-1" / "IMU_tv.txt").write_text("half\n")     # no marker: incomplete
    recover(tmp_path / "data")
    assert os.listdir(tmp_path) == []
