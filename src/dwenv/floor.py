"""A ground barrier: a UAV sinking toward the ground is made to stop above a floor.

A learned policy reads its altitude (model (a) up to 4 m) but was never taught what the
ground costs where its training scenes held nobody near it. In a deep box at the paper's
density (N = 100, 2.5 m slabs) the UAVs of model (a) without it sank under the jets above
them at 0.4-1 m/s while push compensation only cancelled the push, and nothing braked the
descent: 6 of 10 validation episodes ended with a UAV on the ground (docs/RL.md, "A
ground barrier").

The barrier is the second-order condition that keeps the height ``z`` above ``floor``:
the vertical acceleration must be at least ``-2 rate vz - rate^2 (z - floor)``, which a
critically damped approach to the floor meets with equality and which, held from a
height above the floor, never lets ``z`` reach it. The downwash push felt in the last
step (``state.dw_lin``, which push compensation reads too) is taken to go on, so the
vertical command must be at least that bound minus the push. Where a UAV's command is
below it, its vertical part becomes the bound (at most ``a_max``) and its horizontal
part is shortened, where it must be, to keep the norm within ``a_max``: the climb comes
first. Every other UAV keeps its action bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dwenv.validation import check_entry, check_non_negative, check_positive


@dataclass(frozen=True)
class GroundBarrier:
    """Where the floor lies and how hard the barrier brakes toward it.

    Attributes:
        floor: The height the barrier keeps a UAV above, m (>= 0): 0.3 m, as model (a)
            flies it, under every start and goal of the paper scenario (>= 1 m).
        rate: The barrier's rate, 1/s (> 0): a critically damped approach with time
            constant ``1 / rate``; 2 /s, as model (a) flies it, brakes a UAV falling at
            1 m/s from about 1 m up.
    """

    floor: float = 0.3
    rate: float = 2.0

    def __post_init__(self) -> None:
        check_non_negative("GroundBarrier", "floor", self.floor)
        check_positive("GroundBarrier", "rate", self.rate)

    @classmethod
    def from_dict(cls, data: dict) -> GroundBarrier:
        """From a model's ``"ground_barrier"`` entry (absent keys: the defaults)."""
        return cls(**check_entry("ground_barrier", data, {"floor", "rate"}))

    def to_dict(self) -> dict:
        return {"floor": self.floor, "rate": self.rate}


def least_climb(state, spec: GroundBarrier) -> np.ndarray:
    """``(B, N)``: the least vertical acceleration command (m/s^2) that keeps each UAV
    on the barrier's safe side, ``-2 rate vz - rate^2 (z - floor)`` less the vertical
    push felt in the last step."""
    z = np.asarray(state.uav.pos, dtype=np.float64)[..., 2]
    vz = np.asarray(state.uav.vel, dtype=np.float64)[..., 2]
    push = np.asarray(state.dw_lin, dtype=np.float64)[..., 2]
    return -2.0 * spec.rate * vz - spec.rate * spec.rate * (z - spec.floor) - push


def barrier_actions(config, state, action: np.ndarray, spec: GroundBarrier) -> np.ndarray:
    """The actions flown: ``action`` (``(B, N, 3)``, normalised) for every UAV whose
    vertical command is at least :func:`least_climb`; for the others that bound (at most
    ``a_max``) as the vertical command, the horizontal one shortened to keep the norm
    within ``a_max`` (module docstring). Needs ``config.action_type ==
    "acceleration"``."""
    from dwenv.policy import acceleration_to_action

    if config.action_type != "acceleration":
        raise ValueError(f"action_type = {config.action_type!r}: the ground barrier reads "
                         "acceleration actions (action_type='acceleration')")
    action = np.asarray(action, dtype=np.float64)
    acc = action * config.a_max
    need = least_climb(state, spec)
    low = acc[..., 2] < need
    if not low.any():
        return action
    up = np.minimum(need, config.a_max)
    room = np.sqrt(np.maximum(config.a_max * config.a_max - up * up, 0.0))
    side = np.sqrt(acc[..., 0] * acc[..., 0] + acc[..., 1] * acc[..., 1])
    shrink = np.minimum(1.0, room / np.maximum(side, 1e-300))
    held = np.concatenate([acc[..., :2] * shrink[..., None], up[..., None]], axis=-1)
    return np.where(low[..., None], acceleration_to_action(config, held), action)
