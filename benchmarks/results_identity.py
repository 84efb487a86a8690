"""Bit-identity check of a change to the compiled kernels: navlab-demo's results, and the
estimator with the IMU scale-factor/misalignment blocks and with the DVL calibration blocks.

``save OUT.npz`` runs, in a scratch folder, navlab-demo (simulator, estimator with smoothing,
export) and then the estimator twice more on copies of its working directory: once with
``estimate_IMU_scale_factors = 1`` and ``estimate_IMU_misalignment = 1``, once with
``estimate_DVL_sf = 1``, ``estimate_DVL_misalignment = 1`` and ``estimate_DVL_lever_arm = 1``;
it stores every array of every ``data/results/`` store of the three runs.  ``compare OUT.npz``
does the same runs and says, for every array, whether it is bit-identical
(``numpy.array_equal`` on the bytes, NaN patterns included) to the saved one; exit code 1 if
any differs or is missing.

Usage: ``PYTHONPATH=. python benchmarks/results_identity.py save|compare FILE.npz``.
"""

from __future__ import annotations

import re
import shutil
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

CASES = {
    "imu": {"estimate_IMU_scale_factors": 1, "estimate_IMU_misalignment": 1},
    "dvl": {"estimate_DVL_sf": 1, "estimate_DVL_misalignment": 1, "estimate_DVL_lever_arm": 1},
}


def _set_keys(ini: Path, keys: dict) -> None:
    text = ini.read_text()
    for k, v in keys.items():
        text, n = re.subn(rf"(?m)^({re.escape(k)}\s*=\s*)\S+", rf"\g<1>{v}", text)
        if n != 1:
            raise SystemExit(f"{ini}: key {k} found {n} times")
    ini.write_text(text)


def _arrays(wd: Path, prefix: str) -> dict:
    from navlab.core.results import load_results
    out = {}
    for store in ("sim", "est"):
        res = load_results(wd, store)
        for name in res:
            out[f"{prefix}/{store}/{name}"] = np.array(res[name])
    return out


def run_all(scratch: Path) -> dict:
    from navlab.demo import run_demo
    from navlab.estimator.run import run_estimator
    wd = scratch / "demo"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_demo(wd, quiet=True)
        out = _arrays(wd, "demo")
        for case, keys in CASES.items():
            cw = scratch / case
            shutil.copytree(wd, cw)
            _set_keys(cw / "estimator.ini", keys)
            run_estimator(cw, quiet=True, plot=False)
            out.update(_arrays(cw, case))
    return out


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    if a.dtype.kind in "fc":
        return np.array_equal(a.view(np.uint8), b.view(np.uint8))
    return np.array_equal(a, b)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2 or argv[0] not in ("save", "compare"):
        print(__doc__)
        return 2
    mode, path = argv
    with tempfile.TemporaryDirectory(prefix="results-identity-") as tmp:
        arrays = run_all(Path(tmp))
    if mode == "save":
        np.savez(path, **arrays)
        print(f"saved {len(arrays)} arrays to {path}")
        return 0
    ref = dict(np.load(path))
    bad = [k for k in ref if k not in arrays or not _same(np.ascontiguousarray(ref[k]),
                                                          np.ascontiguousarray(arrays[k]))]
    extra = sorted(set(arrays) - set(ref))
    for k in bad:
        print(f"DIFFERS or missing: {k}")
    for k in extra:
        print(f"new (not in the reference): {k}")
    print(f"{len(ref) - len(bad)} of {len(ref)} arrays bit-identical"
          f"{'' if not extra else f'; {len(extra)} new'}")
    return 1 if bad or extra else 0


if __name__ == "__main__":
    sys.exit(main())
