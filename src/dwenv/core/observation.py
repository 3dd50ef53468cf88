"""Per-agent observations and the global state, batched (docs/ENV.md, "Observation")."""

from __future__ import annotations

import numba
import numpy as np

from dwenv.config import EnvConfig
from dwenv.core.neighbors import GRID_FROM
from dwenv.core.neighbors import observed_neighbors as _grid_neighbors
from dwenv.core.state import EnvState
from dwenv.physics.downwash import hit_radii, in_jet_of, pair_hit_r2

SELF_FEATURES = ("vel_x", "vel_y", "vel_z", "goal_dx", "goal_dy", "goal_dz", "roll", "pitch",
                 "dw_x", "dw_y", "dw_z", "altitude")
_ALTITUDE = SELF_FEATURES.index("altitude")
_GOAL = slice(SELF_FEATURES.index("goal_dx"), SELF_FEATURES.index("goal_dz") + 1)
NEIGHBOR_FEATURES = ("rel_x", "rel_y", "rel_z", "rel_vx", "rel_vy", "rel_vz", "in_its_jet",
                     "valid")
STATE_FEATURES = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "goal_x", "goal_y",
                  "goal_z", "dw_x", "dw_y", "dw_z")

SIZE_FEATURE = "r_uav"  # EnvConfig.observe_size: last of the own block and of each slot

# _observe_kernel writes this layout by position
assert len(SELF_FEATURES) == 12 and len(NEIGHBOR_FEATURES) == 8


def self_features(config: EnvConfig) -> tuple[str, ...]:
    """The own block's features, in order (the body radius last with ``observe_size``)."""
    return SELF_FEATURES + ((SIZE_FEATURE,) if config.observe_size else ())


def neighbor_features(config: EnvConfig) -> tuple[str, ...]:
    """One neighbour slot's features, in order (``valid`` eighth; the neighbour's body
    radius after it with ``observe_size``)."""
    return NEIGHBOR_FEATURES + ((SIZE_FEATURE,) if config.observe_size else ())


def obs_dim(config: EnvConfig) -> int:
    return len(self_features(config)) + config.n_neighbors * len(neighbor_features(config))


def state_features(config: EnvConfig) -> tuple[str, ...]:
    """One UAV's features in ``env.state()``, in order (its body radius last with
    ``observe_size``)."""
    return STATE_FEATURES + ((SIZE_FEATURE,) if config.observe_size else ())


def state_dim(config: EnvConfig) -> int:
    return config.n_uavs * len(state_features(config))


def nearest_neighbors(pos: np.ndarray, k: int, sensing_range: float,
                      vertical_scale: float = 1.0, memo=None):
    """Indices of the ``k`` nearest other UAVs of each UAV and whether each is valid.

    Args:
        pos: ``(B, N, 3)`` positions.
        k: Neighbours per UAV.
        sensing_range: Others farther than this (3D distance) are not valid, m.
        vertical_scale: Vertical offsets count this much in the ranking distance (1: 3D
            distance; below 1: a UAV above or below is "nearer" than one as far beside).
        memo: A :class:`~dwenv.core.neighbor_list.NeighborMemo` whose lists, kept across
            steps, the grid search (from ``GRID_FROM`` UAVs) may use: the same answer.

    Returns:
        ``(idx, valid)``: ``(B, N, k)`` int indices (0 where padded) and ``(B, N, k)``
        bool, false for padding (fewer than k others) and for UAVs out of range.
    """
    b, n, _ = pos.shape
    if n >= GRID_FROM and k > 0:
        return _nearest_neighbors_grid(pos, k, sensing_range, vertical_scale, memo)
    rel = pos[:, None, :, :] - pos[:, :, None, :]  # [b, i, j] = p_j - p_i
    d2 = np.einsum("bijk,bijk->bij", rel, rel)
    d2[:, np.arange(n), np.arange(n)] = np.inf
    rank = d2  # self stays at +inf below too
    if vertical_scale != 1.0:
        rank = d2 + (vertical_scale**2 - 1.0) * rel[..., 2] ** 2
    m = min(k, n - 1)
    if m <= 0:
        return np.zeros((b, n, k), dtype=np.intp), np.zeros((b, n, k), dtype=bool)
    if m < n - 1:
        part = np.argpartition(rank, m - 1, axis=-1)[..., :m]
    else:  # every other UAV; self (at +inf) sorts last and is dropped
        part = np.argsort(rank, axis=-1, kind="stable")[..., :m]
    order = np.argsort(np.take_along_axis(rank, part, axis=-1), axis=-1, kind="stable")
    idx = np.take_along_axis(part, order, axis=-1)
    valid = np.take_along_axis(d2, idx, axis=-1) < sensing_range**2
    if m < k:
        idx = np.concatenate([idx, np.zeros((b, n, k - m), dtype=idx.dtype)], axis=-1)
        valid = np.concatenate([valid, np.zeros((b, n, k - m), dtype=bool)], axis=-1)
    return idx, valid


def _nearest_neighbors_grid(pos, k, sensing_range, vertical_scale, memo=None):
    """:func:`nearest_neighbors` through the grid, for large N: the same neighbours in the
    same order as the all-pairs search (equal distances aside); slots past them, and
    UAVs outside the sensing range, are invalid (index 0), which the observation zeroes.
    With a ``memo``, through its lists (the same arrays)."""
    if memo is not None:
        idx, valid = memo.observed(pos, k, sensing_range, vertical_scale)
    else:
        idx, valid = _grid_neighbors(pos, k, sensing_range, vertical_scale)
    return idx.astype(np.intp, copy=False), valid


def neighbor_vertical_scale(config: EnvConfig) -> float:
    """How much vertical offsets count when ranking neighbours (``config.neighbor_metric``):
    1 for ``"euclidean"``; for ``"jet"``, the jet column's radius over its half-height, so
    that the ranking distance is measured in units of the column."""
    if config.neighbor_metric == "euclidean":
        return 1.0
    col = config.jet_column
    return col.r_alpha / col.half_height


@numba.njit(cache=True)
def _observe_kernel(pos, vel, goal, att, dw_lin, idx, valid, rot, hit_r2, radii, tilt, sizes,
                    out):
    """Fill ``out (B, N, obs_dim)`` float32: the own block, then per neighbour slot its
    offset, relative velocity, whether this UAV lies in its jet (the hit test of
    :func:`~dwenv.physics.jet_hits`, for this pair only; a mixed fleet's pair radius
    with ``radii``) and 1, each times the slot's validity (computed in float64, then
    rounded, as numpy would). With ``sizes`` (``(N,)`` body radii, not empty) the own
    block ends with the UAV's and each slot with its neighbour's (times the validity)."""
    n_batch, n, k = idx.shape
    size = sizes.shape[0] > 0
    own_w = 13 if size else 12
    slot_w = 9 if size else 8
    for b in range(n_batch):
        for i in range(n):
            for a in range(3):
                out[b, i, a] = vel[b, i, a]
                out[b, i, 3 + a] = goal[b, i, a] - pos[b, i, a]
                out[b, i, 8 + a] = dw_lin[b, i, a]
            out[b, i, 6] = att[b, i, 0]
            out[b, i, 7] = att[b, i, 1]
            out[b, i, 11] = pos[b, i, 2]
            if size:
                out[b, i, 12] = sizes[i]
            for q in range(k):
                c = own_w + slot_w * q
                j = idx[b, i, q]  # 0 where not valid, and w = 0 (signed zeros as before)
                ok = valid[b, i, q]
                w = 1.0 if ok else 0.0
                for a in range(3):
                    out[b, i, c + a] = (pos[b, j, a] - pos[b, i, a]) * w
                    out[b, i, c + 3 + a] = (vel[b, j, a] - vel[b, i, a]) * w
                hit = ok and in_jet_of(pos, rot, b, j, i, pair_hit_r2(radii, j, i, hit_r2),
                                       tilt)
                out[b, i, c + 6] = (1.0 if hit else 0.0) * w
                out[b, i, c + 7] = w
                if size:
                    out[b, i, c + 8] = sizes[j] * w


def observed_neighbors(config: EnvConfig, state: EnvState):
    """``(idx, valid)``, each ``(B, N, K)``: the neighbours every UAV observes
    (:func:`nearest_neighbors` with the config's K, sensing range and metric)."""
    pos = state.uav.pos
    b, n, _ = pos.shape
    if config.n_neighbors == 0:
        return np.zeros((b, n, 0), dtype=np.intp), np.zeros((b, n, 0), dtype=bool)
    return nearest_neighbors(pos, config.n_neighbors, config.sensing_range,
                             neighbor_vertical_scale(config), state.neighbor_memo)


def observe(config: EnvConfig, state: EnvState, neighbors=None) -> np.ndarray:
    """``(B, N, obs_dim)`` float32 observations, features in the order documented above.

    ``neighbors``: the :func:`observed_neighbors` of this state, where already known."""
    pos = state.uav.pos
    out = np.empty(pos.shape[:2] + (obs_dim(config),), dtype=np.float32)
    jet = state.jet_params
    idx, valid = observed_neighbors(config, state) if neighbors is None else neighbors
    radii, hit_r2 = hit_radii(jet, pos.shape[1], state.fleet)
    _observe_kernel(np.ascontiguousarray(pos), state.uav.vel, state.goal, state.uav.att,
                    state.dw_lin, idx, valid, state.uav.rot, hit_r2, radii, jet.tilt,
                    _sizes(config, pos.shape[1]), out)
    if config.altitude_cap is not None:  # EnvConfig.altitude_cap
        z = out[..., _ALTITUDE]
        np.minimum(z, np.float32(config.altitude_cap), out=z)
    if config.goal_cap is not None:  # EnvConfig.goal_cap
        _cap_length(out[..., _GOAL], np.float32(config.goal_cap))
    return out


def _cap_length(vec: np.ndarray, cap: np.float32) -> None:
    """Scale the rows of ``vec`` (``(..., 3)`` float32, a view) longer than ``cap`` along
    themselves to length ``cap``, in place; the others keep their bits."""
    length = np.sqrt(np.einsum("...i,...i->...", vec, vec))
    over = length > cap
    if over.any():
        vec[over] *= (cap / length[over])[:, None]


_NO_SIZES = np.zeros(0)


def _sizes(config: EnvConfig, n: int) -> np.ndarray:
    """The body radii the observation carries (``observe_size``), or none."""
    if not config.observe_size:
        return _NO_SIZES
    radii = config.body_radii
    return np.full(n, config.downwash_params.r_uav) if radii is None else radii


def global_state(state: EnvState, config: EnvConfig | None = None) -> np.ndarray:
    """``(B, N * 14)`` float32: every UAV's position, velocity, attitude, goal, downwash;
    ``(B, N * 15)`` with each body's radius after them where ``config.observe_size``."""
    parts = [state.uav.pos, state.uav.vel, state.uav.att, state.goal, state.dw_lin]
    if config is not None and config.observe_size:
        b, n, _ = state.uav.pos.shape
        parts.append(np.broadcast_to(_sizes(config, n)[None, :, None], (b, n, 1)))
    s = np.concatenate(parts, axis=-1)
    return s.reshape(s.shape[0], -1).astype(np.float32)
