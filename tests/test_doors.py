"""One config, one set of defaults: the same setup gives the same answer through every
door (issue 10, part 1): ``evaluate`` with ``EnvConfig``, the ParallelEnv, the VecEnv
and the CLI.

Issue 10's other reproductions are tested beside the code they concern:
the CLI's reach (``--set``, ``--config``, ``--version``, ``record --policy``, ``table1
--planners orca_jet``) in test_overrides.py and test_train.py; strict JSON, the config
and version in every output, per-episode seeds, and the named errors (scenario_params
keys, a reward dict, ``ppo:nonexist.zip``, ``replay missing.npz``, a reward_fn's shape,
a start below the ground) in test_provenance.py; ``max_cycles_test``, the seeded README
loop and the RL.md quick start in test_env_api.py and test_sb3.py; TorchRL in
test_torchrl.py; the frames and human mode's pacing in test_rendering.py; the
installed wheel in test_packaging.py.
"""

from __future__ import annotations

import json

import dwenv
from dwenv.baselines.orca import OrcaPolicy
from dwenv.cli import main
from dwenv.evaluation import evaluate
from dwenv.policy import run_parallel


def test_orca_cylinder_same_success_through_every_door(tmp_path, capsys):
    cfg = dwenv.EnvConfig(shape="cylinder", r_alpha=0.5)
    assert cfg.arrival_rule == "latched" and cfg.downwash_params.force_model == "jet"
    py = evaluate(OrcaPolicy(), cfg, 4, 0, progress=False)
    env = dwenv.parallel_env(shape="cylinder", r_alpha=0.5)
    via_env = [run_parallel(OrcaPolicy(), env, seed=k)["success"] for k in range(4)]
    assert via_env == [r["success"] for r in py.records]
    assert main(["eval", "--policy", "orca", "--shape", "cylinder", "--r-alpha", "0.5",
                 "--episodes", "4", "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    cli = json.loads((tmp_path / "eval_orca_cylinder.json").read_text())
    assert cli["aggregates"]["success_rate"] == py.aggregates["success_rate"]
    assert cli["config"]["arrival_rule"] == "latched"


def test_figure_titles_state_model_vehicle_and_criterion():
    from dwenv.experiments import fig4, table1
    from dwenv.physics import DownwashParams

    t = fig4.figure_title(fig4.Fig4Config(downwash=DownwashParams.bounded(), vehicle="paper",
                                          arrival_tol=0.2))
    assert "force bounded" in t and "vehicle paper" in t and "within 0.2 m" in t
    cfg = table1.Table1Config(vehicle="crazyflie", arrival_rule="simultaneous")
    c = table1.describe_criterion(cfg)
    assert "vehicle crazyflie" in c and "simultaneous" in c and "within 0.1 m" in c
    assert table1.describe_downwash(cfg) == "on (model jet)"


def test_vecenv_door_flies_the_same_episodes_as_evaluate():
    """DownwashVecEnv from the same EnvConfig: same defaults, same episodes as evaluate."""
    import numpy as np
    import pytest

    pytest.importorskip("stable_baselines3")
    from dwenv.sb3 import DownwashVecEnv

    cfg = dwenv.EnvConfig(scenario="random", scenario_params={"n": 3}, max_time=1.0)
    venv = DownwashVecEnv(cfg, n_envs=2)
    assert venv.config == cfg and venv.config.arrival_rule == "latched"
    assert venv.config.downwash_params.force_model == "jet"
    venv.seed(5)
    venv.reset()
    pol = OrcaPolicy()
    pol.reset(venv.config, venv._state)
    done_stats = {}
    for _ in range(200):
        act = pol.act(venv.config, venv._state)
        _, _, dones, infos = venv.step(act.reshape(-1, 3))
        for k in range(2):
            if dones[3 * k] and k not in done_stats:
                done_stats[k] = infos[3 * k]["episode_stats"]
        if len(done_stats) == 2:
            break
    ref = evaluate(OrcaPolicy(), cfg, 2, 5, progress=False).records
    for k in range(2):
        assert done_stats[k]["success"] == ref[k]["success"]
        np.testing.assert_allclose(done_stats[k]["time"], ref[k]["time"])
