"""What a centralised critic sees beside the actor's observation (docs/RL.md, "The
centralised critic").

MAPPO-style training gives the value function more than the decentralised actor: here,
per UAV, a fixed-size block that does not grow with the fleet, so one critic serves
every fleet size of a curriculum. Each UAV's block holds the team's progress, the time
left (the time limit makes the value depend on it), what its own jet does to others,
and for each of the K neighbours the actor observes, what only the neighbour knows: its
goal offset, whether it has arrived, the push it feels and whether it lies in this UAV's
jet. Used only in training; a deployed actor never reads it.
"""

from __future__ import annotations

import numpy as np

from dwenv.config import EnvConfig
from dwenv.core.observation import observed_neighbors
from dwenv.core.reward import downwash_caused
from dwenv.core.state import EnvState

TEAM_FEATURES = ("arrived_fraction", "collided_fraction", "time_left", "arrived",
                 "dw_caused", "dist")
NEIGHBOR_CRITIC_FEATURES = ("goal_dx", "goal_dy", "goal_dz", "arrived", "dw_x", "dw_y",
                            "dw_z", "in_my_jet")


def critic_dim(config: EnvConfig) -> int:
    return len(TEAM_FEATURES) + config.n_neighbors * len(NEIGHBOR_CRITIC_FEATURES)


def critic_features(config: EnvConfig, state: EnvState, neighbors=None) -> np.ndarray:
    """``(B, N, critic_dim)`` float32, features in the order of the tuples above.

    ``time_left`` is ``1 - t / max_time``; ``dw_caused`` the push (m/s^2) this UAV's jet
    causes below it (:func:`dwenv.core.reward.downwash_caused`); ``dist`` its distance to
    its goal. Neighbour slots follow the observation's ranking (``neighbors``: its
    :func:`~dwenv.core.observation.observed_neighbors`, where already known); invalid
    slots are 0.
    """
    pos = state.uav.pos
    b, n, _ = pos.shape
    arrived = state.arrived.astype(np.float64)
    team = np.stack([
        np.broadcast_to(arrived.mean(axis=1, keepdims=True), (b, n)),
        np.broadcast_to(state.collided.mean(axis=1, keepdims=True), (b, n)),
        np.broadcast_to((1.0 - state.t / config.max_time)[:, None], (b, n)),
        arrived, downwash_caused(state), state.dist], axis=-1)
    k = config.n_neighbors
    if k == 0:
        return team.astype(np.float32)
    idx, valid = observed_neighbors(config, state) if neighbors is None else neighbors
    bi = np.arange(b)[:, None, None]
    ni = np.arange(n)[None, :, None]
    feats = np.concatenate([
        (state.goal - pos)[bi, idx], arrived[bi, idx][..., None], state.dw_lin[bi, idx],
        state.in_jet[bi, ni, idx][..., None]], axis=-1)
    feats *= valid[..., None]
    return np.concatenate([team, feats.reshape(b, n, -1)], axis=-1).astype(np.float32)
