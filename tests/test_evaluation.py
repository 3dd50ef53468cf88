"""The batched evaluator: intervals, batch-size invariance, determinism, outputs."""

from __future__ import annotations

import json

import pytest

import dwenv
from dwenv.baselines.flocking import FlockingPolicy, NavigationPolicy
from dwenv.evaluation import aggregate, evaluate, mean_interval, wilson_interval
from dwenv.policy import run_parallel


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(44, 100)
    assert lo == pytest.approx(0.3467, abs=1e-4) and hi == pytest.approx(0.5377, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0
    for n in (10, 100, 200, 300):  # it holds the proportion, rounding and all
        for k in range(n + 1):
            lo, hi = wilson_interval(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0
    assert wilson_interval(100, 100)[1] == 1.0  # 0.9999999999999999 before the snap
    m, lo, hi = mean_interval([1.0, 2.0, 3.0])
    assert m == 2.0 and hi - m == pytest.approx(1.96 / 3**0.5)


def test_results_do_not_depend_on_batch_size():
    cfg = dwenv.EnvConfig(scenario="paper", max_time=3.0)
    a = evaluate(FlockingPolicy(), cfg, episodes=6, seed=3, batch_size=6, progress=False)
    b = evaluate(FlockingPolicy(), cfg, episodes=6, seed=3, batch_size=4, progress=False)
    assert a.records == b.records
    c = evaluate(FlockingPolicy(), cfg, episodes=6, seed=4, batch_size=6, progress=False)
    assert a.records != c.records


def test_evaluator_matches_the_parallel_env():
    cfg = dwenv.EnvConfig(scenario="swap", scenario_params=dict(n=3, radius=1.0), max_time=4.0)
    res = evaluate(NavigationPolicy(), cfg, episodes=2, seed=10, progress=False)
    env = dwenv.parallel_env(cfg)
    stats = run_parallel(NavigationPolicy(), env, seed=11)  # episode 1 of seed 10
    assert res.records[1]["seed"] == 11 and res.records[1]["base_seed"] == 10
    assert stats == {k: v for k, v in res.records[1].items()
                     if k not in ("episode", "seed", "base_seed")}


def test_aggregate_and_save(tmp_path):
    cfg = dwenv.EnvConfig(scenario="paper", max_time=1.0)
    res = evaluate(FlockingPolicy(), cfg, episodes=4, progress=False)
    agg = res.aggregates
    assert agg["episodes"] == 4 and 0 <= agg["success_rate"] <= 1
    assert agg == aggregate(res.records)
    paths = res.save(tmp_path, "t", extra={"config": "x"})
    data = json.loads(paths[1].read_text())
    assert data["config"] == "x" and data["aggregates"]["episodes"] == 4
    assert len(paths[0].read_text().splitlines()) == 5


def test_bad_arguments():
    with pytest.raises(ValueError, match="episodes = 0"):
        evaluate(FlockingPolicy(), dwenv.EnvConfig(), episodes=0)


def _records(successes, seed=0):
    return [{"seed": seed, "episode": k, "success": s} for k, s in enumerate(successes)]


def test_paired_comparison_counts_and_mcnemar_p_value():
    from dwenv.evaluation import paired_comparison

    # 10 episodes: both win 2, only a wins 6, only b wins 1, neither 1
    a = _records([1, 1, 1, 1, 1, 1, 1, 1, 0, 0])
    b = _records([1, 1, 0, 0, 0, 0, 0, 0, 1, 0])
    cmp = paired_comparison(a, b)
    assert (cmp["both"], cmp["only_a"], cmp["only_b"], cmp["neither"]) == (2, 6, 1, 1)
    # exact two-sided binomial: 2 * P(X <= 1 | n = 7, p = 1/2) = 2 * 8 / 128
    assert cmp["p_value"] == pytest.approx(0.125, abs=1e-12)
    assert cmp["difference"] == pytest.approx(0.5)
    lo, hi = cmp["difference_ci95"]
    assert lo < 0.5 < hi
    # symmetric: swapping the policies flips the sign, keeps the p-value
    back = paired_comparison(b, a)
    assert back["difference"] == -cmp["difference"] and back["p_value"] == cmp["p_value"]
    # identical results: no discordant episodes, p = 1
    same = paired_comparison(a, a)
    assert same["p_value"] == 1.0 and same["difference"] == 0.0


def test_paired_comparison_needs_the_same_episodes():
    from dwenv.evaluation import paired_comparison

    with pytest.raises(ValueError, match="same episodes"):
        paired_comparison(_records([1, 0]), _records([1, 0], seed=5))
    with pytest.raises(ValueError, match="same episodes"):
        paired_comparison(_records([1, 0]), _records([1, 0, 1]))


def test_cli_compare(tmp_path, capsys):
    from dwenv.cli import main

    argv = ["compare", "--policy", "orca", "--against", "flocking", "--episodes", "2",
            "--max-time", "2", "--out", str(tmp_path)]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "McNemar exact p" in captured.out
    assert "orca:" in captured.err  # a tqdm bar per policy (its desc)
    assert main([*argv, "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert "McNemar exact p" in captured.out and "it/s" not in captured.err
    assert "orca:" not in captured.err
    data = json.loads((tmp_path / "compare_orca_vs_flocking_sphere.json").read_text())
    assert data["paired"]["episodes"] == 2 and set(data["aggregates"]) == {"orca", "flocking"}
    assert main(["compare", "--policy", "orca", "--against", "orca"]) == 2


def test_finished_episodes_leave_the_batch_without_changing_any_episode(whole_batch):
    """evaluate drops finished episodes when the policy can compact; the records are the
    full batch's, bit for bit (compared as strict JSON)."""
    from dwenv.policy import make_policy
    from dwenv.provenance import dumps

    for name, shape in (("orca", "cylinder"), ("orca_jet", "sphere"), ("flocking", "sphere")):
        cfg = dwenv.EnvConfig(shape=shape, r_alpha=0.45, max_time=4.0)
        a = evaluate(make_policy(name, rule="paper"), cfg, 12, 3, batch_size=6, progress=False)
        b = evaluate(whole_batch(make_policy(name, rule="paper")), cfg, 12, 3, batch_size=6,
                     progress=False)
        assert dumps(a.records) == dumps(b.records), name
        assert len({r["time"] for r in a.records}) > 1  # episodes did end at different times


def test_cli_planner_parameters_reach_the_planner_and_are_recorded(tmp_path, capsys):
    """``--planner-set`` / ``--against-set`` fly a planner on parameters of its own, so a
    planner can be compared with itself; bad names are refused by name."""
    from dwenv.cli import main

    base = ["--episodes", "3", "--max-time", "3", "--no-progress", "--scenario", "swap",
            "--set", "downwash=false"]
    argv = ["compare", "--policy", "orca", "--against", "orca", "--planner-set", "tau=0.3",
            *base, "--out", str(tmp_path / "c")]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "orca (tau=0.3): success" in out and "\norca: success" in out
    data = json.loads((tmp_path / "c" / "compare_orca_vs_orca_against_sphere.json").read_text())
    assert data["planner_params"] == {"policy": {"tau": 0.3}, "against": {}}
    assert set(data["aggregates"]) == {"orca (tau=0.3)", "orca"}
    # the parameter is flown: the same episodes, another horizon, other trajectories
    def closest(name):
        rows = (tmp_path / "c" / f"eval_{name}_sphere_episodes.csv").read_text().splitlines()
        col = rows[0].split(",").index("min_separation")
        return [float(r.split(",")[col]) for r in rows[1:]]

    assert len(closest("orca")) == 3 and closest("orca") != closest("orca_against")
    assert main(["eval", "--policy", "orca", "--planner-set", "tau=0.3", *base,
                 "--out", str(tmp_path / "e")]) == 0
    saved = json.loads(next((tmp_path / "e").glob("*.json")).read_text())
    assert saved["planner_params"] == {"tau": 0.3}
    assert main(["eval", "--policy", "orca", "--planner-set", "taux=1", *base]) == 2
    assert "taux" in capsys.readouterr().err
    assert main(["eval", "--policy", "orca", "--planner-set", "a.b=1", *base]) == 2
    assert "not planner parameters" in capsys.readouterr().err
    assert main(["compare", "--policy", "orca", "--against", "orca", *base]) == 2


def test_cli_compensation_over_a_planner_changes_pushed_flights_only(tmp_path, capsys):
    """``--planner-set compensation=T`` wraps any policy: without downwash nothing is
    pushed, so its episodes are the planner's own, bit for bit."""
    from dwenv.cli import main

    base = ["--episodes", "3", "--max-time", "3", "--no-progress", "--scenario", "swap",
            "--set", "downwash=false"]
    assert main(["compare", "--policy", "orca_jet", "--against", "orca_jet", "--planner-set",
                 "compensation=1.0", *base, "--out", str(tmp_path / "c")]) == 0
    out = capsys.readouterr().out
    assert "orca_jet (compensation=1.0): success" in out
    assert "0 episodes won only by" in out and ", 0 only by" in out
    rows = [(tmp_path / "c" / f"eval_{n}_sphere_episodes.csv").read_text()
            for n in ("orca_jet", "orca_jet_against")]
    assert rows[0] == rows[1]
    assert main(["eval", "--policy", "nav", "--planner-set", "compensation=x", *base]) == 2
    assert "compensation = 'x': must be a threshold" in capsys.readouterr().err
