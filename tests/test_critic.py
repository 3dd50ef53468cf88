"""The centralised critic: its features, and an actor that never reads them."""

from __future__ import annotations

import numpy as np
import pytest

from dwenv.config import EnvConfig
from dwenv.core import engine
from dwenv.core.critic import critic_dim, critic_features
from dwenv.core.observation import obs_dim, observe


def _state(cfg, steps=30):
    s = engine.reset(cfg, [np.random.default_rng(3), np.random.default_rng(4)])
    act = np.random.default_rng(0).uniform(-1, 1, (2, cfg.n_uavs, 3))
    for _ in range(steps):
        s, _, _ = engine.step(cfg, s, act)
    return s


def test_critic_features_hold_what_the_neighbours_know():
    # UAV 1 hovers 0.2 m under UAV 0: in its jet, feeling its push
    cfg = EnvConfig(start=[[0, 0, 1.2], [0, 0, 1.0], [3, 3, 1]],
                    goal=[[1, 0, 1.2], [0, 0, 1.0], [3, 4, 1]], terminate_on_collision=False)
    s = engine.reset(cfg, [np.random.default_rng(0)])
    s, _, _ = engine.step(cfg, s, np.zeros((1, 3, 3)))
    f = critic_features(cfg, s)
    assert f.shape == (1, 3, critic_dim(cfg)) and f.dtype == np.float32
    assert f[0, 0, 0] == pytest.approx(1 / 3)  # UAV 1 hovers at its goal: arrived
    assert f[0, :, 2] == pytest.approx(1 - 0.01 / cfg.max_time)  # time left
    assert f[0, 0, 4] > 0 and f[0, 1, 4] == 0  # UAV 0's jet pushes UAV 1
    first = f[0, 0, 6:14]  # UAV 0's nearest neighbour is UAV 1
    assert first[:3] == pytest.approx([0, 0, 0], abs=1e-3)  # UAV 1 is at its goal (sinking)
    assert first[3] == 1.0 and first[6] < 0 and first[7] == 1.0  # arrived, pushed, in my jet
    assert not f[0, 0, 14:].any()  # UAV 2, 4.2 m away, is beyond the sensing range


def test_actor_ignores_the_critic_block_and_the_critic_reads_it():
    pytest.importorskip("stable_baselines3")
    import torch
    from stable_baselines3 import PPO

    from dwenv.mappo import CentralCriticPolicy
    from dwenv.sb3 import DownwashVecEnv

    cfg = EnvConfig(scenario="swap", scenario_params={"n": 4}, max_time=1.0)
    venv = DownwashVecEnv(cfg, n_envs=2, critic=True)
    assert venv.actor_dim == obs_dim(cfg)
    assert venv.observation_space.shape == (obs_dim(cfg) + critic_dim(cfg),)
    model = PPO(CentralCriticPolicy, venv, n_steps=16, batch_size=64, n_epochs=1, seed=0,
                device="cpu", policy_kwargs={"actor_dim": venv.actor_dim})
    venv.seed(0)
    obs = torch.as_tensor(venv.reset())
    other = obs.clone()
    other[:, venv.actor_dim:] += 5.0
    pol = model.policy
    with torch.no_grad():
        assert torch.equal(pol.get_distribution(obs).distribution.mean,
                           pol.get_distribution(other).distribution.mean)
        assert not torch.equal(pol.predict_values(obs), pol.predict_values(other))
    model.learn(128)  # PPO itself runs unchanged
    assert model.num_timesteps == 128


def test_a_central_critic_model_deploys_on_the_actor_observation(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from dwenv.evaluation import evaluate
    from dwenv.learned import SB3Policy
    from dwenv.mappo import CentralCriticPolicy
    from dwenv.sb3 import DownwashVecEnv

    cfg = EnvConfig(scenario="swap", scenario_params={"n": 4}, max_time=0.5)
    venv = DownwashVecEnv(cfg, n_envs=1, critic=True)
    model = PPO(CentralCriticPolicy, venv, seed=0, device="cpu",
                policy_kwargs={"actor_dim": venv.actor_dim})
    model.save(tmp_path / "m.zip")
    loaded = SB3Policy(PPO.load(tmp_path / "m.zip", device="cpu"))
    s = _state(cfg, steps=3)
    obs = observe(cfg, s)
    want, _ = model.predict(np.concatenate(
        [obs, critic_features(cfg, s)], axis=-1).reshape(8, -1), deterministic=True)
    assert np.allclose(loaded.act(cfg, s).reshape(8, 3), np.clip(want, -1, 1))
    assert evaluate(loaded, cfg, 2, seed=0).aggregates["episodes"] == 2


def test_bad_critic_choice_is_refused():
    pytest.importorskip("stable_baselines3")
    from dwenv.training import TrainArgs

    with pytest.raises(ValueError, match="critic"):
        TrainArgs(critic="joint")
