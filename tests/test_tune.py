"""dwenv tune-shape: paired trials through the engine, held-out re-evaluation, resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

optuna = pytest.importorskip("optuna")

from dwenv.sweep.tune import TuneConfig, run_study  # noqa: E402

BASE = {"scenario": "random", "scenario_params": {"n": 4}, "max_time": 1.5}


def test_study_pairs_trials_and_reevaluates_on_heldout_seeds(tmp_path):
    cfg = TuneConfig(policy="orca", shape="cylinder", trials=4, episodes=3,
                     heldout_episodes=4, base=BASE,
                     space={"r_alpha": [0.3, 0.8], "h_alpha": [0.4, 2.0],
                            "planner": {"tau": [0.3, 1.5]}})
    s = run_study(cfg, tmp_path, workers=1, progress=False)
    study = optuna.load_study(study_name="tune-shape",
                              storage=f"sqlite:///{tmp_path / 'study.db'}")
    done = [t for t in study.trials if t.state.name == "COMPLETE"]
    assert len(done) == 4
    # every trial flew the same episodes (paired): its cell's records carry seeds 0, 1, 2
    cells = [json.loads(x) for x in (tmp_path / "trials" / "cells.jsonl").read_text().splitlines()]
    assert all([r["seed"] for r in c["records"]] == [0, 1, 2] for c in cells)
    assert {round(c["config"]["r_alpha"], 9) for c in cells} == {
        round(t.params["r_alpha"], 9) for t in done}
    best = s["best"]
    assert best["params"].keys() == {"r_alpha", "h_alpha", "planner.tau"}
    assert best["search_success_rate"] == max(t.value for t in done)
    assert best["heldout"]["episodes"] == 4 and best["heldout_seed"] == 300000
    assert [r["shape"] for r in s["paper_shapes"]] == ["sphere", "sphere", "cylinder",
                                                       "cylinder"]
    assert all(r["paired"]["episodes"] == 4 for r in s["paper_shapes"])
    saved = json.loads((tmp_path / "tuned.json").read_text())
    assert saved["best"]["params"] == best["params"] and saved["dwenv_version"]
    assert (tmp_path / "trials.png").stat().st_size > 5000
    assert len((tmp_path / "trials.csv").read_text().splitlines()) == 5


def test_a_killed_study_resumes(tmp_path):
    """Kill the study mid-run: its finished trials stay, the rerun completes the rest."""
    spec = tmp_path / "space.json"
    spec.write_text(json.dumps({"space": {"r_alpha": [0.3, 0.8], "h_alpha": [0.4, 2.0]}}))
    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "dwenv.cli", "tune-shape", "--policy", "orca", "--trials",
           "8", "--episodes", "2", "--heldout-episodes", "2", "--space", str(spec),
           "--set", "scenario=random", "--set", "scenario_params.n=4", "--set", "max_time=1.5",
           "--workers", "1", "--no-progress", "--out", str(out)]
    log = (tmp_path / "first.log").open("w")
    proc = subprocess.Popen(cmd, stdout=log, stderr=log, start_new_session=True)

    def complete():
        """Finished trials as (number, params, value), read with sqlite3 itself (Optuna's
        storage object keeps what it read before the study existed)."""
        import sqlite3

        db = out / "study.db"
        if not db.exists():
            return []
        try:
            con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
            rows = con.execute(
                "SELECT t.number, v.value FROM trials t JOIN trial_values v "
                "ON v.trial_id = t.trial_id WHERE t.state = 'COMPLETE' ORDER BY t.number"
            ).fetchall()
            params = con.execute(
                "SELECT t.number, p.param_name, p.param_value FROM trials t JOIN trial_params"
                " p ON p.trial_id = t.trial_id WHERE t.state = 'COMPLETE'").fetchall()
            con.close()
        except sqlite3.OperationalError:  # not created yet, or locked for a moment
            return []
        by = {}
        for number, name, value in params:
            by.setdefault(number, {})[name] = value
        return [(n, by.get(n, {}), v) for n, v in rows]

    deadline = time.time() + 240
    while time.time() < deadline and len(complete()) < 3:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    log.close()
    before = complete()
    assert 3 <= len(before) < 8, (tmp_path / "first.log").read_text()[-3000:]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    after = complete()
    assert len(after) == 8 and after[:len(before)] == before  # kept, not redone
    assert json.loads((out / "tuned.json").read_text())["trials"] >= 8


def test_bad_space_and_missing_optuna_are_named(monkeypatch, tmp_path):
    with pytest.raises(ValueError, match=r"space\['r_alpha'\] = \[0.9, 0.3\]: low must be below"):
        TuneConfig(space={"r_alpha": [0.9, 0.3]})
    import builtins

    real = builtins.__import__

    def no_optuna(name, *args, **kwargs):
        if name == "optuna":
            raise ModuleNotFoundError("No module named 'optuna'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_optuna)
    with pytest.raises(ModuleNotFoundError, match=r"'sweep' extra \(optuna is missing\)"):
        run_study(TuneConfig(trials=1, episodes=1), tmp_path, workers=1, progress=False)


def test_table1_tuned_row(tmp_path, capsys):
    from dwenv.cli import main

    tuned = tmp_path / "tuned.json"
    tuned.write_text(json.dumps({"policy": "orca", "shape": "cylinder", "force_model": "jet",
                                 "best": {"params": {"r_alpha": 0.6, "h_alpha": 0.9,
                                                     "planner.tau": 0.8}}}))
    assert main(["table1", "--episodes", "2", "--planners", "orca", "--tuned", str(tuned),
                 "--set", "max_time=1", "--workers", "1", "--out", str(tmp_path / "t")]) == 0
    assert "orca (tuned, jet) cylinder  0.60  0.45" in capsys.readouterr().out
    rows = json.loads((tmp_path / "t" / "table1.json").read_text())["rows"]
    assert rows[-1]["planner"] == "orca (tuned, jet)" and rows[-1]["r_alpha"] == 0.6


def test_table1_tuned_row_flies_the_horizons_it_was_tuned_under(tmp_path):
    from dwenv.experiments.table1 import Table1Config, tuned_cell

    path = tmp_path / "tuned.json"
    study = {"policy": "orca", "shape": "cylinder", "force_model": "jet",
             "best": {"params": {"r_alpha": 0.4, "h_alpha": 2.4}}}
    path.write_text(json.dumps(study))  # no key: Table 1's own rule, label unchanged
    label, cell = tuned_cell(Table1Config(), str(path))
    assert cell.planner_rule == "paper" and label["planner"] == "orca (tuned, jet)"
    path.write_text(json.dumps({**study, "planner_rule": "vehicle"}))
    label, cell = tuned_cell(Table1Config(), str(path))
    assert cell.planner_rule == "vehicle"
    assert label["planner"] == "orca (tuned, jet, vehicle horizons)"
    label, cell = tuned_cell(Table1Config(planner_rule="vehicle"), str(path))
    assert cell.planner_rule == "vehicle" and label["planner"] == "orca (tuned, jet)"
    path.write_text(json.dumps({**study, "planner_rule": "fast"}))
    with pytest.raises(ValueError, match=r"planner_rule.*'fast'"):
        tuned_cell(Table1Config(), str(path))


def test_committed_tuned_shapes_build_table1_rows():
    from pathlib import Path

    from dwenv.experiments.table1 import Table1Config, tuned_cell

    files = sorted((Path(__file__).resolve().parents[1] / "sweeps" / "tuned").glob("*.json"))
    assert [f.stem for f in files] == [
        "flocking_cylinder_bounded", "flocking_cylinder_jet",
        "flocking_cylinder_vehicle_bounded", "flocking_cylinder_vehicle_jet",
        "flocking_sphere_vehicle_bounded", "flocking_sphere_vehicle_jet", "orca_cylinder_bounded",
        "orca_cylinder_jet", "orca_cylinder_vehicle_bounded", "orca_cylinder_vehicle_jet",
        "orca_cylinder_vehicle_tall_jet", "orca_sphere_tau_bounded", "orca_sphere_tau_jet"]
    for path in files:
        label, cell = tuned_cell(Table1Config(), str(path))
        saved = json.loads(path.read_text())
        assert cell.planner_rule == saved["planner_rule"]
        best = saved["best"]["params"]
        assert label["shape"] == saved["shape"] == cell.config().shape
        assert cell.config().r_alpha == pytest.approx(best["r_alpha"])
        if saved["shape"] == "cylinder":
            assert cell.config().h_alpha == pytest.approx(best["h_alpha"])
        for key, value in best.items():  # planner parameters reach the row's planner
            if key.startswith("planner."):
                assert cell.planner[key.removeprefix("planner.")] == pytest.approx(value)
        assert saved["best"]["heldout"]["episodes"] == 200


def test_fresh_forgets_the_study(tmp_path, capsys):
    """``--fresh`` starts a new study in the folder (it was accepted and ignored until the
    twenty-seventh session): 3 trials, then 2 resumed (still 3), then 2 fresh (2)."""
    from dwenv.cli import main

    args = ["tune-shape", "--policy", "orca", "--episodes", "2", "--heldout-episodes", "2",
            "--set", "scenario=random", "--set", "scenario_params.n=3", "--set",
            "max_time=1.0", "--workers", "1", "--no-progress", "--out", str(tmp_path)]

    def trials():
        return len((tmp_path / "trials.csv").read_text().splitlines()) - 1  # a header

    assert main(args + ["--trials", "3"]) == 0 and trials() == 3
    assert main(args + ["--trials", "2"]) == 0 and trials() == 3  # resumed: nothing to add
    assert main(args + ["--trials", "2", "--fresh"]) == 0 and trials() == 2
    cells = (tmp_path / "trials" / "cells.jsonl").read_text().splitlines()
    assert len(cells) == 2  # the first study's trial cells forgotten too
    capsys.readouterr()


def test_a_bad_policy_or_space_file_is_refused_before_any_study(tmp_path, capsys):
    from dwenv.cli import main

    with pytest.raises(ValueError, match=r"policy = 'orcaa': must be one of"):
        TuneConfig(policy="orcaa")
    out = tmp_path / "study"
    assert main(["tune-shape", "--policy", "orcaa", "--shape", "cylinder", "--out",
                 str(out)]) == 2
    assert "policy = 'orcaa'" in capsys.readouterr().err
    assert not out.exists()  # no study, no folder
    assert main(["tune-shape", "--policy", "orca", "--shape", "cylinder", "--space",
                 str(tmp_path / "none.toml"), "--out", str(out)]) == 2
    assert f"--space '{tmp_path / 'none.toml'}': no such file" in capsys.readouterr().err
