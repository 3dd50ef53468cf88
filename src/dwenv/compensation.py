"""Push compensation: a UAV that feels a jet push it down climbs against the push.

A learned policy reads the jets above it from its observation and answers them through
its network, late where its training saw few strong pushes: in the paper scenario under
the measured jet a hovering UAV that a crossing one passes 0.3 m above feels up to 4.5
m/s^2 from two stacked jets, sinks at 1 m/s before its action turns upward, and meets the
ground 1.1 m below (docs/RL.md, "Push compensation"). The compensation adds the felt
push to the UAV's vertical command, as a disturbance observer on the vehicle would (an
accelerometer measures the push: it is a non-gravitational force; here it is the
downwash the UAV felt in the last step, ``EnvState.dw_lin``), wherever that push exceeds
a threshold:

``a_z = max(a_z, min(gain * push + sink_gain * max(0, -v_z), a_max))``

with ``push = -dw_lin_z``. The horizontal part of the command is then shortened so that
its norm stays within ``a_max`` (what the env does to any command, and it would
otherwise shorten the vertical part too): vertical first. Every UAV that feels less, or
flies above ``below``, keeps its action bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dwenv.validation import (
    check_entry,
    check_non_negative,
    check_optional_positive,
    check_positive,
)


@dataclass(frozen=True)
class PushCompensation:
    """Which pushes are compensated, and how hard.

    Attributes:
        threshold: A UAV whose felt downward push exceeds this (m/s^2, >= 0) climbs
            against it; the policy answers weaker ones itself.
        gain: The share of the felt push added to the vertical command (> 0; 1: all).
        sink_gain: Extra upward command per m/s of sinking, 1/s (>= 0).
        below: Compensate only below this height above the ground, m; ``None`` (default):
            at every height.
    """

    threshold: float = 1.0
    gain: float = 1.0
    sink_gain: float = 0.0
    below: float | None = None

    def __post_init__(self) -> None:
        own = "PushCompensation"
        check_non_negative(own, "threshold", self.threshold)
        check_positive(own, "gain", self.gain)
        check_non_negative(own, "sink_gain", self.sink_gain)
        check_optional_positive(own, "below", self.below)

    @classmethod
    def from_dict(cls, data: dict) -> PushCompensation:
        """From a model's ``"compensation"`` entry (absent keys: the defaults)."""
        return cls(**check_entry("compensation", data, {"threshold", "gain", "sink_gain",
                                                        "below"}))

    def to_dict(self) -> dict:
        return {"threshold": self.threshold, "gain": self.gain, "sink_gain": self.sink_gain,
                "below": self.below}

    @classmethod
    def from_value(cls, value) -> PushCompensation:
        """From a planner parameter: a threshold (m/s^2, the other fields their defaults)
        or a dict as :meth:`from_dict` takes."""
        if isinstance(value, dict):
            return cls.from_dict(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"compensation = {value!r}: must be a threshold in m/s^2 (a "
                             "number >= 0) or a dict with keys below, gain, sink_gain, "
                             "threshold")
        return cls(threshold=float(value))


class Compensated:
    """Any :class:`dwenv.policy.Policy` with push compensation over its actions
    (``make_policy(name, params={"compensation": 1.0})``; ``dwenv eval --planner-set
    compensation=1.0``)."""

    def __init__(self, policy, spec: PushCompensation):
        if not isinstance(spec, PushCompensation):
            raise ValueError(f"Compensated spec = {spec!r}: must be a PushCompensation")
        self.policy = policy
        self.spec = spec

    def reset(self, config, state) -> None:
        self.policy.reset(config, state)

    def act(self, config, state) -> np.ndarray:
        return compensate(config, state, self.policy.act(config, state), self.spec)

    @property
    def compact(self):
        """The wrapped policy's ``compact(keep)``; absent (``AttributeError``) where it has
        none, so that the evaluator keeps the whole batch for it."""
        return self.policy.compact


def compensate(config, state, action: np.ndarray, spec: PushCompensation) -> np.ndarray:
    """The actions flown: ``action`` (``(B, N, 3)``, normalised) with the felt pushes of
    ``state`` compensated by ``spec`` (module docstring). Needs
    ``config.action_type == "acceleration"``."""
    if config.action_type != "acceleration":
        raise ValueError(f"action_type = {config.action_type!r}: push compensation "
                         "commands accelerations (action_type='acceleration')")
    action = np.asarray(action, dtype=np.float64)
    push = -state.dw_lin[..., 2]
    acts = push > spec.threshold
    if spec.below is not None:
        acts &= state.uav.pos[..., 2] < spec.below
    if not acts.any():
        return action
    a_max = config.a_max
    acc = action * a_max
    norm = np.linalg.norm(acc, axis=-1, keepdims=True)
    acc = acc * np.minimum(1.0, a_max / np.maximum(norm, 1e-300))  # as the env limits it
    sink = np.maximum(0.0, -state.uav.vel[..., 2])
    up = np.minimum(spec.gain * push + spec.sink_gain * sink, a_max)
    a_z = np.maximum(acc[..., 2], up)
    room = np.sqrt(np.maximum(a_max * a_max - a_z * a_z, 0.0))
    horizontal = acc[..., :2]
    h_norm = np.linalg.norm(horizontal, axis=-1)
    horizontal = horizontal * np.minimum(1.0, room / np.maximum(h_norm, 1e-300))[..., None]
    out = np.concatenate([horizontal, a_z[..., None]], axis=-1) / a_max
    return np.where(acts[..., None], out, action)
