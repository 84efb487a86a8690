"""The working directory of one run of a study: its input files, the case's ini values, the
drawn initial error, and what is kept when it is finished (docs/batch.md)."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from navlab.core.errors import ConfigError
from navlab.core.ini import format_value, read_ini
from navlab.core.workdir import DATA_DIR, find_file_ci

__all__ = ["base_inputs", "input_hashes", "write_inputs", "set_ini_values", "apply_settings",
           "draw_initial_error", "tidy_run", "INPUT_NAMES", "INPUT_ENDINGS", "DRAWN_KEYS"]

#: the files of a base working directory that every run gets (the study file excepted):
#: ini files, the trajectory, and the text inputs of the simulator and the estimator
#: (quality and quality-interval files, desired time vectors, ZUPT intervals, initial P)
INPUT_NAMES = ("trajrate.py", "trajrate.m", "zupt_intervals.txt", "initial_p_kf_u.txt")
INPUT_ENDINGS = (".ini", "_quality.txt", "_quality_intervals.txt", "_tv_desired.txt")
#: estimator.ini keys written by ``initial_error = drawn``
DRAWN_KEYS = ("Latitude_deg", "Longitude_deg", "Wander_azimuth_deg", "z", "roll_deg",
              "pitch_deg", "yaw_deg", "v_EB_B_x", "v_EB_B_y", "v_EB_B_z")
#: seed-sequence entropy of the drawn initial error (besides the run's seed)
_DRAW_STREAM = 14


def base_inputs(base: Path, study_file: Path) -> dict[str, bytes]:
    """{file name: bytes} of the base working directory's input files: the ini files, the
    trajectory (trajrate.py, Trajrate.m) and the text inputs (``*_quality.txt``,
    ``*_quality_intervals.txt``, ``*_tv_desired.txt``, ZUPT_intervals.txt,
    initial_P_KF_u.txt) and the sensors' own input files (``input_files``: LBL_transponders.txt)
    at its top level (names in any case); not the study file, nothing
    else (notes, logs, CSV files do not make a study stale)."""
    from navlab.sensors import registry
    names = set(INPUT_NAMES) | {f.lower() for s in registry.aiding_sensors()
                                for f in s.input_files}
    out = {}
    for p in sorted(Path(base).iterdir()):
        low = p.name.lower()
        if p.is_file() and p.name != study_file.name and (
                low in names or low.endswith(INPUT_ENDINGS)):
            out[p.name] = p.read_bytes()
    return out


def input_hashes(inputs: dict[str, bytes]) -> dict[str, str]:
    """{file name: SHA-256} of the base inputs (what a finished run remembers)."""
    return {n: hashlib.sha256(b).hexdigest() for n, b in sorted(inputs.items())}


def write_inputs(run_dir: Path, inputs: dict[str, bytes]) -> None:
    """Write the base inputs into ``run_dir`` (made if missing) and make its ``data/``."""
    run_dir.mkdir(parents=True, exist_ok=True)
    for name, data in inputs.items():
        (run_dir / name).write_bytes(data)
    (run_dir / DATA_DIR).mkdir(exist_ok=True)


def set_ini_values(path: Path, values: dict[str, Any], note: str = "navlab-batch") -> None:
    """Replace the value text of each key in the ini file ``path`` (layout and comments kept);
    a key the file does not have is appended with a comment naming ``note``."""
    ini = read_ini(path)
    lines = path.read_text(encoding="utf-8", errors="surrogateescape").split("\n")
    tail = []
    for key, value in values.items():
        text = format_value(value)
        entry = ini.entries.get(key)
        if entry is None:
            tail.append(f"{key} = {text}   % set by {note}")
            continue
        line = lines[entry.line - 1]
        eq = line.index("=")
        at = line.index(entry.raw, eq + 1)
        lines[entry.line - 1] = line[:at] + text + line[at + len(entry.raw):]
    if tail:
        if lines and lines[-1] == "":
            lines.pop()
        lines += tail + [""]
    path.write_text("\n".join(lines), encoding="utf-8", errors="surrogateescape")


def apply_settings(run_dir: Path, settings: dict) -> None:
    """Write ``settings`` ({(file, key): value}) into the run's ini files."""
    by_file: dict[str, dict] = {}
    for (fname, key), value in settings.items():
        by_file.setdefault(fname, {})[key] = value
    for fname, values in by_file.items():
        path = find_file_ci(run_dir, fname)
        if path is None:
            raise ConfigError(f"the base working directory has no {fname}", file=fname)
        set_ini_values(path, values)


def draw_initial_error(run_dir: Path, seed: int) -> np.ndarray:
    """``initial_error = drawn``: the estimator's initial state (estimator.ini) becomes the
    simulator's truth at the estimation start time minus an error dx0 drawn from the navigation
    block of the initial covariance the estimator will use (``computed = true - dx0`` with the
    estimator's feedback operator); the draw is seeded by ``seed`` alone, so every case of a
    seed gets the same error.  Returns dx0 (9,) (dp_L m, dv_L m/s, eps_L rad).

    The drawn error is independent of the sensor errors, so cov_matrix.ini must not claim that
    a sensor gave the initial value (``<sensor>_was_used_for_init = 1``): ConfigError."""
    from navlab.core.config import load_config
    from navlab.sensors.configs import CovMatrixConfig
    from navlab.estimator import naveq
    from navlab.estimator.covariance import make_and_save_cov_matrix
    from navlab.estimator.inputs import initial_covariance, read_inputs
    from navlab.core.errorstate import N_NAV, apply_error_jit
    from navlab.core.results import load_results
    inp = read_inputs(run_dir)
    cov = load_config(CovMatrixConfig, run_dir)
    if inp.cfg.initial_P_KF_from_file and inp.cfg.auto_create_cov_matrix:
        used = [s for s in inp.layout.sensors if getattr(cov, f"{s}_was_used_for_init") == 1]
        if used:
            raise cov.error(f"{used[0]}_was_used_for_init",
                            "initial_error = drawn draws the initial error independently of the "
                            f"sensors: set {', '.join(f'{s}_was_used_for_init' for s in used)} "
                            "= 0")
    if inp.cfg.initial_P_KF_from_file and inp.cfg.auto_create_cov_matrix:
        make_and_save_cov_matrix(run_dir)           # as navlab-est does before it reads P0
    P0, _ = initial_covariance(run_dir, inp)
    sim = load_results(run_dir, "sim")
    t = np.asarray(sim["t"])
    k = int(np.argmin(np.abs(t - inp.t_start)))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _DRAW_STREAM]))
    Pn = P0[:N_NAV, :N_NAV]
    w, V = np.linalg.eigh(0.5 * (Pn + Pn.T))       # P0 may be singular (a std of 0)
    dx0 = V @ (np.sqrt(np.clip(w, 0.0, None)) * rng.standard_normal(N_NAV))
    R_EL = np.array(sim["R_EL"][k])
    z = np.array([float(sim["z"][k])])
    R_LB = np.array(sim["R_LB"][k])
    v_L = np.array(sim["v_EB_L"][k])
    apply_error_jit(R_EL, z, R_LB, v_L, np.concatenate([-dx0, np.zeros(inp.layout.n - N_NAV)]))
    o = naveq.nav_outputs(R_EL[None], z, R_LB[None], v_L[None])
    deg = np.degrees
    v = np.asarray(o["v_EB_B"])[0]
    values = dict(zip(DRAWN_KEYS, (deg(o["lat"][0]), deg(o["long"][0]),
                                   deg(o["wander_azimuth"][0]), o["z"][0], deg(o["roll"][0]),
                                   deg(o["pitch"][0]), deg(o["yaw"][0]), v[0], v[1], v[2])))
    set_ini_values(find_file_ci(run_dir, "estimator.ini"),
                   {k: float(x) for k, x in values.items()}, note="initial_error = drawn")
    return dx0


def tidy_run(run_dir: Path, keep: str) -> None:
    """Delete what a finished run does not keep: ``results`` the measurement and truth text
    files in data/ and their read cache (the results stores, start_time.txt, sim_ini_used/ and the run marker
    navlab_run.json stay); ``figures``
    and ``none`` all of data/ (``figures`` after saving every figure into figures/); ``all``
    nothing."""
    from navlab.core import datafiles, textcache
    from navlab.sensors import files as sensor_files, registry
    data = run_dir / DATA_DIR
    if keep == "all" or not data.is_dir():
        return
    if keep == "figures":
        from navlab.plot.menu import run_plot
        run_plot(run_dir, save=run_dir / "figures", all_figures=True, jobs=1)  # 1 run a core
    if keep in ("figures", "none"):
        shutil.rmtree(data)
        return
    names = set(datafiles.TRUTH_FILES)
    for sensor in registry.sensor_names():
        names.update(sensor_files.sensor_file_names(sensor))
    for name in names:
        p = find_file_ci(data, name)
        if p is not None:
            p.unlink()
    textcache.remove(data)                     # the cache of the text files just deleted
