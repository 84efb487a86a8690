"""``navlab-batch study.ini``: expand a study into runs, skip the finished ones, execute the rest,
and write study_results.csv and study_summary.csv (docs/batch.md)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import sys
from dataclasses import dataclass, field
from pathlib import Path

import navlab
from navlab.batch import execute
from navlab.batch.rundir import base_inputs, input_hashes
from navlab.batch.scratch import AUTO, auto_scratch, remove_orphans
from navlab.batch.study import Study, expand_cases, read_study, value_text
from navlab.batch.tables import (RESULTS_FILE, SUMMARY_FILE, measurements_of, result_columns,
                                 results_rows, summary_columns, summary_rows, write_csv)
from navlab.batch.worker import PARTIAL, RunTask, read_result, unpack_in_place
from navlab.sensors.configs import CovMatrixConfig, EstimatorConfig, SimulatorConfig
from navlab.core.config.base import config_from_ini
from navlab.core.errors import ConfigError
from navlab.core.ini import IniEntry, read_ini
from navlab.core.log import RunLog
from navlab.core.workdir import find_file_ci
from navlab.sensors import registry

__all__ = ["run_study", "StudyRun", "RUNS_DIR", "LOG_NAME", "plan_study", "Plan"]

RUNS_DIR = "runs"
LOG_NAME = "batch_log.txt"
LOCK_NAME = ".navlab-batch.lock"


@dataclass
class Plan:
    """The runs of a study: all (case, seed) pairs, the tasks still to run, and why."""

    study: Study
    cases: list
    tasks: list
    fingerprints: dict = field(default_factory=dict)   # (case_id, seed) -> fingerprint
    finished: list = field(default_factory=list)   # (case_id, seed) skipped
    stale: dict = field(default_factory=dict)      # case_id -> reason text
    interrupted: int = 0


@dataclass
class StudyRun:
    """What :func:`run_study` did: files written, number of runs skipped / run / failed."""

    results_csv: Path
    summary_csv: Path
    n_runs: int
    n_skipped: int
    n_run: int
    n_failed: int
    stale: dict
    interrupted: bool = False


def _options(study: Study) -> dict:
    c = study.config
    return {"keep": c.keep, "initial_error": c.initial_error, "estimate": c.estimate,
            "windows": [list(w) for w in study.windows]}


def _fingerprint(case, seed: int, hashes: dict, options: dict) -> str:
    """What a finished run must match to be skipped: the case's settings, the seed, the base
    inputs, the options that change the result (keep does not) and the navlab version."""
    opts = {k: v for k, v in options.items() if k != "keep"}
    blob = json.dumps([case.fingerprint(), int(seed), hashes, opts, navlab.__version__],
                      sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def _stale_reason(rec: dict, case, hashes: dict, options: dict) -> str:
    parts = []
    old = rec.get("values", {})
    for name, v in case.values.items():
        if name in old and value_text(old[name]) != value_text(v):
            parts.append(f"{name} {value_text(old[name])} -> {value_text(v)}")
    old_h = rec.get("inputs", {})
    changed = sorted(n for n in set(old_h) | set(hashes) if old_h.get(n) != hashes.get(n))
    if changed:
        parts.append("changed in the base working directory: " + ", ".join(changed))
    old_o = {k: v for k, v in rec.get("options", {}).items() if k != "keep"}
    new_o = {k: v for k, v in options.items() if k != "keep"}
    parts += [f"{k} {old_o.get(k)} -> {new_o.get(k)}" for k in sorted(new_o)
              if old_o.get(k) != new_o.get(k)]
    if set(old) != set(case.values):
        parts.append("the varied keys changed")
    return "; ".join(parts) or "navlab version or settings changed"


def _check_base(study: Study, cases) -> None:
    """Before any run: every file the study sets exists in the base working directory, and the
    study keys that need particular estimator settings get them."""
    base = study.base
    for cls in (SimulatorConfig, EstimatorConfig):
        if find_file_ci(base, cls.FILENAME) is None:
            raise ConfigError(f"the base working directory {base} has no {cls.FILENAME}: a "
                              "study runs in a simulation working directory (navlab-new sim "
                              "DIR)", file=study.path)
    for v in study.varies:
        if find_file_ci(base, v.file) is None:
            raise ConfigError(f"the base working directory {base} has no {v.file}",
                              file=study.path, line=v.line, key=v.name)
    for ln in study.links:
        for t in ln.targets:
            if find_file_ci(base, t[0]) is None:
                raise ConfigError(f"the base working directory {base} has no {t[0]}",
                                  file=study.path, line=ln.line, key=":".join(t))
    for cls, check in ((EstimatorConfig, _check_estimator), (CovMatrixConfig, _check_cov)):
        path = find_file_ci(base, cls.FILENAME)
        if path is None:
            continue
        ini = read_ini(path)
        for case in cases:
            for (f, key), value in case.settings.items():
                if f == cls.FILENAME:
                    ini.entries[key] = IniEntry(key, value, str(value), 0)
            try:
                cfg = config_from_ini(cls, ini)
            except ConfigError:
                continue            # a bad combination: that case's run reports it
            check(study, cfg, case)


def _check_estimator(study: Study, cfg: EstimatorConfig, case) -> None:
    if study.config.estimate == "smooth" and not cfg.make_smoothed_estimates:
        file, line = study.config.where("estimate")
        raise ConfigError(f"estimate = smooth but {case.case_id} has make_smoothed_estimates "
                          "= 0 in estimator.ini", file=file, line=line, key="estimate")


def _check_cov(study: Study, cov: CovMatrixConfig, case) -> None:
    if study.config.initial_error != "drawn":
        return
    used = [s.name for s in registry.aiding_sensors()
            if getattr(cov, f"{s.name}_was_used_for_init", 0) == 1]
    if used:
        file, line = study.config.where("initial_error")
        raise ConfigError("initial_error = drawn draws the initial error independently of the "
                          f"sensors, but cov_matrix.ini ({case.case_id}) has "
                          f"{', '.join(f'{s}_was_used_for_init' for s in used)} = 1: set them "
                          "to 0", file=file, line=line, key="initial_error")


def plan_study(study: Study, *, shared_fs: bool = True, retry_failed: bool = False,
               scratch: str | None = None) -> Plan:
    """Every run of ``study`` and which of them still have to run (module docstring)."""
    cases = expand_cases(study)
    _check_base(study, cases)
    inputs = base_inputs(study.base, study.path)
    hashes = input_hashes(inputs)
    options = _options(study)
    plan = Plan(study=study, cases=cases, tasks=[])
    runs = study.base / RUNS_DIR
    for case in cases:
        for seed in study.seeds:
            run_dir = runs / case.case_id / str(seed)
            fp = _fingerprint(case, seed, hashes, options)
            plan.fingerprints[(case.case_id, seed)] = fp
            rec = read_result(run_dir)
            if rec is not None and rec.get("fingerprint") == fp and \
                    (rec["status"] == "ok" or not retry_failed):
                plan.finished.append((case.case_id, seed))
                continue
            if rec is not None and rec.get("fingerprint") != fp:
                plan.stale.setdefault(case.case_id, _stale_reason(rec, case, hashes, options))
            elif rec is None and (run_dir.exists() or any(
                    run_dir.parent.glob(f".{seed}{PARTIAL}*"))):
                plan.interrupted += 1
            plan.tasks.append(RunTask(
                case_id=case.case_id, seed=seed, settings=dict(case.settings),
                values=dict(case.values), inputs=inputs, fingerprint=fp, options=options,
                run_dir=str(run_dir.resolve()) if shared_fs else None, input_hashes=hashes,
                scratch=scratch))
    return plan


def _remove_partials(plan: Plan) -> None:
    """Folders of runs that were interrupted (a worker killed, Ctrl-C): never counted, removed."""
    for case in plan.cases:
        folder = plan.study.base / RUNS_DIR / case.case_id
        if folder.is_dir():
            for p in folder.glob(f".*{PARTIAL}*"):
                shutil.rmtree(p, ignore_errors=True)
            for p in folder.glob(".*.old-*"):
                shutil.rmtree(p, ignore_errors=True)


def _plan_text(plan: Plan) -> list[str]:
    n = len(plan.cases) * len(plan.study.seeds)
    lines = [f"{plan.study.path.name}: {len(plan.cases)} case(s) x {len(plan.study.seeds)} "
             f"seed(s) = {n} run(s): {len(plan.finished)} finished (skipped), "
             f"{len(plan.tasks)} to run"]
    if plan.stale:
        lines.append(f"{len(plan.stale)} case(s) stale, run again:")
        lines += [f"  {cid}: {why}" for cid, why in sorted(plan.stale.items())]
    if plan.interrupted:
        lines.append(f"{plan.interrupted} interrupted run(s) redone")
    return lines


def _execute(plan: Plan, jobs: int | None, scheduler, dask_local,
             connect_timeout=execute.DEFAULT_CONNECT_TIMEOUT_S, warmup: bool = True,
             notice=None):
    if scheduler is not None or dask_local is not None:
        return execute.run_dask(plan.tasks, scheduler=scheduler, local_workers=dask_local,
                                connect_timeout=connect_timeout, warmup=warmup, notice=notice)
    jobs = execute.default_jobs() if jobs is None else jobs
    if jobs <= 1 or len(plan.tasks) <= 1:
        return execute.run_serial(plan.tasks)
    return execute.run_pool(plan.tasks, min(jobs, len(plan.tasks)))


def run_study(study_file, *, jobs: int | None = None, scheduler: str | None = None,
              dask_local: int | None = None, shared_fs: bool = True, quiet: bool = False,
              retry_failed: bool = False, scratch: str | None = AUTO,
              connect_timeout: float = execute.DEFAULT_CONNECT_TIMEOUT_S,
              warmup: bool = True) -> StudyRun:
    """Run the study described by ``study_file`` (docs/batch.md).

    jobs: local worker processes (None: all cores; 1: in this process); scheduler: address of
    a Dask scheduler; dask_local: start a Dask LocalCluster of that many workers; shared_fs:
    the workers write the run folders under runs/ themselves (False: they send them back);
    retry_failed: run again the runs that failed; scratch: a folder (on every worker, e.g. a
    tmpfs such as /dev/shm) to build the runs in, only what they keep is then written under
    runs/; ``"auto"``: /dev/shm for a local execution when it has room
    (navlab.batch.scratch), None: build every run next to its final place; connect_timeout:
    seconds to wait for the scheduler (probed at once: a refused connection fails at once);
    warmup: on a Dask cluster, each worker's first run first makes sure numba's cache is
    warm, once per cache (navlab.batch.cluster.prepare_worker).  Finished runs (same settings, seed and base
    inputs) are skipped.  A study error is a ConfigError before any run; a failing run is
    recorded in its status.  Ctrl-C stops, writes the CSV files of what finished, and
    re-raises KeyboardInterrupt.  Returns a :class:`StudyRun`.
    """
    study = read_study(study_file)
    if jobs is not None and jobs < 1:
        raise ConfigError(f"-j must be at least 1, got {jobs}", key="-j")
    if dask_local is not None and dask_local < 1:
        raise ConfigError(f"--dask-local must be at least 1, got {dask_local}",
                          key="--dask-local")
    if scheduler is not None and dask_local is not None:
        raise ConfigError("give --scheduler or --dask-local, not both", key="--scheduler")
    if scheduler is None and dask_local is None and not shared_fs:
        raise ConfigError("--no-shared-fs needs --scheduler or --dask-local",
                          key="--no-shared-fs")
    if not connect_timeout > 0:
        raise ConfigError(f"--connect-timeout must be positive, got {connect_timeout}",
                          key="--connect-timeout")
    if scheduler is not None:
        execute.probe_scheduler(scheduler, connect_timeout)    # before planning anything
    local = scheduler is None and dask_local is None
    if scratch == AUTO:
        n = (jobs or execute.default_jobs()) if local else 0
        scratch = auto_scratch(n) if local else None
    elif scratch is not None:
        scratch = str(Path(scratch).resolve())
        if scheduler is None and not Path(scratch).is_dir():   # a cluster's is not here
            raise ConfigError("the scratch folder does not exist", file=scratch,
                              key="--scratch")
    if local or dask_local is not None:
        remove_orphans(scratch)                  # run roots of killed workers
    plan = plan_study(study, shared_fs=shared_fs, retry_failed=retry_failed, scratch=scratch)
    runs = study.base / RUNS_DIR
    runs.mkdir(exist_ok=True)
    with _study_lock(runs):
        # planned again under the lock: another navlab-batch may have finished runs meanwhile
        plan = plan_study(study, shared_fs=shared_fs, retry_failed=retry_failed,
                          scratch=scratch)
        return _run_plan(plan, jobs, scheduler, dask_local, quiet, connect_timeout, warmup)


@contextlib.contextmanager
def _study_lock(runs: Path):
    """One navlab-batch at a time per study folder (a second one would remove the first one's
    runs in progress): an exclusive lock on runs/.navlab-batch.lock, else ConfigError."""
    import fcntl
    path = runs / LOCK_NAME
    with open(path, "a+", encoding="utf-8") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.seek(0)
            who = fh.read().strip() or "?"
            raise ConfigError(f"another navlab-batch is running this study (pid {who}); "
                              "wait for it or stop it", file=path) from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _run_plan(plan: Plan, jobs, scheduler, dask_local, quiet: bool,
              connect_timeout=execute.DEFAULT_CONNECT_TIMEOUT_S, warmup: bool = True
              ) -> StudyRun:
    """Execute the plan's tasks, then write both CSV files (module docstring)."""
    study = plan.study
    runs = study.base / RUNS_DIR
    _remove_partials(plan)
    n_failed = n_run = 0
    interrupted = False
    with RunLog(study.base / LOG_NAME, quiet=quiet, title="navlab-batch") as log:
        for line in _plan_text(plan):
            log.info(line)
        bar = _bar(len(plan.tasks), quiet)
        try:
            for task, rec in _execute(plan, jobs, scheduler, dask_local, connect_timeout,
                                      warmup, lambda text: _note(bar, log, text)):
                n_run += 1
                if rec.get("worker_setup") is not None:
                    _note_worker(bar, log, rec["worker"], rec.pop("worker_setup"))
                if rec.get("archive") is not None:
                    unpack_in_place(rec.pop("archive"), runs / task.case_id / str(task.seed))
                if rec["status"] != "ok":
                    n_failed += 1
                    _note(bar, log, f"{task.case_id}/{task.seed}: {rec['status']}")
                if bar is not None:
                    bar.update(1)
        except KeyboardInterrupt:
            interrupted = True
            raise
        finally:
            if bar is not None:
                bar.close()
            res, summ = _write_tables(plan)
            log.info(f"{n_run} run(s) done now ({n_failed} failed), {len(plan.finished)} "
                     f"skipped{'; interrupted' if interrupted else ''}: wrote {res.name}, "
                     f"{summ.name}")
    return StudyRun(results_csv=res, summary_csv=summ, n_runs=len(plan.cases) * len(study.seeds),
                    n_skipped=len(plan.finished), n_run=n_run, n_failed=n_failed,
                    stale=plan.stale, interrupted=interrupted)


def _bar(total: int, quiet: bool):
    """tqdm over the runs with time remaining, on a terminal unless quiet."""
    if quiet or total == 0 or not sys.stderr.isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc="navlab-batch", unit="run", file=sys.stderr,
                dynamic_ncols=True)


def _note_worker(bar, log, worker: str, setup: dict) -> None:
    """One line per Dask worker, on its first run: what its warm-up did."""
    what = {"ran": f"compiled the kernels first (navlab-warmup, {setup['warmup_s']:.1f} s)",
            "warm": f"kernels in its cache ({setup['warmup_s']:.1f} s to check)",
            "in-run": "cache not complete: its first run compiled what it needed (busy "
                      "cores: no parallel warm-up)",
            "off": "no warm-up"}.get(setup["warmup"], f"warm-up {setup['warmup']}")
    _note(bar, log, f"worker {worker}: {what}", warning=setup["warmup"].startswith("failed"))


def _note(bar, log, text: str, warning: bool = True) -> None:
    if bar is not None:
        bar.clear()
    (log.warning if warning else log.info)(text)
    if bar is not None:
        bar.refresh()


def _write_tables(plan: Plan) -> tuple[Path, Path]:
    """Both CSV files from the finished runs' records (the current cases and seeds, and only
    records of the current settings: a stale run not yet redone counts as not finished)."""
    study = plan.study
    records = {}
    for case in plan.cases:
        for seed in study.seeds:
            rec = read_result(study.base / RUNS_DIR / case.case_id / str(seed))
            if rec is not None and rec.get("fingerprint") == plan.fingerprints[(case.case_id,
                                                                                seed)]:
                records[(case.case_id, seed)] = rec
    varied, windows = study.varied_names, study.windows
    rows = results_rows(plan.cases, study.seeds, records, windows)
    meas = measurements_of(rows)
    res = write_csv(study.base / RESULTS_FILE, result_columns(varied, windows, meas), rows)
    summ = write_csv(study.base / SUMMARY_FILE, summary_columns(varied, windows, meas),
                     summary_rows(plan.cases, rows, windows, meas))
    return res, summ
