"""Neighbour lists kept across steps (dwenv.core.neighbor_list): every answer is the
fresh grid search's, bit for bit, whatever the positions did since the lists were built,
and the lists are in fact reused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dwenv
from dwenv.core import engine, observation
from dwenv.core.neighbor_list import NeighborMemo
from dwenv.core.neighbors import nearest_within, observed_neighbors, proximity
from dwenv.shapes import Shape


def _walk(steps, b=2, n=120, side=6.0, speed=0.01, seed=0):
    """Positions of a random walk in a flat-ish box, with a few jumps: one UAV
    teleported next to another (a neighbour list must notice), a whole episode moved
    far, and two episodes swapped (the memo sees other positions at the same index)."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform([0, 0, 1], [side, side, 2], size=(b, n, 3))
    vel = rng.normal(size=(b, n, 3)) * speed
    out = []
    for t in range(steps):
        vel = 0.9 * vel + rng.normal(size=vel.shape) * speed * 0.3
        pos = pos + vel
        if t == steps // 4:
            pos[0, 5] = pos[0, 17] + [0.05, 0.0, 0.01]
        if t == steps // 2:
            pos[1] += 40.0
        if t == 3 * steps // 4:
            pos = pos[::-1].copy()
        out.append(pos.copy())
    return out


@pytest.mark.parametrize("k, sensing, z_scale", [(6, 1.5, 1.0), (10, 1.0, 0.3), (3, 0.6, 2.0)])
def test_listed_neighbours_equal_the_fresh_search_bit_for_bit(k, sensing, z_scale):
    memo = NeighborMemo()
    for pos in _walk(120):
        idx, valid = memo.observed(pos, k, sensing, z_scale)
        ref_idx, ref_valid = observed_neighbors(pos, k, sensing, z_scale)
        np.testing.assert_array_equal(idx, ref_idx)
        np.testing.assert_array_equal(valid, ref_valid)
    assert valid.any() and not valid.all()  # some slots filled, some not
    # the lists were reused: far fewer builds than queries (two episodes a step)
    assert memo.queries == 240
    assert memo.builds < memo.queries / 3


def test_listed_nearest_equals_knn_grid_bit_for_bit():
    memo = NeighborMemo()
    for pos in _walk(80):
        idx, count = memo.nearest(pos, 10, 2.0)
        for b in range(pos.shape[0]):
            ref_idx, ref_count = nearest_within(pos[b], 10, 2.0)
            np.testing.assert_array_equal(count[b], ref_count)
            filled = np.arange(10) < ref_count[:, None]
            np.testing.assert_array_equal(idx[b][filled], ref_idx[filled])
            assert (idx[b][~filled] == 0).all()
    assert 0 < count.min() and count.max() == 10
    assert memo.builds < memo.queries / 3


def test_orca_flies_the_same_with_the_memo_as_without():
    from dwenv.baselines.orca import OrcaParams, OrcaPolicy

    cfg = dwenv.EnvConfig(scenario="swarm", scenario_params={"n": 150, "spacing": 0.6},
                          shape="cylinder", terminate_on_collision=False, max_time=1.0)

    def fly(keep_memo):
        state = engine.reset(cfg, [np.random.default_rng(5), np.random.default_rng(6)])
        if not keep_memo:
            state = dataclasses.replace(state, neighbor_memo=None)
        policy = OrcaPolicy(OrcaParams(jet_column=True))
        policy.reset(cfg, state)
        acts = []
        for _ in range(40):
            act = policy.act(cfg, state)
            state, _, _ = engine.step(cfg, state, act)
            acts.append(act)
        return np.stack(acts), state

    with_memo, state = fly(True)
    without, _ = fly(False)
    np.testing.assert_array_equal(with_memo, without)
    assert ("nearest", 2, 150, 10, 2.0, 1.0) in state.neighbor_memo._entries  # ORCA's


def test_equal_distances_rank_as_the_fresh_search_does():
    # a lattice: many neighbours at exactly equal distances, ranked by index
    g = np.arange(8, dtype=float) * 0.5
    pos = np.stack(np.meshgrid(g, g, [1.0], indexing="ij"), axis=-1).reshape(1, -1, 3)
    memo = NeighborMemo()
    for shift in (0.0, 0.01, 0.02):
        moved = pos + [shift, 0.0, 0.0]
        for a, b in zip(memo.observed(moved, 5, 0.8, 1.0),
                        observed_neighbors(moved, 5, 0.8, 1.0), strict=True):
            np.testing.assert_array_equal(a, b)
    assert memo.builds == 1  # a rigid shift keeps every list exact


def test_a_crowded_list_grows_its_room_and_keeps_the_lists_built():
    # episode 0 sparse, episode 1: 200 UAVs within range of one another, more
    # candidates than the room first made; episode 0's list, built before the room
    # grew, must survive the growth
    rng = np.random.default_rng(3)
    pos = np.stack([rng.uniform(0, 40, size=(200, 3)), rng.uniform(0, 0.5, size=(200, 3))])
    memo = NeighborMemo()
    for step in range(3):
        moved = pos + 0.001 * step
        for a, b in zip(memo.observed(moved, 8, 2.0, 1.0),
                        observed_neighbors(moved, 8, 2.0, 1.0), strict=True):
            np.testing.assert_array_equal(a, b)
    assert memo._entries[next(iter(memo._entries))].items.shape[1] >= 200 * 199
    assert memo.builds == 3  # episode 0 once, episode 1 twice (the second with room)


@pytest.mark.parametrize("shape", [Shape("sphere", 0.4), Shape("cylinder", 0.3, 0.8)])
def test_listed_proximity_equals_the_fresh_scan_bit_for_bit(shape):
    memo = NeighborMemo()
    walk = _walk(100, b=3, n=150, side=4.0)
    want = np.array([0.0, 0.7, 2.5])  # no closest pair; one within 0.7 m; within 2.5 m
    live = np.array([True, True, True])
    n_contacts = 0
    for t, pos in enumerate(walk):
        if t == 60:
            live = np.array([True, False, True])  # an ended episode is skipped
        got = memo.proximity(pos, 0.2, 0.1, shape, want, live)
        ref = proximity(pos, 0.2, 0.1, shape, want, live)
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_array_equal(a, b)
        n_contacts += len(got[0])
        want = np.where(np.isfinite(got[1]), np.minimum(want, got[1]), want)
    assert n_contacts > 0
    assert memo.builds < memo.queries / 3
    with pytest.raises(ValueError, match="finite"):
        memo.proximity(walk[0], 0.2, 0.1, shape, np.array([np.inf, 1.0, 1.0]))


def test_an_env_flown_with_and_without_its_memo_is_the_same_bit_for_bit():
    cfg = dwenv.EnvConfig(scenario="swarm", scenario_params={"n": 200, "spacing": 0.5},
                          shape="cylinder", r_alpha=0.4, neighbor_metric="jet",
                          terminate_on_collision=False, max_time=1.0)

    def fly(keep_memo):
        rng = np.random.default_rng(1)
        state = engine.reset(cfg, [np.random.default_rng(2), np.random.default_rng(3)])
        assert isinstance(state.neighbor_memo, NeighborMemo)
        if not keep_memo:
            state = dataclasses.replace(state, neighbor_memo=None)
        out = []
        for _ in range(60):
            to_goal = state.goal - state.uav.pos
            act = np.clip(to_goal + rng.normal(scale=0.3, size=to_goal.shape), -1, 1)
            state, r, ev = engine.step(cfg, state, act)
            out.append((state.uav.pos, r, ev.collision_pairs, ev.shape_depth,
                        state.stats.min_separation, observation.observe(cfg, state)))
        return out, state

    with_memo, state = fly(True)
    without, _ = fly(False)
    for a, b in zip(with_memo, without, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    memo = state.neighbor_memo
    assert 0 < memo.builds < memo.queries / 3
    assert sum(len(x[2]) for x in with_memo) > 0  # the flight had contacts


def test_small_fleets_carry_no_memo_and_bad_skins_are_named():
    state = engine.reset(dwenv.EnvConfig(), [np.random.default_rng(0)])
    assert state.neighbor_memo is None  # N = 20 searches all pairs
    for bad in (0.0, -1.0, float("nan"), "0.2"):
        with pytest.raises(ValueError, match="skin"):
            NeighborMemo(skin=bad)
    with pytest.raises(ValueError, match="pair_skin"):
        NeighborMemo(pair_skin=float("inf"))
    memo = NeighborMemo()
    pos = np.random.default_rng(0).uniform(size=(1, 70, 3))
    idx, count = memo.nearest(pos, 0, 1.0)  # no neighbours asked for: none, no lists
    assert idx.shape == (1, 70, 0) and not count.any() and memo.builds == 0
    for bad in (dict(k=-1), dict(k=2.5), dict(rng=0.0), dict(rng=float("nan")),
                dict(z_scale=-1.0)):
        with pytest.raises(ValueError, match="NeighborMemo.nearest"):
            memo.nearest(pos, **{"k": 3, "rng": 1.0, **bad})
