"""The state of B episodes of N UAVs: everything needed to step, nothing stored elsewhere."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from dwenv.physics import DownwashParams, UAVState, jet_hits


@dataclass(frozen=True)
class EpisodeStats:
    """Running statistics of each episode (reported when it ends)."""

    path_length: np.ndarray  # (B, N) distance flown, m
    min_separation: np.ndarray  # (B,) smallest centre distance between two UAVs so far, m
    dw_exposure: np.ndarray  # (B, N) time integral of |a_dw|, m/s
    dw_peak: np.ndarray  # (B, N) largest |a_dw|, m/s^2
    dw_drop: np.ndarray  # (B, N) largest altitude lost under downwash, m
    dw_ref_z: np.ndarray  # (B, N) altitude when the current downwash exposure began (NaN: none)
    collisions: np.ndarray  # (B,) number of collision events (pairs and ground hits)
    ground: np.ndarray  # (B, N) bool, the UAV hit the ground


@dataclass(frozen=True)
class EnvState:
    """Batched env state. Leading dims: B episodes, N UAVs."""

    uav: UAVState  # (B, N, ...) kinematics
    start: np.ndarray  # (B, N, 3) start positions, m
    goal: np.ndarray  # (B, N, 3) goal positions, m
    hovering: np.ndarray  # (B, N) bool, goal == start by the scenario
    t: np.ndarray  # (B,) time since reset, s
    steps: np.ndarray  # (B,) int, control steps since reset
    thrust: np.ndarray  # (B, N) thrust per mass produced in the last step, m/s^2
    dw_lin: np.ndarray  # (B, N, 3) downwash acceleration felt in the last step, m/s^2
    jet_params: DownwashParams  # the downwash params whose hit test gives in_jet
    dist: np.ndarray  # (B, N) distance to goal, m
    arrived: np.ndarray  # (B, N) bool, has been within arrival_tol at least once
    arrival_time: np.ndarray  # (B, N) time of the first arrival, s (NaN: not yet)
    collided: np.ndarray  # (B, N) bool, has collided
    done: np.ndarray  # (B,) bool, the episode has ended
    success: np.ndarray  # (B,) bool, the episode ended in success
    transition_time: np.ndarray  # (B,) time of success, s (NaN: none)
    stats: EpisodeStats
    # candidate neighbour lists kept across steps (core.neighbor_list.NeighborMemo): they
    # save work from GRID_FROM UAVs on and never change an answer; None: search afresh
    neighbor_memo: object = field(default=None, compare=False, repr=False)
    # a mixed fleet's profile per UAV (EnvConfig.fleet), for in_jet's pair radii; None:
    # homogeneous. Shared by every episode, as jet_params is.
    fleet: tuple | None = field(default=None, repr=False)

    @functools.cached_property
    def in_jet(self) -> np.ndarray:
        """``(B, N, N)`` bool, ``[b, i, j]``: UAV j is in UAV i's jet
        (:func:`~dwenv.physics.jet_hits`), computed when first asked for: the env's own
        step needs it only for the observed neighbours, which the observation tests
        directly."""
        return jet_hits(self.uav.pos, self.uav.rot, self.jet_params, vehicles=self.fleet)

    @property
    def batch_size(self) -> int:
        return self.goal.shape[0]

    @property
    def n_uavs(self) -> int:
        return self.goal.shape[1]


STATE_TYPES = (UAVState, EpisodeStats, EnvState)  # nested per-episode containers


def take_episodes(obj, idx):
    """The episodes ``idx`` of a batched state (any of these dataclasses): every array's
    leading batch dimension indexed by ``idx``, nested states likewise; other fields (the
    jet parameters) are shared by every episode and kept."""
    import dataclasses

    changes = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, STATE_TYPES):
            changes[f.name] = take_episodes(value, idx)
        elif isinstance(value, np.ndarray):
            changes[f.name] = value[idx]
    return dataclasses.replace(obj, **changes)
