"""Curricula: stages of env configs over a run, on a fixed number of SB3 slots."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dwenv.curriculum import build_stages, paper_mix, pick

BASE = {"scenario": "random", "scenario_params": {"n": 4}}
SPEC = [{"until": 1000, "mix": [{"scenario_params": {"n": 2}}]},
        {"mix": [{"scenario_params": {"n": 4}}, {"scenario_params": {"n": 8}},
                 {"scenario": "swap", "scenario_params": {"n": 8}}]}]


def test_stages_lay_each_entry_over_the_runs_config():
    stages = build_stages(SPEC, BASE, {"max_time": 3.0}, slots=16)
    assert [s.until for s in stages] == [1000, float("inf")]
    assert stages[0].mix[0].n_uavs == 2 and stages[0].mix[0].max_time == 3.0
    assert [c.n_uavs for c in stages[1].mix] == [4, 8, 8]
    assert stages[1].mix[2].scenario == "swap"  # with its own parameters only


def test_pick_follows_the_stage_and_is_reproducible():
    stages = build_stages(SPEC, BASE, {}, slots=16)
    assert pick(stages, 999, 0, 3) is stages[0].mix[0]
    draws = [pick(stages, 5000, 7, r) for r in range(60)]
    assert draws == [pick(stages, 5000, 7, r) for r in range(60)]  # a resumed run's draws
    assert {c.n_uavs for c in draws} == {4, 8} and len(set(map(id, draws))) == 3


@pytest.mark.parametrize("spec, message", [
    ({"mix": []}, "must be a list"),
    ([{"mix": [{"scenario_params": {"n": 3}}]}], "does not divide"),
    ([{"until": 10, "mix": [{}]}, {"until": 5, "mix": [{}]}], "until"),
    ([{"mix": [{"shape": "cube"}]}], r"curriculum\[0\].mix\[0\]"),
    ([{"mix": []}], "non-empty"),
    ([{"steps": 3, "mix": [{}]}], "must be a dict with 'mix'"),
])
def test_bad_curricula_name_the_stage(spec, message):
    with pytest.raises(ValueError, match=message):
        build_stages(spec, BASE, {}, slots=16)


def test_paper_mix_keeps_the_papers_spacing():
    (one, half) = paper_mix([20], densities=(1.0, 0.5))
    assert one["scenario_params"]["size"] == [2.0, 2.0, 1.0]
    side = half["scenario_params"]["size"][0]
    assert 20 / (side * side * side / 2) == pytest.approx(0.5 * 20 / 4, rel=1e-3)
    assert one["scenario_params"]["n_hover"] + one["scenario_params"]["n_travel"] == 20


def test_training_follows_the_curriculum(tmp_path):
    pytest.importorskip("stable_baselines3")
    from dwenv.training import main

    spec = [{"until": 256, "mix": [{"scenario_params": {"n": 2}}]},
            {"mix": [{"scenario_params": {"n": 8}}]}]
    out = tmp_path / "run"
    args = ["--scenario", "random", "--scenario-params", '{"n": 4}', "--n-envs", "2",
            "--max-time", "1.0", "--n-steps", "16", "--batch-size", "64", "--n-epochs", "1",
            "--eval-episodes", "1", "--no-progress", "--out", str(out), "--total-steps", "512",
            "--curriculum", json.dumps(spec)]
    assert main(args) == 0
    from stable_baselines3 import PPO

    model = PPO.load(out / "final.zip", device="cpu")
    assert model.num_timesteps >= 512
    saved = json.loads((out / "args.json").read_text())
    assert saved["curriculum"] == spec
    # the held-out evaluation flies the run's own config (4 UAVs)
    rows = (out / "eval.csv").read_text().splitlines()
    assert len(rows) >= 2 and np.isfinite(float(rows[-1].split(",")[1]))


def test_reconfigure_keeps_the_slots():
    pytest.importorskip("stable_baselines3")
    from dwenv.config import EnvConfig
    from dwenv.sb3 import DownwashVecEnv

    venv = DownwashVecEnv(EnvConfig(scenario="random", scenario_params={"n": 4}), n_envs=2)
    venv.reconfigure(EnvConfig(scenario="random", scenario_params={"n": 8}), seed=5)
    obs = venv.reset()
    assert obs.shape == (8, venv.observation_space.shape[0]) and venv.n_copies == 1
    venv.step(np.zeros((8, 3)))
    with pytest.raises(ValueError, match="does not divide"):
        venv.reconfigure(EnvConfig(scenario="random", scenario_params={"n": 3}), seed=0)
    with pytest.raises(ValueError, match="n_neighbors"):
        venv.reconfigure(EnvConfig(scenario="random", scenario_params={"n": 4}, n_neighbors=2),
                         seed=0)


def test_follow_curriculum_switches_the_vecenv_at_rollout_boundaries():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from dwenv.sb3 import DownwashVecEnv
    from dwenv.training import TrainArgs, follow_curriculum

    args = TrainArgs(scenario="random", scenario_params={"n": 4}, n_envs=2, n_steps=16,
                     batch_size=64, curriculum=SPEC, curriculum_block=1)
    stages = args.stages()
    venv = DownwashVecEnv(args.env_config(training=True), n_envs=2)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, device="cpu", seed=0)
    follow_curriculum(model, args, stages)
    assert venv.config is stages[0].mix[0] and venv.n_copies == 4  # 2 UAVs x 4 copies
    assert model._last_obs.shape == (8, venv.observation_space.shape[0])
    model.num_timesteps = 1024  # past the first stage
    seen = set()
    for r in range(8):
        model.num_timesteps = 1024 + 128 * r
        follow_curriculum(model, args, stages)
        seen.add(venv.config.n_uavs)
        assert venv.n_copies * venv.n_uavs == 8
    assert seen == {4, 8}

    # with blocks of 4 rollouts, a draw holds for 4 rollouts (512 agent-steps here)
    blocked = TrainArgs(scenario="random", scenario_params={"n": 4}, n_envs=2, n_steps=16,
                        batch_size=64, curriculum=SPEC, curriculum_block=4)
    held = []
    for r in range(16):
        model.num_timesteps = 1024 + 128 * r
        follow_curriculum(model, blocked, stages)
        held.append(id(venv.config))
    assert all(len(set(held[q:q + 4])) == 1 for q in range(0, 16, 4))
    assert len(set(held)) > 1
