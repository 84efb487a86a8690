"""LBL: acoustic slant ranges to fixed transponders (long baseline, or a single beacon).

Files (docs/data-files.md, docs/marine.md "Acoustic ranges"): ``data/LBL_tv.txt`` (times [s]),
``data/sav_twtt_LBL_m.txt`` (N, 2): transponder number, measured two-way travel time [s]; the
transponders in the working directory's ``LBL_transponders.txt`` (one line per transponder:
number, latitude [deg], longitude [deg], depth [m]; ``%`` starts a comment), named by the key
``LBL_transponder_file`` of estimator.ini (and of LBL_sim.ini for the simulator's truth).  Each
event is one range to one transponder (``dim`` 1); several transponders are one sensor.

The slant range is ``rho_m = c (t_m - t_d) / 2`` (``c`` = ``LBL_sound_speed_mps``, ``t_d`` =
``LBL_turnaround_delay_s``), converted when the file is read (:meth:`Lbl.read_values`), which
also looks the transponder up: the model reads ``val = [p_ET_E (3) [m], rho_m [m]]``, the
transponder's Earth-fixed position (WGS-84, exact) and the range.

Model: ``rho = |p_EB_E + R_EL R_LB l_B - p_ET_E|`` (``l_B`` the transducer's lever arm
``LBL_lever_arm_x/y/z`` in B [m]), ``z = rho_m - rho - b`` with the range bias ``b`` (1 state, a
first-order Markov process); with ``u`` the unit line-of-sight vector from the transponder in
L: ``H[dp] = u^T``, ``H[eps] = (l_L x u)^T`` (``l_L = R_LB l_B``), ``H[b] = 1``
(navlab.core.errorstate: ``p_true = p_c + R_EL dp``, ``R_EB,true = R_EL exp([eps]x) R_LE R_EB``).
The white-noise std grows with the range: ``std = std_w_LBL_m + std_w_LBL_rel rho_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from navlab.core.config.base import IniConfig, Section, assemble_config, key_fields
from navlab.core.config.simulator import rate_keys
from navlab.core.datafiles import Limit
from navlab.core.errors import ConfigError, DataFileError
from navlab.core.errorstate import I_DP, I_EPS
from navlab.core.earth import WGS84_A, WGS84_F
from navlab.sensors.base import AidingSensor, BiasFigures, BiasModel, SimPlan
from navlab.sensors.context import NAV_R_EL, NAV_R_LB, NAV_Z

__all__ = ["Transponders", "read_transponders", "load_transponders", "LblSimConfig", "Lbl",
           "LBL", "p_EB_E_jit", "slant_range"]

TRANSPONDER_FILE = "LBL_transponders.txt"
#: the longest two-way travel time accepted [s] (a range of 30 km at 1500 m/s)
MAX_TWTT_S = 40.0

_SW = Section("LBL white range noise (w_LBL): std = std_w_LBL_m + std_w_LBL_rel * range")
_SB = Section("LBL range bias (Drho_LBL_bias), first-order Markov")
_SA = Section("LBL acoustics and geometry")
_SS = Section("LBL simulation: coverage, dropouts, wild points")
_LBL_tv, _LBL_h = rate_keys("LBL", 1)


# ---- transponders ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Transponders:
    """The fixed transponders of a working directory: ``number`` (M,) int, ``lat``/``lon`` (M,)
    [rad], ``depth`` (M,) [m, positive down], ``p_E`` (M, 3) Earth-fixed position [m] (WGS-84),
    ``line`` (M,) the line of each in ``path``."""

    number: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    depth: np.ndarray
    p_E: np.ndarray
    line: np.ndarray
    path: Path

    def index(self, numbers, path=None) -> np.ndarray:
        """Row of each transponder number in ``numbers`` (N,); DataFileError naming ``path``
        and the line (row + 1) of the first unknown or non-integer number."""
        numbers = np.asarray(numbers, float).reshape(-1)
        order = np.argsort(self.number)
        srt = self.number[order]
        pos = np.clip(np.searchsorted(srt, numbers), 0, len(srt) - 1)
        bad = np.flatnonzero((srt[pos] != numbers) | (numbers != np.round(numbers)))
        if bad.size:
            k = int(bad[0])
            raise DataFileError(f"transponder number {numbers[k]:.6g} in row {k + 1} is not in "
                                f"{self.path.name} (known: {', '.join(str(n) for n in srt)})",
                                file=path, line=k + 1)
        return order[pos]


def read_transponders(path) -> Transponders:
    """The transponder file ``path`` (module docstring): ``number lat_deg lon_deg depth_m`` per
    line, ``%`` comments, blank lines allowed.

    Parameters
    ----------
    path : str or Path
        The file (``LBL_transponders.txt``).

    Returns
    -------
    Transponders
        Numbers, latitude and longitude [rad], depth [m], Earth-fixed positions [m].

    Raises
    ------
    navlab.core.errors.DataFileError
        A line without four numbers, a number that is not a positive integer or appears twice,
        a latitude outside [-90, 90] deg, a longitude outside [-360, 360] deg, a depth outside
        [-1e4, 1.2e4] m, a file that is not text, or no transponder at all (file:line).
    """
    from navlab.core.ini import decode_ini_bytes
    from navlab.core.nvector import lat_long2n_E, n_EB_E2p_EB_E
    path = Path(path)
    text, _ = decode_ini_bytes(path.read_bytes(), path)
    rows, lines, seen = [], [], {}
    for ln, raw in enumerate(text.splitlines(), start=1):
        body = raw.split("%", 1)[0].strip()
        if not body:
            continue
        vals = _numbers(body.replace(",", " ").split(), path, ln)
        _check_transponder(vals, path, ln, seen)
        rows.append(vals)
        lines.append(ln)
    if not rows:
        raise DataFileError("no transponder: one line per transponder is needed (number, "
                            "latitude [deg], longitude [deg], depth [m])", file=path)
    a = np.array(rows, float)
    lat, lon = np.radians(a[:, 1]), np.radians(a[:, 2])
    p_E = np.asarray(n_EB_E2p_EB_E(lat_long2n_E(lat, lon), a[:, 3]), float).reshape(-1, 3)
    return Transponders(a[:, 0].astype(np.int64), lat, lon, a[:, 3].copy(), p_E,
                        np.array(lines, np.int64), path)


def _numbers(fields, path, ln) -> list:
    if len(fields) != 4:
        raise DataFileError(f"{len(fields)} values where 4 are needed (number, latitude [deg], "
                            "longitude [deg], depth [m])", file=path, line=ln)
    out = []
    for f, what in zip(fields, ("transponder number", "latitude", "longitude", "depth")):
        try:
            x = float(f)
        except ValueError:
            raise DataFileError(f"{what} {f!r} is not a number", file=path, line=ln) from None
        if not math.isfinite(x):
            raise DataFileError(f"{what} {f!r} is not finite", file=path, line=ln)
        out.append(x)
    return out


def _check_transponder(v, path, ln, seen) -> None:
    num, lat, lon, depth = v
    if num < 1 or num != round(num) or num > 2 ** 31:
        raise DataFileError(f"transponder number {num:g} must be a positive integer", file=path,
                            line=ln)
    if int(num) in seen:
        raise DataFileError(f"transponder {int(num)} given twice (also on line "
                            f"{seen[int(num)]})", file=path, line=ln)
    seen[int(num)] = ln
    if not -90.0 <= lat <= 90.0:
        raise DataFileError(f"latitude {lat:g} deg outside [-90, 90]", file=path, line=ln)
    if not -360.0 <= lon <= 360.0:
        raise DataFileError(f"longitude {lon:g} deg outside [-360, 360]", file=path, line=ln)
    if not -1.0e4 <= depth <= 1.2e4:
        raise DataFileError(f"depth {depth:g} m outside [-10000, 12000]", file=path, line=ln)


def load_transponders(workdir, cfg, key: str = "LBL_transponder_file") -> Transponders:
    """The transponders of a working directory.

    Parameters
    ----------
    workdir : str or Path
        The working directory.
    cfg : IniConfig
        estimator.ini's LBL keys or LBL_sim.ini (``cfg.<key>`` names the file, relative to the
        working directory, any case, or absolute).
    key : str
        The key naming the file.

    Returns
    -------
    Transponders
        As :func:`read_transponders`.

    Raises
    ------
    navlab.core.errors.ConfigError
        The file is missing (located at the key).
    navlab.core.errors.DataFileError
        A damaged line (:func:`read_transponders`).
    """
    from navlab.core.workdir import find_file_ci
    name = str(getattr(cfg, key))
    p = Path(name)
    path = p if p.is_absolute() else find_file_ci(workdir, name)
    if path is None or not Path(path).is_file():
        raise cfg.error(key, f"transponder file {name} not found in {workdir} (one line per "
                        "transponder: number, latitude [deg], longitude [deg], depth [m])")
    return read_transponders(path)


# ---- geometry (compiled) -------------------------------------------------------------------
@numba.njit(cache=True)
def p_EB_E_jit(R_EL, z, out):
    """Earth-fixed position of the origin of L (Gade 2010 eq. 22, WGS-84; the compiled
    :func:`navlab.core.nvector.n_EB_E2p_EB_E`).

    Parameters
    ----------
    R_EL : (3, 3) ndarray
        Rotation matrix from L to E [-]; the n-vector is ``-R_EL[:, 2]``.
    z : float
        Depth [m] (positive down).
    out : (3,) ndarray
        Output, overwritten.

    Returns
    -------
    p_EB_E : (3,) ndarray
        ``out``: the position relative to the Earth's centre, in E [m].
    """
    b = WGS84_A * (1.0 - WGS84_F)
    s2 = 1.0 / ((1.0 - WGS84_F) * (1.0 - WGS84_F))
    nx, ny, nz = -R_EL[0, 2], -R_EL[1, 2], -R_EL[2, 2]
    den = math.sqrt(nx * nx + (ny * ny + nz * nz) * s2)
    out[0] = b / den * nx - nx * z
    out[1] = b / den * ny * s2 - ny * z
    out[2] = b / den * nz * s2 - nz * z
    return out


@numba.njit(cache=True)
def slant_range(R_EL, z, R_LB, l_B, p_T, u_L):
    """Slant range from a transponder to the transducer, and its direction.

    Parameters
    ----------
    R_EL : (3, 3) ndarray
        Rotation matrix from L to E [-].
    z : float
        Depth of the IMU (B's origin) [m].
    R_LB : (3, 3) ndarray
        Rotation matrix from B to L [-].
    l_B : (3,) ndarray
        The transducer's lever arm from the IMU, in B [m].
    p_T : (3,) ndarray
        The transponder's Earth-fixed position, in E [m].
    u_L : (3,) ndarray
        Output: the unit vector from the transponder to the transducer, in L (zeros at zero
        range).

    Returns
    -------
    rho : float
        ``|p_EB_E + R_EL R_LB l_B - p_T|`` [m].
    """
    p = np.empty(3)
    p_EB_E_jit(R_EL, z, p)
    l_L = np.zeros(3)
    for i in range(3):
        for j in range(3):
            l_L[i] += R_LB[i, j] * l_B[j]
    d = np.zeros(3)
    for i in range(3):
        d[i] = p[i] - p_T[i]
        for j in range(3):
            d[i] += R_EL[i, j] * l_L[j]
    rho = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    for i in range(3):
        u_L[i] = 0.0
        if rho > 0.0:
            for j in range(3):
                u_L[i] += R_EL[j, i] * d[j] / rho
    return rho


def _model(ctx, val, sw, par, offs, b, zv, H, R, r0):
    """LBL range model (module docstring): 1 row, none within 1 mm of the transponder."""
    R_EL = ctx[NAV_R_EL:NAV_R_EL + 9].reshape((3, 3))
    R_LB = ctx[NAV_R_LB:NAV_R_LB + 9].reshape((3, 3))
    l_B = par[1:4]
    u = np.zeros(3)
    rho = slant_range(R_EL, ctx[NAV_Z], R_LB, l_B, val[0:3], u)
    if rho < 1e-3:
        return 0
    ob = offs[0]            # the range bias block (the sensor's own block)
    s = sw[0] + par[0] * abs(val[3])
    R[r0, r0] = s * s
    l_L = np.zeros(3)
    for i in range(3):
        for j in range(3):
            l_L[i] += R_LB[i, j] * l_B[j]
    for i in range(3):
        H[r0, I_DP + i] = u[i]
    H[r0, I_EPS + 0] = l_L[1] * u[2] - l_L[2] * u[1]
    H[r0, I_EPS + 1] = l_L[2] * u[0] - l_L[0] * u[2]
    H[r0, I_EPS + 2] = l_L[0] * u[1] - l_L[1] * u[0]
    zv[r0] = val[3] - rho
    if ob >= 0:
        H[r0, ob] = 1.0
        zv[r0] -= b[ob]
    return 1


# ---- ini files -------------------------------------------------------------------------------
def _acoustic_keys(Sec) -> dict:
    """estimator.ini's acoustic keys (LBL_sim.ini has the same names for the truth)."""
    return dict(
        LBL_sound_speed_mps=Sec.key("m/s", "mean sound speed along the ray paths",
                                    "positive", default=1500.0, ext=True),
        LBL_turnaround_delay_s=Sec.key("s", "transponder turn-around delay (subtracted "
                                       "from the two-way travel time)", "nonneg", default=0.0,
                                       ext=True),
        LBL_lever_arm_x=Sec.key("m", "transducer position relative to the IMU, B x",
                                default=0.0, ext=True),
        LBL_lever_arm_y=Sec.key("m", "transducer position, B y", default=0.0, ext=True),
        LBL_lever_arm_z=Sec.key("m", "transducer position, B z", default=0.0, ext=True),
        LBL_transponder_file=Sec.key("-", "transponder positions (number, latitude [deg], "
                                     "longitude [deg], depth [m] per line), relative to the "
                                     "working directory", "path", default=TRANSPONDER_FILE,
                                     ext=True),
    )


@dataclass(kw_only=True)
class LblSimConfig(IniConfig):
    """``LBL_sim.ini``: acoustic range rate, error model, coverage, dropouts and wild points."""

    FILENAME = "LBL_sim.ini"
    DESCRIPTION = ("LBL acoustic range simulation parameters, read by navlab-sim (navlab "
                   "extension).")

    LBL_tv_from_file: int = _LBL_tv
    h_LBL: float = _LBL_h
    std_w_LBL_m: float = _SW.key("m", "white range noise std, constant part", "std",
                                 default=0.1, ext=True)
    std_w_LBL_rel: float = _SW.key("-", "white range noise std per metre of range", "std",
                                   default=2e-4, ext=True)
    std_Drho_LBL_bias: float = _SB.key("m", "range bias std", "std", default=0.05, ext=True)
    T_Drho_LBL_bias: float = _SB.key("s", "range bias time constant", "T", default=600.0,
                                     ext=True)
    std_Drho_LBL_const: float = _SB.key("m", "random constant range error std", "std",
                                        default=0.0, ext=True)
    LBL_sound_speed_mps: float = _SA.key("m/s", "true mean sound speed along the ray paths",
                                         "positive", default=1500.0, ext=True)
    LBL_turnaround_delay_s: float = _SA.key("s", "true transponder turn-around delay", "nonneg",
                                            default=0.0, ext=True)
    LBL_lever_arm_x: float = _SA.key("m", "true transducer position relative to the IMU, B x",
                                     default=0.0, ext=True)
    LBL_lever_arm_y: float = _SA.key("m", "true transducer position, B y", default=0.0, ext=True)
    LBL_lever_arm_z: float = _SA.key("m", "true transducer position, B z", default=0.0, ext=True)
    LBL_transponder_file: str = _SA.key("-", "true transponder positions, relative to the "
                                        "working directory", "path", default=TRANSPONDER_FILE,
                                        ext=True)
    LBL_max_range_m: float = _SS.key("m", "a transponder farther than this gives no range",
                                     "positive", default=3000.0, ext=True)
    LBL_dropout_prob: float = _SS.key("-", "probability that a range is lost", "fraction",
                                      default=0.05, ext=True)
    LBL_wild_fraction: float = _SS.key("-", "fraction of wild ranges (multipath, crosstalk)",
                                       "fraction", default=0.0, ext=True)
    LBL_wild_size_m: float = _SS.key("m", "a wild range is off by 1 to 2 times this, either "
                                     "sign", "nonneg", default=20.0, ext=True)


_EW = Section("LBL white range noise (w_LBL): std = std_w_LBL_m + std_w_LBL_rel * range")
_EB = Section("LBL range bias (Drho_LBL_bias)")
_EA = Section("LBL acoustics and geometry")


class Lbl(AidingSensor):
    """The LBL definition (module docstring)."""

    name = "LBL"
    title = "acoustic range"
    dim = 1
    unit = "m"
    axes = ("range",)
    display_unit = "m"
    innov_figure = 79
    tv_file = "LBL_tv.txt"
    value_file = "sav_twtt_LBL_m.txt"
    value_cols = 2
    value_unit = "s"
    white_keys = ("std_w_LBL_m",)
    bias = BiasModel("LBL", "Drho_LBL_bias", ("range",), (), "m", "m", 1.0,
                     ("std_Drho_LBL_bias",), ("T_Drho_LBL_bias",), BiasFigures(49, 50, 60, 68),
                     white_keys=("std_w_LBL_m",), sim_tv="LBL_tv", title="LBL range bias")
    sim_config = LblSimConfig
    state_fields = ("n_E", "z", "roll", "pitch", "yaw")
    init_rows = ()
    available_meaning = "simulate acoustic ranges to fixed transponders (LBL, 0 or 1)"
    init_meaning = "LBL gave an initial value (0 or 1; a range gives none)"
    sim_white = "w_LBL"
    value_limit = Limit("value", "transponder number", 1.0, 2.0 ** 31, "-",
                        "transponder numbers are positive integers")
    optional_keys = True
    menu_late = True
    availability = "range"
    input_files = (TRANSPONDER_FILE,)
    model = _model
    est_keys = key_fields(
        std_w_LBL_m=_EW.key("m", "white range noise std, constant part", "std", default=0.2,
                            ext=True),
        std_w_LBL_rel=_EW.key("-", "white range noise std per metre of range", "std",
                              default=5e-4, ext=True),
        std_Drho_LBL_bias=_EB.key("m", "range bias std", "std", default=0.1, ext=True),
        T_Drho_LBL_bias=_EB.key("s", "range bias time constant", "T", default=600.0, ext=True),
        **_acoustic_keys(_EA),
    )

    def params(self, cfg):
        """``[std_w_LBL_rel, l_B (3) [m]]``."""
        return np.array([cfg.std_w_LBL_rel, cfg.LBL_lever_arm_x, cfg.LBL_lever_arm_y,
                         cfg.LBL_lever_arm_z], float)

    # ---- files -----------------------------------------------------------------------------
    def read_values(self, values, path):
        """``[p_ET_E (3) [m], rho_m [m]]`` (N, 4) from the file's (transponder number, two-way
        travel time [s]), with estimator.ini's sound speed, turn-around delay and transponder
        file (:meth:`ranges`)."""
        workdir = _workdir_of(path)
        return self.ranges(values, path, workdir, _load_keys(_EstKeys, workdir))

    def ranges(self, values, path, workdir, cfg) -> np.ndarray:
        """:meth:`read_values` with the sound speed, delay and transponder file of ``cfg``
        (estimator.ini or LBL_sim.ini); DataFileError (file:line) for an unknown transponder
        or a travel time shorter than the delay or longer than 40 s."""
        v = np.asarray(values, float).reshape(-1, 2)
        tr = load_transponders(workdir, cfg)
        idx = tr.index(v[:, 0], path)
        t = v[:, 1]
        bad = np.flatnonzero(~((t >= cfg.LBL_turnaround_delay_s) & (t <= MAX_TWTT_S)))
        if bad.size:
            k = int(bad[0])
            raise DataFileError(f"two-way travel time {t[k]:.6g} s in row {k + 1} is outside "
                                f"[{cfg.LBL_turnaround_delay_s:g}, {MAX_TWTT_S:g}] s (the "
                                "turn-around delay .. a 30 km range)", file=path, line=k + 1)
        rho = 0.5 * cfg.LBL_sound_speed_mps * (t - cfg.LBL_turnaround_delay_s)
        return np.column_stack([tr.p_E[idx], rho])

    def residual_values(self, values, path):
        """The stored values as :meth:`residual` reads them: :meth:`ranges` with estimator.ini
        (else LBL_sim.ini) of the working directory; None when neither can be read."""
        from navlab.core.errors import NavlabError
        if path is None:
            return None
        workdir = _workdir_of(path)
        for cls in (_EstKeys, LblSimConfig):
            try:
                cfg = _load_keys(cls, workdir, required=False)
                if cfg is not None:
                    return np.column_stack([self.ranges(values, path, workdir, cfg),
                                            self.params(cfg)[None, 1:4] * np.ones((len(values),
                                                                                    1))])
            except NavlabError:
                continue
        return None

    # ---- simulator -------------------------------------------------------------------------
    def sim_model(self, cfg, depth):
        return [cfg.std_w_LBL_m], [cfg.std_Drho_LBL_bias], [cfg.T_Drho_LBL_bias]

    def sim_errors(self, cfg):
        return {"std_const": [cfg.std_Drho_LBL_const]}

    def sim_plan(self, workdir, cfg, truth, rng):
        """Which epochs give a range, to which transponder, with which white-noise std.

        At each epoch of ``LBL_tv`` the transducer ranges to one transponder within
        ``LBL_max_range_m``, those in range taken in turn (epoch i: the (i mod m)-th of the m in
        range, in number order); a range is lost with ``LBL_dropout_prob``; white-noise std
        ``std_w_LBL_m + std_w_LBL_rel rho``.  Draws: K uniforms (dropouts), then (in the
        measurement) K' uniforms (wild or not), K' signs and K' sizes."""
        tr = load_transponders(workdir, cfg)
        l_B = self.params(cfg)[1:4]
        p = _transducer_E(truth.n_EB_E, truth.z, truth.R_EL, truth.R_LB, l_B)
        D = np.linalg.norm(p[:, None, :] - tr.p_E[None, :, :], axis=2)      # (K, M)
        order = np.argsort(tr.number)
        D = D[:, order]
        inr = D <= cfg.LBL_max_range_m
        m = inr.sum(axis=1)
        rank = np.arange(len(m)) % np.maximum(m, 1)
        pick = np.argmax(inr & (np.cumsum(inr, axis=1) - 1 == rank[:, None]), axis=1)
        lost = rng.random(len(m)) < cfg.LBL_dropout_prob
        rows = np.flatnonzero((m > 0) & ~lost)
        if rows.size == 0:
            raise cfg.error("LBL_max_range_m", "no range simulated: no transponder of "
                            f"{tr.path.name} is within LBL_max_range_m = "
                            f"{cfg.LBL_max_range_m:g} m of the trajectory at an LBL epoch")
        j = order[pick[rows]]
        rho = D[rows, pick[rows]]
        std_w = (cfg.std_w_LBL_m + cfg.std_w_LBL_rel * rho)[:, None]

        def measure(truth_rows, err, rng_m):
            K = len(rows)
            wild = rng_m.random(K) < cfg.LBL_wild_fraction
            sign = np.where(rng_m.random(K) < 0.5, -1.0, 1.0)
            size = cfg.LBL_wild_size_m * (1.0 + rng_m.random(K))
            rho_m = rho + err.total_additive[:, 0] + np.where(wild, sign * size, 0.0)
            rho_m = np.maximum(rho_m, 0.0)
            t = 2.0 * rho_m / cfg.LBL_sound_speed_mps + cfg.LBL_turnaround_delay_s
            err.extra.update({"LBL_transponder": (tr.number[j].astype(float), "-"),
                              "rho_LBL_true": (rho, "m"), "LBL_wild": (wild.astype(float), "-")})
            return np.column_stack([tr.number[j].astype(float), t])
        return SimPlan(rows=rows, std_w=std_w, measure=measure)

    def sim_extra_variables(self, err):
        return dict(getattr(err, "extra", {}) or {})

    # ---- comparisons -----------------------------------------------------------------------
    def residual(self, values, state, cfg=None):
        """Measured minus predicted range [m] (N, 1) from ``values`` (N, 7) as
        :meth:`residual_values` gives them (transponder position, range, lever arm) and the
        state's position and attitude; None when a field or the values are missing."""
        if values is None or state.n_E is None or state.z is None or state.yaw is None:
            return None
        from navlab.core.nvector import n_E2R_EN, n_EB_E2p_EB_E
        from navlab.core.rotation import zyx2R
        v = np.asarray(values, float).reshape(len(state.z), -1)
        R_EN = np.asarray(n_E2R_EN(state.n_E), float).reshape(-1, 3, 3)
        R_NB = np.asarray(zyx2R(state.yaw, state.pitch, state.roll), float).reshape(-1, 3, 3)
        p = np.asarray(n_EB_E2p_EB_E(state.n_E, state.z), float)
        p = p + np.einsum("nij,nj->ni", R_EN, np.einsum("nij,nj->ni", R_NB, v[:, 4:7]))
        return (v[:, 3] - np.linalg.norm(p - v[:, 0:3], axis=1))[:, None]


#: estimator.ini's LBL keys alone (read_values and the plots read them from there)
_EstKeys = assemble_config("LblEstimatorKeys", "estimator.ini", "The LBL keys of estimator.ini.",
                           "estimator.ini's LBL keys.", [Lbl.est_keys])


def _load_keys(cls, workdir, required: bool = True):
    """The keys of ``cls`` from its ini file in ``workdir`` (checked, file:line), the file's
    other keys ignored without a warning (they are the whole file's loader's business); None
    for a missing file when not ``required``."""
    import dataclasses
    from navlab.core.config.base import config_from_ini, key_specs
    from navlab.core.ini import read_ini
    from navlab.core.workdir import find_file_ci
    path = find_file_ci(workdir, cls.FILENAME)
    if path is None:
        if not required:
            return None
        raise ConfigError(f"{cls.FILENAME} not found in {workdir}",
                          file=Path(workdir) / cls.FILENAME)
    ini = read_ini(path)
    specs = key_specs(cls)
    ini = dataclasses.replace(ini, entries={k: e for k, e in ini.entries.items() if k in specs})
    return config_from_ini(cls, ini)


def _workdir_of(path) -> Path:
    """The working directory of a file in its ``data/`` folder (the transponder file and the
    ini files are read from there)."""
    return Path(path).absolute().parent.parent


def _transducer_E(n_EB_E, z, R_EL, R_LB, l_B) -> np.ndarray:
    """Earth-fixed transducer positions (K, 3) [m]: ``p_EB_E + R_EL R_LB l_B``."""
    from navlab.core.nvector import n_EB_E2p_EB_E
    p = np.asarray(n_EB_E2p_EB_E(np.asarray(n_EB_E, float), np.asarray(z, float)), float)
    if np.any(l_B != 0.0):
        l_L = np.einsum("kij,j->ki", np.asarray(R_LB, float), l_B)
        p = p + np.einsum("kij,kj->ki", np.asarray(R_EL, float), l_L)
    return p


LBL = Lbl()
