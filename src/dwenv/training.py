"""Train a shared PPO policy for every UAV on dwenv's batched VecEnv (docs/RL.md).

    dwenv train --scenario paper --shape cylinder --total-steps 2000000
    dwenv train --config train/configs/paper.json
    dwenv train --set scenario_params.n_hover=5 --set downwash_params.force_model=gpd
    dwenv train --out runs/ppo --resume          # continue after a kill

(``python train/ppo.py ...``, the design card's entry, runs the same code.)

Reads top to bottom: arguments, env, model (new or resumed), callbacks (progress bar,
checkpoints, held-out evaluation), learn, save. Outputs under ``--out``:
``checkpoints/step_*.zip``, ``latest.zip`` + ``latest.json`` (resume point),
``eval.csv`` and ``learning_curve.png`` (held-out seeds), ``tb/`` (TensorBoard),
``final.zip``, ``summary.json``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

# torch with 2 threads on a 2-vCPU machine is pathologically slow (a small MLP step was
# measured 100x slower than with 1 thread); the env runs in this process too.
torch.set_num_threads(1)

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from dwenv.config import EnvConfig  # noqa: E402
from dwenv.evaluation import evaluate  # noqa: E402
from dwenv.learned import SB3Policy  # noqa: E402
from dwenv.outputs import prepare_output, remove_created  # noqa: E402
from dwenv.overrides import (  # noqa: E402
    build_config,  # noqa: E402
    json_value,
    load_config_file,
    merge,
    parse_sets,
)
from dwenv.policy import PLANNER_RULES  # noqa: E402
from dwenv.provenance import dumps, provenance, write_json  # noqa: E402
from dwenv.residual import ResidualSpec  # noqa: E402
from dwenv.sb3 import DownwashVecEnv  # noqa: E402
from dwenv.validation import check_choice, check_int  # noqa: E402

CRITICS = ("shared", "central")


@dataclass
class TrainArgs:
    """Every setting of a training run (a JSON ``--config`` file holds the same keys)."""

    scenario: str = "paper"
    """env scenario (docs/SCENARIOS.md)"""
    scenario_params: dict = field(default_factory=dict)
    """scenario parameters, e.g. {"n": 4} for random"""
    shape: str = "sphere"
    """interaction shape: sphere or cylinder"""
    r_alpha: float = 0.45
    """interaction radius, m"""
    h_alpha: float = 1.2
    """interaction height of the cylinder, m"""
    downwash: bool = True
    """fly with downwash"""
    max_time: float = 20.0
    """episode time limit, s"""
    arrival_rule: str = "latched"
    """success criterion (docs/ENV.md)"""
    reward: dict = field(default_factory=dict)
    """RewardWeights overrides, e.g. {"collision": -20}"""
    n_neighbors: int = 6
    """neighbours each UAV observes"""
    neighbor_metric: str = "euclidean"
    """how the observed neighbours are ranked: euclidean or jet (docs/ENV.md)"""
    action_repeat: int = 5
    """control steps (of dt = 0.01 s) the policy holds each action for: 5 acts at 20 Hz,
    so the discount's horizon 1 / (1 - gamma) = 100 actions spans 5 s (1 s at 100 Hz,
    where plain PPO did not learn the 4-UAV swap; docs/RL.md)"""
    terminate_on_collision: bool = True
    """end training episodes at the first collision, as held-out evaluations always do.
    Off, a collided episode goes on to the time limit but can no longer succeed, so
    the success reward is almost never seen: plain PPO on the paper scenario's 4-UAV
    crossing succeeded in 0 of 50 held-out episodes after 2 M agent-steps off and in
    41 of 50 on (docs/RL.md)"""
    respawn_collided: bool = False
    """in training, a collision ends only the collided UAVs' lives: they return to their
    starts and fly again while the episode goes on (terminate_on_collision is then off
    for training). One collision no longer ends the samples of every UAV of a 20-UAV
    episode (docs/RL.md, "Respawning collided UAVs")"""
    residual_base: str = ""
    """train a correction on top of this planner (orca, orca_jet, flocking, nav); "" for none"""
    residual_scale: float = 0.5
    """largest residual correction per action component (1 = a_max)"""
    residual_goal_fade: float = 0.0
    """distance to the goal (m) within which the residual's correction fades to zero at
    the goal, so the planner alone lands the UAV; 0 for no fade (docs/RL.md)"""
    residual_rule: str = "paper"
    """the residual's planner horizons: "paper" (the committed models') or "vehicle"
    (docs/BASELINES.md, "Planner horizons"; the generalisation set's orca_jet)"""
    curriculum: list = field(default_factory=list)
    """stages, easy first: [{"until": agent-steps, "mix": [EnvConfig overrides, ...]}, ...];
    each block of curriculum_block rollouts flies one config of its stage's mix (drawn by
    the seed and the block's index), n_envs x N slots shared out as slots / N copies of
    each config's N UAVs; the
    last stage runs to total_steps. Empty: every rollout flies the run's own config.
    Held-out evaluations always fly the run's own config (dwenv.curriculum, docs/RL.md)"""
    curriculum_block: int = 25
    """rollouts flown on one draw of the curriculum's mix before the next draw: a new
    config resets every copy, so draws must be rarer than episodes end (a 20 s episode
    at 20 Hz spans 6-7 rollouts of n_steps 64)"""
    critic: str = "shared"
    """value function: "shared" (SB3's MlpPolicy, reading the actor's observation) or
    "central" (dwenv.mappo.CentralCriticPolicy: the critic also reads each UAV's
    team block, docs/RL.md)"""
    n_envs: int = 8
    """env copies; SB3 sees n_envs x N slots"""
    total_steps: int = 2_000_000
    """total agent-steps (SB3 timesteps)"""
    seed: int = 0
    """training seed"""
    learning_rate: float = 3e-4
    n_steps: int = 64
    """rollout length per slot"""
    batch_size: int = 2048
    n_epochs: int = 5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    ent_coef: float = 0.0
    clip_range: float = 0.2
    """PPO's clipping of the probability ratio, in (0, 1]"""
    target_kl: float = 0.0
    """stop an update's epochs early once the approximate KL divergence from the
    rollout's policy exceeds 1.5x this (SB3's target_kl); 0 for no limit"""
    net_arch: list = field(default_factory=lambda: [128, 128])
    """hidden layers of the policy and value networks"""
    log_std_init: float = 0.0
    """initial log standard deviation of the Gaussian policy (lower: a residual starts
    close to its planner)"""
    init_from: str = ""
    """start a new run from this model's weights (e.g. an earlier run's checkpoint or a
    distilled student, to fine-tune with other settings); its network's layers,
    activation and input scaling are the model's own; "" for fresh weights"""
    value_warmup: int = 0
    """agent-steps at the start of the run in which only the value network learns (the
    actor's layers and log std frozen), for a run whose critic was never trained, e.g.
    one started from a distilled student (init_from): its first updates would otherwise
    move the actor along the advantages of a random critic; 0 for none (docs/RL.md)"""
    checkpoint_every: int = 200_000
    """agent-steps between checkpoints"""
    eval_every: int = 200_000
    """agent-steps between held-out evaluations"""
    eval_episodes: int = 20
    """episodes per evaluation"""
    eval_seed: int = 100_000
    """first held-out seed (training episodes use seed + copy index)"""
    out: str = "runs/ppo"
    """output folder"""
    resume: bool = False
    """continue from the checkpoint out/latest.json names, with the same step count"""
    progress: bool = True
    """show a progress bar"""
    env: dict = field(default_factory=dict)
    """EnvConfig overrides over the fields above, nested as in --set (e.g.
    {"vehicle": "crazyflie", "downwash_params": {"force_model": "gpd"}}); --set adds to it"""

    def __post_init__(self) -> None:
        own = "TrainArgs"
        if not isinstance(self.env, dict):
            raise ValueError(f"{own}.env = {self.env!r}: must be a dict of EnvConfig overrides")
        for name, lo in (("n_envs", 1), ("total_steps", 1), ("n_steps", 1), ("batch_size", 2),
                         ("n_epochs", 1), ("checkpoint_every", 1), ("eval_every", 1),
                         ("eval_episodes", 1), ("seed", 0), ("n_neighbors", 0),
                         ("action_repeat", 1), ("curriculum_block", 1),
                         ("value_warmup", 0)):
            check_int(own, name, getattr(self, name), lo)
        ranges = (("learning_rate", 0.0, math.inf, False), ("gamma", 0.0, 1.0, True),
                  ("gae_lambda", 0.0, 1.0, False), ("clip_range", 0.0, 1.0, True),
                  ("target_kl", 0.0, math.inf, False), ("ent_coef", 0.0, math.inf, False),
                  ("residual_goal_fade", 0.0, math.inf, False))
        for name, lo, hi, lo_open in ranges:
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and \
                (value > lo if lo_open else value >= lo) and value <= hi
            if not ok:
                left = "(" if lo_open else "["
                raise ValueError(f"{own}.{name} = {value!r}: must be in {left}{lo:g}, {hi:g}]")
        check_choice(own, "critic", self.critic, CRITICS)
        check_choice(own, "residual_rule", self.residual_rule, PLANNER_RULES)
        self.residual()  # a bad planner or scale is refused here
        if self.init_from:
            self.init_weights()  # a missing model, before any env is built

    def init_weights(self) -> str:
        """The ``.zip`` that ``init_from`` names: a saved model's path, or a committed
        model's name (``distilled_sets``)."""
        from dwenv.models import resolve

        try:
            return str(resolve(self.init_from))
        except ValueError as exc:
            raise ValueError(f"TrainArgs.init_from: {exc}") from None

    def env_config(self, training: bool = False) -> EnvConfig:
        """The evaluation config; ``training=True`` applies ``terminate_on_collision``
        (off with ``respawn_collided``).

        Built like every other door's (:func:`dwenv.overrides.build_config`): the run's own
        fields, then ``env`` over them, validated by ``EnvConfig``. Held-out evaluations
        always end at the first collision, as ``dwenv eval`` does.
        """
        base, over = self._layers(training)
        return build_config(base, over)

    def _layers(self, training: bool) -> tuple[dict, dict]:
        """The run's own fields and the ``env`` overrides laid over them."""
        base = dict(scenario=self.scenario, scenario_params=dict(self.scenario_params),
                    shape=self.shape, r_alpha=self.r_alpha, h_alpha=self.h_alpha,
                    downwash=self.downwash, max_time=self.max_time,
                    arrival_rule=self.arrival_rule, reward=dict(self.reward),
                    n_neighbors=self.n_neighbors, neighbor_metric=self.neighbor_metric,
                    action_repeat=self.action_repeat,
                    terminate_on_collision=self.terminate_on_collision
                    and not self.respawn_collided)
        over = dict(self.env)
        if not training:
            over["terminate_on_collision"] = True
        return base, over

    def stages(self) -> list:
        """The curriculum's stages (:func:`dwenv.curriculum.build_stages`); ``[]`` for none."""
        if not self.curriculum:
            return []
        from dwenv.curriculum import build_stages

        slots = self.n_envs * self.env_config(training=True).n_uavs
        return build_stages(self.curriculum, *self._layers(True), slots=slots)

    def residual(self) -> ResidualSpec | None:
        if not self.residual_base:
            return None
        return ResidualSpec(self.residual_base, self.residual_scale, rule=self.residual_rule,
                            goal_fade=self.residual_goal_fade)


def parse_args(argv=None, prog: str | None = None) -> TrainArgs:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--config", metavar="FILE",
                        help="TOML or JSON file with these settings' keys (flags override it); "
                             "its [env] table holds EnvConfig overrides")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", dest="sets",
                        help="override any EnvConfig field, nested ones with a dot "
                             "(repeatable): --set vehicle=crazyflie --set quad.att_omega=40")
    docs = _field_docs()
    for f in dataclasses.fields(TrainArgs):
        if f.name == "env":  # reached by --set and the config file's [env] table
            continue
        flag = "--" + f.name.replace("_", "-")
        if f.type in ("bool", bool):
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=None,
                                help=docs.get(f.name))
        elif f.name in ("reward", "net_arch", "scenario_params", "curriculum"):
            parser.add_argument(flag, type=json_value, default=None,
                                help=(docs.get(f.name) or "") + " (JSON)")
        else:
            kind = {"int": int, "float": float, "str": str}[str(f.type)]
            parser.add_argument(flag, type=kind, default=None, help=docs.get(f.name))
    ns = parser.parse_args(argv)
    values = {}
    try:
        if ns.config:
            values.update(load_config_file(ns.config))
        elif ns.resume:  # continue with the run's own settings unless flags say otherwise
            saved = Path(ns.out or TrainArgs.out) / "args.json"
            if saved.is_file():
                values.update(json.loads(saved.read_text()))
                # runs saved before the field existed acted at every control step
                values.setdefault("action_repeat", 1)
        values.update({k: v for k, v in vars(ns).items()
                       if k not in ("config", "sets") and v is not None})
        known = {f.name for f in dataclasses.fields(TrainArgs)}
        unknown = sorted(set(values) - known)
        if unknown:
            parser.error(f"unknown setting(s) {unknown}; allowed: {sorted(known)} "
                         "(EnvConfig fields go under env, or in --set)")
        values["env"] = merge(values.get("env") or {}, parse_sets(ns.sets))
        args = TrainArgs(**values)
        args.env_config(training=True)  # refuse a bad EnvConfig now, before any work
        args.stages()  # and a bad curriculum
        return args
    except (ValueError, TypeError) as exc:  # a bad value: say which and what is allowed
        parser.error(str(exc))


def _field_docs(cls=None) -> dict:
    """The docstring under each field of ``cls`` (TrainArgs), for --help."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(cls or TrainArgs))
    body = tree.body[0].body
    docs = {}
    for a, b in zip(body, body[1:], strict=False):
        if isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr) and isinstance(
                b.value, ast.Constant):
            docs[a.target.id] = b.value.value
    return docs


class TrainingCallback(BaseCallback):
    """Progress bar, checkpoints and held-out evaluations, at fixed step counts."""

    def __init__(self, args: TrainArgs, config: EnvConfig, out: Path, stages: list = ()):
        super().__init__()
        self.args, self.config, self.out, self.stages = args, config, out, list(stages)
        self.bar = None
        self.next_ckpt = self.next_eval = 0

    def _on_training_start(self) -> None:
        from tqdm import tqdm

        t = self.model.num_timesteps
        self.next_ckpt = (t // self.args.checkpoint_every + 1) * self.args.checkpoint_every
        self.next_eval = (t // self.args.eval_every + 1) * self.args.eval_every
        self.bar = tqdm(total=self.args.total_steps, initial=t, unit="step",
                        disable=not self.args.progress, desc="ppo")
        freeze_actor(self.model.policy, self.in_warmup(t))

    def _on_step(self) -> bool:
        t = self.model.num_timesteps
        self.bar.update(t - self.bar.n)
        if t >= self.next_ckpt:
            save_checkpoint(self.model, self.out)
            self.next_ckpt += self.args.checkpoint_every
        if t >= self.next_eval:
            row = run_eval(self.model, self.config, self.args)
            append_eval(self.out, {"step": t, **row})
            self.logger.record("eval/success_rate", row["success_rate"])
            self.bar.set_postfix(success=f"{row['success_rate']:.2f}")
            self.next_eval += self.args.eval_every
        return True

    def _on_rollout_end(self) -> None:
        """The actor thaws once the value warm-up is over (the update after this rollout
        is the first to train it). With a curriculum, the next rollout's config; a new
        one resets every copy."""
        freeze_actor(self.model.policy, self.in_warmup(self.model.num_timesteps))
        if self.stages:
            follow_curriculum(self.model, self.args, self.stages)

    def _on_training_end(self) -> None:
        self.bar.close()

    def in_warmup(self, t: int) -> bool:
        """Whether the update on the rollout that ends at agent-step ``t`` is still the
        value warm-up's: the actor learns once ``t > value_warmup``."""
        return 0 < t <= self.args.value_warmup


def critic_parameters(policy) -> set[int]:
    """The ids of the parameters only the value function uses: the value head, the
    value network of the MLP extractor (SB3's and the central critic's) and a value
    features extractor of its own."""
    parts = [policy.value_net, policy.mlp_extractor.value_net]
    if not getattr(policy, "share_features_extractor", True):
        parts.append(policy.vf_features_extractor)
    return {id(p) for part in parts for p in part.parameters()}


def freeze_actor(policy, frozen: bool) -> None:
    """Stop (``frozen``) or restart PPO's updates of every parameter but the critic's:
    frozen ones get no gradient, so Adam leaves them unchanged."""
    critic = critic_parameters(policy)
    for p in policy.parameters():
        if id(p) not in critic:
            p.requires_grad_(not frozen)


def follow_curriculum(model, args: TrainArgs, stages: list) -> None:
    """Put the model's VecEnv on the config the curriculum gives the next rollout
    (:func:`dwenv.curriculum.pick`, one draw per ``curriculum_block`` rollouts); when it
    changes, every copy starts a new episode and PPO's next observation is theirs."""
    from dwenv.curriculum import pick

    venv = model.get_env()
    t = model.num_timesteps
    block = t // venv.num_envs // args.n_steps // args.curriculum_block
    cfg = pick(stages, t, args.seed, block)
    if cfg is not venv.config:
        venv.reconfigure(cfg, seed=args.seed + 1_000_003 * (block + 1))
        model._last_obs = venv.reset()
        model._last_episode_starts = np.ones(venv.num_envs, dtype=bool)


def save_checkpoint(model, out: Path) -> None:
    """``checkpoints/step_N.zip``, a ``latest.zip`` copy, and ``latest.json`` naming the checkpoint.

    ``latest.json`` is the resume point. It is written last and atomically (temporary file,
    then ``os.replace``), so a kill at any moment leaves it naming a complete checkpoint whose
    step count it states.
    """
    t = model.num_timesteps
    (out / "checkpoints").mkdir(parents=True, exist_ok=True)
    ckpt = out / "checkpoints" / f"step_{t}.zip"
    model.save(ckpt)
    tmp = out / "latest.tmp.zip"
    model.save(tmp)
    tmp.replace(out / "latest.zip")
    pointer = {"num_timesteps": t, "checkpoint": str(ckpt.relative_to(out)), "time": time.time()}
    tmp_json = out / "latest.tmp.json"
    tmp_json.write_text(dumps(pointer, indent=None))
    tmp_json.replace(out / "latest.json")


def resume_point(out: Path) -> Path | None:
    """The checkpoint to resume from: the one ``latest.json`` names, else ``latest.zip``."""
    pointer = out / "latest.json"
    if pointer.exists():
        ckpt = out / json.loads(pointer.read_text())["checkpoint"]
        if ckpt.exists():
            return ckpt
    latest = out / "latest.zip"
    return latest if latest.exists() else None


def drop_eval_rows_after(out: Path, step: int) -> None:
    """Forget held-out evaluations made after ``step`` (a killed run's, before resuming)."""
    path = out / "eval.csv"
    if not path.exists():
        return
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return
    keep = [r for r in rows if int(r["step"]) <= step]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(keep)


def run_eval(model, config: EnvConfig, args: TrainArgs) -> dict:
    policy = SB3Policy(model, residual=args.residual(), action_repeat=args.action_repeat)
    res = evaluate(policy, config, args.eval_episodes, args.eval_seed, progress=False)
    a = res.aggregates
    row = {k: a[k] for k in ("success_rate", "collision_rate", "stuck_rate",
                             "transition_time_mean", "dw_exposure_mean")}
    # how long episodes last before they end (a first collision ends them): progress
    # shows here long before any episode succeeds
    row["episode_time_mean"] = sum(r["time"] for r in res.records) / len(res.records)
    return row


def append_eval(out: Path, row: dict) -> None:
    path = out / "eval.csv"
    new = not path.exists()
    with path.open("a", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(row))
        if new:
            w.writeheader()
        w.writerow(row)


def plot_learning_curve(out: Path, x_key: str = "step", x_scale: float = 1e6,
                        x_label: str = "agent-steps (millions)") -> Path | None:
    """``learning_curve.png`` from ``eval.csv``: held-out rates and episode time by step
    (or by the column ``x_key``, divided by ``x_scale``)."""
    path = out / "eval.csv"
    if not path.exists():
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    step = [float(r[x_key]) / x_scale for r in rows]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    for key in ("success_rate", "collision_rate", "stuck_rate"):
        ax[0].plot(step, [float(r[key]) for r in rows], marker=".", label=key)
    ax[0].set_ylim(-0.02, 1.02)
    ax[0].set_ylabel("held-out rate")
    ax[0].legend(fontsize=8)
    if "episode_time_mean" in rows[0]:
        ax[1].plot(step, [float(r["episode_time_mean"]) for r in rows], marker=".")
    ax[1].set_ylabel("mean held-out episode time (s)")
    for a in ax:
        a.set_xlabel(x_label)
        a.grid(alpha=0.3)
    fig.tight_layout()
    png = out / "learning_curve.png"
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return png


ARCHITECTURE = ("net_arch", "activation_fn", "features_extractor_class",
                "features_extractor_kwargs")  # the policy_kwargs that shape the network


def init_architecture(path: str, kwargs: dict, obs_shape: tuple, critic: str) -> dict:
    """The ``policy_kwargs`` of a run that starts from the weights of the model at
    ``path``: the network is built as that model's was (its layers, activation and
    input scaling, e.g. a distilled student's relu layers and ``Standardize``), so that
    its weights fit; the run's other settings are kept (``log_std_init``, which the
    weights overwrite).

    Raises:
        ValueError: when the model observes another number of features than this run
            (``n_neighbors``, a residual's base action and a central critic's block
            must match), or its critic is of the other kind.
    """
    from stable_baselines3.common.save_util import load_from_zip_file

    from dwenv.mappo import CentralCriticPolicy

    data, _, _ = load_from_zip_file(path, load_data=True, device="cpu")
    got = tuple(data["observation_space"].shape)
    if got != tuple(obs_shape):
        raise ValueError(f"init_from {path!r} observes {got[0]} features per UAV, this run "
                         f"{obs_shape[0]}: its n_neighbors, residual_base and critic must "
                         "be the model's")
    central = data["policy_class"] is CentralCriticPolicy
    if central != (critic == "central"):
        has = "central" if central else "shared"
        raise ValueError(f"init_from {path!r} has a {has} critic; this run's critic is "
                         f"{critic!r}: they must be the same")
    source = data.get("policy_kwargs") or {}
    out = {k: v for k, v in kwargs.items() if k not in ARCHITECTURE}
    out.update({k: source[k] for k in ARCHITECTURE if k in source})
    return out


def main(argv=None, prog: str | None = None) -> int:
    args = parse_args(argv, prog=prog)
    out = Path(args.out)
    try:
        created = prepare_output(out)
    except ValueError as exc:  # an --out it cannot write: before the env is built
        raise SystemExit(f"train: {exc}") from None
    try:
        return _train(args, out)
    except BaseException:
        remove_created(created)  # a run that failed before writing leaves no folder
        raise


def _train(args: TrainArgs, out: Path) -> int:
    config = args.env_config()
    venv = DownwashVecEnv(args.env_config(training=True), n_envs=args.n_envs,
                          residual=args.residual(), critic=args.critic == "central",
                          respawn=args.respawn_collided)
    venv.seed(args.seed)
    latest = resume_point(out) if args.resume else None
    if latest is not None:
        model = PPO.load(latest, env=venv, device="cpu")
        print(f"resuming at step {model.num_timesteps} from {latest}")
        drop_eval_rows_after(out, model.num_timesteps)
    else:
        if args.resume:
            print(f"no checkpoint in {out}: starting a new run")
        policy, extra = "MlpPolicy", {}
        if args.critic == "central":
            from dwenv.mappo import CentralCriticPolicy

            policy, extra = CentralCriticPolicy, {"actor_dim": venv.actor_dim}
        kwargs = {"net_arch": list(args.net_arch), "log_std_init": args.log_std_init, **extra}
        if args.init_from:
            try:
                kwargs = init_architecture(args.init_weights(), kwargs,
                                           venv.observation_space.shape, args.critic)
            except ValueError as exc:  # the model does not fit this run: say why
                raise SystemExit(f"train: {exc}") from exc
            if isinstance(kwargs.get("net_arch"), list):  # args.json says what the run flies
                args = dataclasses.replace(args, net_arch=list(kwargs["net_arch"]))
        write_json(out / "args.json", dataclasses.asdict(args))
        write_json(out / "config.json", provenance(config))  # what the run flies
        model = PPO(policy, venv, learning_rate=args.learning_rate, n_steps=args.n_steps,
                    batch_size=args.batch_size, n_epochs=args.n_epochs, gamma=args.gamma,
                    gae_lambda=args.gae_lambda, ent_coef=args.ent_coef, seed=args.seed,
                    clip_range=args.clip_range, target_kl=args.target_kl or None,
                    policy_kwargs=kwargs, tensorboard_log=str(out / "tb"), device="cpu",
                    verbose=0)
        if args.init_from:
            # weights only: the step count, optimiser settings and schedule are this run's
            model.set_parameters(args.init_weights(), exact_match=True, device="cpu")
            print(f"initial weights from {args.init_from}")
    stages = args.stages()
    if stages:
        follow_curriculum(model, args, stages)  # the first rollout's config (or the resumed one's)
    remaining = args.total_steps - model.num_timesteps
    start = time.time()
    if remaining > 0:
        model.learn(remaining, callback=TrainingCallback(args, config, out, stages),
                    reset_num_timesteps=False, tb_log_name="ppo")
    save_checkpoint(model, out)
    model.save(out / "final.zip")
    row = run_eval(model, config, args)
    append_eval(out, {"step": model.num_timesteps, **row})
    summary = {"num_timesteps": model.num_timesteps, "seconds": time.time() - start,
               "fps": remaining / max(time.time() - start, 1e-9) if remaining > 0 else None,
               "final_eval": row}
    write_json(out / "summary.json", {**provenance(), **summary})
    plot_learning_curve(out)
    print(dumps(summary, indent=None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
