"""The generalisation set: paired comparisons over fleet sizes and densities."""

from __future__ import annotations

import json

import pytest

from dwenv.experiments.generalisation import GeneralisationConfig, format_table, run, save


def test_every_size_and_density_is_paired_on_the_same_episodes(tmp_path):
    cfg = GeneralisationConfig(policy="orca", against=("nav", "orca_jet"), sizes=(4, 6),
                               densities=(1.0, 0.5), episodes=3, seed=300_000,
                               overrides={"max_time": 4.0})
    rows = run(cfg, tmp_path, workers=1, progress=False)
    assert [(r["n"], r["density"], r["against"]) for r in rows] == [
        (n, d, a) for n in (4, 6) for d in (1.0, 0.5) for a in ("nav", "orca_jet")]
    cells = [json.loads(line) for line in (tmp_path / "cells.jsonl").read_text().splitlines()]
    assert len(cells) == 2 * 2 * 3  # the policy once per (N, density), not once per baseline
    for r in rows:
        assert r["only_policy"] + r["only_against"] <= 3
        assert r["difference"] == pytest.approx(
            (r["only_policy"] - r["only_against"]) / 3)
        assert r["success"] - r["against_success"] == pytest.approx(r["difference"])
    for c in cells:  # each cell flies its own fleet size
        sp = c["config"]["scenario_params"]
        n = sp["n_hover"] + sp["n_travel"]
        assert n in (4, 6) and c["config"]["max_time"] == 4.0
    paths = save(rows, cfg, tmp_path)
    assert [p.name for p in paths] == ["generalisation.csv", "generalisation.json",
                                       "generalisation.png"]
    assert format_table(rows).count("\n") == len(rows) + 1
    again = run(cfg, tmp_path, workers=1, progress=False)  # resumed: nothing flown again
    assert again == rows


def test_cli_writes_the_table_and_takes_no_progress(tmp_path, capsys):
    from dwenv.cli import main

    argv = ["generalise", "--policy", "orca", "--against", "nav", "--sizes", "4",
            "--densities", "1.0", "--episodes", "2", "--set", "max_time=2", "--workers", "1",
            "--out", str(tmp_path)]
    assert main([*argv, "--no-progress", "--fresh"]) == 0
    cap = capsys.readouterr()
    assert "| 4 | 1 | nav |" in cap.out and "cells" not in cap.err
    assert main(argv) == 0  # resumed, with its bars
    assert "cells" in capsys.readouterr().err
    rows = json.loads((tmp_path / "generalisation.json").read_text())["rows"]
    assert [(r["n"], r["against"], r["episodes"]) for r in rows] == [(4, "nav", 2)]


def test_policy_overrides_fly_the_policy_alone_on_its_own_config(tmp_path, capsys):
    """A planner against itself on another shape: the policy's cells carry its overrides,
    the baseline's do not, and the same episodes are paired."""
    from dwenv.cli import main

    cfg = GeneralisationConfig(policy="orca", against=("orca",), sizes=(4,),
                               densities=(1.0,), episodes=3, overrides={"max_time": 4.0},
                               policy_overrides={"shape": "cylinder", "r_alpha": 0.4,
                                                 "h_alpha": 2.4})
    rows = run(cfg, tmp_path, workers=1, progress=False)
    cells = [json.loads(line) for line in (tmp_path / "cells.jsonl").read_text().splitlines()]
    shapes = sorted((c["config"]["shape"], c["config"]["r_alpha"]) for c in cells)
    assert shapes == [("cylinder", 0.4), ("sphere", 0.45)]
    assert all(c["config"]["max_time"] == 4.0 for c in cells)
    mine, theirs = (next(c for c in cells if c["config"]["shape"] == k)
                    for k in ("cylinder", "sphere"))
    assert [e["seed"] for e in mine["records"]] == [e["seed"] for e in theirs["records"]]
    (row,) = rows
    assert row["policy"] == "orca (shape=cylinder, r_alpha=0.4, h_alpha=2.4)"
    assert row["against"] == "orca"
    assert row["success"] == mine["aggregates"]["success_rate"]
    assert row["against_success"] == theirs["aggregates"]["success_rate"]
    assert "policy_overrides" in json.loads(
        (save(rows, cfg, tmp_path)[1]).read_text())
    # the CLI's --policy-set builds the same config
    out = tmp_path / "cli"
    assert main(["generalise", "--policy", "orca", "--against", "orca", "--sizes", "4",
                 "--densities", "1.0", "--episodes", "3", "--set", "max_time=4",
                 "--policy-set", "shape=cylinder", "--policy-set", "r_alpha=0.4",
                 "--policy-set", "h_alpha=2.4", "--workers", "1", "--no-progress",
                 "--out", str(out)]) == 0
    assert json.loads((out / "generalisation.json").read_text())["rows"] == json.loads(
        json.dumps(rows))
    capsys.readouterr()


@pytest.mark.parametrize("kw, message", [
    ({"against": ("orca",)}, "holds the policy"),
    ({"policy_overrides": {"r_alfa": 0.4}}, "r_alfa"),
    ({"policy_overrides": [("r_alpha", 0.4)]}, "policy_overrides"),
    ({"sizes": (1,)}, "sizes"),
    ({"densities": (0.0,)}, "densities"),
    ({"episodes": 0}, "episodes"),
])
def test_bad_settings_are_refused(kw, message):
    with pytest.raises(ValueError, match=message):
        GeneralisationConfig(policy="orca", **kw)


def test_a_bad_policy_or_baseline_is_refused_before_any_folder(tmp_path, capsys):
    from dwenv.cli import main

    with pytest.raises(ValueError, match=r"policy = 'nope': must be one of"):
        GeneralisationConfig(policy="orca", against=("nope",))
    with pytest.raises(ValueError, match=r"no such file and no committed model"):
        GeneralisationConfig(policy="ppo:/nonexistent.zip")
    out = tmp_path / "gen"
    assert main(["generalise", "--policy", "orca", "--against", "nope", "--out",
                 str(out)]) == 2
    assert "policy = 'nope'" in capsys.readouterr().err and not out.exists()
