"""A centralised choreography that never lets a UAV under a low jet (docs/BASELINES.md).

Built to answer one question about the paper's literal force law (eq. 10 in full on any
UAV within ``2 r_uav`` of a jet's axis, at any depth): can a fleet cross the paper
scenario at all, within its time limit, without a UAV ever flying beneath another at a
short gap? It rests on four facts of that law and of the latched success criterion:

- a purely vertical move keeps every horizontal distance, so it brings no UAV into a
  jet (the scenarios keep starts and goals ``2 r_uav`` apart sideways);
- UAVs at one height are under nobody's jet while they stay more than ``2 r_uav``
  apart (with a margin for their tilt, which turns a jet's axis);
- a jet ``clear_height`` or more overhead pushes weakly (0.29 m/s^2 at 3.5 m under
  eq. 10);
- a hovering UAV counts as arrived from the start, a traveller from the moment it
  passes its goal, and either may then leave.

So every hovering UAV climbs straight up by ``climb``, and the travellers descend
straight down to a lane below every start and goal. Once there (and the hovering UAVs
``clear_height`` above it), all of them move together through five phases in the lane,
each a move that no two travellers can collide in, whatever their layout:

1. *spread*: each moves sideways (across the crossing) to a lane of its own, the lanes
   ``lane_spacing`` apart in the order of the starts (an order-kept move along one axis
   never brings two UAVs closer than they were at its start or are at its end);
2. *to slots*: along its own lane to a slot; travellers whose sideways moves in the
   next phase would pass within ``column_gap`` of one another get slots
   ``slot_spacing`` apart (an interval colouring, the fewest slots);
3. *across*: sideways, at its slot, to the lane of its goal (lanes in goal order);
4. *to goals*: along that lane to its goal's position along the crossing;
5. *converge*: sideways onto its goal (an order-kept move again), the goals first spread
   by up to ``goal_offset`` where two are close (still within the arrival tolerance).

Then all climb together, at one height, to just above the highest goal, each passing
through its own: every traveller is latched on the way. Every phase starts when the last
UAV has finished the one before. It knows every goal and the scenario's layout: a
reference for what the literal profile allows, not a decentralised planner; under the
measured jet, whose spreading cone reaches the lane from far above, it is unsafe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from dwenv.validation import check_positive

# The phases of an episode (every traveller is in the same one).
DESCEND, SPREAD, TO_SLOTS, ACROSS, TO_GOALS, CONVERGE, CLIMB = range(7)
_MOVES = (SPREAD, TO_SLOTS, ACROSS, TO_GOALS, CONVERGE)  # phases p = 1..5 in the lane


@dataclass(frozen=True)
class ChoreographyParams:
    """Settings of :class:`ChoreographyPolicy` (lengths in m, speeds in m/s,
    accelerations in m/s^2, times in s).

    Attributes:
        climb: Hovering UAVs climb this far above the highest start or goal.
        lane_gap: The lane lies this far below the lowest start or goal.
        clear_height: The lane moves begin once every hovering UAV is this far above it.
        hover_speed: Speed of the hovering UAVs' climb.
        descent_speed: Speed of the travellers' descent to the lane.
        climb_speed: Speed of the final climb through the goals.
        lane_spacing: Distance between the travellers' own lanes (across the crossing).
        column_gap: Travellers whose sideways moves come closer than this get different
            slots.
        slot_spacing: Distance between slots along the crossing.
        speed: Speed limit of the lane moves.
        accel: Acceleration limit of the lane moves along the crossing and across it.
        spread_accel: Acceleration limit of the first and last sideways moves, which
            start or end with UAVs only ``2 r_uav`` apart (a tilted UAV's jet reaches a
            neighbour at its own height that close).
        spread_time: Shortest duration of those two moves.
        goal_offset: Largest shift of a goal to spread close goals apart.
        top_gap: The final climb ends this far above the highest goal.
        settle: A phase ends once every traveller is this close to its end point (and
            slower than 0.15 m/s) ...
        grace: ... or this long after its planned duration.
        accel_limit: Largest horizontal acceleration commanded (plan and feedback).
    """

    climb: float = 4.5
    lane_gap: float = 0.35
    clear_height: float = 3.5
    hover_speed: float = 3.0
    descent_speed: float = 2.5
    climb_speed: float = 2.0
    lane_spacing: float = 0.38
    column_gap: float = 0.5
    slot_spacing: float = 0.42
    speed: float = 2.5
    accel: float = 2.5
    spread_accel: float = 1.5
    spread_time: float = 2.0
    goal_offset: float = 0.06
    top_gap: float = 0.05
    settle: float = 0.03
    grace: float = 0.3
    accel_limit: float = 4.0

    def __post_init__(self):
        for f in fields(self):
            check_positive("ChoreographyParams", f.name, getattr(self, f.name))


# Fixed parts: the tracking gains of the lane moves and of the vertical movers' (x, y)
# hold, the vertical rate loop, when a descent counts as done, the shortest lane move.
_KP, _KD = 6.0, 5.0
_HOLD_KP, _HOLD_KD = 10.0, 6.0
_Z_RATE, _Z_GAIN = 2.0, 4.0
_AT_LANE_Z, _AT_LANE_VZ = 0.03, 0.3
_STILL = 0.15
_MIN_MOVE = 0.5
_LOWEST_LANE = 0.2  # the lane must lie at least this high, m
_GOAL_REACH = 0.5  # goals closer than this are pushed apart (by goal_offset at most)


class ChoreographyPolicy:
    """The choreography as a :class:`dwenv.policy.Policy` (module docstring).

    Needs acceleration actions, the latched success criterion (hovering UAVs and
    arrived travellers leave their goals), starts and goals ``2 r_uav`` apart sideways
    and a lane that fits above the ground.
    """

    def __init__(self, params: ChoreographyParams | None = None):
        self.params = params or ChoreographyParams()
        self._keys = ("rot", "origin", "phase", "t0", "hold", "way", "duration", "z_lane",
                      "z_hover", "z_top")

    def reset(self, config, state) -> None:
        p = self.params
        self._check(config, state)
        b, n = state.hovering.shape
        travel = ~state.hovering
        # the crossing frame: x along the world axis nearest to the travellers' mean
        # displacement (the scenarios' boxes and slabs are axis-aligned)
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
        self.z_top = np.where(travel, state.goal[..., 2], -np.inf).max(-1) + p.top_gap
        self.phase = np.full(b, DESCEND)
        self.t0 = np.zeros(b)
        self.hold = start
        # way[:, k]: every UAV's point at the end of phase k (k = 0: its start)
        self.way = np.repeat(start[:, None], 6, axis=1)
        for e in range(b):
            idx = np.flatnonzero(travel[e])
            if idx.size:
                way = self.way[e]  # a view: (6, N, 2)
                way[:, idx] = self._waypoints(start[e, idx], goal[e, idx]).transpose(1, 0, 2)
        self.duration = np.zeros((b, 6))
        for k in _MOVES:
            gentle = k in (SPREAD, CONVERGE)
            t = _move_time(self.way[:, k - 1], self.way[:, k], p.speed,
                           p.spread_accel if gentle else p.accel)
            self.duration[:, k] = np.maximum(np.where(travel, t, 0.0).max(-1),
                                             p.spread_time if gentle else _MIN_MOVE)

    def _check(self, config, state) -> None:
        p = self.params
        if config.arrival_rule != "latched":
            raise ValueError(f"ChoreographyPolicy: arrival_rule = {config.arrival_rule!r}: "
                             "the choreography needs 'latched' (its UAVs leave their goals)")
        if config.action_type != "acceleration":
            raise ValueError(f"ChoreographyPolicy: action_type = {config.action_type!r}: "
                             "must be 'acceleration'")
        contact = 2.0 * config.vehicle_profile.r_uav
        for name in ("lane_spacing", "slot_spacing", "column_gap"):
            if getattr(p, name) <= contact:
                raise ValueError(f"ChoreographyParams.{name} = {getattr(p, name)!r}: must "
                                 f"exceed 2 r_uav = {contact:g} m of vehicle "
                                 f"{config.vehicle_profile.name!r} (bodies touch there)")
        if p.goal_offset + p.settle >= config.arrival_tol:
            raise ValueError(f"ChoreographyParams.goal_offset + settle = "
                             f"{p.goal_offset + p.settle:g}: must stay below arrival_tol = "
                             f"{config.arrival_tol:g} m (the shifted goals must still count)")
        low = np.minimum(state.start[..., 2].min(-1), state.goal[..., 2].min(-1)) - p.lane_gap
        if low.min() < _LOWEST_LANE:
            raise ValueError(f"ChoreographyPolicy: the lane would lie at z = {low.min():.3g} "
                             f"m: the lowest start or goal must be at least lane_gap + "
                             f"{_LOWEST_LANE:g} m = {p.lane_gap + _LOWEST_LANE:g} m high")
        for name, pts in (("starts", state.start), ("goals", state.goal)):
            d = np.linalg.norm(pts[:, :, None, :2] - pts[:, None, :, :2], axis=-1)
            d[:, np.arange(d.shape[1]), np.arange(d.shape[1])] = np.inf
            if d.min() < contact:
                raise ValueError(f"ChoreographyPolicy: two {name} lie {d.min():.3g} m apart "
                                 f"sideways: they must be at least 2 r_uav = {contact:g} m "
                                 "apart (a vertical move would fly one under the other)")

    def _waypoints(self, start, goal) -> np.ndarray:
        """``(M, 6, 2)``: the M travellers' points (frame) at the ends of phases 0-5."""
        p = self.params
        goal = _spread_goals(goal, p.goal_offset, _GOAL_REACH)
        own = _lanes(start[:, 1], p.lane_spacing)
        target = _lanes(goal[:, 1], p.lane_spacing)
        slot, count = _colour(np.minimum(own, target), np.maximum(own, target), p.column_gap)
        middle = 0.5 * (start[:, 0].max() + goal[:, 0].min())
        x_slot = middle + (slot - (count - 1) / 2.0) * p.slot_spacing
        return np.stack([start, np.stack([start[:, 0], own], -1), np.stack([x_slot, own], -1),
                         np.stack([x_slot, target], -1), np.stack([goal[:, 0], target], -1),
                         goal], 1)

    def _to_frame(self, xy):
        return np.einsum("bji,bnj->bni", self.rot, xy - self.origin[:, None, :])

    def _vec_to_frame(self, v):
        return np.einsum("bji,bnj->bni", self.rot, v)

    def compact(self, keep) -> None:
        """Keep the episodes that go on (:class:`dwenv.policy.Policy`)."""
        for key in self._keys:
            setattr(self, key, getattr(self, key)[keep])

    def reference(self, elapsed) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The lane moves' reference ``(position, velocity, acceleration)``, each
        ``(B, N, 2)`` in the frame, ``elapsed`` ``(B,)`` seconds into the current phase:
        every traveller on a quintic (rest to rest) of the phase's duration along a
        straight line, so that all of them are at one fraction of their moves at once.
        Outside the lane moves the travellers' end points, at rest."""
        b = self.phase.shape[0]
        k = np.clip(self.phase, SPREAD, CONVERGE)
        in_move = np.isin(self.phase, _MOVES)
        rows = np.arange(b)
        w0 = np.where((self.phase == DESCEND)[:, None, None], self.way[:, 0],
                      self.way[rows, np.where(in_move, k - 1, 5)])
        w1 = np.where((self.phase == DESCEND)[:, None, None], self.way[:, 0],
                      self.way[rows, np.where(in_move, k, 5)])
        dur = self.duration[rows, k]
        u, du, ddu = _quintic(np.where(in_move, elapsed / dur, 1.0))
        d = w1 - w0
        return (w0 + u[:, None, None] * d, (du / dur)[:, None, None] * d,
                (ddu / dur**2)[:, None, None] * d)

    def act(self, config, state) -> np.ndarray:
        from dwenv.policy import acceleration_to_action

        p = self.params
        pos, vel = state.uav.pos, state.uav.vel
        b, n, _ = pos.shape
        xy, vxy = self._to_frame(pos[..., :2]), self._vec_to_frame(vel[..., :2])
        z, vz = pos[..., 2], vel[..., 2]
        travel, hover = ~state.hovering, state.hovering
        z_lane = self.z_lane[:, None]
        phase, t = self.phase, state.t
        high = ((z - z_lane > p.clear_height) | travel).all(-1)
        at_lane = ((np.abs(z - z_lane) < _AT_LANE_Z) & (np.abs(vz) < _AT_LANE_VZ)) | hover
        begin = (phase == DESCEND) & at_lane.all(-1) & high
        phase[begin] = SPREAD
        self.t0[begin] = t[begin]
        for k in _MOVES:  # a phase ends when every traveller is there, or after its grace
            end = self.way[:, k]
            there = ((np.linalg.norm(end - xy, axis=-1) < p.settle)
                     & (np.linalg.norm(vxy, axis=-1) < _STILL)) | hover
            over = (phase == k) & (t - self.t0 >= self.duration[:, k]) & (
                there.all(-1) | (t - self.t0 >= self.duration[:, k] + p.grace))
            phase[over] = k + 1
            self.t0[over] = t[over]
        ref, ref_v, ref_a = self.reference(t - self.t0)
        a_xy = _limit(ref_a + _KP * (ref - xy) + _KD * (ref_v - vxy), p.accel_limit)
        still = hover | (phase == DESCEND)[:, None]  # vertical movers hold their start
        a_xy = np.where(still[..., None], _HOLD_KP * (self.hold - xy) - _HOLD_KD * vxy, a_xy)
        climbing = (phase == CLIMB)[:, None] & travel
        z_target = np.where(hover, self.z_hover[:, None],
                            np.where(climbing, self.z_top[:, None], z_lane))
        speed = np.where(hover, p.hover_speed, np.where(climbing, p.climb_speed,
                                                        p.descent_speed))
        acc = np.empty((b, n, 3))
        acc[..., 2] = _Z_GAIN * (np.clip(_Z_RATE * (z_target - z), -speed, speed) - vz)
        acc[..., :2] = np.einsum("bij,bnj->bni", self.rot, a_xy)  # back to the world
        return acceleration_to_action(config, acc)


def _quintic(u):
    """The rest-to-rest quintic ``10u^3 - 15u^4 + 6u^5`` and its first two derivatives,
    ``u`` clipped to [0, 1]."""
    u = np.clip(u, 0.0, 1.0)
    return (u**3 * (10.0 - 15.0 * u + 6.0 * u**2), 30.0 * u**2 * (1.0 - u) ** 2,
            60.0 * u * (1.0 - u) * (1.0 - 2.0 * u))


def _move_time(a, b, speed, accel) -> np.ndarray:
    """Shortest quintic from ``a`` to ``b`` within ``speed`` (peak 15/8 L / T) and
    ``accel`` (peak 10 / sqrt(3) L / T^2)."""
    length = np.linalg.norm(b - a, axis=-1)
    return np.maximum(1.875 * length / speed, np.sqrt(10.0 / math.sqrt(3.0) * length / accel))


def _lanes(y, spacing) -> np.ndarray:
    """Each value's lane: ``spacing`` apart in the order of ``y`` (ties by index),
    centred on the middle of ``y``'s span."""
    rank = np.empty(y.size, dtype=np.int64)
    rank[np.argsort(y, kind="stable")] = np.arange(y.size)
    return (rank - (y.size - 1) / 2.0) * spacing + 0.5 * (y.min() + y.max())


def _colour(lo, hi, gap) -> tuple[np.ndarray, int]:
    """Slots for intervals ``[lo, hi]``: two intervals closer than ``gap`` never share
    one (greedy by left end, which uses the fewest). Returns (slot per interval, count)."""
    slot = np.zeros(lo.size, dtype=np.int64)
    ends: list[float] = []  # the right end of each slot's last interval
    for i in np.argsort(lo, kind="stable"):
        for k, end in enumerate(ends):
            if end + gap <= lo[i]:
                slot[i], ends[k] = k, hi[i]
                break
        else:
            slot[i] = len(ends)
            ends.append(hi[i])
    return slot, len(ends)


def _spread_goals(goal, offset, reach, iterations=200) -> np.ndarray:
    """Goals pushed apart where closer than ``reach``, each by at most ``offset``."""
    pts = goal.copy()
    for _ in range(iterations):
        diff = pts[:, None] - pts[None]
        dist = np.linalg.norm(diff, axis=-1)
        np.fill_diagonal(dist, np.inf)
        push = np.clip(reach - dist, 0.0, None) / dist
        pts = pts + 0.05 * (push[..., None] * diff).sum(1)
        moved = pts - goal
        norm = np.linalg.norm(moved, axis=-1, keepdims=True)
        pts = goal + moved * np.minimum(1.0, offset / np.maximum(norm, 1e-12))
    return pts


def _limit(a, limit):
    norm = np.linalg.norm(a, axis=-1, keepdims=True)
    return a * np.minimum(1.0, limit / np.maximum(norm, 1e-9))
