"""Shared helpers for the navlab-batch tests: a short base working directory from the
templates, a study file, and the study CSV rows without the wall time."""

from __future__ import annotations

import re
from pathlib import Path

from navlab.batch.tables import read_csv
from navlab.templates import new_workdir

#: a DVL trade study: three noise levels, the estimator's model linked to the simulation
DVL_STUDY = """% DVL trade study (test)
vary DVL_sim.ini:std_w_DVL_x = 3e-3 1.2e-2    % white noise, x
link DVL_sim.ini:std_w_DVL_x = DVL_sim.ini:std_w_DVL_y estimator.ini:std_w_DVL_x estimator.ini:std_w_DVL_y
seeds = 2
window = 10 20
"""


def set_ini(path: Path, **values) -> None:
    """Replace ``key = value`` texts in an ini file (the key must be there)."""
    text = path.read_text()
    for key, value in values.items():
        text, n = re.subn(rf"(?m)^({re.escape(key)}\s*=\s*)\S+", rf"\g<1>{value}", text, count=1)
        assert n == 1, key
    path.write_text(text)


def base_workdir(folder: Path, stop: float = 30.0, study: str = DVL_STUDY,
                 trajrate_extra: str = "") -> Path:
    """A simulation working directory from the templates, ``stop`` seconds long, with
    ``study.ini``; ``trajrate_extra`` is prepended to trajrate.py (e.g. a sleep)."""
    new_workdir("sim", folder)
    set_ini(folder / "simulator.ini", sim_stoptime=stop)
    if trajrate_extra:
        tr = folder / "trajrate.py"
        tr.write_text(trajrate_extra + "\n" + tr.read_text())
    (folder / "study.ini").write_text(study)
    return folder


def rows_without_wall(path: Path) -> list[dict]:
    """The rows of a study CSV without ``wall_s`` (which differs between runs)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in read_csv(path)]
