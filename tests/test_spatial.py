"""Large fleets: the env's grid searches (collisions, shape penalty, smallest separation,
observed neighbours, downwash) give what the all-pairs searches give."""

from __future__ import annotations

import numpy as np
import pytest

import dwenv
from dwenv.core import engine, observation, reward
from dwenv.physics import downwash


def _all_pairs(monkeypatch):
    for mod in (engine, reward, observation):
        monkeypatch.setattr(mod, "GRID_FROM", 10**9)
    monkeypatch.setattr(downwash, "GRID_FROM", 10**9)


def _fly(cfg, steps, seed=0):
    rng = np.random.default_rng(seed)
    state = engine.reset(cfg, [np.random.default_rng(seed + k) for k in range(2)])
    out = []
    for _ in range(steps):
        act = rng.uniform(-1, 1, size=(2, cfg.n_uavs, 3))
        state, r, ev = engine.step(cfg, state, act)
        out.append((state, r, ev, observation.observe(cfg, state)))
    return out


MIXED = ("paper", "crazyflie_large", "crazyflie") * 50  # a mixed fleet: r_i + r_j pairs


@pytest.mark.parametrize("shape, metric, fleet", [("sphere", "euclidean", None),
                                                  ("cylinder", "jet", None),
                                                  ("sphere", "euclidean", MIXED)])
def test_env_steps_through_the_grid_equal_all_pairs(monkeypatch, shape, metric, fleet):
    # a dense swarm so that shapes overlap, bodies touch and jets hit
    cfg = dwenv.EnvConfig(scenario="swarm", scenario_params={"n": 150, "spacing": 0.35,
                                                             "start": "cube", "goal": "wall",
                                                             "jitter": 0.05},
                          shape=shape, r_alpha=0.5, neighbor_metric=metric, max_time=0.6,
                          terminate_on_collision=False, fleet=fleet,
                          reward={"shape": -1.0, "jet_column": -1.0})
    grid = _fly(cfg, 40)
    _all_pairs(monkeypatch)
    ref = _fly(cfg, 40)
    n_pairs = 0
    for (sg, rg, eg, og), (sa, ra, ea, oa) in zip(grid, ref, strict=True):
        np.testing.assert_array_equal(sg.uav.pos, sa.uav.pos)
        np.testing.assert_array_equal(sg.in_jet, sa.in_jet)
        np.testing.assert_array_equal(eg.collision_pairs, ea.collision_pairs)
        np.testing.assert_array_equal(sg.collided, sa.collided)
        np.testing.assert_array_equal(eg.shape_depth, ea.shape_depth)
        np.testing.assert_array_equal(rg, ra)
        np.testing.assert_array_equal(og, oa)
        np.testing.assert_allclose(sg.stats.min_separation, sa.stats.min_separation,
                                   rtol=1e-12, atol=0)
        n_pairs += len(eg.collision_pairs)
    assert n_pairs > 0 and grid[-1][0].in_jet.any()  # the test saw contacts and jets
    assert (grid[-1][2].shape_depth > 0).any()
    assert np.abs(grid[-1][3]).sum() > 0


def test_proximity_finds_contacts_closest_pairs_and_depths_of_all_pairs():
    from dwenv.core.neighbors import proximity
    from dwenv.shapes import Shape

    rng = np.random.default_rng(4)
    pos = rng.uniform(0, 4, (3, 200, 3))
    pos[1, :, 2] = 1.0  # a flat layer, as a drone show starts
    shape = Shape("cylinder", 0.5, 0.8)
    rel = pos[:, None] - pos[:, :, None]  # [b, i, j] = p_j - p_i
    horiz2 = rel[..., 0] ** 2 + rel[..., 1] ** 2
    d = np.sqrt(horiz2 + rel[..., 2] ** 2)
    iu, ju = np.triu_indices(200, 1)
    bb, pp = np.nonzero(((horiz2 < 0.3**2) & (np.abs(rel[..., 2]) < 0.1))[:, iu, ju])
    d[:, np.arange(200), np.arange(200)] = np.inf
    pen = shape.penetration(rel)
    pen[:, np.arange(200), np.arange(200)] = 0.0
    exact = d.min(axis=(1, 2))

    pairs, closest, depth = proximity(pos, 0.3, 0.1, shape)
    np.testing.assert_array_equal(pairs, np.stack([bb, iu[pp], ju[pp]], -1))
    np.testing.assert_allclose(closest, exact, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(depth, pen.max(axis=-1))
    assert len(pairs) > 0 and (depth > 0).any()
    # a closest range: the pair is reported only where nearer than it; ended episodes
    # are skipped
    rngs = np.array([exact[0] * 1.01, exact[1] * 0.99, np.inf])
    _, closest, depth = proximity(pos, 0.3, 0.1, shape, rngs, live=np.array([1, 1, 0], bool))
    np.testing.assert_allclose(closest[0], exact[0], rtol=1e-12)
    assert closest[1] == np.inf and closest[2] == np.inf and not depth[2].any()
