"""navlab.core.results: the store round trip, its index, atomic replacement and clear errors."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis.extra import numpy as hnp

import navlab.core.results
from navlab.core import datafiles
from navlab.core.errors import DataFileError
from navlab.core.results import export_text, load_results, results_exist, save_results


def _vars(n=50, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "KF_tv": np.cumsum(rng.uniform(0.1, 0.3, n)),
        "sav_n_E_smooth": rng.standard_normal((n, 3)),
        "sav_R_EL_c": np.repeat(np.eye(3)[None], n, axis=0),
        "sav_z_smooth": -np.abs(rng.standard_normal(n)),
        "n_updates": np.int32(7),
        "ZUPT_active": rng.random(n) > 0.5,
        "empty_innov": np.zeros((0, 2)),
    }


def test_round_trip_index_and_one_liner(tmp_path, monkeypatch):
    v = _vars()
    meta = {"state_names": ["dp_x", "dp_y"], "start_time": np.float64(1.0e9), "h_IMU": 0.01,
            "path": tmp_path}
    root = save_results(tmp_path, v, units={"KF_tv": "s", "sav_z_smooth": "m"}, meta=meta)
    assert root == tmp_path / "data" / "results" / "est"
    assert sorted(os.listdir(root)) == sorted([f"{k}.npy" for k in v] + ["index.json",
                                                                         "navlab_run.json"])
    index = json.loads((root / "index.json").read_text())
    assert index["variables"]["sav_R_EL_c"] == {"shape": [50, 3, 3], "dtype": "<f8", "unit": ""}
    assert index["variables"]["KF_tv"]["unit"] == "s" and index["created"]
    assert index["meta"]["start_time"] == 1.0e9 and index["meta"]["path"] == str(tmp_path)

    r = load_results(tmp_path)
    assert list(r) == list(v) and len(r) == len(v) and "KF_tv" in r
    for k, a in v.items():
        assert r[k].dtype == np.asarray(a).dtype and np.array_equal(r[k], a)
        assert not r[k].flags.writeable
    assert isinstance(r["sav_n_E_smooth"].base, np.memmap)            # memory-mapped
    assert r.units["sav_z_smooth"] == "m" and r.units["sav_n_E_smooth"] == ""
    assert r.meta["state_names"] == ["dp_x", "dp_y"] and r.shapes["empty_innov"] == (0, 2)
    with pytest.raises(TypeError):
        r.meta["x"] = 1
    with pytest.raises(KeyError, match="sav_n_E_smooth"):
        r["nope"]
    monkeypatch.chdir(tmp_path)
    assert np.array_equal(navlab.core.results.load_results('.')['sav_n_E_smooth'], v["sav_n_E_smooth"])


@settings(max_examples=40, deadline=None)
@given(hnp.arrays(hnp.scalar_dtypes().filter(lambda d: d.kind in "biufc"),
                  hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=5)))
def test_any_numeric_array_round_trips(tmp_path_factory, a):
    wd = tmp_path_factory.mktemp("wd")
    save_results(wd, {"x": a}, store="sim")
    b = load_results(wd, "sim")["x"]
    assert b.dtype == a.dtype and b.shape == a.shape
    assert a.tobytes() == b.tobytes()


def test_results_exist_and_stores_are_separate(tmp_path):
    assert not results_exist(tmp_path, "est")
    save_results(tmp_path, {"a": np.ones(3)}, store="sim")
    assert results_exist(tmp_path, "sim") and not results_exist(tmp_path, "est")
    with pytest.raises(DataFileError, match="navlab-est"):
        load_results(tmp_path, "est")


def test_save_replaces_the_whole_store(tmp_path):
    save_results(tmp_path, _vars())
    save_results(tmp_path, {"only": np.arange(3.0)})
    r = load_results(tmp_path)
    assert list(r) == ["only"]
    assert sorted(os.listdir(tmp_path / "data" / "results")) == ["est"]  # no temporaries left


def test_old_arrays_stay_valid_after_replacement(tmp_path):
    save_results(tmp_path, {"a": np.arange(1000.0)})
    a = load_results(tmp_path)["a"]
    save_results(tmp_path, {"a": np.zeros(5)})
    assert a[999] == 999.0 and load_results(tmp_path)["a"].shape == (5,)


def test_crash_while_writing_keeps_old_store(tmp_path, monkeypatch):
    save_results(tmp_path, _vars(seed=1))
    real = np.save
    calls = []

    def dying_save(path, arr, **kw):
        calls.append(path)
        if len(calls) == 3:
            raise KeyboardInterrupt  # killed mid-way through the new store
        real(path, arr, **kw)
    monkeypatch.setattr(np, "save", dying_save)
    with pytest.raises(KeyboardInterrupt):
        save_results(tmp_path, _vars(seed=2))
    monkeypatch.undo()
    r = load_results(tmp_path)
    assert np.array_equal(r["sav_n_E_smooth"], _vars(seed=1)["sav_n_E_smooth"])


def test_error_between_the_renames_puts_the_old_store_back(tmp_path, monkeypatch):
    """Where the system has no atomic exchange of two folders (two renames instead), an error
    after the first rename puts the old store back at once; a SIGKILL there (no clean-up) is
    rolled forward by the next reader (tests/test_reliability_interrupt.py)."""
    import navlab.core.staging as staging
    save_results(tmp_path, _vars(seed=1))
    monkeypatch.setattr(staging, "_exchange", lambda a, b: False)
    real = os.replace
    calls = []

    def dying_replace(src, dst):
        calls.append(src)
        if len(calls) == 2:          # old store moved aside, new one not yet in place
            raise OSError("disk gone")
        real(src, dst)
    monkeypatch.setattr(os, "replace", dying_replace)
    with pytest.raises(OSError):
        save_results(tmp_path, _vars(seed=2))
    monkeypatch.undo()
    r = load_results(tmp_path)
    assert np.array_equal(r["sav_n_E_smooth"], _vars(seed=1)["sav_n_E_smooth"])
    assert sorted(os.listdir(tmp_path / "data" / "results")) == ["est"]
    save_results(tmp_path, _vars(seed=3))                             # and the next save is clean
    assert sorted(os.listdir(tmp_path / "data" / "results")) == ["est"]


def test_kill_between_the_renames_is_rolled_forward_by_the_reader(tmp_path):
    """The state a SIGKILL between the two renames leaves: no store, the complete staged one
    (with its marker) and the old one beside it.  The reader takes the new one."""
    save_results(tmp_path, _vars(seed=1))
    res = tmp_path / "data" / "results"
    os.replace(res / "est", res / ".est.old-aaaa")
    save_results(tmp_path, _vars(seed=2))
    os.replace(res / "est", res / ".est.tmp-bbbb")
    assert results_exist(tmp_path)
    assert np.array_equal(load_results(tmp_path)["sav_n_E_smooth"], _vars(seed=2)["sav_n_E_smooth"])
    assert sorted(os.listdir(res)) == ["est"]


def test_crash_after_the_swap_leaves_new_store_and_is_cleaned(tmp_path, monkeypatch):
    save_results(tmp_path, {"a": np.ones(2)})

    def dying_rmtree(path, ignore_errors=False):
        raise SystemExit("power cut")
    monkeypatch.setattr(navlab.core.staging.shutil, "rmtree", dying_rmtree)
    with pytest.raises(SystemExit):
        save_results(tmp_path, {"b": np.zeros(2)})
    monkeypatch.undo()
    assert list(load_results(tmp_path)) == ["b"]                      # the new store is in place
    save_results(tmp_path, {"c": np.zeros(2)})
    assert sorted(os.listdir(tmp_path / "data" / "results")) == ["est"]


def test_index_and_files_disagree(tmp_path):
    root = save_results(tmp_path, {"a": np.ones(3), "b": np.zeros((2, 2))})
    (root / "b.npy").unlink()
    with pytest.raises(DataFileError, match="missing files for b") as ei:
        load_results(tmp_path)
    assert ei.value.file == str(root / "index.json")
    np.save(root / "b.npy", np.zeros((2, 2)))
    np.save(root / "c.npy", np.zeros(1))
    with pytest.raises(DataFileError, match="not in the index: c.npy"):
        load_results(tmp_path)
    (root / "c.npy").unlink()
    np.save(root / "b.npy", np.zeros((3, 2)))                         # wrong shape
    r = load_results(tmp_path)
    with pytest.raises(DataFileError, match="disagree with index.json"):
        r["b"]


def test_corrupt_index(tmp_path):
    root = save_results(tmp_path, {"a": np.ones(3)})
    (root / "index.json").write_text('{\n "format": "navlab-results",\n "variables": {,}\n}')
    with pytest.raises(DataFileError, match="not valid JSON") as ei:
        load_results(tmp_path)
    assert ei.value.line == 3
    (root / "index.json").write_text('{"hello": 1}')
    with pytest.raises(DataFileError, match="not a navlab results index"):
        load_results(tmp_path)


def test_bad_input_to_save(tmp_path):
    with pytest.raises(ValueError, match="identifier"):
        save_results(tmp_path, {"../evil": np.ones(1)})
    with pytest.raises(ValueError, match="dtype"):
        save_results(tmp_path, {"o": np.array([object()])})
    with pytest.raises(ValueError, match="units"):
        save_results(tmp_path, {"a": np.ones(1)}, units={"b": "m"})
    with pytest.raises(TypeError, match="meta"):
        save_results(tmp_path, {"a": np.ones(1)}, meta={"f": object()})
    assert not results_exist(tmp_path)


def test_export_text(tmp_path):
    v = _vars()
    save_results(tmp_path, v, units={"KF_tv": "s"})
    paths = export_text(tmp_path)
    folder = tmp_path / "data" / "results" / "est" / "txt"
    assert {p.name for p in paths} == {f"{k}.txt" for k in v} | {"index.txt"}
    R = datafiles.read_matrix(folder / "sav_R_EL_c.txt", 9)
    assert np.array_equal(R.reshape(-1, 3, 3), v["sav_R_EL_c"])
    assert np.array_equal(datafiles.read_matrix(folder / "KF_tv.txt"), v["KF_tv"])
    assert np.array_equal(datafiles.read_matrix(folder / "sav_n_E_smooth.txt"), v["sav_n_E_smooth"])
    assert datafiles.read_matrix(folder / "n_updates.txt") == 7
    assert "KF_tv  50  s" in (folder / "index.txt").read_text()
    assert list(load_results(tmp_path)) == list(v)                    # store still consistent
