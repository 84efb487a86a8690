"""A working directory of a static or moored IMU record, for alignment studies and tests.

:func:`moored_workdir` writes the simulator's inputs of a vehicle at rest on average (a
``trajrate.py`` of zero rates) with simulator.ini's base motion (docs/alignment.md, "Base motion in the simulator"):
by default :data:`MOORED_VESSEL`, the documented moored-vessel example.  Run it with
:func:`navlab.simulator.run.run_simulator` (about a second for 300 s at 100 Hz).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

__all__ = ["MOORED_VESSEL", "STATIC", "ZERO_RATES_PY", "moored_workdir"]

#: the moored-vessel example of docs/alignment.md (simulator.ini keys)
MOORED_VESSEL = {
    "base_roll_amplitude_deg": 5.0, "base_roll_period_s": 8.0,
    "base_pitch_amplitude_deg": 2.0, "base_pitch_period_s": 6.0,
    "base_yaw_amplitude_deg": 1.0, "base_yaw_period_s": 20.0,
    "base_heave_amplitude_m": 0.5, "base_heave_period_s": 7.0,
    "base_random_phase": 1,
}
#: no base motion: a static IMU
STATIC: dict = {}

#: the trajectory of a vehicle at rest relative to the Earth (on average)
ZERO_RATES_PY = '''"""At rest: no turn rate, no acceleration (navlab.simulator.moored)."""


def trajrate(t, h):
    return [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
'''


def moored_workdir(directory, *, lat_deg: float = 60.0, lon_deg: float = 10.0,
                   yaw_deg: float = 30.0, duration_s: float = 300.0, h: float = 0.01,
                   seed: int = 1, motion: dict | None = None, imu: dict | None = None,
                   simulator: dict | None = None) -> Path:
    """Write simulator.ini, IMU_sim.ini and trajrate.py of a moored (or static) IMU record.

    Only the IMU is simulated (the aiding sensors' ``<sensor>_available`` are 0); the vehicle
    rests at the surface (z = 0, level, heading ``yaw_deg``) with the base motion ``motion``.
    Other files are left alone: called on a working directory made by navlab-new
    (``navlab.templates.new_workdir("sim", directory)``) it keeps that one's estimator.ini and
    cov_matrix.ini, so navlab-init and navlab-est run on the record.

    Parameters
    ----------
    directory : str or Path
        The working directory (created; the three files are replaced).
    lat_deg, lon_deg : float
        Position [deg].
    yaw_deg : float
        Mean heading relative to north [deg].
    duration_s : float
        Length of the record [s] (from t = 0).
    h : float
        Simulator and IMU step [s].
    seed : int
        ``random_seed`` (IMU errors, random phases and vibration).
    motion : dict or None
        simulator.ini base-motion keys (``base_*``, ``vib_*``); None: :data:`MOORED_VESSEL`,
        ``{}`` (:data:`STATIC`): at rest.
    imu : dict or None
        IMU_sim.ini keys replacing the template's (e.g. the gyro grade: ``pd_mn_gyro_x``,
        ``std_Domg_gyro_bias_x``, ...); None: the guide's example IMU.
    simulator : dict or None
        Further simulator.ini keys (e.g. ``max_memory_MB``).

    Returns
    -------
    Path
        The working directory.

    Raises
    ------
    navlab.core.errors.ConfigError
        A value the ini files do not accept (unknown keys are a TypeError).
    """
    from navlab.core.config.base import write_config
    from navlab.sensors import registry
    from navlab.sensors.configs import sim_sensor_configs, simulator_config
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    keys = dict(sim_starttime=0.0, sim_stoptime=float(duration_s), h=float(h),
                random_seed=int(seed), skip_simulation_plot=1, save_sim_data_to_files=1,
                Latitude_deg=float(lat_deg), Longitude_deg=float(lon_deg),
                Wander_azimuth_deg=0.0, z=0.0, roll_deg=0.0, pitch_deg=0.0,
                yaw_deg=float(yaw_deg), v_EB_B_x=0.0, v_EB_B_y=0.0, v_EB_B_z=0.0,
                IMU_available=1)
    keys.update({f"{s.name}_available": 0 for s in registry.aiding_sensors()})
    keys.update(MOORED_VESSEL if motion is None else motion)
    keys.update(simulator or {})
    cfg = simulator_config()
    write_config(dataclasses.replace(cfg.example(), **keys), d / cfg.FILENAME)
    icls = sim_sensor_configs()[registry.imu().name]
    ikeys = dict(imu or {})
    ikeys.update(IMU_tv_from_file=0, h_IMU=float(h))
    write_config(dataclasses.replace(icls.example(), **ikeys), d / icls.FILENAME)
    (d / "trajrate.py").write_text(ZERO_RATES_PY)
    return d
