"""Every subpackage is installed, and dwenv.baselines comes from baselines/."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_all_subpackages_are_listed_in_pyproject():
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join(p.parent.relative_to(ROOT / "src").parts)
             for p in (ROOT / "src").rglob("__init__.py")}
    found |= {"dwenv.baselines"}
    assert found == listed


def test_baselines_are_importable_under_dwenv():
    import dwenv.baselines.flocking as flocking

    assert Path(flocking.__file__).resolve().parent.name == "baselines"


def test_sb3_module_without_sb3_names_the_extra(monkeypatch):
    import builtins
    import sys

    import pytest

    real = builtins.__import__

    def no_sb3(name, *args, **kwargs):
        if name.startswith("stable_baselines3"):
            raise ModuleNotFoundError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    monkeypatch.delitem(sys.modules, "dwenv.sb3", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_sb3)
    with pytest.raises(ModuleNotFoundError, match=r"the 'train' extra: pip install torch==2.13.0"):
        import dwenv.sb3  # noqa: F401


def test_committed_models_resolve_by_name_and_bad_names_list_them(tmp_path):
    from dwenv.learned import training_args
    from dwenv.models import MODELS_DIR, available, describe, resolve

    assert available() == ["distilled_orca_jet_fade", "distilled_sets",
                           "distilled_sets_handover", "distilled_sets_handover_vehicle",
                           "distilled_sets_handover_yield", "distilled_sets_shield",
                           "distilled_sets_shield_comp", "distilled_sets_shield_comp_yield",
                           "distilled_sets_shield_comp_yield_lead",
                           "distilled_sets_shield_comp_yield_lead_brake",
                           "distilled_sets_shield_comp_yield_lead_brake_sized",
                           "distilled_sets_shield_comp_yield_lead_brake_sized_pairs",
                           "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped",
                           "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal",
                           "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal"
                           "_governed",
                           "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal"
                           "_governed_floor",
                           "distilled_sets_shield_strong",
                           "ppo_paper4",
                           "residual_orca_jet_fade",
                           "residual_orca_jet_sphere",
                           "residual_orca_sphere"]
    # models that fly another's network name its weights instead of copying them
    shares = {"distilled_sets_handover": "distilled_sets",
              "distilled_sets_handover_vehicle": "distilled_sets",
              "distilled_sets_handover_yield": "distilled_sets",
              "distilled_sets_shield": "distilled_sets",
              "distilled_sets_shield_comp": "distilled_sets",
              "distilled_sets_shield_comp_yield": "distilled_sets",
              "distilled_sets_shield_comp_yield_lead": "distilled_sets",
              "distilled_sets_shield_comp_yield_lead_brake": "distilled_sets",
              "distilled_sets_shield_comp_yield_lead_brake_sized": "distilled_sets",
              "distilled_sets_shield_comp_yield_lead_brake_sized_pairs": "distilled_sets",
              "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped":
                  "distilled_sets",
              "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal":
                  "distilled_sets",
              "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal_governed":
                  "distilled_sets",
              "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal_governed"
              "_floor": "distilled_sets",
              "distilled_sets_shield_strong": "distilled_sets",
              "residual_orca_jet_fade": "residual_orca_jet_sphere"}
    for name in available():
        zip_ = resolve(name)
        assert zip_ == MODELS_DIR / f"{shares.get(name, name)}.zip"
        assert zip_.stat().st_size < 5_000_000
        assert resolve(f"{name}.zip") == zip_
        assert describe(name) == describe(f"{name}.zip") == MODELS_DIR / f"{name}.json"
        assert describe(name).is_file()  # its training arguments ship too
        assert (MODELS_DIR / f"{name}.zip").is_file() == (name not in shares)
    assert training_args("distilled_sets_shield")["shield"]  # its own json, not its weights'
    assert "shield" not in training_args("distilled_sets")
    own = tmp_path / "mine.zip"
    own.write_bytes(b"x")
    assert resolve(own) == own and resolve(tmp_path / "mine") == own  # a path wins
    with pytest.raises(ValueError, match=r"no committed model of that name.*residual_orca"):
        resolve("residual_orca_cylinder")


def test_a_model_that_names_another_models_weights(tmp_path, monkeypatch):
    import json

    import dwenv.models as models

    monkeypatch.setattr(models, "MODELS_DIR", tmp_path)
    (tmp_path / "net.zip").write_bytes(b"weights")
    (tmp_path / "net.json").write_text(json.dumps({"scenario": "paper"}))
    (tmp_path / "landed.json").write_text(json.dumps({"weights": "net", "scenario": "swap"}))
    (tmp_path / "notes.json").write_text(json.dumps({"scenario": "swap"}))  # no weights
    assert models.available() == ["landed", "net"]
    assert models.resolve("landed") == models.resolve("landed.zip") == tmp_path / "net.zip"
    assert models.describe("landed") == tmp_path / "landed.json"
    (tmp_path / "broken.json").write_text(json.dumps({"weights": "landed"}))  # no chains
    with pytest.raises(ValueError, match=r"broken.json: weights = 'landed' must name a "
                       r"committed model with its own .zip"):
        models.resolve("broken")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The package as a built wheel installs it, away from the source tree."""
    import subprocess
    import sys

    root = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", str(ROOT), "--no-deps",
                    "--no-build-isolation", "-w", str(root / "dist")], check=True,
                   capture_output=True, timeout=300)
    wheel = next((root / "dist").glob("dwenv-*.whl"))
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(root / "site"), str(wheel)], check=True, capture_output=True,
                   timeout=300)
    return wheel, root / "site", root


def test_faded_model_is_model_a_with_the_goal_fade():
    """The same weights as residual_orca_jet_sphere, flown with a 0.3 m goal fade."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy
    from dwenv.models import resolve

    assert resolve("residual_orca_jet_fade").read_bytes() == \
        resolve("residual_orca_jet_sphere").read_bytes()
    faded, plain = SB3Policy("residual_orca_jet_fade"), SB3Policy("residual_orca_jet_sphere")
    assert faded.residual.goal_fade == 0.3 and plain.residual.goal_fade == 0.0
    assert faded.residual.base == plain.residual.base == "orca_jet"
    assert faded.residual.base_shape == plain.residual.base_shape


def test_plain_model_flies_as_trained():
    """Model (b), plain PPO: no residual, 20 Hz, and it flies its own 4-UAV stage."""
    pytest.importorskip("stable_baselines3")
    from dwenv import EnvConfig
    from dwenv.evaluation import evaluate
    from dwenv.learned import SB3Policy, training_args

    pol = SB3Policy("ppo_paper4")
    assert pol.residual is None and pol.action_repeat == 5
    args = training_args("ppo_paper4")
    cfg = EnvConfig.from_kwargs(scenario=args["scenario"],
                                scenario_params=args["scenario_params"])
    res = evaluate(pol, cfg, 10, 300_000, progress=False)
    # 83% of 200 held-out episodes from this seed (models/README.md)
    assert res.aggregates["success_rate"] >= 0.6


def test_wheel_holds_the_data_the_models_and_the_baselines(installed):
    import zipfile

    names = set(zipfile.ZipFile(installed[0]).namelist())
    for need in ("dwenv/models/residual_orca_jet_sphere.zip",
                 "dwenv/models/residual_orca_jet_sphere.json", "dwenv/models/README.md",
                 "dwenv/data/downwash_bins.csv", "dwenv/data/stacks.csv",
                 "dwenv/baselines/orca.py", "dwenv/training.py", "dwenv/py.typed"):
        assert need in names, need
    assert not any(n.startswith(("baselines/", "tests/", "models/")) for n in names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "dwenv = dwenv.cli:main" in zipfile.ZipFile(installed[0]).read(entry).decode()


def test_installed_wheel_runs_every_command(installed):
    """Every CLI command from the installed wheel, in a folder with no source tree."""
    import os
    import subprocess
    import sys

    _, site, work = installed
    env = {**os.environ, "PYTHONPATH": str(site), "MPLBACKEND": "Agg"}
    (work / "spec.json").write_text('{"episodes": 1, "policies": ["orca"], "base": '
                                    '{"max_time": 1}, "grid": {"r_alpha": [0.45, 0.5]}}')
    short = ["--episodes", "1", "--max-time", "1"]
    commands = [
        ["--version"],
        ["eval", "--policy", "ppo:residual_orca_jet_sphere", *short, "--out", "e"],
        ["compare", "--policy", "orca", "--against", "orca_jet", *short, "--out", "c"],
        ["table1", "--episodes", "1", "--planners", "orca", "--set", "max_time=1",
         "--out", "t"],
        ["record", "--policy", "orca_jet", "--max-time", "0.5", "--out", "r.npz"],
        ["replay", "r.npz", "--out", "r.gif", "--every", "25"],
        ["fig4", "--duration", "1", "--no-plot", "--out", "f"],
        ["overflight", "--gaps", "0.5", "--offsets", "0", "--duration", "1", "--no-plot",
         "--no-progress", "--out", "of"],
        ["force-curve", "--out", "fc"],
        ["sweep", "spec.json", "--workers", "1", "--out", "sw", "--plot", "--no-progress"],
        ["tune-shape", "--trials", "1", "--episodes", "1", "--heldout-episodes", "1",
         "--set", "max_time=1", "--workers", "1", "--out", "ts", "--no-progress"],
        ["flocking-factors", "--episodes", "1", "--out", "ff"],
        ["train", "--scenario", "random", "--scenario-params", '{"n": 2}', "--n-envs", "1",
         "--max-time", "0.5", "--n-steps", "16", "--batch-size", "32", "--n-epochs", "1",
         "--total-steps", "64", "--eval-episodes", "1", "--no-progress", "--out", "tr"],
    ]
    for args in commands:
        res = subprocess.run([sys.executable, "-m", "dwenv.cli", *args], cwd=work, env=env,
                             capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, (args, res.stderr[-2000:])
        if args == ["--version"]:
            assert res.stdout.strip() == "dwenv 0.1.0"
    for out in ("e", "c", "t", "f", "of", "fc", "ff", "tr", "sw", "ts"):
        assert any((work / out).iterdir()), out
    assert (work / "r.gif").stat().st_size > 1000
    # the wheel's own code ran, not the source tree's
    res = subprocess.run([sys.executable, "-c", "import dwenv; print(dwenv.__file__)"],
                         cwd=work, env=env, capture_output=True, text=True, check=True)
    assert res.stdout.startswith(str(site))
