"""A centralised choreography that never lets a UAV under a low jet (docs/BASELINES.md).

Built to answer one question about the paper's literal force law (eq. 10 in full on any
UAV within ``2 r_uav`` of a jet's axis, at any depth): can a fleet cross the paper
scenario at all without a UAV ever flying beneath another at a short gap? It rests on
four facts of that law and of the latched success criterion:

- a purely vertical move keeps every horizontal distance, so it brings no UAV into a
  jet (the scenarios keep starts and goals ``2 r_uav`` apart sideways);
- a UAV with nobody below it may tilt as it likes: its jet hits no one;
- a jet ``clear_height`` or more overhead pushes weakly (0.29 m/s^2 at 3.5 m under
  eq. 10);
- a hovering UAV counts as arrived from the start, a traveller from the moment it
  passes its goal, and either may then leave.

So every hovering UAV climbs straight up by ``climb``. Travellers leave in waves from
the front of their start slab (along the crossing direction): each descends straight
down to a lane below every start and goal, moves straight forward until clear of the
travellers still waiting, then crosses the lane with 2D ORCA (every UAV above the lane
and less than ``clear_height`` over it is a static obstacle), parks over the box until
its goal is free, takes its goal's (x, y) and climbs straight up through the goal to
above the hovering UAVs. It knows every goal and the scenario's layout: a reference for
what the literal profile allows, not a decentralised planner, and under the measured jet
(whose spreading cone reaches the lane from further away) it is slow and unsafe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from dwenv.baselines.orca import orca_velocities
from dwenv.shapes import Shape
from dwenv.validation import check_positive

# The modes of a UAV.
WAIT, DESCEND, EXIT, LANE, CLIMB, HOVER = range(6)
_FAR = 1e4  # where UAVs that take no part in the lane's ORCA are put, m


@dataclass(frozen=True)
class ChoreographyParams:
    """Settings of :class:`ChoreographyPolicy` (lengths in m, speeds in m/s, times in s).

    Attributes:
        climb: Hovering UAVs climb this far above the highest start or goal.
        lane_gap: The lane lies this far below the lowest start or goal.
        clear_height: A UAV this far above the lane no longer blocks it.
        lane_radius: Combined ORCA radius of two UAVs in the lane (and of a UAV and a
            blocking column).
        lane_speed: Speed limit in the lane.
        lane_accel: Horizontal acceleration limit in the lane, m/s^2 (at most a tilt of
            ``atan(lane_accel / g)``).
        lane_gain: Velocity-tracking gain in the lane, 1/s.
        vertical_speed: Speed of the descents and of the hovering UAVs' climb.
        goal_climb_speed: Speed of the climb through the goal.
        start_delay: No traveller leaves before this time.
        departure_clearance: A traveller leaves only with no UAV in the lane (or on its
            way down) this close to its column.
        corridor: Half-width of the way forward that must hold no waiting traveller.
        exit_speed: Forward speed of the straight move out of the start slab.
        exit_clearance: The straight move ends this far from every waiting traveller.
        goal_spacing: A traveller is let to its goal only when no traveller already let
            to its own has a goal this close.
        column_clearance: ... and no climbing UAV below ``clear_height`` is this close
            to its goal.
        climb_clearance: The climb starts only with no other UAV in the lane this close.
        repulsion_radius: UAVs in the lane closer than this push apart.
        repulsion_gain: Their push at ``2 r_uav`` apart, m/s^2.
        park_spacing: Spacing of the parking slots over the box.
        final_gap: Travellers end this far above the hovering UAVs.
        tau: ORCA's time horizon in the lane.
    """

    climb: float = 4.5
    lane_gap: float = 0.35
    clear_height: float = 3.5
    lane_radius: float = 0.5
    lane_speed: float = 1.2
    lane_accel: float = 3.0
    lane_gain: float = 4.0
    vertical_speed: float = 1.5
    goal_climb_speed: float = 2.5
    start_delay: float = 0.8
    departure_clearance: float = 0.5
    corridor: float = 0.5
    exit_speed: float = 0.8
    exit_clearance: float = 0.5
    goal_spacing: float = 0.45
    column_clearance: float = 0.4
    climb_clearance: float = 0.45
    repulsion_radius: float = 0.4
    repulsion_gain: float = 4.0
    park_spacing: float = 0.6
    final_gap: float = 1.0
    tau: float = 1.0

    def __post_init__(self):
        for f in fields(self):
            check_positive("ChoreographyParams", f.name, getattr(self, f.name))


# Fixed parts of the choreography: the stiff hold of a vertical move, the lane's height
# hold, when a descent counts as done and when a traveller starts its final approach.
_HOLD_KP, _HOLD_KD = 10.0, 6.0
_Z_RATE, _Z_GAIN = 2.0, 4.0
_EXIT_GAIN = 3.0
_APPROACH_KP, _APPROACH_KD = 6.0, 5.0
_AT_LANE_Z, _AT_LANE_VZ = 0.03, 0.3
_AT_GOAL, _STILL = 0.03, 0.15
_NEAR_GOAL = 0.4  # within this of its goal a let traveller has right of way
_APPROACH_ALONE = 0.5
_BLOCK_BELOW = 0.5  # a UAV this far below the lane is no obstacle to it
_PARK_MARGIN = 0.4  # the last parking column lies this far before the nearest goal


class ChoreographyPolicy:
    """The choreography as a :class:`dwenv.policy.Policy` (module docstring).

    Needs acceleration actions and the latched success criterion (hovering UAVs and
    arrived travellers leave their goals).
    """

    def __init__(self, params: ChoreographyParams | None = None):
        self.params = params or ChoreographyParams()
        self._keys = ("rot", "origin", "mode", "hold", "admitted", "park", "z_lane",
                      "z_hover", "z_final")

    def reset(self, config, state) -> None:
        if config.arrival_rule != "latched":
            raise ValueError(f"ChoreographyPolicy: arrival_rule = {config.arrival_rule!r}: "
                             "the choreography needs 'latched' (its UAVs leave their goals)")
        if config.action_type != "acceleration":
            raise ValueError(f"ChoreographyPolicy: action_type = {config.action_type!r}: "
                             "must be 'acceleration'")
        p = self.params
        contact = 2.0 * config.vehicle_profile.r_uav
        for name in ("lane_radius", "repulsion_radius"):
            if getattr(p, name) <= contact:
                raise ValueError(f"ChoreographyParams.{name} = {getattr(p, name)!r}: must "
                                 f"exceed 2 r_uav = {contact:g} m of vehicle "
                                 f"{config.vehicle_profile.name!r} (bodies touch there)")
        b, n = state.hovering.shape
        travel = ~state.hovering
        # the crossing frame: x along the world axis nearest to the travellers' mean
        # displacement (the scenarios' boxes and slabs are axis-aligned; a frame tilted by
        # the draw's few degrees would cut its corridors across the slab)
        shift = np.where(travel[..., None], state.goal - state.start, 0.0)[..., :2].sum(1)
        angle = np.where(travel.any(-1), np.arctan2(shift[:, 1], shift[:, 0]), 0.0)
        angle = np.round(angle / (np.pi / 2)) * (np.pi / 2)
        c, s = np.cos(angle), np.sin(angle)
        self.rot = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # frame -> world
        self.origin = state.start[..., :2].mean(1)
        start, goal = self._to_frame(state.start[..., :2]), self._to_frame(state.goal[..., :2])
        top = np.maximum(state.start[..., 2].max(-1), state.goal[..., 2].max(-1))
        bottom = np.minimum(state.start[..., 2].min(-1), state.goal[..., 2].min(-1))
        self.z_lane = bottom - p.lane_gap
        self.z_hover = top + p.climb
        self.z_final = top + p.climb + p.final_gap
        self.mode = np.where(state.hovering, HOVER, WAIT)
        self.hold = start.copy()
        self.admitted = np.zeros((b, n), dtype=bool)
        self.park = np.zeros((b, n, 2))
        for e in range(b):
            self.park[e] = self._parking(start[e], goal[e], travel[e])

    def _parking(self, start, goal, travel) -> np.ndarray:
        """Parking slots between the start slab's front and the goal slab's (columns
        ``park_spacing`` apart along the crossing, rows across the goals' span), one per
        traveller, given in (goal across, goal along) order."""
        slots = np.zeros((travel.shape[0], 2))
        trav = np.flatnonzero(travel)
        if trav.size == 0:
            return slots
        sp = self.params.park_spacing
        front, back = start[trav, 0].max(), goal[trav, 0].min()
        lo, hi = front + sp / 2, back - _PARK_MARGIN
        nx = max(1, int((back - front) / sp)) if hi > lo else 1
        xs = np.linspace(lo, hi, nx) if hi > lo else np.array([(lo + hi) / 2])
        ny = math.ceil(trav.size / nx)
        ys = np.linspace(goal[trav, 1].min(), goal[trav, 1].max(), ny)
        grid = np.array([(x, y) for y in ys for x in xs])[: trav.size]
        slots[trav[np.lexsort((goal[trav, 0], goal[trav, 1]))]] = grid
        return slots

    def _to_frame(self, xy):
        return np.einsum("bji,bnj->bni", self.rot, xy - self.origin[:, None, :])

    def _vec_to_frame(self, v):
        return np.einsum("bji,bnj->bni", self.rot, v)

    def compact(self, keep) -> None:
        """Keep the episodes that go on (:class:`dwenv.policy.Policy`)."""
        for key in self._keys:
            setattr(self, key, getattr(self, key)[keep])

    def act(self, config, state) -> np.ndarray:
        from dwenv.policy import acceleration_to_action

        p = self.params
        contact = 2.0 * config.vehicle_profile.r_uav
        pos, vel = state.uav.pos, state.uav.vel
        b, n, _ = pos.shape
        xy, vxy = self._to_frame(pos[..., :2]), self._vec_to_frame(vel[..., :2])
        goal = self._to_frame(state.goal[..., :2])
        z, vz = pos[..., 2], vel[..., 2]
        z_lane = self.z_lane[:, None]
        mode = self.mode
        self._depart(xy, state.t, mode)
        mode[(mode == DESCEND) & (np.abs(z - z_lane) < _AT_LANE_Z)
             & (np.abs(vz) < _AT_LANE_VZ)] = EXIT
        waiting_gap = _pair_gaps(xy, mode == EXIT, mode == WAIT)
        mode[(mode == EXIT) & (waiting_gap > p.exit_clearance)] = LANE
        lane = mode == LANE
        to_goal = np.linalg.norm(goal - xy, axis=-1)
        self._admit(xy, goal, z - z_lane, lane)
        lane_gap = _pair_gaps(xy, lane, lane)
        climb = (lane & self.admitted & (to_goal < _AT_GOAL)
                 & (np.linalg.norm(vxy, axis=-1) < _STILL) & (lane_gap > p.climb_clearance))
        mode[climb] = CLIMB
        self.hold[climb] = goal[climb]
        lane = mode == LANE

        # the vertical movers: a stiff (x, y) hold, a rate-limited climb or descent
        z_target = np.select([mode == WAIT, mode == DESCEND, mode == CLIMB],
                             [state.start[..., 2], np.broadcast_to(z_lane, (b, n)),
                              np.broadcast_to(self.z_final[:, None], (b, n))],
                             np.broadcast_to(self.z_hover[:, None], (b, n)))
        speed = np.where(mode == CLIMB, p.goal_climb_speed, p.vertical_speed)
        a_z = _Z_GAIN * (np.clip(_Z_RATE * (z_target - z), -speed, speed) - vz)
        vertical = np.isin(mode, (WAIT, DESCEND, CLIMB, HOVER))
        acc = np.where(vertical[..., None],
                       np.concatenate([_HOLD_KP * (self.hold - xy) - _HOLD_KD * vxy,
                                       a_z[..., None]], -1), 0.0)
        lane_z = _Z_GAIN * (np.clip(_Z_RATE * (z_lane - z), -p.vertical_speed,
                                    p.vertical_speed) - vz)
        exiting = mode == EXIT
        a_exit = np.stack([_EXIT_GAIN * (p.exit_speed - vxy[..., 0]),
                           _HOLD_KP * (self.hold[..., 1] - xy[..., 1]) - _HOLD_KD * vxy[..., 1]],
                          -1)
        acc[..., :2] = np.where(exiting[..., None], _limit(a_exit, p.lane_accel), acc[..., :2])
        acc[..., 2] = np.where(exiting, lane_z, acc[..., 2])
        if lane.any():
            a_lane = self._lane(xy, vxy, goal, z - z_lane, lane, to_goal)
            approach = lane & self.admitted & (to_goal < _NEAR_GOAL) & (lane_gap > _APPROACH_ALONE)
            a_pd = _limit(_APPROACH_KP * (goal - xy) - _APPROACH_KD * vxy, p.lane_accel)
            a_lane = np.where(approach[..., None], a_pd, a_lane)
            acc[..., :2] = np.where(lane[..., None], a_lane, acc[..., :2])
            acc[..., 2] = np.where(lane, lane_z, acc[..., 2])
        low = lane | exiting
        if low.any():
            acc[..., :2] += np.where(low[..., None], self._repulsion(xy, low, contact), 0.0)
        acc[..., :2] = np.einsum("bij,bnj->bni", self.rot, acc[..., :2])  # back to the world
        return acceleration_to_action(config, acc)

    def _depart(self, xy, t, mode) -> None:
        """Waiting travellers with nobody waiting ahead in their corridor and the lane
        clear below them start their descent (in place, on ``mode`` and ``hold``)."""
        p = self.params
        for e in np.flatnonzero(t >= p.start_delay):
            waiting = np.flatnonzero(mode[e] == WAIT)
            low = xy[e, np.isin(mode[e], (DESCEND, EXIT, LANE))]
            for i in waiting:
                others = waiting[waiting != i]
                if ((xy[e, others, 0] > xy[e, i, 0])
                        & (np.abs(xy[e, others, 1] - xy[e, i, 1]) < p.corridor)).any():
                    continue
                if low.size and np.linalg.norm(low - xy[e, i], axis=-1).min() < \
                        p.departure_clearance:
                    continue
                mode[e, i] = DESCEND
                self.hold[e, i] = xy[e, i]
                low = np.concatenate([low, xy[e, i:i + 1]])

    def _admit(self, xy, goal, height, lane) -> None:
        """Let lane travellers to their goals, farthest goal first, where no climbing
        column and no goal of a traveller already let is near (in place)."""
        p = self.params
        climbing_low = (self.mode == CLIMB) & (height < p.clear_height)
        self.admitted &= lane
        for e in range(xy.shape[0]):
            cand = np.flatnonzero(lane[e] & ~self.admitted[e])
            for i in cand[np.argsort(-goal[e, cand, 0], kind="stable")]:
                if (climbing_low[e]
                        & (np.linalg.norm(xy[e] - goal[e, i], axis=-1) < p.column_clearance)).any():
                    continue
                if (self.admitted[e]
                        & (np.linalg.norm(goal[e] - goal[e, i], axis=-1) < p.goal_spacing)).any():
                    continue
                self.admitted[e, i] = True

    def _lane(self, xy, vxy, goal, height, lane, to_goal) -> np.ndarray:
        """The lane's horizontal accelerations: 2D ORCA toward the goal (let) or the
        parking slot, blocking columns as static obstacles."""
        p = self.params
        b, n = lane.shape
        block = ~lane & (height < p.clear_height) & (height > -_BLOCK_BELOW)
        agent = lane | block
        far = _FAR + 10.0 * np.arange(n)[None, :, None]
        q = np.concatenate([np.where(agent[..., None], xy, far), np.zeros((b, n, 1))], -1)
        v = np.concatenate([np.where(lane[..., None], vxy, 0.0), np.zeros((b, n, 1))], -1)
        target = np.where(self.admitted[..., None], goal, self.park)
        d = target - xy
        dist = np.linalg.norm(d, axis=-1, keepdims=True)
        pref = d * np.minimum(p.lane_speed, 1.5 * dist) / np.maximum(dist, 1e-9)
        pref = np.concatenate([np.where(lane[..., None], pref, 0.0), np.zeros((b, n, 1))], -1)
        right_of_way = lane & self.admitted & (to_goal < _NEAR_GOAL)
        new, _ = orca_velocities(q, v, pref, Shape("sphere", p.lane_radius), p.lane_speed,
                                 p.tau, 0.05, arrived=block | right_of_way, arrived_share=0.0)
        return _limit(p.lane_gain * (new[..., :2] - vxy), p.lane_accel)

    def _repulsion(self, xy, low, contact) -> np.ndarray:
        """Low UAVs closer than ``repulsion_radius`` push apart, ``repulsion_gain`` at
        ``contact`` and more closely."""
        p = self.params
        pts = np.where(low[..., None], xy, _FAR + 10.0 * np.arange(low.shape[1])[None, :, None])
        diff = pts[:, :, None, :] - pts[:, None, :, :]
        dist = np.linalg.norm(diff, axis=-1)
        idx = np.arange(low.shape[1])
        dist[:, idx, idx] = np.inf
        weight = np.clip((p.repulsion_radius - dist) / (p.repulsion_radius - contact), 0.0,
                         1.0) * p.repulsion_gain
        return (weight[..., None] * diff / np.maximum(dist, 1e-9)[..., None]).sum(2)


def _limit(a, limit):
    norm = np.linalg.norm(a, axis=-1, keepdims=True)
    return a * np.minimum(1.0, limit / np.maximum(norm, 1e-9))


def _pair_gaps(xy, of, to) -> np.ndarray:
    """``(B, N)``: each UAV's horizontal distance to the nearest other UAV in ``to``
    (inf where none), for the UAVs in ``of`` (inf elsewhere)."""
    dist = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    idx = np.arange(xy.shape[1])
    dist[:, idx, idx] = np.inf
    gap = np.where(to[:, None, :], dist, np.inf).min(-1)
    return np.where(of, gap, np.inf)
