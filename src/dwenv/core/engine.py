"""The batched env core: ``reset`` and ``step`` over B episodes of N UAVs.

Pure functions of (config, state, action); the PettingZoo env, the evaluator and the
SB3 VecEnv are thin wrappers around them. Episodes that have ended are frozen: stepping
them again changes nothing until they are reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from dwenv.config import EnvConfig
from dwenv.core.neighbors import GRID_FROM, closest_within, pairs_within
from dwenv.core.reward import default_reward
from dwenv.core.state import EnvState, EpisodeStats
from dwenv.physics import UAVState
from dwenv.physics import step as physics_step
from dwenv.scenarios import ScenarioSample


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
        jet_params=config.downwash_params,
        dist=dist, arrived=at_goal, arrival_time=np.where(at_goal, 0.0, np.nan),
        collided=np.zeros((b, n), dtype=bool), done=np.zeros(b, dtype=bool),
        success=np.zeros(b, dtype=bool), transition_time=np.full(b, np.nan), stats=stats)


def reset(config: EnvConfig, rngs: list[np.random.Generator]) -> EnvState:
    """A fresh state with one episode per generator, each drawn from the scenario."""
    scenario = config.scenario_obj
    return initial_state(config, [scenario.sample(rng) for rng in rngs])


def _min_separation(pos: np.ndarray) -> np.ndarray:
    """``(B,)`` smallest centre distance between two UAVs of each episode."""
    n = pos.shape[1]
    if n < 2:
        return np.full(pos.shape[0], np.inf)
    if n < GRID_FROM:
        return _min_separation_all_pairs(pos)
    # The closest pair within twice the typical spacing, through the grid; episodes with
    # no pair that close search all pairs.
    ext = np.maximum(pos.max(axis=1) - pos.min(axis=1), 1e-3)
    rng = max(0.05, 2.0 * float(np.max(np.prod(ext, axis=-1) / n)) ** (1.0 / 3.0))
    out = closest_within(pos, rng)
    far = np.flatnonzero(~np.isfinite(out))
    if far.size:
        out[far] = _min_separation_all_pairs(pos[far])
    return out


def _min_separation_all_pairs(pos: np.ndarray) -> np.ndarray:
    n = pos.shape[1]
    rel = pos[:, None] - pos[:, :, None]
    d = np.sqrt(np.einsum("bijk,bijk->bij", rel, rel))
    d[:, np.arange(n), np.arange(n)] = np.inf
    return d.min(axis=(1, 2))


def command_from_action(config: EnvConfig, uav: UAVState, action: np.ndarray) -> np.ndarray:
    """``(B, N, 3)`` commanded acceleration from normalised actions in [-1, 1]^3.

    ``acceleration``: ``a_max * action``, its norm limited to ``a_max``.
    ``velocity``: setpoint ``v_max * action`` (norm limited to ``v_max``) tracked as
    ``velocity_gain * (v_set - v)``, its norm limited to ``a_max``.
    """
    if config.action_type == "acceleration":
        cmd = config.a_max * action
    else:
        v_set = _limit_norm(config.v_max * action, config.v_max)
        cmd = config.velocity_gain * (v_set - uav.vel)
    return _limit_norm(cmd, config.a_max)


def _limit_norm(x: np.ndarray, limit: float) -> np.ndarray:
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    return x * np.minimum(1.0, limit / np.maximum(norm, 1e-300))


def _collisions(config: EnvConfig, pos: np.ndarray) -> np.ndarray:
    """Body-body contacts (discs of radius r_uav, height body_height) as ``(P, 3)`` pairs
    ``(b, i, j)``, ``i < j``, in (b, i, j) order; through the grid from ``GRID_FROM`` UAVs."""
    r = config.downwash_params.r_uav
    n = pos.shape[1]
    if n < GRID_FROM:
        rel = pos[:, None] - pos[:, :, None]
        horiz2 = rel[..., 0] ** 2 + rel[..., 1] ** 2
        contact = (horiz2 < (2 * r) ** 2) & (np.abs(rel[..., 2]) < config.body_height)
        iu, ju = np.triu_indices(n, k=1)
        bb, pp = np.nonzero(contact[:, iu, ju])
        return np.stack([bb, iu[pp], ju[pp]], axis=-1).astype(np.int64)
    # a contact is closer than hypot(2 r, body_height): the grid finds those pairs, and the
    # same test as above keeps the contacts
    cand = pairs_within(pos, math.hypot(2 * r, config.body_height) * (1.0 + 1e-9))
    rel = pos[cand[:, 0], cand[:, 2]] - pos[cand[:, 0], cand[:, 1]]
    horiz2 = rel[:, 0] ** 2 + rel[:, 1] ** 2
    return cand[(horiz2 < (2 * r) ** 2) & (np.abs(rel[:, 2]) < config.body_height)]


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
        truncated=first.truncated | then.truncated)


def control_step(config: EnvConfig, state: EnvState, action: np.ndarray,
                 reward_fn=default_reward) -> tuple[EnvState, np.ndarray, StepEvents]:
    """Advance every episode by one control step of ``config.dt`` (arguments and
    returns as :func:`step`)."""
    action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    live = ~state.done  # (B,)
    cmd = command_from_action(config, state.uav, action)
    uav, info = physics_step(state.uav, cmd, config.dt, config.quad, config.active_downwash,
                             substeps=config.substeps)
    lv3 = live[:, None, None]
    # The ground is a floor: a UAV that reaches it stops there (a crash, counted below)
    # instead of falling through it when episodes go on past collisions.
    below = uav.pos[..., 2] < 0.0
    if below.any():
        pos_new, vel_new = uav.pos.copy(), uav.vel.copy()
        pos_new[..., 2] = np.where(below, 0.0, pos_new[..., 2])
        vel_new[..., 2] = np.where(below, np.maximum(vel_new[..., 2], 0.0), vel_new[..., 2])
        uav = UAVState(pos=pos_new, vel=vel_new, att=uav.att, att_rate=uav.att_rate)
    uav = UAVState(pos=np.where(lv3, uav.pos, state.uav.pos),
                   vel=np.where(lv3, uav.vel, state.uav.vel),
                   att=np.where(lv3, uav.att, state.uav.att),
                   att_rate=np.where(lv3, uav.att_rate, state.uav.att_rate))
    dw_lin = np.where(lv3, info.dw_lin, 0.0)
    pos = uav.pos
    t = state.t + np.where(live, config.dt, 0.0)
    steps = state.steps + live
    dist = np.linalg.norm(state.goal - pos, axis=-1)
    at_goal = dist <= config.arrival_tol
    lv = live[:, None]

    arrived_now = at_goal & ~state.arrived & lv
    arrived = state.arrived | arrived_now
    arrival_time = np.where(arrived_now, t[:, None], state.arrival_time)

    pairs = _collisions(config, pos)
    pairs = pairs[live[pairs[:, 0]]]
    bb = pairs[:, 0]
    ground_now = (pos[..., 2] <= 0.0) & ~state.stats.ground & lv
    body_now = np.zeros(pos.shape[:2], dtype=bool)
    body_now[bb, pairs[:, 1]] = True
    body_now[bb, pairs[:, 2]] = True
    collided_now = (body_now | ground_now) & lv
    collided = state.collided | collided_now
    any_collision = collided.any(axis=-1)

    if config.arrival_rule == "simultaneous":
        all_there = at_goal.all(axis=-1)
    else:
        all_there = arrived.all(axis=-1)
    success_now = all_there & ~any_collision & live
    failed = any_collision & config.terminate_on_collision
    terminated = live & (success_now | failed)
    truncated = live & ~terminated & (steps >= config.max_steps)
    done = state.done | terminated | truncated

    # statistics
    s = state.stats
    step_len = np.linalg.norm(pos - state.uav.pos, axis=-1)
    dw_norm = np.linalg.norm(dw_lin, axis=-1)
    exposed = dw_norm > 0.0
    ref = np.where(exposed & np.isnan(s.dw_ref_z), state.uav.pos[..., 2], s.dw_ref_z)
    drop = np.where(np.isnan(ref), 0.0, ref - pos[..., 2])
    recovered = ~exposed & (pos[..., 2] >= ref)
    stats = EpisodeStats(
        path_length=s.path_length + step_len,
        min_separation=np.where(live, np.minimum(s.min_separation, _min_separation(pos)),
                                s.min_separation),
        dw_exposure=s.dw_exposure + dw_norm * config.dt,
        dw_peak=np.maximum(s.dw_peak, dw_norm),
        dw_drop=np.where(lv, np.maximum(s.dw_drop, drop), s.dw_drop),
        dw_ref_z=np.where(lv & ~recovered, ref, np.where(lv, np.nan, s.dw_ref_z)),
        collisions=s.collisions + pairs_per_episode(bb, state.batch_size)
        + ground_now.sum(axis=-1),
        ground=s.ground | ground_now,
    )
    new = replace(
        state, uav=uav, t=t, steps=steps, thrust=np.where(lv, info.thrust, state.thrust),
        dw_lin=dw_lin, dist=dist,
        arrived=arrived, arrival_time=arrival_time, collided=collided, done=done,
        success=state.success | success_now,
        transition_time=np.where(success_now, t, state.transition_time), stats=stats)
    events = StepEvents(arrived_now=arrived_now, collided_now=collided_now,
                        ground_now=ground_now, collision_pairs=pairs, success_now=success_now,
                        terminated=terminated, truncated=truncated)
    reward = np.asarray(reward_fn(config, state, new, action, events), dtype=np.float64)
    want = new.uav.pos.shape[:2]
    if reward.shape != want:
        raise ValueError(f"reward_fn returned shape {reward.shape}: expected {want} "
                         "(one reward per episode and UAV)")
    reward = reward * lv
    return new, reward, events


def pairs_per_episode(episode_of_pair: np.ndarray, batch: int) -> np.ndarray:
    return np.bincount(episode_of_pair, minlength=batch).astype(np.int64)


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
