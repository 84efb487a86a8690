"""Closed-loop guidance: the planned track turned into the simulator's trajectory rates.

Every ``control_period_s`` (a whole number m of simulator steps) the guidance reads the true
state the simulator's own integrator (:func:`navlab.simulator.trajectory.integrate_piece`)
reached, and commands

* a yaw rate: the track's curvature times the speed (taken a little ahead, so the turn starts
  as the arc does) plus ``K_PSI`` times the heading error to the line-of-sight heading
  ``psi_track - atan(cross_track / look_ahead)`` (look-ahead at least ``LOOK_AHEAD_S`` of
  travel: a damped loop whose yaw acceleration stays within the limit): the cross-track
  correction that keeps the vehicle on the map's straight lines despite Earth curvature and
  transport rate;
* a forward acceleration ``K_U (speed_leg - u)`` and a vertical one from the depth error
  (``K_Z``, ``K_W``), within the vehicle's limits.

Inside the period the body rates move toward the commands step by step at the largest yaw
acceleration and jerk, so ``omg_LB_B_a`` and ``v_EB_B_d_a`` are continuous and the IMU has no
steps.  The body stays level (roll and pitch 0); depth changes by a vertical body velocity.
Because the simulator integrates the same rates with the same integrator from the same state,
bit for bit, its trajectory is the one steered here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navlab.simulator.mission.path import Segment, map_from_geodetic, wrap_pi
from navlab.simulator.trajectory import TrajectoryCarry, initial_frames, integrate_piece

__all__ = ["GuidedRun", "guide", "K_PSI", "K_U", "K_Z", "K_W", "CLIMB", "SURFACED", "NORMAL",
           "RUN_OUT"]

K_PSI = 0.3         # 1/s: heading error -> yaw rate
K_U = 0.2           # 1/s: speed error -> forward acceleration
K_Z = 0.05          # 1/s: depth error -> vertical speed
K_W = 0.3           # 1/s: vertical speed error -> vertical acceleration
#: s: the look-ahead distance is at least this many seconds of travel
LOOK_AHEAD_S = 10.0
NORMAL, CLIMB, SURFACED = 0, 1, 2
#: the leg index of the straight run-out after the last leg (sim_stoptime after the mission)
RUN_OUT = -1
_DEG = math.pi / 180.0


@dataclass
class GuidedRun:
    """The steered run on the simulator grid (N steps, N+1 epochs).

    ``omg_LB_B_a``, ``v_EB_B_d_a`` (N, 3) [rad/s, m/s^2]: the rates per step (the trajectory
    description the simulator integrates).  Epoch histories (N+1,): ``t`` [s], ``north``,
    ``east`` [m] (map), ``z`` [m], ``seabed`` [m] (depth under the vehicle).  Control-epoch
    histories (one per guidance period): ``tc`` [s], ``psi`` [rad], ``cross_track`` [m],
    ``along`` [m] (arc length along the segment),
    ``leg`` (index, RUN_OUT after the mission), ``segment``, ``mode`` (NORMAL, CLIMB,
    SURFACED), ``on_line`` (True on a straight segment).  ``t_end_mission`` [s]: when the last
    leg ended (inf: not within the run); ``surfacings`` the times the surface was reached [s].
    """
    omg_LB_B_a: np.ndarray
    v_EB_B_d_a: np.ndarray
    t: np.ndarray
    north: np.ndarray
    east: np.ndarray
    z: np.ndarray
    seabed: np.ndarray
    tc: np.ndarray
    psi: np.ndarray
    cross_track: np.ndarray
    along: np.ndarray
    leg: np.ndarray
    segment: np.ndarray
    mode: np.ndarray
    on_line: np.ndarray
    t_end_mission: float
    surfacings: list


def _ramp(prev: float, cmd: float, step: float, k: int) -> np.ndarray:
    """``k`` values moving from ``prev`` toward ``cmd`` by at most ``step`` each."""
    j = np.arange(1, k + 1, dtype=float) * step
    d = cmd - prev
    return prev + np.sign(d) * np.minimum(abs(d), j)


def _heading(R_EL: np.ndarray, R_LB: np.ndarray) -> float:
    """Heading of the body x axis from true north [rad] (E axes: x to the North Pole)."""
    x = R_EL @ R_LB[:, 0]
    n = -R_EL[:, 2]
    lat = math.atan2(n[0], math.hypot(n[1], n[2]))
    lon = math.atan2(n[1], -n[2])
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    north = cl * x[0] - sl * so * x[1] + sl * co * x[2]
    east = co * x[1] + so * x[2]
    return math.atan2(east, north)


def _map_points(origin, R_EL: np.ndarray):
    n = -R_EL[:, :, 2]
    lat = np.arctan2(n[:, 0], np.hypot(n[:, 1], n[:, 2]))
    lon = np.arctan2(n[:, 1], -n[:, 2])
    return map_from_geodetic(origin, lat, lon)


def guide(spec, track, seabed, init, t0: float, h: float, n: int) -> GuidedRun:
    """Steer the vehicle along ``track`` for the ``n`` steps of the simulator grid.

    Parameters
    ----------
    spec : MissionSpec; track : Track (its map origin is the start point); seabed :
        SeabedModel (depth [m] of map north/east [m]).
    init : InitialState of simulator.ini (the start: level, at ``track.origin``).
    t0 : sim_starttime [s]; h : the grid's step [s]; n : its number of steps.

    Returns
    -------
    GuidedRun
        The rates per step and the histories (its docstring).
    """
    m = max(1, int(round(spec.options.control_period_s / h)))
    ln, le, lp = track.segments[-1].end()
    segs = list(track.segments) + [Segment(ln, le, lp, 1e12, 0.0, RUN_OUT)]
    st = _Steering(spec, segs, seabed, t0, h, m)
    R_EL0, z0, R_LB0, v0 = initial_frames(init)
    carry = TrajectoryCarry(R_EL0, z0, R_LB0, v0, 0)
    omg, vd = np.zeros((n, 3)), np.zeros((n, 3))
    north, east, z = np.zeros(n + 1), np.zeros(n + 1), np.empty(n + 1)
    z[0] = z0
    rec = {k: [] for k in ("tc", "psi", "xt", "s", "leg", "seg", "mode")}
    for a in range(0, n, m):
        b = min(n, a + m)
        t = t0 + a * h
        seg, e = st.progress(north[a], east[a], t)
        st.surfacing(t, carry.z)
        psi = _heading(carry.R_EL, carry.R_LB)
        omg[a:b, 2], vd[a:b, 0], vd[a:b, 2] = st.commands(seg, e, psi, carry, north[a],
                                                         east[a], b - a)
        traj = integrate_piece(carry, t0 + h * np.arange(a, b + 1, dtype=float), omg[a:b],
                               vd[a:b], n, h, angles=False)
        nn, ee = _map_points(track.origin, traj.R_EL[1:])
        north[a + 1:b + 1], east[a + 1:b + 1], z[a + 1:b + 1] = nn, ee, traj.z[1:]
        for key, val in (("tc", t), ("psi", psi), ("xt", e), ("s", st.s), ("leg", seg.leg),
                         ("seg", st.i), ("mode", st.mode)):
            rec[key].append(val)
    segarr = np.array(rec["seg"], dtype=np.int64)
    kap = np.array([sg.kappa for sg in segs])
    return GuidedRun(omg, vd, t0 + h * np.arange(n + 1, dtype=float), north, east, z,
                     np.asarray(seabed(north, east)), np.array(rec["tc"]),
                     np.array(rec["psi"]), np.array(rec["xt"]), np.array(rec["s"]),
                     np.array(rec["leg"], dtype=np.int64), segarr,
                     np.array(rec["mode"], dtype=np.int8), kap[segarr] == 0.0, st.t_end,
                     st.surfacings)


class _Steering:
    """The guidance's state between periods: the segment ``i`` and arc length ``s`` reached,
    the surfacing ``mode``, the last commanded yaw rate ``r`` [rad/s] and accelerations
    ``a_u``, ``a_w`` [m/s^2]."""

    def __init__(self, spec, segs, seabed, t0: float, h: float, m: int):
        self.opt, self.veh, self.av, self.legs = (spec.options, spec.vehicle,
                                                  spec.availability, spec.legs)
        self.segs, self.seabed, self.h, self.m = segs, seabed, h, m
        self.r = self.a_u = self.a_w = 0.0
        self.r_max = self.veh.max_turn_rate_deg_s * _DEG
        self.alpha = self.veh.max_yaw_accel_deg_s2 * _DEG
        self.every = self.opt.surface_every_min * 60.0
        self.next_surf = t0 + self.every if self.every > 0 else math.inf
        self.mode, self.t_surf, self.surfacings, self.t_end = NORMAL, 0.0, [], math.inf
        self.i, self.s = 0, 0.0

    def progress(self, N: float, E: float, t: float):
        """(segment, cross-track [m]) at map point N, E [m], moving on to the next segments
        once past their end (a leg with ``surface_at_end`` ending starts a climb)."""
        segs = self.segs
        self.s, e = segs[self.i].project(N, E, self.s)
        while self.s >= segs[self.i].length and self.i < len(segs) - 1:
            prev_leg = segs[self.i].leg
            self.s -= segs[self.i].length
            self.i += 1
            self.s, e = segs[self.i].project(N, E, self.s)
            if (segs[self.i].leg != prev_leg and self.legs[prev_leg].surface_at_end == 1
                    and self.mode == NORMAL):
                self.mode = CLIMB
            if segs[self.i].leg == RUN_OUT and self.t_end == math.inf:
                self.t_end = t
        return segs[self.i], e

    def surfacing(self, t: float, z: float) -> None:
        """The surfacing schedule at time t [s] and depth z [m]."""
        if t >= self.next_surf:
            self.next_surf += self.every * max(1.0, math.floor((t - self.next_surf)
                                                               / self.every) + 1)
            if self.mode == NORMAL:
                self.mode = CLIMB
        if self.mode == CLIMB and z <= self.av.gnss_max_depth_m:
            self.mode, self.t_surf = SURFACED, t
            self.surfacings.append(t)
        elif self.mode == SURFACED and t - self.t_surf >= self.opt.surface_duration_s:
            self.mode = NORMAL

    def commands(self, seg, e: float, psi: float, carry, N: float, E: float, k: int):
        """The ``k`` steps' yaw rate [rad/s], forward and vertical accelerations [m/s^2]."""
        opt, veh, av, h = self.opt, self.veh, self.av, self.h
        v, zk = carry.v_EB_B, carry.z
        u, w = float(v[0]), float(v[2])
        leg = self.legs[seg.leg] if seg.leg != RUN_OUT else self.legs[-1]
        # heading: line of sight to the track, the next segment's curvature taken ahead
        delta = max(opt.look_ahead_m, LOOK_AHEAD_S * u)
        psi_t = seg.psi0 + seg.kappa * self.s
        k_next = self.segs[self.i + 1].kappa if self.i + 1 < len(self.segs) else 0.0
        tau = 0.5 * abs(u * (k_next - seg.kappa)) / self.alpha + 0.5 * self.m * h
        kff = k_next if seg.length - self.s <= max(u, 0.0) * tau else seg.kappa
        psi_d = psi_t - math.atan(e / delta)
        r_cmd = min(self.r_max, max(-self.r_max, kff * u + K_PSI * wrap_pi(psi_d - psi)))
        # speed and depth
        a_cmd = min(veh.max_accel_mps2, max(-veh.max_accel_mps2, K_U * (leg.speed_mps - u)))
        if self.mode != NORMAL:
            z_t = av.surface_depth_m
        elif not math.isnan(leg.depth_m):
            z_t = leg.depth_m
        else:
            z_t = float(self.seabed(N, E)) - leg.altitude_m
        w_t = min(veh.dive_rate_mps, max(-veh.climb_rate_mps, K_Z * (z_t - zk)))
        aw_cmd = min(veh.max_vert_accel_mps2, max(-veh.max_vert_accel_mps2, K_W * (w_t - w)))
        rr = _ramp(self.r, r_cmd, self.alpha * h, k)
        au = _ramp(self.a_u, a_cmd, veh.max_jerk_mps3 * h, k)
        aw = _ramp(self.a_w, aw_cmd, veh.max_jerk_mps3 * h, k)
        self.r, self.a_u, self.a_w = float(rr[-1]), float(au[-1]), float(aw[-1])
        return rr, au, aw
