"""Planner step time: ORCA (spheres, cylinders) and flocking, against RVO2-3D's C++ figures.

Run: ``python benchmarks/bench_planners.py [--steps S]``. One thread. Each planner is
timed on its own step only (neighbour search, planes and LP for ORCA), with the UAVs
moved holonomically between steps as the reference simulator moves its agents:
N = 20 on the ``paper`` scenario, N = 1000 on a sphere swap (radius 6 m, neighbours about 0.7 m apart).
At N = 1000 ORCA is timed twice: searching its neighbours afresh each step, and through
neighbour lists kept across steps (``+lists``, as the env's state keeps them).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from dwenv.baselines.flocking import FlockingParams, flocking_command  # noqa: E402
from dwenv.baselines.orca import orca_velocities, preferred_velocity  # noqa: E402
from dwenv.core.neighbor_list import NeighborMemo  # noqa: E402
from dwenv.scenarios import PaperScenario, SwapScenario  # noqa: E402
from dwenv.shapes import Shape  # noqa: E402

# RVO2-3D (C++, one thread) on this machine class, per step (issue #4).
REFERENCE_US = {20: "22", 1000: "3,400-4,000"}
TARGET_FACTOR = 2.0


def run(kind: str, start, goal, steps: int, dt=0.01, v_max=1.5, memo=None) -> float:
    """Mean microseconds per planner step (ORCA's neighbours through ``memo``'s lists,
    kept across steps as the env's state keeps them, where one is given)."""
    pos = np.asarray(start, float)[None]
    goal = np.asarray(goal, float)[None]
    vel = np.zeros_like(pos)
    shape = Shape("sphere", 0.45) if kind != "orca-cylinder" else Shape("cylinder", 0.45, 1.2)
    tau = shape.r_alpha / v_max
    total = 0.0
    for k in range(steps + 1):
        pref = preferred_velocity(pos, goal, v_max, dt, None)
        t0 = time.perf_counter()
        if kind == "flocking":
            acc = flocking_command(pos, vel, goal, shape, FlockingParams())
            new = vel + acc * dt
        else:
            new, _ = orca_velocities(pos, vel, pref, shape, v_max, tau, dt, memo=memo)
        if k:  # the first step compiles
            total += time.perf_counter() - t0
        vel = new
        pos = pos + vel * dt
    return 1e6 * total / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    paper = PaperScenario().sample(np.random.default_rng(0))
    sphere = SwapScenario(n=1000, radius=6.0, centre=(0, 0, 10.0), sphere=True,
                          jitter=0.0).sample(np.random.default_rng(0))
    print(f"{'planner':<22}{'N':>6}{'us/step':>12}{'RVO2-3D us/step':>18}{'ratio':>8}")
    for kind in ("orca-sphere", "orca-cylinder", "flocking"):
        for n, sample, steps in ((20, paper, args.steps), (1000, sphere, max(20, args.steps // 10))):
            if kind == "flocking" and n == 1000:
                steps = 5  # all-pairs numpy: slow at N = 1000, and not the target
            us = run(kind, sample.start, sample.goal, steps)
            ref = REFERENCE_US[n]
            fastest = float(ref.split("-")[0].replace(",", ""))
            ratio = us / fastest if kind == "orca-sphere" else float("nan")
            print(f"{kind:<22}{n:>6}{us:>12,.1f}{ref:>18}{ratio:>8.2f}")
            if kind != "flocking" and n == 1000:
                us = run(kind, sample.start, sample.goal, steps, memo=NeighborMemo())
                ratio = us / fastest if kind == "orca-sphere" else float("nan")
                print(f"{kind + ' +lists':<22}{n:>6}{us:>12,.1f}{ref:>18}{ratio:>8.2f}")
    print(f"target: ORCA (spheres) within {TARGET_FACTOR:g}x of RVO2-3D per step at N = 20 and "
          "N = 1000 (ratio against the faster end of its range)")


if __name__ == "__main__":
    main()
