"""Learned models travel with a sweep's tasks, and say which files they are.

A ``ppo:PATH`` policy names a file on the driver's disk, which a Ray worker on another
node does not have, and which a worker of a ``ray start`` cluster, even on this machine,
looks for from the head's working folder, not the driver's (a relative path then fails,
or finds another file). So the driver reads the model once, its ``.zip`` and the
training arguments beside it (what :class:`dwenv.learned.SB3Policy` reads), and puts
them in Ray's object store; each worker writes them once into a cache folder named by
their digest and flies the model from there (:func:`materialise`). A committed model
(``ppo:NAME``) ships inside the package every node has installed, and flies from there.

The digest (:func:`model_digest`, SHA-256 over the files' bytes) goes into
every chunk and cell record a learned policy flies, so that a sweep resumed after its
model's file was replaced does not join the new model's episodes to the old one's.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import string
import tempfile
import time
from pathlib import Path

CACHE_DIR = "dwenv-models"  # under the system's temp folder, one folder a digest
CACHE_MAX_AGE_S = 7 * 86400  # a model's folder unused for a week is removed


def model_files(policy: str) -> dict[str, Path] | None:
    """The files a ``ppo:`` policy flies, by the names they take beside one another
    (``{"m.zip": ..., "m.json": ...}``: the weights and their training arguments, where
    there are any); ``None`` for a scripted planner."""
    if not policy.startswith("ppo:"):
        return None
    from dwenv.learned import training_args_file
    from dwenv.models import resolve

    name = policy[4:]
    weights = resolve(name)
    files = {weights.name: weights}
    found = training_args_file(name)
    if found is not None:
        files[weights.with_suffix(".json").name] = found[0]
    return files


def _digest(contents: dict[str, bytes]) -> str:
    """SHA-256 (hex) of a model's files by their contents and roles (weights, training
    arguments), not their names: one model copied under another name has one digest."""
    h = hashlib.sha256()
    for name in sorted(contents, key=lambda n: not n.endswith(".zip")):  # weights first
        data = contents[name]
        h.update(f"{'weights' if name.endswith('.zip') else 'args'}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


def model_digest(policy: str) -> str | None:
    """The digest of the files :func:`model_files` names; ``None`` for a planner."""
    files = model_files(policy)
    if files is None:
        return None
    return _digest({name: path.read_bytes() for name, path in files.items()})


def is_committed(policy: str) -> bool:
    """Whether ``ppo:NAME`` is a committed model (it ships in the package)."""
    from dwenv.models import committed_name

    return policy.startswith("ppo:") and committed_name(policy[4:]) is not None


def payload(policy: str) -> dict | None:
    """What a worker needs to fly a ``ppo:PATH`` model from a file of the driver's: its
    files' bytes and their digest. ``None`` for planners and committed models."""
    if not policy.startswith("ppo:") or is_committed(policy):
        return None
    # read once: the digest is of the very bytes sent, even if the file changes meanwhile
    contents = {name: path.read_bytes() for name, path in model_files(policy).items()}
    zip_name = next(n for n in contents if n.endswith(".zip"))
    return {"digest": _digest(contents), "zip": zip_name, "files": contents}


def materialise(model: dict, root: str | os.PathLike | None = None) -> str:
    """Write a :func:`payload` into ``root/dwenv-models/<digest>/`` (the system's temp
    folder by default), once per digest, and return the ``ppo:`` name of its ``.zip``.
    Each file is written under a temporary name and moved into place, so workers that
    materialise the same model at once never read a half-written file."""
    cache = Path(root or tempfile.gettempdir()) / CACHE_DIR
    folder = cache / model["digest"]
    folder.mkdir(parents=True, exist_ok=True)
    os.utime(folder)  # used now: the pruning below (of any worker) keeps it
    for name, data in model["files"].items():
        target = folder / name
        if target.is_file() and target.stat().st_size == len(data):
            continue
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.")
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, target)
    prune(cache, keep=model["digest"])
    return "ppo:" + str(folder / model["zip"])


def _is_digest(name: str) -> bool:
    return len(name) == 64 and set(name) <= set(string.hexdigits.lower())


def prune(cache: str | os.PathLike, keep: str = "", now: float | None = None) -> list[Path]:
    """Remove the model folders of ``cache`` that no worker has used (each chunk that
    flies a model materialises it, which marks its folder's time) for
    :data:`CACHE_MAX_AGE_S`, except ``keep``; only folders named by a digest are
    touched. Returns those removed. A model removed while unused for a week is written
    again from its payload when next sent."""
    now = time.time() if now is None else now
    removed = []
    for sub in Path(cache).iterdir():
        if sub.name == keep or not _is_digest(sub.name) or not sub.is_dir():
            continue
        try:
            if now - sub.stat().st_mtime <= CACHE_MAX_AGE_S:
                continue
        except FileNotFoundError:  # another worker pruned it first
            continue
        shutil.rmtree(sub, ignore_errors=True)
        removed.append(sub)
    return removed
