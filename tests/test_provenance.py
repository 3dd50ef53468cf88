"""Outputs keep their provenance and bad input is named (issue 10, parts 3 and 4)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from dwenv import EnvConfig, __version__
from dwenv.cli import main
from dwenv.core import engine
from dwenv.provenance import config_hash, dumps, to_jsonable


def strict_load(path):
    def refuse(name):
        raise ValueError(f"{path}: non-strict JSON constant {name}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_to_jsonable_is_strict():
    data = to_jsonable({"a": math.nan, "b": [np.float64(1.5), np.inf], "c": np.int64(3),
                        "d": np.array([1.0, np.nan])})
    assert data == {"a": None, "b": [1.5, None], "c": 3, "d": [1.0, None]}
    json.loads(dumps(EnvConfig()), parse_constant=lambda c: 1 / 0)
    assert config_hash(EnvConfig()) == config_hash(EnvConfig())
    assert config_hash(EnvConfig()) != config_hash(EnvConfig(r_alpha=0.5))


def test_eval_outputs_are_strict_carry_config_and_episode_seeds(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    # no --out: the folder is named from the command, the policy and a config hash
    args = ["eval", "--policy", "flocking", "--episodes", "3", "--seed", "40", "--max-time",
            "1"]
    assert main(args) == 0
    assert main(args + ["--r-alpha", "0.5"]) == 0
    folders = sorted(p.name for p in (tmp_path / "results").iterdir())
    assert len(folders) == 2 and all(f.startswith("eval_flocking_") for f in folders)
    capsys.readouterr()
    folder = tmp_path / "results" / folders[0]
    data = strict_load(folder / "eval_flocking_sphere.json")
    assert data["dwenv_version"] == __version__
    assert data["config"]["downwash_params"]["force_model"] == "jet"
    assert "func" not in data["argv"]
    assert data["aggregates"]["transition_time_mean"] is None  # no success in 1 s: null
    rows = list(csv.DictReader(
        (folder / "eval_flocking_sphere_episodes.csv").read_text().splitlines()))
    assert [int(r["seed"]) for r in rows] == [40, 41, 42]
    assert {int(r["base_seed"]) for r in rows} == {40}


def test_every_command_json_is_strict(tmp_path):
    assert main(["table1", "--episodes", "1", "--planners", "orca", "--out",
                 str(tmp_path / "t")]) == 0
    assert main(["fig4", "--duration", "2", "--no-plot", "--out", str(tmp_path / "f")]) == 0
    assert main(["compare", "--policy", "orca", "--against", "flocking", "--episodes", "2",
                 "--max-time", "1", "--out", str(tmp_path / "c")]) == 0
    files = list(tmp_path.rglob("*.json"))
    assert len(files) >= 5
    for f in files:
        assert "dwenv_version" in strict_load(f), f


def test_one_episode_of_an_eval_is_reflown_by_record(tmp_path, capsys):
    assert main(["eval", "--policy", "orca", "--scenario", "swap", "--episodes", "3", "--seed",
                 "7", "--max-time", "6", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader(
        (tmp_path / "eval_orca_sphere_episodes.csv").read_text().splitlines()))
    capsys.readouterr()
    row = rows[2]
    assert main(["record", "--policy", "orca", "--scenario", "swap", "--seed", row["seed"],
                 "--max-time", "6", "--out", str(tmp_path / "e.npz")]) == 0
    out = capsys.readouterr().out
    assert f"success {row['success']}" in out


@pytest.mark.parametrize("argv, message", [
    (["eval", "--policy", "ppo:nonexist.zip", "--episodes", "1"],
     "model = 'nonexist.zip': no such file"),
    (["replay", "missing.npz"], "file = 'missing.npz': no such file"),
])
def test_cli_errors_are_named_not_tracebacks(tmp_path, capsys, argv, message):
    pytest.importorskip("stable_baselines3")
    assert main(argv + (["--out", str(tmp_path)] if argv[0] == "eval" else [])) == 2
    assert message in capsys.readouterr().err


def test_a_run_folder_given_as_a_model_says_which_file_to_give(tmp_path):
    from dwenv.models import resolve

    (tmp_path / "run").mkdir()
    with pytest.raises(ValueError, match=r"is a folder; give the \.zip of a saved SB3 PPO"):
        resolve(tmp_path / "run")
    (tmp_path / "run" / "final.zip").write_bytes(b"")
    with pytest.raises(ValueError, match=r"is a folder; give one of its \['final\.zip'\]"):
        resolve(tmp_path / "run")
    assert resolve(tmp_path / "run" / "final") == tmp_path / "run" / "final.zip"


def test_reward_fn_shape_and_start_below_ground_are_refused():
    cfg = EnvConfig(scenario="swap", scenario_params={"n": 2})
    state = engine.reset(cfg, [np.random.default_rng(0)])
    with pytest.raises(ValueError, match=r"reward_fn returned shape \(1,\): expected \(1, 2\)"):
        engine.step(cfg, state, np.zeros((1, 2, 3)),
                    reward_fn=lambda c, p, s, a, e: np.zeros(1))
    with pytest.raises(ValueError, match=r"start\[1\] = \[0.0, 0.0, -0.5\]: z must be >= 0"):
        EnvConfig(start=[[0, 0, 1], [0, 0, -0.5]], goal=[[1, 0, 1], [1, 0, 1]])


def test_dwenv_models_lists_every_committed_model_with_its_layers(capsys):
    from dwenv.models import available, catalogue

    entries = {e["name"]: e for e in catalogue()}
    assert sorted(entries) == available()
    a = entries["distilled_sets_shield_comp_yield_lead_brake"]  # model (a)
    assert a["weights"] == "distilled_sets" and a["layers"] == [
        "handover", "shield", "compensation", "goal_yield", "braking"]
    assert entries["residual_orca_jet_fade"]["layers"] == ["residual on orca_jet"]
    assert entries["ppo_paper4"]["action_repeat"] == 5 and entries["ppo_paper4"]["layers"] == []
    capped = entries["distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped"]
    assert capped["altitude_cap"] == 4.0 and a["altitude_cap"] is None
    assert capped["goal_cap"] is None and entries[
        "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal"]["goal_cap"] == 6.0
    governed = entries["distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal_governed"]
    assert governed["layers"] == ["handover", "shield", "compensation", "goal_yield", "braking",
                                  "governor"] and governed["goal_cap"] == 6.0
    floor = entries["distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal_governed"
                    "_floor"]
    assert floor["layers"] == [*governed["layers"], "ground_barrier"]
    assert 0 < a["size_mb"] < 5  # the limit on a committed model
    assert main(["models", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == list(entries.values())
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "| distilled_sets_shield_comp_yield_lead_brake | distilled_sets | 1.19 |" in out
    assert "braking, altitude read up to 4 m | 10 |" in out
    assert "braking, altitude read up to 4 m, goal distance read up to 6 m | 10 |" in out
    assert "braking, governor, altitude read up to 4 m, goal distance read up to 6 m | 10 |" in out
    assert ("braking, governor, ground_barrier, altitude read up to 4 m, goal distance read up "
            "to 6 m | 10 |") in out
