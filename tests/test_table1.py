"""Table 1 and the eval command end to end (small episode counts)."""

from __future__ import annotations

import json

import pytest

from dwenv.cli import main
from dwenv.experiments import table1


def test_table1_command(tmp_path, capsys):
    assert main(["table1", "--episodes", "3", "--no-progress", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    out = captured.out
    assert "ep/s" not in captured.err and "%|" not in captured.err  # no tqdm bar
    assert "success: every UAV arrived (latched, within 0.1 m)" in out
    assert out.count("flocking") >= 4 and out.count("orca") >= 4
    data = json.loads((tmp_path / "table1.json").read_text())
    assert len(data["rows"]) == 8 and data["table1_config"]["episodes"] == 3
    assert data["config"]["downwash_params"]["force_model"] == "jet" and data["dwenv_version"]
    assert {r["paper_success_rate"] for r in data["rows"]} == {0.44, 0.69, 0.59, 0.71, 0.32,
                                                              0.37, 0.36, 0.41}
    assert (tmp_path / "table1.png").stat().st_size > 10_000
    assert len((tmp_path / "table1.csv").read_text().splitlines()) == 9


def test_table1_uses_the_same_episodes_for_every_shape():
    cfg = table1.Table1Config(episodes=2)
    a = cfg.env_config("sphere", 0.45).scenario_obj
    b = cfg.env_config("cylinder", 0.50).scenario_obj
    assert a == b


def test_eval_command(tmp_path, capsys):
    assert main(["eval", "--policy", "flocking", "--shape", "cylinder", "--episodes", "2",
                 "--max-time", "2", "--out", str(tmp_path)]) == 0
    assert "success" in capsys.readouterr().out
    data = json.loads((tmp_path / "eval_flocking_cylinder.json").read_text())
    assert data["aggregates"]["episodes"] == 2
    assert main(["eval", "--policy", "magic", "--out", str(tmp_path)]) == 2


def test_table1_ppo_row(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3")
    from dwenv.sb3 import DownwashVecEnv

    cfg = table1.Table1Config(planners=("orca",), episodes=2, max_time=1.0)
    venv = DownwashVecEnv(cfg.env_config("cylinder", 0.5), n_envs=1)
    model = sb3.PPO("MlpPolicy", venv, n_steps=8, batch_size=40, seed=0, device="cpu")
    model.save(tmp_path / "m.zip")
    (tmp_path / "m.json").write_text(json.dumps(
        {"scenario": "paper", "shape": "cylinder", "r_alpha": 0.5, "h_alpha": 1.2}))
    cfg = table1.Table1Config(planners=("orca",), episodes=2, max_time=1.0,
                              ppo=str(tmp_path / "m.zip"))
    rows = table1.run(cfg, progress=False)
    assert [r["planner"] for r in rows] == ["orca"] * 4 + ["ppo"]
    ppo = rows[-1]
    assert (ppo["shape"], ppo["r_alpha"], ppo["h_alpha_half"]) == ("cylinder", 0.5, 0.6)
    assert ppo["paper_success_rate"] is None and ppo["episodes"] == 2
    text = table1.format_table(rows, cfg)
    assert text.splitlines()[-1].startswith("ppo      cylinder  0.50  0.60")
    paths = table1.save(rows, cfg, tmp_path / "out")
    assert len(paths[0].read_text().splitlines()) == 6


def test_table1_scenario_knobs_reach_the_scenario():
    cfg = table1.Table1Config(jet_clearance=0.0, travel_depth=0.0, min_separation=0.4)
    sc = cfg.env_config("sphere", 0.45).scenario_obj
    assert (sc.jet_clearance, sc.travel_depth, sc.min_separation) == (0.0, 0.0, 0.4)


def _orca_first_20(force_model):
    from dwenv.evaluation import evaluate
    from dwenv.policy import make_policy

    cfg = table1.Table1Config(episodes=20, force_model=force_model)
    got = {}
    for shape in ("sphere", "cylinder"):
        a = evaluate(make_policy("orca", rule="paper"), cfg.env_config(shape, 0.5), 20, 0,
                     progress=False).aggregates
        got[shape] = (a["success_rate"], a["collision_rate"], a["stuck_rate"])
    return got


def test_orca_on_the_first_20_table1_episodes_measured_jet():
    """Golden numbers (dev machine, deterministic for a seed) under the measured default:
    the cylinder no longer beats the sphere for ORCA at r_alpha = 0.5 (docs/BASELINES.md)."""
    got = _orca_first_20("jet")
    assert got["sphere"] == (0.4, 0.35, 0.25)
    assert got["cylinder"] == (0.25, 0.35, 0.4)


def test_orca_cylinder_beats_sphere_on_the_first_20_table1_episodes_bounded():
    """Golden numbers under the pre-calibration ``"bounded"`` law: the paper's finding for
    ORCA at r_alpha = 0.5 on the first 20 episodes of Table 1."""
    got = _orca_first_20("bounded")
    assert got["sphere"] == (0.05, 0.9, 0.05)
    assert got["cylinder"] == (0.25, 0.65, 0.1)


def test_table1_plot_with_rows_that_never_succeed(tmp_path):
    """A row with no successful episode has no transition time: it is labelled, drawn
    inside the axes whatever their range (no layout warning), and the time axis starts
    at 0."""
    import warnings

    nan = float("nan")
    rows = [{"planner": "flocking", "shape": s, "r_alpha": r, "success_rate": 0.0,
             "success_ci95": [0.0, 0.04], "paper_success_rate": 0.44,
             "paper_transition_time": 7.0, "transition_time_mean": nan,
             "transition_time_ci95": [nan, nan]} for s, r in (("sphere", 0.45),
                                                             ("cylinder", 0.5))]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # tight_layout's "not applied" warning included
        for k, tt in enumerate((None, 6.5)):  # none succeeds; one of two does
            if tt is not None:
                rows[1] = {**rows[1], "transition_time_mean": tt,
                           "transition_time_ci95": [6.0, 7.0], "success_rate": 0.1,
                           "success_ci95": [0.05, 0.2]}
            path = table1.plot_table(rows, tmp_path / f"t{k}.png", criterion="c")
            assert path.stat().st_size > 10_000


def test_table1_refuses_no_episodes_by_name(capsys):
    with pytest.raises(ValueError, match=r"Table1Config.episodes = 0: must be an integer >= 1"):
        table1.Table1Config(episodes=0)
    assert main(["table1", "--episodes", "0"]) == 2  # was a TypeError in the table's print
    assert "Table1Config.episodes = 0" in capsys.readouterr().err
