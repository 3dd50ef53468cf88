"""dwenv sweep: specs into cells, Ray and in-process runs agree, a killed sweep resumes."""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from dwenv.sweep import load_spec, run_sweep
from dwenv.sweep.engine import check_cluster
from dwenv.sweep.store import read_lines

SPEC = {"episodes": 4, "chunk": 2, "policies": ["orca", "flocking"],
        "base": {"scenario": "random", "scenario_params": {"n": 4}, "max_time": 1.5},
        "grid": {"shape": ["sphere", "cylinder"], "r_alpha": [0.45, 0.6],
                 "h_alpha": [0.6, 1.2]}}


MODEL_SPEC = {"episodes": 4, "chunk": 2, "policies": ["ppo:models/m.zip"],
              "base": {"scenario": "random", "scenario_params": {"n": 3}, "max_time": 1.0}}


def _strip(records):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in records]


def test_spec_expands_to_deduplicated_cells_and_refuses_bad_keys(tmp_path):
    cells = load_spec(SPEC).expand()
    # 2 policies x (2 sphere r_alpha + 2 x 2 cylinder): a sphere ignores h_alpha
    assert len(cells) == 12 and len({c.key for c in cells}) == 12
    sphere = [c for c in cells if c.overrides["shape"] == "sphere"]
    assert len(sphere) == 4 and all("h_alpha" not in c.overrides for c in sphere)
    toml = tmp_path / "s.toml"
    toml.write_text('episodes = 3\npolicies = ["orca"]\n[grid]\n'
                    '"downwash_params.force_model" = ["jet", "bounded"]\n'
                    '"planner.tau" = [0.5, 1.0]\n')
    cells = load_spec(toml).expand()
    assert [(c.overrides["downwash_params"]["force_model"], c.planner["tau"]) for c in cells] == [
        ("jet", 0.5), ("jet", 1.0), ("bounded", 0.5), ("bounded", 1.0)]
    assert cells[0].config().downwash_params.force_model == "jet"
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['episode'\]; allowed"):
        load_spec({"episode": 3})
    with pytest.raises(ValueError, match=r"unknown EnvConfig field\(s\) \['n_uavs'\]"):
        load_spec({"grid": {"n_uavs": [4]}}).expand()
    with pytest.raises(ValueError, match=r"grid key 'r_alpha' = 0.3: must be a non-empty list"):
        load_spec({"grid": {"r_alpha": 0.3}})


def test_cells_are_written_whole_with_config_version_and_episode_seeds(tmp_path):
    spec = {**SPEC, "policies": ["orca"], "grid": {"r_alpha": [0.45]}}
    (rec,) = run_sweep(spec, tmp_path, workers=1, progress=False)
    (line,) = read_lines(tmp_path / "cells.jsonl")
    assert _strip([line]) == _strip([rec])
    assert line["dwenv_version"] and line["config"]["scenario"] == "random"
    assert [r["seed"] for r in line["records"]] == [0, 1, 2, 3]
    assert line["aggregates"]["episodes"] == 4
    text = (tmp_path / "cells.jsonl").read_text()
    json.loads(text.splitlines()[0], parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    # the same cell flown by the evaluator directly gives the same episodes
    from dwenv.baselines.orca import OrcaPolicy
    from dwenv.evaluation import evaluate

    ref = evaluate(OrcaPolicy(), load_spec(spec).expand()[0].config(), 4, 0, progress=False)
    assert [r["success"] for r in ref.records] == [r["success"] for r in line["records"]]
    assert [r["time"] for r in ref.records] == [r["time"] for r in line["records"]]


def test_ray_workers_give_the_in_process_records():
    pytest.importorskip("ray")
    with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
        serial = run_sweep(SPEC, a, workers=1, progress=False)
        ray_run = run_sweep(SPEC, b, workers=2, progress=False)
    assert _strip(serial) == _strip(ray_run)


def test_a_killed_sweep_resumes_and_equals_an_unbroken_one(tmp_path):
    """Kill the sweep (Ray and all) mid-run, run it again: every cell as an unbroken run's."""
    pytest.importorskip("ray")
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(SPEC))
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "dwenv.cli", "sweep", str(spec), "--out", str(out),
           "--workers", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 240
    while time.time() < deadline and len(read_lines(out / "cells.jsonl")) < 3:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    before = read_lines(out / "cells.jsonl")
    assert 3 <= len(before) < 12, "the kill should land mid-sweep"
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    after = read_lines(out / "cells.jsonl")
    assert len(after) == 12 and _strip(after[:len(before)]) == _strip(before)  # kept, not redone
    unbroken = run_sweep(SPEC, tmp_path / "unbroken", workers=1, progress=False)
    by_key = {r["cell"]: r for r in after}
    assert _strip([by_key[r["cell"]] for r in unbroken]) == _strip(unbroken)


def test_a_sweep_joins_a_running_cluster(tmp_path):
    """``--address`` joins a cluster started apart (``ray start --head``) and gives the
    in-process records; the head is this test's own process group, killed at the end,
    so no other Ray instance on the machine is touched (``ray stop`` would stop all)."""
    ray = pytest.importorskip("ray")
    if ray.is_initialized():  # an earlier test's local instance, started in this process
        ray.shutdown()
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    ray_bin = str(Path(sys.executable).parent / "ray")
    # its own temp dir (short: Ray's socket paths must fit), so that the machine's record
    # of its latest cluster (what --address auto reads) is left alone
    temp = tempfile.mkdtemp(prefix="dwray", dir="/tmp")
    # the head's workers run in the head's folder, not the driver's: a model file the
    # driver names by a relative path is not where they look, unless it is shipped
    (tmp_path / "head").mkdir()
    head = subprocess.Popen([ray_bin, "start", "--head", "--block", f"--port={port}",
                             "--num-cpus=2", "--include-dashboard=false",
                             "--disable-usage-stats", f"--temp-dir={temp}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True, cwd=tmp_path / "head")
    address = f"127.0.0.1:{port}"
    try:
        deadline = time.time() + 120
        while subprocess.run([ray_bin, "status", f"--address={address}"],
                             capture_output=True).returncode != 0:
            assert time.time() < deadline and head.poll() is None, "the Ray head did not start"
            time.sleep(0.5)
        spec = tmp_path / "spec.json"
        spec.write_text(json.dumps(SPEC))
        learned = importlib.util.find_spec("stable_baselines3") is not None
        if learned:
            from dwenv.models import MODELS_DIR

            (tmp_path / "driver" / "models").mkdir(parents=True)
            for ext in ("zip", "json"):
                shutil.copy(MODELS_DIR / f"ppo_paper4.{ext}",
                            tmp_path / "driver" / "models" / f"m.{ext}")
            (tmp_path / "driver" / "model.json").write_text(json.dumps(MODEL_SPEC))
        res = subprocess.run([sys.executable, "-m", "dwenv.cli", "sweep", str(spec), "--out",
                              str(tmp_path / "cluster"), "--address", address,
                              "--no-progress"], capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stderr[-2000:]
        # RAY_ADDRESS, as `ray job submit` sets it, is joined the same way
        env = {**os.environ, "RAY_ADDRESS": address}
        res = subprocess.run([sys.executable, "-m", "dwenv.cli", "sweep", str(spec), "--out",
                              str(tmp_path / "env"), "--no-progress"], capture_output=True,
                             text=True, timeout=600, env=env)
        assert res.returncode == 0, res.stderr[-2000:]
        if learned:  # a learned model from a file of the driver's, by a relative path
            res = subprocess.run([sys.executable, "-m", "dwenv.cli", "sweep", "model.json",
                                  "--out", "model_out", "--address", address, "--no-progress"],
                                 capture_output=True, text=True, timeout=600,
                                 cwd=tmp_path / "driver")
            assert res.returncode == 0, res.stderr[-2000:]
    finally:
        os.killpg(head.pid, signal.SIGKILL)
        head.wait(timeout=60)
        shutil.rmtree(temp, ignore_errors=True)
    serial = run_sweep(SPEC, tmp_path / "serial", workers=1, progress=False)
    for folder in ("cluster", "env"):
        joined = read_lines(tmp_path / folder / "cells.jsonl")
        by_key = {r["cell"]: r for r in joined}
        assert len(joined) == 12
        assert _strip([by_key[r["cell"]] for r in serial]) == _strip(serial)
    if learned:  # the shipped model flew what the driver's file flies in-process
        joined = read_lines(tmp_path / "driver" / "model_out" / "cells.jsonl")
        here = os.getcwd()
        try:
            os.chdir(tmp_path / "driver")
            serial = run_sweep(MODEL_SPEC, tmp_path / "model_serial", workers=1,
                               progress=False)
        finally:
            os.chdir(here)
        assert len(joined) == 1 and _strip(joined) == _strip(serial)
        assert joined[0]["model_sha256"] == serial[0]["model_sha256"]
    # a cluster that is not there is a prompt error (ray.init alone would retry without
    # end), not a hang or a silent local run
    res = subprocess.run([sys.executable, "-m", "dwenv.cli", "sweep", str(spec), "--out",
                          str(tmp_path / "none"), "--address", address, "--no-progress"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and f"no Ray cluster answers at {address}" in res.stderr
    assert not (tmp_path / "none" / "cells.jsonl").exists()
    res = subprocess.run([sys.executable, "-m", "dwenv.cli", "sweep", str(spec), "--out",
                          str(tmp_path / "none"), "--no-progress"], capture_output=True,
                         text=True, timeout=120, env={**os.environ, "RAY_ADDRESS": address})
    assert res.returncode == 2 and f"no Ray cluster answers at {address}" in res.stderr
    with pytest.raises(ValueError, match=r"address = 'head:port': expected 'auto', HOST:PORT"):
        check_cluster("head:port")


def test_a_local_sweep_starts_its_own_instance_beside_a_stale_cluster_record(tmp_path):
    """A `ray start` head killed without `ray stop` leaves its address recorded
    (``ray_current_cluster`` in Ray's temp dir), and a plain ``ray.init`` would join that
    dead head; without --address the sweep starts an instance of its own."""
    pytest.importorskip("ray")
    temp = tempfile.mkdtemp(prefix="dwray", dir="/tmp")  # Ray's temp dir for the child
    try:
        os.makedirs(os.path.join(temp, "ray"))
        with socket.socket() as sock:  # a port nothing listens on
            sock.bind(("127.0.0.1", 0))
            dead = f"127.0.0.1:{sock.getsockname()[1]}"
        Path(temp, "ray", "ray_current_cluster").write_text(dead)
        spec = tmp_path / "spec.json"
        spec.write_text(json.dumps({**SPEC, "policies": ["orca"]}))
        res = subprocess.run([sys.executable, "-m", "dwenv.cli", "sweep", str(spec), "--out",
                              str(tmp_path / "local"), "--workers", "2", "--no-progress"],
                             capture_output=True, text=True, timeout=600,
                             env={**{k: v for k, v in os.environ.items()
                                     if k != "RAY_ADDRESS"}, "RAY_TMPDIR": temp})
        assert res.returncode == 0, res.stderr[-2000:]
    finally:
        shutil.rmtree(temp, ignore_errors=True)
    assert len(read_lines(tmp_path / "local" / "cells.jsonl")) == 6


def test_bad_policies_stop_the_sweep_before_any_cell_with_their_own_message(tmp_path):
    """A policy that cannot be built (no such model, a bad planner parameter) is found
    before any cell flies; an error only a worker can meet (a model flown at a control
    rate it cannot keep) comes back as its own ValueError, not as Ray's traceback."""
    base = {"scenario": "random", "scenario_params": {"n": 3}, "max_time": 1.0}
    for policies, grid, message in (
            (["orca", "ppo:/nonexistent/model.zip"], {}, "no such file and no committed"),
            (["orca"], {"planner.tau": [0.5, -1.0]}, r"OrcaParams.tau = -1.0: must be")):
        out = tmp_path / message[:6]
        with pytest.raises(ValueError, match=message):
            run_sweep({"episodes": 2, "policies": policies, "base": base, "grid": grid},
                      out, workers=1, progress=False)
        assert read_lines(out / "cells.jsonl") == []  # nothing flew, not even the good cells
    pytest.importorskip("ray")
    pytest.importorskip("stable_baselines3")
    # ppo_paper4 acts every 5 control steps (20 Hz), not a multiple of this config's 2
    spec = {"episodes": 2, "policies": ["ppo:ppo_paper4"], "base": {**base, "action_repeat": 2}}
    with pytest.raises(ValueError, match="not a multiple of this config's action_repeat") as err:
        run_sweep(spec, tmp_path / "worker", workers=2, progress=False)
    assert type(err.value) is ValueError and "ray::" not in str(err.value)


def test_a_torn_last_line_does_not_swallow_the_next(tmp_path):
    """A kill mid-write leaves a line without its newline; the next record written after
    a resume starts a line of its own (before, it was glued to the torn one and lost)."""
    from dwenv.sweep.store import append_line

    path = tmp_path / "chunks.jsonl"
    append_line(path, {"cell": "a", "first": 0})
    with path.open("a") as fh:
        fh.write('{"cell": "b", "fir')  # the kill
    append_line(path, {"cell": "c", "first": 0})
    append_line(path, {"cell": "d", "first": 0})
    assert [r["cell"] for r in read_lines(path)] == ["a", "c", "d"]
    assert path.read_text().count("\n") == 4


def test_one_run_at_a_time_writes_a_folder(tmp_path):
    """A second run into a folder another is writing stops at once, naming it; the lock
    goes with the run (here a with-block; a killed process's lock the system drops)."""
    pytest.importorskip("fcntl")
    from dwenv.sweep.store import SweepStore

    spec = {**SPEC, "policies": ["orca"], "grid": {"r_alpha": [0.45]}}
    with SweepStore(tmp_path).writing():
        with pytest.raises(ValueError, match=rf"another run \(pid {os.getpid()}\) is writing"):
            run_sweep(spec, tmp_path, workers=1, progress=False)
    (rec,) = run_sweep(spec, tmp_path, workers=1, progress=False)  # free again
    assert rec["aggregates"]["episodes"] == 4


def test_sweep_plot_and_summary(tmp_path, capsys):
    from dwenv.cli import main

    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({**SPEC, "policies": ["orca"], "episodes": 2}))
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--plot", "--no-progress"]) == 0
    assert "6 cells" in capsys.readouterr().out
    rows = (tmp_path / "o" / "summary.csv").read_text().splitlines()
    assert len(rows) == 7 and "success_lo" in rows[0]
    assert (tmp_path / "o" / "sweep.png").stat().st_size > 10_000
    # run again: nothing is left to do, the same cells come back
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--no-progress"]) == 0
    assert len(read_lines(tmp_path / "o" / "cells.jsonl")) == 6


def test_more_workers_without_ray_names_the_extra(monkeypatch, tmp_path):
    import builtins

    real = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray" or name.startswith("ray."):
            raise ModuleNotFoundError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(ModuleNotFoundError, match=r"the 'sweep' extra .*pip install 'dwenv\[sweep\]'"):
        run_sweep({**SPEC, "grid": {"r_alpha": [0.45]}}, tmp_path, workers=2, progress=False)


def test_spec_files_in_the_repo_parse():
    root = Path(__file__).resolve().parents[1]
    for path in sorted((root / "sweeps").glob("*.toml")):
        assert load_spec(path).expand(), path


def test_tuner_space_files_in_the_repo_are_valid_studies():
    """sweeps/spaces/*.toml are dwenv tune-shape --space files: each builds a TuneConfig
    whose search space holds what the file names."""
    from dwenv.overrides import load_config_file
    from dwenv.sweep.tune import TuneConfig

    root = Path(__file__).resolve().parents[1]
    paths = sorted((root / "sweeps" / "spaces").glob("*.toml"))
    assert paths
    for path in paths:
        space = load_config_file(path)["space"]
        shape = "cylinder" if "h_alpha" in space else "sphere"  # a sphere drops h_alpha
        cfg = TuneConfig(policy="orca", shape=shape, space=space)
        assert set(cfg.search_space()) == set(space), path


def test_table1_runs_without_ray_and_takes_orca_jet(monkeypatch, tmp_path, capsys):
    import importlib.util

    from dwenv.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "ray" else real(name, *a))
    assert main(["table1", "--episodes", "1", "--planners", "orca_jet", "--set", "max_time=1",
                 "--out", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert "ray is not installed: running in this process" in cap.err
    assert "on 1 worker(s)" in cap.out and "orca_jet" in cap.out
    rows = json.loads((tmp_path / "table1.json").read_text())["rows"]
    assert [r["planner"] for r in rows] == ["orca_jet"] * 4
    assert rows[0]["paper_success_rate"] is None  # the paper has no orca_jet


def test_sweep_plot_without_shapes_draws_success_over_the_swept_setting(tmp_path, monkeypatch):
    """A sweep that varies no shape gets one chart, success over its numeric setting with a
    line per policy, not a heat map of one tile per cell."""
    import matplotlib.figure

    from dwenv.sweep.plot import plot_sweep

    spec = {"episodes": 2, "policies": ["orca", "flocking"],
            "base": {"scenario": "random", "max_time": 1.0},
            "grid": {"scenario_params.n": [3, 4, 5]}}
    records = run_sweep(spec, tmp_path / "o", workers=1, progress=False)
    seen = {}

    def keep(fig, *args, **kwargs):
        seen["axes"] = fig.axes
        return real(fig, *args, **kwargs)

    real = matplotlib.figure.Figure.savefig
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    assert plot_sweep(records, tmp_path / "p.png").stat().st_size > 10_000
    (ax,) = seen["axes"]
    assert ax.get_xlabel() == "scenario_params.n"
    lines = {t.get_text() for t in ax.get_legend().get_texts()}
    assert lines == {"policy orca", "policy flocking"}
    xs = sorted(set(np.round(np.concatenate([ln.get_xdata() for ln in ax.get_lines()
                                             if len(ln.get_xdata()) == 3]))))
    assert xs == [3.0, 4.0, 5.0]  # each line set a little aside, so equal points both show
    # no numeric setting: a bar a cell
    records = run_sweep({**spec, "grid": {"downwash_params.force_model": ["jet", "bounded"]},
                         "policies": ["orca"]}, tmp_path / "b", workers=1, progress=False)
    plot_sweep(records, tmp_path / "b.png")
    (ax,) = seen["axes"]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["force_model jet",
                                                             "force_model bounded"]
    assert "force_model" not in ax.get_title()  # what varies is not in the shared title
