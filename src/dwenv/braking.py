"""Pair braking: a UAV closing on a neighbour faster than it can still stop brakes away.

The shield (:mod:`dwenv.shield`) reasons in velocities, as if the vehicle took ORCA's
velocity at once; the quadrotor follows through its attitude loop and velocity gain,
and a pair closing at 1-1.7 m/s is filtered too late (docs/RL.md, "A shield that
leads"). This layer reasons in accelerations. For every pair within ``reach`` of each
other and closing at ``c`` m/s (along the line between their centres) at centre
distance ``d``, stopping the closing ``clearance`` m apart, each UAV taking half, needs
the deceleration ``c^2 / (4 (d - clearance))`` of each (the gap floored at 1 mm). Where
that exceeds ``threshold``, the UAV adds an acceleration straight away from the
neighbour, that deceleration capped at ``a_max``, to its command, summed over every such
neighbour; the sum's norm is then limited to ``a_max`` as the env limits it. Every UAV
with no such pair keeps its action bit for bit.

The pairs are compiled (numba), one UAV at a time, skipping a neighbour whose distance
along one axis alone reaches ``reach``: ``O(B N^2)`` cheap tests and no ``N x N`` tables
(the numpy tables of sessions 28-33 cost 88 ms a step at N = 1000, these about 1 ms).
The floats are the tables' bit for bit: each pair's in the same operations, and the
pushes summed over the neighbours in index order from +0, as ``numpy.sum`` sums them
(``tests/test_braking.py`` holds the tables as the reference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from dwenv.validation import check_entry, check_non_negative, check_positive

GAP_FLOOR = 1e-3  # m: the distance left to stop in, at least this


@dataclass(frozen=True)
class PairBraking:
    """When a closing pair brakes, and where it means to stop.

    Attributes:
        threshold: A pair brakes once each of its UAVs needs a deceleration above this
            to stop closing in time, m/s^2 (>= 0).
        clearance: The centre distance to stop at, m (> 0): 0.32 m, just outside the
            0.30 m at which two paper UAVs touch.
        reach: Only neighbours within this centre distance, m (> 0).
    """

    threshold: float = 2.0
    clearance: float = 0.32
    reach: float = 1.5

    def __post_init__(self) -> None:
        check_non_negative("PairBraking", "threshold", self.threshold)
        for name in ("clearance", "reach"):
            check_positive("PairBraking", name, getattr(self, name))

    @classmethod
    def from_dict(cls, data: dict) -> PairBraking:
        """From a model's ``"braking"`` entry (absent keys: the defaults)."""
        return cls(**check_entry("braking", data, {"threshold", "clearance", "reach"}))

    def to_dict(self) -> dict:
        return {"threshold": self.threshold, "clearance": self.clearance,
                "reach": self.reach}


@numba.njit(cache=True, inline="always")
def _pair_need(pos, vel, b, i, j, clearance, reach):
    """The braking of UAV ``i`` for neighbour ``j``: ``(need, ux, uy, uz)``, the
    deceleration (m/s^2) its half takes to stop closing ``clearance`` m from ``j`` (0 where
    they do not close or lie ``reach`` or more apart) and the unit vector from ``j`` to
    ``i``, in the operations (and so the floats) of numpy on the ``(B, N, N)`` tables."""
    rx = pos[b, j, 0] - pos[b, i, 0]
    ry = pos[b, j, 1] - pos[b, i, 1]
    rz = pos[b, j, 2] - pos[b, i, 2]
    cx = vel[b, j, 0] - vel[b, i, 0]
    cy = vel[b, j, 1] - vel[b, i, 1]
    cz = vel[b, j, 2] - vel[b, i, 2]
    dist = math.sqrt((rx * rx + ry * ry) + rz * rz)  # np.linalg.norm's sum, from 0
    d = max(dist, 1e-300)
    tx, ty, tz = rx / d, ry / d, rz / d
    closing = -((tx * cx + ty * cy) + tz * cz)
    need = 0.0
    if closing > 0.0 and dist < reach:
        need = closing * closing / (4.0 * max(dist - clearance, GAP_FLOOR))
    return need, -tx, -ty, -tz


@numba.njit(cache=True)
def _braking_tables(pos, vel, clearance, reach, need, away):
    n_batch, n = pos.shape[0], pos.shape[1]
    for b in range(n_batch):
        for i in range(n):
            for j in range(n):
                if j == i:
                    need[b, i, j] = 0.0
                    away[b, i, j] = -0.0  # the tables' -(0 / inf)
                    continue
                need[b, i, j], away[b, i, j, 0], away[b, i, j, 1], away[b, i, j, 2] = (
                    _pair_need(pos, vel, b, i, j, clearance, reach))


@numba.njit(cache=True)
def _brake_push(pos, vel, clearance, reach, threshold, a_max, push, hit):
    """Each UAV's braking, summed over its neighbours that need more than ``threshold``
    (each capped at ``a_max``), into ``push`` ``(B, N, 3)``; ``hit`` ``(B, N)``: whether
    it has one. Returns whether any UAV has."""
    n_batch, n = pos.shape[0], pos.shape[1]
    any_hit = False
    for b in range(n_batch):
        for i in range(n):
            sx = sy = sz = 0.0
            h = False
            for j in range(n):
                if j == i:
                    continue
                # the distance is at least each axis' (sqrt(fl(x^2)) = |x|, sums of
                # squares only grow): from `reach` on along one, need is 0 (exact)
                if (abs(pos[b, j, 0] - pos[b, i, 0]) >= reach
                        or abs(pos[b, j, 1] - pos[b, i, 1]) >= reach
                        or abs(pos[b, j, 2] - pos[b, i, 2]) >= reach):
                    continue
                need, ux, uy, uz = _pair_need(pos, vel, b, i, j, clearance, reach)
                if need > threshold:
                    w = min(need, a_max)
                    sx += ux * w
                    sy += uy * w
                    sz += uz * w
                    h = True
            push[b, i, 0], push[b, i, 1], push[b, i, 2] = sx, sy, sz
            hit[b, i] = h
            any_hit = any_hit or h
    return any_hit


def _arrays(state):
    return (np.ascontiguousarray(state.uav.pos, dtype=np.float64),
            np.ascontiguousarray(state.uav.vel, dtype=np.float64))


def braking(state, spec: PairBraking) -> tuple[np.ndarray, np.ndarray]:
    """``(need, away)``: ``(B, N, N)`` the deceleration (m/s^2) UAV ``i`` needs, for its
    half, to stop closing on ``j`` ``clearance`` m from it (0 for pairs not closing,
    beyond ``reach``, and ``i == j``), and ``(B, N, N, 3)`` the unit vector from ``j`` to
    ``i``. ``O(B N^2)`` memory: for looking at pairs; :func:`brake_actions` needs none."""
    pos, vel = _arrays(state)
    b, n = pos.shape[:2]
    need, away = np.empty((b, n, n)), np.empty((b, n, n, 3))
    _braking_tables(pos, vel, float(spec.clearance), float(spec.reach), need, away)
    return need, away


def brake_actions(config, state, action: np.ndarray, spec: PairBraking) -> np.ndarray:
    """The actions flown: ``action`` (``(B, N, 3)``, normalised) where no pair of a UAV
    needs more than ``spec.threshold`` to stop closing; elsewhere its acceleration command
    plus the braking away from each such neighbour (module docstring). Needs
    ``config.action_type == "acceleration"``."""
    from dwenv.policy import acceleration_to_action

    if config.action_type != "acceleration":
        raise ValueError(f"action_type = {config.action_type!r}: pair braking reads "
                         "acceleration actions (action_type='acceleration')")
    action = np.asarray(action, dtype=np.float64)
    pos, vel = _arrays(state)
    push = np.empty(pos.shape)
    hit = np.empty(pos.shape[:2], dtype=np.bool_)
    if not _brake_push(pos, vel, float(spec.clearance), float(spec.reach),
                       float(spec.threshold), float(config.a_max), push, hit):
        return action
    braked = acceleration_to_action(config, action * config.a_max + push)
    return np.where(hit[..., None], braked, action)
