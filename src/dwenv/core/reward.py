"""The default per-agent reward (docs/ENV.md, "Reward"). Any callable with the same
signature can replace it: ``parallel_env(reward_fn=my_reward)``."""

from __future__ import annotations

import math

import numba
import numpy as np

from dwenv.config import EnvConfig
from dwenv.core.neighbors import GRID_FROM, proximity
from dwenv.core.state import EnvState
from dwenv.shapes import Shape


def shape_penetration(config: EnvConfig, pos: np.ndarray, shape: Shape | None = None
                      ) -> np.ndarray:
    """``(B, N)`` deepest penetration (0..1) of any other UAV into each UAV's shape
    (the interaction shape unless ``shape`` is given)."""
    shape = config.interaction if shape is None else shape
    n = pos.shape[1]
    if n < GRID_FROM:
        rel = pos[:, None, :, :] - pos[:, :, None, :]
        pen = shape.penetration(rel)
        pen[:, np.arange(n), np.arange(n)] = 0.0
        return pen.max(axis=-1)
    # only UAVs inside the region's bounding sphere can penetrate it: found through the
    # grid (the offset's depth is symmetric, so each UAV's own scan finds its deepest)
    return proximity(pos, 0.0, 0.0, shape, closest_range=np.zeros(pos.shape[0]))[2]


def downwash_caused(state: EnvState) -> np.ndarray:
    """``(B, N)`` downwash acceleration (m/s^2) each UAV's jet causes on the UAVs it hits.

    A hit UAV's felt push ``|a_dw|`` is shared equally among the jets that hit it.
    """
    felt = np.linalg.norm(state.dw_lin, axis=-1)  # (B, N)
    jet = state.in_jet  # [b, i, j]: j in i's jet
    sources = jet.sum(axis=1)  # (B, N) jets hitting each UAV
    share = felt / np.maximum(sources, 1)
    return np.einsum("bij,bj->bi", jet.astype(np.float64), share)


def default_reward(config: EnvConfig, prev: EnvState, state: EnvState, action: np.ndarray,
                   events) -> np.ndarray:
    """``(B, N)`` reward of one step.

    Args:
        config: The env config (weights in ``config.reward``).
        prev: State before the step.
        state: State after the step.
        action: ``(B, N, 3)`` normalised actions that were applied.
        events: The step's :class:`~dwenv.core.engine.StepEvents`.
    """
    w = config.reward
    b, n = state.dist.shape
    none = np.zeros((b, n))
    caused = downwash_caused(state) if w.downwash_caused != 0.0 else none
    pen = events.shape_depth if w.shape != 0.0 else none
    column = (shape_penetration(config, state.uav.pos, config.jet_column)
              if w.jet_column != 0.0 else none)
    out = np.empty((b, n))
    _reward_kernel(prev.dist, state.dist, events.arrived_now, events.success_now,
                   events.collided_now, state.dw_lin, np.ascontiguousarray(action, np.float64),
                   caused, pen, column, config.arrival_tol, config.dt, w.progress, w.arrival,
                   w.success, w.collision, w.team_collision, w.downwash, w.downwash_caused,
                   w.effort, w.waiting, w.shape, w.jet_column, out)
    return out


@numba.njit(cache=True)
def _reward_kernel(prev_dist, dist, arrived_now, success_now, collided_now, dw_lin, action,
                   caused, pen, column, tol, dt, progress, arrival, success, collision, team,
                   downwash, downwash_caused_w, effort, waiting, shape, jet_column, out):
    """The terms of :func:`default_reward`, UAV by UAV, summed in the order listed there
    (a term whose weight is 0 and that is documented as optional is left out, as
    before)."""
    n_batch, n = dist.shape
    for b in range(n_batch):
        any_hit = False
        for i in range(n):
            any_hit = any_hit or collided_now[b, i]
        for i in range(n):
            r = progress * (prev_dist[b, i] - dist[b, i])
            r = r + arrival * (1.0 if arrived_now[b, i] else 0.0)
            r = r + success * (1.0 if success_now[b] else 0.0)
            r = r + collision * (1.0 if collided_now[b, i] else 0.0)
            if team != 0.0:
                r = r + team * (1.0 if any_hit else 0.0)
            felt = math.sqrt(dw_lin[b, i, 0] * dw_lin[b, i, 0] + dw_lin[b, i, 1]
                             * dw_lin[b, i, 1] + dw_lin[b, i, 2] * dw_lin[b, i, 2])
            r = r + downwash * felt * dt
            if downwash_caused_w != 0.0:
                r = r + downwash_caused_w * caused[b, i] * dt
            # summed x, z, then y: the order numpy's einsum("bnk,bnk->bn") takes, whose
            # values the reward had before this kernel
            a2 = action[b, i, 0] * action[b, i, 0] + action[b, i, 2] * action[b, i, 2] + (
                action[b, i, 1] * action[b, i, 1])
            r = r + effort * a2 * dt
            if waiting != 0.0:
                r = r + waiting * (1.0 if dist[b, i] > tol else 0.0) * dt
            if shape != 0.0:
                r = r + shape * pen[b, i] * dt
            if jet_column != 0.0:
                r = r + jet_column * column[b, i] * dt
            out[b, i] = r
