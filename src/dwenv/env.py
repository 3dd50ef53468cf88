"""PettingZoo front door: ``parallel_env``, ``env`` (AEC) and ``raw_env``.

A thin wrapper over the batched core (:mod:`dwenv.core`) with batch size 1; dicts keyed
by agent name are built only here. Full documentation: docs/ENV.md.
"""

from __future__ import annotations

import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from dwenv.config import EnvConfig
from dwenv.core import engine
from dwenv.core.observation import global_state as _global_state
from dwenv.core.observation import obs_dim, observe, state_dim
from dwenv.core.reward import default_reward
from dwenv.rendering.pacing import RealTimePacer
from dwenv.validation import check_seed


class DownwashParallelEnv(ParallelEnv):
    """Quadrotors flying to their goals through each other's rotor downwash.

    Build it with ``dwenv.parallel_env(**config)`` (fields of
    :class:`~dwenv.config.EnvConfig`) or ``DownwashParallelEnv(config)``.

    **Agents**: ``uav_0 ... uav_{N-1}``, N given by the scenario.

    **Action** (per agent): ``Box(-1, 1, (3,))``. ``action_type="acceleration"``: the
    commanded world-frame acceleration is ``a_max * action`` (norm limited to ``a_max``);
    ``"velocity"``: ``v_max * action`` is a velocity setpoint tracked by an inner loop.
    Finite actions outside [-1, 1] are clipped to it; NaN or inf raise ``ValueError``.
    The command is flown through the downwash-aware quadrotor dynamics (docs/MODEL.md).

    **Observation** (per agent, float32, SI units): own velocity (3), vector to goal
    (3), roll and pitch (2), downwash acceleration felt (3), altitude (1), then for each
    of the K nearest neighbours (``n_neighbors``, default 6): relative position (3),
    relative velocity (3), whether this UAV is in that neighbour's jet (1) and a validity
    flag (1); padding and neighbours beyond ``sensing_range`` are all zeros.

    **Episode end**: all agents terminate together on success (every UAV at its goal,
    see ``arrival_rule``) or at the first collision (``terminate_on_collision``); all
    are truncated at ``max_time``. A UAV that has arrived keeps flying under its policy.

    **Info**: every step each agent's info has ``arrived``, ``collided``,
    ``collided_with``, ``ground``, ``in_downwash``, ``dw_acc`` and ``dist_to_goal``; the last step
    adds ``episode_stats`` with the episode statistics (not ``episode``, which SB3 and
    Gymnasium reserve for Monitor-style return and length).

    **Version history**: v0, the first release.
    """

    metadata = {
        "name": "dwenv_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 25,
        "is_parallelizable": True,
    }

    def __init__(self, config: EnvConfig | None = None, *, reward_fn=None, viewer=None,
                 max_cycles: int | None = None, **kwargs):
        if max_cycles is not None:  # PettingZoo's convention: steps before truncation
            if not (isinstance(max_cycles, int) and not isinstance(max_cycles, bool)
                    and max_cycles >= 1):
                raise ValueError(f"max_cycles = {max_cycles!r}: must be an integer >= 1")
            base = config if config is not None else EnvConfig()
            dt = kwargs.get("dt", base.dt) * kwargs.get("action_repeat", base.action_repeat)
            kwargs["max_time"] = max_cycles * dt
        if config is None:
            config = EnvConfig.from_kwargs(**kwargs)
        elif kwargs:
            config = config.replace(**kwargs)
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config = {config!r}: must be an EnvConfig")
        self.config = config
        self.render_mode = config.render_mode
        self.reward_fn = reward_fn or default_reward
        self.possible_agents = [f"uav_{i}" for i in range(config.n_uavs)]
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._obs_space = spaces.Box(-np.inf, np.inf, (obs_dim(config),), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.state_space = spaces.Box(-np.inf, np.inf, (state_dim(config),), np.float32)
        self._rng: np.random.Generator | None = None
        self._state = None
        self._viewer = viewer
        self._trail: list[np.ndarray] = []
        self._pacer = RealTimePacer(self.metadata["render_fps"])  # human mode's clock

    # -- spaces (the same objects every call) -------------------------------------------
    @functools.cache  # noqa: B019 - one env, a fixed set of agents
    def observation_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._obs_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Box:
        self._check_agent(agent)
        return self._act_space

    def _check_agent(self, agent: str) -> None:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}: agents are uav_0 ... "
                             f"uav_{len(self.possible_agents) - 1}")

    # -- episode --------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode: the scenario's scene drawn from ``seed``'s generator, or
        ``options={"start": (N, 3), "goal": (N, 3)}`` for this episode only (either one:
        the other drawn as without it). Other option keys are not read (a warning says
        so: PettingZoo's api_test passes one)."""
        seed = check_seed("seed", seed)
        scene = engine.scene_options(options)
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        if seed is not None:  # so that a loop of action_space(a).sample() repeats too
            for i, agent in enumerate(self.possible_agents):
                self.action_space(agent).seed(seed + i)
        self._state = engine.reset(self.config, [self._rng], [scene] if scene else None)
        self.agents = self.possible_agents[:]
        self._trail = [self._state.uav.pos[0].copy()] if self.render_mode else []
        obs = self._obs_dict()
        infos = {a: {} for a in self.agents}
        if self.render_mode == "human":
            self.render()
            self._pacer.start(float(self._state.t[0]))
        return obs, infos

    def step(self, actions: dict):
        if self._state is None:
            raise RuntimeError("step() called before reset(): call reset() first")
        if not self.agents:
            raise RuntimeError("the episode is over: call reset() before step()")
        act = self._action_array(actions)
        prev = self._state
        self._state, reward, events = engine.step(self.config, prev, act[None],
                                                  reward_fn=self.reward_fn)
        s = self._state
        if self.render_mode:
            self._trail.append(s.uav.pos[0].copy())
            del self._trail[:-max(self.config.render_trail, 1)]
        obs = self._obs_dict()
        rewards = dict(zip(self.possible_agents, reward[0].tolist(), strict=True))
        term = bool(events.terminated[0])
        trunc = bool(events.truncated[0])
        terminations = dict.fromkeys(self.agents, term)
        truncations = dict.fromkeys(self.agents, trunc)
        infos = self._infos(events)
        if term or trunc:
            summary = engine.episode_summary(self.config, s, 0)
            for a in self.agents:
                infos[a]["episode_stats"] = summary
            self.agents = []
        if self.render_mode == "human" and self._pacer.due(float(s.t[0]), last=term or trunc):
            self.render()  # at real time: frames drawn at most render_fps, dropped when late
        return obs, rewards, terminations, truncations, infos

    def _action_array(self, actions: dict) -> np.ndarray:
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict {{agent: action}}, got "
                             f"{type(actions).__name__}")
        n = len(self.possible_agents)
        if actions.keys() == self._index.keys():  # fast path: every agent, well formed
            try:
                act = np.asarray([actions[a] for a in self.possible_agents], dtype=np.float64)
            except (ValueError, TypeError):
                act = None
            if act is not None and act.shape == (n, 3) and np.isfinite(act).all():
                return act
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            raise ValueError(f"actions for unknown agent(s) {unknown}: agents are "
                             f"uav_0 ... uav_{len(self.possible_agents) - 1}")
        missing = [a for a in self.agents if a not in actions or actions[a] is None]
        if missing:
            raise ValueError(f"no action for live agent(s) {missing}")
        act = np.zeros((n, 3))
        for a, value in actions.items():
            try:
                v = np.asarray(value, dtype=np.float64)
            except (ValueError, TypeError):
                raise ValueError(f"action of {a} = {value!r}: expected 3 finite numbers "
                                 "(a (3,) array)") from None
            if v.shape != (3,):
                raise ValueError(f"action of {a} has shape {v.shape}: expected (3,)")
            if not np.isfinite(v).all():
                raise ValueError(f"action of {a} = {v.tolist()}: must be finite "
                                 "(values outside [-1, 1] are clipped, NaN/inf are not)")
            act[self._index[a]] = v
        return act

    def _obs_dict(self) -> dict:
        obs = observe(self.config, self._state)[0]
        return dict(zip(self.possible_agents, obs, strict=True))

    def _infos(self, events) -> dict:
        s = self._state
        names = self.possible_agents
        partners: list[list[str]] = [[] for _ in names]  # a list of its own per agent
        for _, i, j in events.collision_pairs:
            partners[int(i)].append(names[j])
            partners[int(j)].append(names[i])
        dw = np.linalg.norm(s.dw_lin[0], axis=-1)
        # Python scalars through tolist(): indexing numpy per agent cost 7 ms a step at N = 1000
        arrived, collided = s.arrived[0].tolist(), events.collided_now[0].tolist()
        ground, dist = events.ground_now[0].tolist(), s.dist[0].tolist()
        in_dw, dw_acc = (dw > 0.0).tolist(), dw.tolist()
        return dict(zip(names, [
            {"arrived": arr, "collided": col, "collided_with": cw, "ground": gr,
             "in_downwash": ind, "dw_acc": acc, "dist_to_goal": d}
            for arr, col, cw, gr, ind, acc, d in zip(
                arrived, collided, partners, ground, in_dw, dw_acc, dist, strict=True)
        ], strict=True))

    def state(self) -> np.ndarray:
        """Global state: per UAV position, velocity, attitude, goal, downwash (14 each; its
        body radius 15th with ``observe_size``)."""
        if self._state is None:
            raise RuntimeError("state() called before reset(): call reset() first")
        return _global_state(self._state, self.config)[0]

    @property
    def core_state(self):
        """The batched core state (batch size 1) for planners and recorders."""
        return self._state

    # -- rendering ----------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            import warnings

            warnings.warn("render() called with render_mode=None: nothing to draw", stacklevel=2)
            return None
        if self._state is None:
            raise RuntimeError("render() called before reset(): call reset() first")
        if self._viewer is None:
            from dwenv.rendering.viewer import Viewer

            self._viewer = Viewer(self.config)
        frame = self._viewer.draw(self._state, 0, np.asarray(self._trail))
        if self.render_mode == "rgb_array":
            return frame
        self._viewer.show()
        return None

    def close(self):
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def raw_env(**kwargs) -> DownwashParallelEnv:
    """The unwrapped parallel env (PettingZoo's ``raw_env`` convention)."""
    return DownwashParallelEnv(**kwargs)


def parallel_env(config: EnvConfig | None = None, **kwargs) -> DownwashParallelEnv:
    """A PettingZoo ``ParallelEnv``; keyword arguments are :class:`EnvConfig` fields."""
    return DownwashParallelEnv(config, **kwargs)


def env(config: EnvConfig | None = None, **kwargs):
    """The AEC version, through PettingZoo's own ``parallel_to_aec`` conversion."""
    return parallel_to_aec(DownwashParallelEnv(config, **kwargs))
