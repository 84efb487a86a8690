"""``navlab-sim --raw-logs DIR``: a simulation written as a vehicle's raw sensor logs.

The format of every log is in docs/raw-logs.md (the reader is navlab.preproc.rawlogs; the layout
is repeated here because the simulator does not import preproc, and tests/test_rawlogs.py checks
that the two agree).  What the simulator computed (truth at the IMU = B origin, measurements with
their errors) is turned into what the sensors themselves would log, by applying the
``preproc.ini`` of the working directory in reverse (none: no lever arms, misalignment or
constant errors); the one used is written to ``DIR/rawlogs_preproc.ini``, which navlab-preproc
uses for these logs (navlab.preproc.rawlog_ini):

* IMU: ``dtheta + Domg dt``, ``dv + Df dt`` (known constant gyro [deg/h] / accelerometer [mg]
  errors added);
* compass: heading/roll/pitch of the misaligned compass axes, ``R_NS = R_NB,m R_BS`` with the
  simulated yaw measurement and the true roll and pitch (the simulator has no roll/pitch error
  model);
* depth: at the depth sensor, ``z_m + (R_NB l)_z``;
* DVL: at the DVL and in its axes, ``diag(1 + DVL_sf) R_BS^T (v_m + omg_EB_B x l)`` (true
  ``omg_EB_B``), plus a few rows without bottom lock (``valid = 0``, velocity -32.768 m/s)
  that preproc must drop;
* positions: the transducer's fix, the n-vector moved by ``+R_NB l`` north/east; where the
  vehicle is at the surface (true depth < 1 m) the fix is the vehicle's own GPS (source 2), else
  DGPS-HiPAP (source 1).  A fraction ``raw_posm_wildpoint_fraction`` (simulator.ini) of the
  DGPS-HiPAP fixes are made wild points by a horizontal offset with std
  ``raw_posm_wildpoint_size_m`` per axis; their rows are listed in ``DIR/true_wildpoints.txt``.
  The quality numbers (``DGPS_qlty``, ``HiPAP_qlty``, ``GPS_qlty``) are chosen so that
  preproc.ini's quality model (navlab.preproc.quality) gives back the simulated white and bias
  stds as closely as the model allows (non-negative least squares per measurement).

Files: ``<Prefix><NNNN>.txt`` per sensor, file NNNN holding the rows with UNIX time in
``[start + (NNNN-1) L, start + NNNN L)`` (``L = file_length_s``), the ship's ``raw_posm.txt``
(all DGPS-HiPAP fixes), and the truth ``true_position.txt``, ``true_attitude.txt``,
``true_velocity.txt`` (the simulator's columns, absolute UNIX time first).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from navlab.core import datafiles as D
from navlab.core import nvector
from navlab.core.earth import omg_EL_L
from navlab.core.rotation import R2zyx, zyx2R

__all__ = ["RAW_LAYOUT", "write_raw_logs", "quality_numbers", "format_unix_times",
           "WILDPOINT_TRUTH_FILE", "RAWLOG_PREPROC"]

#: key -> (file prefix or file name, number of columns incl. time); docs/raw-logs.md
RAW_LAYOUT = {"IMU": ("IMUInertialData", 7), "DVL": ("DVLData", 5), "depthm": ("DepthData", 2),
              "cmps": ("CompassData", 4), "DGPSHiPAP": ("DGPSHiPAPData", 5),
              "GPS": ("GPSData", 4), "ship": ("raw_posm.txt", 6)}
_HEADERS = {"IMU": "t dtheta_x dtheta_y dtheta_z [rad] dv_x dv_y dv_z [m/s]",
            "DVL": "t v_x v_y v_z [m/s, DVL axes] valid", "depthm": "t depth [m]",
            "cmps": "t heading roll pitch [deg]",
            "DGPSHiPAP": "t lat lon [deg] DGPS_qlty HiPAP_qlty [m]",
            "GPS": "t lat lon [deg] GPS_qlty [m]",
            "ship": "t lat lon [deg] source qlty1 qlty2 [m]"}
WILDPOINT_TRUTH_FILE = "true_wildpoints.txt"
#: The preproc.ini a raw-log folder was made with (navlab.preproc.rawlog_ini reads it; same name).
RAWLOG_PREPROC = "rawlogs_preproc.ini"
DVL_INVALID_FRACTION = 0.005
SURFACE_DEPTH = 1.0        # m: shallower fixes are the vehicle's own GPS
_DEG = np.pi / 180.0
_G0 = 9.80665


def format_unix_times(start_unix: float, t) -> list:
    """'%d.%06d' UNIX times of ``start_unix + t`` [s], rounded to the microsecond without the
    precision loss of adding 1.7e9 to t in floating point."""
    s0 = int(np.floor(start_unix))
    us = np.rint((start_unix - s0) * 1e6).astype(np.int64) + np.rint(np.asarray(t) * 1e6).astype(np.int64)
    sec = s0 + us // 1_000_000
    frac = us % 1_000_000
    return [f"{a}.{b:06d}" for a, b in zip(sec.tolist(), frac.tolist())]


def _neutral_preproc():
    from navlab.core.config import PreprocConfig
    from navlab.core.config.base import key_specs
    cfg = PreprocConfig.example()
    zero = {k: 0.0 for k in key_specs(cfg) if k.startswith("p_Bref_") or k.endswith("_deg")
            and k.split("_")[0] in ("DVL", "cmps") or k.startswith(("Domg_gyro_constant",
                                                                    "DVL_sf_",
                                                                    "Df_acc_constant"))}
    return dataclasses.replace(cfg, **zero)


def _coefficients(pcfg, source: int):
    """Same model as navlab.preproc.quality.posm_quality_coefficients (checked by the tests)."""
    if source == 1:
        fD, fH = pcfg.DGPS_qlty2std_fctr, pcfg.HiPAP_qlty2std_fctr
        return (pcfg.vec("std_w_DGPS_HiPAP_fxd") ** 2, pcfg.vec("std_DGPS_HiPAP_bias_fxd") ** 2,
                np.array([pcfg.wht_part_DGPS * fD, pcfg.wht_part_HiPAP * fH, pcfg.wht_part_depth]),
                np.array([pcfg.col_part_DGPS * fD, pcfg.col_part_HiPAP * fH, pcfg.col_part_depth]))
    name = {2: "GPS", 3: "ShipGPS"}[source]
    f = getattr(pcfg, f"{name}_qlty2std_fctr")
    return (pcfg.vec(f"std_w_{name}_fxd") ** 2, pcfg.vec(f"std_{name}_bias_fxd") ** 2,
            np.array([getattr(pcfg, f"wht_part_{name}") * f]),
            np.array([getattr(pcfg, f"col_part_{name}") * f]))


def _nnls_rows(A, r):
    """Per row of r (K, 2): x >= 0 (m = A.shape[1] <= 2 unknowns) minimising |A x - r|."""
    K, m = r.shape[0], A.shape[1]
    best_x = np.zeros((K, m))
    best_res = np.linalg.norm(r, axis=1)
    # the minimum-norm solution over all unknowns first: it wins ties (an underdetermined model
    # then spreads the variance over the numbers instead of giving all of it to one)
    cands = ([(0, 1)] if m == 2 else []) + [(j,) for j in range(m)]
    for c in cands:
        Ac = A[:, c]
        if not np.any(Ac):
            continue
        sol, *_ = np.linalg.lstsq(Ac, r.T, rcond=None)
        x = np.zeros((K, m))
        x[:, c] = sol.T
        ok = (x >= -1e-15).all(axis=1)
        res = np.linalg.norm(x @ A.T - r, axis=1)
        better = ok & (res < best_res - 1e-15)
        best_x[better] = np.maximum(x[better], 0.0)
        best_res[better] = res[better]
    return best_x


def quality_numbers(pcfg, source, std_w, std_b, depth):
    """Reported quality numbers (qlty1, qlty2) (K,) [m] that make the preproc.ini model give
    the simulated stds ``std_w``, ``std_b`` (K, 2) [m] (mean of the L x and y variances)."""
    source = np.asarray(source)
    K = source.size
    q1, q2 = np.zeros(K), np.zeros(K)
    d = np.abs(np.asarray(depth, float)) * np.tan(pcfg.depth2std_fctr_deg * _DEG)
    vw = np.mean(np.asarray(std_w, float) ** 2, axis=1)
    vb = np.mean(np.asarray(std_b, float) ** 2, axis=1)
    for s in (1, 2):
        m = source == s
        if not m.any():
            continue
        fw, fb, cw, cb = _coefficients(pcfg, s)
        r = np.column_stack([vw[m] - fw.mean(), vb[m] - fb.mean()])
        if s == 1:
            r -= np.column_stack([(cw[2] * d[m]) ** 2, (cb[2] * d[m]) ** 2])
            A = np.array([[cw[0] ** 2, cw[1] ** 2], [cb[0] ** 2, cb[1] ** 2]])
        else:
            A = np.array([[cw[0] ** 2], [cb[0] ** 2]])
        x = np.sqrt(_nnls_rows(A, r))
        q1[m] = x[:, 0]
        if s == 1:
            q2[m] = x[:, 1]
    return q1, q2


def _R_NB(truth, k, yaw=None):
    return zyx2R(truth.yaw_north[k] if yaw is None else yaw, truth.pitch[k], truth.roll[k])


def _omg_EB_B(truth, k) -> np.ndarray:
    """True omg_EB_B (K, 3) [rad/s] at epochs k: R_LB^T omg_EL_L + omg_LB_B (step mean)."""
    n = truth.omg_LB_B_a.shape[0]
    omg_LB = 0.5 * (truth.omg_LB_B_a[np.clip(k - 1, 0, n - 1)] + truth.omg_LB_B_a[np.clip(k, 0, n - 1)])
    w_EL = omg_EL_L(truth.R_EL[k], truth.v_EB_L[k], truth.z[k])
    return np.einsum("kji,kj->ki", truth.R_LB[k], w_EL) + omg_LB


def _shift_horizontal(n_E, dp_N, z=None) -> np.ndarray:
    """n-vectors of the points displaced by dp_N (K, 3) [m] (north, east, down) from the points
    at n_E (K, 3) and depth z (K,) [m] (None: 0), exact ECEF."""
    R_EN = nvector.n_E2R_EN(n_E)
    z = np.zeros(len(n_E)) if z is None else np.asarray(z, float)
    p = np.asarray(nvector.n_EB_E2p_EB_E(n_E, z), float)
    p = p + np.einsum("kij,kj->ki", R_EN, np.asarray(dp_N, float))
    return np.asarray(nvector.p_EB_E2n_EB_E(p)[0], float)


def _rows(t_str, values, fmts) -> list:
    cols = [[f % v for v in values[:, j].tolist()] for j, f in enumerate(fmts)]
    return [" ".join(r) for r in zip(t_str, *cols)]


def _split(key, start, t, lines, L, raw_dir):
    prefix, _ = RAW_LAYOUT[key]
    no = np.floor(np.asarray(t) / L).astype(np.int64) + 1
    out = []
    for n in np.unique(no):
        body = "\n".join(lines[i] for i in np.flatnonzero(no == n))
        out.append((raw_dir / f"{prefix}{int(n):04d}.txt", f"% {_HEADERS[key]}\n{body}\n"))
    return out


def _preproc_used(workdir) -> tuple:
    """(PreprocConfig, its ini text for RAWLOG_PREPROC, one line saying which it is)."""
    from navlab.core.config.base import ini_items
    from navlab.core.ini import format_ini
    from navlab.sensors.configs import load_preproc_config
    pcfg = load_preproc_config(workdir, required=False)
    if pcfg is not None:
        banner = (f"% {RAWLOG_PREPROC}: written by navlab-sim --raw-logs, a copy of {pcfg.source}\n"
                  "% (the lever arms, misalignments, constant IMU errors and position quality\n"
                  "% models the raw logs were made with; navlab-preproc uses these)\n")
        text = banner + pcfg.source.read_bytes().decode("utf-8", errors="replace")
        return pcfg, text, f"made with the lever arms etc. of {pcfg.source}"
    pcfg = _neutral_preproc()
    head = [RAWLOG_PREPROC, "", "Written by navlab-sim --raw-logs in a working directory without",
            "preproc.ini: the raw logs have no lever arms, misalignments or constant IMU errors",
            "(all 0 below); navlab-preproc uses these values for the logs of this folder."]
    text = format_ini(ini_items(pcfg), head)
    return pcfg, text, ("made without a preproc.ini (no lever arms, misalignments or constant "
                        "IMU errors)")


def write_raw_logs(workdir, raw_dir, sim, *, file_length_s: float = 900.0, log=None) -> list:
    """Write the simulation ``sim`` (a navlab.simulator.run.SimResult) as raw logs into
    ``raw_dir`` (module docstring), with ``raw_dir/rawlogs_preproc.ini``: the preproc.ini they
    were made with (a copy, or the neutral values when the working directory has none), which
    navlab-preproc then uses for them.  ``log``: a RunLog told which.  Returns the paths written."""
    from navlab.sensors.configs import load_simulator_configs
    workdir, raw_dir = Path(workdir), Path(raw_dir)
    scfg = load_simulator_configs(workdir).simulator
    pcfg, pre_text, pre_note = _preproc_used(workdir)
    if log is not None:
        log.info(f"raw logs {pre_note}; written to {raw_dir / RAWLOG_PREPROC} for navlab-preproc")
    start = float(scfg.start_time_unix)
    truth, outs = sim.truth, sim.sensors
    rng = np.random.default_rng(np.random.SeedSequence([int(sim.seed), 0x7261776C]))
    lever = lambda s: pcfg.vec(f"p_Bref_B{s}_B{{}}") - pcfg.vec("p_Bref_BIMU_B{}")
    R_BS = lambda s: zyx2R(getattr(pcfg, f"{s}_yaw_deg") * _DEG,
                           getattr(pcfg, f"{s}_pitch_deg") * _DEG, getattr(pcfg, f"{s}_roll_deg") * _DEG)
    items = []
    L = float(file_length_s)
    if "IMU" in outs:
        o = outs["IMU"]
        dt = np.diff(o.tv, prepend=o.tv[0] - (o.tv[1] - o.tv[0] if len(o.tv) > 1 else 1.0))[:, None]
        dth = o.measurements["sav_delta_theta_gyro_m"] + dt * pcfg.vec("Domg_gyro_constant_deg_pr_h") * _DEG / 3600
        dv = o.measurements["sav_delta_v_acc_m"] + dt * pcfg.vec("Df_acc_constant_mg") * 1e-3 * _G0
        lines = _rows(format_unix_times(start, o.tv), np.hstack([dth, dv]), ["%.12e"] * 6)
        items += _split("IMU", start, o.tv, lines, L, raw_dir)
    if "cmps" in outs:
        o = outs["cmps"]
        R_NS = _R_NB(truth, o.steps, o.measurements["sav_yaw_north_cmps_m"]) @ R_BS("cmps")
        yaw, pitch, roll = R2zyx(R_NS)
        vals = np.column_stack([np.mod(yaw / _DEG, 360.0), roll / _DEG, pitch / _DEG])
        vals[vals[:, 0] >= 360.0, 0] = 0.0
        lines = _rows(format_unix_times(start, o.tv), vals, ["%.6f"] * 3)
        items += _split("cmps", start, o.tv, lines, L, raw_dir)
    if "depthm" in outs:
        o = outs["depthm"]
        z = o.measurements["sav_z_depthm_m"] + _R_NB(truth, o.steps)[:, 2, :] @ lever("depthm")
        lines = _rows(format_unix_times(start, o.tv), z[:, None], ["%.5f"])
        items += _split("depthm", start, o.tv, lines, L, raw_dir)
    if "DVL" in outs:
        o = outs["DVL"]
        v = o.measurements["sav_v_EB_B_DVL_m"] + np.cross(_omg_EB_B(truth, o.steps), lever("DVL"))
        v_S = v @ R_BS("DVL")
        sf = pcfg.vec("DVL_sf_{}")                  # preproc.ini's DVL scale factor, reversed
        if np.any(sf != 0.0):
            v_S = v_S * (1.0 + sf)
        valid = rng.random(len(o.tv)) >= DVL_INVALID_FRACTION
        v_S[~valid] = -32.768
        lines = _rows(format_unix_times(start, o.tv), np.column_stack([v_S, valid]),
                      ["%.7f"] * 3 + ["%d"])
        items += _split("DVL", start, o.tv, lines, L, raw_dir)
    if "posm" in outs:
        items += _posm_items(pcfg, scfg, truth, outs["posm"], start, lever("posm"), rng, L,
                             raw_dir)
    for name, cols in (("true_position.txt", (truth.lat, truth.lon, truth.z)),
                       ("true_attitude.txt", (truth.roll, truth.pitch, truth.yaw_north)),
                       ("true_velocity.txt", tuple(truth.v_EB_B.T))):
        items.append((raw_dir / name, np.column_stack((start + truth.t,) + cols)))
    items.append((raw_dir / RAWLOG_PREPROC, pre_text))
    return D.write_many(items)


def _posm_items(pcfg, scfg, truth, o, start, l_posm, rng, L, raw_dir) -> list:
    k = o.steps
    n_m = _shift_horizontal(o.measurements["sav_n_E_posm_m"], _R_NB(truth, k) @ l_posm,
                            truth.z[k])
    source = np.where(truth.z[k] < SURFACE_DEPTH, 2, 1)
    hip = np.flatnonzero(source == 1)
    n_wild = int(round(scfg.raw_posm_wildpoint_fraction * hip.size))
    wild = np.sort(rng.choice(hip, size=n_wild, replace=False)) if n_wild else np.zeros(0, int)
    offset = rng.standard_normal((wild.size, 2)) * scfg.raw_posm_wildpoint_size_m
    if wild.size:
        n_m[wild] = _shift_horizontal(n_m[wild], np.column_stack([offset, np.zeros(wild.size)]))
    q1, q2 = quality_numbers(pcfg, source, o.quality.std_w, o.quality.std_bias, truth.z[k])
    lat, lon = nvector.n_E2lat_long(n_m)
    ll = np.column_stack([lat / _DEG, lon / _DEG])
    t_str = format_unix_times(start, o.tv)
    items = []
    g = source == 2
    if g.any():
        lines = _rows([t_str[i] for i in np.flatnonzero(g)], np.column_stack([ll[g], q1[g]]),
                      ["%.10f", "%.10f", "%.4f"])
        items += _split("GPS", start, o.tv[g], lines, L, raw_dir)
    h = ~g
    if h.any():
        vals = np.column_stack([ll[h], q1[h], q2[h]])
        hs = [t_str[i] for i in np.flatnonzero(h)]
        items += _split("DGPSHiPAP", start, o.tv[h], _rows(hs, vals, ["%.10f"] * 2 + ["%.4f"] * 2),
                        L, raw_dir)
        ship = _rows(hs, np.column_stack([ll[h], np.ones(h.sum()), q1[h], q2[h]]),
                     ["%.10f", "%.10f", "%d", "%.4f", "%.4f"])
        items.append((raw_dir / "raw_posm.txt", f"% {_HEADERS['ship']}\n" + "\n".join(ship) + "\n"))
    row_in_ship = np.cumsum(h) - 1
    wp = np.column_stack([start + o.tv[wild], row_in_ship[wild], offset]) if wild.size \
        else np.zeros((0, 4))
    head = ("% t[s UNIX] row (0-based) in raw_posm.txt and the DGPSHiPAP rows, offset north "
            "east [m]\n")
    body = D.format_matrix(wp).decode() if wild.size else ""
    items.append((raw_dir / WILDPOINT_TRUTH_FILE, head + body))
    return items
