"""DAgger distillation: collection, the actor fit, the resumable job (dwenv.dagger,
dwenv.distillation)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import torch  # noqa: E402

from dwenv import EnvConfig  # noqa: E402
from dwenv.core import engine, observe  # noqa: E402
from dwenv.dagger import (  # noqa: E402
    actor_mean,
    collect,
    contact_weights,
    fit_actor,
    learning_rate_at,
)
from dwenv.distillation import DistillArgs, main, parse_args  # noqa: E402
from dwenv.evaluation import evaluate  # noqa: E402
from dwenv.learned import SB3Policy, observed_neighbors  # noqa: E402
from dwenv.policy import make_policy  # noqa: E402

SWAP = dict(scenario="swap", scenario_params={"n": 4}, max_time=2.0)


def _student(config, arch=(32, 32)):
    from stable_baselines3 import PPO

    from dwenv.sb3 import DownwashVecEnv

    return PPO("MlpPolicy", DownwashVecEnv(config, n_envs=1), seed=0, device="cpu",
               policy_kwargs={"net_arch": list(arch), "log_std_init": -2.0})


def test_collect_labels_the_teachers_own_episodes_with_its_actions():
    config = EnvConfig(**SWAP)
    obs, act, won = collect(make_policy("orca"), None, config, episodes=2, seed=5, beta=1.0,
                            every=1)
    assert won == []  # no episode was flown by a student
    # the same two episodes flown by the teacher alone: one row per UAV and control step
    res = evaluate(make_policy("orca"), config, episodes=2, seed=5, progress=False)
    steps = sum(round(r["time"] / config.dt) for r in res.records)
    assert obs.shape == (steps * 4, observe(config, engine.reset(
        config, [np.random.default_rng(5)])).shape[-1]) and act.shape == (steps * 4, 3)
    state = engine.reset(config, [np.random.default_rng(5)])
    teacher = make_policy("orca")
    teacher.reset(config, state)
    np.testing.assert_array_equal(obs[:4], observe(config, state)[0])
    np.testing.assert_array_equal(act[:4], teacher.act(config, state)[0].astype(np.float32))
    assert np.abs(act).max() <= 1.0
    # every k-th step: a quarter of the rows, give or take an episode's last step
    sparse, _, _ = collect(make_policy("orca"), None, config, episodes=2, seed=5, beta=1.0,
                           every=4)
    assert abs(len(sparse) - len(obs) / 4) <= 8


def test_collect_with_a_student_flies_the_student_and_reports_its_outcomes():
    config = EnvConfig(**SWAP)
    student = SB3Policy(_student(config), action_repeat=1)
    obs, act, won = collect(make_policy("orca"), student, config, episodes=3, seed=1,
                            beta=0.0, every=2)
    assert len(won) == 3 and all(isinstance(w, bool) for w in won)
    # the student's episodes differ from the teacher's: other states
    own, _, _ = collect(make_policy("orca"), None, config, episodes=3, seed=1, beta=1.0,
                        every=2)
    assert obs.shape[1] == own.shape[1] and not np.array_equal(obs[:len(own)], own[:len(obs)])
    with pytest.raises(ValueError, match=r"beta = 1.5: must be in \[0, 1\]"):
        collect(make_policy("orca"), student, config, 1, 0, beta=1.5)


def test_fit_actor_reproduces_its_labels():
    torch.set_num_threads(1)
    config = EnvConfig(**SWAP)
    model = _student(config, arch=(64, 64))
    obs, act, _ = collect(make_policy("nav"), None, config, episodes=4, seed=0, beta=1.0,
                          every=1)
    with torch.no_grad():
        before = float(((actor_mean(model.policy, torch.from_numpy(obs))
                         - torch.from_numpy(act)) ** 2).mean())
    loss = fit_actor(model.policy, obs, act, updates=600, seed=0, batch_size=256)
    assert loss < 0.1 * before
    # SB3Policy flies the fitted mean, clipped to the action box
    got = SB3Policy(model, action_repeat=1)
    state = engine.reset(config, [np.random.default_rng(0)])
    got.reset(config, state)
    np.testing.assert_allclose(got.act(config, state)[0], act[:4], atol=0.15)
    with pytest.raises(ValueError, match="same non-zero length"):
        fit_actor(model.policy, obs[:3], act[:2], 1, 0)


def test_weighted_rows_pull_the_fit_towards_them():
    """fit_actor(weights=...): on identical inputs with labels +0.4 (weight w) and -0.4
    (weight 1) the least-squares mean is the weighted mean 0.4 (w - 1) / (w + 1); and
    contact_weights marks the rows with a valid neighbour within the radius."""
    torch.set_num_threads(1)
    config = EnvConfig(**SWAP, n_neighbors=2)
    model = _student(config, arch=(16,))
    n = 400
    obs = np.zeros((n, 12 + 16), dtype=np.float32)
    act = np.full((n, 3), -0.4, dtype=np.float32)
    act[: n // 2] = 0.4
    near = np.arange(n) < n // 2
    obs[near, 12:15] = [0.1, 0.2, 0.0]  # neighbour 0 at 0.22 m, valid
    obs[near, 19] = 1.0
    obs[~near, 20:23] = [0.3, 0.0, 0.0]  # neighbour 1 at 0.3 m, but not valid
    w = contact_weights(obs, 2, radius=0.25, weight=3.0)
    assert np.array_equal(w, np.where(near, 3.0, 1.0))
    assert np.array_equal(contact_weights(obs, 2, radius=0.2, weight=3.0), np.ones(n))
    same = np.zeros_like(obs)  # the fit sees identical inputs: only the labels differ
    for weights, want in ((None, 0.0), (w, 0.2)):
        fit_actor(model.policy, same, act, updates=400, seed=0, batch_size=256,
                  learning_rate=3e-3, weights=weights)
        with torch.no_grad():
            got = actor_mean(model.policy, torch.from_numpy(same[:1])).numpy()
        np.testing.assert_allclose(got, want, atol=0.05)
    with pytest.raises(ValueError, match="not all 0"):
        fit_actor(model.policy, same, act, 1, 0, weights=np.zeros(n))
    with pytest.raises(ValueError, match=r"expected \(rows, 36\) for 3 neighbours"):
        contact_weights(obs, 3, 0.4, 2.0)
    with pytest.raises(ValueError, match=r"DistillArgs.contact_weight = 0: must be a number"):
        DistillArgs(contact_weight=0)


def test_a_model_flies_under_a_config_that_observes_more_neighbours():
    """n_neighbors is read off the network's input when the model does not say it."""
    assert observed_neighbors(12 + 6 * 8, False) == 6
    assert observed_neighbors(12 + 6 * 8 + 3, True) == 6
    assert observed_neighbors(13, False) is None
    small = EnvConfig(**SWAP, n_neighbors=2)
    policy = SB3Policy(_student(small), action_repeat=1)
    wide = EnvConfig(**SWAP, n_neighbors=3)
    state = engine.reset(wide, [np.random.default_rng(0)])
    policy.reset(wide, state)
    assert policy.act(wide, state).shape == (1, 4, 3)


def _job(out, iterations, **extra):
    student = {"action_repeat": 1, "n_neighbors": 3, **SWAP}
    return ["--teacher", "orca", "--student", json.dumps(student), "--iterations",
            str(iterations), "--episodes", "3", "--updates", "20", "--net-arch", "[16, 16]",
            "--eval-episodes", "2",
            "--out", str(out), "--no-progress", *sum(([k, v] for k, v in extra.items()), [])]


def test_a_resumed_job_ends_where_an_unbroken_one_does(tmp_path):
    torch.set_num_threads(1)
    assert main(_job(tmp_path / "whole", 1)) == 0
    assert main(_job(tmp_path / "whole", 3)) == 0  # a new job in the same folder starts over
    # the same job stopped after two iterations (a kill between them), then resumed
    assert main(_job(tmp_path / "broken", 2)) == 0
    (tmp_path / "broken" / "final.zip").unlink()
    broken = tmp_path / "broken" / "distill.json"
    broken.write_text(broken.read_text().replace('"iterations": 2', '"iterations": 3'))
    assert main(_job(tmp_path / "broken", 3) + ["--resume"]) == 0

    def weights(folder):
        policy = SB3Policy(str(folder / "final.zip"))
        return [p.detach().numpy() for p in policy.model.policy.parameters()]

    for a, b in zip(weights(tmp_path / "whole"), weights(tmp_path / "broken"), strict=True):
        np.testing.assert_array_equal(a, b)
    rows = [(tmp_path / d / "eval.csv").read_text().splitlines() for d in ("whole", "broken")]
    strip = [[",".join(line.split(",")[:-1]) for line in r] for r in rows]  # drop seconds
    assert strip[0] == strip[1] and len(strip[0]) == 4
    # the student is an ordinary trained model: its args say how it observes and acts
    policy = SB3Policy(str(tmp_path / "whole" / "final.zip"))
    assert policy.action_repeat == 1 and policy.observation["n_neighbors"] == 3
    saved = json.loads((tmp_path / "whole" / "args.json").read_text())
    assert saved["net_arch"] == [16, 16]  # the student's layers, not TrainArgs' default
    assert (tmp_path / "whole" / "learning_curve.png").stat().st_size > 0
    # its input scaling came from the first iteration's rows and was saved with it
    from dwenv.extractors import Standardize

    extractor = policy.model.policy.features_extractor
    assert isinstance(extractor, Standardize) and float(extractor.std.min()) > 0


def test_bad_arguments_are_named(tmp_path, capsys):
    with pytest.raises(ValueError, match=r"DistillArgs.betas = \[2\]"):
        DistillArgs(betas=[2])
    with pytest.raises(ValueError, match=r"DistillArgs.betas = \[0.5\]: the first must be 1"):
        DistillArgs(betas=[0.5])
    with pytest.raises(ValueError, match="DistillArgs.activation = 'gelu'"):
        DistillArgs(activation="gelu")
    with pytest.raises(ValueError, match="DistillArgs.iterations = 0"):
        DistillArgs(iterations=0)
    with pytest.raises(ValueError, match=r"DistillArgs.teacher: policy = 'nope': must be one"):
        DistillArgs(teacher="nope")  # before any folder is made or episode flown
    with pytest.raises(ValueError, match=r"unknown TrainArgs field\(s\) \['magic'\]"):
        DistillArgs(student={"magic": 1}).train_args()
    config = tmp_path / "job.json"
    config.write_text('{"nope": 1}')
    with pytest.raises(SystemExit):
        parse_args(["--config", str(config)])
    assert "distill arguments: unknown setting(s) ['nope']" in capsys.readouterr().err


def test_a_mix_flies_each_config_in_turn_and_the_student_observes_as_trained(tmp_path):
    mix = [{"scenario": "random", "scenario_params": {"n": 3, "size": [2.0, 2.0, 1.0]}},
           {"scenario": "random", "scenario_params": {"n": 5, "size": [2.0, 2.0, 1.0]},
            "n_neighbors": 1}]
    configs = DistillArgs(mix=mix, student={"action_repeat": 1, "n_neighbors": 3,
                                            **SWAP}).configs()
    assert [c.n_uavs for c in configs] == [3, 5]
    assert all(not c.terminate_on_collision for c in configs)
    assert main(_job(tmp_path / "mix", 1) + ["--mix", json.dumps(mix)]) == 0
    rows = np.load(tmp_path / "mix" / "data" / "iter_000.npz")["obs"]
    assert rows.shape[1] == 12 + 3 * 8  # the student's 3 neighbours, whatever the mix says


def _student_and_ppo_args(tmp_path, epochs: int):
    """A one-iteration relu student of the 4-UAV swap, and train/ppo.py arguments for
    a short run on its env (one copy: a rollout is 4 UAVs x 16 steps = 64 agent-steps)."""
    torch.set_num_threads(1)
    assert main(_job(tmp_path / "student", 1, **{"--activation": "relu"})) == 0
    common = ["--scenario", "swap", "--scenario-params", '{"n": 4}', "--max-time", "2.0",
              "--n-neighbors", "3", "--n-envs", "1", "--n-steps", "16", "--batch-size",
              "64", "--n-epochs", str(epochs), "--eval-episodes", "1", "--no-progress",
              "--checkpoint-every", "100000", "--eval-every", "100000"]
    return tmp_path / "student" / "final.zip", common


def test_ppo_starts_from_a_distilled_student(tmp_path):
    """train/ppo.py --init-from builds the student's own network (relu layers, its
    input scaling) and starts from its weights exactly; a mismatched observation is
    named."""
    from stable_baselines3 import PPO

    from dwenv.training import main as train_main

    student, common = _student_and_ppo_args(tmp_path, epochs=1)
    # learning rate 0: the weights cannot move, so the run ends with the student's
    assert train_main([*common, "--init-from", str(student), "--learning-rate", "0",
                       "--total-steps", "64", "--out", str(tmp_path / "tuned")]) == 0
    a = PPO.load(student, device="cpu").policy
    b = PPO.load(tmp_path / "tuned" / "final.zip", device="cpu").policy
    assert type(b.features_extractor).__name__ == "Standardize"
    assert isinstance(b.mlp_extractor.policy_net[1], torch.nn.ReLU)
    sa, sb = a.state_dict(), b.state_dict()
    assert sa.keys() == sb.keys() and all((sa[k] == sb[k]).all() for k in sa)
    args = json.loads((tmp_path / "tuned" / "args.json").read_text())
    assert args["net_arch"] == [16, 16] and args["init_from"] == str(student)
    with pytest.raises(SystemExit, match="observes 36 features per UAV, this run 60"):
        train_main([*common, "--n-neighbors", "6", "--init-from", str(student),
                    "--total-steps", "64", "--out", str(tmp_path / "bad")])


def test_a_value_warmup_trains_the_critic_alone_then_the_actor(tmp_path):
    """--value-warmup W: the updates on the first W agent-steps move only the value
    network (a distilled student's critic was never fitted); later ones move both."""
    from stable_baselines3 import PPO

    from dwenv.training import critic_parameters
    from dwenv.training import main as train_main

    student, common = _student_and_ppo_args(tmp_path, epochs=2)
    common += ["--init-from", str(student), "--learning-rate", "1e-3"]
    a = PPO.load(student, device="cpu").policy

    def moved(run):  # (actor parameters changed, critic parameters changed)
        b = PPO.load(tmp_path / run / "final.zip", device="cpu").policy
        critic = critic_parameters(b)
        out = {True: False, False: False}
        for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
            out[id(pb) in critic] |= not torch.equal(pa, pb)
        return out[False], out[True]

    assert train_main([*common, "--value-warmup", "128", "--total-steps", "128",
                       "--out", str(tmp_path / "warm")]) == 0
    assert moved("warm") == (False, True)
    assert train_main([*common, "--value-warmup", "64", "--total-steps", "128",
                       "--out", str(tmp_path / "both")]) == 0
    assert moved("both") == (True, True)
    with pytest.raises(ValueError, match="value_warmup = -1: must be"):
        from dwenv.training import TrainArgs

        TrainArgs(value_warmup=-1)


def test_a_job_starts_from_an_earlier_student(tmp_path):
    """init_from: the student starts as the given model (its layers, its input scaling
    and its weights) and, with betas[0] < 1, flies the first iteration itself."""
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    assert main(_job(tmp_path / "first", 1, **{"--activation": "relu"})) == 0
    first = tmp_path / "first" / "final.zip"
    assert main(_job(tmp_path / "more", 1, **{"--init-from": str(first),
                                              "--betas": "[0.0]"})) == 0
    row = _read_csv_rows(tmp_path / "more" / "eval.csv")[0]
    assert float(row["beta"]) == 0.0 and row["student_collect_success"] != "nan"
    a = PPO.load(first, device="cpu").policy
    b = PPO.load(tmp_path / "more" / "final.zip", device="cpu").policy
    assert isinstance(b.mlp_extractor.policy_net[1], torch.nn.ReLU)
    assert torch.equal(a.features_extractor.mean, b.features_extractor.mean)
    assert not torch.equal(a.action_net.weight, b.action_net.weight)  # refitted
    assert json.loads((tmp_path / "more" / "args.json").read_text())["net_arch"] == [16, 16]
    assert DistillArgs(betas=[0.5], init_from=str(first)).betas == [0.5]
    student = {"action_repeat": 1, "n_neighbors": 5, **SWAP}
    with pytest.raises(SystemExit, match="observes 36 features per UAV, the student's config"):
        main(_job(tmp_path / "bad", 1, **{"--init-from": str(first),
                                          "--student": json.dumps(student)}))


def _read_csv_rows(path):
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_prior_rows_join_every_fit(tmp_path):
    """prior_rows: an earlier job's rows are fitted with this job's own; the eval.csv says
    how many; a folder without rows, or rows of another width, is named."""
    torch.set_num_threads(1)
    assert main(_job(tmp_path / "first", 1, **{"--seed": "1"})) == 0  # other episodes
    first = tmp_path / "first"
    prior = len(np.load(first / "data" / "iter_000.npz")["obs"])
    assert main(_job(tmp_path / "with", 1, **{"--prior-rows": json.dumps([str(first)])})) == 0
    assert main(_job(tmp_path / "without", 1)) == 0
    with_row = _read_csv_rows(tmp_path / "with" / "eval.csv")[0]
    without_row = _read_csv_rows(tmp_path / "without" / "eval.csv")[0]
    assert int(with_row["prior_rows"]) == prior and int(without_row["prior_rows"]) == 0
    assert with_row["rows"] == without_row["rows"]  # the same collection either way
    assert with_row["loss"] != without_row["loss"]  # but another fit: more rows drawn from
    a = SB3Policy(str(tmp_path / "with" / "final.zip")).model.policy.action_net.weight
    b = SB3Policy(str(tmp_path / "without" / "final.zip")).model.policy.action_net.weight
    assert not torch.equal(a, b)
    # an .npz file works as a folder does
    one = str(first / "data" / "iter_000.npz")
    assert main(_job(tmp_path / "file", 1, **{"--prior-rows": json.dumps([one])})) == 0
    c = SB3Policy(str(tmp_path / "file" / "final.zip")).model.policy.action_net.weight
    assert torch.equal(a, c)
    with pytest.raises(SystemExit, match="holds no data/iter_"):
        main(_job(tmp_path / "bad", 1, **{"--prior-rows": json.dumps([str(tmp_path)])}))
    np.savez(tmp_path / "wide.npz", obs=np.zeros((4, 50), np.float32),
             actions=np.zeros((4, 3), np.float32))
    with pytest.raises(SystemExit, match=r"shape \(4, 50\).*observes 36 features"):
        main(_job(tmp_path / "bad", 1, **{"--prior-rows": json.dumps(
            [str(tmp_path / "wide.npz")])}))
    with pytest.raises(ValueError, match=r"DistillArgs.prior_rows = \[3\]"):
        DistillArgs(prior_rows=[3])


def test_updates_per_iteration_and_a_cosine_learning_rate(tmp_path):
    """updates may be a list per iteration (its last value after it); lr_schedule cosine
    lowers the fit's rate from learning_rate towards 0 within each fit."""
    assert learning_rate_at(0, 100, 1e-3, "cosine") == 1e-3
    assert learning_rate_at(50, 100, 1e-3, "cosine") == pytest.approx(5e-4)
    assert learning_rate_at(99, 100, 1e-3, "cosine") == pytest.approx(1e-3 * np.sin(np.pi / 200) ** 2)
    assert learning_rate_at(99, 100, 1e-3, "constant") == 1e-3
    with pytest.raises(ValueError, match="schedule = 'step'"):
        learning_rate_at(0, 10, 1e-3, "step")
    torch.set_num_threads(1)
    assert main(_job(tmp_path / "list", 3, **{"--updates": "[30, 10]",
                                              "--lr-schedule": "cosine"})) == 0
    rows = _read_csv_rows(tmp_path / "list" / "eval.csv")
    assert [int(r["updates"]) for r in rows] == [30, 10, 10]
    # a cosine fit is another fit than a constant one from the same draws
    assert main(_job(tmp_path / "flat", 1, **{"--updates": "30"})) == 0
    flat = _read_csv_rows(tmp_path / "flat" / "eval.csv")[0]
    assert int(flat["updates"]) == 30 and flat["loss"] != rows[0]["loss"]
    with pytest.raises(ValueError, match=r"DistillArgs.updates = \[30, 0\]"):
        DistillArgs(updates=[30, 0])
    with pytest.raises(ValueError, match="DistillArgs.lr_schedule = 'step'"):
        DistillArgs(lr_schedule="step")


def test_neighbor_sets_read_every_slot_alike(tmp_path):
    """extractor sets: the features do not depend on the order of the neighbour slots,
    nor on what an invalid slot holds; a sets student is saved and flown as any model."""
    import gymnasium as gym

    from dwenv.extractors import NeighborSets

    torch.manual_seed(0)
    space = gym.spaces.Box(-np.inf, np.inf, (12 + 3 * 8,), np.float32)
    net = NeighborSets(space, n_neighbors=3, width=8)
    obs = torch.randn(5, 12 + 24)
    slots = obs[:, 12:].reshape(5, 3, 8)
    slots[..., 7] = torch.tensor([1.0, 1.0, 0.0])  # the third slot is empty
    obs = torch.cat([obs[:, :12], slots.reshape(5, 24)], dim=1)
    perm = torch.cat([obs[:, :12], slots[:, [1, 0, 2]].reshape(5, 24)], dim=1)
    junk = obs.clone()
    junk[:, 12 + 16:12 + 23] = 99.0  # the empty slot's features, not its flag
    f = net(obs)
    assert f.shape == (5, 12 + 16)
    torch.testing.assert_close(net(perm), f)
    torch.testing.assert_close(net(junk), f)
    assert not torch.equal(net(obs * 1.1), f)
    with pytest.raises(ValueError, match="an observation of 36 features is not 12 own"):
        NeighborSets(space, n_neighbors=2)
    torch.set_num_threads(1)
    assert main(_job(tmp_path / "sets", 1, **{"--extractor": "sets", "--set-width": "8"})) == 0
    policy = SB3Policy(str(tmp_path / "sets" / "final.zip"))
    extractor = policy.model.policy.features_extractor
    assert isinstance(extractor, NeighborSets) and float(extractor.std.min()) > 0
    config = EnvConfig(**SWAP, n_neighbors=3)
    state = engine.reset(config, [np.random.default_rng(0)])
    policy.reset(config, state)
    assert np.isfinite(policy.act(config, state)).all()
    with pytest.raises(ValueError, match="DistillArgs.extractor = 'gnn'"):
        DistillArgs(extractor="gnn")


def test_an_offline_fit_flies_nothing(tmp_path):
    """episodes 0: each iteration refits the prior rows only."""
    torch.set_num_threads(1)
    assert main(_job(tmp_path / "first", 1)) == 0
    assert main(_job(tmp_path / "offline", 1, **{
        "--episodes": "0", "--prior-rows": json.dumps([str(tmp_path / "first")])})) == 0
    row = _read_csv_rows(tmp_path / "offline" / "eval.csv")[0]
    assert row["rows"] == "0" and row["student_collect_success"] == "nan"
    assert int(row["prior_rows"]) == len(np.load(tmp_path / "first" / "data" /
                                                 "iter_000.npz")["obs"])
    assert len(np.load(tmp_path / "offline" / "data" / "iter_000.npz")["obs"]) == 0
    with pytest.raises(ValueError, match="episodes = 0 needs prior_rows"):
        DistillArgs(episodes=0)
