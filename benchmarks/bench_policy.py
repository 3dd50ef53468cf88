"""Network cost of a learned policy's decision: ``predict_rows`` at the block size in use.

Run: ``python benchmarks/bench_policy.py [--repeats R]``. One thread. For two committed
networks (``distilled_sets``, the Deep Sets network under model (a), and
``residual_orca_jet_fade``, a flat MLP) it times one call of
``dwenv.learned.predict_rows`` on 20, 30, 100, 400 and 2000 rows (one paper episode at
N = 20 and 30, one swarm of 100, 20 and 100 paper episodes) with ``ROW_BLOCK`` rows a
block, against blocks of 256 rows (the size until the thirty-fourth session), and says
whether the two give the same floats on this machine: BLAS picks its kernel by the
matrix's size, so that is a fact of the machine, not of the code (a fixed block is what
makes a row's action independent of the rows beside it). Times are the best of
``--repeats`` calls. The last row times model (a)'s whole decision (``SB3Policy.act``:
its network and every layer over it, the shield, pair braking, goal yielding ...) on the
``swarm`` scenario at ``--swarm`` UAVs (default 1000), the mean over ``--steps`` control
steps of the show after 5 left out (`..._capped` on the tree before pair braking and
goal yielding were compiled: 173.6 ms a step at N = 1000, against 20.9 ms after; most of
the difference those layers' ``N x N`` numpy tables).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROWS = (20, 30, 100, 400, 2000)
OLD_BLOCK = 256


def best_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20, help="calls timed per row")
    parser.add_argument("--swarm", type=int, default=1000, help="UAVs of the swarm row")
    parser.add_argument("--steps", type=int, default=30, help="steps timed in the swarm row")
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    from dwenv import learned
    from dwenv.learned import SB3Policy, predict_rows

    block = learned.ROW_BLOCK
    print(f"ROW_BLOCK = {block}; times in ms, the best of {args.repeats} calls, one thread")
    print(f"{'network':>24} {'rows':>6} {f'block {block}':>10} {f'block {OLD_BLOCK}':>10} "
          f"{'same floats':>12}")
    for name in ("distilled_sets", "residual_orca_jet_fade"):
        model = SB3Policy(name).model
        width = model.observation_space.shape[0]
        rows_all = np.random.default_rng(0).normal(size=(max(ROWS), width)).astype(np.float32)
        for m in ROWS:
            rows = rows_all[:m]
            try:
                learned.ROW_BLOCK = OLD_BLOCK
                old = best_ms(lambda r=rows, mdl=model: predict_rows(mdl, r), args.repeats)
                old_act = predict_rows(model, rows)
            finally:
                learned.ROW_BLOCK = block
            new = best_ms(lambda r=rows, mdl=model: predict_rows(mdl, r), args.repeats)
            same = np.array_equal(predict_rows(model, rows), old_act)
            print(f"{name:>24} {m:>6} {new:>10.3f} {old:>10.3f} {'yes' if same else 'NO':>12}")
    swarm_row(MODEL_A, args.swarm, args.steps)


MODEL_A = ("distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal_governed"
           "_floor")


def swarm_row(name: str, n: int, steps: int) -> None:
    """Mean ms of ``SB3Policy.act`` on the swarm show at ``n`` UAVs (docstring)."""
    import dwenv
    from dwenv.core import engine
    from dwenv.evaluation import no_reward
    from dwenv.learned import SB3Policy

    cfg = dwenv.EnvConfig(scenario="swarm", scenario_params={"n": n}, max_time=60.0,
                          terminate_on_collision=False)
    policy = SB3Policy(name)
    state = engine.reset(cfg, [np.random.default_rng(0)])
    policy.reset(cfg, state)
    total = 0.0
    for k in range(steps + 5):
        t0 = time.perf_counter()
        action = policy.act(cfg, state)
        if k >= 5:  # the first steps compile and warm the caches
            total += time.perf_counter() - t0
        state = engine.step(cfg, state, action, reward_fn=no_reward)[0]
    print(f"model (a) ({name}), SB3Policy.act on the swarm at N = {n}: "
          f"{total / steps * 1e3:.1f} ms a step (mean of {steps})")


if __name__ == "__main__":
    main()
