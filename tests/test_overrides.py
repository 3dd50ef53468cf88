"""One configuration surface: --set / --config reach every EnvConfig field (issue 10)."""

from __future__ import annotations

import json

import pytest

from dwenv import EnvConfig, __version__
from dwenv.cli import main
from dwenv.overrides import build_config, load_config_file, parse_sets
from dwenv.physics import DownwashParams


def test_parse_sets_nested_and_typed():
    got = parse_sets(["scenario_params.n_hover=5", "downwash_params.force_model=gpd",
                      "quad.att_omega=40", "downwash=false", "reward.collision=-20"])
    assert got == {"scenario_params": {"n_hover": 5}, "downwash_params": {"force_model": "gpd"},
                   "quad": {"att_omega": 40}, "downwash": False, "reward": {"collision": -20}}
    with pytest.raises(ValueError, match=r"--set 'n_hover': expected KEY=VALUE"):
        parse_sets(["n_hover"])
    with pytest.raises(ValueError, match=r"--policy-set 'n_hover': expected KEY=VALUE"):
        parse_sets(["n_hover"], "--policy-set")
    with pytest.raises(ValueError, match=r"--set 'quad.x=1': 'quad' already has the value 2"):
        parse_sets(["quad=2", "quad.x=1"])


def test_build_config_equals_the_python_door():
    over = parse_sets(["scenario=swap", "scenario_params.n=6", "vehicle=crazyflie",
                       "downwash_params.force_model=omnidrones", "quad.att_omega=30",
                       "reward.collision=-20"])
    got = build_config({}, over)
    want = EnvConfig(scenario="swap", scenario_params={"n": 6}, vehicle="crazyflie",
                     downwash_params=DownwashParams.for_vehicle("crazyflie",
                                                                force_model="omnidrones"),
                     quad={"att_omega": 30}, reward={"collision": -20})
    assert got.downwash_params == want.downwash_params and got.quad == want.quad
    assert got.reward == want.reward and got.n_uavs == 6 and got.quad.att_omega == 30


@pytest.mark.parametrize("kwargs, match", [
    (dict(reward={"colision": -1}), r"EnvConfig.reward: unknown field\(s\) \['colision'\]; "
                                    r"allowed: \['arrival'"),
    (dict(quad={"omega": 3}), r"EnvConfig.quad: unknown field\(s\) \['omega'\]"),
    (dict(scenario_params={"n_uavs": 5}), r"scenario_params for 'paper': unknown key\(s\) "
                                          r"\['n_uavs'\]; allowed: \['altitude'"),
])
def test_unknown_keys_list_the_allowed_ones(kwargs, match):
    with pytest.raises(ValueError, match=match):
        EnvConfig(**kwargs)


def test_config_files_toml_and_json(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text('scenario = "swap"\n[scenario_params]\nn = 5\n[downwash_params]\n'
                    'force_model = "gpd"\n')
    js = tmp_path / "c.json"
    js.write_text(json.dumps({"scenario": "swap", "scenario_params": {"n": 5},
                              "downwash_params": {"force_model": "gpd"}}))
    assert load_config_file(toml) == load_config_file(js)
    (tmp_path / "c.yaml").write_text("scenario: swap\n")
    with pytest.raises(ValueError, match="must end in .toml or .json"):
        load_config_file(tmp_path / "c.yaml")
    with pytest.raises(ValueError, match="no such file"):
        load_config_file(tmp_path / "missing.json")


def test_cli_set_and_config_reach_the_evaluator(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('scenario = "swap"\n[scenario_params]\nn = 4\n')
    args = ["eval", "--policy", "orca", "--episodes", "3", "--config", str(cfg),
            "--set", "downwash_params.force_model=gpd", "--out", str(tmp_path)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "orca on swap" in out and "downwash gpd" in out
    data = json.loads((tmp_path / "eval_orca_sphere.json").read_text())
    assert data["aggregates"]["episodes"] == 3
    assert main(["eval", "--episodes", "1", "--set", "bogus=1", "--out", str(tmp_path)]) == 2
    assert "unknown EnvConfig field(s) ['bogus']; allowed:" in capsys.readouterr().err


def test_version_record_any_policy_and_table1_overrides(tmp_path, capsys):
    with pytest.raises(SystemExit):
        main(["--version"])
    assert capsys.readouterr().out.strip() == f"dwenv {__version__}"
    import subprocess
    import sys

    res = subprocess.run([sys.executable, "-m", "dwenv", "--version"], capture_output=True,
                         text=True, timeout=120)  # python -m dwenv is the dwenv command
    assert res.returncode == 0 and res.stdout.strip() == f"dwenv {__version__}"
    assert main(["record", "--policy", "orca", "--scenario", "swap", "--max-time", "1",
                 "--out", str(tmp_path / "e.npz")]) == 0
    assert (tmp_path / "e.npz").exists()
    assert main(["table1", "--episodes", "1", "--planners", "orca", "--set",
                 "vehicle=crazyflie", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "vehicle crazyflie" in out and "r_uav = 0.0691 m" in out


def test_fig4_takes_the_physics_overrides(tmp_path, capsys):
    import json as _json

    assert main(["fig4", "--no-plot", "--duration", "2", "--out", str(tmp_path), "--set",
                 "downwash_params.force_model=bounded", "--set", "quad.att_omega=20"]) == 0
    assert "force bounded" in capsys.readouterr().out
    meta = _json.loads((tmp_path / "fig4_metrics.json").read_text())
    assert meta["config"]["quad"]["att_omega"] == 20 and meta["dwenv_version"]
    assert main(["fig4", "--no-plot", "--out", str(tmp_path), "--set", "scenario=swap"]) == 2
    assert "do not apply to Fig. 4; allowed:" in capsys.readouterr().err
