"""Handover: a learned policy that gives the final approach to a scripted planner.

A handover flies ``clip(w * own + (1 - w) * planner, -1, 1)``, where ``own`` is the learned
policy's normalised action, ``planner`` a scripted planner's (``orca_jet``, ...) at the
same state, and ``w = min(1, dist / radius)`` (:func:`dwenv.residual.goal_weight`): the
learned action alone from ``radius`` out, the planner's alone at the goal. A student
distilled from a residual with a goal fade (docs/RL.md) learns its teacher's actions but
not the last centimetres, where the teacher's own action becomes its planner's; the
handover gives those back to the same planner (docs/RL.md, "Handing the final approach to
the planner"). Unlike a residual, the network never sees the planner's action, so any
trained model can be flown with one: ``SB3Policy(model, handover=HandoverSpec(...))``,
or a ``"handover"`` entry in the training arguments beside a saved model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dwenv.policy import PLANNER_RULES, PLANNERS, Policy, make_policy
from dwenv.residual import goal_weight, with_shape
from dwenv.shapes import Shape
from dwenv.validation import check_entry


@dataclass(frozen=True)
class HandoverSpec:
    """Which planner lands the UAVs of a learned policy, and from how far.

    Attributes:
        base: Planner name, one of ``dwenv.policy.PLANNERS``.
        radius: Distance to the goal (m) within which the learned action fades linearly
            into the planner's; > 0.
        rule: The planner's horizon rule (``dwenv.policy.make_policy``).
        base_shape: The interaction shape the planner flies with; ``None``: the env
            config's.
        params: The planner's parameters by name, as ``make_policy`` takes them
            (``{"arrived_share": 1.0}`` for ORCA, :class:`dwenv.baselines.orca.OrcaParams`);
            given as a dict, kept as sorted ``(name, value)`` pairs.
    """

    base: str = "orca_jet"
    radius: float = 0.3
    rule: str = "paper"
    base_shape: Shape | None = None
    params: tuple = ()

    def __post_init__(self) -> None:
        own = "HandoverSpec"
        if self.base not in PLANNERS:
            raise ValueError(f"{own}.base = {self.base!r}: must be one of {PLANNERS}")
        if not (isinstance(self.radius, (int, float)) and not isinstance(self.radius, bool)
                and math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"{own}.radius = {self.radius!r}: must be a distance > 0 m")
        if self.rule not in PLANNER_RULES:
            raise ValueError(f"{own}.rule = {self.rule!r}: must be one of {PLANNER_RULES}")
        if self.base_shape is not None and not isinstance(self.base_shape, Shape):
            raise ValueError(f"{own}.base_shape = {self.base_shape!r}: must be a dwenv.Shape "
                             "or None")
        params = self.params
        if isinstance(params, dict):
            params = tuple(sorted(params.items()))
        if not (isinstance(params, tuple) and all(
                isinstance(p, tuple) and len(p) == 2 and isinstance(p[0], str) for p in params)):
            raise ValueError(f"{own}.params = {self.params!r}: must be a dict of planner "
                             "parameters by name")
        object.__setattr__(self, "params", params)
        self.make_base()  # refuse unknown or bad planner parameters now, by name

    @classmethod
    def from_dict(cls, data: dict) -> HandoverSpec:
        """From a model's ``"handover"`` entry: ``{"base", "radius", "rule", "shape":
        {"kind", "r_alpha", "h_alpha"}}`` (``shape`` absent or null: the env's)."""
        check_entry("handover", data, {"base", "radius", "rule", "shape", "params"})
        shape = data.get("shape")
        if shape is not None:
            if not isinstance(shape, dict):
                raise ValueError(f"handover.shape = {shape!r}: must be a dict of kind, "
                                 "r_alpha, h_alpha, or null")
            try:
                shape = Shape(**shape)
            except TypeError as err:
                raise ValueError(f"handover.shape = {shape!r}: {err}; its keys are kind, "
                                 "r_alpha, h_alpha") from None
        params = data.get("params") or {}
        if not isinstance(params, dict):
            raise ValueError(f"handover.params = {params!r}: must be a dict of planner "
                             "parameters by name")
        return cls(data.get("base", "orca_jet"), data.get("radius", 0.3),
                   data.get("rule", "paper"), shape, params)

    def to_dict(self) -> dict:
        s = self.base_shape
        out = {"base": self.base, "radius": self.radius, "rule": self.rule,
               "shape": None if s is None else
               {"kind": s.kind, "r_alpha": s.r_alpha, "h_alpha": s.h_alpha}}
        if self.params:
            out["params"] = dict(self.params)
        return out

    def weight(self, state) -> np.ndarray:
        """``(B, N)`` share of the learned action each UAV flies."""
        return goal_weight(state.dist, self.radius)

    def make_base(self) -> Policy:
        return make_policy(self.base, rule=self.rule, params=dict(self.params))

    def base_config(self, config):
        """``config`` with the planner's interaction shape."""
        return with_shape(config, self.base_shape)


def blend(own: np.ndarray, planner: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """The action flown: ``clip(weight * own + (1 - weight) * planner, -1, 1)``, with
    ``own`` and ``planner`` ``(..., N, 3)`` and ``weight`` ``(..., N)``."""
    w = weight[..., None]
    return np.clip(w * own + (1.0 - w) * planner, -1.0, 1.0)
