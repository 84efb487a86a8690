"""The Simulator's ini files (guide 3.5, 4.1.1, 5.1, 5.2.1 and Appendix E.1).

``simulator.ini`` (general parameters, trajectory initialisation) and one file per sensor
(``IMU_sim.ini``, ``posm_sim.ini``, ``depthm_sim.ini``, ``DVL_sim.ini``, ``cmps_sim.ini``) with the
sensor's rate and error model: white noise (std, or power density for the IMU), first-order Markov
bias (std and time constant, guide eq. 4.1), scale factor (std of a per-run constant).  The keys are
the guide's; navlab extensions (random constant bias, misalignment, UNIX start time, raw position
wild points) are optional and default to "off".
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from navlab.core.config.base import IniConfig, Section, load_config
from navlab.core.errors import ConfigError

__all__ = ["SimulatorConfig", "IMUSimConfig", "PosmSimConfig", "DepthmSimConfig", "DVLSimConfig",
           "CmpsSimConfig", "SimConfigs", "load_simulator_configs", "SIM_SENSOR_CLASSES"]

_G = Section("General parameters")
_X = Section("navlab extensions (optional)")
_T = Section("Trajectory initialization")


@dataclass(kw_only=True)
class SimulatorConfig(IniConfig):
    """``simulator.ini``: simulated interval and step, sensors to simulate, seed, initial state."""

    FILENAME = "simulator.ini"
    DESCRIPTION = "General simulator parameters, read by navlab-sim (guide 3.5, E.1.1)."

    sim_starttime: float = _G.key("s", "start of the simulated interval", ex=0)
    sim_stoptime: float = _G.key("s", "end of the simulated interval", ex=240)
    h: float = _G.key("s", "simulator time-step length", "step", ex=0.1)
    IMU_available: int = _G.key("-", "simulate IMU errors and measurements (0 or 1)", "flag01", ex=1)
    posm_available: int = _G.key("-", "simulate position measurements (0 or 1)", "flag01", ex=1)
    depthm_available: int = _G.key("-", "simulate depth measurements (0 or 1)", "flag01", ex=1)
    DVL_available: int = _G.key("-", "simulate DVL measurements (0 or 1)", "flag01", ex=1)
    cmps_available: int = _G.key("-", "simulate compass measurements (0 or 1)", "flag01", ex=1)
    save_sim_data_to_files: int = _G.key(
        "-", "save the simulated data to files for the Estimator (0 or 1)", "flag01", ex=1)
    random_seed: int = _G.key(
        "-", "seed of all measurement and process noise (integer; 0: seed from the clock)",
        "seed", ex=1977)
    skip_simulation_plot: int = _G.key(
        "-", "skip the plot menu at the end of the simulation (0 or 1)", "flag01", ex=0)

    start_time_unix: float = _X.key("s", "UNIX time (since 1970-01-01) of t = 0", default=0.0,
                                    ext=True)
    raw_posm_wildpoint_fraction: float = _X.key(
        "-", "fraction of the raw position measurements made wild points", "fraction",
        default=0.02, ext=True)
    raw_posm_wildpoint_size_m: float = _X.key(
        "m", "std of the horizontal offset of a raw position wild point", "nonneg", default=25.0,
        ext=True)

    Latitude_deg: float = _T.key("deg", "initial latitude", "latitude", ex=60)
    Longitude_deg: float = _T.key("deg", "initial longitude", ex=10)
    Wander_azimuth_deg: float = _T.key("deg", "initial wander azimuth angle", ex=0)
    z: float = _T.key("m", "initial depth (z = p_LB_L_z), positive below sea level", ex=50)
    roll_deg: float = _T.key("deg", "initial roll", ex=0)
    pitch_deg: float = _T.key("deg", "initial pitch", ex=0)
    yaw_deg: float = _T.key("deg", "initial yaw", ex=90)
    v_EB_B_x: float = _T.key("m/s", "initial velocity v_EB_B, x (forward)", ex=2)
    v_EB_B_y: float = _T.key("m/s", "initial velocity v_EB_B, y (starboard)", ex=0)
    v_EB_B_z: float = _T.key("m/s", "initial velocity v_EB_B, z (down)", ex=0)

    def cross_check(self) -> None:
        if not self.sim_stoptime > self.sim_starttime:
            raise self.error("sim_stoptime", f"sim_stoptime = {self.sim_stoptime:g} s must be "
                             f"later than sim_starttime = {self.sim_starttime:g} s")


def _rate(sensor: str, h_ex: float, note: str = "") -> tuple:
    s = Section("Measurement rate of the sensor")
    return (s.key("-", f"read the {sensor} times from {sensor}_tv_desired.txt (1) or use the "
                  f"constant step h_{sensor} (0){note}", "flag01", ex=0),
            s.key("s", f"{sensor} time-step length", "step", ex=h_ex))


_GN = Section("Gyro continuous measurement noise, angular random walk (mn_gyro)")
_GB = Section("Gyro bias (Domg_gyro_bias), first-order Markov")
_GS = Section("Gyro scale factor error (Domg_gyro_sf)")
_AN = Section("Accelerometer continuous measurement noise (mn_acc)")
_AB = Section("Accelerometer bias (Df_acc_bias), first-order Markov")
_AS = Section("Accelerometer scale factor error (Df_acc_sf)")
_IX = Section("navlab extensions (optional): random constant bias, misalignment")
_IMU_tv, _IMU_h = _rate("IMU", 0.1, "; only constant IMU steps are supported")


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


_PW = Section("posm white measurement noise (w_posm_dp), in L")
_PB = Section("posm bias (Dp_posm_bias), first-order Markov, in L")
_PX = Section("navlab extensions (optional): random constant error")
_posm_tv, _posm_h = _rate("posm", 5)


@dataclass(kw_only=True)
class PosmSimConfig(IniConfig):
    """``posm_sim.ini``: horizontal position measurement rate and error model."""

    FILENAME = "posm_sim.ini"
    DESCRIPTION = "Position measurement (posm) simulation parameters, read by navlab-sim (E.1.3)."

    posm_tv_from_file: int = _posm_tv
    h_posm: float = _posm_h
    std_w_posm_dp_x: float = _PW.key("m", "white noise std, L x (north at zero wander azimuth)",
                                     "std", ex=1.5)
    std_w_posm_dp_y: float = _PW.key("m", "white noise std, L y", "std", ex=1.5)
    std_posm_bias_is_depth_dependent: int = _PB.key(
        "-", "bias std grows with depth as acoustic positioning does (HPR/HiPAP) (0 or 1)",
        "flag01", ex=0)
    std_Dp_posm_bias_angle_deg: float = _PB.key(
        "deg", "angular bias uncertainty, used if depth dependent (std = depth * tan(angle))",
        "std", ex=0.3)
    std_Dp_posm_bias_x: float = _PB.key("m", "bias std, L x, used if not depth dependent", "std",
                                        ex=2)
    std_Dp_posm_bias_y: float = _PB.key("m", "bias std, L y, used if not depth dependent", "std",
                                        ex=2)
    T_Dp_posm_bias_x: float = _PB.key("s", "bias time constant, L x", "T", ex=60)
    T_Dp_posm_bias_y: float = _PB.key("s", "bias time constant, L y", "T", ex=60)
    std_Dp_posm_const_x: float = _PX.key("m", "random constant error std, L x", "std",
                                         default=0.0, ext=True)
    std_Dp_posm_const_y: float = _PX.key("m", "random constant error std, L y", "std",
                                         default=0.0, ext=True)


_DW = Section("depthm white measurement noise (w_depthm)")
_DB = Section("depthm bias (Dz_depthm_bias), first-order Markov")
_DX = Section("navlab extensions (optional): random constant error")
_depthm_tv, _depthm_h = _rate("depthm", 0.5)


@dataclass(kw_only=True)
class DepthmSimConfig(IniConfig):
    """``depthm_sim.ini``: depth measurement rate and error model (Digiquartz values)."""

    FILENAME = "depthm_sim.ini"
    DESCRIPTION = "Depth measurement (depthm) simulation parameters, read by navlab-sim (E.1.4)."

    depthm_tv_from_file: int = _depthm_tv
    h_depthm: float = _depthm_h
    std_w_depthm: float = _DW.key("m", "white noise std", "std", ex=0.02)
    std_Dz_depthm_bias: float = _DB.key("m", "bias std", "std", ex=0.15)
    T_Dz_depthm_bias: float = _DB.key("s", "bias time constant", "T", ex=100)
    std_Dz_depthm_const: float = _DX.key("m", "random constant error std", "std", default=0.0,
                                         ext=True)


_VW = Section("DVL white measurement noise (w_DVL), in B")
_VB = Section("DVL bias (Dv_DVL_bias), first-order Markov, in B")
_VS = Section("DVL scale factor error (Dv_DVL_sf)")
_VX = Section("navlab extensions (optional): random constant error, misalignment")
_DVL_tv, _DVL_h = _rate("DVL", 1)


@dataclass(kw_only=True)
class DVLSimConfig(IniConfig):
    """``DVL_sim.ini``: DVL rate and error model (RDI WorkHorse Navigator 300 kHz values)."""

    FILENAME = "DVL_sim.ini"
    DESCRIPTION = "DVL simulation parameters, read by navlab-sim (E.1.5)."

    DVL_tv_from_file: int = _DVL_tv
    h_DVL: float = _DVL_h
    std_w_DVL_x: float = _VW.key("m/s", "white noise std, x", "std", ex=6e-3)
    std_w_DVL_y: float = _VW.key("m/s", "white noise std, y", "std", ex=6e-3)
    std_w_DVL_z: float = _VW.key("m/s", "white noise std, z", "std", ex=6e-3)
    std_Dv_DVL_bias_x: float = _VB.key("m/s", "bias std, x", "std", ex=3e-3)
    std_Dv_DVL_bias_y: float = _VB.key("m/s", "bias std, y", "std", ex=3e-3)
    std_Dv_DVL_bias_z: float = _VB.key("m/s", "bias std, z", "std", ex=3e-3)
    T_Dv_DVL_bias_x: float = _VB.key("s", "bias time constant, x", "T", ex=800)
    T_Dv_DVL_bias_y: float = _VB.key("s", "bias time constant, y", "T", ex=800)
    T_Dv_DVL_bias_z: float = _VB.key("s", "bias time constant, z", "T", ex=800)
    std_Dv_DVL_sf_x: float = _VS.key("-", "scale factor error std, x", "std", ex=100e-6)
    std_Dv_DVL_sf_y: float = _VS.key("-", "scale factor error std, y", "std", ex=100e-6)
    std_Dv_DVL_sf_z: float = _VS.key("-", "scale factor error std, z", "std", ex=100e-6)
    std_Dv_DVL_const_x: float = _VX.key("m/s", "random constant error std, x", "std",
                                        default=0.0, ext=True)
    std_Dv_DVL_const_y: float = _VX.key("m/s", "random constant error std, y", "std",
                                        default=0.0, ext=True)
    std_Dv_DVL_const_z: float = _VX.key("m/s", "random constant error std, z", "std",
                                        default=0.0, ext=True)
    std_DVL_misalign_deg_x: float = _VX.key("deg", "mounting misalignment std about x", "std",
                                            default=0.0, ext=True)
    std_DVL_misalign_deg_y: float = _VX.key("deg", "mounting misalignment std about y", "std",
                                            default=0.0, ext=True)
    std_DVL_misalign_deg_z: float = _VX.key("deg", "mounting misalignment std about z", "std",
                                            default=0.0, ext=True)


_CW = Section("cmps white measurement noise (w_cmps)")
_CB = Section("cmps bias (Dyaw_cmps_bias), first-order Markov")
_CX = Section("navlab extensions (optional): random constant error")
_cmps_tv, _cmps_h = _rate("cmps", 0.4)


@dataclass(kw_only=True)
class CmpsSimConfig(IniConfig):
    """``cmps_sim.ini``: compass (yaw relative north) rate and error model (Octans values).

    The guide's example (E.1.6) lost the error keys on a page break; they are required here, with
    the values of estimator.ini as template values.
    """

    FILENAME = "cmps_sim.ini"
    DESCRIPTION = "Compass (cmps) simulation parameters, read by navlab-sim (E.1.6)."

    cmps_tv_from_file: int = _cmps_tv
    h_cmps: float = _cmps_h
    std_w_cmps_deg: float = _CW.key("deg", "white noise std", "std", ex=0.01)
    std_Dyaw_cmps_bias_deg: float = _CB.key("deg", "bias std", "std", ex=0.9)
    T_Dyaw_cmps_bias: float = _CB.key("s", "bias time constant", "T", ex=600)
    std_Dyaw_cmps_const_deg: float = _CX.key("deg", "random constant error std", "std",
                                             default=0.0, ext=True)


#: sensor name -> its simulator ini dataclass
SIM_SENSOR_CLASSES: dict[str, type[IniConfig]] = {
    "IMU": IMUSimConfig, "posm": PosmSimConfig, "depthm": DepthmSimConfig, "DVL": DVLSimConfig,
    "cmps": CmpsSimConfig,
}


@dataclass
class SimConfigs:
    """All Simulator configurations; a sensor that is not available (``<sensor>_available = 0``)
    is None."""

    simulator: SimulatorConfig
    IMU: IMUSimConfig | None
    posm: PosmSimConfig | None
    depthm: DepthmSimConfig | None
    DVL: DVLSimConfig | None
    cmps: CmpsSimConfig | None


def load_simulator_configs(workdir: str | os.PathLike) -> SimConfigs:
    """Load simulator.ini and the ini file of every available sensor from ``workdir``.

    Cross-checks: ``sim_stoptime > sim_starttime`` and every ``h_<sensor> >= h`` (a sensor step
    shorter than the simulator step is a ConfigError naming both keys and files).
    """
    sim = load_config(SimulatorConfig, workdir)
    sensors = {}
    for name, cls in SIM_SENSOR_CLASSES.items():
        if getattr(sim, f"{name}_available") != 1:
            sensors[name] = None
            continue
        cfg = load_config(cls, workdir)
        hkey = f"h_{name}"
        h_s = getattr(cfg, hkey)
        if h_s < sim.h:
            file, line = sim.where("h")
            where_h = f"{file}:{line}" if line else str(file)
            raise ConfigError(f"{hkey} = {h_s:g} s is shorter than the simulator step h = "
                              f"{sim.h:g} s ({where_h}); sensors are simulated at simulator "
                              f"steps, so {hkey} must be >= h", file=cfg.where(hkey)[0],
                              line=cfg.where(hkey)[1], key=hkey)
        sensors[name] = cfg
    return SimConfigs(simulator=sim, **sensors)
