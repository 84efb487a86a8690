"""Where the simulator's pieces go: the data files and the results store (written while the next
piece is computed, by two threads: the truth, and the IMU with the step histories), and
optionally memory (the whole run, for short runs and the tests).

The truth and IMU histories written piece by piece are listed in :data:`TRUTH_UNITS` and
:data:`IMU_UNITS` (docs/simulator.md, results store ``sim``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navlab.sensors import registry
from navlab.simulator import sensors as S
from navlab.simulator.stream import Piece, PieceSink, WriterThread, truth_rows
from navlab.simulator.trajectory import Trajectory

__all__ = ["TRUTH_UNITS", "IMU_UNITS", "IMU_MEASUREMENTS", "RunSink"]

#: epoch histories of the store (N+1 rows): name -> (Trajectory field, unit, row shape)
TRUTH_UNITS = {"t": ("t", "s", ()), "n_EB_E": ("n_EB_E", "-", (3,)), "z": ("z", "m", ()),
               "R_EL": ("R_EL", "-", (3, 3)), "R_LB": ("R_LB", "-", (3, 3)),
               "v_EB_B": ("v_EB_B", "m/s", (3,)), "v_EB_L": ("v_EB_L", "m/s", (3,)),
               "lat": ("lat", "rad", ()), "long": ("lon", "rad", ()), "wa": ("wa", "rad", ()),
               "roll": ("roll", "rad", ()), "pitch": ("pitch", "rad", ()),
               "yaw_north": ("yaw_north", "rad", ())}
#: step histories of the store (N rows)
STEP_UNITS = {"trajrate_tv": ("t", "s", ()), "omg_LB_B_a": ("omg_LB_B_a", "rad/s", (3,)),
              "v_EB_B_d_a": ("v_EB_B_d_a", "m/s^2", (3,))}
#: IMU sample histories of the store (M rows): name -> (IMUOut attribute, unit)
IMU_UNITS = {"IMU_tv": ("tv", "s"), "sav_Domg_gyro_bias": ("sim.b_g", "rad/s"),
             "sav_Df_acc_bias": ("sim.b_a", "m/s^2"), "sav_delta_theta_true": ("dth", "rad"),
             "sav_delta_v_true": ("dv", "m/s")}
#: the IMU's D.2 measurement file stems -> IMUPiece attribute
IMU_MEASUREMENTS = {"sav_delta_theta_gyro_m": "dth_m", "sav_delta_v_acc_m": "dv_m"}


def _imu_value(out, attr: str):
    obj = out
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def _check_imu_piece(imu) -> None:
    """The IMU definition's physical ranges (navlab.sensors.imu) on a piece's measurements, as
    every D.2 file is checked before it is written (DataFileError naming the file and time)."""
    from navlab.core.datafiles import check_limit
    from navlab.core.workdir import DATA_DIR
    d = registry.imu()
    for fname, _ in d.files[1]:
        check_limit(getattr(imu.sim, IMU_MEASUREMENTS[Path(fname).stem]), imu.tv,
                    Path(DATA_DIR) / fname, d.limits.get(fname), reading=False)


class RunSink(PieceSink):
    """Writes the pieces (when ``group``/``store`` are given: an OutputGroup for data/ and a
    StoreWriter for the store ``sim``) and keeps them in memory (when ``keep``).

    n : steps of the run; M : IMU samples (0 without IMU); ddir : data/.
    """

    def __init__(self, n: int, M: int, *, ddir: Path | None = None, group=None, store=None,
                 keep: bool = False):
        self.n, self.M, self.keep = n, M, keep
        self.kept: dict[str, list] = {}
        self._w = None
        if group is None:
            return
        self._w = (WriterThread(), WriterThread())          # the truth; the IMU and the steps
        self._truth = {name: group.text(ddir / name) for name, _ in truth_rows_names()}
        self._store = {}
        for name, (_, unit, shape) in TRUTH_UNITS.items():
            self._store[name] = store.stream(name, (n + 1,) + shape, unit)
        for name, (_, unit, shape) in STEP_UNITS.items():
            self._store[name] = store.stream(name, (n,) + shape, unit)
        self._imu = {}
        if M:
            tv_name, meas = registry.imu().files
            self._imu["tv"] = group.text(ddir / tv_name)
            for fname, _ in meas:
                self._imu[IMU_MEASUREMENTS[Path(fname).stem]] = group.text(ddir / fname)
            for name, (_, unit) in IMU_UNITS.items():
                shape = (M,) if name == "IMU_tv" else (M, 3)
                self._store[name] = store.stream(name, shape, unit)

    def piece(self, p: Piece) -> None:
        if self.keep or self._w is None:
            traj, imu = p.truth(), p.imu()
            if imu is not None and len(imu.tv):
                _check_imu_piece(imu)
            if self.keep:
                self._keep(traj, p.rows, imu)
        if self._w is not None:
            self._w[0].submit(lambda: self._write_truth(p))
            self._w[1].submit(lambda: self._write_imu(p))

    def _write_truth(self, p: Piece) -> None:
        traj, rows = p.truth(), p.rows
        for name, table in truth_rows(traj, rows):
            self._truth[name].append(table)
        for name, (f, _, _) in TRUTH_UNITS.items():
            self._store[name].append(getattr(traj, f)[:rows])

    def _write_imu(self, p: Piece) -> None:
        traj = p.traj
        steps = len(traj.t) - 1
        for name, (f, _, _) in STEP_UNITS.items():
            self._store[name].append(getattr(traj, f)[:steps])
        imu = p.imu()
        if imu is not None and len(imu.tv):
            if not self.keep:
                _check_imu_piece(imu)
            self._imu["tv"].append(imu.tv)
            for attr in IMU_MEASUREMENTS.values():
                self._imu[attr].append(getattr(imu.sim, attr))
            for name, (attr, _) in IMU_UNITS.items():
                self._store[name].append(_imu_value(imu, attr))

    def _keep(self, traj, rows, imu) -> None:
        steps = len(traj.t) - 1
        for f in Trajectory.__dataclass_fields__:
            a = getattr(traj, f)
            n = steps if f in ("omg_LB_B_a", "v_EB_B_d_a", "delta_theta", "delta_v") else rows
            self.kept.setdefault(f, []).append(a[:n])
        if imu is not None:
            for key, a in (("IMU_tv", imu.tv), ("dth", imu.dth), ("dv", imu.dv),
                           ("dth_m", imu.sim.dth_m), ("dv_m", imu.sim.dv_m),
                           ("b_g", imu.sim.b_g), ("b_a", imu.sim.b_a), ("w_g", imu.sim.w_g),
                           ("w_a", imu.sim.w_a)):
                self.kept.setdefault(key, []).append(a)

    def close(self) -> None:
        if self._w is not None:
            try:
                self._w[0].shutdown()
            finally:
                self._w[1].shutdown()

    def abort(self) -> None:
        if self._w is not None:
            for w in self._w:
                try:
                    w.shutdown()
                except BaseException:  # noqa: BLE001 - the first error is the one reported
                    pass

    def trajectory(self) -> Trajectory:
        """The whole run kept in memory (``keep``)."""
        return Trajectory(**{f: np.concatenate(v) for f, v in self.kept.items()
                             if f in Trajectory.__dataclass_fields__})

    def imu(self, stream: S.IMUStream):
        """(IMU_tv, measurements, IMUErrors, true increments) of the run kept in memory."""
        k = {key: np.concatenate(self.kept[key]) for key in
             ("IMU_tv", "dth", "dv", "dth_m", "dv_m", "b_g", "b_a", "w_g", "w_a")}
        err = S.IMUErrors(Domg_gyro_sf=stream.sf_g, Df_acc_sf=stream.sf_a,
                          gyro_misalign=stream.mis_g, acc_misalign=stream.mis_a,
                          Domg_gyro_const=stream.c_g, Df_acc_const=stream.c_a,
                          sav_Domg_gyro_bias=k["b_g"], sav_Df_acc_bias=k["b_a"],
                          sav_w_gyro=k["w_g"], sav_w_acc=k["w_a"])
        meas = {"sav_delta_theta_gyro_m": k["dth_m"], "sav_delta_v_acc_m": k["dv_m"]}
        return k["IMU_tv"], meas, err, {"sav_delta_theta_true": k["dth"],
                                        "sav_delta_v_true": k["dv"]}


def truth_rows_names():
    return [(n, None) for n in ("true_position.txt", "true_attitude.txt", "true_velocity.txt")]
