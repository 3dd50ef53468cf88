"""Human mode at N = 20: does the episode play at real time, and at how many frames a second?

    python benchmarks/bench_render.py [--seconds 10] [--policy orca]

Flies the paper scenario (20 UAVs) in ``render_mode="human"`` for ``--seconds`` of
simulated time with the Agg backend standing in for a window (no display is needed:
``Viewer.show`` is replaced by a no-op, every frame is still drawn in full), and prints
the real-time factor (simulated seconds per wall second; 1.00 is real time), the frames
drawn and dropped, and the cost of one frame and of one step. Also prints a frame's cost
with rgb_array, which has no pacing.
"""

from __future__ import annotations

import argparse
import os
import time

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

import dwenv  # noqa: E402
from dwenv.policy import make_policy  # noqa: E402
from dwenv.rendering import viewer as viewer_mod  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--policy", default="orca")
    a = ap.parse_args()
    os.environ.setdefault("DISPLAY", ":bench")  # the viewer checks for one; Agg draws anyway
    viewer_mod.Viewer.show = lambda self: None
    env = dwenv.parallel_env(render_mode="human", max_time=a.seconds + 1.0)
    policy = make_policy(a.policy)
    env.reset(seed=0)
    policy.reset(env.config, env.core_state)
    steps = int(round(a.seconds / env.config.dt))
    t0 = time.perf_counter()
    for _ in range(steps):
        act = policy.act(env.config, env.core_state)[0]
        env.step({ag: act[i] for i, ag in enumerate(env.possible_agents) if ag in env.agents})
        if not env.agents:
            break
    wall = time.perf_counter() - t0
    sim = float(env.core_state.t[0])
    p = env._pacer
    print(f"human mode, N = {env.config.n_uavs}, policy {a.policy}: {sim:.2f} s simulated in "
          f"{wall:.2f} s wall, real-time factor {sim / wall:.2f}; frames drawn {p.drawn} "
          f"({p.drawn / wall:.1f} per wall second), dropped {p.dropped}, "
          f"render_fps cap {env.metadata['render_fps']}")
    env.close()
    env = dwenv.parallel_env(render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    zero = {ag: np.zeros(3, np.float32) for ag in env.agents}
    for _ in range(100):
        env.step(zero)
    t0 = time.perf_counter()
    for _ in range(10):
        env.render()
    frame = (time.perf_counter() - t0) / 10
    t0 = time.perf_counter()
    for _ in range(200):
        env.step(zero)
    step = (time.perf_counter() - t0) / 200
    print(f"one 1280x720 frame {frame * 1e3:.0f} ms; one env step {step * 1e3:.2f} ms "
          f"(dt = {env.config.dt * 1e3:.0f} ms)")


if __name__ == "__main__":
    main()
