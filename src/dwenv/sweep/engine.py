"""Run a sweep's cells as Ray tasks, one task per chunk of episodes, writing as they finish.

Ray is the engine: by default a local instance on all cores (no dashboard);
``address="auto"`` or ``"HOST:PORT"`` joins a running cluster, and nothing else
changes (every node needs dwenv installed). dwenv schedules nothing itself: every
chunk is submitted at once and Ray hands them to its workers. With ``workers=1`` and no
address the chunks run in this process, one after another, and Ray is not needed (so
``dwenv table1`` works without the sweep extra).

A chunk's episodes are those of the whole cell (episode k is seeded ``seed + k`` and
does not depend on which others fly beside it), so chunking changes nothing in the
results, only how the work is spread.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from dwenv.sweep.shipping import model_digest, payload
from dwenv.sweep.spec import Cell, SweepSpec, load_spec
from dwenv.sweep.store import SweepStore


def run_chunk(cell: Cell, first: int, n: int, model: dict | None = None) -> dict:
    """Fly episodes ``first .. first + n - 1`` of ``cell``; their per-episode statistics.

    ``model``: the learned model's files, shipped by the driver
    (:func:`dwenv.sweep.shipping.payload`), flown in place of ``cell.policy``'s path."""
    from dwenv import __version__
    from dwenv.evaluation import evaluate
    from dwenv.policy import make_policy
    from dwenv.sweep.shipping import materialise

    start = time.perf_counter()
    name = cell.policy if model is None else materialise(model)
    policy = make_policy(name, rule=cell.planner_rule, params=cell.planner)
    res = evaluate(policy, cell.config(), n, cell.seed + first, progress=False)
    records = []
    for r in res.records:  # renumber: episode k of the cell, seed seed + k
        records.append({**r, "episode": first + r["episode"], "base_seed": cell.seed})
    return {"cell": cell.key, "first": first, "n": n, "records": records,
            "wall_s": time.perf_counter() - start, "pid": os.getpid(),
            "host": socket.gethostname(), "dwenv_version": __version__}


def check_policies(cells: Sequence[Cell]) -> None:
    """Check each distinct policy of ``cells`` once, here (:func:`make_policy` with
    ``load=False``: a learned model is found, not loaded), so that a bad name or planner
    parameter stops the run before any cell flies, with its own message, rather than
    part-way through in a worker."""
    from dwenv.policy import make_policy

    seen = set()
    for c in cells:
        key = (c.policy, c.planner_rule, json.dumps(c.planner, sort_keys=True, default=str))
        if key not in seen:
            seen.add(key)
            make_policy(c.policy, rule=c.planner_rule, params=c.planner, load=False)


def cell_record(cell: Cell, chunks: Sequence[dict]) -> dict:
    """The record of a finished cell, from its chunks, as strict-JSON data (what
    ``cells.jsonl`` holds and a resumed sweep reads back)."""
    from dwenv.evaluation import aggregate
    from dwenv.provenance import dumps, provenance

    records = [r for c in sorted(chunks, key=lambda c: c["first"]) for r in c["records"]]
    record = {"cell": cell.key, **cell.label(), **provenance(cell.config()),
              "episodes": cell.episodes, "seed": cell.seed, "planner": cell.planner,
              "aggregates": aggregate(records), "records": records,
              "wall_s": sum(c["wall_s"] for c in chunks)}
    digests = {c["model_sha256"] for c in chunks if "model_sha256" in c}
    if digests:  # a learned policy: which files it flew (one set: see check_resumable)
        record["model_sha256"] = digests.pop()
    return json.loads(dumps(record, indent=None))


def check_resumable(cells: Sequence[Cell], digests: dict[str, str | None],
                    done: dict[str, dict], chunks_done: dict, out) -> None:
    """Refuse to resume cells, or chunks, that a learned policy flew with other files than
    it has now (its ``.zip`` retrained at the same path): their episodes are not this
    model's, and joining them to new ones would give a record of neither."""
    for c in cells:
        now = digests.get(c.policy)
        if now is None:
            continue
        earlier = [done[c.key]] if c.key in done else []
        earlier += [ch for (key, _), ch in chunks_done.items() if key == c.key]
        for rec in earlier:
            was = rec.get("model_sha256")
            if was is not None and was != now:
                raise ValueError(
                    f"out = {str(out)!r}: cell {c.key} ({c.policy}) was flown with model "
                    f"files of SHA-256 {was[:12]}..., and {c.policy[4:]!r} is now "
                    f"{now[:12]}...: the model changed since; give another --out, or "
                    "--fresh to fly the whole sweep again")


def check_worker(chunk: dict) -> None:
    """A chunk flown by another dwenv than the driver's (a cluster node with another
    version installed) is refused: its episodes need not be this version's."""
    from dwenv import __version__

    theirs = chunk.get("dwenv_version", __version__)
    if theirs != __version__:
        raise ValueError(f"a worker on {chunk.get('host', '?')} (pid {chunk.get('pid')}) runs "
                         f"dwenv {theirs}, and this driver dwenv {__version__}: install "
                         "the same dwenv on every node of the cluster")


# how long a cluster's head may take to accept a connection before it counts as absent
CONNECT_TIMEOUT_S = 10.0


def check_cluster(address: str, timeout: float = CONNECT_TIMEOUT_S) -> str:
    """The ``HOST:PORT`` behind ``address`` (``"auto"``: the latest ``ray start`` on this
    machine, as Ray finds it; ``"ray://HOST:PORT"``: a Ray Client server), once a TCP
    connection to it succeeds. ``ray.init`` itself retries an absent head without end.

    Raises:
        ValueError: ``address`` is not ``"auto"``, ``HOST:PORT`` or ``ray://HOST:PORT``.
        ConnectionError: nothing answers there within ``timeout`` seconds, or ``"auto"``
            finds no cluster.
    """
    hostport = address
    if address == "auto":
        try:
            from ray._private.services import canonicalize_bootstrap_address_or_die
        except ImportError:  # another Ray layout: leave the search to ray.init
            return address
        try:
            hostport = canonicalize_bootstrap_address_or_die("auto")
        except ConnectionError as exc:
            raise ConnectionError(f"address 'auto': {exc}") from None
    hostport = hostport.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not (sep and host and port.isdigit()):
        raise ValueError(f"address = {address!r}: expected 'auto', HOST:PORT or "
                         "ray://HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        where = hostport if hostport == address else f"{hostport} (from {address!r})"
        raise ConnectionError(
            f"no Ray cluster answers at {where} within {timeout:g} s "
            f"({exc.strerror or exc}): start one there with `ray start --head`, or leave "
            "out the address to run on a local instance") from None
    return hostport


def _ray(address: str | None, workers: int | None):
    try:
        import ray
    except ModuleNotFoundError:
        raise ModuleNotFoundError("sweeps on more than one worker need the 'sweep' extra "
                                  "(ray is missing): pip install 'dwenv[sweep]'") from None
    if not ray.is_initialized():
        # Ray's own convention: RAY_ADDRESS names the cluster a driver joins (a `ray job
        # submit` entrypoint has it set), unless an address is given
        address = address or os.environ.get("RAY_ADDRESS") or None
        if address:
            check_cluster(address)
            ray.init(address=address, configure_logging=False, log_to_driver=False)
        else:
            # "local": always a new instance of its own, never a cluster that `ray start`
            # left recorded on this machine (running, or stale after a kill)
            ray.init(address="local", num_cpus=workers or os.cpu_count(), include_dashboard=False,
                     configure_logging=False, log_to_driver=False)
    return ray


def run_sweep(spec: SweepSpec | str | Path | dict, out: str | Path, *,
              workers: int | None = None, address: str | None = None, progress: bool = True,
              on_cell: Callable[[dict], None] | None = None) -> list[dict]:
    """Run every cell of ``spec`` not yet in ``out``; return every cell's record.

    ``spec`` is a :class:`SweepSpec`, a spec file or a dict; the rest is as
    :func:`run_cells`.
    """
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    return run_cells(spec.expand(), out, chunk=spec.chunk, workers=workers, address=address,
                     progress=progress, on_cell=on_cell)


def run_cells(cells: Sequence[Cell], out: str | Path, *, chunk: int = 50,
              workers: int | None = None, address: str | None = None, progress: bool = True,
              on_cell: Callable[[dict], None] | None = None) -> list[dict]:
    """Run every cell not yet in ``out``; return every cell's record, in ``cells``' order.

    Args:
        cells: The cells (:meth:`SweepSpec.expand`, or built directly as Table 1 does).
        out: The output folder (``cells.jsonl``, ``chunks.jsonl``); a folder that holds
            an earlier run of the same cells resumes it.
        chunk: Episodes per task.
        workers: Ray workers on this machine (default: all cores); 1 without ``address``
            runs in this process, without Ray.
        address: A Ray cluster to join instead of starting one (``"auto"``,
            ``"HOST:PORT"``).
        progress: tqdm bars over cells and episodes.
        on_cell: Called with each cell's record as it is written.

    Returns:
        The records of all the cells, in their order.
    """
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"workers = {workers!r}: must be an integer >= 1")
    store = SweepStore(out)
    with store.writing():  # one run a folder
        return _run_cells(cells, store, chunk, workers, address, progress, on_cell)


def _run_cells(cells, store, chunk, workers, address, progress, on_cell) -> list[dict]:
    from tqdm import tqdm

    done = store.finished_cells()
    chunks_done = store.finished_chunks()
    todo = [c for c in cells if c.key not in done]
    jobs = [(c, first, min(chunk, c.episodes - first)) for c in todo
            for first in range(0, c.episodes, chunk)
            if (c.key, first) not in chunks_done]
    have: dict[str, list[dict]] = {c.key: [chunks_done[(c.key, f)]
                                           for f in range(0, c.episodes, chunk)
                                           if (c.key, f) in chunks_done] for c in todo}
    by_key = {c.key: c for c in cells}
    # the learned models still to fly: their files' digests (a finished sweep whose model
    # file is gone since still reads back), checked against what they flew before
    digests = {p: model_digest(p) for p in dict.fromkeys(c.policy for c in todo)
               if p.startswith("ppo:")}
    check_resumable(cells, digests, done, chunks_done, store.out)
    bar_cells = tqdm(total=len(cells), initial=len(cells) - len(todo), desc="cells",
                     unit="cell", disable=not progress, position=0)
    total_ep = sum(c.episodes for c in cells)
    bar_ep = tqdm(total=total_ep, desc="episodes", unit="ep", disable=not progress, position=1,
                  initial=total_ep - sum(c.episodes for c in todo)
                  + sum(ch["n"] for v in have.values() for ch in v))

    def finish(chunk: dict) -> None:
        check_worker(chunk)
        digest = digests.get(by_key[chunk["cell"]].policy)
        if digest is not None:
            chunk["model_sha256"] = digest
        store.add_chunk(chunk)
        bar_ep.update(chunk["n"])
        key = chunk["cell"]
        have[key].append(chunk)
        cell = by_key[key]
        if sum(c["n"] for c in have[key]) == cell.episodes:
            record = cell_record(cell, have[key])
            store.add_cell(record)
            done[key] = record
            bar_cells.update(1)
            if on_cell is not None:
                on_cell(record)

    # cells whose every chunk finished before a kill, but whose record was not written
    for c in todo:
        if c.key not in done and sum(ch["n"] for ch in have[c.key]) == c.episodes:
            record = cell_record(c, have[c.key])
            store.add_cell(record)
            done[c.key] = record
            bar_cells.update(1)
    jobs = [j for j in jobs if j[0].key not in done]
    check_policies([j[0] for j in jobs])
    if jobs:
        if workers == 1 and address is None:
            for cell, first, n in jobs:
                finish(run_chunk(cell, first, n))
        else:
            ray = _ray(address, workers)
            remote = ray.remote(num_cpus=1)(run_chunk)
            # a model file of the driver's travels through the object store, once
            shipped = {}
            for p in dict.fromkeys(job[0].policy for job in jobs):
                files = payload(p)
                if files is not None:
                    shipped[p] = ray.put(files)
            pending = [remote.remote(*job, shipped.get(job[0].policy)) for job in jobs]
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                try:
                    result = ray.get(ready[0])
                except ray.exceptions.RayTaskError as exc:  # a bad input found on a worker:
                    if isinstance(exc.cause, ValueError):  # its own message, not Ray's trace
                        raise exc.cause from None
                    raise
                finish(result)
    bar_ep.close()
    bar_cells.close()
    return [done[c.key] for c in cells]
