"""Interrupted runs leave the old run complete or the new one complete, never a mix (issue 12).

navlab-sim and navlab-est are killed with SIGKILL at 20 points each, spread over the run: 16 at
file operations picked evenly from the run's own list (the fault hook ``NAVLAB_FAULT_INJECT=kill:N``
of navlab.core.staging: the process sends itself SIGKILL there) and 4 after a random delay. Then
``data/`` (and the working-directory file the simulator writes) must be byte-identical to the old
run or to the complete new run, before and after what the next command does first
(``navlab.core.staging.recover``). Ctrl-C (SIGINT at a file operation) and the two-rename
fallback (no renameat2 exchange) are tried too. The processes are forked from one warmed-up
Python (tests/reliability_helpers.Forker), so a run costs a fraction of a second."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from navlab.core.staging import read_marker, recover
from reliability_helpers import (Forker, copy_workdir, set_ini, simulated, snapshot,
                                 without_run_stamp)

pytestmark = pytest.mark.slow

SEED_OLD, SEED_NEW = 1977, 4242
QUALITY = "DVL_sim_quality.txt"          # written into the working directory (outside data/)
N_HOOK, N_DELAY = 16, 4
_TEMP = re.compile(r"(^|/)\.[^/]*\.(tmp|old)-")


def _state(wd: Path) -> dict:
    """What a run owns: everything in data/ (but results/est for the simulator's comparison is
    included too: it must be carried over unchanged) and the workdir's quality file."""
    s = {"data/" + k: v for k, v in snapshot(wd / "data").items()}
    q = wd / QUALITY
    s[QUALITY] = hashlib.sha256(q.read_bytes()).hexdigest() if q.exists() else None
    return s


def _hidden_leftovers(wd: Path) -> list:
    return sorted(p.name for p in list(wd.iterdir()) + list((wd / "data" / "results").iterdir())
                  if p.name.startswith(".") and (".tmp-" in p.name or ".old-" in p.name))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The old run (seed 1977, estimated), a user's file in data/, a quality-interval file (so
    the simulator writes DVL_sim_quality.txt into the working directory), the complete new
    simulation (seed 4242) and the complete new estimation (other DVL noise, text export) for
    reference, and the forking process."""
    root = tmp_path_factory.mktemp("kill")
    old = simulated(root / "old", stop=10, seed=SEED_OLD, estimate=False)
    (old / "DVL_sim_quality_intervals.txt").write_text("2 6 0.01 0.01 0.01\n")
    from navlab.simulator.run import run_simulator
    from navlab.estimator.run import run_estimator
    run_simulator(old, quiet=True, plot=False)
    run_estimator(old, quiet=True, plot=False)
    (old / "data" / "my_notes.txt").write_text("a user's file in data/\n")
    new_sim = copy_workdir(old, root / "new_sim")
    _change_simulator(new_sim)
    run_simulator(new_sim, quiet=True, plot=False)
    new_est = copy_workdir(old, root / "new_est")
    _change_estimator(new_est)
    run_estimator(new_est, quiet=True, plot=False)
    forker = Forker(copy_workdir(old, root / "warm"), root / "children.log")
    yield {"root": root, "old": old, "new_sim": new_sim, "new_est": new_est, "forker": forker}
    forker.close()


def _change_simulator(wd: Path) -> None:
    set_ini(wd / "simulator.ini", random_seed=SEED_NEW)
    (wd / "DVL_sim_quality_intervals.txt").write_text("2 6 0.02 0.02 0.02\n")


def _change_estimator(wd: Path) -> None:
    set_ini(wd / "estimator.ini", std_w_DVL_x=0.009, save_est_data_to_files=1)


def _ops(runs, cmd: str) -> list[str]:
    """The file operations of a complete run of ``cmd`` (the hook's log)."""
    wd = _prepare(runs, cmd, runs["root"] / f"count_{cmd}")
    log = runs["root"] / f"ops_{cmd}.txt"
    res = runs["forker"].run(cmd, wd, env={"NAVLAB_FAULT_LOG": str(log)})
    assert res.get("exit") == 0, res
    return log.read_text().splitlines()


def _prepare(runs, cmd: str, wd: Path) -> Path:
    if wd.exists():
        shutil.rmtree(wd)
    copy_workdir(runs["old"], wd)
    if cmd == "sim":
        _change_simulator(wd)
    else:
        _change_estimator(wd)
    return wd


def _classify(runs, cmd: str, wd: Path, *, raw: bool) -> str:
    """'old' or 'new' (or fails): the state of ``wd`` compared with the old and the new run.
    ``raw``: before recovery, where data/ may lack the quality file's move (or, in the two-rename
    fallback, data/ may be missing: 'gone')."""
    old = _state(runs["old"])
    new = _state(runs["new_sim" if cmd == "sim" else "new_est"])
    now = _state(wd)
    if raw:             # a staged folder that never got swapped in (hidden; cleaned by recover)
        now = {k: v for k, v in now.items() if not _TEMP.search(k)}
    if now == old:
        return "old"
    if raw and not (wd / "data").exists():
        return "gone"
    if raw:                                      # the quality file may still be pending
        now = {k: v for k, v in now.items() if ".navlab-pending" not in k and k != QUALITY}
        new = {k: v for k, v in new.items() if k != QUALITY}
    assert without_run_stamp(now) == without_run_stamp(new), _diff(now, new, old)
    store = "data/results/sim" if cmd == "sim" else "data/results/est"
    marker = read_marker(wd / ("data" if cmd == "sim" else "data/results/est"))
    assert marker is not None and marker["command"] == f"navlab-{cmd}"
    if cmd == "sim":
        assert marker["random_seed"] == SEED_NEW
    index = json.loads((wd / store / "index.json").read_text())
    ref = json.loads((runs["new_sim" if cmd == "sim" else "new_est"] / store /
                      "index.json").read_text())
    assert index["variables"] == ref["variables"]
    return "new"


def _diff(now, new, old):
    keys = sorted(set(now) | set(new))
    return [(k, now.get(k, "-")[:8] if now.get(k) else None, new.get(k, "-")[:8]
             if new.get(k) else None, old.get(k, "-")[:8] if old.get(k) else None)
            for k in keys if now.get(k) != new.get(k)][:12]


def _after_kill(runs, cmd, wd, res, *, allow_gone=False) -> str:
    raw = _classify(runs, cmd, wd, raw=True)
    assert raw != "gone" or allow_gone, res
    recover(wd / "data")                          # what the next command does first
    recover(wd / "data" / "results" / "est")
    final = _classify(runs, cmd, wd, raw=False)
    assert raw in (final, "gone") and (raw == "old") == (final == "old")
    assert _hidden_leftovers(wd) == []
    return final


@pytest.mark.parametrize("cmd", ["sim", "est"])
def test_kill_9_at_20_points_leaves_the_old_or_the_new_run(runs, cmd):
    ops = _ops(runs, cmd)
    assert any(op.endswith(" swap") for op in ops) and len(ops) > N_HOOK
    points = sorted(set(np.linspace(1, len(ops), N_HOOK).round().astype(int).tolist()))
    # the points at which the outcome turns from old to new must be among them
    points = sorted(set(points) | {ops.index(next(o for o in ops if o.endswith(" swap"))) + 1,
                                   ops.index(next(o for o in ops if o.endswith(" marker"))) + 1})
    outcomes = {}
    for n in points:
        wd = _prepare(runs, cmd, runs["root"] / f"k_{cmd}_{n}")
        res = runs["forker"].run(cmd, wd, env={"NAVLAB_FAULT_INJECT": f"kill:{n}"})
        assert res.get("signal") == 9, (n, ops[n - 1], res)
        outcomes[f"{n} {ops[n - 1].split(' ', 1)[1]}"] = _after_kill(runs, cmd, wd, res)
        shutil.rmtree(wd)
    full = runs["forker"].run(cmd, _prepare(runs, cmd, runs["root"] / f"t_{cmd}"))
    rng = np.random.default_rng(12)
    for delay in rng.uniform(0.0, 1.2 * full["seconds"], N_DELAY):
        wd = _prepare(runs, cmd, runs["root"] / f"d_{cmd}")
        res = runs["forker"].run(cmd, wd, delay=float(delay))
        outcomes[f"after {delay:.3f} s"] = _after_kill(runs, cmd, wd, res)
    assert len(outcomes) >= N_HOOK + N_DELAY
    kinds = [v for k, v in outcomes.items() if not k.startswith("after")]
    # killed before the swap: the old run; at or after it: the new one
    swap = next(i for i, k in enumerate(outcomes) if k.endswith(" swap"))
    assert kinds[:swap + 1] == ["old"] * (swap + 1)
    assert kinds[swap + 1:] == ["new"] * (len(kinds) - swap - 1) and len(kinds) > swap + 1


@pytest.mark.parametrize("cmd", ["sim", "est"])
def test_ctrl_c_at_a_file_operation_leaves_the_old_or_the_new_run(runs, cmd):
    ops = _ops(runs, cmd)
    swap = next(i for i, o in enumerate(ops) if o.endswith(" swap")) + 1
    for n in (2, swap - 1, swap, swap + 1):
        wd = _prepare(runs, cmd, runs["root"] / f"i_{cmd}_{n}")
        res = runs["forker"].run(cmd, wd, env={"NAVLAB_FAULT_INJECT": f"sigint:{n}"})
        assert res.get("exit") in (130, 0), (n, res)        # 0: Ctrl-C after the last write
        state = _classify(runs, cmd, wd, raw=False)          # no recovery needed
        assert state == ("old" if n < swap else "new"), (n, ops[n - 1])
        assert _hidden_leftovers(wd) == []
        if n < swap:
            log = (wd / ("simulator_log.txt" if cmd == "sim" else "estimator_log.txt")).read_text()
            assert log.rstrip().endswith("INTERRUPTED (Ctrl-C)")
        shutil.rmtree(wd)


def test_kill_between_the_two_renames_of_the_fallback_is_rolled_forward(runs):
    ops = _ops(runs, "sim")
    for label in (" swap", " old aside"):
        wd = _prepare(runs, "sim", runs["root"] / "fallback")
        # in the fallback the hook's list has "old aside" right after "swap"
        n = next(i for i, o in enumerate(ops) if o.endswith(" swap")) + 1 + (label == " old aside")
        res = runs["forker"].run("sim", wd, env={"NAVLAB_FAULT_INJECT": f"kill:{n}"},
                                 no_exchange=True)
        assert res.get("signal") == 9
        if label == " old aside":
            assert not (wd / "data").exists()            # the state a kill leaves here
        state = _after_kill(runs, "sim", wd, res, allow_gone=True)
        assert state == ("old" if label == " swap" else "new")
