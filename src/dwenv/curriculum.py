"""Training curricula: which env config each PPO rollout flies (docs/RL.md, "Curriculum").

A curriculum is a list of stages, easy first. A stage lasts until a number of agent-steps
and holds a *mix* of env configs (fleet sizes, densities, scenarios); every draw (a
block of ``TrainArgs.curriculum_block`` rollouts) flies one config of its stage's mix,
drawn at random from a generator seeded by the run seed and the draw's index, so a
resumed run draws what an unbroken one draws. A new config resets every copy, which
cuts their episodes short: draws rarer than episodes end keep that cost small. SB3
keeps a fixed number of slots (``n_envs x N``), so each config of a mix flies
``slots / N`` copies of its N UAVs, and every N must divide the slot count.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dwenv.config import EnvConfig
from dwenv.overrides import build_config, merge


@dataclass(frozen=True)
class Stage:
    """Train on ``mix`` (one config per rollout, drawn uniformly) until ``until``
    agent-steps (the last stage: to the end of the run)."""

    until: int
    mix: tuple[EnvConfig, ...]


def build_stages(spec: list, base: dict, over: dict, slots: int) -> list[Stage]:
    """Stages from a list of ``{"until": steps, "mix": [EnvConfig overrides, ...]}``.

    Each override dict is laid over the run's own config (``base`` fields, then the run's
    ``over``rides, then the stage's; an entry that names a ``scenario`` brings its own
    ``scenario_params``), as :func:`dwenv.overrides.build_config` builds any
    config. Raises ``ValueError`` naming the stage for a bad layout, a bad config, or a
    fleet size that does not divide ``slots``.
    """
    if not isinstance(spec, list):
        raise ValueError(f"curriculum = {spec!r}: must be a list of stages")
    stages, last = [], 0
    for k, item in enumerate(spec):
        where = f"curriculum[{k}]"
        if not isinstance(item, dict) or set(item) - {"until", "mix"} or "mix" not in item:
            raise ValueError(f"{where} = {item!r}: must be a dict with 'mix' (a list of "
                             "EnvConfig overrides) and 'until' (agent-steps)")
        until = item.get("until", math.inf if k == len(spec) - 1 else None)
        if until is None or not (until == math.inf or isinstance(until, int)) or until <= last:
            raise ValueError(f"{where}.until = {item.get('until')!r}: must be an integer "
                             f"above the previous stage's ({last})")
        mix = item["mix"]
        if not isinstance(mix, list) or not mix:
            raise ValueError(f"{where}.mix = {mix!r}: must be a non-empty list of dicts")
        configs = []
        for q, extra in enumerate(mix):
            if not isinstance(extra, dict):
                raise ValueError(f"{where}.mix[{q}] = {extra!r}: must be a dict of overrides")
            under, layered = base, merge(over, extra)
            if "scenario" in extra:  # a new scenario brings its own parameters only
                layered["scenario_params"] = dict(extra.get("scenario_params", {}))
                under = {k: v for k, v in base.items() if k != "scenario_params"}
            try:
                cfg = build_config(under, layered)
            except ValueError as exc:
                raise ValueError(f"{where}.mix[{q}]: {exc}") from exc
            if slots % cfg.n_uavs:
                raise ValueError(f"{where}.mix[{q}] flies {cfg.n_uavs} UAVs, which does not "
                                 f"divide the run's {slots} slots (n_envs x N)")
            configs.append(cfg)
        stages.append(Stage(until=until, mix=tuple(configs)))
        last = until
    return stages


def pick(stages: list[Stage], step: int, seed: int, rollout: int) -> EnvConfig:
    """The config that draw number ``rollout`` (a rollout, or a block of them), starting
    at agent-step ``step``, flies."""
    stage = next((s for s in stages if step < s.until), stages[-1])
    if len(stage.mix) == 1:
        return stage.mix[0]
    return stage.mix[int(np.random.default_rng((seed, rollout)).integers(len(stage.mix)))]


def paper_mix(sizes, densities=(1.0,), **extra) -> list[dict]:
    """Mix entries for the ``paper`` scenario at ``sizes`` fleet sizes (half hovering,
    half crossing) and ``densities`` relative to the paper's 20 UAVs in 2 x 2 x 1 m: the
    box keeps its 2:2:1 proportions and holds N / density UAVs at the paper's spacing."""
    out = []
    for n in sizes:
        for rho in densities:
            side = 2.0 * (n / (20.0 * rho)) ** (1.0 / 3.0)
            out.append({"scenario": "paper", "scenario_params": {
                "n_hover": n // 2, "n_travel": n - n // 2,
                "size": [round(side, 4), round(side, 4), round(side / 2, 4)]}, **extra})
    return out
