"""The legacy NavLab fixtures of tests/data/legacy/ (written by this project from the user guide,
see tests/data/legacy/README.md) and a byte-preserving ini editor for them.

* ``APPENDIX_E``: the guide's Appendix E files as printed (LF, ASCII; ``cmps_sim.ini`` with the
  two keys the guide prints; ``Trajrate_fragment.m``, the E.1.7 remnant).
* ``WORKDIR_2003``: a complete legacy working directory as a Windows user had it (the same values,
  CRLF line ends, latin-1 comments, the three compass keys the guide lost, ``Trajrate.m`` with the
  guide's constructs).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

DATA = Path(__file__).parent / "data" / "legacy"
APPENDIX_E = DATA / "appendix-e"
WORKDIR_2003 = DATA / "workdir-2003"
#: the three cmps_sim.ini keys of E.1.6 that the guide lost (values as in Estimator.ini, E.2.1)
CMPS_LOST_KEYS = {"std_w_cmps_deg": 0.01, "std_Dyaw_cmps_bias_deg": 0.9, "T_Dyaw_cmps_bias": 600.0}
SIM_FILES = ("Simulator.ini", "IMU_sim.ini", "posm_sim.ini", "depthm_sim.ini", "DVL_sim.ini",
             "cmps_sim.ini")


def legacy_workdir(dst, names=None, trajrate: str | None = None) -> Path:
    """Copy the 2003 working directory (all of it, or only the files ``names``) into ``dst``
    (created); ``trajrate``: Matlab text that replaces its Trajrate.m.  Returns ``dst``."""
    wd = Path(dst)
    wd.mkdir(parents=True, exist_ok=True)
    for f in sorted(WORKDIR_2003.iterdir()):
        if names is None or f.name in names:
            shutil.copy(f, wd / f.name)
    if trajrate is not None:
        (wd / "Trajrate.m").write_text(trajrate)
    return wd


def set_key(path, key: str, value) -> int:
    """Replace the value text of the first ``key = value`` line of an ini file, or append the
    key when it is absent; returns the line number.  Every other byte stays as it was (the
    fixtures mix CRLF and LF, latin-1 and ASCII): the file is edited as latin-1 text, which
    maps every byte to one character and back."""
    path = Path(path)
    text = path.read_bytes().decode("latin-1")
    pat = re.compile(rf"(?m)^([ \t]*{re.escape(key)}[ \t]*=[ \t]*)([^%;\s]+)")
    m = pat.search(text)
    if m is None:
        nl = "\r\n" if "\r\n" in text else "\n"
        sep = "" if text.endswith(("\n", "\r")) or not text else nl
        text += f"{sep}{key} = {value}{nl}"
        line = text.count("\n")
    else:
        text = text[:m.start(2)] + str(value) + text[m.end(2):]
        line = text.count("\n", 0, m.start()) + 1
    path.write_bytes(text.encode("latin-1"))
    return line
