"""Learned policies behind the one :class:`dwenv.policy.Policy` interface."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dwenv.braking import PairBraking, brake_actions
from dwenv.compensation import PushCompensation, compensate
from dwenv.core.observation import NEIGHBOR_FEATURES, SELF_FEATURES, observe
from dwenv.floor import GroundBarrier, barrier_actions
from dwenv.governor import SpeedGovernor, govern_actions
from dwenv.handover import HandoverSpec, blend
from dwenv.residual import ResidualSpec, augment, combine
from dwenv.shapes import Shape
from dwenv.shield import ShieldSpec, shield_actions
from dwenv.validation import check_int
from dwenv.yielding import GoalYield, yield_actions


def training_args(model_path) -> dict | None:
    """The ``train/ppo.py`` arguments a saved model was trained with, if they are beside it.

    Looks for ``<model>.json`` (a committed model's own, :func:`dwenv.models.describe`),
    then ``args.json`` in the model's folder and the one above (``checkpoints/``); a file
    counts when it holds a ``scenario`` key.
    """
    found = training_args_file(model_path)
    return None if found is None else found[1]


def training_args_file(model_path) -> tuple[Path, dict] | None:
    """The file :func:`training_args` reads, and what it holds; ``None``: none found."""
    from dwenv.models import describe

    own = describe(model_path)
    for cand in (own, own.parent / "args.json", own.parent.parent / "args.json"):
        if cand.is_file():
            try:
                data = json.loads(cand.read_text())
            except json.JSONDecodeError:
                continue
            if isinstance(data, dict) and "scenario" in data:
                return cand, data
    return None


def residual_spec(args: dict | None) -> ResidualSpec | None:
    """The residual a model was trained as, from its training arguments: the planner, the
    scale, the horizon rule (``"paper"`` for models saved before the field existed), the
    goal fade (0 for those) and the interaction shape the planner flew with."""
    if not args or not args.get("residual_base"):
        return None
    shape = None
    if "shape" in args:
        default = Shape()
        shape = Shape(args["shape"], args.get("r_alpha", default.r_alpha),
                      args.get("h_alpha", default.h_alpha))
    return ResidualSpec(args["residual_base"], args.get("residual_scale", 0.5), shape,
                        rule=args.get("residual_rule", "paper"),
                        goal_fade=args.get("residual_goal_fade", 0.0))


def model_entry(args: dict | None, key: str, reader):
    """A layer over a model's actions, from the ``key`` entry of its training arguments
    read by ``reader`` (a spec's ``from_dict``); ``None`` where there is none. The
    entries: ``"shield"`` (:mod:`dwenv.shield`), ``"handover"`` (:mod:`dwenv.handover`),
    ``"goal_yield"`` (:mod:`dwenv.yielding`), ``"compensation"``
    (:mod:`dwenv.compensation`), ``"braking"`` (:mod:`dwenv.braking`), ``"governor"``
    (:mod:`dwenv.governor`), ``"ground_barrier"`` (:mod:`dwenv.floor`)."""
    if not args or not args.get(key):
        return None
    return reader(args[key])


def handover_spec(args: dict | None) -> HandoverSpec | None:
    """The planner a model hands its final approach to (:mod:`dwenv.handover`)."""
    return model_entry(args, "handover", HandoverSpec.from_dict)


OBSERVATION_FIELDS = ("n_neighbors", "neighbor_metric", "observe_size", "altitude_cap",
                      "goal_cap")
"""EnvConfig fields that shape what a model observes; a saved model keeps its own."""


def trained_action_repeat(args: dict | None) -> int:
    """The control steps per action a model was trained with (1 for models trained before
    the field existed): ``action_repeat`` of its training arguments or of their ``env``."""
    if not args:
        return 1
    env = args.get("env") or {}
    return int(env.get("action_repeat", args.get("action_repeat", 1)))


def observation_options(args: dict | None) -> dict:
    """The observation settings a model was trained with (``OBSERVATION_FIELDS`` found in
    its training arguments, and in their ``env`` overrides, which lie over them)."""
    if not args:
        return {}
    env = args.get("env") or {}
    return {k: env[k] if k in env else args[k] for k in OBSERVATION_FIELDS
            if k in env or k in args}


def observed_neighbors(actor_dim: int, residual: bool, size: bool = False) -> int | None:
    """How many neighbours a network with ``actor_dim`` inputs observes (``None`` if the
    size fits no observation layout); ``size``: the layout of ``observe_size``."""
    k, rest = divmod(actor_dim - len(SELF_FEATURES) - size - (3 if residual else 0),
                     len(NEIGHBOR_FEATURES) + size)
    return k if k >= 0 and not rest else None


# Rows per network call. BLAS picks its kernel by the matrix's size, so a row's floats
# depend on how many rows go through with it (measured on MKL with AVX-512: a row's last
# bits differ between calls of 1-11 rows and of more); calls of one fixed size make every
# UAV's action independent of the episodes flown beside it and of those already finished,
# so an episode re-flown alone (`dwenv record --seed`) repeats its batch's floats.
# 64, not the 256 of sessions 18-33: one episode of 20 or 30 UAVs padded to 256 rows cost
# about 4x the network time of 64; from about 400 rows on the two cost the same. On this
# machine class every committed network gives the same floats with blocks of 12 to 1024
# rows, so episodes flown with 256 fly the same (`benchmarks/bench_policy.py` checks it).
ROW_BLOCK = 64


def predict_rows(model, rows: np.ndarray, deterministic: bool = True) -> np.ndarray:
    """``model.predict(rows)``, with the network run on blocks of exactly
    :data:`ROW_BLOCK` rows (the last padded with copies of the first row, whose actions are
    dropped): a row's action is the same bits whatever rows are evaluated with it. The
    conversion before and the clipping after are ``BasePolicy.predict``'s."""
    import torch
    from gymnasium import spaces

    m = rows.shape[0]
    if m == 0:
        return np.zeros((0, *model.action_space.shape), dtype=np.float32)
    padded = -(-m // ROW_BLOCK) * ROW_BLOCK
    if padded > m:
        rows = np.concatenate([rows, np.broadcast_to(rows[:1], (padded - m, rows.shape[1]))])
    policy = getattr(model, "policy", None)
    if not hasattr(policy, "_predict"):  # any object with SB3's predict
        return np.concatenate([np.asarray(model.predict(rows[lo:lo + ROW_BLOCK],
                                                        deterministic=deterministic)[0])
                               for lo in range(0, padded, ROW_BLOCK)])[:m]
    shape = model.action_space.shape
    policy.set_training_mode(False)
    obs, _ = policy.obs_to_tensor(rows)
    with torch.no_grad():
        acts = [policy._predict(obs[lo:lo + ROW_BLOCK], deterministic=deterministic)
                for lo in range(0, padded, ROW_BLOCK)]
    act = torch.cat(acts).cpu().numpy().reshape((-1, *shape))[:m]
    if isinstance(model.action_space, spaces.Box):
        if policy.squash_output:
            return policy.unscale_action(act)
        return np.clip(act, model.action_space.low, model.action_space.high)
    return act


class SB3Policy:
    """A Stable-Baselines3 model (trained on :class:`dwenv.sb3.DownwashVecEnv`) as a
    batched policy: every UAV's observation goes through the shared network, in calls of
    :data:`ROW_BLOCK` rows so that its action does not depend on the episodes beside it.

    Args:
        model: A loaded SB3 model, the path of a saved ``.zip`` (PPO), or the name of a
            committed model (:mod:`dwenv.models`, e.g. ``"residual_orca_jet_sphere"``).
        deterministic: Use the mean action (evaluation) rather than a sample.
        residual: The planner the model corrects (:mod:`dwenv.residual`). For a path it
            defaults to what the training arguments beside the model say.
        observation: EnvConfig overrides for what the model observes (``n_neighbors``,
            ``neighbor_metric``, ``observe_size``, ``altitude_cap``, ``goal_cap``:
            :data:`OBSERVATION_FIELDS`): the model sees the episode as it was trained to,
            whatever the evaluation config says. For a path, taken from the training
            arguments (a committed model's json may add one, as its ``altitude_cap``).
            Where ``n_neighbors`` is not given, it is read off the network's input size.
        action_repeat: The control steps the model holds each action for, its own
            control rate (``EnvConfig.action_repeat`` of its training). Under a config
            with a faster rate the policy holds its action for the difference, so it acts
            as it was trained to; it must be a multiple of the config's. For a path,
            taken from the training arguments (1 where they do not say); for a model
            object, ``None`` acts at the config's rate.
        handover: The planner that lands the UAVs (:mod:`dwenv.handover`): within its
            radius of the goal the model's action fades into the planner's. For a path it
            defaults to the ``"handover"`` entry of the training arguments (none where
            they have none).
        shield: An ORCA filter over the model's own actions (:mod:`dwenv.shield`),
            applied before the handover's blend. For a path it defaults to the
            ``"shield"`` entry of the training arguments (none where they have none).
        goal_yield: Arrived UAVs over a travelling UAV's goal step aside
            (:mod:`dwenv.yielding`), after the handover's blend, through the shield. For a
            path it defaults to the ``"goal_yield"`` entry of the training arguments.
        compensation: Push compensation (:mod:`dwenv.compensation`) over the actions
            flown, at every control step (also between the model's decisions), after the
            shield and the handover. For a path it defaults to the ``"compensation"``
            entry of the training arguments (none where they have none).
        braking: Pair braking (:mod:`dwenv.braking`) over the actions flown, at every
            control step, after the compensation. For a path it defaults to the
            ``"braking"`` entry of the training arguments (none where they have none).
        governor: A speed governor (:mod:`dwenv.governor`) over the actions flown, at
            every control step, after the braking. For a path it defaults to the
            ``"governor"`` entry of the training arguments (none where they have none).
        ground_barrier: A ground barrier (:mod:`dwenv.floor`) over the actions flown, at
            every control step, after the governor. For a path it defaults to the
            ``"ground_barrier"`` entry of the training arguments (none where they have
            none).
    """

    def __init__(self, model, deterministic: bool = True,
                 residual: ResidualSpec | None = None, observation: dict | None = None,
                 action_repeat: int | None = None, handover: HandoverSpec | None = None,
                 shield: ShieldSpec | None = None,
                 compensation: PushCompensation | None = None,
                 goal_yield: GoalYield | None = None, braking: PairBraking | None = None,
                 governor: SpeedGovernor | None = None,
                 ground_barrier: GroundBarrier | None = None):
        import torch

        # One thread: a small MLP's inference is faster so on 2-vCPU machines, and
        # multi-threaded BLAS may change its thread count with the machine's load, which
        # changes the floats and so (the paper scenario is chaotic) whole episodes.
        torch.set_num_threads(1)
        if isinstance(model, (str, bytes)) or hasattr(model, "__fspath__"):

            from stable_baselines3 import PPO

            from dwenv.models import resolve

            name = model if not isinstance(model, bytes) else model.decode()
            path = resolve(name)
            args = training_args(name)
            if residual is None:
                residual = residual_spec(args)
            if observation is None:
                observation = observation_options(args)
            if action_repeat is None:
                action_repeat = trained_action_repeat(args)
            if handover is None:
                handover = handover_spec(args)
            if shield is None:
                shield = model_entry(args, "shield", ShieldSpec.from_dict)
            if compensation is None:
                compensation = model_entry(args, "compensation", PushCompensation.from_dict)
            if goal_yield is None:
                goal_yield = model_entry(args, "goal_yield", GoalYield.from_dict)
            if braking is None:
                braking = model_entry(args, "braking", PairBraking.from_dict)
            if governor is None:
                governor = model_entry(args, "governor", SpeedGovernor.from_dict)
            if ground_barrier is None:
                ground_barrier = model_entry(args, "ground_barrier", GroundBarrier.from_dict)
            model = PPO.load(path, device="cpu")
        unknown = set(observation or {}) - set(OBSERVATION_FIELDS)
        if unknown:
            raise ValueError(f"SB3Policy observation = {observation!r}: only "
                             f"{OBSERVATION_FIELDS} may be set")
        self.observation = dict(observation or {})
        self.model = model
        if "n_neighbors" not in self.observation:
            # Models saved before the field was recorded: their input size says how many
            # neighbours they observe, so they fly under a config that observes others.
            k = observed_neighbors(self._actor_dim(), residual is not None,
                                   bool(self.observation.get("observe_size", False)))
            if k is not None:
                self.observation["n_neighbors"] = k
        if action_repeat is not None:
            check_int("SB3Policy", "action_repeat", action_repeat, 1)
        self.action_repeat = action_repeat
        self._held = None  # the last action, held between the model's decisions
        self.deterministic = deterministic
        self.residual = residual
        self._base = residual.make_base() if residual is not None else None
        layers = (("handover", handover, HandoverSpec), ("shield", shield, ShieldSpec),
                  ("compensation", compensation, PushCompensation),
                  ("goal_yield", goal_yield, GoalYield), ("braking", braking, PairBraking),
                  ("governor", governor, SpeedGovernor),
                  ("ground_barrier", ground_barrier, GroundBarrier))
        for name, layer, kind in layers:
            if layer is not None and not isinstance(layer, kind):
                raise ValueError(f"SB3Policy {name} = {layer!r}: must be a "
                                 f"{kind.__module__}.{kind.__name__} or None")
        self.handover = handover
        self._lander = handover.make_base() if handover is not None else None
        self.shield = shield
        self.compensation = compensation
        self.goal_yield = goal_yield
        self.braking = braking
        self.governor = governor
        self.ground_barrier = ground_barrier
        # (env config, model's config, residual planner's config, handover planner's config)
        self._for = (None, None, None, None)

    def _configs(self, config):
        """``(what the model observes with, what its residual's planner flies with, what
        its handover's planner flies with)`` for ``config``: the training settings laid
        over it, computed once per config."""
        if self._for[0] is not config:
            same = all(getattr(config, k) == v for k, v in self.observation.items())
            obs = config if same else config.replace(**self.observation)
            base = self.residual.base_config(config) if self.residual is not None else None
            land = self.handover.base_config(config) if self.handover is not None else None
            self._for = (config, obs, base, land)
        return self._for[1:]

    def _actor_dim(self) -> int:
        """Features the actor reads: all of them, or, with a centralised critic
        (:mod:`dwenv.mappo`), the leading block before the critic's."""
        policy = getattr(self.model, "policy", None)
        return getattr(policy, "actor_dim", self.model.observation_space.shape[0])

    def reset(self, config, state) -> None:
        expected = (self._actor_dim(),)
        got = (observe(self._configs(config)[0], state).shape[-1]
               + (3 if self._base is not None else 0),)
        if expected != got:
            raise ValueError(f"the model observes {expected} features but this config gives "
                             f"{got}: n_neighbors and the residual must match the training "
                             "config")
        if self.action_repeat is not None and self.action_repeat % config.action_repeat:
            raise ValueError(f"the model acts every {self.action_repeat} control steps, which "
                             f"is not a multiple of this config's action_repeat = "
                             f"{config.action_repeat}")
        self._held = None
        if self._base is not None:
            self._base.reset(self._configs(config)[1], state)
        if self._lander is not None:
            self._lander.reset(self._configs(config)[2], state)

    def compact(self, keep) -> None:
        """Keep the held actions, and the residual's and handover's planners' memory, of
        the episodes that go on (:class:`dwenv.policy.Policy`): the evaluator then drops
        finished episodes from the batch. The network runs on fixed-size blocks of rows,
        so no episode's floats change."""
        if self._held is not None:
            self._held = self._held[keep]
        for planner in (self._base, self._lander):
            if planner is None:
                continue
            if not hasattr(planner, "compact"):
                raise TypeError(f"SB3Policy.compact: its planner {planner!r} keeps its "
                                "whole batch (it has no compact(keep))")
            planner.compact(keep)

    def act(self, config, state) -> np.ndarray:
        """Normalised actions; between the model's decisions (episodes whose control
        step count is not a multiple of its ``action_repeat``) the held ones."""
        new = state.steps % (self.action_repeat or config.action_repeat) == 0
        held = self._held
        if held is not None and held.shape[:2] == state.uav.pos.shape[:2] and not new.any():
            return self._flown(config, state, held)
        fresh = self._decide(config, state)
        if held is not None and held.shape == fresh.shape and not new.all():
            fresh = np.where(new[:, None, None], fresh, held)
        self._held = fresh
        return self._flown(config, state, fresh)

    def _flown(self, config, state, action: np.ndarray) -> np.ndarray:
        """The layers applied at every control step: compensation, braking, the speed
        governor, then the ground barrier."""
        if self.compensation is not None:
            action = compensate(config, state, action, self.compensation)
        if self.braking is not None:
            action = brake_actions(config, state, action, self.braking)
        if self.governor is not None:
            action = govern_actions(config, state, action, self.governor)
        if self.ground_barrier is not None:
            action = barrier_actions(config, state, action, self.ground_barrier)
        return action

    def _decide(self, config, state) -> np.ndarray:
        obs_config, base_config, land_config = self._configs(config)
        obs = observe(obs_config, state)
        base = None
        if self._base is not None:
            base = self._base.act(base_config, state)
            obs = augment(obs, base)
        b, n, d = obs.shape
        full = self.model.observation_space.shape[0]
        if full > d:  # a centralised critic's block: zeros, which the actor never reads
            obs = np.concatenate([obs, np.zeros((b, n, full - d), dtype=obs.dtype)], axis=-1)
            d = full
        act = predict_rows(self.model, obs.reshape(b * n, d), self.deterministic)
        act = act.astype(np.float64).reshape(b, n, 3)
        if base is not None:
            act = combine(base, act, self.residual.scale, self.residual.weight(state))
        else:
            act = np.clip(act, -1.0, 1.0)
        if self.shield is not None:
            act = shield_actions(config, state, act, self.shield)
        if self._lander is not None:
            act = blend(act, self._lander.act(land_config, state), self.handover.weight(state))
        if self.goal_yield is not None:
            act = yield_actions(config, state, act, self.goal_yield, self.shield)
        return act
