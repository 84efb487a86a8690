"""The ocean current: an environment state block (navlab extension), read by water-track velocity.

The water the vehicle moves in flows over ground with the velocity ``v_current`` (north, east;
and down with ``current_components = 3``) [m/s] in L (north/east at zero wander azimuth): a
first-order Markov process per component with std ``std_current`` and correlation time
``T_current_s`` (one correlation time for the components; 0 or inf: a random constant).  ``estimate_current = 1`` in estimator.ini puts the block in the error state
(off by default, so every working directory written before it runs as before); a measurement
that sees the current (water-track DVL velocity) names ``"current"`` in its ``reads``.

Simulated truth (``simulate_current = 1`` in simulator.ini): the Markov part with the
simulator.ini keys ``std_current`` and ``T_current_s`` plus a random constant
``std_current_const`` per component (``current_components`` of simulator.ini), every
``h_current`` seconds from ``sim_starttime``; the sim store holds ``sav_current`` (N, 2 or 3)
[m/s] (Markov + constant) at ``current_tv`` (N,) [s].
"""

from __future__ import annotations

from navlab.core.config.base import Section, key_fields
from navlab.sensors.base import BiasFigures, StateBlock

__all__ = ["CURRENT"]

_E = Section("Ocean current state (navlab extension, off by default)")
_S = Section("Simulated ocean current (navlab extension, off by default)")

#: the ocean current block (module docstring)
CURRENT = StateBlock(
    "current", "current", ("north", "east", "down"), ("N", "E", "D"), "m/s", "m/s", 1.0,
    ("std_current",) * 3, ("T_current_s",) * 3,
    BiasFigures(111, 112, None, None), sim_tv="current_tv", title="ocean current",
    kind="environment", switch="estimate_current", dim_key="current_components",
    dim_mode="first", dim_choices=(2, 3),
    est_keys=key_fields(
        estimate_current=_E.key("-", "estimate the ocean current (1) or not (0)",
                                "flag01", default=0, ext=True),
        current_components=_E.key("-", "ocean current states: 2 (north, east) or 3 (north, "
                                  "east, down)", "count", default=2, ext=True),
        std_current=_E.key("m/s", "ocean current std per component", "std",
                           default=0.2, ext=True),
        T_current_s=_E.key("s", "ocean current correlation time (inf: constant current)", "T",
                           default=3600.0, ext=True)),
    sim_keys=key_fields(
        simulate_current=_S.key("-", "simulate an ocean current (1) or not (0)", "flag01",
                                default=0, ext=True),
        current_components=_S.key("-", "components of the simulated current: 2 (north, east) "
                                  "or 3 (north, east, down)", "count", default=2, ext=True),
        std_current=_S.key("m/s", "varying part: std per component", "std",
                           default=0.05, ext=True),
        T_current_s=_S.key("s", "varying part: correlation time", "T", default=3600.0,
                           ext=True),
        std_current_const=_S.key("m/s", "random constant part: std per component",
                                 "std", default=0.2, ext=True),
        h_current=_S.key("s", "time step of the simulated current", "step", default=1.0,
                         ext=True)),
    sim_switch="simulate_current",
    sim_std_keys=("std_current",) * 3, sim_T_keys=("T_current_s",) * 3,
    sim_const_keys=("std_current_const",) * 3, sim_h_key="h_current")
