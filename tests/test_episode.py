"""Episode logic of the batched core and the env: collisions, arrival, ground, limits,
statistics, observations, reward."""

from __future__ import annotations

import numpy as np
import pytest

import dwenv
from dwenv.config import EnvConfig
from dwenv.core import engine, observe
from dwenv.physics import jet_acceleration

HOVER = np.zeros(3)


def still(env):
    return {a: HOVER for a in env.agents}


def test_planted_collision_is_detected_and_ends_the_episode():
    with pytest.warns(UserWarning, match=r"EnvConfig.start\[0\] = \[0.0, 0.0, 1.0\] and "
                                         r"start\[1\] = \[0.2, 0.0, 1.01\] touch"):
        e = dwenv.parallel_env(start=[[0, 0, 1], [0.2, 0, 1.01], [3, 3, 1]],
                               goal=[[1, 0, 1], [1, 1, 1], [3, 3, 1]])
    e.reset(seed=0)
    obs, rew, term, trunc, info = e.step(still(e))
    assert info["uav_0"]["collided"] and info["uav_0"]["collided_with"] == ["uav_1"]
    assert info["uav_1"]["collided_with"] == ["uav_0"] and not info["uav_2"]["collided"]
    assert info["uav_2"]["collided_with"] == []
    info["uav_2"]["collided_with"].append("x")  # each agent's list is its own
    assert info["uav_0"]["collided_with"] == ["uav_1"] and info["uav_1"]["collided_with"] == ["uav_0"]
    assert all(term.values()) and not any(trunc.values()) and e.agents == []
    ep = info["uav_2"]["episode_stats"]
    assert ep["collisions"] == 1 and ep["collided_uavs"] == [0, 1] and not ep["success"]
    assert rew["uav_0"] < -5 and rew["uav_2"] > -1  # the collision penalty hits the pair


def test_vertical_clearance_is_not_a_collision():
    cfg = EnvConfig(start=[[0, 0, 1], [0.2, 0, 1.06]], goal=[[1, 0, 1], [1, 1, 1]],
                    downwash=False)
    s = engine.reset(cfg, [np.random.default_rng(0)])
    s, _, ev = engine.step(cfg, s, np.zeros((1, 2, 3)))
    assert not ev.collided_now.any() and ev.collision_pairs.shape == (0, 3)


def test_arrival_and_success_simultaneous_vs_latched():
    start = [[0, 0, 1], [2, 0, 1]]
    goal = [[0.05, 0, 1], [2, 0, 1]]
    e = dwenv.parallel_env(start=start, goal=goal)
    e.reset(seed=0)
    _, rew, term, _, info = e.step(still(e))
    assert all(term.values())
    ep = info["uav_0"]["episode_stats"]
    assert ep["success"] and ep["transition_time"] == pytest.approx(0.01)
    assert rew["uav_0"] > 4  # arrival bonus and success bonus
    # latched: a UAV that was at its goal once counts, even after leaving it
    cfg = EnvConfig(start=[[0, 0, 1], [2, 0, 1]], goal=[[0, 0, 1], [2.5, 0, 1]],
                    arrival_rule="latched", downwash=False, arrival_tol=0.05)
    s = engine.reset(cfg, [np.random.default_rng(0)])
    assert s.arrived[0].tolist() == [True, False]
    push = np.array([[[1.0, 0, 0], [0, 0, 0]]])  # uav_0 leaves its goal
    for _ in range(60):
        s, _, ev = engine.step(cfg, s, push)
    assert s.dist[0, 0] > 0.05 and s.arrived[0, 0] and not s.done[0]


def test_ground_crash():
    e = dwenv.parallel_env(start=[[0, 0, 0.05], [2, 0, 1]], goal=[[1, 0, 0.05], [2, 0, 1]],
                           downwash=False)
    e.reset(seed=0)
    down = {"uav_0": np.array([0, 0, -1.0]), "uav_1": HOVER}
    for _ in range(100):
        _, _, term, _, info = e.step(down)
        if e.agents == []:
            break
    assert info["uav_0"]["ground"] and info["uav_0"]["collided"]
    assert info["uav_0"]["episode_stats"]["ground_crashes"] == 1


def test_time_limit_truncates_with_stuck_uavs():
    e = dwenv.parallel_env(start=[[0, 0, 1], [3, 0, 1]], goal=[[2, 0, 1], [3, 0, 1]],
                           max_time=0.5)
    e.reset(seed=0)
    n = 0
    while e.agents:
        _, _, term, trunc, info = e.step(still(e))
        n += 1
    assert n == 50 and all(trunc.values()) and not any(term.values())
    assert info["uav_0"]["episode_stats"]["stuck_uavs"] == [0]


def test_finished_episodes_are_frozen_in_the_batch():
    cfg = EnvConfig(scenario="random", scenario_params=dict(n=5), max_time=0.05)
    s = engine.reset(cfg, [np.random.default_rng(1), np.random.default_rng(2)])
    act = np.full((2, 5, 3), 0.3)
    for _ in range(5):
        s, _, _ = engine.step(cfg, s, act)
    assert s.done.all()
    s2, r, ev = engine.step(cfg, s, act)
    assert np.array_equal(s2.uav.pos, s.uav.pos) and not r.any() and not ev.truncated.any()


def test_batch_of_one_equals_batch_of_k():
    cfg = EnvConfig(scenario="paper", max_time=1.0)
    rng = np.random.default_rng(4)
    acts = rng.uniform(-1, 1, size=(60, 20, 3))
    one = engine.reset(cfg, [np.random.default_rng(7)])
    many = engine.reset(cfg, [np.random.default_rng(7) for _ in range(3)])
    for a in acts:
        one, r1, _ = engine.step(cfg, one, a[None])
        many, rk, _ = engine.step(cfg, many, np.repeat(a[None], 3, 0))
    for b in range(3):
        assert np.array_equal(many.uav.pos[b], one.uav.pos[0])
        assert np.array_equal(rk[b], r1[0])


def test_downwash_statistics_under_a_hovering_uav():
    # the top UAV's goal is elsewhere so the episode runs to its time limit
    e = dwenv.parallel_env(start=[[0, 0, 1.8], [0, 0, 1.5]], goal=[[3, 0, 1.8], [0, 0, 1.5]],
                           max_time=1.0)
    e.reset(seed=0)
    felt, z = [], []
    while e.agents:
        _, _, _, _, info = e.step(still(e))
        felt.append(info["uav_1"]["dw_acc"])
        z.append(e.state()[14 + 2])
        assert not info["uav_0"]["in_downwash"]
    ep = info["uav_0"]["episode_stats"]
    # the measured jet's centred push at 0.3 m under a hovering UAV: 0.34 g
    push = float(jet_acceleration(0.3, 9.81, e.unwrapped.config.downwash_params))
    assert push == pytest.approx(0.338 * 9.81, rel=0.01)
    assert felt[0] == pytest.approx(push, rel=0.01)
    assert ep["dw_peak"] == pytest.approx(max(felt))
    assert ep["dw_exposure"] == pytest.approx(sum(felt) * 0.01)
    assert ep["dw_max_drop"] == pytest.approx(1.5 - min(z))
    assert ep["dw_max_drop"] > 0.3  # a zero command cannot hold altitude under 0.34 g


def test_observation_layout():
    cfg = EnvConfig(start=[[0, 0, 1.8], [0, 0, 1.5], [1, 0, 1.5]],
                    goal=[[1, 0, 1.8], [0, 0, 1.5], [1, 0, 1.5]], n_neighbors=3,
                    sensing_range=0.9)
    s = engine.reset(cfg, [np.random.default_rng(0)])
    o = observe(cfg, s)[0]
    assert o.shape == (3, 12 + 3 * 8)
    np.testing.assert_allclose(o[0, 3:6], [1, 0, 0])  # vector to goal
    np.testing.assert_allclose(o[0, 11], 1.8)  # altitude
    nb = o[1, 12:].reshape(3, 8)  # UAV 1: nearest is UAV 0 (0.3 m above), then UAV 2 (1 m)
    np.testing.assert_allclose(nb[0, :3], [0, 0, 0.3], atol=1e-6)
    assert nb[0, 6] == 1.0 and nb[0, 7] == 1.0  # in UAV 0's jet, valid
    assert not nb[1].any()  # UAV 2 is beyond sensing_range: masked
    assert not nb[2].any()  # padding: only two others exist


def test_velocity_actions_track_the_setpoint():
    cfg = EnvConfig(start=[[0, 0, 1]], goal=[[5, 0, 1]], action_type="velocity",
                    downwash=False, max_time=5.0)
    s = engine.reset(cfg, [np.random.default_rng(0)])
    for _ in range(300):
        s, _, _ = engine.step(cfg, s, np.array([[[0.5, 0, 0]]]))
    np.testing.assert_allclose(s.uav.vel[0, 0], [0.75, 0, 0], atol=0.01)


def test_acceleration_command_is_norm_limited():
    from dwenv.core.engine import command_from_action

    cfg = EnvConfig()
    s = engine.reset(cfg, [np.random.default_rng(0)])
    cmd = command_from_action(cfg, s.uav, np.ones((1, 20, 3)))
    np.testing.assert_allclose(np.linalg.norm(cmd, axis=-1), cfg.a_max)


def test_progress_reward_sign():
    cfg = EnvConfig(start=[[0, 0, 1]], goal=[[3, 0, 1]], downwash=False)
    s = engine.reset(cfg, [np.random.default_rng(0)])
    toward = s
    for _ in range(30):
        toward, r_t, _ = engine.step(cfg, toward, np.array([[[1.0, 0, 0]]]))
    away = s
    for _ in range(30):
        away, r_a, _ = engine.step(cfg, away, np.array([[[-1.0, 0, 0]]]))
    assert r_t[0, 0] > 0 > r_a[0, 0]


def test_the_ground_is_a_floor_when_episodes_continue():
    cfg = EnvConfig(start=[[0, 0, 0.3], [3, 0, 1]], goal=[[1, 0, 0.3], [3, 0, 1]],
                    downwash=False, terminate_on_collision=False, max_time=2.0)
    s = engine.reset(cfg, [np.random.default_rng(0)])
    down = np.array([[[0, 0, -1.0], [0, 0, 0]]])
    crashes = 0
    for _ in range(150):
        s, _, ev = engine.step(cfg, s, down)
        crashes += int(ev.ground_now.sum())
    assert s.uav.pos[0, 0, 2] == 0.0 and s.uav.vel[0, 0, 2] >= 0.0
    assert crashes == 1 and s.stats.ground[0, 0] and not s.done[0]
