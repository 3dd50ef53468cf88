"""Distil a teacher policy into a plain network by DAgger: a resumable job (docs/RL.md).

    dwenv distill --teacher ppo:residual_orca_jet_fade --iterations 12 --out runs/distill
    dwenv distill --out runs/distill --resume        # continue after a kill

Reads top to bottom: arguments, the student (a new SB3 PPO model or the last
iteration's), then per iteration: collect (:func:`dwenv.dagger.collect`), fit on every
row gathered so far (:func:`dwenv.dagger.fit_actor`), save, evaluate on held-out seeds.
Outputs under ``--out``: ``data/iter_NNN.npz`` (each iteration's rows),
``checkpoints/iter_NNN.zip``, ``progress.json`` (the last finished iteration),
``eval.csv`` and ``learning_curve.png``, ``final.zip``, ``args.json`` (the student's
:class:`dwenv.training.TrainArgs`, so ``SB3Policy`` and ``dwenv eval --policy ppo:...``
read it as any trained model) and ``distill.json`` (these arguments). A resumed job
refits from the same rows with the same seeds, so it ends where an unbroken one does.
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

from dwenv.outputs import prepare_output
from dwenv.validation import check_choice, check_int

ACTIVATIONS = ("relu", "tanh")
EXTRACTORS = ("mlp", "sets")
LR_SCHEDULES = ("constant", "cosine")


@dataclass
class DistillArgs:
    """Every setting of a distillation job (a JSON ``--config`` file holds the same keys)."""

    teacher: str = "ppo:residual_orca_jet_fade"
    """the policy imitated: ppo:MODEL (a committed name or a .zip) or a planner name"""
    teacher_rule: str = "vehicle"
    """a scripted teacher's horizon rule (a ppo: teacher brings its own)"""
    student: dict = field(default_factory=lambda: {"action_repeat": 1, "n_neighbors": 10,
                                                   "log_std_init": -2.0})
    """the student's TrainArgs overrides: its env (scenario, shape, env, ...), what it
    observes (n_neighbors, neighbor_metric), the log-std its saved Gaussian policy
    keeps (log_std_init; the mean is what is fitted and flown) and its control rate
    (action_repeat, which must be the teacher's: the labels are the teacher's actions at
    every control step)"""
    net_arch: list = field(default_factory=lambda: [512, 512, 256])
    """the student's hidden layers (policy and value networks)"""
    activation: str = "relu"
    """its hidden activation: relu or tanh (SB3's default); relu fitted the teacher with
    a third less error at the same size"""
    extractor: str = "mlp"
    """how the network reads the observation: mlp (the flat vector into net_arch) or
    sets (dwenv.extractors.NeighborSets: one shared encoder per neighbour slot, pooled
    by sum and max, then net_arch; the same weights for every neighbour)"""
    set_width: int = 128
    """the sets encoder's width (its two layers and each pooled vector)"""
    standardize: bool = True
    """standardise the observation with the mean and std of the first fit's rows (the
    first iteration's, with any prior_rows; dwenv.extractors.Standardize, or inside
    NeighborSets)"""
    init_from: str = ""
    """start the student from this SB3 model (a committed name, e.g.
    distilled_orca_jet_fade, or a .zip such as an earlier job's checkpoint): its layers,
    activation, extractor, input scaling and weights, in place of net_arch, activation,
    extractor, set_width and standardize; the first iteration may then be the student's
    (betas[0] < 1). "" for a new network"""
    prior_rows: list = field(default_factory=list)
    """earlier jobs' rows that join every fit of this one: each entry an output folder of
    a distill job (its data/iter_*.npz) or one such .npz file, in the student's
    observation layout. With init_from this continues DAgger from a student without
    dropping the rows its earlier jobs gathered; empty: this job's own rows only"""
    mix: list = field(default_factory=list)
    """EnvConfig overrides over the student's env, one config per episode batch in turn
    (e.g. several fleet sizes); empty: the student's own config"""
    iterations: int = 12
    """DAgger iterations (each: collect, refit, save, evaluate)"""
    episodes: int = 40
    """episodes flown per iteration; 0: none, each iteration refits the rows already
    there (prior_rows): an offline fit of earlier jobs' rows"""
    betas: list = field(default_factory=lambda: [1.0, 0.5, 0.25, 0.0])
    """probability that the teacher flies an episode, per iteration; after the list,
    its last value"""
    every: int = 4
    """record every this many control steps of each episode"""
    continue_after_collision: bool = True
    """collection episodes fly on after a collision (the states a student reaches when
    it errs); held-out evaluations always end at the first one"""
    contact_weight: float = 1.0
    """draw the rows whose nearest observed neighbour is within contact_radius this many
    times as often in the fit (dwenv.dagger.contact_weights); 1: every row alike"""
    contact_radius: float = 0.4
    """m; see contact_weight"""
    updates: int | list = 800
    """minibatch updates of the fit per iteration, drawn from all rows gathered so far:
    one number, or a list per iteration (after the list, its last value), e.g. [20000,
    4000] for a long first refit of prior_rows and shorter ones after"""
    lr_schedule: str = "constant"
    """the learning rate within each iteration's fit: constant, or cosine (from
    learning_rate down to 0 over that fit's updates)"""
    batch_size: int = 1024
    learning_rate: float = 1e-3
    seed: int = 0
    """job seed: collection episodes of iteration i start at 600000 + seed * 100000 +
    i * 1000 (away from the held-out seeds), fits shuffle from seed + i"""
    eval_episodes: int = 30
    eval_seed: int = 100_000
    out: str = "runs/distill"
    resume: bool = False
    progress: bool = True

    def __post_init__(self) -> None:
        own = "DistillArgs"
        updates = self.updates if isinstance(self.updates, list) else [self.updates]
        if not updates or not all(isinstance(u, int) and not isinstance(u, bool) and u >= 1
                                  for u in updates):
            raise ValueError(f"{own}.updates = {self.updates!r}: must be an integer >= 1 or a "
                             "non-empty list of them")
        check_choice(own, "lr_schedule", self.lr_schedule, LR_SCHEDULES)
        for name, lo in (("iterations", 1), ("episodes", 0), ("every", 1),
                         ("batch_size", 1), ("seed", 0), ("eval_episodes", 1)):
            check_int(own, name, getattr(self, name), lo)
        if not (isinstance(self.betas, list) and self.betas
                and all(isinstance(b, (int, float)) and 0 <= b <= 1 for b in self.betas)):
            raise ValueError(f"{own}.betas = {self.betas!r}: must be a non-empty list of "
                             "probabilities in [0, 1]")
        if self.betas[0] != 1 and not self.init_from:
            raise ValueError(f"{own}.betas = {self.betas!r}: the first must be 1 (the teacher "
                             "flies the first iteration, whose rows set the student's input "
                             "scaling), unless init_from gives the student")
        check_choice(own, "activation", self.activation, ACTIVATIONS)
        check_choice(own, "extractor", self.extractor, EXTRACTORS)
        check_int(own, "set_width", self.set_width, 1)
        if not all(isinstance(h, int) and h >= 1 for h in self.net_arch) or not self.net_arch:
            raise ValueError(f"{own}.net_arch = {self.net_arch!r}: must be a non-empty list of "
                             "layer widths >= 1")
        for name in ("contact_weight", "contact_radius"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value > 0):
                raise ValueError(f"{own}.{name} = {value!r}: must be a number > 0")
        if not self.learning_rate > 0:
            raise ValueError(f"{own}.learning_rate = {self.learning_rate!r}: must be > 0")
        from dwenv.policy import make_policy

        try:  # a bad teacher, before any folder or episode
            make_policy(self.teacher, rule=self.teacher_rule, load=False)
        except ValueError as exc:
            raise ValueError(f"{own}.teacher: {exc}") from None
        if not isinstance(self.prior_rows, list) or not all(
                isinstance(p, str) and p for p in self.prior_rows):
            raise ValueError(f"{own}.prior_rows = {self.prior_rows!r}: must be a list of "
                             "folders or .npz files")
        if self.episodes == 0 and not self.prior_rows:
            raise ValueError(f"{own}.episodes = 0 needs prior_rows (with no episodes flown, "
                             "the fit has only earlier jobs' rows)")
        if not isinstance(self.mix, list) or not all(isinstance(m, dict) for m in self.mix):
            raise ValueError(f"{own}.mix = {self.mix!r}: must be a list of EnvConfig override "
                             "dicts")

    def beta(self, iteration: int) -> float:
        return float(self.betas[min(iteration, len(self.betas) - 1)])

    def updates_at(self, iteration: int) -> int:
        """The fit's updates at ``iteration`` (the list's last value after the list)."""
        if not isinstance(self.updates, list):
            return int(self.updates)
        return int(self.updates[min(iteration, len(self.updates) - 1)])

    def train_args(self):
        """The student's :class:`TrainArgs` (validated there), its output folder this job's."""
        from dwenv.training import TrainArgs

        if not isinstance(self.student, dict):
            raise ValueError(f"DistillArgs.student = {self.student!r}: must be a dict of "
                             "TrainArgs fields")
        known = {f.name for f in dataclasses.fields(TrainArgs)}
        bad = sorted(set(self.student) - known)
        if bad:
            raise ValueError(f"DistillArgs.student has unknown TrainArgs field(s) {bad}")
        return TrainArgs(**{**self.student, "out": self.out, "progress": False})

    def configs(self):
        """The configs flown in collection: the student's, or its mix laid over it."""
        from dwenv.overrides import build_config

        args = self.train_args()
        base, over = args._layers(training=False)
        if self.continue_after_collision:
            over = {**over, "terminate_on_collision": False}
        if not self.mix:
            return [build_config(base, over)]
        return [build_config(base, {**over, **extra}) for extra in self.mix]


def parse_args(argv=None, prog: str | None = None) -> DistillArgs:
    from dwenv.overrides import json_value
    from dwenv.training import _field_docs

    parser = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", metavar="FILE", help="JSON file of these settings' keys "
                                                         "(flags override it)")
    docs = _field_docs(DistillArgs)
    for f in dataclasses.fields(DistillArgs):
        flag, doc = "--" + f.name.replace("_", "-"), docs.get(f.name)
        if f.type == "bool":
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=None,
                                help=doc)
        elif f.type in ("list", "dict", "int | list"):
            parser.add_argument(flag, type=json_value, default=None, help=f"{doc} (JSON)")
        else:
            kind = {"int": int, "float": float}.get(f.type, str)
            parser.add_argument(flag, type=kind, default=None, help=doc)
    ns = vars(parser.parse_args(argv))
    try:
        config = ns.pop("config")
        values = json.loads(Path(config).read_text()) if config else {}
        values.update({k: v for k, v in ns.items() if v is not None})
        if values.get("resume"):  # a resumed job keeps its own settings
            saved = Path(values.get("out", DistillArgs.out)) / "distill.json"
            if saved.is_file():
                values = {**json.loads(saved.read_text()), "resume": True,
                          "progress": values.get("progress", True)}
        known = {f.name for f in dataclasses.fields(DistillArgs)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown setting(s) {unknown}; allowed: {sorted(known)}")
        args = DistillArgs(**values)
        args.configs()  # refuse a bad student or mix now, before any work
        return args
    except ValueError as exc:  # a bad value: say which and what is allowed
        parser.error(f"distill arguments: {exc}")


def prior_files(entries: list) -> list[Path]:
    """The .npz files ``DistillArgs.prior_rows`` names, in order (a job folder's own
    ``data/iter_*.npz`` sorted by iteration); a missing or empty entry is named."""
    files = []
    for entry in entries:
        path = Path(entry)
        if path.is_dir():
            found = sorted((path / "data").glob("iter_*.npz"))
            if not found:
                raise ValueError(f"DistillArgs.prior_rows: {entry!r} holds no data/iter_*.npz "
                                 "(not the folder of a distill job?)")
            files += found
        elif path.is_file() and path.suffix == ".npz":
            files.append(path)
        else:
            raise ValueError(f"DistillArgs.prior_rows: {entry!r} is neither a folder nor an "
                             ".npz file")
    return files


def load_prior(entries: list, width: int) -> tuple[list, list]:
    """The rows of ``prior_rows``: lists of ``(M, width)`` observations and ``(M, 3)``
    actions, checked against the student's observation width."""
    xs, ys = [], []
    for path in prior_files(entries):
        with np.load(path) as data:
            x, y = data["obs"], data["actions"]
        if x.ndim != 2 or x.shape[1] != width or y.shape != (len(x), 3):
            raise ValueError(f"DistillArgs.prior_rows: {str(path)!r} holds observations of "
                             f"shape {x.shape} and actions {y.shape}; the student observes "
                             f"{width} features (its n_neighbors must be the rows')")
        xs.append(x)
        ys.append(y)
    return xs, ys


def _teacher(args: DistillArgs):
    from dwenv.policy import make_policy

    return make_policy(args.teacher, rule=args.teacher_rule)


def _new_student(args: DistillArgs, train, config, obs: np.ndarray):
    """A fresh SB3 PPO model for ``config``, its input scaling from ``obs``."""
    import torch
    from stable_baselines3 import PPO

    from dwenv.dagger import standardizer
    from dwenv.sb3 import DownwashVecEnv

    kwargs = {"net_arch": list(args.net_arch), "log_std_init": train.log_std_init,
              "activation_fn": {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[args.activation]}
    scaling = dict(zip(("mean", "std"), standardizer(obs), strict=True)) \
        if args.standardize else {}
    if args.extractor == "sets":
        from dwenv.extractors import NeighborSets

        kwargs.update(features_extractor_class=NeighborSets, features_extractor_kwargs={
            "n_neighbors": config.n_neighbors, "width": args.set_width, **scaling,
            **({"size": True} if config.observe_size else {})})
    elif args.standardize:
        from dwenv.extractors import Standardize

        kwargs.update(features_extractor_class=Standardize,
                      features_extractor_kwargs=scaling)
    venv = DownwashVecEnv(config, n_envs=1)
    return PPO("MlpPolicy", venv, seed=train.seed, device="cpu", verbose=0,
               policy_kwargs=kwargs)


def _initial_student(args: DistillArgs, config):
    """The model ``init_from`` names, checked against what ``config`` observes."""
    from stable_baselines3 import PPO

    from dwenv.models import resolve
    from dwenv.sb3 import DownwashVecEnv

    path = resolve(args.init_from)
    model = PPO.load(path, device="cpu")
    want = DownwashVecEnv(config, n_envs=1).observation_space.shape
    if tuple(model.observation_space.shape) != tuple(want):
        raise SystemExit(f"distill: init_from {args.init_from!r} observes "
                         f"{model.observation_space.shape[0]} features per UAV, the student's "
                         f"config {want[0]}: its n_neighbors must be the model's")
    return model


def _evaluate(model, config, args: DistillArgs) -> dict:
    from dwenv.evaluation import evaluate
    from dwenv.learned import SB3Policy

    result = evaluate(SB3Policy(model, action_repeat=config.action_repeat), config,
                      episodes=args.eval_episodes, seed=args.eval_seed, progress=False)
    a = result.aggregates
    return {"success_rate": a["success_rate"], "collision_rate": a["collision_rate"],
            "stuck_rate": a["stuck_rate"], "transition_time_mean": a["transition_time_mean"],
            "episode_time_mean": float(np.mean([r["time"] for r in result.records]))}


def main(argv=None, prog: str | None = None) -> int:
    import torch
    from stable_baselines3 import PPO
    from tqdm import tqdm

    from dwenv.dagger import collect, contact_weights, fit_actor
    from dwenv.learned import OBSERVATION_FIELDS, SB3Policy
    from dwenv.provenance import provenance, write_json
    from dwenv.training import plot_learning_curve

    torch.set_num_threads(1)  # see dwenv.training
    args = parse_args(argv, prog=prog)
    train = args.train_args()
    config = train.env_config()  # held-out evaluations: the student's own config
    flown = args.configs()
    out = Path(args.out)
    try:
        prepare_output(out)
    except ValueError as exc:  # an --out it cannot write: before any episode is flown
        raise SystemExit(f"distill: {exc}") from None
    (out / "data").mkdir(exist_ok=True)
    (out / "checkpoints").mkdir(exist_ok=True)
    progress_file = out / "progress.json"
    done = -1
    if args.resume and progress_file.is_file():
        done = int(json.loads(progress_file.read_text())["iteration"])
    model = None  # made after the first iteration, from its rows (or init_from's)
    if done >= 0:
        model = PPO.load(out / "checkpoints" / f"iter_{done:03d}.zip", device="cpu")
        print(f"resuming after iteration {done}")
    else:  # a new job: whatever an earlier one left here is no resume point
        net_arch = list(args.net_arch)
        if args.init_from:
            model = _initial_student(args, config)
            net_arch = list(model.policy_kwargs.get("net_arch", net_arch))
        progress_file.unlink(missing_ok=True)
        (out / "eval.csv").unlink(missing_ok=True)
        write_json(out / "distill.json", dataclasses.asdict(args))
        # the student's layers, so that args.json says what the network is
        write_json(out / "args.json", {**dataclasses.asdict(train), "net_arch": net_arch})
        write_json(out / "config.json", provenance(config))
    rows = _read_csv(out / "eval.csv")
    rows = [r for r in rows if int(r["iteration"]) <= done]
    _write_csv(out / "eval.csv", rows)
    from dwenv.core.observation import obs_dim

    try:
        xs, ys = load_prior(args.prior_rows, obs_dim(config))
    except ValueError as exc:
        raise SystemExit(f"distill: {exc}") from None
    prior = sum(len(x) for x in xs)
    data = [np.load(out / "data" / f"iter_{i:03d}.npz") for i in range(done + 1)]
    xs += [d["obs"] for d in data]
    ys += [d["actions"] for d in data]
    teacher = _teacher(args)
    bar = tqdm(total=args.iterations, initial=done + 1, desc="dagger",
               disable=not args.progress)
    for it in range(done + 1, args.iterations):
        start = time.time()
        beta = args.beta(it)
        student = (SB3Policy(model, action_repeat=config.action_repeat)
                   if model is not None else None)
        got, outcomes = [], []
        share = np.array_split(np.arange(args.episodes), len(flown))
        for cfg, ks in zip(flown, share, strict=True):
            if not len(ks):
                continue
            seed = 600_000 + args.seed * 100_000 + it * 1000 + int(ks[0])
            # the student observes as it is flown: its own observation settings, every config
            sees = cfg.replace(**{k: getattr(config, k) for k in OBSERVATION_FIELDS})
            x, y, won = collect(teacher, student if beta < 1 else None, cfg, len(ks), seed,
                                beta, every=args.every, obs_config=sees)
            got.append((x, y))
            outcomes += won
        width = obs_dim(config)
        x = np.concatenate([g[0] for g in got] or [np.zeros((0, width), np.float32)])
        y = np.concatenate([g[1] for g in got] or [np.zeros((0, 3), np.float32)])
        np.savez(out / "data" / f"iter_{it:03d}.npz", obs=x, actions=y)
        xs.append(x)
        ys.append(y)
        rows_x = np.concatenate(xs)
        if not len(rows_x):
            raise SystemExit("distill: no rows to fit (episodes 0 and no prior_rows)")
        if model is None:  # input scaling from the first fit's rows (prior ones included)
            model = _new_student(args, train, config, rows_x)
        weights = None if args.contact_weight == 1 else contact_weights(
            rows_x, config.n_neighbors, args.contact_radius, args.contact_weight,
            size=config.observe_size)
        loss = fit_actor(model.policy, rows_x, np.concatenate(ys), args.updates_at(it),
                         schedule=args.lr_schedule,
                         seed=args.seed + it, batch_size=args.batch_size,
                         learning_rate=args.learning_rate, weights=weights)
        model.save(out / "checkpoints" / f"iter_{it:03d}.zip")
        row = {"iteration": it, "beta": beta, "updates": args.updates_at(it),
               "rows": sum(len(v) for v in xs) - prior,
               "prior_rows": prior,
               "loss": loss, "student_collect_success": (float(np.mean(outcomes))
                                                         if outcomes else float("nan")),
               **_evaluate(model, config, args), "seconds": time.time() - start}
        rows.append(row)
        _write_csv(out / "eval.csv", rows)
        write_json(progress_file, {"iteration": it})
        bar.update(1)
        print(json.dumps(row))
    bar.close()
    model.save(out / "final.zip")
    plot_learning_curve(out, x_key="iteration", x_scale=1, x_label="DAgger iteration")
    return 0


def _read_csv(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    with path.open("w", newline="") as fh:
        names = list(dict.fromkeys(k for row in rows for k in row))  # an older job's
        writer = csv.DictWriter(fh, fieldnames=names, restval="")  # rows lack new columns
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    sys.exit(main())
