"""Residual policies: a learned correction on top of a scripted planner.

A residual policy flies ``clip(base + w * scale * residual, -1, 1)``, where ``base`` is the
normalised action of a scripted planner (``orca``, ``flocking`` or ``nav``) and
``residual`` the learned network's output in [-1, 1]. The network sees the env's
observation with the base action appended (3 more features), so it learns when and how
far to depart from the planner, for example to step out of a jet that the planner does
not know about. ``w`` is 1, or with ``goal_fade`` the UAV's distance to its goal over
``goal_fade``, capped at 1: the correction fades out on the final approach and the
planner lands the UAV. Training (``DownwashVecEnv(..., residual=...)``) and evaluation
(``SB3Policy``) compose the two here and nowhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dwenv.policy import PLANNER_RULES, PLANNERS, Policy, make_policy
from dwenv.shapes import Shape


@dataclass(frozen=True)
class ResidualSpec:
    """Which planner a residual policy corrects, and by how much at most.

    Attributes:
        base: Planner name, one of ``dwenv.policy.PLANNERS``.
        scale: Largest correction per action component, in normalised action units
            (1 = a_max); in (0, 2].
        base_shape: The interaction shape the planner uses; ``None``: the env config's.
            A saved model gets the shape it was trained with, so evaluating it under a
            config with another shape (say, beside a cylinder baseline) still flies the
            planner it learned to correct.
        rule: The planner's horizon rule (``dwenv.policy.make_policy``). ``"paper"``
            (default): the committed models were trained on it.
        goal_fade: Distance to the goal (m) within which the correction fades linearly
            to zero at the goal; 0 (default): never. A residual trained at one fleet
            size can hold a UAV just off its goal elsewhere (docs/RL.md, "The goal
            fade"); inside this distance the planner alone brings it in.
    """

    base: str = "orca"
    scale: float = 0.5
    base_shape: Shape | None = None
    rule: str = "paper"
    goal_fade: float = 0.0

    def __post_init__(self) -> None:
        if self.base not in PLANNERS:
            raise ValueError(f"ResidualSpec.base = {self.base!r}: must be one of {PLANNERS}")
        if not (isinstance(self.scale, (int, float)) and math.isfinite(self.scale)
                and 0 < self.scale <= 2):
            raise ValueError(f"ResidualSpec.scale = {self.scale!r}: must be in (0, 2]")
        if self.rule not in PLANNER_RULES:
            raise ValueError(f"ResidualSpec.rule = {self.rule!r}: must be one of {PLANNER_RULES}")
        if not (isinstance(self.goal_fade, (int, float)) and not isinstance(self.goal_fade, bool)
                and math.isfinite(self.goal_fade) and self.goal_fade >= 0):
            raise ValueError(f"ResidualSpec.goal_fade = {self.goal_fade!r}: must be a distance "
                             ">= 0 m (0: no fade)")
        if self.base_shape is not None and not isinstance(self.base_shape, Shape):
            raise ValueError(f"ResidualSpec.base_shape = {self.base_shape!r}: must be a "
                             "dwenv.Shape or None")

    def weight(self, state) -> np.ndarray | None:
        """``(B, N)`` share of the correction each UAV flies: ``min(1, dist / goal_fade)``;
        ``None`` (all of it) without a fade."""
        if not self.goal_fade:
            return None
        return goal_weight(state.dist, self.goal_fade)

    def make_base(self) -> Policy:
        return make_policy(self.base, rule=self.rule)

    def base_config(self, config):
        """``config`` with the planner's interaction shape (``config`` itself if it has it)."""
        return with_shape(config, self.base_shape)


def goal_weight(dist: np.ndarray, radius: float) -> np.ndarray:
    """``min(1, dist / radius)``: 1 from ``radius`` out, falling linearly to 0 at the goal.
    The share of a residual's correction (``goal_fade``) and of a handover's own action
    (:mod:`dwenv.handover`) a UAV flies at distance ``dist`` (m) from its goal."""
    return np.minimum(1.0, dist / radius)


def with_shape(config, shape: Shape | None):
    """``config`` with the interaction shape a planner flies with (``config`` itself when
    ``shape`` is ``None`` or already its own)."""
    if shape is None or config.interaction == shape:
        return config
    return config.replace(shape=shape.kind, r_alpha=shape.r_alpha, h_alpha=shape.h_alpha)


def augment(obs: np.ndarray, base_action: np.ndarray) -> np.ndarray:
    """The residual network's input: ``(..., D)`` observations + ``(..., 3)`` base actions."""
    return np.concatenate([obs, base_action.astype(obs.dtype)], axis=-1)


def combine(base_action: np.ndarray, residual: np.ndarray, scale: float,
            weight: np.ndarray | None = None) -> np.ndarray:
    """The action flown: ``clip(base + weight * scale * clip(residual, -1, 1), -1, 1)``;
    ``weight`` is ``(..., N)`` (:meth:`ResidualSpec.weight`) or ``None`` for 1."""
    correction = scale * np.clip(residual, -1.0, 1.0)
    if weight is not None:
        correction = correction * weight[..., None]
    return np.clip(base_action + correction, -1.0, 1.0)
