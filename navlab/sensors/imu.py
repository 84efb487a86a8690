"""The IMU (guide D.2.1): gyro and accelerometer increments, and their bias state blocks.

Measured: ``sav_delta_theta_gyro_m`` [rad] and ``sav_delta_v_acc_m`` [m/s] (N, 3), the integrals of
``omg_IB_B`` and ``f_IB_B`` over each sample interval ``(IMU_tv[k-1], IMU_tv[k]]`` in the body frame.
The IMU is not an aiding measurement: the navigation equations integrate it, and its errors enter
the error state through two bias blocks: the gyro bias (``Domg_gyro_bias``, ``-R_LB b`` in the
attitude error rate) and the accelerometer bias (``Df_acc_bias``, ``-R_LB b`` in the velocity error
rate), each a first-order Markov process per axis.  ``IMU_sim.ini`` also has scale factors,
misalignment and random constants (simulated, navlab.simulator.sensors).

Optional state blocks (estimator.ini ``estimate_IMU_scale_factors``, ``estimate_IMU_misalignment``,
off by default): the scale-factor errors ``Domg_gyro_sf``, ``Df_acc_sf`` [-] (couplings
``rate_sf``/``force_sf``: ``-R_LB diag(omg_IB_B) s`` and ``-R_LB diag(f_IB_B) s``) and the triad
misalignments ``gyro_misalign``, ``acc_misalign`` [rad] (rotation vectors of the sensor axes
relative to B; ``-R_LB [omg_IB_B]x e``, ``-R_LB [f_IB_B]x e``), each a first-order Markov process
per axis (random constant by default), with the names of the simulator's draws
(``IMU_sim.ini``: ``diag(1 + sf) R_SB``, ``R_SB = exp([e]x)^T``).  The navigation equations
correct the increments with ``exp([e_hat]x) diag(1 + sf_hat)^-1`` (naveq ``comp``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from navlab.core.config.base import IniConfig, Section, key_fields, same_keys
from navlab.core.datafiles import G0, Limit
from navlab.core.config.simulator import rate_keys
from navlab.sensors.base import BiasFigures, BiasModel

__all__ = ["IMUSimConfig", "Imu", "IMU", "DEG_PER_H", "MG", "PPM"]

DEG_PER_H = 180.0 / 3.141592653589793 * 3600.0      # rad/s -> deg/h
MG = 1.0 / 9.80665e-3                                # m/s^2 -> milli g
PPM = 1e6                                            # - -> parts per million
_DEG = 3.141592653589793 / 180.0

_GN = Section("Gyro continuous measurement noise, angular random walk (mn_gyro)")
_GB = Section("Gyro bias (Domg_gyro_bias), first-order Markov")
_GS = Section("Gyro scale factor error (Domg_gyro_sf)")
_AN = Section("Accelerometer continuous measurement noise (mn_acc)")
_AB = Section("Accelerometer bias (Df_acc_bias), first-order Markov")
_AS = Section("Accelerometer scale factor error (Df_acc_sf)")
_IX = Section("navlab extensions (optional): random constant bias, misalignment")
_IMU_tv, _IMU_h = rate_keys("IMU", 0.1, "; only constant IMU steps are supported")


@dataclass(kw_only=True)
class IMUSimConfig(IniConfig):
    """``IMU_sim.ini``: IMU rate and gyro/accelerometer error models (HG1700 values)."""

    FILENAME = "IMU_sim.ini"
    DESCRIPTION = "IMU simulation parameters, read by navlab-sim (guide 4.1.1, E.1.2)."

    IMU_tv_from_file: int = _IMU_tv
    h_IMU: float = _IMU_h
    pd_mn_gyro_x: float = _GN.key("rad/sqrt(s)", "gyro x noise power density", "std", ex=2.91e-5)
    pd_mn_gyro_y: float = _GN.key("rad/sqrt(s)", "gyro y noise power density", "std", ex=2.91e-5)
    pd_mn_gyro_z: float = _GN.key("rad/sqrt(s)", "gyro z noise power density", "std", ex=2.91e-5)
    std_Domg_gyro_bias_x: float = _GB.key("rad/s", "gyro x bias std", "std", ex=4.85e-6)
    std_Domg_gyro_bias_y: float = _GB.key("rad/s", "gyro y bias std", "std", ex=4.85e-6)
    std_Domg_gyro_bias_z: float = _GB.key("rad/s", "gyro z bias std", "std", ex=4.85e-6)
    T_Domg_gyro_bias_x: float = _GB.key("s", "gyro x bias time constant", "T", ex=600)
    T_Domg_gyro_bias_y: float = _GB.key("s", "gyro y bias time constant", "T", ex=600)
    T_Domg_gyro_bias_z: float = _GB.key("s", "gyro z bias time constant", "T", ex=600)
    std_Domg_gyro_sf_x: float = _GS.key("-", "gyro x scale factor error std", "std", ex=1e-4)
    std_Domg_gyro_sf_y: float = _GS.key("-", "gyro y scale factor error std", "std", ex=1e-4)
    std_Domg_gyro_sf_z: float = _GS.key("-", "gyro z scale factor error std", "std", ex=1e-4)
    pd_mn_acc_x: float = _AN.key("m/s^(3/2)", "accelerometer x noise power density", "std",
                                 ex=9.81e-5)
    pd_mn_acc_y: float = _AN.key("m/s^(3/2)", "accelerometer y noise power density", "std",
                                 ex=9.81e-5)
    pd_mn_acc_z: float = _AN.key("m/s^(3/2)", "accelerometer z noise power density", "std",
                                 ex=9.81e-5)
    std_Df_acc_bias_x: float = _AB.key("m/s^2", "accelerometer x bias std", "std", ex=1.1e-2)
    std_Df_acc_bias_y: float = _AB.key("m/s^2", "accelerometer y bias std", "std", ex=1.1e-2)
    std_Df_acc_bias_z: float = _AB.key("m/s^2", "accelerometer z bias std", "std", ex=1.1e-2)
    T_Df_acc_bias_x: float = _AB.key("s", "accelerometer x bias time constant", "T", ex=600)
    T_Df_acc_bias_y: float = _AB.key("s", "accelerometer y bias time constant", "T", ex=600)
    T_Df_acc_bias_z: float = _AB.key("s", "accelerometer z bias time constant", "T", ex=600)
    std_Df_acc_sf_x: float = _AS.key("-", "accelerometer x scale factor error std", "std", ex=2e-4)
    std_Df_acc_sf_y: float = _AS.key("-", "accelerometer y scale factor error std", "std", ex=2e-4)
    std_Df_acc_sf_z: float = _AS.key("-", "accelerometer z scale factor error std", "std", ex=2e-4)
    std_Domg_gyro_const_x: float = _IX.key("rad/s", "gyro x random constant (turn-on) bias std",
                                           "std", default=0.0, ext=True)
    std_Domg_gyro_const_y: float = _IX.key("rad/s", "gyro y random constant (turn-on) bias std",
                                           "std", default=0.0, ext=True)
    std_Domg_gyro_const_z: float = _IX.key("rad/s", "gyro z random constant (turn-on) bias std",
                                           "std", default=0.0, ext=True)
    std_Df_acc_const_x: float = _IX.key("m/s^2", "accelerometer x random constant bias std",
                                        "std", default=0.0, ext=True)
    std_Df_acc_const_y: float = _IX.key("m/s^2", "accelerometer y random constant bias std",
                                        "std", default=0.0, ext=True)
    std_Df_acc_const_z: float = _IX.key("m/s^2", "accelerometer z random constant bias std",
                                        "std", default=0.0, ext=True)
    std_gyro_misalign_deg_x: float = _IX.key("deg", "gyro triad misalignment std about x", "std",
                                             default=0.0, ext=True)
    std_gyro_misalign_deg_y: float = _IX.key("deg", "gyro triad misalignment std about y", "std",
                                             default=0.0, ext=True)
    std_gyro_misalign_deg_z: float = _IX.key("deg", "gyro triad misalignment std about z", "std",
                                             default=0.0, ext=True)
    std_acc_misalign_deg_x: float = _IX.key("deg", "accelerometer triad misalignment std about x",
                                            "std", default=0.0, ext=True)
    std_acc_misalign_deg_y: float = _IX.key("deg", "accelerometer triad misalignment std about y",
                                            "std", default=0.0, ext=True)
    std_acc_misalign_deg_z: float = _IX.key("deg", "accelerometer triad misalignment std about z",
                                            "std", default=0.0, ext=True)


_EGN = Section("Gyro continuous measurement noise, angular random walk (mn_gyro)")
_EGB = Section("Gyro bias (Domg_gyro_bias)")
_EAN = Section("Accelerometer continuous measurement noise (mn_acc)")
_EAB = Section("Accelerometer bias (Df_acc_bias)")
_ESF = Section("IMU scale-factor and misalignment states (navlab extension, off by default)")


def _axes_keys(fmt: str, unit: str, what: str, check: str, default: float) -> dict:
    """``{fmt.format(a): key}`` for a = x, y, z (estimator.ini keys of an optional block)."""
    return {fmt.format(a): _ESF.key(unit, what.format(a), check, default=default, ext=True)
            for a in "xyz"}


class Imu:
    """The IMU definition (module docstring).

    ``parts``: ``{"gyro": (bias block, measured file stem, true-increment names in the sim
    store), "acc": ...}``, in state order.
    """

    name = "IMU"
    tv_file = "IMU_tv.txt"
    value_files = (("sav_delta_theta_gyro_m.txt", 3), ("sav_delta_v_acc_m.txt", 3))
    #: the physical range of each measurement file (increment / sample interval, per axis)
    limits = {
        "sav_delta_theta_gyro_m.txt": Limit(
            "rate", "angular rate (increment / sample interval, per axis)", 0.0,
            2000 * math.pi / 180.0, "rad/s",
            "2000 deg/s: the largest measurement range of common gyros (MEMS +-2000 deg/s; "
            "navigation and tactical grade +-400..1000 deg/s)"),
        "sav_delta_v_acc_m.txt": Limit(
            "rate", "specific force (increment / sample interval, per axis)", 0.0, 50 * G0,
            "m/s^2", "50 g: above the range of navigation-grade (+-40 g) and MEMS (+-16..24 g) "
            "accelerometers"),
    }
    sim_config = IMUSimConfig
    available_meaning = "simulate IMU errors and measurements (0 or 1)"
    gyro = BiasModel("gyro", "Domg_gyro_bias", ("x", "y", "z"), ("x", "y", "z"), "rad/s", "deg/h",
                     DEG_PER_H, tuple(f"std_Domg_gyro_bias_{a}" for a in "xyz"),
                     tuple(f"T_Domg_gyro_bias_{a}" for a in "xyz"), BiasFigures(31, 37, 53, 61),
                     white_keys=tuple(f"pd_mn_gyro_{a}" for a in "xyz"), coupling="rate",
                     sim_tv="IMU_tv")
    acc = BiasModel("acc", "Df_acc_bias", ("x", "y", "z"), ("x", "y", "z"), "m/s^2", "mg", MG,
                    tuple(f"std_Df_acc_bias_{a}" for a in "xyz"),
                    tuple(f"T_Df_acc_bias_{a}" for a in "xyz"), BiasFigures(32, 38, 54, 62),
                    white_keys=tuple(f"pd_mn_acc_{a}" for a in "xyz"), coupling="force",
                    sim_tv="IMU_tv")
    gyro_sf = BiasModel("gyro_sf", "Domg_gyro_sf", ("x", "y", "z"), ("x", "y", "z"), "-", "ppm",
                        PPM, tuple(f"std_Domg_gyro_sf_{a}" for a in "xyz"),
                        tuple(f"T_Domg_gyro_sf_{a}" for a in "xyz"),
                        BiasFigures(81, 83, 85, None), coupling="rate_sf", sim_tv="IMU_tv",
                        title="gyro scale factor")
    acc_sf = BiasModel("acc_sf", "Df_acc_sf", ("x", "y", "z"), ("x", "y", "z"), "-", "ppm", PPM,
                       tuple(f"std_Df_acc_sf_{a}" for a in "xyz"),
                       tuple(f"T_Df_acc_sf_{a}" for a in "xyz"),
                       BiasFigures(82, 84, 86, None), coupling="force_sf", sim_tv="IMU_tv",
                       title="accelerometer scale factor")
    gyro_mis = BiasModel("gyro_mis", "gyro_misalign", ("x", "y", "z"), ("x", "y", "z"), "rad",
                         "deg", 1.0 / _DEG, tuple(f"std_gyro_misalign_deg_{a}" for a in "xyz"),
                         tuple(f"T_gyro_misalign_{a}" for a in "xyz"),
                         BiasFigures(87, 89, 91, None), ini_scale=_DEG, coupling="rate_mis",
                         sim_tv="IMU_tv", title="gyro misalignment")
    acc_mis = BiasModel("acc_mis", "acc_misalign", ("x", "y", "z"), ("x", "y", "z"), "rad",
                        "deg", 1.0 / _DEG, tuple(f"std_acc_misalign_deg_{a}" for a in "xyz"),
                        tuple(f"T_acc_misalign_{a}" for a in "xyz"),
                        BiasFigures(88, 90, 92, None), ini_scale=_DEG, coupling="force_mis",
                        sim_tv="IMU_tv", title="accelerometer misalignment")
    #: the optional blocks and the estimator.ini flag that switches each pair on
    optional = (("estimate_IMU_scale_factors", (gyro_sf, acc_sf)),
                ("estimate_IMU_misalignment", (gyro_mis, acc_mis)))
    parts = {"gyro": (gyro, "sav_delta_theta_gyro_m", ("sav_delta_theta_true", "sav_delta_theta")),
             "acc": (acc, "sav_delta_v_acc_m", ("sav_delta_v_true", "sav_delta_v"))}
    #: the white-noise and bias keys are IMU_sim.ini's (declared once there), in estimator.ini's
    #: sections; then the optional blocks' keys (estimator.ini only)
    est_keys = (
        same_keys(IMUSimConfig, gyro.white_keys, _EGN.title)
        + same_keys(IMUSimConfig, gyro.std_keys + gyro.T_keys, _EGB.title)
        + same_keys(IMUSimConfig, acc.white_keys, _EAN.title)
        + key_fields(pd_mn_acc_per_speed=_EAN.key(
            "m/s^(3/2) per m/s", "accelerometer noise density per m/s of speed, added in "
            "quadrature on every axis: sqrt(pd_mn_acc^2 + (this |v_EB|)^2), |v_EB| the "
            "navigation state's speed (vibration and hand motion that grow with the motion); 0: "
            "none", "std", default=0.0, ext=True))
        + same_keys(IMUSimConfig, acc.std_keys + acc.T_keys, _EAB.title, {
            f"std_Df_acc_bias_{a}": f"accelerometer {a} bias std (incl. misalignment)"
            for a in "xyz"})
        + key_fields(
        estimate_IMU_scale_factors=_ESF.key(
            "-", "estimate the gyro and accelerometer scale-factor errors (1) or not (0)",
            "flag01", default=0, ext=True),
        **_axes_keys("std_Domg_gyro_sf_{}", "-", "gyro {} scale factor error std", "std", 1e-4),
        **_axes_keys("T_Domg_gyro_sf_{}", "s", "gyro {} scale factor time constant (inf: "
                     "random constant)", "T", float("inf")),
        **_axes_keys("std_Df_acc_sf_{}", "-", "accelerometer {} scale factor error std", "std",
                     2e-4),
        **_axes_keys("T_Df_acc_sf_{}", "s", "accelerometer {} scale factor time constant (inf: "
                     "random constant)", "T", float("inf")),
        estimate_IMU_misalignment=_ESF.key(
            "-", "estimate the gyro and accelerometer triad misalignments (1) or not (0)",
            "flag01", default=0, ext=True),
        **_axes_keys("std_gyro_misalign_deg_{}", "deg", "gyro triad misalignment std about {}",
                     "std", 0.05),
        **_axes_keys("T_gyro_misalign_{}", "s", "gyro misalignment time constant about {} "
                     "(inf: random constant)", "T", float("inf")),
        **_axes_keys("std_acc_misalign_deg_{}", "deg",
                     "accelerometer triad misalignment std about {}", "std", 0.05),
        **_axes_keys("T_acc_misalign_{}", "s", "accelerometer misalignment time constant about "
                     "{} (inf: random constant)", "T", float("inf")),
        ))

    @property
    def files(self):
        """``(time-vector file, ((measurement file, columns), ...))`` as in guide D.2.1."""
        return self.tv_file, self.value_files

    @property
    def bias_models(self) -> tuple[BiasModel, BiasModel]:
        """The gyro and accelerometer bias blocks (always in the state)."""
        return (self.gyro, self.acc)

    def part_limit(self, group: str):
        """The physical range (:class:`navlab.core.datafiles.Limit`) of the measurement file of
        the IMU part ``group`` (``gyro``, ``acc``)."""
        return self.limits[self.parts[group][1] + ".txt"]

    @property
    def optional_models(self) -> tuple[BiasModel, ...]:
        """The optional blocks (scale factors, misalignments), in state order."""
        return tuple(b for _, pair in self.optional for b in pair)

    def state_models(self, cfg=None) -> tuple[BiasModel, ...]:
        """The IMU's blocks of the error state for estimator.ini ``cfg``: the biases, then the
        optional blocks its flags switch on (None: the biases only)."""
        out = self.bias_models
        for flag, pair in self.optional:
            if cfg is not None and int(getattr(cfg, flag, 0) or 0) == 1:
                out = out + pair
        return out

    @property
    def gyro_stem(self) -> str:
        """Stem of the gyro increment file (``sav_delta_theta_gyro_m``)."""
        return self.parts[self.gyro.group][1]

    @property
    def acc_stem(self) -> str:
        """Stem of the accelerometer increment file (``sav_delta_v_acc_m``)."""
        return self.parts[self.acc.group][1]

    def __repr__(self) -> str:
        return "<Imu IMU>"


IMU = Imu()
