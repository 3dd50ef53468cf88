"""Pair braking: a UAV closing on a neighbour faster than it can still stop brakes away.

The shield (:mod:`dwenv.shield`) reasons in velocities, as if the vehicle took ORCA's
velocity at once; the quadrotor follows through its attitude loop and velocity gain,
and a pair closing at 1-1.7 m/s is filtered too late (docs/RL.md, "A shield that
leads"). This layer reasons in accelerations. For every pair within ``reach`` of each
other and closing at ``c`` m/s (along the line between their centres) at centre
distance ``d``, stopping the closing ``clearance`` m apart, each UAV taking half, needs
the deceleration ``c^2 / (4 (d - clearance))`` of each (the gap floored at 1 mm). Where
that exceeds ``threshold``, the UAV adds an acceleration straight away from the
neighbour, that deceleration capped at ``a_max``, to its command, summed over every such
neighbour; the sum's norm is then limited to ``a_max`` as the env limits it. Every UAV
with no such pair keeps its action bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dwenv.validation import check_entry, check_non_negative, check_positive

GAP_FLOOR = 1e-3  # m: the distance left to stop in, at least this


@dataclass(frozen=True)
class PairBraking:
    """When a closing pair brakes, and where it means to stop.

    Attributes:
        threshold: A pair brakes once each of its UAVs needs a deceleration above this
            to stop closing in time, m/s^2 (>= 0).
        clearance: The centre distance to stop at, m (> 0): 0.32 m, just outside the
            0.30 m at which two paper UAVs touch.
        reach: Only neighbours within this centre distance, m (> 0).
    """

    threshold: float = 2.0
    clearance: float = 0.32
    reach: float = 1.5

    def __post_init__(self) -> None:
        check_non_negative("PairBraking", "threshold", self.threshold)
        for name in ("clearance", "reach"):
            check_positive("PairBraking", name, getattr(self, name))

    @classmethod
    def from_dict(cls, data: dict) -> PairBraking:
        """From a model's ``"braking"`` entry (absent keys: the defaults)."""
        return cls(**check_entry("braking", data, {"threshold", "clearance", "reach"}))

    def to_dict(self) -> dict:
        return {"threshold": self.threshold, "clearance": self.clearance,
                "reach": self.reach}


def braking(state, spec: PairBraking) -> tuple[np.ndarray, np.ndarray]:
    """``(need, away)``: ``(B, N, N)`` the deceleration (m/s^2) UAV ``i`` needs, for its
    half, to stop closing on ``j`` ``clearance`` m from it (0 for pairs not closing,
    beyond ``reach``, and ``i == j``), and ``(B, N, N, 3)`` the unit vector from ``j`` to
    ``i``. ``O(B N^2)`` memory."""
    pos, vel = state.uav.pos, state.uav.vel
    rel = pos[:, None, :, :] - pos[:, :, None, :]  # [b, i, j] = p_j - p_i
    closing_vel = vel[:, None, :, :] - vel[:, :, None, :]
    dist = np.linalg.norm(rel, axis=-1)
    n = pos.shape[1]
    dist[:, np.arange(n), np.arange(n)] = np.inf
    toward = rel / np.maximum(dist, 1e-300)[..., None]
    closing = -(toward * closing_vel).sum(axis=-1)
    gap = np.maximum(dist - spec.clearance, GAP_FLOOR)
    need = np.where((closing > 0.0) & (dist < spec.reach), closing ** 2 / (4.0 * gap), 0.0)
    return need, -toward


def brake_actions(config, state, action: np.ndarray, spec: PairBraking) -> np.ndarray:
    """The actions flown: ``action`` (``(B, N, 3)``, normalised) where no pair of a UAV
    needs more than ``spec.threshold`` to stop closing; elsewhere its acceleration command
    plus the braking away from each such neighbour (module docstring). Needs
    ``config.action_type == "acceleration"``."""
    from dwenv.policy import acceleration_to_action

    if config.action_type != "acceleration":
        raise ValueError(f"action_type = {config.action_type!r}: pair braking reads "
                         "acceleration actions (action_type='acceleration')")
    action = np.asarray(action, dtype=np.float64)
    need, away = braking(state, spec)
    hit = need > spec.threshold
    if not hit.any():
        return action
    push = (away * np.where(hit, np.minimum(need, config.a_max), 0.0)[..., None]).sum(axis=2)
    braked = acceleration_to_action(config, action * config.a_max + push)
    return np.where(hit.any(axis=-1)[..., None], braked, action)
