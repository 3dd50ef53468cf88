"""Residual policies: a learned correction on top of a scripted planner."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dwenv import EnvConfig
from dwenv.core import engine, observe
from dwenv.evaluation import evaluate
from dwenv.policy import make_policy
from dwenv.residual import ResidualSpec, augment, combine

SMALL = dict(scenario="random", scenario_params=dict(n=4, size=(2.0, 2.0, 1.0)), max_time=1.0)


def test_spec_validation():
    with pytest.raises(ValueError, match="ResidualSpec.base = 'magic'"):
        ResidualSpec("magic")
    for bad in (0.0, -1.0, 2.5, float("nan")):
        with pytest.raises(ValueError, match=r"ResidualSpec.scale = .*\(0, 2\]"):
            ResidualSpec("orca", bad)


def test_combine_and_augment():
    base = np.array([[0.9, -0.2, 0.0]])
    np.testing.assert_allclose(combine(base, np.array([[1.0, 1.0, -3.0]]), 0.5),
                               [[1.0, 0.3, -0.5]])
    np.testing.assert_array_equal(combine(base, np.zeros((1, 3)), 0.5), base)
    obs = np.zeros((2, 5, 7), np.float32)
    out = augment(obs, np.ones((2, 5, 3)))
    assert out.shape == (2, 5, 10) and out.dtype == np.float32 and (out[..., 7:] == 1).all()


class ZeroModel:
    """Stands in for an SB3 model whose network outputs zero: the residual adds nothing."""

    def __init__(self, dim):
        from gymnasium import spaces

        self.observation_space = spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        self.seen = []

    def predict(self, obs, deterministic=True):
        self.seen.append(obs)
        return np.zeros((obs.shape[0], 3), np.float32), None


def test_zero_residual_flies_exactly_the_planner():
    pytest.importorskip("stable_baselines3")
    from dwenv.core.observation import obs_dim
    from dwenv.learned import SB3Policy

    cfg = EnvConfig(**SMALL)
    model = ZeroModel(obs_dim(cfg) + 3)
    learned = evaluate(SB3Policy(model, residual=ResidualSpec("orca", 0.5)), cfg, 3, 7,
                       progress=False)
    planner = evaluate(make_policy("orca", rule="paper"), cfg, 3, 7, progress=False)
    for a, b in zip(learned.records, planner.records, strict=True):
        assert a["path_length"] == b["path_length"] and a["time"] == b["time"]
    # the network saw the planner's action as its last three features
    assert model.seen[0].shape[1] == obs_dim(cfg) + 3


def test_vecenv_residual_observation_and_actions():
    pytest.importorskip("stable_baselines3")
    from dwenv.sb3 import DownwashVecEnv

    cfg = EnvConfig(**SMALL)
    venv = DownwashVecEnv(cfg, n_envs=2, residual=ResidualSpec("orca", 0.5))
    venv.seed(3)
    obs = venv.reset()
    d = observe(cfg, venv.core_state).shape[-1]
    assert obs.shape == (8, d + 3) and venv.observation_space.shape == (d + 3,)
    orca = make_policy("orca", rule="paper")
    base = orca.act(cfg, venv.core_state)
    np.testing.assert_allclose(obs[:, d:], base.reshape(8, 3), rtol=1e-6, atol=1e-7)
    # a zero residual steps the core exactly as the planner's actions would
    ref, _, _ = engine.step(cfg, venv.core_state, base)
    venv.step(np.zeros((8, 3), np.float32))
    np.testing.assert_array_equal(venv.core_state.uav.pos, ref.uav.pos)


def test_saved_model_brings_its_residual(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy, training_args
    from dwenv.sb3 import DownwashVecEnv

    cfg = EnvConfig(**SMALL)
    venv = DownwashVecEnv(cfg, n_envs=1, residual=ResidualSpec("nav", 0.3))
    sb3.PPO("MlpPolicy", venv, n_steps=8, batch_size=32, device="cpu").save(tmp_path / "m.zip")
    (tmp_path / "args.json").write_text(json.dumps(
        {"scenario": "random", "residual_base": "nav", "residual_scale": 0.3}))
    assert training_args(tmp_path / "m.zip")["residual_base"] == "nav"
    pol = SB3Policy(str(tmp_path / "m.zip"))
    assert pol.residual == ResidualSpec("nav", 0.3)
    res = evaluate(pol, cfg, 2, 0, progress=False)
    assert res.aggregates["episodes"] == 2
    with pytest.raises(ValueError, match="residual must match"):
        SB3Policy(pol.model).reset(cfg, engine.reset(cfg, [np.random.default_rng(0)]))


def test_saved_residual_keeps_the_shape_its_planner_was_trained_with():
    pytest.importorskip("stable_baselines3")
    from dwenv.core.observation import obs_dim
    from dwenv.learned import SB3Policy, residual_spec
    from dwenv.shapes import Shape

    spec = residual_spec({"scenario": "paper", "residual_base": "orca", "residual_scale": 0.5,
                          "shape": "sphere", "r_alpha": 0.5, "h_alpha": 1.2})
    assert spec.base_shape == Shape("sphere", 0.5, 1.2)
    with pytest.raises(ValueError, match="ResidualSpec.base_shape"):
        ResidualSpec("orca", 0.5, "sphere")
    # evaluated under a cylinder config, the residual's ORCA still flies the sphere 0.5
    cyl = EnvConfig(**SMALL, shape="cylinder", r_alpha=0.45, h_alpha=1.6)
    sph = EnvConfig(**SMALL, shape="sphere", r_alpha=0.5, h_alpha=1.2)
    assert spec.base_config(sph) is sph
    assert spec.base_config(cyl).interaction == Shape("sphere", 0.5, 1.2)
    learned = evaluate(SB3Policy(ZeroModel(obs_dim(cyl) + 3), residual=spec), cyl, 3, 7,
                       progress=False)
    on_sphere = evaluate(make_policy("orca", rule="paper"), sph, 3, 7, progress=False)
    on_cyl = evaluate(make_policy("orca", rule="paper"), cyl, 3, 7, progress=False)
    assert [r["path_length"] for r in learned.records] == \
        [r["path_length"] for r in on_sphere.records]
    assert [r["path_length"] for r in learned.records] != \
        [r["path_length"] for r in on_cyl.records]


def test_saved_residual_keeps_its_planner_horizon_rule():
    pytest.importorskip("stable_baselines3")
    from dwenv.core.observation import obs_dim
    from dwenv.learned import SB3Policy, residual_spec
    from dwenv.training import TrainArgs

    base = {"scenario": "paper", "residual_base": "orca_jet", "residual_scale": 0.5}
    assert residual_spec(base).rule == "paper"  # saved before the field existed
    spec = residual_spec({**base, "residual_rule": "vehicle"})
    assert spec.rule == "vehicle"
    assert TrainArgs(residual_base="orca_jet", residual_rule="vehicle").residual() == \
        ResidualSpec("orca_jet", 0.5, rule="vehicle")
    with pytest.raises(ValueError, match="residual_rule"):
        TrainArgs(residual_base="orca_jet", residual_rule="fast")
    with pytest.raises(ValueError, match="residual_rule"):
        TrainArgs(residual_rule="fast")  # refused even without a residual
    with pytest.raises(ValueError, match=r"residual_goal_fade = -0.1: must be in \[0, inf\]"):
        TrainArgs(residual_goal_fade=-0.1)
    # a zero residual flies the rule's planner, which differs from the other rule's
    cfg = EnvConfig(**SMALL)
    learned = evaluate(SB3Policy(ZeroModel(obs_dim(cfg) + 3), residual=spec), cfg, 3, 7,
                       progress=False)
    vehicle = evaluate(make_policy("orca_jet", rule="vehicle"), cfg, 3, 7, progress=False)
    paper = evaluate(make_policy("orca_jet", rule="paper"), cfg, 3, 7, progress=False)
    paths = [r["path_length"] for r in learned.records]
    assert paths == [r["path_length"] for r in vehicle.records]
    assert paths != [r["path_length"] for r in paper.records]


def test_goal_fade_hands_the_final_approach_to_the_planner():
    cfg = EnvConfig(**SMALL)
    state = engine.reset(cfg, [np.random.default_rng(3)])
    spec = ResidualSpec("orca_jet", 0.5, goal_fade=0.3)
    assert ResidualSpec("orca_jet", 0.5).weight(state) is None
    w = spec.weight(state)
    np.testing.assert_array_equal(w, np.minimum(1.0, state.dist / 0.3))
    base = np.full((1, 4, 3), 0.2)
    res = np.full((1, 4, 3), 3.0)  # clipped to 1 before it is scaled and faded
    w = np.array([[0.0, 0.5, 1.0, 1.0]])
    out = combine(base, res, 0.5, w)
    np.testing.assert_allclose(out[0, :, 0], [0.2, 0.45, 0.7, 0.7])
    np.testing.assert_array_equal(combine(base, res, 0.5), combine(base, res, 0.5, np.ones((1, 4))))
    for bad in (-0.1, float("nan"), True):
        with pytest.raises(ValueError, match="goal_fade"):
            ResidualSpec("orca", 0.5, goal_fade=bad)


def test_saved_goal_fade_is_flown():
    pytest.importorskip("stable_baselines3")
    from dwenv.core.observation import obs_dim
    from dwenv.learned import SB3Policy, residual_spec
    from dwenv.training import TrainArgs

    base = {"scenario": "paper", "residual_base": "orca", "residual_scale": 0.5}
    assert residual_spec(base).goal_fade == 0.0
    spec = residual_spec({**base, "residual_goal_fade": 0.3})
    assert spec.goal_fade == 0.3
    assert TrainArgs(residual_base="orca", residual_goal_fade=0.3).residual().goal_fade == 0.3

    class Push(ZeroModel):  # a constant full correction along +x
        def predict(self, obs, deterministic=True):
            out = np.zeros((obs.shape[0], 3), dtype=np.float32)
            out[:, 0] = 1.0
            return out, None

    import dataclasses

    cfg = EnvConfig(**SMALL)
    state = engine.reset(cfg, [np.random.default_rng(3)])
    # two UAVs inside the fade (one at its goal), two outside
    state = dataclasses.replace(state, dist=np.array([[0.0, 0.15, 0.6, 2.0]]))
    d = obs_dim(cfg) + 3
    pol = SB3Policy(Push(d), residual=spec)
    pol.reset(cfg, state)
    planner = make_policy("orca", rule="paper")
    planner.reset(cfg, state)
    want = np.clip(planner.act(cfg, state) + [0.5, 0, 0] * np.minimum(
        1.0, state.dist / 0.3)[..., None], -1, 1)
    got = pol.act(cfg, state)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got[0, 0], planner.act(cfg, state)[0, 0])  # at its goal


def test_saved_model_observes_as_it_was_trained():
    pytest.importorskip("stable_baselines3")
    from dwenv.core.observation import obs_dim
    from dwenv.learned import SB3Policy, observation_options

    args = {"scenario": "random", "n_neighbors": 2, "neighbor_metric": "jet", "lr": 1}
    opts = observation_options(args)
    assert opts == {"n_neighbors": 2, "neighbor_metric": "jet"}
    cfg = EnvConfig(**SMALL)  # n_neighbors 6, euclidean
    trained = cfg.replace(**opts)
    model = ZeroModel(obs_dim(trained))
    res = evaluate(SB3Policy(model, observation=opts), cfg, 2, 0, progress=False)
    assert res.aggregates["episodes"] == 2
    state = engine.reset(cfg, [np.random.default_rng(0)])
    np.testing.assert_array_equal(model.seen[0][:4], observe(trained, state).reshape(4, -1))
    with pytest.raises(ValueError, match="only .*n_neighbors"):
        SB3Policy(model, observation={"dt": 0.1})
