"""The ini keys and bias block of a velocity sensor made by name (a further DVL, a water track).

A DVL instance made at run time (:func:`navlab.sensors.dvl_bt.bottom_track_sensor`,
:func:`navlab.sensors.dvl_wt.water_track_sensor`) has keys named after it: its
``<name>_sim.ini`` (rate, white noise, first-order Markov bias and random constant per B axis)
and its estimator.ini keys (white noise and bias model per B axis), declared here once.
"""

from __future__ import annotations

from dataclasses import dataclass

from navlab.core.config.base import Section, assemble_config, key_fields
from navlab.core.config.simulator import rate_keys
from navlab.sensors.base import BiasFigures, BiasModel

__all__ = ["VelocityKeys", "velocity_keys"]


@dataclass(frozen=True)
class VelocityKeys:
    """The keys of a velocity sensor ``name``: ``white`` (std_w_<name>_x/y/z), ``sim_config``
    (its ``<name>_sim.ini`` class), ``est_keys`` (its estimator.ini keys) and ``bias`` (its
    bias block ``Dv_<name>_bias``, in B, m/s)."""

    white: tuple[str, ...]
    sim_config: type
    est_keys: tuple
    bias: BiasModel


def velocity_keys(name: str, what: str, figures, std_w: float, std_b: float,
                  T_b: float, sim_extra=()) -> VelocityKeys:
    """The keys and bias block of the velocity sensor ``name`` (module docstring).

    Parameters
    ----------
    name : str
        The sensor's name (``DVL2``, ``DVLwt``): keys ``std_w_<name>_x`` ...,
        ``std_Dv_<name>_bias_x`` ..., ``T_Dv_<name>_bias_x`` ..., ``std_Dv_<name>_const_x`` ...
    what : str
        What it is, in the ini file's header (``"DVL water track"``).
    figures : tuple of 4 int
        Its bias block's figures: estimate, estimate error, quality control, true error.
    std_w, std_b : float
        The example values (simulator) and defaults (estimator) of the white-noise and bias
        stds [m/s].
    T_b : float
        The same of the bias time constant [s].
    sim_extra : sequence of key fields, optional
        More ``<name>_sim.ini`` keys, after these (a DVL's calibration blocks' simulated
        errors: :mod:`navlab.sensors.dvl_calib`).

    Returns
    -------
    VelocityKeys
    """
    n = name
    w = tuple(f"std_w_{n}_{a}" for a in "xyz")
    sb = tuple(f"std_Dv_{n}_bias_{a}" for a in "xyz")
    tb = tuple(f"T_Dv_{n}_bias_{a}" for a in "xyz")
    sc = tuple(f"std_Dv_{n}_const_{a}" for a in "xyz")
    tv_key, h_key = rate_keys(n, 1)
    sw = Section(f"{n} white measurement noise (w_{n}), in B")
    sbs = Section(f"{n} bias (Dv_{n}_bias), first-order Markov, in B")
    sx = Section("navlab extensions (optional): random constant error")

    def model(kw):
        return {**{k: sw.key("m/s", f"white noise std, {a}", "std", **kw(std_w))
                   for k, a in zip(w, "xyz")},
                **{k: sbs.key("m/s", f"bias std, {a}", "std", **kw(std_b))
                   for k, a in zip(sb, "xyz")},
                **{k: sbs.key("s", f"bias time constant, {a}", "T", **kw(float(T_b)))
                   for k, a in zip(tb, "xyz")}}
    sim_cls = assemble_config(
        f"{n}SimConfig", f"{n}_sim.ini",
        f"{n} ({what}) simulation parameters, read by navlab-sim (navlab extension).",
        f"``{n}_sim.ini``: the {what}'s rate and error model (docs/marine.md).",
        [key_fields(**{f"{n}_tv_from_file": tv_key, f"h_{n}": h_key},
                    **model(lambda v: {"ex": v}),
                    **{k: sx.key("m/s", f"random constant error std, {a}", "std", default=0.0,
                                 ext=True) for k, a in zip(sc, "xyz")}), *sim_extra])
    est = key_fields(**model(lambda v: {"default": v, "ext": True}))
    bias = BiasModel(n, f"Dv_{n}_bias", ("x", "y", "z"), ("x", "y", "z"), "m/s", "m/s", 1.0,
                     sb, tb, BiasFigures(*figures[:4]), white_keys=w, sim_tv=f"{n}_tv")
    return VelocityKeys(w, sim_cls, est, bias)
