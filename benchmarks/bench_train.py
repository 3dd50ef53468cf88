"""SB3 PPO training throughput: dwenv's batched VecEnv against the SuperSuit route.

Run: ``pip install torch==2.13.0 && pip install ".[train]" && python benchmarks/bench_train.py``.
Same scenario, same PPO settings and the same number of slots for both routes; prints
SB3's fps (agent-steps per second of training, rollouts and updates included) and,
from the same runs, the rollout fps (agent-steps per second of rollout collection:
env steps and policy inference, without PPO's update, which costs the same per sample
on both routes). A third row trains the centralised critic (``dwenv.mappo``) on the
batched VecEnv, and the last line gives its cost per sample over the shared critic.
"""

from __future__ import annotations

import argparse
import time

import torch

# torch with 2 threads on a 2-vCPU machine is pathologically slow: use one.
torch.set_num_threads(1)

import supersuit as ss  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor  # noqa: E402

import dwenv  # noqa: E402
from dwenv.mappo import CentralCriticPolicy  # noqa: E402
from dwenv.sb3 import DownwashVecEnv  # noqa: E402

TARGET = 5.0  # batched VecEnv fps over the SuperSuit route, issue #5


class RolloutTimer(BaseCallback):
    """Wall time spent collecting rollouts (between SB3's rollout start and end)."""

    def __init__(self):
        super().__init__()
        self.seconds = 0.0

    def _on_rollout_start(self) -> None:
        self._t0 = time.perf_counter()

    def _on_rollout_end(self) -> None:
        self.seconds += time.perf_counter() - self._t0

    def _on_step(self) -> bool:
        return True


def fps(venv, steps: int, n_steps: int, central: bool = False) -> tuple[float, float]:
    """``(SB3 fps, rollout fps)`` of PPO training on ``venv`` for ``steps`` agent-steps
    (``central``: the centralised critic, on a ``DownwashVecEnv(critic=True)``)."""
    policy, kwargs = "MlpPolicy", {}
    if central:
        policy, kwargs = CentralCriticPolicy, {"actor_dim": venv.actor_dim}
    model = PPO(policy, venv, n_steps=n_steps, batch_size=n_steps * venv.num_envs // 4,
                n_epochs=5, verbose=0, device="cpu", policy_kwargs=kwargs)
    model.learn(n_steps * venv.num_envs)  # warm-up: compilation, first rollout
    timer = RolloutTimer()
    start, t0 = model.num_timesteps, time.perf_counter()
    model.learn(steps, reset_num_timesteps=False, callback=timer)
    done = model.num_timesteps - start
    return done / (time.perf_counter() - t0), done / timer.seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--copies", type=int, default=8, help="env copies per route")
    parser.add_argument("--steps", type=int, default=200_000, help="timed agent-steps")
    parser.add_argument("--scenario", default="paper")
    args = parser.parse_args()
    n_steps = 64
    batched = DownwashVecEnv(scenario=args.scenario, n_envs=args.copies)
    batched.seed(0)
    env = dwenv.parallel_env(scenario=args.scenario)
    supersuit = VecMonitor(ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env),
                                                 args.copies, num_cpus=0,
                                                 base_class="stable_baselines3"))
    central = DownwashVecEnv(scenario=args.scenario, n_envs=args.copies, critic=True)
    central.seed(0)
    rows = [("dwenv DownwashVecEnv", fps(batched, args.steps, n_steps)),
            ("SuperSuit route", fps(supersuit, args.steps, n_steps)),
            ("dwenv, central critic", fps(central, args.steps, n_steps, central=True))]
    print(f"PPO on {args.scenario}, {args.copies} copies x {env.max_num_agents} UAVs = "
          f"{batched.num_envs} slots, n_steps {n_steps}")
    print(f"{'':<24}{'SB3 fps':>10}{'rollout fps':>14}{'update share':>14}")
    for label, (total, rollout) in rows:
        print(f"{label:<24}{total:>10,.0f}{rollout:>14,.0f}{1 - total / rollout:>14.0%}")
    (t_b, r_b), (t_s, r_s), (t_c, r_c) = rows[0][1], rows[1][1], rows[2][1]
    print(f"ratio {t_b / t_s:.1f}x in SB3 fps (target >= {TARGET:g}x), "
          f"{r_b / r_s:.1f}x in rollout fps")
    # PPO's update costs the same per sample on both routes (same network, batch and
    # epochs): 1/total - 1/rollout seconds. Even an env that costs nothing cannot train
    # faster than 1 / update, which caps the SB3-fps ratio any VecEnv can reach here.
    update_s = 1.0 / t_b - 1.0 / r_b
    print(f"PPO update {1e6 * update_s:.1f} us per agent-step: with a free env SB3 fps "
          f"<= {1.0 / update_s:,.0f}, i.e. at most {1.0 / (update_s * t_s):.1f}x the "
          f"SuperSuit route")
    print(f"centralised critic: {1e6 * (1 / t_c - 1 / t_b):+.1f} us per agent-step of "
          f"training ({t_c / t_b:.2f}x the shared critic's fps), of which rollouts (the "
          f"critic block) {1e6 * (1 / r_c - 1 / r_b):+.1f} us")


if __name__ == "__main__":
    main()
