"""Learned models travel with a sweep's tasks (dwenv.sweep.shipping), and a resumed
sweep refuses cells its model's old files flew. The cluster case, a worker that cannot
see the driver's file, is in test_sweep.py's ``test_a_sweep_joins_a_running_cluster``."""

from __future__ import annotations

import shutil

import pytest

pytest.importorskip("stable_baselines3")

from dwenv.models import MODELS_DIR  # noqa: E402
from dwenv.sweep import run_sweep  # noqa: E402
from dwenv.sweep.engine import check_worker  # noqa: E402
from dwenv.sweep.shipping import (  # noqa: E402
    CACHE_MAX_AGE_S,
    materialise,
    model_digest,
    payload,
    prune,
)
from dwenv.sweep.store import read_lines  # noqa: E402

BASE = {"scenario": "random", "scenario_params": {"n": 3}, "max_time": 1.0}


def _model_copy(folder, name="m", source="ppo_paper4"):
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(MODELS_DIR / f"{source}.zip", folder / f"{name}.zip")
    shutil.copy(MODELS_DIR / f"{source}.json", folder / f"{name}.json")
    return folder / f"{name}.zip"


def test_a_model_file_ships_as_bytes_and_flies_the_same_from_the_cache(tmp_path):
    path = _model_copy(tmp_path / "driver")
    policy = f"ppo:{path}"
    shipped = payload(policy)
    assert shipped["zip"] == "m.zip" and sorted(shipped["files"]) == ["m.json", "m.zip"]
    assert shipped["files"]["m.zip"] == path.read_bytes()
    assert shipped["digest"] == model_digest(policy) and len(shipped["digest"]) == 64
    name = materialise(shipped, root=tmp_path / "node")
    assert name == f"ppo:{tmp_path / 'node' / 'dwenv-models' / shipped['digest'] / 'm.zip'}"
    assert materialise(shipped, root=tmp_path / "node") == name  # once per digest
    assert model_digest(name) == shipped["digest"]  # the same files, by name and bytes
    # the cached copy flies what the original does, training arguments included
    spec = {"episodes": 2, "policies": [policy], "base": BASE}
    here = run_sweep(spec, tmp_path / "here", workers=1, progress=False)
    spec["policies"] = [name]
    there = run_sweep(spec, tmp_path / "there", workers=1, progress=False)
    assert here[0]["records"] == there[0]["records"]
    assert here[0]["model_sha256"] == there[0]["model_sha256"] == shipped["digest"]
    # a committed model ships in the package: no payload, but a digest in its records
    assert payload("ppo:ppo_paper4") is None and payload("orca") is None
    assert model_digest("ppo:ppo_paper4") == shipped["digest"]  # the same two files
    assert model_digest("orca") is None


def test_the_model_cache_forgets_models_unused_for_a_week(tmp_path):
    """Materialising a model marks its folder used and removes the cache's other model
    folders unused for longer than CACHE_MAX_AGE_S; folders not named by a digest, and
    those used within the week, stay."""
    import os
    import time

    shipped = payload(f"ppo:{_model_copy(tmp_path / 'driver')}")
    cache = tmp_path / "node" / "dwenv-models"
    now = time.time()
    old, recent, mine = ("a" * 64, "b" * 64, "not-a-model")
    for name, age in ((old, CACHE_MAX_AGE_S + 60), (recent, CACHE_MAX_AGE_S - 60),
                      (mine, 10 * CACHE_MAX_AGE_S), (shipped["digest"], 10 * CACHE_MAX_AGE_S)):
        (cache / name).mkdir(parents=True)
        (cache / name / "m.zip").write_bytes(b"x")
        os.utime(cache / name, (now - age, now - age))
    materialise(shipped, root=tmp_path / "node")
    assert sorted(p.name for p in cache.iterdir()) == sorted([recent, mine, shipped["digest"]])
    assert time.time() - (cache / shipped["digest"]).stat().st_mtime < 60  # marked used
    assert (cache / shipped["digest"] / "m.zip").read_bytes() == shipped["files"]["m.zip"]
    # prune on its own: a clock a week on removes every model folder but the one kept
    assert prune(cache, keep=recent, now=now + 2 * CACHE_MAX_AGE_S) == [
        cache / shipped["digest"]]
    assert sorted(p.name for p in cache.iterdir()) == sorted([recent, mine])


def test_a_resumed_sweep_refuses_cells_of_a_model_since_replaced(tmp_path):
    path = _model_copy(tmp_path / "driver")
    spec = {"episodes": 2, "policies": ["orca", f"ppo:{path}"], "base": BASE}
    out = tmp_path / "out"
    first = run_sweep(spec, out, workers=1, progress=False)
    assert "model_sha256" not in first[0] and first[1]["model_sha256"] == model_digest(
        f"ppo:{path}")
    assert all("model_sha256" in ch for ch in read_lines(out / "chunks.jsonl")
               if ch["cell"] == first[1]["cell"])
    assert run_sweep(spec, out, workers=1, progress=False) == first  # unchanged: resumed
    _model_copy(tmp_path / "driver", source="residual_orca_sphere")  # retrained in place
    assert run_sweep(spec, out, workers=1, progress=False) == first  # nothing left to fly
    more = {**spec, "grid": {"r_alpha": [0.45, 0.5]}}  # 0.45 is the cells above
    with pytest.raises(ValueError, match=r"cell \w{8} \(ppo:.*m\.zip\) was flown with model "
                                         r"files of SHA-256 \w{12}\.\.\., and .* is now "
                                         r"\w{12}\.\.\.: the model changed since"):
        run_sweep(more, out, workers=1, progress=False)
    assert len(read_lines(out / "cells.jsonl")) == 2  # refused before any new cell flew
    path.unlink()  # a finished sweep reads back without its model
    assert run_sweep(spec, out, workers=1, progress=False) == first


def test_a_worker_of_another_dwenv_is_refused():
    from dwenv import __version__

    check_worker({"dwenv_version": __version__, "host": "n1", "pid": 7})
    check_worker({"host": "n1"})  # a chunk journalled before workers said their version
    with pytest.raises(ValueError, match=r"a worker on n2 \(pid 9\) runs dwenv 0\.0\.1, and "
                                         rf"this driver dwenv {__version__}: install the same"):
        check_worker({"dwenv_version": "0.0.1", "host": "n2", "pid": 9})
