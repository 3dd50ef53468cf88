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
"""

from __future__ import annotations

from dataclasses import dataclass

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


def yielding(state, spec: GoalYield) -> tuple[np.ndarray, np.ndarray]:
    """``(who, goal)``: ``(B, N)`` bool, the arrived UAVs that step aside, and ``(B, N,
    3)`` the goal each steps aside from (the nearest, horizontally, of those it covers;
    meaningless where ``who`` is False). ``O(B N^2)`` memory."""
    pos, goal = state.uav.pos, state.goal
    gap = np.linalg.norm(pos[:, :, None, :2] - goal[:, None, :, :2], axis=-1)  # [b, A, T]
    covers = (state.arrived[:, :, None] & ~state.arrived[:, None, :]
              & (pos[:, :, None, 2] > goal[:, None, :, 2]) & (gap < spec.radius)
              & (state.dist[:, None, :] < spec.reach))
    n = pos.shape[1]
    covers[:, np.arange(n), np.arange(n)] = False
    nearest = np.where(covers, gap, np.inf).argmin(axis=-1)
    return covers.any(axis=-1), goal[np.arange(pos.shape[0])[:, None], nearest]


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
