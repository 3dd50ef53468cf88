"""The batched env core: ``reset`` and ``step`` over B episodes of N UAVs.

Pure functions of (config, state, action); the PettingZoo env, the evaluator and the
SB3 VecEnv are thin wrappers around them. Episodes that have ended are frozen: stepping
them again changes nothing until they are reset.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace

import numpy as np

from dwenv.config import EnvConfig
from dwenv.core.neighbor_list import NeighborMemo
from dwenv.core.neighbors import GRID_FROM, proximity
from dwenv.core.reward import default_reward
from dwenv.core.state import EnvState, EpisodeStats
from dwenv.core.step_kernels import advance_kernel, command_kernel, outcome_kernel
from dwenv.physics import UAVState
from dwenv.physics import step as physics_step
from dwenv.scenarios import ScenarioSample
from dwenv.shapes import Shape


@dataclass(frozen=True)
class StepEvents:
    """What happened in one step, per episode and UAV."""

    arrived_now: np.ndarray  # (B, N) bool, first arrival in this step
    collided_now: np.ndarray  # (B, N) bool, collided in this step (a body or the ground)
    ground_now: np.ndarray  # (B, N) bool, hit the ground in this step
    collision_pairs: np.ndarray  # (K, 3) int, (episode, i, j) with i < j, in this step
    success_now: np.ndarray  # (B,) bool, the episode succeeded in this step
    terminated: np.ndarray  # (B,) bool, ended by success or a collision
    truncated: np.ndarray  # (B,) bool, ended by the time limit
    # (B, N) deepest penetration (0..1) of another UAV into each UAV's interaction shape
    # after the step (the last control step's, when events are merged)
    shape_depth: np.ndarray


def initial_state(config: EnvConfig, samples: list[ScenarioSample]) -> EnvState:
    """The state at t = 0 of one episode per sample (UAVs hovering level at rest)."""
    start = np.stack([s.start for s in samples])
    goal = np.stack([s.goal for s in samples])
    hovering = np.stack([s.hovering for s in samples])
    b, n, _ = start.shape
    if n != config.n_uavs:
        raise ValueError(f"scenario gave {n} UAVs, config expects {config.n_uavs}")
    uav = UAVState.at_rest(start)
    dist = np.linalg.norm(goal - start, axis=-1)
    at_goal = dist <= config.arrival_tol
    stats = EpisodeStats(
        path_length=np.zeros((b, n)), min_separation=_min_separation(start),
        dw_exposure=np.zeros((b, n)), dw_peak=np.zeros((b, n)), dw_drop=np.zeros((b, n)),
        dw_ref_z=np.full((b, n), np.nan), collisions=np.zeros(b, dtype=np.int64),
        ground=np.zeros((b, n), dtype=bool))
    return EnvState(
        uav=uav, start=start, goal=goal, hovering=hovering, t=np.zeros(b),
        steps=np.zeros(b, dtype=np.int64), thrust=np.full((b, n), config.quad.g),
        dw_lin=np.zeros((b, n, 3)),
        jet_params=config.downwash_params, fleet=config.fleet,
        dist=dist, arrived=at_goal, arrival_time=np.where(at_goal, 0.0, np.nan),
        collided=np.zeros((b, n), dtype=bool), done=np.zeros(b, dtype=bool),
        success=np.zeros(b, dtype=bool), transition_time=np.full(b, np.nan), stats=stats,
        neighbor_memo=NeighborMemo() if n >= GRID_FROM else None)


def reset(config: EnvConfig, rngs: list[np.random.Generator],
          scenes: list[dict] | None = None) -> EnvState:
    """A fresh state with one episode per generator, each drawn from the scenario;
    ``scenes``: per episode, the ``start`` and/or ``goal`` laid over its draw
    (:func:`scene`; an empty dict: the draw as it is)."""
    if scenes is None:
        scenario = config.scenario_obj
        return initial_state(config, [scenario.sample(rng) for rng in rngs])
    return initial_state(config, [scene(config, rng, given)
                                  for rng, given in zip(rngs, scenes, strict=True)])


SCENE_KEYS = ("start", "goal")  # what a scene given at reset may set


def scene_options(options, where: str = "reset options", stacklevel: int = 3) -> dict:
    """The scene keys (:data:`SCENE_KEYS`) of a reset's ``options``; a warning names
    any other key, which is not read."""
    if options is None:
        return {}
    keys = SCENE_KEYS
    if not isinstance(options, dict):
        raise ValueError(f"{where} = {options!r}: must be a dict (keys {keys}) or None")
    unread = sorted(str(k) for k in options if k not in keys)
    if unread:
        warnings.warn(f"{where} {unread} are not read: dwenv reads {keys} (this episode's "
                      "starts and goals)", stacklevel=stacklevel)
    return {k: options[k] for k in keys if k in options}


def scene(config: EnvConfig, rng: np.random.Generator, given: dict,
          where: str = "reset options") -> ScenarioSample:
    """The scenario's draw from ``rng`` with ``given``'s ``start`` and ``goal`` (``(N, 3)``
    each, m) laid over it, checked as an explicit config's are (shape, finite, ``z >=
    0``; touching bodies warned of). The scenario is drawn whatever is given, so ``rng``
    moves on as it does without. Without either key: the draw itself. With one, a UAV
    whose goal is its start hovers."""
    from dwenv.config import warn_touching
    from dwenv.scenarios import ExplicitScenario

    drawn = config.scenario_obj.sample(rng)
    if not any(k in given for k in SCENE_KEYS):
        return drawn
    n = config.n_uavs
    arrays = {"start": drawn.start, "goal": drawn.goal}
    for name in SCENE_KEYS:
        if name not in given:
            continue
        try:
            arr = np.asarray(given[name], dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{where}[{name!r}] = {given[name]!r}: expected a ({n}, 3) array "
                             "of positions, m") from None
        if arr.shape != (n, 3):
            raise ValueError(f"{where}[{name!r}] has shape {arr.shape}: expected ({n}, 3), "
                             "one position per UAV")
        arrays[name] = arr
    try:
        explicit = ExplicitScenario(start=arrays["start"], goal=arrays["goal"])
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    for name in SCENE_KEYS:
        if name in given:
            warn_touching(config, f"{where}[{name!r}]", getattr(explicit, name),
                          name == "start", stacklevel=6)  # the caller of env.reset
    return explicit.sample(rng)


def _min_separation(pos: np.ndarray) -> np.ndarray:
    """``(B,)`` smallest centre distance between two UAVs of each episode."""
    n = pos.shape[1]
    if n < 2:
        return np.full(pos.shape[0], np.inf)
    if n < GRID_FROM:
        return _min_separation_all_pairs(pos)
    return proximity(pos, 0.0, 0.0, Shape())[1]


def _min_separation_all_pairs(pos: np.ndarray, rel: np.ndarray | None = None) -> np.ndarray:
    """All pairs; ``rel``: the offsets ``pos[:, None] - pos[:, :, None]`` where known."""
    n = pos.shape[1]
    rel = pos[:, None] - pos[:, :, None] if rel is None else rel
    d = np.sqrt(np.einsum("bijk,bijk->bij", rel, rel))
    d[:, np.arange(n), np.arange(n)] = np.inf
    return d.min(axis=(1, 2))


def command_from_action(config: EnvConfig, uav: UAVState, action: np.ndarray) -> np.ndarray:
    """``(B, N, 3)`` commanded acceleration from normalised actions in [-1, 1]^3 (values
    outside are clipped to it).

    ``acceleration``: ``a_max * action``, its norm limited to ``a_max``.
    ``velocity``: setpoint ``v_max * action`` (norm limited to ``v_max``) tracked as
    ``velocity_gain * (v_set - v)``, its norm limited to ``a_max``.
    """
    return _command(config, uav, action)[1]


def _command(config: EnvConfig, uav: UAVState, action) -> tuple[np.ndarray, np.ndarray]:
    """``(clipped action, command)``, each ``(B, N, 3)`` (:func:`command_from_action`)."""
    action = np.ascontiguousarray(action, dtype=np.float64)
    clipped = np.empty(action.shape)
    cmd = np.empty(action.shape)
    vel = np.ascontiguousarray(uav.vel).reshape(-1, 3)
    command_kernel(action.reshape(-1, 3), vel, config.action_type == "velocity",
                   config.a_max, config.v_max, config.velocity_gain, clipped.reshape(-1, 3),
                   cmd.reshape(-1, 3))
    return clipped, cmd


def _collisions(config: EnvConfig, pos: np.ndarray) -> np.ndarray:
    """Body-body contacts (discs of radius r_uav, each its own in a mixed fleet, height
    body_height) as ``(P, 3)`` pairs ``(b, i, j)``, ``i < j``, in (b, i, j) order; through
    the grid from ``GRID_FROM`` UAVs."""
    return _proximity(config, pos, closest_range=np.zeros(pos.shape[0]))[0]


def _proximity(config: EnvConfig, pos: np.ndarray, closest_range=None, live=None, memo=None):
    """``(contacts, closest, depth)``: the :func:`_collisions`, the smallest centre
    distance of each episode where it is below ``closest_range`` (``(B,)``; ``None``:
    everywhere; ``inf`` where none is nearer), and each UAV's deepest penetration by
    another UAV into its interaction shape (``(B, N)``, 0..1). Only the ``live``
    episodes need be right. From ``GRID_FROM`` UAVs all three come from one scan of
    one grid (:func:`~dwenv.core.neighbors.proximity`), or, given a ``memo`` and a finite
    ``closest_range``, from its pair lists kept across steps (the same arrays)."""
    r = config.downwash_params.r_uav
    radii = config.body_radii  # None: every UAV r
    b, n = pos.shape[:2]
    if n >= GRID_FROM:
        if memo is not None and closest_range is not None and math.isfinite(
                closest_range.max()):
            return memo.proximity(pos, 2 * r, config.body_height, config.interaction,
                                  closest_range, live, radii)
        return proximity(pos, 2 * r, config.body_height, config.interaction, closest_range,
                         live, radii)
    rel = pos[:, None] - pos[:, :, None]  # [b, i, j] = p_j - p_i
    horiz2 = rel[..., 0] ** 2 + rel[..., 1] ** 2
    reach2 = (2 * r) ** 2 if radii is None else (radii[:, None] + radii[None, :]) ** 2
    contact = (horiz2 < reach2) & (np.abs(rel[..., 2]) < config.body_height)
    iu, ju = np.triu_indices(n, k=1)
    bb, pp = np.nonzero(contact[:, iu, ju])
    pairs = np.stack([bb, iu[pp], ju[pp]], axis=-1).astype(np.int64)
    pen = config.interaction.penetration(rel)
    pen[:, np.arange(n), np.arange(n)] = 0.0
    depth = pen.max(axis=-1) if n else np.zeros((b, 0))
    closest = _min_separation_all_pairs(pos, rel) if n >= 2 else np.full(b, np.inf)
    return pairs, closest, depth


def step(config: EnvConfig, state: EnvState, action: np.ndarray,
         reward_fn=default_reward) -> tuple[EnvState, np.ndarray, StepEvents]:
    """Advance every episode by one env step: ``config.action_repeat`` control steps
    flown with the same action.

    Args:
        config: The env config.
        state: Current batched state.
        action: ``(B, N, 3)`` finite normalised actions; values outside [-1, 1] are
            clipped to it.
        reward_fn: ``(config, prev, state, action, events) -> (B, N)`` reward of one
            control step.

    Returns:
        ``(state, reward, events)``: the reward summed over the control steps, and
        their events merged (:func:`merge_events`). An episode that ends in one of them
        is frozen for the rest.
    """
    state, reward, events = control_step(config, state, action, reward_fn)
    for _ in range(config.action_repeat - 1):
        if state.done.all():
            break
        state, more, later = control_step(config, state, action, reward_fn)
        reward = reward + more
        events = merge_events(events, later)
    return state, reward, events


def merge_events(first: StepEvents, then: StepEvents) -> StepEvents:
    """The events of two consecutive control steps as one: flags or'ed, collision pairs
    of both, in time order."""
    return StepEvents(
        arrived_now=first.arrived_now | then.arrived_now,
        collided_now=first.collided_now | then.collided_now,
        ground_now=first.ground_now | then.ground_now,
        collision_pairs=np.concatenate([first.collision_pairs, then.collision_pairs]),
        success_now=first.success_now | then.success_now,
        terminated=first.terminated | then.terminated,
        truncated=first.truncated | then.truncated, shape_depth=then.shape_depth)


def control_step(config: EnvConfig, state: EnvState, action: np.ndarray,
                 reward_fn=default_reward) -> tuple[EnvState, np.ndarray, StepEvents]:
    """Advance every episode by one control step of ``config.dt`` (arguments and
    returns as :func:`step`)."""
    live = ~state.done  # (B,)
    action, cmd = _command(config, state.uav, action)
    uav, info = physics_step(state.uav, cmd, config.dt, config.quad, config.active_downwash,
                             substeps=config.substeps, vehicles=config.fleet)
    t = state.t + np.where(live, config.dt, 0.0)
    steps = state.steps + live
    lv = live[:, None]
    # the floor, frozen episodes, goal distances, arrivals and statistics, in one pass on
    # the physics step's fresh arrays (step_kernels.advance_kernel)
    s = state.stats
    pos, vel, att, rate = uav.pos, uav.vel, uav.att, uav.att_rate
    dw_lin, thrust = info.dw_lin, info.thrust
    path_length, dw_exposure = s.path_length.copy(), s.dw_exposure.copy()
    dw_peak, dw_drop, dw_ref_z = s.dw_peak.copy(), s.dw_drop.copy(), s.dw_ref_z.copy()
    shape2 = pos.shape[:2]
    dist = np.empty(shape2)
    arrived_now = np.empty(shape2, dtype=bool)
    arrived = np.empty(shape2, dtype=bool)
    arrival_time = np.empty(shape2)
    advance_kernel(live, state.uav.pos, state.uav.vel, state.uav.att, state.uav.att_rate, pos,
                   vel, att, rate, dw_lin, thrust, state.thrust, state.goal,
                   config.arrival_tol, t, state.arrived, state.arrival_time, path_length,
                   dw_exposure, dw_peak, dw_drop, dw_ref_z, config.dt, dist, arrived_now,
                   arrived, arrival_time)
    uav = UAVState(pos=pos, vel=vel, att=att, att_rate=rate)
    pairs, closest, depth = _proximity(config, pos, s.min_separation, live,
                                       state.neighbor_memo)
    pairs = np.ascontiguousarray(pairs[live[pairs[:, 0]]])
    b_n = (state.batch_size,)
    ground_now, collided_now, collided, ground = (np.empty(shape2, dtype=bool)
                                                  for _ in range(4))
    success_now, terminated, truncated, done, success = (np.empty(b_n, dtype=bool)
                                                         for _ in range(5))
    transition_time, min_sep = np.empty(b_n), np.empty(b_n)
    collisions = np.empty(b_n, dtype=np.int64)
    outcome_kernel(live, pos, s.ground, pairs, state.collided, dist, config.arrival_tol,
                   arrived, config.arrival_rule == "simultaneous",
                   config.terminate_on_collision, steps, config.max_steps, state.done,
                   state.success, t, state.transition_time, s.min_separation, closest,
                   s.collisions, ground_now, collided_now, collided, success_now, terminated,
                   truncated, done, success, transition_time, min_sep, collisions, ground)
    stats = EpisodeStats(
        path_length=path_length, min_separation=min_sep, dw_exposure=dw_exposure,
        dw_peak=dw_peak, dw_drop=dw_drop, dw_ref_z=dw_ref_z, collisions=collisions,
        ground=ground)
    new = replace(
        state, uav=uav, t=t, steps=steps, thrust=thrust, dw_lin=dw_lin, dist=dist,
        arrived=arrived, arrival_time=arrival_time, collided=collided, done=done,
        success=success, transition_time=transition_time, stats=stats)
    events = StepEvents(arrived_now=arrived_now, collided_now=collided_now,
                        ground_now=ground_now, collision_pairs=pairs, success_now=success_now,
                        terminated=terminated, truncated=truncated, shape_depth=depth)
    reward = np.asarray(reward_fn(config, state, new, action, events), dtype=np.float64)
    want = new.uav.pos.shape[:2]
    if reward.shape != want:
        raise ValueError(f"reward_fn returned shape {reward.shape}: expected {want} "
                         "(one reward per episode and UAV)")
    reward = reward * lv
    return new, reward, events



def respawn(config: EnvConfig, state: EnvState, want: np.ndarray) -> tuple[EnvState, np.ndarray]:
    """Return the UAVs ``want`` (``(B, N)`` bool) to their starts, hovering level at rest,
    to fly to their goals again: a training door (``DownwashVecEnv(respawn=True)``) that
    lets one collision end only the collided UAVs' lives while the episode goes on.

    A UAV whose start is in body contact with another UAV (where that one is now, or its
    own start if it respawns too) waits where it is and is not returned. A returned UAV
    starts over: not collided, not arrived (unless its start is its goal), its ground
    crash forgotten. The episode's clock, its other UAVs and its counts (``collisions``,
    path lengths, exposure) go on. Episodes that have ended are left as they are.

    Returns:
        ``(state, returned)``: the new state and the ``(B, N)`` mask of returned UAVs.
    """
    want = np.asarray(want, dtype=bool) & ~state.done[:, None]
    if not want.any():
        return state, want
    w3 = want[..., None]
    pos = np.where(w3, state.start, state.uav.pos)
    blocked = np.zeros_like(want)
    pairs = _collisions(config, pos)
    for k in (1, 2):
        blocked[pairs[:, 0], pairs[:, k]] = True
    back = want & ~blocked
    if not back.any():
        return state, back
    b3, b2 = back[..., None], back
    uav = state.uav
    pos = np.where(b3, state.start, uav.pos)
    uav = UAVState(pos=pos, vel=np.where(b3, 0.0, uav.vel),
                   att=np.where(b3, 0.0, uav.att), att_rate=np.where(b3, 0.0, uav.att_rate))
    dist = np.where(b2, np.linalg.norm(state.goal - state.start, axis=-1), state.dist)
    home = dist <= config.arrival_tol
    arrived = np.where(b2, home, state.arrived)
    arrival_time = np.where(b2, np.where(home, state.t[:, None], np.nan), state.arrival_time)
    stats = replace(state.stats, ground=state.stats.ground & ~b2,
                    dw_ref_z=np.where(b2, np.nan, state.stats.dw_ref_z))
    new = replace(state, uav=uav, thrust=np.where(b2, config.quad.g, state.thrust),
                  dw_lin=np.where(b3, 0.0, state.dw_lin),
                  dist=dist,
                  arrived=arrived, arrival_time=arrival_time,
                  collided=state.collided & ~b2, stats=stats)
    return new, back


def episode_summary(config: EnvConfig, state: EnvState, b: int) -> dict:
    """The statistics of episode ``b`` as plain Python values (for ``infos``, CSV, JSON).

    ``transition_time`` is ``None`` unless the episode succeeded; ``min_separation`` is
    ``None`` for a single UAV.
    """
    s = state.stats
    at_goal = state.dist[b] <= config.arrival_tol
    truncated = bool(state.done[b] and not state.success[b] and not state.collided[b].any())
    return {
        "success": bool(state.success[b]),
        "time": float(state.t[b]),
        "transition_time": None if np.isnan(state.transition_time[b])
        else float(state.transition_time[b]),
        "collisions": int(s.collisions[b]),
        "collided_uavs": [int(i) for i in np.flatnonzero(state.collided[b])],
        "ground_crashes": int(s.ground[b].sum()),
        "stuck_uavs": [int(i) for i in np.flatnonzero(~at_goal)] if truncated else [],
        "arrived": int(state.arrived[b].sum()),
        "path_length": [float(x) for x in s.path_length[b]],
        "min_separation": None if np.isinf(s.min_separation[b])
        else float(s.min_separation[b]),
        "dw_exposure": float(s.dw_exposure[b].sum()),
        "dw_exposure_max_uav": float(s.dw_exposure[b].max()),
        "dw_peak": float(s.dw_peak[b].max()),
        "dw_max_drop": float(s.dw_drop[b].max()),
    }
