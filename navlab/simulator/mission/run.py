"""A working directory's mission: plan it, hand it to the simulator, tell its sensors' availability.

``plan_mission(workdir)`` reads ``mission.ini`` and simulator.ini (the start point, attitude and
speed, the grid ``sim_starttime``, ``sim_stoptime``, ``h``), builds the track and steers the
vehicle along it (:mod:`.guidance`).  The simulator then integrates ``plan.trajrate()`` instead
of trajrate.py / Trajrate.m and keeps only the measurements ``plan.available(sensor, steps)``
allows (docs/mission-planning.md).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from navlab.core.errors import ConfigError
from navlab.core.workdir import find_file_ci
from navlab.simulator.mission import availability as AV
from navlab.simulator.mission.guidance import GuidedRun, guide
from navlab.simulator.mission.path import map_from_geodetic
from navlab.simulator.mission.plan import Track, build_track
from navlab.simulator.mission.spec import MISSION_NAME, MissionSpec, read_mission

__all__ = ["MissionPlan", "PlanResult", "find_mission", "plan_mission", "plan_from_spec",
           "run_plan", "plan_report", "plan_sensors",
           "TRANSPONDER_FILE", "write_transponders"]

TRANSPONDER_FILE = "LBL_transponders.txt"
_DEG = math.pi / 180.0


def find_mission(workdir: str | os.PathLike) -> Path | None:
    """The working directory's ``mission.ini`` (any case), or None."""
    return find_file_ci(Path(workdir), MISSION_NAME)


@dataclass
class MissionPlan:
    """A planned and steered mission: ``spec``, ``track``, ``seabed`` (SeabedModel), ``run``
    (GuidedRun on the simulator grid), ``h`` [s], ``transponders`` (K, 3) map north, east,
    depth [m] (with their ``numbers``), ``usbl`` (3,) or None."""
    spec: MissionSpec
    track: Track
    seabed: AV.SeabedModel
    run: GuidedRun
    h: float
    transponders: np.ndarray
    numbers: list
    usbl: np.ndarray | None
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def path(self) -> Path:
        return self.spec.path

    def trajrate(self):
        """The trajectory description the simulator integrates
        (:class:`navlab.simulator.trajrate.TrajrateFunc`, kind ``mission``)."""
        from navlab.simulator.trajrate import TrajrateFunc
        run, h = self.run, self.h
        t0 = float(run.t[0])

        def index(t):
            k = np.rint((np.asarray(t, dtype=float) - t0) / h).astype(np.int64)
            if np.any(k < 0) or np.any(k >= len(run.omg_LB_B_a)):
                raise ConfigError("the simulator asked for a step outside the planned grid",
                                  file=self.path)
            return k

        def func(t, _h):
            k = int(index(t))
            return run.omg_LB_B_a[k].copy(), run.v_EB_B_d_a[k].copy()

        def lanes(t, _h):
            k = index(t)
            return run.omg_LB_B_a[k], run.v_EB_B_d_a[k]
        return TrajrateFunc(func, self.path, "mission", f"{self.path.name} (mission plan: "
                            f"{len(self.spec.legs)} legs, {self.track.length / 1000:.3f} km)",
                            lanes=lanes)

    def positions(self, k) -> np.ndarray:
        """(len(k), 3) map north, east [m] and depth [m] at epochs ``k``."""
        k = np.asarray(k, dtype=np.int64)
        r = self.run
        return np.column_stack((r.north[k], r.east[k], r.z[k]))

    def available(self, rule: str, k):
        """(mask, reason) of the rule ``rule`` at the epochs ``k`` (:mod:`.availability`):
        ``"always"``, ``"bottom_lock"``, ``"surface"``, ``"range"`` (any transponder in range)
        or ``"usbl"`` (always available without a [usbl] section is an error)."""
        k = np.asarray(k, dtype=np.int64)
        r, av = self.run, self.spec.availability
        if rule == "always":
            return np.ones(len(k), bool), np.zeros(len(k), np.int8)
        if rule == "bottom_lock":
            return AV.bottom_lock_mask(r.seabed[k] - r.z[k], av.DVL_max_altitude_m,
                                       av.DVL_min_altitude_m)
        if rule == "surface":
            if "surface" not in self._cache:      # needs the whole history (first-fix delay)
                self._cache["surface"] = AV.surface_mask(r.t, r.z, av.gnss_max_depth_m,
                                                         av.gnss_fix_delay_s)
            ok, why = self._cache["surface"]
            return ok[k], why[k]
        if rule == "range":
            ok = self.range_mask(k)[0].any(axis=1) if len(self.transponders) else \
                np.zeros(len(k), bool)
            return ok, np.where(ok, AV.OK, AV.OUT_OF_RANGE).astype(np.int8)
        if rule == "usbl":
            if self.usbl is None:
                raise ConfigError("a USBL sensor needs a [usbl] section in mission.ini",
                                  file=self.path)
            u = self.spec.usbl
            return AV.usbl_mask(self.positions(k), self.usbl, u.max_range_m,
                                u.cone_half_angle_deg * _DEG)
        raise ValueError(f"unknown availability rule {rule!r}")

    def range_mask(self, k):
        """(mask (len(k), K), slant ranges (len(k), K) [m]) to each transponder at epochs k."""
        return AV.range_mask(self.positions(k), self.transponders,
                             self.spec.availability.LBL_max_range_m)


def plan_mission(workdir: str | os.PathLike, sim=None) -> MissionPlan:
    """Plan the mission of ``workdir`` on its simulator grid.

    Parameters
    ----------
    workdir : the working directory (``mission.ini`` and ``simulator.ini``).
    sim : its loaded simulator.ini (None: loaded here).

    Returns
    -------
    MissionPlan

    Raises
    ------
    navlab.core.errors.NavlabError
        No mission.ini, a bad one (file:line:key), a start that is not level.
    """
    from navlab.core.config.initial import initial_state
    from navlab.simulator.trajectory import grid_steps
    workdir = Path(workdir)
    path = find_mission(workdir)
    if path is None:
        raise ConfigError(f"no {MISSION_NAME} in {workdir} (docs/mission-planning.md)",
                          file=workdir / MISSION_NAME)
    if sim is None:
        from navlab.core.config import load_config
        from navlab.sensors.configs import simulator_config
        sim = load_config(simulator_config(), workdir)
    n = grid_steps(sim.sim_starttime, sim.sim_stoptime, sim.h, file=sim.where("h")[0])
    init = initial_state(sim)
    if abs(init.roll) > 1e-9 or abs(init.pitch) > 1e-9 or abs(init.v_EB_B[1]) > 1e-12:
        raise sim.error("roll_deg", "a mission (mission.ini) starts level and without "
                        "sideways speed: set roll_deg = 0, pitch_deg = 0 and v_EB_B_y = 0")
    from navlab.simulator.stream import RunGrid
    grid = RunGrid(float(sim.sim_starttime), float(sim.h), n)
    return plan_from_spec(read_mission(path), init, grid.t0, grid.step, n)


def plan_from_spec(spec: MissionSpec, init, t0: float, h: float, n: int) -> MissionPlan:
    """:func:`plan_mission` of a parsed spec, an InitialState and a grid (t0 [s], step h [s],
    n steps)."""
    m = spec.options.control_period_s / h
    if abs(m - round(m)) > 1e-6 * max(1.0, m) or round(m) < 1:
        raise spec.error(f"control_period_s = {spec.options.control_period_s:g} s must be a "
                         f"whole number of simulator steps (h = {h:g} s)", spec.options,
                         "control_period_s")
    track = build_track(spec, init.lat, init.lon, init.yaw_north)
    seabed = AV.seabed_model(spec)
    run = guide(spec, track, seabed, init, t0, h, n)
    tp, numbers = _transponders(spec, track, seabed)
    usbl = None
    if spec.usbl is not None:
        usbl = np.array(_place(spec, spec.usbl, track) + (spec.usbl.depth_m,))
    return MissionPlan(spec, track, seabed, run, h, tp, numbers, usbl)


def _place(spec, sec, track) -> tuple[float, float]:
    """Map (north, east) [m] of a section with lat_deg/lon_deg or north_m/east_m."""
    ll = not (math.isnan(sec.lat_deg) or math.isnan(sec.lon_deg))
    ne = not (math.isnan(sec.north_m) or math.isnan(sec.east_m))
    if ll == ne:
        raise spec.error("give lat_deg and lon_deg, or north_m and east_m", sec,
                         "lat_deg" if ll else "north_m")
    if ne:
        return float(sec.north_m), float(sec.east_m)
    n, e = map_from_geodetic(track.origin, sec.lat_deg * _DEG, sec.lon_deg * _DEG)
    return float(n), float(e)


def _transponders(spec, track, seabed):
    rows, numbers = [], []
    for i, tp in enumerate(spec.transponders, 1):
        n, e = _place(spec, tp, track)
        d = float(seabed(n, e)) if math.isnan(tp.depth_m) else float(tp.depth_m)
        rows.append((n, e, d))
        num = i if math.isnan(tp.number) else int(tp.number)
        if num in numbers:
            raise spec.error(f"transponder number {num} is used twice", tp, "number")
        numbers.append(num)
    return np.array(rows, dtype=float).reshape(-1, 3), numbers


def write_transponders(plan: MissionPlan, workdir: str | os.PathLike) -> Path | None:
    """Write ``LBL_transponders.txt`` (rows: number, latitude [deg], longitude [deg], depth
    [m]) into ``workdir`` from mission.ini's transponders; None when there are none."""
    from navlab.core.datafiles import write_matrix
    from navlab.simulator.mission.path import geodetic_from_map
    if len(plan.transponders) == 0:
        return None
    lat, lon = geodetic_from_map(plan.track.origin, plan.transponders[:, 0],
                                 plan.transponders[:, 1])
    table = np.column_stack((np.array(plan.numbers, float), np.degrees(lat), np.degrees(lon),
                             plan.transponders[:, 2]))
    path = Path(workdir) / TRANSPONDER_FILE
    write_matrix(path, table)
    return path


@dataclass
class PlanResult:
    """What navlab-plan did: the ``plan``, the ``report`` text, the ``figures`` written."""
    plan: MissionPlan
    report: str
    figures: list


def plan_sensors(workdir) -> list:
    """(name, availability rule) of the aiding sensors simulator.ini simulates."""
    from navlab.core.config import load_config
    from navlab.sensors import registry
    from navlab.sensors.configs import simulator_config
    sim = load_config(simulator_config(), workdir)
    return [(d.name, d.availability) for d in registry.aiding_sensors()
            if getattr(sim, f"{d.name}_available", 0) == 1]


def run_plan(workdir: str | os.PathLike = ".", *, save=None, show: bool | None = None
             ) -> PlanResult:
    """``navlab-plan``: plan the working directory's mission, report it and draw its figure.

    Parameters
    ----------
    workdir : str or os.PathLike
        The working directory (``mission.ini``, ``simulator.ini``).
    save : str or os.PathLike, optional
        Folder for ``mission_plan.png`` (headless, Agg).
    show : bool, optional
        Open a window; None: when nothing is saved and a window may open (without a display
        the figure is saved into ``workdir``).

    Returns
    -------
    PlanResult

    Raises
    ------
    navlab.core.errors.NavlabError
        No or a bad mission.ini or simulator.ini.
    """
    workdir = Path(workdir)
    plan = plan_mission(workdir)
    sensors = plan_sensors(workdir)
    report = plan_report(plan, sensors)
    if show is None:
        from navlab.core.terminal import may_open_window
        show = save is None and may_open_window()
        if save is None and not show:
            save = workdir                  # headless: the figure goes into the directory
    figures = []
    if save is not None or show:
        from navlab.simulator.mission.figure import draw_plan
        path = None if save is None else Path(save) / "mission_plan.png"
        draw_plan(plan, sensors, path, show)
        if path is not None:
            figures.append(path)
        if show:
            import matplotlib.pyplot as plt
            plt.show()
    return PlanResult(plan, report, figures)


def plan_report(plan: MissionPlan, sensors: list) -> str:
    """The plan as text: legs with their distances, the end of the mission, the surfacings and
    the share of the run each sensor measures."""
    r = plan.run
    lines = [f"{plan.path}: {len(plan.spec.legs)} legs, {plan.track.length / 1000:.3f} km"]
    for leg, length in zip(plan.track.legs, plan.track.leg_lengths):
        hold = (f"depth {leg.depth_m:g} m" if not math.isnan(leg.depth_m)
                else f"altitude {leg.altitude_m:g} m")
        lines.append(f"  leg {leg.name}: {leg.type}, {length:.1f} m at {leg.speed_mps:g} m/s, "
                     f"{hold}")
    end = r.t_end_mission
    lines.append("mission ends at t = " + (f"{end:g} s" if end < math.inf else
                                             f"(after the run's end, t = {r.t[-1]:g} s)"))
    lines.append(f"surfacings: {len(r.surfacings)}"
                 + (" at t = " + ", ".join(f"{t:g}" for t in r.surfacings) + " s"
                    if r.surfacings else ""))
    k = np.arange(0, len(r.t), max(1, int(round(1.0 / plan.h))))
    for name, rule in sensors:
        ok = plan.available(rule, k)[0]
        lines.append(f"  {name}: available {100 * ok.mean():.1f} % of the time ({rule})")
    if len(plan.transponders):
        ok = plan.range_mask(k)[0]
        for j, num in enumerate(plan.numbers):
            lines.append(f"  LBL transponder {num}: in range {100 * ok[:, j].mean():.1f} %")
    if plan.usbl is not None:
        lines.append(f"  USBL: available {100 * plan.available('usbl', k)[0].mean():.1f} %")
    return "\n".join(lines)
