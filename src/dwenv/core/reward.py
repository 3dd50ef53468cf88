"""The default per-agent reward (docs/ENV.md, "Reward"). Any callable with the same
signature can replace it: ``parallel_env(reward_fn=my_reward)``."""

from __future__ import annotations

import math

import numpy as np

from dwenv.config import EnvConfig
from dwenv.core.neighbors import GRID_FROM, pairs_within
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
    # only pairs inside the region's bounding sphere can penetrate it: found through the
    # grid, each pair's depth counts for both UAVs (it is symmetric in the offset)
    reach = shape.r_alpha if shape.kind == "sphere" else math.hypot(shape.r_alpha,
                                                                    shape.half_height)
    cand = pairs_within(pos, reach * (1.0 + 1e-9))
    pen = shape.penetration(pos[cand[:, 0], cand[:, 2]] - pos[cand[:, 0], cand[:, 1]])
    out = np.zeros(pos.shape[:2])
    np.maximum.at(out, (cand[:, 0], cand[:, 1]), pen)
    np.maximum.at(out, (cand[:, 0], cand[:, 2]), pen)
    return out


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
    dt = config.dt
    r = w.progress * (prev.dist - state.dist)
    r = r + w.arrival * events.arrived_now
    r = r + w.success * events.success_now[:, None]
    r = r + w.collision * events.collided_now
    if w.team_collision != 0.0:
        r = r + w.team_collision * events.collided_now.any(axis=1, keepdims=True)
    r = r + w.downwash * np.linalg.norm(state.dw_lin, axis=-1) * dt
    if w.downwash_caused != 0.0:
        r = r + w.downwash_caused * downwash_caused(state) * dt
    r = r + w.effort * np.einsum("bnk,bnk->bn", action, action) * dt
    if w.waiting != 0.0:
        r = r + w.waiting * (state.dist > config.arrival_tol) * dt
    if w.shape != 0.0:
        r = r + w.shape * shape_penetration(config, state.uav.pos) * dt
    if w.jet_column != 0.0:
        r = r + w.jet_column * shape_penetration(config, state.uav.pos, config.jet_column) * dt
    return r
