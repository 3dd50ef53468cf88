"""train/ppo.py end to end: checkpoints, held-out evaluation, and resume after a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "train" / "ppo.py"
ARGS = ["--scenario", "random", "--scenario-params", '{"n": 3}', "--n-envs", "2",
        "--max-time", "1.0", "--n-steps", "32", "--batch-size", "96", "--n-epochs", "1",
        "--eval-episodes", "2", "--no-progress"]


def run(out, total, extra=(), timeout=240):
    cmd = [sys.executable, str(SCRIPT), *ARGS, "--out", str(out), "--total-steps", str(total),
           *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=True)


def test_train_writes_checkpoints_and_learning_curve(tmp_path):
    run(tmp_path, 2000, ["--checkpoint-every", "640", "--eval-every", "1280"])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["num_timesteps"] >= 2000
    assert (tmp_path / "final.zip").exists() and (tmp_path / "latest.zip").exists()
    assert len(list((tmp_path / "checkpoints").glob("step_*.zip"))) >= 3
    rows = (tmp_path / "eval.csv").read_text().splitlines()
    assert rows[0].startswith("step,success_rate") and len(rows) >= 3
    assert (tmp_path / "learning_curve.png").stat().st_size > 5_000
    saved = json.loads((tmp_path / "args.json").read_text())
    assert saved["scenario"] == "random" and saved["scenario_params"] == {"n": 3}


def test_resume_after_a_kill_keeps_the_step_count(tmp_path):
    cmd = [sys.executable, str(SCRIPT), *ARGS, "--out", str(tmp_path), "--total-steps",
           "200000", "--checkpoint-every", "640", "--eval-every", "1000000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    latest = tmp_path / "latest.json"
    deadline = time.time() + 180
    while time.time() < deadline:
        if latest.exists() and json.loads(latest.read_text())["num_timesteps"] >= 1280:
            break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    killed_at = json.loads(latest.read_text())["num_timesteps"]
    assert 1280 <= killed_at < 200000
    out = run(tmp_path, killed_at + 1500, ["--resume", "--checkpoint-every", "640",
                                            "--eval-every", "1000000"])
    assert f"resuming at step {killed_at}" in out.stdout
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert killed_at + 1500 <= summary["num_timesteps"] < killed_at + 1500 + 640


def test_residual_run_and_init_from(tmp_path):
    """A residual run saves what evaluation needs; --init-from copies its weights."""
    from stable_baselines3 import PPO

    from dwenv.learned import SB3Policy
    from dwenv.residual import ResidualSpec
    from dwenv.shapes import Shape

    a, b = tmp_path / "a", tmp_path / "b"
    res = ["--residual-base", "orca", "--residual-scale", "0.4", "--log-std-init", "-1.5"]
    run(a, 600, [*res, "--checkpoint-every", "100000", "--eval-every", "100000"])
    pol = SB3Policy(str(a / "final.zip"))
    # the residual's planner keeps the training shape, the model its observation settings
    assert pol.residual == ResidualSpec("orca", 0.4, Shape("sphere", 0.45, 1.2))
    assert pol.observation == {"n_neighbors": 6, "neighbor_metric": "euclidean"}
    # learning rate 0: the weights cannot move, so b ends with a's weights exactly
    out = run(b, 600, [*res, "--init-from", str(a / "final.zip"), "--learning-rate", "0",
                       "--checkpoint-every", "100000", "--eval-every", "100000"])
    assert "initial weights from" in out.stdout
    pa = PPO.load(a / "final.zip", device="cpu").policy.state_dict()
    pb = PPO.load(b / "final.zip", device="cpu").policy.state_dict()
    assert pa.keys() == pb.keys() and all((pa[k] == pb[k]).all() for k in pa)


def _ppo_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("dwenv_train_ppo", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up while being built
    spec.loader.exec_module(mod)
    return mod


def test_resume_without_flags_takes_the_runs_own_settings(tmp_path):
    ppo = _ppo_module()
    saved = ppo.TrainArgs(scenario="random", n_envs=3, reward={"collision": -7.0},
                          out=str(tmp_path))
    (tmp_path / "args.json").write_text(json.dumps(__import__("dataclasses").asdict(saved)))
    args = ppo.parse_args(["--out", str(tmp_path), "--resume", "--total-steps", "999"])
    assert args.scenario == "random" and args.n_envs == 3
    assert args.reward == {"collision": -7.0} and args.resume and args.total_steps == 999


def test_training_episodes_end_at_the_first_collision_by_default(tmp_path):
    """The harness trains with terminate_on_collision (docs/RL.md: off, the 4-UAV crossing
    was not learned); a run saved with it off resumes with it off."""
    ppo = _ppo_module()
    assert ppo.TrainArgs().env_config(training=True).terminate_on_collision is True
    saved = ppo.TrainArgs(scenario="random", terminate_on_collision=False, out=str(tmp_path))
    (tmp_path / "args.json").write_text(json.dumps(__import__("dataclasses").asdict(saved)))
    args = ppo.parse_args(["--out", str(tmp_path), "--resume"])
    assert args.env_config(training=True).terminate_on_collision is False
    assert args.env_config().terminate_on_collision is True  # held-out evaluations


def test_bad_training_settings_name_the_value_and_range(capsys):
    ppo = _ppo_module()
    for argv, text in ((["--gamma", "1.5"], "TrainArgs.gamma = 1.5: must be in (0, 1]"),
                       (["--n-envs", "0"], "TrainArgs.n_envs = 0: must be an integer >= 1"),
                       (["--clip-range", "0"], "TrainArgs.clip_range = 0.0: must be in (0, 1]"),
                       (["--net-arch", "[64,x]"], "argument --net-arch: invalid JSON value"),
                       (["--init-from", "/nonexistent.zip"],
                        "TrainArgs.init_from: model = '/nonexistent.zip': no such file")):
        with pytest.raises(SystemExit) as exc:
            ppo.parse_args(argv)
        assert exc.value.code == 2 and text in capsys.readouterr().err


def test_dwenv_train_is_the_same_harness(tmp_path, capsys):
    from dwenv.cli import main

    assert main(["train", *ARGS, "--out", str(tmp_path), "--total-steps", "200"]) == 0
    out = capsys.readouterr().out
    summary = json.loads(out.strip().splitlines()[-1], parse_constant=lambda c: 1 / 0)
    assert summary["num_timesteps"] >= 200
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["dwenv_version"] and config["config"]["scenario"] == "random"
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    assert "usage: dwenv train" in capsys.readouterr().out


def test_train_reaches_the_whole_envconfig(tmp_path):
    """--set and a TOML --config's [env] table reach any EnvConfig field, nested ones too."""
    cfg = tmp_path / "run.toml"
    cfg.write_text('n_envs = 2\n[env]\nvehicle = "crazyflie"\n'
                   '[env.downwash_params]\nforce_model = "gpd"\n')
    out = tmp_path / "run"
    cmd = [sys.executable, str(SCRIPT), "--config", str(cfg), *ARGS, "--out", str(out),
           "--total-steps", "200", "--set", "quad.att_omega=40", "--set", "body_height=0.06",
           "--checkpoint-every", "100000", "--eval-every", "100000"]
    subprocess.run(cmd, capture_output=True, text=True, timeout=240, check=True)
    flown = json.loads((out / "config.json").read_text())["config"]
    assert flown["vehicle"] == "crazyflie"
    assert flown["downwash_params"]["force_model"] == "gpd"
    assert flown["quad"]["att_omega"] == 40 and flown["body_height"] == 0.06
    assert flown["terminate_on_collision"] is True  # held-out evaluations end at a collision
    saved = json.loads((out / "args.json").read_text())
    assert saved["env"] == {"vehicle": "crazyflie", "downwash_params": {"force_model": "gpd"},
                            "quad": {"att_omega": 40}, "body_height": 0.06}


@pytest.mark.parametrize("flag, message", [
    (["--set", "n_uavs=5"], "unknown EnvConfig field(s) ['n_uavs']; allowed:"),
    (["--set", "downwash_params.force_model=nope"], "force_model"),
    (["--set", "novalue"], "expected KEY=VALUE"),
])
def test_train_refuses_a_bad_override_before_any_work(tmp_path, flag, message):
    cmd = [sys.executable, str(SCRIPT), *ARGS, "--out", str(tmp_path / "x"), *flag]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and message in res.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("path", sorted((ROOT / "train" / "configs").glob("*.json")),
                         ids=lambda p: p.name)
def test_shipped_training_configs_parse_and_build_their_curricula(path):
    from dwenv.training import parse_args

    args = parse_args(["--config", str(path)])
    assert args.env_config(training=True).n_uavs == 20  # the paper scenario's slots
    stages = args.stages()
    assert stages and all(s.mix for s in stages)
    if args.respawn_collided:
        assert args.env_config(training=True).terminate_on_collision is False
    if args.init_from:
        assert (ROOT / args.init_from).is_file()
