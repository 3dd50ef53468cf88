"""``dwenv tune-shape``: the interaction shape (and planner parameters) with the highest
success, found by Optuna, its trials flown through the sweep engine (docs/SWEEPS.md).

Why Optuna's own study with Ray workers rather than Ray Tune: the study's storage is
a SQLite file in the output folder, which is what makes a killed study resume (Optuna
reloads every finished trial), and the trials are plain sweep cells, so they reuse the
engine's journal, its Ray tasks and its paired episodes. Ray Tune would bring a second
scheduler and a second checkpoint format for the same job.

Each round asks the study for as many trials as there are workers, flies them all on
the same episodes (seeds ``seed .. seed + episodes - 1``: the trials are paired, so
their differences are the shapes', not the episodes'), and tells the study each
success rate. The best trial is then flown on held-out seeds, with its 95% interval,
and compared, paired on those seeds (McNemar), with the paper's Table 1 shapes.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from dwenv.overrides import flatten, merge
from dwenv.policy import PLANNER_RULES
from dwenv.provenance import dumps, provenance, write_json
from dwenv.sweep.spec import Cell, _nest

PAPER_SHAPES = (("sphere", 0.45, 1.2), ("sphere", 0.50, 1.2), ("cylinder", 0.45, 1.2),
                ("cylinder", 0.50, 1.2))
DEFAULT_SPACE = {"r_alpha": [0.3, 0.9], "h_alpha": [0.3, 3.0]}


@dataclass(frozen=True)
class TuneConfig:
    """A shape study.

    Attributes:
        policy: The planner (``orca``, ``orca_jet``, ``flocking``).
        shape: ``sphere`` or ``cylinder``; a sphere's space has no ``h_alpha``.
        space: Parameter -> ``[low, high]`` (floats) or a list of choices: ``r_alpha``,
            ``h_alpha``, ``planner.<field>`` for planner parameters, any other EnvConfig
            field by its dotted name.
        trials: Finished trials the study ends with (a resumed study counts its old ones).
        episodes: Episodes per trial, on the common seeds ``seed ..``.
        seed: The trials' first seed.
        heldout_episodes: Episodes of the re-evaluation of the best trial and the paper's
            shapes, on seeds ``heldout_seed ..`` no trial flew.
        heldout_seed: The held-out first seed.
        planner_rule: The planners' horizons (``"paper"``: Table 1's).
        base: EnvConfig overrides every trial shares (``--set`` / ``--config``).
        sampler_seed: The TPE sampler's seed.
    """

    policy: str = "orca"
    shape: str = "cylinder"
    space: dict = field(default_factory=dict)
    trials: int = 40
    episodes: int = 50
    seed: int = 0
    heldout_episodes: int = 200
    heldout_seed: int = 300_000
    planner_rule: str = "paper"
    base: dict = field(default_factory=dict)
    sampler_seed: int = 0

    def __post_init__(self) -> None:
        if self.shape not in ("sphere", "cylinder"):
            raise ValueError(f"shape = {self.shape!r}: must be 'sphere' or 'cylinder'")
        if self.planner_rule not in PLANNER_RULES:
            raise ValueError(f"planner_rule = {self.planner_rule!r}: must be one of "
                             f"{PLANNER_RULES}")
        for name in ("trials", "episodes", "heldout_episodes"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name} = {v!r}: must be an integer >= 1")
        from dwenv.policy import make_policy

        make_policy(self.policy, rule=self.planner_rule, load=False)  # a bad name, now
        for key, rng in self.search_space().items():
            if not (isinstance(rng, list) and rng):
                raise ValueError(f"space[{key!r}] = {rng!r}: must be [low, high] or a list "
                                 "of choices")
            if len(rng) == 2 and all(isinstance(x, (int, float)) for x in rng) and not (
                    rng[0] < rng[1]):
                raise ValueError(f"space[{key!r}] = {rng!r}: low must be below high")

    def search_space(self) -> dict:
        space = dict(DEFAULT_SPACE) if not self.space else dict(flatten(self.space))
        if self.shape == "sphere":
            space.pop("h_alpha", None)
        return space

    def cell(self, params: dict, heldout: bool = False, shape: str | None = None) -> Cell:
        """The sweep cell of one point of the space."""
        planner = {k[len("planner."):]: v for k, v in params.items() if k.startswith("planner.")}
        env = {k: v for k, v in params.items() if not k.startswith("planner.")}
        over = merge(self.base, {**_nest(env), "shape": shape or self.shape})
        if over["shape"] == "sphere":
            over.pop("h_alpha", None)
        return Cell(self.policy, self.planner_rule, over, planner,
                    self.heldout_episodes if heldout else self.episodes,
                    self.heldout_seed if heldout else self.seed)


def _suggest(trial, space: dict) -> dict:
    params = {}
    for key, rng in space.items():
        if len(rng) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                 for x in rng):
            if all(isinstance(x, int) for x in rng):
                params[key] = trial.suggest_int(key, rng[0], rng[1])
            else:
                params[key] = trial.suggest_float(key, float(rng[0]), float(rng[1]))
        else:
            params[key] = trial.suggest_categorical(key, list(rng))
    return params


def _optuna():
    try:
        import optuna
    except ModuleNotFoundError:
        raise ModuleNotFoundError("dwenv tune-shape needs the 'sweep' extra (optuna is "
                                  "missing): pip install 'dwenv[sweep]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def run_study(cfg: TuneConfig, out: str | Path, *, workers: int | None = None,
              address: str | None = None, progress: bool = True) -> dict:
    """Run (or resume) the study in ``out``; returns the summary written to ``tuned.json``."""
    import os

    from dwenv.sweep.engine import run_cells

    optuna = _optuna()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    space = cfg.search_space()
    storage = f"sqlite:///{(out / 'study.db').resolve()}"
    study = optuna.create_study(study_name="tune-shape", storage=storage, direction="maximize",
                                load_if_exists=True,
                                sampler=optuna.samplers.TPESampler(seed=cfg.sampler_seed))
    write_json(out / "tune_config.json", {**provenance(), "tune_config": cfg})
    # trials a kill left running are failed now, so the study asks again
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    batch = workers or os.cpu_count() or 1  # trials a round: one per worker
    trial_store = out / "trials"

    def n_complete() -> int:
        return len(study.get_trials(deepcopy=False,
                                    states=(optuna.trial.TrialState.COMPLETE,)))

    from tqdm import tqdm

    bar = tqdm(total=cfg.trials, initial=n_complete(), desc="trials", disable=not progress)
    while n_complete() < cfg.trials:
        k = min(batch, cfg.trials - n_complete())
        asked = [study.ask() for _ in range(k)]
        points = [_suggest(t, space) for t in asked]
        cells = [cfg.cell(p) for p in points]
        records = run_cells(cells, trial_store, chunk=max(1, math.ceil(cfg.episodes / 2)),
                            workers=workers, address=address, progress=False)
        for t, rec in zip(asked, records, strict=True):
            a = rec["aggregates"]
            t.set_user_attr("cell", rec["cell"])
            t.set_user_attr("transition_time_mean", a["transition_time_mean"])
            t.set_user_attr("collision_rate", a["collision_rate"])
            study.tell(t, a["success_rate"])
        bar.update(n_complete() - bar.n)
    bar.close()
    return summarise(cfg, study, out, workers=workers, address=address)


def best_trial(study):
    """The best finished trial: highest success, then shortest transition time."""
    import optuna

    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))

    def key(t):
        tt = t.user_attrs.get("transition_time_mean")
        return (t.value, -(tt if tt is not None else math.inf), -t.number)

    return max(done, key=key)


def summarise(cfg: TuneConfig, study, out: Path, *, workers=None, address=None) -> dict:
    """Held-out re-evaluation of the best trial and the paper's shapes, paired; files."""
    import csv

    from dwenv.evaluation import paired_comparison
    from dwenv.sweep.engine import run_cells

    best = best_trial(study)
    params = dict(best.params)
    # the paper's shapes fly with the base config and the planner's default parameters
    cells = [cfg.cell(params, heldout=True)] + [
        cfg.cell({"r_alpha": r, "h_alpha": h}, heldout=True, shape=shape)
        for shape, r, h in PAPER_SHAPES]
    recs = run_cells(cells, out / "heldout", chunk=50, workers=workers, address=address,
                     progress=False)
    tuned = recs[0]
    rows = []
    for (shape, r, h), rec in zip(PAPER_SHAPES, recs[1:], strict=True):
        pc = paired_comparison(tuned["records"], rec["records"])
        rows.append({"shape": shape, "r_alpha": r, "h_alpha": h if shape == "cylinder" else None,
                     "aggregates": rec["aggregates"], "paired": pc})
    summary = {
        **provenance(cells[0].config()), "policy": cfg.policy, "shape": cfg.shape,
        "planner_rule": cfg.planner_rule, "force_model": tuned["config"]["downwash_params"][
            "force_model"] if tuned["config"]["downwash"] else "off",
        "best": {"trial": best.number, "params": params, "search_success_rate": best.value,
                 "search_episodes": cfg.episodes, "heldout": tuned["aggregates"],
                 "heldout_seed": cfg.heldout_seed, "heldout_episodes": cfg.heldout_episodes},
        "paper_shapes": rows, "trials": len(study.trials), "tune_config": cfg}
    write_json(out / "tuned.json", summary)
    with (out / "trials.csv").open("w", newline="") as fh:
        keys = sorted({k for t in study.trials for k in t.params})
        w = csv.writer(fh)
        w.writerow(["trial", "state", "success_rate", *keys, "transition_time_mean"])
        for t in study.trials:
            w.writerow([t.number, t.state.name, t.value, *[t.params.get(k) for k in keys],
                        t.user_attrs.get("transition_time_mean")])
    plot_study(study, out / "trials.png", cfg)
    return json.loads(dumps(summary, indent=None))


def plot_study(study, path: Path, cfg: TuneConfig) -> Path:
    """Success by trial, and over (r_alpha, h_alpha) where both are searched."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna

    done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    two = all("r_alpha" in t.params and "h_alpha" in t.params for t in done) and done
    fig, axes = plt.subplots(1, 2 if two else 1, figsize=(11 if two else 6, 4), squeeze=False)
    ax = axes[0, 0]
    ax.plot([t.number for t in done], [100 * t.value for t in done], "o", ms=4)
    best = []
    for t in done:
        best.append(max(best[-1] if best else -1, 100 * t.value))
    ax.plot([t.number for t in done], best, "-", color="C3", label="best so far",
            drawstyle="steps-post")  # it changes at a trial, not between two
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # trials are numbered
    ax.set_xlabel("trial")
    ax.set_ylabel(f"success % ({cfg.episodes} paired episodes)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    if two:
        ax = axes[0, 1]
        sc = ax.scatter([t.params["r_alpha"] for t in done], [t.params["h_alpha"] for t in done],
                        c=[100 * t.value for t in done], cmap="viridis", vmin=0, vmax=100)
        fig.colorbar(sc, ax=ax, label="success %")
        ax.set_xlabel("r_alpha (m)")
        ax.set_ylabel("h_alpha (m)")
    fig.suptitle(f"tune-shape: {cfg.policy} {cfg.shape}, planner horizons {cfg.planner_rule}",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
