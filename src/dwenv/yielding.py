"""Goal yielding: an arrived UAV that hovers over a travelling UAV's goal steps aside.

Under the measured jet a goal 0.3 m sideways from another UAV's goal and below it lies
in that UAV's spreading jet (the ``paper`` scenario keeps goals 0.3 m apart, the edge of
the paper's jet, not of the measured one): the travelling UAV circles under a push of
1-2.6 m/s^2 without latching, in every stuck episode of the shielded model's validation
runs (docs/RL.md, "Goal yielding"). Success is latched (``EnvConfig.arrival_rule``), so
an arrived UAV may leave its goal: where one is within ``radius`` (horizontally) of a
travelling UAV's goal, above that goal, and the traveller is within ``reach`` of it, the
arrived UAV flies straight away from that goal, at its own height, to ``radius +
margin`` from it (a velocity ``gain (target - p)`` horizontally and none vertically,
tracked as the planners track theirs), through the policy's shield where it has one.
Every other UAV keeps its action bit for bit.

The pairs (arrived UAV, traveller's goal) are compiled (numba), without the ``N x N``
tables of sessions 29-33 (33 ms a step at N = 1000) and with the same choices: the same
distances, and the nearest goal the first of the nearest in index order, as
``numpy.argmin`` picks it (``tests/test_yielding.py`` holds the tables as the reference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from dwenv.validation import check_entry, check_non_negative, check_positive


@dataclass(frozen=True)
class GoalYield:
    """When an arrived UAV steps aside for a travelling one, and how far.

    Attributes:
        radius: An arrived UAV this close (m, horizontally) to a travelling UAV's goal,
            and above it, steps aside (> 0).
        reach: Only for travellers within this distance (m) of their goal (> 0).
        gain: The yielding UAV's horizontal speed per metre still to go, 1/s (> 0).
        margin: It stops ``margin`` m beyond ``radius`` (>= 0).
    """

    radius: float = 0.5
    reach: float = 1.0
    gain: float = 2.0
    margin: float = 0.05

    def __post_init__(self) -> None:
        for name in ("radius", "reach", "gain"):
            check_positive("GoalYield", name, getattr(self, name))
        check_non_negative("GoalYield", "margin", self.margin)

    @classmethod
    def from_dict(cls, data: dict) -> GoalYield:
        """From a model's ``"goal_yield"`` entry (absent keys: the defaults)."""
        return cls(**check_entry("goal_yield", data, {"radius", "reach", "gain", "margin"}))

    def to_dict(self) -> dict:
        return {"radius": self.radius, "reach": self.reach, "gain": self.gain,
                "margin": self.margin}


@numba.njit(cache=True)
def _yielding_kernel(pos, goal, arrived, dist, radius, reach, who, nearest):
    n_batch, n = pos.shape[0], pos.shape[1]
    for b in range(n_batch):
        for i in range(n):
            who[b, i] = False
            nearest[b, i] = 0  # numpy.argmin of no candidate (all inf): the first
            if not arrived[b, i]:
                continue
            best = math.inf
            for j in range(n):
                if j == i or arrived[b, j] or not dist[b, j] < reach:
                    continue
                if not pos[b, i, 2] > goal[b, j, 2]:
                    continue
                dx = pos[b, i, 0] - goal[b, j, 0]
                dy = pos[b, i, 1] - goal[b, j, 1]
                if abs(dx) >= radius or abs(dy) >= radius:
                    continue  # the gap is at least either (exact in floats)
                gap = math.sqrt(dx * dx + dy * dy)  # np.linalg.norm's sum, from 0
                if gap < radius and gap < best:  # strictly: the first of equal gaps
                    best = gap
                    nearest[b, i] = j
                    who[b, i] = True


def yielding(state, spec: GoalYield) -> tuple[np.ndarray, np.ndarray]:
    """``(who, goal)``: ``(B, N)`` bool, the arrived UAVs that step aside, and ``(B, N,
    3)`` the goal each steps aside from (the nearest, horizontally, of those it covers;
    meaningless where ``who`` is False)."""
    pos = np.ascontiguousarray(state.uav.pos, dtype=np.float64)
    goal = np.ascontiguousarray(state.goal, dtype=np.float64)
    b, n = pos.shape[:2]
    who, nearest = np.empty((b, n), dtype=np.bool_), np.empty((b, n), dtype=np.int64)
    _yielding_kernel(pos, goal, np.ascontiguousarray(state.arrived, dtype=np.bool_),
                     np.ascontiguousarray(state.dist, dtype=np.float64),
                     float(spec.radius), float(spec.reach), who, nearest)
    return who, goal[np.arange(b)[:, None], nearest]


def yield_actions(config, state, action: np.ndarray, spec: GoalYield,
                  shield=None) -> np.ndarray:
    """The actions flown: ``action`` (``(B, N, 3)``, normalised) with the yielding UAVs'
    rows replaced by their step aside (module docstring), filtered by ``shield`` (a
    :class:`dwenv.shield.ShieldSpec`) where one is given."""
    from dwenv.policy import acceleration_to_action
    from dwenv.shield import shield_actions

    action = np.asarray(action, dtype=np.float64)
    who, covered = yielding(state, spec)
    if not who.any():
        return action
    pos, vel = state.uav.pos, state.uav.vel
    away = pos[..., :2] - covered[..., :2]
    away /= np.maximum(np.linalg.norm(away, axis=-1, keepdims=True), 1e-12)
    target = covered[..., :2] + away * (spec.radius + spec.margin)
    v_set = np.zeros_like(pos)
    v_set[..., :2] = spec.gain * (target - pos[..., :2])
    aside = acceleration_to_action(config, config.velocity_gain * (v_set - vel))
    out = np.where(who[..., None], aside, action)
    if shield is not None:
        out = np.where(who[..., None], shield_actions(config, state, out, shield), out)
    return out
