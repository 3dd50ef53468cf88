"""Batched evaluation of any policy: many episodes at once through the core.

``evaluate(policy, config, episodes, seed)`` flies ``episodes`` episodes of the config's
scenario in batches of B, episode ``k`` drawn from ``np.random.default_rng(seed + k)``
(the ParallelEnv's ``reset(seed=seed + k)``, SB3's ``seed + idx``), so a result does
not depend on the batch size. It returns every episode's statistics
and the aggregates (docs/BASELINES.md, "Evaluator"). ``paired_comparison`` compares two
policies flown on the same episodes.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dwenv.config import EnvConfig
from dwenv.core import engine
from dwenv.core.state import take_episodes
from dwenv.provenance import provenance, write_json
from dwenv.validation import check_seed


def no_reward(config, prev, state, action, events) -> np.ndarray:
    """The evaluator needs no reward: skip computing one."""
    return np.zeros(state.dist.shape)


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion. It holds the proportion itself
    (the score interval always does; rounding alone could put 100 of 100's upper end at
    0.9999999999999999, below it, and the plots' error bars would go negative)."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (min(max(0.0, centre - half), p), max(min(1.0, centre + half), p))


def mean_interval(values, z: float = 1.96) -> tuple[float, float, float]:
    """Mean and its 95% normal-approximation interval ``mean +- z s / sqrt(n)``."""
    x = np.asarray([v for v in values if v is not None], dtype=float)
    if x.size == 0:
        return (math.nan, math.nan, math.nan)
    m = float(x.mean())
    if x.size == 1:
        return (m, math.nan, math.nan)
    half = z * float(x.std(ddof=1)) / math.sqrt(x.size)
    return (m, m - half, m + half)


@dataclass(frozen=True)
class EvalResult:
    """Per-episode records and their aggregates."""

    records: list[dict]
    aggregates: dict
    config: object = None  # the EnvConfig flown (written into the JSON)

    def save(self, out_dir, name: str = "eval", extra: dict | None = None) -> list[Path]:
        """Write ``{name}_episodes.csv`` and ``{name}.json`` into ``out_dir``.

        The JSON is strict (``null`` for a missing value, never NaN) and carries the
        dwenv version and the whole config; each CSV row carries its episode's own seed
        (``seed``), so ``dwenv record --seed`` re-flies it.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        csv_path = out / f"{name}_episodes.csv"
        keys = [k for k in self.records[0] if k != "path_length"] + ["mean_path_length"]
        with csv_path.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=keys)
            w.writeheader()
            for r in self.records:
                row = {k: r[k] for k in keys if k in r}
                row["mean_path_length"] = float(np.mean(r["path_length"]))
                for k in ("collided_uavs", "stuck_uavs"):
                    row[k] = " ".join(map(str, r[k]))
                w.writerow(row)
        json_path = write_json(out / f"{name}.json", {
            **provenance(self.config), **(extra or {}), "aggregates": self.aggregates})
        return [csv_path, json_path]


def aggregate(records: list[dict]) -> dict:
    """Success rate (Wilson interval), transition time over successes (mean, interval),
    collision and stuck rates, downwash exposure."""
    n = len(records)
    succ = sum(r["success"] for r in records)
    lo, hi = wilson_interval(succ, n)
    tt = mean_interval([r["transition_time"] for r in records if r["success"]])
    collided = sum(r["collisions"] > 0 for r in records)
    stuck = sum(bool(r["stuck_uavs"]) for r in records)
    c_lo, c_hi = wilson_interval(collided, n)
    return {
        "episodes": n,
        "success_rate": succ / n if n else math.nan,
        "success_ci95": [lo, hi],
        "transition_time_mean": tt[0],
        "transition_time_ci95": [tt[1], tt[2]],
        "collision_rate": collided / n if n else math.nan,
        "collision_ci95": [c_lo, c_hi],
        "stuck_rate": stuck / n if n else math.nan,
        "dw_exposure_mean": mean_interval([r["dw_exposure"] for r in records])[0],
        "dw_peak_mean": mean_interval([r["dw_peak"] for r in records])[0],
        "dw_max_drop_mean": mean_interval([r["dw_max_drop"] for r in records])[0],
        "min_separation_mean": mean_interval([r["min_separation"] for r in records])[0],
    }


def paired_comparison(a: list[dict], b: list[dict], z: float = 1.96) -> dict:
    """Compare the successes of two policies flown on the same episodes.

    Pairs are matched by ``(seed, episode)``. The test is McNemar's exact test: under
    "neither policy is better", the episodes only one of them wins are a fair coin, so
    the two-sided p-value is the binomial tail of the smaller count, doubled. The
    difference ``(only_a - only_b) / n`` gets the normal-approximation interval of a
    paired difference of proportions.

    Args:
        a, b: Per-episode records (``EvalResult.records``) of the same episodes.

    Returns:
        Counts (``both``, ``only_a``, ``only_b``, ``neither``), ``difference`` (success
        rate of a minus b), ``difference_ci95`` and ``p_value``.
    """
    key_a = {(r["seed"], r["episode"]): bool(r["success"]) for r in a}
    key_b = {(r["seed"], r["episode"]): bool(r["success"]) for r in b}
    if key_a.keys() != key_b.keys() or len(key_a) != len(a) or len(key_b) != len(b):
        raise ValueError("paired_comparison needs the same episodes (seed, episode) in a and b, "
                         f"each once: got {len(a)} and {len(b)} records, "
                         f"{len(key_a.keys() & key_b.keys())} in common")
    n = len(key_a)
    if n == 0:
        raise ValueError("paired_comparison needs at least one episode")
    both = sum(key_a[k] and key_b[k] for k in key_a)
    only_a = sum(key_a[k] and not key_b[k] for k in key_a)
    only_b = sum(key_b[k] and not key_a[k] for k in key_a)
    discordant = only_a + only_b
    tail = sum(math.comb(discordant, i) for i in range(min(only_a, only_b) + 1))
    p_value = min(1.0, 2.0 * tail / 2.0**discordant) if discordant else 1.0
    diff = (only_a - only_b) / n
    half = z * math.sqrt(max(discordant - (only_a - only_b) ** 2 / n, 0.0)) / n
    return {"episodes": n, "both": both, "only_a": only_a, "only_b": only_b,
            "neither": n - both - only_a - only_b, "difference": diff,
            "difference_ci95": [diff - half, diff + half], "p_value": p_value}


def evaluate(policy, config: EnvConfig, episodes: int = 100, seed: int = 0,
             batch_size: int = 100, progress: bool = True, desc: str = "eval") -> EvalResult:
    """Fly ``episodes`` episodes of ``config`` with ``policy`` and summarise them.

    Args:
        policy: A :class:`dwenv.policy.Policy`.
        config: The env config (scenario, shape, downwash, success criterion ...).
        episodes: Number of episodes.
        seed: Episode ``k`` is drawn from ``np.random.default_rng(seed + k)``.
        batch_size: Episodes flown at once through the batched core.
        progress: Show a tqdm bar over episodes.
    """
    from tqdm import tqdm

    for name, value, lo in (("episodes", episodes, 1), ("batch_size", batch_size, 1)):
        if not (isinstance(value, int) and value >= lo):
            raise ValueError(f"{name} = {value!r}: must be an integer >= {lo}")
    seed = check_seed("seed", seed, optional=False)
    records: list[dict] = []
    bar = tqdm(total=episodes, desc=desc, disable=not progress, leave=False)
    compacts = hasattr(policy, "compact")
    for first in range(0, episodes, batch_size):
        ks = np.arange(first, min(episodes, first + batch_size))
        state = engine.reset(config, [np.random.default_rng(seed + int(k)) for k in ks])
        policy.reset(config, state)
        summaries: dict[int, dict] = {}
        while True:
            n_done = int(state.done.sum())
            if n_done == len(ks) or (compacts and n_done):
                for b in np.flatnonzero(state.done):
                    summaries[int(ks[b])] = engine.episode_summary(config, state, int(b))
                bar.update(len(records) + len(summaries) - bar.n)
                if n_done == len(ks):
                    break
                # Finished episodes leave the batch (each episode's floats do not depend
                # on which others fly beside it, so nothing changes but the cost).
                keep = np.flatnonzero(~state.done)
                ks = ks[keep]
                state = take_episodes(state, keep)
                policy.compact(keep)
            else:
                bar.update(len(records) + len(summaries) + n_done - bar.n)
            action = policy.act(config, state)
            state, _, _ = engine.step(config, state, action, reward_fn=no_reward)
        for k in sorted(summaries):
            records.append({"episode": k, "seed": seed + k, "base_seed": seed,
                            **summaries[k]})
    bar.close()
    return EvalResult(records=records, aggregates=aggregate(records), config=config)
