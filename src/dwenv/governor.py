"""A speed governor: a UAV far from its goal and flying faster than a limit gives up the
part of its command that would speed it further, and slows back to the limit.

The shield (:mod:`dwenv.shield`) and pair braking (:mod:`dwenv.braking`) look a couple
of metres ahead; a pair closing at 8 m/s crosses that in a quarter of a second, faster
than ``a_max`` can stop it. A learned policy flown far beyond the goal distances it was
trained on can fly that fast: on the 1000-UAV drone show (goals 22 m away on the median)
model (a)'s UAVs peak at 5-8 m/s, where on the paper scenario they never pass 2.3 m/s
(docs/RL.md, "A speed governor for the drone show"). The governor bounds that: for a UAV
farther than ``beyond`` from its goal whose speed ``s`` exceeds ``limit``, the component
of its acceleration command along its velocity becomes at most ``-gain (s - limit)``
(the rest of the command is kept), and the command's norm is then limited to ``a_max``
as the env limits it. Every other UAV keeps its action bit for bit, so a policy whose
UAVs are never both that far and that fast flies exactly as without it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dwenv.validation import check_entry, check_non_negative, check_positive


@dataclass(frozen=True)
class SpeedGovernor:
    """How fast a governed UAV may fly, and from how far from its goal.

    Attributes:
        limit: The speed above which the governor acts, m/s (> 0): 2.5 m/s, as model (a)
            flies it, just above the fastest its network flies on the paper scenario.
        gain: Deceleration per m/s of overspeed along the velocity, 1/s (> 0): at least
            ``gain (s - limit)`` m/s^2 (within ``a_max``).
        beyond: The governor acts on UAVs farther than this from their goal, m (>= 0;
            0: on every UAV).
    """

    limit: float = 2.5
    gain: float = 5.0
    beyond: float = 0.0

    def __post_init__(self) -> None:
        for name in ("limit", "gain"):
            check_positive("SpeedGovernor", name, getattr(self, name))
        check_non_negative("SpeedGovernor", "beyond", self.beyond)

    @classmethod
    def from_dict(cls, data: dict) -> SpeedGovernor:
        """From a model's ``"governor"`` entry (absent keys: the defaults)."""
        return cls(**check_entry("governor", data, {"limit", "gain", "beyond"}))

    def to_dict(self) -> dict:
        return {"limit": self.limit, "gain": self.gain, "beyond": self.beyond}


def governed(state, spec: SpeedGovernor) -> np.ndarray:
    """``(B, N)`` bool: the UAVs the governor acts on, farther than ``spec.beyond`` from
    their goals and faster than ``spec.limit``."""
    return _speeds(state, spec)[1]


def _speeds(state, spec: SpeedGovernor) -> tuple[np.ndarray, np.ndarray]:
    """``(speed, governed)``, ``(B, N)`` each."""
    vel = np.asarray(state.uav.vel, dtype=np.float64)
    to_goal = np.asarray(state.goal, dtype=np.float64) - state.uav.pos
    speed = np.sqrt((vel * vel).sum(-1))
    return speed, (speed > spec.limit) & (np.sqrt((to_goal * to_goal).sum(-1)) > spec.beyond)


def govern_actions(config, state, action: np.ndarray, spec: SpeedGovernor) -> np.ndarray:
    """The actions flown: ``action`` (``(B, N, 3)``, normalised) for every UAV but those
    :func:`governed` picks; for those, the acceleration command with its component along
    the velocity lowered to at most ``-spec.gain`` times the overspeed, limited to
    ``a_max`` (module docstring). Needs ``config.action_type == "acceleration"``."""
    from dwenv.policy import acceleration_to_action

    if config.action_type != "acceleration":
        raise ValueError(f"action_type = {config.action_type!r}: the speed governor reads "
                         "acceleration actions (action_type='acceleration')")
    action = np.asarray(action, dtype=np.float64)
    speed, over = _speeds(state, spec)
    if not over.any():
        return action
    vel = np.asarray(state.uav.vel, dtype=np.float64)
    acc = action * config.a_max
    unit = vel / np.maximum(speed, 1e-300)[..., None]
    along = (acc * unit).sum(-1)
    wanted = np.minimum(along, -spec.gain * (speed - spec.limit))
    slowed = acceleration_to_action(config, acc + (wanted - along)[..., None] * unit)
    return np.where(over[..., None], slowed, action)
