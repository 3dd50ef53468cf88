"""Learned policies behind the one :class:`dwenv.policy.Policy` interface."""

from __future__ import annotations

import json

import numpy as np

from dwenv.core.observation import observe
from dwenv.residual import ResidualSpec, augment, combine
from dwenv.shapes import Shape


def training_args(model_path) -> dict | None:
    """The ``train/ppo.py`` arguments a saved model was trained with, if they are beside it.

    Looks for ``<model>.json``, then ``args.json`` in the model's folder and the one above
    (``checkpoints/``); a file counts when it holds a ``scenario`` key.
    """
    from dwenv.models import resolve

    path = resolve(model_path)
    for cand in (path.with_suffix(".json"), path.parent / "args.json",
                 path.parent.parent / "args.json"):
        if cand.is_file():
            try:
                data = json.loads(cand.read_text())
            except json.JSONDecodeError:
                continue
            if isinstance(data, dict) and "scenario" in data:
                return data
    return None


def residual_spec(args: dict | None) -> ResidualSpec | None:
    """The residual a model was trained as, from its training arguments: the planner, the
    scale and the interaction shape the planner flew with."""
    if not args or not args.get("residual_base"):
        return None
    shape = None
    if "shape" in args:
        default = Shape()
        shape = Shape(args["shape"], args.get("r_alpha", default.r_alpha),
                      args.get("h_alpha", default.h_alpha))
    return ResidualSpec(args["residual_base"], args.get("residual_scale", 0.5), shape)


OBSERVATION_FIELDS = ("n_neighbors", "neighbor_metric")
"""EnvConfig fields that shape what a model observes; a saved model keeps its own."""


def observation_options(args: dict | None) -> dict:
    """The observation settings a model was trained with (``OBSERVATION_FIELDS`` found in
    its training arguments)."""
    return {k: args[k] for k in OBSERVATION_FIELDS if args and k in args}


class SB3Policy:
    """A Stable-Baselines3 model (trained on :class:`dwenv.sb3.DownwashVecEnv`) as a
    batched policy: every UAV's observation goes through the shared network at once.

    Args:
        model: A loaded SB3 model, the path of a saved ``.zip`` (PPO), or the name of a
            committed model (:mod:`dwenv.models`, e.g. ``"residual_orca_jet_sphere"``).
        deterministic: Use the mean action (evaluation) rather than a sample.
        residual: The planner the model corrects (:mod:`dwenv.residual`). For a path it
            defaults to what the training arguments beside the model say.
        observation: EnvConfig overrides for what the model observes (``n_neighbors``,
            ``neighbor_metric``): the model sees the episode as it was trained to, whatever
            the evaluation config says. For a path, taken from the training arguments.
    """

    def __init__(self, model, deterministic: bool = True,
                 residual: ResidualSpec | None = None, observation: dict | None = None):
        import torch

        # One thread: a small MLP's inference is faster so on 2-vCPU machines, and
        # multi-threaded BLAS may change its thread count with the machine's load, which
        # changes the floats and so (the paper scenario is chaotic) whole episodes.
        torch.set_num_threads(1)
        if isinstance(model, (str, bytes)) or hasattr(model, "__fspath__"):

            from stable_baselines3 import PPO

            from dwenv.models import resolve

            path = resolve(model if not isinstance(model, bytes) else model.decode())
            args = training_args(path)
            if residual is None:
                residual = residual_spec(args)
            if observation is None:
                observation = observation_options(args)
            model = PPO.load(path, device="cpu")
        unknown = set(observation or {}) - set(OBSERVATION_FIELDS)
        if unknown:
            raise ValueError(f"SB3Policy observation = {observation!r}: only "
                             f"{OBSERVATION_FIELDS} may be set")
        self.observation = dict(observation or {})
        self.model = model
        self.deterministic = deterministic
        self.residual = residual
        self._base = residual.make_base() if residual is not None else None
        self._for = (None, None, None)  # (env config, model's config, planner's config)

    def _configs(self, config):
        """``(what the model observes with, what its planner flies with)`` for ``config``:
        the training settings laid over it, computed once per config."""
        if self._for[0] is not config:
            same = all(getattr(config, k) == v for k, v in self.observation.items())
            obs = config if same else config.replace(**self.observation)
            base = self.residual.base_config(config) if self.residual is not None else None
            self._for = (config, obs, base)
        return self._for[1], self._for[2]

    def reset(self, config, state) -> None:
        expected = self.model.observation_space.shape
        got = (observe(self._configs(config)[0], state).shape[-1]
               + (3 if self._base is not None else 0),)
        if expected != got:
            raise ValueError(f"the model observes {expected} features but this config gives "
                             f"{got}: n_neighbors and the residual must match the training "
                             "config")
        if self._base is not None:
            self._base.reset(self._configs(config)[1], state)

    def act(self, config, state) -> np.ndarray:
        obs_config, base_config = self._configs(config)
        obs = observe(obs_config, state)
        base = None
        if self._base is not None:
            base = self._base.act(base_config, state)
            obs = augment(obs, base)
        b, n, d = obs.shape
        act, _ = self.model.predict(obs.reshape(b * n, d), deterministic=self.deterministic)
        act = np.asarray(act, dtype=np.float64).reshape(b, n, 3)
        if base is not None:
            return combine(base, act, self.residual.scale)
        return np.clip(act, -1.0, 1.0)
