"""A Stable-Baselines3 ``VecEnv`` over the batched core, with parameter sharing.

``DownwashVecEnv(config, n_envs)`` runs ``n_envs`` copies of the env in one batched core
state; every UAV of every copy is one slot, so SB3 sees ``n_envs * N`` environments and
trains one shared policy. Stepping is vectorised over all slots; episodes end for all
UAVs of a copy together and that copy is reset automatically, its slots' infos carrying
``terminal_observation``, ``TimeLimit.truncated`` and a Monitor-style ``episode``
(return and length of that UAV, elapsed time). Needs the ``train`` extra (docs/RL.md).

With ``respawn=True`` a collision ends only the collided UAVs' lives: they return to
their starts (:func:`dwenv.core.engine.respawn`), their slots end an episode of their
own, and the copy's other UAVs fly on (docs/RL.md, "Respawning collided UAVs").

With ``residual=ResidualSpec(...)`` the slots' actions are corrections on top of a
scripted planner and the observations carry the planner's action (:mod:`dwenv.residual`).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from gymnasium import spaces

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ModuleNotFoundError as exc:  # the core install has no SB3
    raise ModuleNotFoundError(
        "dwenv.sb3 needs stable-baselines3, the 'train' extra: pip install torch==2.13.0 "
        "&& pip install 'dwenv[train]'") from exc

from dwenv.config import EnvConfig
from dwenv.core import engine
from dwenv.core.critic import critic_dim, critic_features
from dwenv.core.observation import obs_dim, observe, observed_neighbors
from dwenv.core.reward import default_reward
from dwenv.core.state import STATE_TYPES
from dwenv.residual import ResidualSpec, augment, combine
from dwenv.validation import check_seed


def replace_episodes(state, fresh, idx: np.ndarray):
    """``state`` with the episodes ``idx`` replaced by the episodes of ``fresh`` (in order).

    Works field by field on the nested state dataclasses, whose arrays all lead with B;
    other fields (the jet parameters) are shared by every episode and kept.
    """
    changes = {}
    for f in dataclasses.fields(state):
        old, new = getattr(state, f.name), getattr(fresh, f.name)
        if isinstance(old, STATE_TYPES):
            changes[f.name] = replace_episodes(old, new, idx)
        elif isinstance(old, np.ndarray):
            arr = old.copy()
            arr[idx] = new
            changes[f.name] = arr
    return dataclasses.replace(state, **changes)


class DownwashVecEnv(VecEnv):
    """``n_envs`` env copies x N UAVs as ``n_envs * N`` SB3 slots (one shared policy).

    Slot ``b * N + i`` is UAV i of copy b. Copy b draws its first episode from
    ``np.random.default_rng(seed + b)`` after ``seed(seed)`` (SB3's ``seed + idx``), the
    episode the evaluator calls ``b`` for that seed, and continues that generator on
    automatic resets.

    Args:
        config: The env config (or keyword arguments of :class:`EnvConfig`).
        n_envs: Number of env copies B.
        reward_fn: Reward function (default: :func:`dwenv.core.reward.default_reward`).
        residual: Train a correction on top of this planner (observations gain the
            planner's 3 action components), or ``None`` for plain actions.
        critic: Append each slot's centralised-critic block (:mod:`dwenv.core.critic`)
            to its observation, for :class:`dwenv.mappo.CentralCriticPolicy`; the first
            ``actor_dim`` features stay the actor's observation.
        respawn: Return collided UAVs to their starts at the end of the env step in
            which they collided, each slot's life ending there (``done`` with its
            terminal observation), the copy's episode going on; the copy ends on success
            (every UAV of the current lives at its goal with none collided) or at the
            time limit. Needs ``config.terminate_on_collision = False``.
    """

    def __init__(self, config: EnvConfig | None = None, n_envs: int = 8, reward_fn=None,
                 residual: ResidualSpec | None = None, critic: bool = False,
                 respawn: bool = False, **kwargs):
        if config is None:
            config = EnvConfig.from_kwargs(**kwargs)
        elif kwargs:
            config = config.replace(**kwargs)
        if not (isinstance(n_envs, int) and n_envs >= 1):
            raise ValueError(f"n_envs = {n_envs!r}: must be an integer >= 1")
        self.config = config
        self.n_copies = n_envs
        self.n_uavs = config.n_uavs
        self.reward_fn = reward_fn or default_reward
        self.render_mode = None
        self.residual = residual
        self._base = residual.make_base() if residual is not None else None
        self._base_act = None
        if not isinstance(critic, bool):
            raise ValueError(f"critic = {critic!r}: must be True or False")
        self.critic = critic
        if not isinstance(respawn, bool):
            raise ValueError(f"respawn = {respawn!r}: must be True or False")
        self.respawn = respawn
        self._check_respawn(config)
        self.actor_dim = obs_dim(config) + (3 if residual is not None else 0)
        full = self.actor_dim + (critic_dim(config) if critic else 0)
        obs_space = spaces.Box(-np.inf, np.inf, (full,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        super().__init__(n_envs * self.n_uavs, obs_space, act_space)
        self._rngs: list[np.random.Generator] | None = None
        self._state = None
        self._actions = None
        self._ep_return = np.zeros((n_envs, self.n_uavs))
        self._life_start = np.zeros((n_envs, self.n_uavs), dtype=np.int64)  # control steps
        self._t0 = time.time()

    def _check_respawn(self, config: EnvConfig) -> None:
        if self.respawn and config.terminate_on_collision:
            raise ValueError("respawn=True needs a config with terminate_on_collision=False "
                             "(a collision must not end the copy's episode)")

    def reconfigure(self, config: EnvConfig, seed: int) -> None:
        """Fly ``config`` from the next ``reset()``: ``num_envs / N`` copies of its N UAVs
        (a curriculum's next stage, :mod:`dwenv.curriculum`), copy b drawing its episodes
        from ``np.random.default_rng(seed + b)``. The slot count, the observation and the
        action spaces stay as they are: N must divide the slots, and the config must give
        the same observation size."""
        n = config.n_uavs
        if self.num_envs % n:
            raise ValueError(f"config flies {n} UAVs, which does not divide this VecEnv's "
                             f"{self.num_envs} slots")
        dim = obs_dim(config) + (3 if self.residual is not None else 0)
        if dim != self.actor_dim or (self.critic and critic_dim(config) != critic_dim(
                self.config)):
            raise ValueError(f"config gives {dim} observation features, this VecEnv "
                             f"{self.actor_dim}: n_neighbors must stay the same")
        self._check_respawn(config)
        self.config = config
        self.n_copies, self.n_uavs = self.num_envs // n, n
        self._ep_return = np.zeros((self.n_copies, n))
        self._life_start = np.zeros((self.n_copies, n), dtype=np.int64)
        self._rngs = [np.random.default_rng(seed + b) for b in range(self.n_copies)]
        self._state = None

    # -- the VecEnv contract --------------------------------------------------------------
    def seed(self, seed: int | None = None):
        """SB3's: copy b draws from ``seed + b`` at the next reset (``None``: a random
        seed); a seed that is no integer >= 0 is refused by name."""
        return super().seed(check_seed("seed", seed))

    def reset(self) -> np.ndarray:
        seeds = self._seeds[: self.n_copies]
        if self._rngs is None or any(s is not None for s in seeds):
            self._rngs = [np.random.default_rng(s) for s in seeds]
        self._reset_seeds()
        scenes = self._scenes()
        self._reset_options()
        self._state = engine.reset(self.config, self._rngs, scenes)
        self._ep_return[:] = 0.0
        self._life_start[:] = 0
        if self._base is not None:
            self._base.reset(self.config, self._state)
        return self._flat(self._observe())

    def _scenes(self) -> list[dict] | None:
        """The scenes SB3's ``set_options`` gave for this reset, one per copy: the ``start``
        and ``goal`` of its slots' options (``set_options(dict)`` gives every copy one;
        a list, one dict a slot, must give the N slots of a copy the same scene or
        nothing). Other keys are named in a warning. ``None``: every copy draws."""
        opts = getattr(self, "_options", None) or []
        if not any(opts):
            return None
        n, scenes = self.n_uavs, []
        for b in range(self.n_copies):
            mine = opts[b * n:(b + 1) * n]
            given = next((o for o in mine if o), {})
            for k, o in enumerate(mine):
                if o and not _same_options(o, given):
                    raise ValueError(
                        f"options of slot {b * n + k} differ from those of slot "
                        f"{b * n + mine.index(given)}: the {n} slots of copy {b} are the UAVs "
                        "of one episode and fly one scene (give them one options dict, or "
                        "set_options(dict) for every copy)")
            scenes.append(engine.scene_options(given, where=f"options of copy {b}", stacklevel=5))
        return scenes

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._state is None:
            raise RuntimeError("step() called before reset(): call reset() first")
        act = np.asarray(self._actions, dtype=np.float64)
        if act.shape != (self.num_envs, 3):
            raise ValueError(f"actions have shape {act.shape}: expected ({self.num_envs}, 3)")
        if not np.isfinite(act).all():
            bad = int(np.flatnonzero(~np.isfinite(act).all(axis=1))[0])
            raise ValueError(f"action of slot {bad} = {act[bad].tolist()}: must be finite")
        b, n = self.n_copies, self.n_uavs
        act = act.reshape(b, n, 3)
        if self._base is not None:
            act = combine(self._base_act, act, self.residual.scale,
                          self.residual.weight(self._state))
        self._state, reward, events = engine.step(self.config, self._state, act,
                                                  self.reward_fn)
        self._ep_return += reward
        obs = self._observe()
        done_env = events.terminated | events.truncated
        dones = np.repeat(done_env, n)
        infos = [{} for _ in range(self.num_envs)]
        changed = False
        if self.respawn and self._state.collided.any():
            changed = self._respawn(obs, dones, infos)
        ended = np.flatnonzero(done_env)
        if ended.size:
            elapsed = round(time.time() - self._t0, 6)
            for e in ended:
                trunc = bool(events.truncated[e])
                summary = engine.episode_summary(self.config, self._state, int(e))
                for i in range(n):
                    infos[e * n + i] = {
                        "terminal_observation": obs[e, i].copy(),
                        "TimeLimit.truncated": trunc,
                        "episode": {"r": float(self._ep_return[e, i]),
                                    "l": self._life_length(e, i), "t": elapsed},
                        "episode_stats": summary,
                    }
            fresh = engine.reset(self.config, [self._rngs[e] for e in ended])
            self._state = replace_episodes(self._state, fresh, ended)
            self._ep_return[ended] = 0.0
            self._life_start[ended] = 0
            if self._base is not None:
                self._base.reset(self.config, self._state)
            changed = True
        if changed:
            obs = self._observe()
        return self._flat(obs), reward.reshape(-1).astype(np.float32), dones, infos

    def _life_length(self, e: int, i: int) -> int:
        """Env steps UAV i of copy e has flown in its current life (its episode)."""
        flown = int(self._state.steps[e] - self._life_start[e, i])
        return -(-flown // self.config.action_repeat)

    def _respawn(self, obs: np.ndarray, dones: np.ndarray, infos: list) -> bool:
        """Return the collided UAVs of running copies to their starts; their slots end
        a life (``done``, terminal observation, Monitor-style ``episode``). Returns
        whether any UAV was returned."""
        state, back = engine.respawn(self.config, self._state, self._state.collided)
        if not back.any():
            return False
        elapsed = round(time.time() - self._t0, 6)
        n = self.n_uavs
        for e, i in zip(*np.nonzero(back), strict=True):
            slot = int(e) * n + int(i)
            dones[slot] = True
            infos[slot] = {"terminal_observation": obs[e, i].copy(),
                           "TimeLimit.truncated": False,
                           "episode": {"r": float(self._ep_return[e, i]),
                                       "l": self._life_length(e, i), "t": elapsed},
                           "respawned": True}
        self._state = state
        self._ep_return[back] = 0.0
        self._life_start[back] = state.steps[:, None].repeat(n, axis=1)[back]
        return True

    def _observe(self) -> np.ndarray:
        """``(B, N, D)`` observations; with a residual, the planner's action appended."""
        neighbors = observed_neighbors(self.config, self._state)
        obs = observe(self.config, self._state, neighbors)
        if self._base is not None:
            self._base_act = self._base.act(self.config, self._state)
            obs = augment(obs, self._base_act)
        if self.critic:
            crit = critic_features(self.config, self._state, neighbors)
            obs = np.concatenate([obs, crit], axis=-1)
        return obs

    def _flat(self, obs: np.ndarray) -> np.ndarray:
        return obs.reshape(self.num_envs, -1)

    def close(self) -> None:
        self._state = None

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        result = getattr(self, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    @property
    def core_state(self):
        """The batched core state (``n_envs`` episodes)."""
        return self._state


def _same_options(a: dict, b: dict) -> bool:
    """Whether two options dicts give the same keys and values (arrays by value)."""
    if a is b:
        return True
    if a.keys() != b.keys():
        return False
    try:
        return all(np.array_equal(np.asarray(a[k]), np.asarray(b[k])) for k in a)
    except (TypeError, ValueError):
        return all(a[k] == b[k] for k in a)
