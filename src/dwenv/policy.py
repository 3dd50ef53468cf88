"""One policy interface for scripted and learned planners alike.

A policy maps the batched core state of B episodes x N UAVs to ``(B, N, 3)``
normalised actions in [-1, 1], which the env flies through the same downwash-aware
dynamics whatever produced them. ``run_parallel`` adapts a policy to the dict-in,
dict-out ParallelEnv loop.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Protocol, runtime_checkable

import numpy as np

from dwenv.config import EnvConfig
from dwenv.core.state import EnvState


@runtime_checkable
class Policy(Protocol):
    """Batched state in, batched normalised actions out."""

    def reset(self, config: EnvConfig, state: EnvState) -> None:
        """Called after every reset of the episodes (a policy may keep memory)."""

    def act(self, config: EnvConfig, state: EnvState) -> np.ndarray:
        """``(B, N, 3)`` actions in [-1, 1] for every UAV of every episode."""

    # Optional: ``compact(keep)``, where ``keep`` indexes the episodes that go on. The
    # evaluator then drops finished episodes from the batch instead of flying them to the
    # end of the longest one; a policy with memory per episode indexes it by ``keep``. A
    # policy without ``compact`` keeps its whole batch. The scripted planners and
    # ``SB3Policy`` compact (its network runs on fixed-size blocks of rows, so a row's
    # floats do not depend on how many rows it is given: dwenv.learned.predict_rows).


def acceleration_to_action(config: EnvConfig, acc: np.ndarray) -> np.ndarray:
    """Normalised action that makes the env command the acceleration ``acc`` (m/s^2).

    ``acc`` is first limited to the norm ``a_max`` (what the env would do), so every
    component of the result lies in [-1, 1]. Needs ``action_type="acceleration"``.
    """
    if config.action_type != "acceleration":
        raise ValueError(f"action_type = {config.action_type!r}: an acceleration planner "
                         "needs action_type='acceleration'")
    acc = np.asarray(acc, dtype=np.float64)
    norm = np.linalg.norm(acc, axis=-1, keepdims=True)
    return acc * np.minimum(1.0, config.a_max / np.maximum(norm, 1e-300)) / config.a_max


def run_parallel(policy: Policy, env, seed: int | None = None, recorder=None) -> dict:
    """Fly one episode of a ParallelEnv with a batched policy; returns its statistics.

    Args:
        policy: Any :class:`Policy`.
        env: A :class:`~dwenv.env.DownwashParallelEnv`.
        seed: Seed of the reset.
        recorder: Optional :class:`~dwenv.rendering.recorder.EpisodeRecorder`.
    """
    env.reset(seed=seed)
    policy.reset(env.config, env.core_state)
    if recorder is not None:
        recorder.add(env.core_state)
    info = {}
    while env.agents:
        act = policy.act(env.config, env.core_state)[0]
        actions = {a: act[i] for i, a in enumerate(env.possible_agents)}
        _, _, _, _, info = env.step(actions)
        if recorder is not None:
            recorder.add(env.core_state)
    return next(iter(info.values()))["episode_stats"]


PLANNERS = ("flocking", "orca", "orca_jet", "nav")
# How the scripted planners set their horizon: from the vehicle, or as the paper does.
PLANNER_RULES = ("vehicle", "paper")


def make_policy(name: str, rule: str = "vehicle", params: dict | None = None, *,
                load: bool = True) -> Policy | None:
    """A planner by name: ``flocking``, ``orca``, ``orca_jet``, ``nav``, ``choreography`` or
    ``ppo:PATH.zip``.

    ``rule`` sets the scripted planners' horizon: ``"vehicle"`` (default) from the
    vehicle's response time, ``"paper"`` the paper's (Table 1; docs/BASELINES.md).

    ``orca_jet`` is ORCA that also keeps neighbours out of each UAV's jet column
    (``OrcaParams(jet_column=True)``, docs/BASELINES.md): downwash-aware, not the paper's.

    ``choreography`` is a centralised reference for the paper's literal force law
    (:mod:`dwenv.baselines.choreography`): not in ``PLANNERS``, since it takes no shape,
    horizon or planner parameters and cannot serve as a residual's or handover's base.

    A learned model that was trained as a residual on a planner (docs/RL.md) brings that
    planner along: its training arguments beside the ``.zip`` say which.

    ``params`` sets planner parameters by name (a sweep's or the shape tuner's):
    ``OrcaParams`` fields for ``orca``/``orca_jet`` (``{"tau": 0.8}``), ``FlockingParams``
    fields for ``flocking`` (laid over the ones derived from the config). Any policy also
    takes ``"compensation"``: push compensation over its actions
    (:mod:`dwenv.compensation`), a threshold in m/s^2 or a dict of
    :class:`~dwenv.compensation.PushCompensation` fields.

    ``load=False`` only checks the arguments, raising what building the policy would, and
    returns ``None``: a learned model's file is found but its network is not loaded (a
    sweep checks every cell's policy so before it runs any).
    """
    policy = _make_policy(name, rule, params, load)
    return policy if load else None


def _make_policy(name: str, rule: str, params: dict | None, load: bool) -> Policy | None:
    if rule not in PLANNER_RULES:
        raise ValueError(f"rule = {rule!r}: must be one of {PLANNER_RULES}")
    params = dict(params or {})
    if "compensation" in params:
        from dwenv.compensation import Compensated, PushCompensation

        spec = PushCompensation.from_value(params.pop("compensation"))
        inner = _make_policy(name, rule, params, load)
        return Compensated(inner, spec) if load else None
    if params and name not in ("orca", "orca_jet", "flocking"):
        raise ValueError(f"policy {name!r} takes no planner parameters (got {sorted(params)}); "
                         "only orca, orca_jet and flocking do (any policy takes compensation)")
    if name.startswith("ppo:"):
        if not load:
            from dwenv.models import resolve

            resolve(name[4:])  # a ValueError naming the committed models where it is none
            return None
        from dwenv.learned import SB3Policy

        return SB3Policy(name[4:])
    if name == "flocking":
        from dwenv.baselines.flocking import FlockingPolicy

        return FlockingPolicy(rule=rule, overrides=params)
    if name == "nav":
        from dwenv.baselines.flocking import NavigationPolicy

        return NavigationPolicy()
    if name == "choreography":
        from dwenv.baselines.choreography import ChoreographyPolicy

        return ChoreographyPolicy()
    if name in ("orca", "orca_jet"):
        from dwenv.baselines.orca import OrcaParams, OrcaPolicy

        allowed = {f.name for f in fields(OrcaParams)}
        bad = sorted(set(params) - allowed)
        if bad:
            raise ValueError(f"unknown OrcaParams field(s) {bad}; allowed: {sorted(allowed)}")
        base = {"jet_column": name == "orca_jet", "rule": rule}
        return OrcaPolicy(OrcaParams(**{**base, **params}))
    raise ValueError(f"policy = {name!r}: must be one of "
                     f"{PLANNERS + ('choreography', 'ppo:PATH.zip')}")
