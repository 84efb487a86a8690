"""One run of a study (a case and a seed), as executed by a worker: local process, pool process
or Dask worker (docs/batch.md).

:func:`run_task` builds the run's working directory in a hidden staging folder, simulates,
estimates (``run_simulator`` / ``run_estimator`` with ``plot=False``), scores, tidies what the
study does not keep, writes ``batch_result.json`` and then puts the whole folder in place with
one rename: a run counts as finished only when its folder (with that file) is there.  With a
scratch folder the run is built there and what it keeps is copied into place; without a
shared file system (``run_dir`` None) it is built in a temporary directory and sent back as a
tar archive, which the client puts in place the same way.

This module imports nothing heavy at the top, so a pool process can set single-threaded BLAS
and numba (:func:`init_worker`) before numpy is loaded.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import socket
import tarfile
import time
import traceback
import uuid
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["RunTask", "run_task", "init_worker", "SINGLE_THREAD_ENV", "RESULT_FILE", "LOG_FILE",
           "put_in_place", "copy_in_place", "unpack_in_place", "read_result"]

RESULT_FILE = "batch_result.json"
LOG_FILE = "batch_log.txt"
#: environment of a worker process: one BLAS/OpenMP/numba thread (the workers are the
#: parallelism; more threads per worker only compete for the same cores)
SINGLE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                     "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
PARTIAL = ".partial-"


@dataclass
class RunTask:
    """Everything a worker needs for one run (picklable; no path on the client is read).

    case_id, seed: the run; settings: {(file, key): value} of the case; values: {FILE:KEY:
    value} of the varied keys; inputs: {file name: bytes} of the base working directory;
    fingerprint: what the finished run is checked against on a re-run; options: study keys
    (keep, initial_error, estimate, windows); run_dir: the final folder on a shared file system,
    or None to return the folder as an archive; scratch: a folder of the worker's own (e.g. a
    tmpfs) to build the run in, the kept files then copied to run_dir (None: build next to
    run_dir)."""

    case_id: str
    seed: int
    settings: dict
    values: dict
    inputs: dict
    fingerprint: str
    options: dict
    run_dir: str | None = None
    input_hashes: dict = field(default_factory=dict)
    scratch: str | None = None


def init_worker() -> None:
    """Pool-process initialiser: single-threaded BLAS, OpenMP and numba (before numpy loads)."""
    for k, v in SINGLE_THREAD_ENV.items():
        os.environ.setdefault(k, v)


def _one_line(exc: BaseException, stage: Path) -> str:
    from navlab.core.errors import NavlabError
    text = str(exc) if isinstance(exc, NavlabError) else f"{type(exc).__name__}: {exc}"
    text = text.replace(str(stage) + os.sep, "").replace(str(stage), ".")
    return " ".join(text.split())[:500] or type(exc).__name__


def _execute(stage: Path, task: RunTask, log) -> tuple[dict, dict]:
    """Simulate, estimate and score in ``stage``: (metrics row, timing of the phases [s])."""
    from navlab.batch.rundir import write_inputs
    from navlab.sensors.instances import workdir_sensors
    timing = {}
    t0 = time.perf_counter()
    write_inputs(stage, task.inputs)
    with workdir_sensors(stage):          # the further sensors of the base's sensors.ini
        return _execute_in(stage, task, log, timing, t0)


def _execute_in(stage: Path, task: RunTask, log, timing: dict, t0: float) -> tuple[dict, dict]:
    """:func:`_execute` after the inputs are written, with the run's sensors registered."""
    from navlab.batch.metrics import consistency_columns, run_errors, score, window_name
    from navlab.batch.rundir import apply_settings, draw_initial_error, tidy_run
    from navlab.core.lineage import check_lineage
    from navlab.estimator.run import run_estimator
    from navlab.simulator.run import run_simulator
    settings = dict(task.settings)
    settings[("simulator.ini", "random_seed")] = int(task.seed)
    settings[("simulator.ini", "save_sim_data_to_files")] = 1
    apply_settings(stage, settings)
    for (f, k), v in sorted(settings.items()):
        log.write(f"set {f}:{k} = {v}\n")
    timing["setup_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_simulator(stage, quiet=True, plot=False)
    timing["sim_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if task.options["initial_error"] == "drawn":
        dx0 = draw_initial_error(stage, task.seed)
        log.write("initial error drawn (dp_L m, dv_L m/s, eps_L rad): "
                  + " ".join(f"{x:.6g}" for x in dx0) + "\n")
    run_estimator(stage, quiet=True, plot=False)
    timing["est_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    check_lineage(stage, "est")          # the estimate scored belongs to this run's simulation
    err = run_errors(stage, "smooth" if task.options["estimate"] == "smooth" else "KF_u")
    row = score(err)
    row.update(consistency_columns(stage))
    for w in task.options["windows"]:
        row.update({window_name(k, w): v for k, v in score(err, tuple(w)).items()})
    timing["metrics_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    tidy_run(stage, task.options["keep"])
    timing["tidy_s"] = time.perf_counter() - t0
    return row, timing


def run_task(task: RunTask) -> dict:
    """Run one case and seed (module docstring).  Returns the result record (what
    ``batch_result.json`` holds) and, without a shared file system, ``archive`` (bytes of the
    run folder as tar.gz).  A failure of the run is recorded (``status = "error: ..."``, the
    traceback in the run's batch_log.txt), never raised; KeyboardInterrupt is raised."""
    import warnings
    from navlab.batch.scratch import make_root
    t_start = time.perf_counter()
    final = None if task.run_dir is None else Path(task.run_dir)
    if final is None or task.scratch is not None:
        tmp_root = make_root(task.scratch)
        stage = tmp_root / str(task.seed)
    else:
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp_root = None
        stage = final.parent / f".{final.name}{PARTIAL}{uuid.uuid4().hex[:10]}"
    stage.mkdir(parents=True)
    record = {"case": task.case_id, "seed": int(task.seed), "values": task.values,
              "fingerprint": task.fingerprint, "inputs": task.input_hashes,
              "options": task.options, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        with open(stage / LOG_FILE, "w", encoding="utf-8") as log, \
                contextlib.redirect_stdout(io.StringIO()) as out, \
                contextlib.redirect_stderr(io.StringIO()) as errout, \
                warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            log.write(f"navlab-batch run {task.case_id} seed {task.seed}\n")
            try:
                row, timing = _execute(stage, task, log)
                record.update(status="ok", metrics=row, timing=timing)
            except KeyboardInterrupt:
                raise
            except Exception as exc:          # noqa: BLE001 - any failure of a run is recorded
                record.update(status="error: " + _one_line(exc, stage), metrics={}, timing={})
                log.write("".join(traceback.format_exception(exc)))
            for w in caught:
                log.write(f"warning: {w.message}\n")
            for name, buf in (("stdout", out), ("stderr", errout)):
                if buf.getvalue():
                    log.write(f"--- {name}\n{buf.getvalue()}")
            record["wall_s"] = time.perf_counter() - t_start
            log.write(f"status: {record['status']}\nwall time {record['wall_s']:.3f} s\n")
        _write_json(stage / RESULT_FILE, record)
        if tmp_root is None:
            put_in_place(stage, final)
            return record
        if final is not None:                  # built in scratch: copy what is kept
            copy_in_place(stage, final)
            return record
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w:gz", compresslevel=1) as tar:
            tar.add(stage, arcname=".")
        record["archive"] = buf.getvalue()
        return record
    except BaseException:
        if tmp_root is None:
            shutil.rmtree(stage, ignore_errors=True)
        raise
    finally:
        if tmp_root is not None:
            shutil.rmtree(tmp_root, ignore_errors=True)


def _write_json(path: Path, obj: dict) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=1, allow_nan=True)
        fh.flush()
        os.fsync(fh.fileno())


def put_in_place(stage: Path, final: Path) -> None:
    """Replace ``final`` by the finished folder ``stage`` (same parent): the old folder is
    removed, then ``stage`` renamed (a crash between the two leaves no finished run there)."""
    if final.exists():
        old = final.parent / f".{final.name}.old-{uuid.uuid4().hex[:10]}"
        os.rename(final, old)
        shutil.rmtree(old, ignore_errors=True)
    os.rename(stage, final)


def copy_in_place(stage: Path, final: Path) -> None:
    """A run built in a scratch folder: copy it next to ``final`` and put it in place."""
    final.parent.mkdir(parents=True, exist_ok=True)
    part = final.parent / f".{final.name}{PARTIAL}{uuid.uuid4().hex[:10]}"
    try:
        shutil.copytree(stage, part)
        put_in_place(part, final)
    except BaseException:
        shutil.rmtree(part, ignore_errors=True)
        raise


def unpack_in_place(archive: bytes, final: Path) -> None:
    """Without a shared file system: unpack a worker's run archive next to ``final`` and put
    it in place (:func:`put_in_place`)."""
    final.parent.mkdir(parents=True, exist_ok=True)
    stage = final.parent / f".{final.name}{PARTIAL}{uuid.uuid4().hex[:10]}"
    stage.mkdir()
    try:
        with tarfile.open(fileobj=io.BytesIO(archive), mode="r:gz") as tar:
            tar.extractall(stage, filter="data")
        put_in_place(stage, final)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def read_result(run_dir: Path) -> dict | None:
    """The record of a finished run in ``run_dir``, or None (not finished, or unreadable)."""
    try:
        with open(Path(run_dir) / RESULT_FILE, encoding="utf-8") as fh:
            rec = json.load(fh)
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) and "status" in rec else None
