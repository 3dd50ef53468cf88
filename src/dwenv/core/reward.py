"""The default per-agent reward (docs/ENV.md, "Reward"). Any callable with the same
signature can replace it: ``parallel_env(reward_fn=my_reward)``."""

from __future__ import annotations

import math

import numba
import numpy as np

from dwenv.config import EnvConfig, PairColumns
from dwenv.core.neighbors import GRID_FROM, proximity
from dwenv.core.state import EnvState
from dwenv.shapes import Shape, penetration_of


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


def pair_penetration(pos: np.ndarray, columns: PairColumns) -> np.ndarray:
    """``(B, N)`` deepest penetration (0..1) of any other UAV into each UAV's column of a
    mixed fleet, each pair's own (:attr:`~dwenv.config.EnvConfig.pair_jet_columns`): for
    UAV i of vehicle a and j of vehicle b, the offset ``p_j - p_i`` against an upright
    cylinder of radius ``radius[a, b]`` and half-height ``half_height[a, b]`` centred
    ``offset[a, b]`` above i, as :meth:`~dwenv.shapes.Shape.penetration` measures it
    (the smaller of the horizontal and the vertical depth). The tables mirror one
    another, so j is as deep in i's column as i in j's. For two UAVs of one vehicle the
    column is :attr:`~dwenv.config.EnvConfig.jet_column` and the value the same float."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    b, n = pos.shape[:2]
    if columns.kind.shape != (n,):
        raise ValueError(f"pair_penetration: the columns are for {columns.kind.shape[0]} "
                         f"UAVs, pos holds {n}")
    out = np.zeros((b, n))
    _pair_penetration_kernel(pos, np.ascontiguousarray(columns.kind, dtype=np.int64),
                             np.ascontiguousarray(columns.radius, dtype=np.float64),
                             np.ascontiguousarray(columns.half_height, dtype=np.float64),
                             np.ascontiguousarray(columns.offset, dtype=np.float64), out)
    return out


@numba.njit(cache=True)
def _pair_penetration_kernel(pos, kind, radius, half_height, offset, out):
    """All pairs, a neighbour passed over on one axis' offset alone (a penetration is 0
    from ``radius`` sideways or ``half_height`` off the centre vertically on)."""
    n_batch, n = pos.shape[:2]
    for b in range(n_batch):
        for i in range(n):
            ki = kind[i]
            deepest = 0.0
            for j in range(n):
                if j == i:
                    continue
                kj = kind[j]
                r = radius[ki, kj]
                ox = pos[b, j, 0] - pos[b, i, 0]
                oy = pos[b, j, 1] - pos[b, i, 1]
                oz = pos[b, j, 2] - pos[b, i, 2] - offset[ki, kj]
                if abs(ox) >= r or abs(oy) >= r or abs(oz) >= half_height[ki, kj]:
                    continue
                pen = penetration_of(False, r, half_height[ki, kj], ox, oy, oz)
                deepest = max(deepest, pen)
            out[b, i] = deepest


def jet_column_penetration(config: EnvConfig, pos: np.ndarray) -> np.ndarray:
    """``(B, N)``: the ``jet_column`` reward term's value, each UAV's deepest
    penetration by another UAV into its jet column: :attr:`EnvConfig.jet_column` in a
    fleet of one vehicle, each pair's own column in a mixed fleet
    (:func:`pair_penetration`; a heavy UAV's jet reaches a light one much deeper than
    the reference vehicle's column, 2.83 m for a 1 kg UAV over a 67 g one under the
    measured jet)."""
    columns = config.pair_jet_columns
    if columns is None:
        return shape_penetration(config, pos, config.jet_column)
    return pair_penetration(pos, columns)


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
    column = jet_column_penetration(config, state.uav.pos) if w.jet_column != 0.0 else none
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
