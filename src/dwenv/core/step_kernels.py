"""Compiled per-UAV bookkeeping of one env control step (:func:`dwenv.core.engine.
control_step`): the command from the action, then what the physics step leaves to the
env (the floor, frozen episodes, goal distances, arrivals and running statistics).

Each kernel does, UAV by UAV, the same floating-point operations in the same order as
the numpy expressions they replace (norms summed x, y, z; ``min``/``max`` as
``np.minimum``/``np.maximum``), so the results are the same bits. At N = 1000 the numpy
form cost about 2 ms a step in some forty array passes; here it is one pass.
"""

from __future__ import annotations

import math

import numba
import numpy as np

ACTION_TYPES = ("acceleration", "velocity")


@numba.njit(cache=True, inline="always")
def _norm3(x, y, z):
    return math.sqrt(x * x + y * y + z * z)


@numba.njit(cache=True, inline="always")
def _limit(x, y, z, limit):
    """``(x, y, z)`` with its norm limited to ``limit``."""
    f = min(1.0, limit / max(_norm3(x, y, z), 1e-300))
    return x * f, y * f, z * f


@numba.njit(cache=True)
def command_kernel(action, vel, velocity, a_max, v_max, gain, clipped, cmd):
    """Clip ``action (M, 3)`` to [-1, 1] into ``clipped`` and write the commanded
    acceleration into ``cmd``: ``a_max * action`` (``velocity`` false) or the tracking
    of the velocity setpoint ``v_max * action``, each norm-limited as documented in
    :func:`dwenv.core.engine.command_from_action`."""
    for i in range(action.shape[0]):
        ax = min(max(action[i, 0], -1.0), 1.0)
        ay = min(max(action[i, 1], -1.0), 1.0)
        az = min(max(action[i, 2], -1.0), 1.0)
        clipped[i, 0], clipped[i, 1], clipped[i, 2] = ax, ay, az
        if velocity:
            sx, sy, sz = _limit(v_max * ax, v_max * ay, v_max * az, v_max)
            cx = gain * (sx - vel[i, 0])
            cy = gain * (sy - vel[i, 1])
            cz = gain * (sz - vel[i, 2])
        else:
            cx, cy, cz = a_max * ax, a_max * ay, a_max * az
        cmd[i, 0], cmd[i, 1], cmd[i, 2] = _limit(cx, cy, cz, a_max)


@numba.njit(cache=True)
def advance_kernel(live, prev_pos, prev_vel, prev_att, prev_rate, pos, vel, att, rate,
                   dw_lin, thrust, prev_thrust, goal, tol, t, prev_arrived,
                   prev_arrival_time, path_length, dw_exposure, dw_peak, dw_drop, dw_ref_z,
                   dt, dist, arrived_now, arrived, arrival_time):
    """The env's part of a control step over ``(B, N)``, in place on the physics
    step's fresh arrays (``pos`` ... ``thrust``, the statistics) and into the outputs.

    A UAV below the ground stops on it (z = 0, no downward speed); UAVs of ended
    episodes (``live[b]`` false) keep their previous state and feel no downwash. Then the
    goal distance, first arrivals at time ``t[b]``, and the running statistics:
    path length, downwash exposure and peak, and the altitude lost since the current
    exposure began (``dw_ref_z``, NaN when none)."""
    n_batch, n = dist.shape
    for b in range(n_batch):
        lv = live[b]
        for i in range(n):
            if pos[b, i, 2] < 0.0:  # the floor
                pos[b, i, 2] = 0.0
                vel[b, i, 2] = max(vel[b, i, 2], 0.0)
            if not lv:
                for a in range(3):
                    pos[b, i, a] = prev_pos[b, i, a]
                    vel[b, i, a] = prev_vel[b, i, a]
                    dw_lin[b, i, a] = 0.0
                for a in range(2):
                    att[b, i, a] = prev_att[b, i, a]
                    rate[b, i, a] = prev_rate[b, i, a]
                thrust[b, i] = prev_thrust[b, i]
            z, z_prev = pos[b, i, 2], prev_pos[b, i, 2]
            d = _norm3(goal[b, i, 0] - pos[b, i, 0], goal[b, i, 1] - pos[b, i, 1],
                       goal[b, i, 2] - z)
            dist[b, i] = d
            now = d <= tol and not prev_arrived[b, i] and lv
            arrived_now[b, i] = now
            arrived[b, i] = prev_arrived[b, i] or now
            arrival_time[b, i] = t[b] if now else prev_arrival_time[b, i]
            step_len = _norm3(pos[b, i, 0] - prev_pos[b, i, 0],
                              pos[b, i, 1] - prev_pos[b, i, 1], z - z_prev)
            felt = _norm3(dw_lin[b, i, 0], dw_lin[b, i, 1], dw_lin[b, i, 2])
            exposed = felt > 0.0
            ref = dw_ref_z[b, i]
            if exposed and math.isnan(ref):
                ref = z_prev
            drop = 0.0 if math.isnan(ref) else ref - z
            recovered = not exposed and z >= ref
            path_length[b, i] = path_length[b, i] + step_len
            dw_exposure[b, i] = dw_exposure[b, i] + felt * dt
            dw_peak[b, i] = max(dw_peak[b, i], felt)
            if lv:
                dw_drop[b, i] = max(dw_drop[b, i], drop)
                dw_ref_z[b, i] = np.nan if recovered else ref


@numba.njit(cache=True)
def outcome_kernel(live, pos, prev_ground, pairs, prev_collided, dist, tol, arrived,
                   simultaneous, terminate_on_collision, steps, max_steps, prev_done,
                   prev_success, t, prev_transition, prev_min_sep, closest, prev_collisions,
                   ground_now, collided_now, collided, success_now, terminated, truncated,
                   done, success, transition_time, min_sep, collisions, ground):
    """The step's collisions and how each episode stands after it, over ``(B, N)``.

    ``pairs (P, 3)`` are the body contacts of live episodes. A UAV collides now when it
    is in a contact or reaches the ground for the first time. An episode succeeds when
    every UAV is at its goal (``simultaneous``) or has arrived, with no collision so far;
    it terminates on success or (``terminate_on_collision``) on any collision, and is
    truncated at ``max_steps``. Its smallest separation takes ``closest[b]``, its
    collision count the contacts and ground hits of this step."""
    n_batch, n = dist.shape
    for b in range(n_batch):
        lv = live[b]
        hits = 0
        for i in range(n):
            g = pos[b, i, 2] <= 0.0 and not prev_ground[b, i] and lv
            ground_now[b, i] = g
            ground[b, i] = prev_ground[b, i] or g
            collided_now[b, i] = g
            hits += 1 if g else 0
        collisions[b] = prev_collisions[b] + hits
    for p in range(pairs.shape[0]):
        b = pairs[p, 0]
        collided_now[b, pairs[p, 1]] = True
        collided_now[b, pairs[p, 2]] = True
        collisions[b] += 1
    for b in range(n_batch):
        lv = live[b]
        any_collision = False
        all_there = True
        for i in range(n):
            c = prev_collided[b, i] or collided_now[b, i]
            collided[b, i] = c
            any_collision = any_collision or c
            there = dist[b, i] <= tol if simultaneous else arrived[b, i]
            all_there = all_there and there
        s_now = all_there and not any_collision and lv
        term = lv and (s_now or (any_collision and terminate_on_collision))
        trunc = lv and not term and steps[b] >= max_steps
        success_now[b] = s_now
        terminated[b] = term
        truncated[b] = trunc
        done[b] = prev_done[b] or term or trunc
        success[b] = prev_success[b] or s_now
        transition_time[b] = t[b] if s_now else prev_transition[b]
        min_sep[b] = min(prev_min_sep[b], closest[b]) if lv else prev_min_sep[b]
