"""The Simulator's general ini file ``simulator.ini`` (guide 3.5, E.1.1): its keys, in parts.

simulator.ini is assembled by :mod:`navlab.sensors.configs`: :data:`SIM_HEAD` (interval and step),
then one ``<sensor>_available`` key per registered sensor, then :data:`SIM_TAIL` (files, seed, plot,
navlab extensions, the initial state, :data:`BASE_MOTION_KEYS`).  The sensors' own files
(``IMU_sim.ini``, ``posm_sim.ini``, ...) are defined with each sensor (navlab/sensors/);
:func:`rate_keys` gives every one of them the guide's two rate keys.  navlab extensions (UNIX
start time, raw position wild points, the base motion) are optional.
"""

from __future__ import annotations

from navlab.core.config.base import KeyFields, Section, key_fields
from navlab.core.config.initial import initial_state_keys

__all__ = ["SIM_HEAD", "SIM_TAIL", "BASE_MOTION_KEYS", "DEFAULT_MAX_MEMORY_MB", "DEFAULT_MAX_SIM_STEPS",
           "sim_cross_check", "rate_keys", "available_key"]

_G = Section("General parameters")
_X = Section("navlab extensions (optional)")
_M = Section("Base motion: oscillation and vibration superposed on the trajectory (optional, "
             "docs/alignment.md)")

#: default of ``max_memory_MB`` (simulator.ini and estimator.ini) [MB]
DEFAULT_MAX_MEMORY_MB = 1000.0
#: default of ``max_sim_steps`` (simulator.ini): 2e8 steps = 23 days at 100 Hz, about 160 GB
DEFAULT_MAX_SIM_STEPS = 2e8

SIM_HEAD: KeyFields = key_fields(
    sim_starttime=_G.key("s", "start of the simulated interval", ex=0),
    sim_stoptime=_G.key("s", "end of the simulated interval", ex=240),
    h=_G.key("s", "simulator time-step length", "step", ex=0.1),
)

SIM_TAIL: KeyFields = key_fields(
    save_sim_data_to_files=_G.key(
        "-", "save the simulated data to files for the Estimator (0 or 1)", "flag01", ex=1),
    random_seed=_G.key(
        "-", "seed of all measurement and process noise (integer; 0: seed from the clock)",
        "seed", ex=1977),
    skip_simulation_plot=_G.key(
        "-", "skip the plot menu at the end of the simulation (0 or 1)", "flag01", ex=0),
    start_time_unix=_X.key("s", "UNIX time (since 1970-01-01) of t = 0", default=0.0, ext=True),
    raw_posm_wildpoint_fraction=_X.key(
        "-", "fraction of the raw position measurements made wild points", "fraction",
        default=0.02, ext=True),
    raw_posm_wildpoint_size_m=_X.key(
        "m", "std of the horizontal offset of a raw position wild point", "nonneg", default=25.0,
        ext=True),
    max_memory_MB=_X.key(
        "MB", "memory the run's histories may take; longer runs are simulated in pieces that "
        "fit (docs/performance.md)", "positive", default=DEFAULT_MAX_MEMORY_MB, ext=True),
    max_sim_steps=_X.key(
        "-", "most simulator steps a run may have ((sim_stoptime - sim_starttime) / h): a "
        "guard against a mistyped h or sim_stoptime; raise it for a longer run on purpose "
        "(docs/guarantees.md)", "positive", default=DEFAULT_MAX_SIM_STEPS, ext=True),
) + initial_state_keys("Trajectory initialization")


def _oscillation_keys(name: str, what: str, unit: str, period: float) -> KeyFields:
    """``base_<name>_amplitude_<unit>``, ``base_<name>_period_s``, ``base_<name>_phase_deg``."""
    return key_fields(**{
        f"base_{name}_amplitude_{unit}": _M.key(
            unit, f"amplitude of the {what} oscillation added to the trajectory's (0: none)",
            "nonneg", default=0.0, ext=True),
        f"base_{name}_period_s": _M.key(
            "s", f"period of the {what} oscillation", "positive", default=period, ext=True),
        f"base_{name}_phase_deg": _M.key(
            "deg", f"phase of the {what} oscillation at sim_starttime (A sin(2 pi (t - "
            "sim_starttime) / period + phase))", default=0.0, ext=True),
    })


#: the base-motion keys of simulator.ini (all off by default: navlab.simulator.basemotion)
BASE_MOTION_KEYS: KeyFields = (
    _oscillation_keys("roll", "roll", "deg", 8.0) + _oscillation_keys("pitch", "pitch", "deg", 6.0)
    + _oscillation_keys("yaw", "yaw", "deg", 20.0) + _oscillation_keys("heave", "heave (depth)",
                                                                       "m", 7.0)
    + key_fields(
        base_random_phase=_M.key(
            "-", "draw the four phases uniformly in [0, 360) deg from random_seed instead of "
            "the base_*_phase_deg keys (0 or 1)", "flag01", default=0, ext=True),
        vib_std_rate_deg_s=_M.key(
            "deg/s", "random angular vibration: std of each roll, pitch, yaw rate (band-limited, "
            "flat spectrum between vib_freq_low_Hz and vib_freq_high_Hz; 0: none)", "std",
            default=0.0, ext=True),
        vib_std_acc_horizontal=_M.key(
            "m/s^2", "random linear vibration: std of the acceleration along each horizontal L "
            "axis (0: none)", "std", default=0.0, ext=True),
        vib_std_acc_vertical=_M.key(
            "m/s^2", "random linear vibration: std of the vertical acceleration (0: none)", "std",
            default=0.0, ext=True),
        vib_freq_low_Hz=_M.key(
            "Hz", "lower edge of the vibration band", "positive", default=5.0, ext=True),
        vib_freq_high_Hz=_M.key(
            "Hz", "upper edge of the vibration band (> vib_freq_low_Hz)", "positive",
            default=30.0, ext=True),
        vib_components=_M.key(
            "-", "sinusoids per vibration axis (random frequencies in the band, random phases)",
            "count", default=16, ext=True),
    ))

SIM_TAIL = SIM_TAIL + BASE_MOTION_KEYS


def available_key(sensor: str, meaning: str, optional: bool = False) -> KeyFields:
    """The ``<sensor>_available`` key of simulator.ini (required, as in the guide's E.1.1).

    Parameters
    ----------
    sensor : str
        The sensor's name (``IMU``, ``posm``, ...).
    meaning : str
        The key's meaning (templates and docs), from the sensor's definition.
    optional : bool
        A navlab extension's sensor: the key may be absent (default and template value 0), so
        working directories written before the sensor existed still load.

    Returns
    -------
    KeyFields
        The one flag key (0 or 1) in the section "General parameters".
    """
    if optional:
        return key_fields(**{f"{sensor}_available": _G.key("-", meaning, "flag01", ex=0,
                                                           default=0, ext=True)})
    return key_fields(**{f"{sensor}_available": _G.key("-", meaning, "flag01", ex=1)})


def sim_cross_check(self) -> None:
    """simulator.ini: the interval must not be empty."""
    if not self.sim_stoptime > self.sim_starttime:
        raise self.error("sim_stoptime", f"sim_stoptime = {self.sim_stoptime:g} s must be "
                         f"later than sim_starttime = {self.sim_starttime:g} s")
    vib = (self.vib_std_rate_deg_s, self.vib_std_acc_horizontal, self.vib_std_acc_vertical)
    if any(v > 0 for v in vib) and not self.vib_freq_high_Hz > self.vib_freq_low_Hz:
        raise self.error("vib_freq_high_Hz", f"vib_freq_high_Hz = {self.vib_freq_high_Hz:g} Hz "
                         f"must be above vib_freq_low_Hz = {self.vib_freq_low_Hz:g} Hz")


def rate_keys(sensor: str, h_ex: float, note: str = "") -> tuple:
    """The two rate keys of ``<sensor>_sim.ini``: ``<sensor>_tv_from_file`` and ``h_<sensor>``
    (guide 5.1), as dataclass fields.

    Parameters
    ----------
    sensor : str
        The sensor's name, used in the keys' meanings.
    h_ex : float
        The example time step of ``h_<sensor>`` [s] (the guide's value).
    note : str
        Appended to the meaning of ``<sensor>_tv_from_file``.

    Returns
    -------
    tuple of dataclasses.Field
        ``(tv_from_file, h)``: the flag (0 or 1) and the time step [s], in the section
        "Measurement rate of the sensor"; the caller names them.
    """
    s = Section("Measurement rate of the sensor")
    return (s.key("-", f"read the {sensor} times from {sensor}_tv_desired.txt (1) or use the "
                  f"constant step h_{sensor} (0){note}", "flag01", ex=0),
            s.key("s", f"{sensor} time-step length", "step", ex=h_ex))
