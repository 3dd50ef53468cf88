"""Physics-step throughput of the batched core, in agent-steps per second.

Run: ``python benchmarks/bench_physics.py [--seconds S]``. One process, one thread.
UAVs are spread at the paper's density (20 UAVs in a 2 m x 2 m x 1 m box, the box
growing with N), downwash on, each with a random command. Each case's scene is those
UAVs after 0.5 s of flight on their commands (tilted and moving, about 0.4 m from their
starts), and every timed step starts from that same scene: the scene stays at the
stated density however long a case is timed (until the fourteenth session each timed
step went on from the last, so a case's scene drifted apart with its timing: at
(1, 100) 130 km across after 2 s of timing). Every case runs under the measured
default (``"jet"``) and the pre-calibration ``"bounded"`` model, in the same run. From
64 UAVs on the downwash kernel searches a column grid (``search="auto"``); those rows
are also timed with the all-pairs search beside them (the same forces, bit for bit).
The ``fleet`` rows time the mixed-fleet path (``step(..., vehicles=)``) beside the
homogeneous one under the jet. The ``quadrature`` row times the jet model's flux
integral alone over every jet each UAV of the (1, 1000) scene lies in: that case's
ceiling if the rest of the step cost nothing. The last rows time a whole env step at
N = 1000 (the ``swarm`` scenario flown to its goals: physics, collisions, statistics,
reward and the observation) against its physics step alone, on the same states. The
cases' times are the best chunk's (``time_it``); the env rows' are means over the flight.
With ``--threads T`` (T > 1) the ``threads`` rows time the step at (1, 1000) and
(1024, 20) on T threads (``dwenv.physics.threads``: the same forces bit for bit) beside
one, interleaved; every other row stays on one thread.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time


def _threads_arg() -> int:
    """``--threads``, read before numba starts its thread pool (its size is fixed then)."""
    for k, arg in enumerate(sys.argv):
        value = sys.argv[k + 1] if arg == "--threads" and k + 1 < len(sys.argv) else (
            arg.split("=", 1)[1] if arg.startswith("--threads=") else None)
        if value is not None:
            return max(1, int(value)) if value.strip().isdigit() else 1  # argparse names a bad one
    return 1


os.environ.setdefault("NUMBA_NUM_THREADS", str(_threads_arg()))

import numpy as np  # noqa: E402

from dwenv.physics import DownwashParams, QuadrotorParams, UAVState, downwash_effect, step  # noqa: E402

CASES = [(1, 20), (64, 20), (1024, 20), (1, 100), (1, 1000)]
TARGET = 2_000_000  # agent-steps/s at (1024, 20), issue #2
WARMUP_STEPS = 50  # 0.5 s of flight before a case's scene is timed
# VMAS on CPU at 1024 envs x 20 agents, measured on this machine class (issue #2).
VMAS_1024x20 = "30,000-100,000"


def scene(b: int, n: int, rng: np.random.Generator) -> UAVState:
    side = 2.0 * (n / 20) ** (1 / 3)
    pos = rng.uniform([0, 0, 1.0], [side, side, 1.0 + side / 2], size=(b, n, 3))
    return UAVState.at_rest(pos)


CHUNK = 0.05  # s: the calls of one timed chunk


def time_it(fn, seconds: float) -> float:
    """Seconds per call: the best chunk's mean over ``seconds`` of chunks of about
    ``CHUNK`` s each, as ``timeit`` reports the best of its repeats (the shared machine's
    noise only ever slows a chunk; until the twenty-sixth session the mean of one
    ``seconds``-long run, which that noise moved by 10-30% between runs)."""
    fn()  # warm-up (and numba compilation)
    start = time.perf_counter()
    fn()
    calls = max(1, int(CHUNK / max(time.perf_counter() - start, 1e-7)))
    best, end = math.inf, time.perf_counter() + seconds
    while time.perf_counter() < end or best == math.inf:
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def _time_step(b, n, model, seconds, quad, all_pairs: bool):
    from dwenv.physics import downwash as dw_mod

    saved = dw_mod.GRID_FROM
    dw_mod.GRID_FROM = 10**9 if all_pairs else saved
    try:
        dw = DownwashParams(force_model=model)
        rng = np.random.default_rng(0)  # the same scenes for every model and search
        state = scene(b, n, rng)
        cmd = rng.uniform(-3, 3, size=state.pos.shape)
        for _ in range(WARMUP_STEPS):  # tilted and moving, still at the scene's density
            state, _ = step(state, cmd, 0.01, quad, dw)

        def one_step(s=state, cmd=cmd, dw=dw):
            # a fresh copy each time: its rotations are computed inside the step, as they
            # are in flight (a state caches them once computed)
            step(UAVState(pos=s.pos, vel=s.vel, att=s.att, att_rate=s.att_rate), cmd, 0.01,
                 quad, dw)

        per_step = time_it(one_step, seconds)
        thrust = np.full((b, n), quad.g)
        per_dw = time_it(lambda s=state, t=thrust, dw=dw: downwash_effect(s.pos, s.rot, t, dw),
                         seconds / 2)
    finally:
        dw_mod.GRID_FROM = saved
    return per_step, per_dw


def fleet_rows(seconds: float, quad) -> None:
    """The mixed-fleet path of the physics step (``vehicles=``: per-UAV dynamics arrays
    and jet constants) on the benchmark's scenes under the jet: a fleet of one vehicle
    (the same forces as without ``vehicles``, so the rows differ only by the path) and a
    fleet of paper vehicles and Crazyflies, alternating."""
    dw = DownwashParams()
    for b, n in ((1024, 20), (1, 1000)):
        rng = np.random.default_rng(0)
        state = scene(b, n, rng)
        cmd = rng.uniform(-3, 3, size=state.pos.shape)
        for _ in range(WARMUP_STEPS):
            state, _ = step(state, cmd, 0.01, quad, dw)
        for label, vehicles in (("none", None), ("one vehicle", ("paper",) * n),
                                ("mixed", ("paper", "crazyflie") * (n // 2))):
            def one_step(s=state, cmd=cmd, vehicles=vehicles):
                step(UAVState(pos=s.pos, vel=s.vel, att=s.att, att_rate=s.att_rate), cmd,
                     0.01, quad, dw, vehicles=vehicles)

            per_step = time_it(one_step, seconds)
            print(f"{'fleet':>8} {b:>5} {n:>5} {label:>11} {per_step * 1e3:>10.3f} "
                  f"{b * n / per_step:>15,.0f}")


def _jet_hits(state, dw):
    """``(offset, sigma)`` of every pair of episode 0 whose flux share the jet model's
    kernel integrates (below the source along its axis, not ruled out by the cutoff or the
    4 sigma reach; the kernel's own tests, all pairs at once in numpy)."""
    from dwenv.physics.jet import jet_sigma_scalar

    pos, rot = state.pos[0], state.rot[0]
    e = pos[None, :, :] - pos[:, None, :]  # [i, j] = p_j - p_i
    depth = -np.einsum("ijk,ik->ij", e, rot[:, :, 2])
    dx = np.einsum("ijk,ik->ij", e, rot[:, :, 0])
    dy = np.einsum("ijk,ik->ij", e, rot[:, :, 1])
    r = dw.r_uav
    sigma = jet_sigma_scalar.py_func(depth, r, dw.jet_spread, dw.jet_origin)
    hit = ((depth > 0) & (r * r >= 2.0 * dw.jet_cutoff * sigma * sigma)
           & (dx * dx + dy * dy <= (r + 4.0 * sigma) ** 2))
    np.fill_diagonal(hit, False)
    return np.sqrt(dx * dx + dy * dy)[hit], sigma[hit]


def quadrature_row(seconds: float, quad) -> None:
    """What the jet model's flux quadrature alone costs on the (1, 1000) scene: the jets
    each UAV lies in, the time of the 10-node quadrature over all of them (as the kernel
    calls it), and the agent-steps/s a step could reach if everything else were free."""
    import numba

    from dwenv.physics.jet import _GL_W, _GL_X, disc_flux_scalar

    @numba.njit
    def integrate(offset, sigma, radius, out):
        for k in range(offset.shape[0]):
            out[k] = disc_flux_scalar(offset[k], radius, sigma[k], _GL_X, _GL_W)[0]

    dw = DownwashParams()
    rng = np.random.default_rng(0)  # the cases' scene
    state = scene(1, 1000, rng)
    cmd = rng.uniform(-3, 3, size=state.pos.shape)
    for _ in range(WARMUP_STEPS):
        state, _ = step(state, cmd, 0.01, quad, dw)
    offset, sigma = _jet_hits(state, dw)
    out = np.empty(offset.shape[0])
    per = time_it(lambda: integrate(offset, sigma, dw.r_uav, out), seconds / 2)
    print(f"jet (1, 1000): {offset.shape[0] / 1000:.1f} jets intercepted per UAV; their flux "
          f"quadrature alone {per * 1e3:.3f} ms a step ({per / offset.shape[0] * 1e9:.0f} ns "
          f"each), a ceiling of {1000 / per:,.0f} agent-steps/s with everything else free")


def threads_rows(seconds: float, quad, threads: int) -> None:
    """The physics step on ``threads`` threads beside one, alternating twice, on the
    cases' scenes at (1, 1000) and (1024, 20) under the jet and the bounded law."""
    from dwenv.physics.threads import set_threads

    for model in ("jet", "bounded"):
        dw = DownwashParams(force_model=model)
        for b, n in ((1, 1000), (1024, 20)):
            rng = np.random.default_rng(0)  # the cases' scenes
            state = scene(b, n, rng)
            cmd = rng.uniform(-3, 3, size=state.pos.shape)
            for _ in range(WARMUP_STEPS):
                state, _ = step(state, cmd, 0.01, quad, dw)

            def one_step(s=state, cmd=cmd, dw=dw):
                step(UAVState(pos=s.pos, vel=s.vel, att=s.att, att_rate=s.att_rate), cmd,
                     0.01, quad, dw)

            best = {1: math.inf, threads: math.inf}
            try:
                for t in (1, threads, 1, threads):
                    set_threads(t)
                    best[t] = min(best[t], time_it(one_step, seconds / 2))
            finally:
                set_threads(1)
            print(f"{'threads':>8} {model:>8} {b:>5} {n:>5}  1: {best[1] * 1e3:.3f} ms "
                  f"({b * n / best[1]:,.0f}/s)  {threads}: {best[threads] * 1e3:.3f} ms "
                  f"({b * n / best[threads]:,.0f}/s, {best[1] / best[threads]:.2f}x)")


def goal_action(cfg, state) -> np.ndarray:
    """A go-to-goal flight for the env rows: each UAV tracks a velocity towards its goal,
    at most ``v_max`` (1.5 m/s), with gain 2 /s; normalised acceleration actions."""
    to_goal = state.goal - state.uav.pos
    norm = np.linalg.norm(to_goal, axis=-1, keepdims=True)
    v_set = to_goal * np.minimum(1.0, cfg.v_max / np.maximum(norm, 1e-9))
    return np.clip(2.0 * (v_set - state.uav.vel) / cfg.a_max, -1.0, 1.0)


def env_rows(steps: int) -> None:
    """A whole env step at N = 1000 against its physics step, on the same states: the
    ``swarm`` scenario flown to its goals for ``steps`` control steps (the first second
    left out: numba compilation and warm caches), collisions not ending it."""
    import dwenv
    from dwenv.core import engine
    from dwenv.core.observation import observe

    cfg = dwenv.EnvConfig(scenario="swarm", max_time=1e6, terminate_on_collision=False)
    state = engine.reset(cfg, [np.random.default_rng(0)])
    env_t, phys_t = [], []
    for i in range(steps + 100):
        act = goal_action(cfg, state)
        cmd = engine.command_from_action(cfg, state.uav, act)
        u = state.uav  # a fresh copy: its rotations computed inside the step, as they are
        fresh = UAVState(pos=u.pos, vel=u.vel, att=u.att, att_rate=u.att_rate)  # alone
        t0 = time.perf_counter()
        step(fresh, cmd, cfg.dt, cfg.quad, cfg.active_downwash, substeps=cfg.substeps)
        t1 = time.perf_counter()
        state, _, _ = engine.step(cfg, state, act)
        observe(cfg, state)
        t2 = time.perf_counter()
        if i >= 100:
            phys_t.append(t1 - t0)
            env_t.append(t2 - t1)
    per_env, per_phys = float(np.mean(env_t)), float(np.mean(phys_t))
    memo = state.neighbor_memo
    moved = np.linalg.norm(state.uav.pos - state.start, axis=-1).mean()
    print(f"env step + observation, swarm N = {cfg.n_uavs} (spacing "
          f"{cfg.scenario_obj.spacing} m, jet; {steps} steps flown to the goals, mean "
          f"{moved:.2f} m from the starts): {per_env * 1e3:.3f} ms "
          f"({cfg.n_uavs / per_env:,.0f} agent-steps/s); its physics step "
          f"{per_phys * 1e3:.3f} ms ({cfg.n_uavs / per_phys:,.0f} agent-steps/s); "
          f"ratio {per_env / per_phys:.2f} (target <= 2); "
          f"{memo.builds} list builds in {memo.queries} queries (observation and "
          "proximity, one each a step)")
    # the same step through the PettingZoo ParallelEnv: its per-agent dicts on top
    env = dwenv.parallel_env(config=cfg)
    env.reset(seed=0)
    pz_t = []
    for i in range(steps // 4 + 20):
        s = env.unwrapped._state
        acts = dict(zip(env.possible_agents, goal_action(cfg, s)[0], strict=True))
        t0 = time.perf_counter()
        env.step(acts)
        if i >= 20:
            pz_t.append(time.perf_counter() - t0)
    per_pz = float(np.mean(pz_t))
    print(f"ParallelEnv.step (observation, reward and info dicts), swarm N = {cfg.n_uavs}: "
          f"{per_pz * 1e3:.3f} ms ({cfg.n_uavs / per_pz:,.0f} agent-steps/s)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="time per case")
    parser.add_argument("--env-steps", type=int, default=400,
                        help="control steps timed in the env rows (default: %(default)s)")
    parser.add_argument("--models", nargs="+", default=["jet", "bounded"],
                        help="force models to time (default: %(default)s)")
    parser.add_argument("--threads", type=int, default=1,
                        help="also time the step on this many threads (default: %(default)s)")
    args = parser.parse_args()
    from dwenv.physics.downwash import GRID_FROM

    quad = QuadrotorParams()
    print(f"{'model':>8} {'B':>5} {'N':>5} {'search':>9} {'step ms':>10} {'agent-steps/s':>15} "
          f"{'downwash ms':>12}")
    for model, b, n in [(m, b, n) for m in args.models for b, n in CASES]:
        searches = ("grid", "all-pairs") if n >= GRID_FROM else ("all-pairs",)
        for search in searches:
            per_step, per_dw = _time_step(b, n, model, args.seconds, quad,
                                          all_pairs=search == "all-pairs")
            print(f"{model:>8} {b:>5} {n:>5} {search:>9} {per_step * 1e3:>10.3f} "
                  f"{b * n / per_step:>15,.0f} {per_dw * 1e3:>12.3f}")
    print(f"{'':>8} {'B':>5} {'N':>5} {'vehicles':>11} {'step ms':>10} {'agent-steps/s':>15}")
    fleet_rows(args.seconds, quad)
    if "jet" in args.models:
        quadrature_row(args.seconds, quad)
    env_rows(args.env_steps)
    if args.threads > 1:
        threads_rows(args.seconds, quad, args.threads)
    print(f"target at (1024, 20): {TARGET:,} agent-steps/s; at (1, 1000): 2,000,000; "
          f"VMAS (CPU, 1024 x 20, issue #2): {VMAS_1024x20} agent-steps/s")


if __name__ == "__main__":
    main()
