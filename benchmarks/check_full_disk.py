"""Issue 23 by hand, on a real small tmpfs and a real immutable folder (needs root and ``mount``;
the tests inject the same errors by patching, tests/test_reliability_space.py):

    sudo python benchmarks/check_full_disk.py [--size 3m]

1. navlab-sim fills most of a 3 MB tmpfs; a second navlab-sim is refused by its estimate;
2. with the estimate switched off it hits ENOSPC while writing: one line, exit 2;
3. navlab-est with little space left: one line, exit 2;
4. ``chattr +i data`` in a folder on the root disk: navlab-sim refused (EPERM), one line, exit 2;
after each, ``data/`` is compared byte for byte with before.  The tmpfs is unmounted at the end.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
_RUN = ("import sys\n"
        "if sys.argv[2] == 'nocheck':\n"
        "    import navlab.simulator.size as s, navlab.estimator.size as e\n"
        "    s.check_room = e.check_room = lambda *a, **k: None\n"
        "from navlab import cli\n"
        "main = {'sim': cli.main_sim, 'est': cli.main_est}[sys.argv[1]]\n"
        "sys.argv = ['navlab-' + sys.argv[1], '-C', sys.argv[3], '-q', '--no-plot']\n"
        "sys.exit(main())\n")


def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _run(cmd: str, wd: Path, check: bool = True) -> None:
    before = _tree(wd / "data") if (wd / "data").is_dir() else {}
    env = dict(os.environ, PYTHONPATH=str(REPO), NUMBA_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-c", _RUN, cmd, "check" if check else "nocheck",
                        str(wd)], capture_output=True, text=True, env=env, timeout=600)
    errs = [ln for ln in p.stderr.splitlines() if not ln.startswith("WARNING")]
    same = (_tree(wd / "data") if (wd / "data").is_dir() else {}) == before
    print(f"navlab-{cmd}{'' if check else ' (estimate off)'}: exit {p.returncode}, "
          f"{len(errs)} stderr line(s), traceback: {'Traceback' in p.stderr}, "
          f"data/ unchanged: {same}")
    for ln in errs:
        print("   ", ln)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", default="3m")
    args = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from navlab.templates import new_workdir
    mnt = Path(tempfile.mkdtemp(prefix="navlab-tmpfs-"))
    subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={args.size}", "tmpfs", str(mnt)],
                   check=True)
    try:
        wd = mnt / "wd"
        new_workdir("sim", wd)
        print(f"tmpfs {args.size} at {mnt}")
        _run("sim", wd)                     # fits
        _run("sim", wd)                     # refused by the estimate
        _run("sim", wd, check=False)        # ENOSPC during the write
        _run("est", wd)                     # refused by the estimate
        _run("est", wd, check=False)        # ENOSPC in the store
    finally:
        subprocess.run(["umount", str(mnt)], check=False)
        os.rmdir(mnt)
    with tempfile.TemporaryDirectory(prefix="navlab-immutable-") as tmp:   # the root disk
        wd = Path(tmp) / "wd"
        new_workdir("sim", wd)
        _run("sim", wd)
        subprocess.run(["chattr", "+i", str(wd / "data")], check=True)
        try:
            print("chattr +i data:")
            _run("sim", wd)                 # EPERM on the swap
        finally:
            subprocess.run(["chattr", "-i", str(wd / "data")], check=False)


if __name__ == "__main__":
    main()
