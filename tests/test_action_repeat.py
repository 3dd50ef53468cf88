"""The policy's own control rate: ``EnvConfig.action_repeat`` control steps per env step."""

from __future__ import annotations

import numpy as np
import pytest

import dwenv
from dwenv.config import EnvConfig
from dwenv.core import engine


def _same_state(a, b):
    for name in ("pos", "vel", "att", "att_rate"):
        assert np.array_equal(getattr(a.uav, name), getattr(b.uav, name)), name
    assert np.array_equal(a.t, b.t) and np.array_equal(a.steps, b.steps)
    assert np.array_equal(a.done, b.done) and np.array_equal(a.in_jet, b.in_jet)


def test_one_env_step_is_k_control_steps_with_the_action_held():
    fast = EnvConfig(scenario="swap", scenario_params={"n": 4})
    slow = fast.replace(action_repeat=5)
    rngs = lambda: [np.random.default_rng(s) for s in (0, 1)]  # noqa: E731
    a, b = engine.reset(fast, rngs()), engine.reset(slow, rngs())
    act_rng = np.random.default_rng(7)
    for _ in range(6):
        act = act_rng.uniform(-1, 1, (2, 4, 3))
        total = np.zeros((2, 4))
        for _ in range(5):
            a, r, _ = engine.step(fast, a, act)
            total += r
        b, rb, _ = engine.step(slow, b, act)
        _same_state(a, b)
        assert np.array_equal(rb, total)  # summed in the same order
    assert np.allclose(b.t, 30 * 0.01)


def test_an_episode_that_ends_inside_the_repeat_stops_there():
    # two UAVs 0.5 m apart flying at each other collide within a few control steps
    cfg = EnvConfig(start=[[0, 0, 1], [0.5, 0, 1]], goal=[[2, 0, 1], [-2, 0, 1]],
                    downwash=False, action_repeat=50)
    s = engine.reset(cfg, [np.random.default_rng(0)])
    act = np.array([[[1.0, 0, 0], [-1.0, 0, 0]]])
    s, reward, ev = engine.step(cfg, s, act)
    assert s.done[0] and ev.terminated[0] and ev.collided_now.all()
    assert 1 <= s.steps[0] < 50  # frozen after the collision, not flown on
    assert ev.collision_pairs.tolist() == [[0, 0, 1]]
    assert (reward < -5).all()  # the collision penalty counted once, in the sum


def test_parallel_env_counts_max_cycles_in_actions():
    env = dwenv.parallel_env(scenario="swap", scenario_params={"n": 4}, action_repeat=4,
                             max_cycles=3)
    assert env.config.max_time == pytest.approx(3 * 4 * 0.01)
    env.reset(seed=0)
    for _ in range(3):
        _, _, term, trunc, _ = env.step({a: np.zeros(3) for a in env.agents})
    assert all(trunc.values()) and not any(term.values())


def test_vecenv_episode_length_counts_actions():
    pytest.importorskip("stable_baselines3")
    from dwenv.sb3 import DownwashVecEnv

    venv = DownwashVecEnv(EnvConfig(scenario="swap", scenario_params={"n": 4}, max_time=0.2,
                                    action_repeat=3), n_envs=1)
    venv.seed(0)
    venv.reset()
    for _ in range(7):  # 20 control steps: the 7th action ends the episode
        _, _, dones, infos = venv.step(np.zeros((4, 3)))
    assert dones.all() and infos[0]["episode"]["l"] == 7


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_bad_action_repeat_is_refused(bad):
    with pytest.raises(ValueError, match="action_repeat"):
        EnvConfig(action_repeat=bad)


def test_a_model_keeps_its_own_control_rate_under_a_faster_config():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from dwenv.evaluation import evaluate
    from dwenv.learned import SB3Policy
    from dwenv.sb3 import DownwashVecEnv

    slow = EnvConfig(scenario="swap", scenario_params={"n": 4}, max_time=1.0, action_repeat=5)
    model = PPO("MlpPolicy", DownwashVecEnv(slow, n_envs=1), seed=0, device="cpu")
    at_5 = evaluate(SB3Policy(model, action_repeat=5), slow, 3, seed=0)
    at_1 = evaluate(SB3Policy(model, action_repeat=5), slow.replace(action_repeat=1), 3, seed=0)
    for a, b in zip(at_5.records, at_1.records, strict=True):
        assert a["min_separation"] == b["min_separation"] and a["path_length"] == b["path_length"]
    with pytest.raises(ValueError, match="not a multiple"):
        evaluate(SB3Policy(model, action_repeat=5), slow.replace(action_repeat=2), 1, seed=0)
