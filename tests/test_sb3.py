"""The batched SB3 VecEnv: contract, auto-reset, seeding, equivalence, a PPO smoke run."""

from __future__ import annotations

import numpy as np
import pytest

sb3 = pytest.importorskip("stable_baselines3")

import dwenv  # noqa: E402
from dwenv.core import engine, observe  # noqa: E402
from dwenv.sb3 import DownwashVecEnv, replace_episodes  # noqa: E402

SMALL = dict(scenario="random", scenario_params=dict(n=3, size=(2.0, 2.0, 1.0)), max_time=0.3)


def test_shapes_and_slots():
    venv = DownwashVecEnv(n_envs=4, **SMALL)
    venv.seed(0)
    obs = venv.reset()
    assert venv.num_envs == 12 and obs.shape == (12, 60) and obs.dtype == np.float32
    obs, rew, done, infos = venv.step(np.zeros((12, 3)))
    assert rew.shape == (12,) and done.shape == (12,) and len(infos) == 12


def test_auto_reset_and_terminal_observation():
    venv = DownwashVecEnv(n_envs=2, **SMALL)
    venv.seed(5)
    venv.reset()
    ep_rewards = np.zeros(6)
    steps, done = 0, np.zeros(6, bool)
    while not done.any() and steps < 100:
        obs, rew, done, infos = venv.step(np.full((6, 3), 0.2))
        ep_rewards += rew
        steps += 1
    assert done.all() and steps == 30  # the 0.3 s limit ends both copies together
    for k, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["episode"]["l"] == 30
        assert info["episode"]["r"] == pytest.approx(ep_rewards[k], rel=1e-5)
        assert info["terminal_observation"].shape == (60,)
        assert not np.array_equal(info["terminal_observation"], obs[k])
    # the returned observation is the first of each copy's next episode, drawn from the
    # copy's own generator after its first episode
    rngs = [np.random.default_rng(5), np.random.default_rng(6)]
    engine.reset(venv.config, rngs)
    second = engine.reset(venv.config, rngs)
    np.testing.assert_array_equal(obs.reshape(2, 3, -1), observe(venv.config, second))
    assert (venv.core_state.steps == 0).all()


def test_seeding_matches_the_parallel_env_and_is_repeatable():
    def first_obs(seed):
        venv = DownwashVecEnv(n_envs=3, **SMALL)
        venv.seed(seed)
        return venv.reset()

    a, b = first_obs(7), first_obs(7)
    assert np.array_equal(a, b)
    env = dwenv.parallel_env(**SMALL)
    obs, _ = env.reset(seed=7 + 2)  # copy 2 of seed 7
    np.testing.assert_array_equal(a.reshape(3, 3, -1)[2], np.stack(list(obs.values())))


def test_whole_run_determinism():
    def run():
        venv = DownwashVecEnv(n_envs=2, **dict(SMALL, max_time=0.2))
        venv.seed(1)
        venv.reset()
        rng = np.random.default_rng(0)
        out = []
        for _ in range(50):  # crosses two automatic resets
            obs, rew, _, _ = venv.step(rng.uniform(-1, 1, (6, 3)))
            out.append(obs.copy())
        return np.stack(out)

    assert np.array_equal(run(), run())


def test_bad_actions():
    venv = DownwashVecEnv(n_envs=1, **SMALL)
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step(np.zeros((3, 3)))
    venv.reset()
    with pytest.raises(ValueError, match=r"actions have shape \(2, 3\): expected \(3, 3\)"):
        venv.step(np.zeros((2, 3)))
    act = np.zeros((3, 3))
    act[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"action of slot 1 = \[0.0, 0.0, nan\]"):
        venv.step(act)


def test_replace_episodes():
    cfg = dwenv.EnvConfig(**SMALL)
    s = engine.reset(cfg, [np.random.default_rng(k) for k in range(3)])
    s, _, _ = engine.step(cfg, s, np.full((3, 3, 3), 0.5))
    fresh = engine.reset(cfg, [np.random.default_rng(9)])
    out = replace_episodes(s, fresh, np.array([1]))
    assert np.array_equal(out.uav.pos[1], fresh.uav.pos[0])
    assert np.array_equal(out.uav.pos[0], s.uav.pos[0]) and out.steps.tolist() == [1, 0, 1]
    assert np.array_equal(out.stats.path_length[1], fresh.stats.path_length[0])


def test_ppo_learns_through_it():
    import torch

    torch.set_num_threads(1)
    venv = DownwashVecEnv(n_envs=2, **dict(SMALL, max_time=1.0))
    venv.seed(0)
    model = sb3.PPO("MlpPolicy", venv, n_steps=32, batch_size=96, n_epochs=1, seed=0, verbose=0)
    model.learn(400)
    assert model.num_timesteps >= 400
    act, _ = model.predict(venv.reset(), deterministic=True)
    assert act.shape == (6, 3)


def test_supersuit_route_trains():
    ss = pytest.importorskip("supersuit")
    import torch

    torch.set_num_threads(1)
    env = dwenv.parallel_env(**dict(SMALL, max_time=0.5))
    from stable_baselines3.common.vec_env import VecMonitor

    venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 2, num_cpus=0,
                                 base_class="stable_baselines3")
    assert venv.num_envs == 6
    venv = VecMonitor(venv)  # SuperSuit adds no Monitor-style episode info
    # SuperSuit's ConcatVecEnv has no seed(): give PPO no seed
    model = sb3.PPO("MlpPolicy", venv, n_steps=32, batch_size=96, n_epochs=1, verbose=0)
    model.learn(400)
    assert model.num_timesteps >= 400 and len(model.ep_info_buffer) > 0
    assert {"r", "l"} <= set(model.ep_info_buffer[0])


def test_learned_policy_through_the_evaluator():
    import torch

    from dwenv.evaluation import evaluate
    from dwenv.learned import SB3Policy

    torch.set_num_threads(1)
    venv = DownwashVecEnv(n_envs=1, **SMALL)
    model = sb3.PPO("MlpPolicy", venv, n_steps=32, batch_size=96, n_epochs=1, seed=0)
    res = evaluate(SB3Policy(model), venv.config, episodes=2, progress=False)
    assert res.aggregates["episodes"] == 2
    # a config observing other neighbours: the model reads its own count off its input
    other = venv.config.replace(n_neighbors=2)
    SB3Policy(model).reset(other, engine.reset(other, [np.random.default_rng(0)]))
    with pytest.raises(ValueError, match="n_neighbors and the residual must match"):
        SB3Policy(model, observation={"n_neighbors": 2}).reset(
            other, engine.reset(other, [np.random.default_rng(0)]))


def test_a_rows_action_does_not_depend_on_the_rows_beside_it():
    """BLAS picks its kernel by the matrix's size; the network runs on fixed-size blocks,
    so a row's action is the same bits alone or among hundreds, and a block's actions are
    what ``model.predict`` gives for it (the same conversion and clipping)."""
    from dwenv.learned import ROW_BLOCK, SB3Policy, predict_rows

    for name in ("distilled_sets", "residual_orca_jet_fade"):  # a sets and a flat network
        model = SB3Policy(name).model
        width = model.observation_space.shape[0]
        rows = np.random.default_rng(0).normal(size=(2 * ROW_BLOCK + 40, width))
        rows = rows.astype(np.float32)
        every = predict_rows(model, rows)
        assert every.shape == (len(rows), 3) and np.isfinite(every).all()
        for lo, m in ((0, 1), (7, 3), (0, 20), (100, 300), (2 * ROW_BLOCK, 40)):
            np.testing.assert_array_equal(predict_rows(model, rows[lo:lo + m]),
                                          every[lo:lo + m])
        block, _ = model.predict(rows[:ROW_BLOCK], deterministic=True)
        np.testing.assert_array_equal(every[:ROW_BLOCK], block)
        assert predict_rows(model, rows[:0]).shape == (0, 3)


def test_rl_md_quick_start_runs_as_written():
    pytest.importorskip("stable_baselines3")
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "RL.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    scope: dict = {}
    exec(compile(code, "RL.md quick start", "exec"), scope)  # noqa: S102
    assert scope["model"].num_timesteps == 5_120


def test_learned_policies_leave_the_batch_as_episodes_finish_and_change_nothing(whole_batch):
    """A learned policy compacts (its held actions and its planners' memory follow the
    episodes that go on), so the evaluator drops finished episodes; every record is the
    whole batch's, bit for bit. A residual, a handover and a model that holds its action
    for 5 control steps."""
    from dwenv.evaluation import evaluate
    from dwenv.learned import SB3Policy
    from dwenv.provenance import dumps

    cfg = dwenv.EnvConfig(scenario="paper", max_time=6.0, scenario_params={
        "n_hover": 5, "n_travel": 5, "size": [1.5874, 1.5874, 0.7937]})  # N = 10
    for name in ("distilled_sets_handover", "residual_orca_jet_fade", "ppo_paper4"):
        a = evaluate(SB3Policy(name), cfg, 6, 300000, batch_size=6, progress=False)
        b = evaluate(whole_batch(SB3Policy(name)), cfg, 6, 300000, batch_size=6,
                     progress=False)
        assert dumps(a.records) == dumps(b.records), name
        assert len({r["time"] for r in a.records}) > 1, name  # they ended at different times


def test_an_episode_flown_alone_through_the_parallel_env_repeats_its_batch_record():
    """`dwenv record --seed` re-flies one episode of an evaluation: through the
    ParallelEnv (batch size 1) a learned policy's episode gives the statistics it had in
    a batch whose other episodes ended earlier or later, bit for bit."""
    from dwenv.evaluation import evaluate
    from dwenv.learned import SB3Policy
    from dwenv.policy import run_parallel

    cfg = dwenv.EnvConfig(scenario="paper", max_time=4.0,
                          scenario_params={"n_hover": 3, "n_travel": 3})
    batch = evaluate(SB3Policy("distilled_sets_handover"), cfg, 4, 300000, batch_size=4,
                     progress=False).records
    assert len({r["time"] for r in batch}) > 1  # the batch shrank while it flew
    for k in (0, 3):
        alone = run_parallel(SB3Policy("distilled_sets_handover"),
                             dwenv.DownwashParallelEnv(cfg), seed=300000 + k)
        shared = sorted(set(alone) & set(batch[k]))
        assert len(shared) >= 10 and "path_length" in shared
        assert {key: alone[key] for key in shared} == {key: batch[k][key] for key in shared}


def test_set_options_gives_the_next_reset_a_scene_per_copy():
    """SB3's set_options: a dict gives every copy that scene at the next reset only; a
    list, one dict a slot, gives each copy its own (the N slots of a copy one scene);
    copies given nothing draw as they would; slots of one copy that disagree are refused."""
    venv = DownwashVecEnv(n_envs=3, scenario="swap", scenario_params={"n": 4})
    start = np.array([[0, 0, 1], [1, 0, 1], [2, 0, 1], [3, 0, 1.0]])
    venv.seed(7)
    venv.reset()
    drawn, drawn_goal = venv.core_state.start.copy(), venv.core_state.goal.copy()
    venv.seed(7)
    venv.set_options({"start": start})
    venv.reset()
    s = venv.core_state
    assert (s.start == start).all() and np.array_equal(s.goal, drawn_goal)
    venv.reset()  # the options were for that reset only
    assert not (venv.core_state.start == start).all()
    # one scene for copy 1's four slots; copies 0 and 2 draw as they would
    opts = [{}] * 4 + [{"start": start + [0, 5, 0]}] * 4 + [{}] * 4
    venv.seed(7)
    venv.set_options(opts)
    venv.reset()
    s = venv.core_state
    assert np.array_equal(s.start[1], start + [0, 5, 0])
    assert np.array_equal(s.start[0], drawn[0]) and np.array_equal(s.start[2], drawn[2])
    venv.set_options([{}] * 4 + [{"start": start}, {"start": start + 1}] + [{}] * 6)
    with pytest.raises(ValueError, match=r"options of slot 5 differ from those of slot 4: "
                                         r"the 4 slots of copy 1"):
        venv.reset()
