"""The paper's Table 1: planners x shapes on the ``paper`` scenario with downwash on.

Every configuration is evaluated on the same episodes (same seed), through the same
downwash-aware dynamics, with the success criterion given explicitly in
:class:`Table1Config` and printed beside the table.
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

from dwenv.config import EnvConfig
from dwenv.physics import QuadrotorParams
from dwenv.physics.params import DYNAMICS, FORCE_MODELS
from dwenv.physics.vehicles import get_vehicle
from dwenv.policy import PLANNER_RULES, PLANNERS
from dwenv.provenance import provenance, write_json
from dwenv.sweep.spec import Cell
from dwenv.validation import check_choice, check_int

# Table 1 of the paper: (planner, shape, r_alpha) -> (transition time s, success %)
PAPER = {
    ("flocking", "sphere", 0.45): (6.98, 44), ("flocking", "sphere", 0.50): (7.12, 69),
    ("flocking", "cylinder", 0.45): (7.93, 59), ("flocking", "cylinder", 0.50): (8.34, 71),
    ("orca", "sphere", 0.45): (6.93, 32), ("orca", "sphere", 0.50): (5.98, 37),
    ("orca", "cylinder", 0.45): (6.34, 36), ("orca", "cylinder", 0.50): (6.84, 41),
}
SHAPES = (("sphere", 0.45), ("sphere", 0.50), ("cylinder", 0.45), ("cylinder", 0.50))


@dataclass(frozen=True)
class Table1Config:
    """The Table 1 experiment and its success criterion.

    Attributes:
        planners: Planners to evaluate.
        episodes: Episodes per configuration (paper: 100).
        seed: Episode k of every configuration uses seed + k.
        h_alpha: Cylinder height, m (paper: h_alpha / 2 = 0.6).
        downwash: Fly with downwash (paper: on).
        arrival_tol: Arrival tolerance, m.
        arrival_rule: ``"latched"``: a UAV counts as arrived once it has been within
            ``arrival_tol`` of its goal (hovering UAVs from the start), so the offsets
            the repulsion holds hovering UAVs at do not fail an episode;
            ``"simultaneous"``: all at their goals at once.
        body_height: Body disc height for collisions, m.
        min_separation: Smallest distance between starts (and between goals), m.
        jet_clearance: Smallest horizontal distance between starts (and between goals), m:
            0.3 = 2 r_uav keeps every start out of every jet; 0 allows stacked starts.
        travel_depth: Depth of the crossing UAVs' start and goal slabs, m (0: the box's
            faces).
        max_time: Time limit, s; UAVs not arrived by then are stuck.
        force_model: The downwash model (``"jet"``: the measured default; ``"bounded"``:
            the pre-calibration default; see docs/MODEL.md).
        vehicle: The vehicle profile every UAV flies.
        att_omega: Attitude natural frequency of the dynamics, rad/s (``None``: the
            vehicle's).
        dynamics: ``"quadrotor"`` or ``"point"`` (the paper's eq. 19).
        overrides: EnvConfig overrides applied to every configuration (``--set``,
            ``--config``; ``dwenv.overrides``); the shape fields stay the table's.
        planner_rule: The planners' horizon: ``"paper"`` (default: ORCA's tau =
            r_alpha / V_max, flocking's eqs. 20-25 as written) or ``"vehicle"``
            (``EnvConfig.response_time``).
        ppo: Path of a learned SB3 PPO model (``.zip``) to evaluate as one more row, or
            ``None``. Its observation carries no shape, so it is one row, evaluated with
            the shape it was trained with (``<model>.json`` beside it, else sphere 0.45),
            which only matters for the interaction-shape statistics.
        tuned: ``tuned.json`` files of ``dwenv tune-shape`` studies: each adds a row, its
            best shape (and planner parameters) flown on the table's episodes with the
            table's physics and horizons (whatever model the study searched under).
    """

    planners: tuple[str, ...] = ("flocking", "orca")
    episodes: int = 100
    seed: int = 0
    h_alpha: float = 1.2
    downwash: bool = True
    arrival_tol: float = 0.1
    arrival_rule: str = "latched"
    body_height: float = 0.05
    min_separation: float = 0.3
    jet_clearance: float = 0.3
    travel_depth: float = 1.0
    max_time: float = 20.0
    force_model: str = "jet"
    vehicle: str = "paper"
    att_omega: float | None = None
    dynamics: str = "quadrotor"
    planner_rule: str = "paper"
    overrides: dict = field(default_factory=dict)
    ppo: str | None = None
    tuned: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check_int("Table1Config", "episodes", self.episodes, 1)
        check_int("Table1Config", "seed", self.seed, 0)
        for planner in self.planners:
            check_choice("Table1Config", "planners", planner, PLANNERS)
        check_choice("Table1Config", "force_model", self.force_model, FORCE_MODELS)
        get_vehicle(self.vehicle)
        check_choice("Table1Config", "planner_rule", self.planner_rule, PLANNER_RULES)
        check_choice("Table1Config", "dynamics", self.dynamics, DYNAMICS)

    @property
    def quad(self) -> QuadrotorParams:
        over = {} if self.att_omega is None else {"att_omega": self.att_omega}
        return QuadrotorParams.for_vehicle(self.vehicle, dynamics=self.dynamics, **over)

    def env_config(self, shape: str, r_alpha: float, h_alpha: float | None = None
                   ) -> EnvConfig:
        from dwenv.overrides import build_config

        return build_config({}, self.cell_overrides(shape, r_alpha, h_alpha))

    def cell_overrides(self, shape: str, r_alpha: float, h_alpha: float | None = None) -> dict:
        """The EnvConfig fields of one configuration, as nested dicts (a sweep cell's)."""
        from dwenv.overrides import merge

        base = dict(
            scenario="paper",
            scenario_params=dict(min_separation=self.min_separation,
                                 jet_clearance=self.jet_clearance,
                                 travel_depth=self.travel_depth),
            downwash=self.downwash,
            arrival_tol=self.arrival_tol, arrival_rule=self.arrival_rule,
            body_height=self.body_height, max_time=self.max_time, vehicle=self.vehicle,
            downwash_params={"force_model": self.force_model},
            quad={"dynamics": self.dynamics,
                  **({} if self.att_omega is None else {"att_omega": self.att_omega})})
        shape_fields = dict(shape=shape, r_alpha=r_alpha,
                            h_alpha=self.h_alpha if h_alpha is None else h_alpha)
        return merge(base, {**self.overrides, **shape_fields})

    def cells(self) -> list[tuple[dict, Cell]]:
        """``(row label, sweep cell)`` for every row of the table, in its order."""
        out = []
        for planner in self.planners:
            for shape, r in SHAPES:
                out.append(({"planner": planner, "shape": shape, "r_alpha": r,
                             "h_alpha": self.h_alpha},
                            Cell(planner, self.planner_rule, self.cell_overrides(shape, r), {},
                                 self.episodes, self.seed)))
        for path in self.tuned:
            label, cell = tuned_cell(self, path)
            out.append((label, cell))
        if self.ppo is not None:
            shape = ppo_shape(self.ppo)
            out.append(({"planner": "ppo", **shape},
                        Cell(f"ppo:{self.ppo}", self.planner_rule,
                             self.cell_overrides(**shape), {}, self.episodes, self.seed)))
        return out


def run(cfg: Table1Config, progress: bool = True, workers: int | None = 1,
        out: str | Path | None = None, address: str | None = None) -> list[dict]:
    """One row per (planner, shape, r_alpha): aggregates beside the paper's values.

    The rows are cells of the sweep engine (:mod:`dwenv.sweep.engine`): ``workers`` Ray
    workers (``None``: all cores; 1: in this process, no Ray needed), or the cluster at
    ``address``. With ``out`` the engine's journal is kept there, so a killed run
    resumes; without it, a temporary folder is used and removed.
    """
    import tempfile

    from dwenv.sweep.engine import run_cells

    labelled = cfg.cells()
    cells = [c for _, c in labelled]
    chunk = max(1, min(50, cfg.episodes))
    if out is None:
        with tempfile.TemporaryDirectory(prefix="dwenv_table1_") as tmp:
            records = run_cells(cells, tmp, chunk=chunk, workers=workers, address=address,
                                progress=progress)
    else:
        records = run_cells(cells, out, chunk=chunk, workers=workers, address=address,
                            progress=progress)
    rows = []
    for (label, _), rec in zip(labelled, records, strict=True):
        tt, sr = PAPER.get((label["planner"], label["shape"], label["r_alpha"]), (None, None))
        rows.append({"planner": label["planner"], "shape": label["shape"],
                     "r_alpha": label["r_alpha"],
                     "h_alpha_half": label["h_alpha"] / 2 if label["shape"] == "cylinder"
                     else None, **rec["aggregates"], "paper_transition_time": tt,
                     "paper_success_rate": None if sr is None else sr / 100,
                     "wall_s": rec["wall_s"]})
    return rows


def tuned_cell(cfg: Table1Config, path: str) -> tuple[dict, Cell]:
    """The row of a tune-shape study's best shape: its label and its cell."""
    import json

    from dwenv.overrides import merge
    from dwenv.sweep.spec import _nest

    p = Path(path)
    if not p.is_file():
        raise ValueError(f"tuned = {str(p)!r}: no such file (a tuned.json of dwenv tune-shape)")
    s = json.loads(p.read_text())
    params = dict(s["best"]["params"])
    planner = {k[len("planner."):]: v for k, v in params.items() if k.startswith("planner.")}
    env = {k: v for k, v in params.items() if not k.startswith("planner.")}
    r = env.pop("r_alpha", 0.45)
    h = env.pop("h_alpha", cfg.h_alpha)
    over = merge(cfg.cell_overrides(s["shape"], r, h), _nest(env))
    # the row flies the horizons its study tuned under (a shape tuned for one rule is
    # not the best for the other); a file without the key is Table 1's rule
    rule = s.get("planner_rule", cfg.planner_rule)
    check_choice(f"tuned file {str(p)!r}", "planner_rule", rule, PLANNER_RULES)
    tag = s["force_model"] if rule == cfg.planner_rule else f"{s['force_model']}, {rule} horizons"
    label = {"planner": f"{s['policy']} (tuned, {tag})", "shape": s["shape"],
             "r_alpha": r, "h_alpha": h}
    return label, Cell(s["policy"], rule, over, planner, cfg.episodes, cfg.seed)


def ppo_shape(model_path: str) -> dict:
    """The shape a model was trained with, from its training arguments (or sphere 0.45)."""
    from dwenv.learned import training_args

    args = training_args(model_path) or {}
    return {"shape": args.get("shape", "sphere"), "r_alpha": args.get("r_alpha", 0.45),
            "h_alpha": args.get("h_alpha", 1.2)}


def describe_downwash(cfg: Table1Config) -> str:
    """``on (model jet)`` or ``off``, as the configurations fly it (overrides included)."""
    env = cfg.env_config("sphere", 0.45)
    return f"on (model {env.downwash_params.force_model})" if env.downwash else "off"


def describe_criterion(cfg: Table1Config) -> str:
    """The vehicle and the success criterion, for the figure's title."""
    env = cfg.env_config("sphere", 0.45)
    return (f"vehicle {env.vehicles_label}; success: every UAV arrived ({env.arrival_rule}, "
            f"within {env.arrival_tol} m), no collision, within {env.max_time} s; planner "
            f"horizons {cfg.planner_rule}")


def _f(x, spec=".2f"):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _pct(x):
    return None if x is None else 100 * x


def format_table(rows: list[dict], cfg: Table1Config) -> str:
    env = cfg.env_config("sphere", 0.45)  # what every configuration flies, but its shape
    w = max([9] + [len(r["planner"]) + 1 for r in rows])
    sc = env.scenario_obj
    q = env.quad
    lines = [
        f"Table 1, paper scenario, {cfg.episodes} episodes (seed {cfg.seed}), downwash "
        f"{describe_downwash(cfg)}, vehicle {env.vehicles_label}",
        f"success: every UAV arrived ({env.arrival_rule}, within {env.arrival_tol} m) and no "
        f"collision (bodies r_uav = {env.downwash_params.r_uav:.4g} m x {env.body_height} m,"
        f" or the ground) within {env.max_time} s; starts and goals {sc.min_separation} m "
        f"apart, {sc.jet_clearance} m horizontally; crossing slabs {sc.travel_depth} m deep; "
        f"dynamics {q.dynamics}" + ("" if q.dynamics == "point" else
                                    f", attitude omega {q.att_omega} rad/s")
        + f"; planner horizons: {cfg.planner_rule}",
        f"{'planner':<{w}}{'shape':<9}{'r_a':>5}{'h_a/2':>6}  {'success % [95% CI]':<22}"
        f"{'paper':>6}  {'transition s [95% CI]':<24}{'paper':>6}{'coll %':>8}{'stuck %':>8}",
    ]
    for r in rows:
        lo, hi = r["success_ci95"]
        tlo, thi = r["transition_time_ci95"]
        lines.append(
            f"{r['planner']:<{w}}{r['shape']:<9}{r['r_alpha']:>5.2f}{_f(r['h_alpha_half']):>6}  "
            f"{100 * r['success_rate']:5.1f} [{100 * lo:4.1f}, {100 * hi:4.1f}]{'':<5}"
            f"{_f(_pct(r['paper_success_rate']), '.0f'):>6}  "
            f"{_f(r['transition_time_mean']):>5} [{_f(tlo)}, {_f(thi)}]{'':<9}"
            f"{_f(r['paper_transition_time']):>6}{100 * r['collision_rate']:>8.0f}"
            f"{100 * r['stuck_rate']:>8.0f}")
    return "\n".join(lines)


def save(rows: list[dict], cfg: Table1Config, out_dir: Path, plot: bool = True) -> list[Path]:
    """Write ``table1.csv``, ``table1.json`` and ``table1.png``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    p = out_dir / "table1.csv"
    keys = ["planner", "shape", "r_alpha", "h_alpha_half", "success_rate", "success_ci95",
            "paper_success_rate", "transition_time_mean", "transition_time_ci95",
            "paper_transition_time", "collision_rate", "stuck_rate", "dw_exposure_mean",
            "dw_max_drop_mean", "min_separation_mean", "episodes"]
    with p.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for r in rows:
            w.writerow([" ".join("nan" if v is None else f"{v:.4f}" for v in r[k])
                        if isinstance(r[k], list) else r[k] for k in keys])
    paths.append(p)
    p = out_dir / "table1.json"
    write_json(p, {**provenance(cfg.env_config("sphere", 0.45)), "table1_config": asdict(cfg),
                   "rows": rows})
    paths.append(p)
    if plot:
        paths.append(plot_table(rows, out_dir / "table1.png", downwash=describe_downwash(cfg),
                                criterion=describe_criterion(cfg)))
    return paths


def plot_table(rows: list[dict], path: Path, downwash: str = "on (model jet)",
               criterion: str = "") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = [f"{r['planner']}\n{r['shape']} {r['r_alpha']:.2f}" for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 2, figsize=(max(8, 1.6 * len(rows)), 4.2))
    sr = np.array([r["success_rate"] for r in rows]) * 100
    ci = np.array([r["success_ci95"] for r in rows]) * 100
    axes[0].bar(x, sr, yerr=[sr - ci[:, 0], ci[:, 1] - sr], capsize=4, color="C0", label="dwenv")
    paper_sr = [np.nan if r["paper_success_rate"] is None else 100 * r["paper_success_rate"]
                for r in rows]
    paper_tt = [np.nan if r["paper_transition_time"] is None else r["paper_transition_time"]
                for r in rows]
    axes[0].scatter(x, paper_sr, color="C3", marker="_",
                    s=400, zorder=3, label="paper")
    axes[0].set_ylabel("success rate (%)")
    axes[0].set_ylim(0, 100)
    tt = np.array([r["transition_time_mean"] for r in rows], dtype=float)
    tci = np.array([r["transition_time_ci95"] for r in rows], dtype=float)
    some = np.isfinite(tt)  # rows with no successful episode have no transition time
    err = np.nan_to_num([tt - tci[:, 0], tci[:, 1] - tt])[:, some]
    if some.any():
        axes[1].bar(x[some], tt[some], yerr=err, capsize=4, color="C1", label="dwenv")
    for k in np.flatnonzero(~some):  # x in data, y in axes units: inside whatever the range
        axes[1].text(x[k], 0.02, "no success", rotation=90, ha="center", va="bottom",
                     fontsize=7, color="0.4", transform=axes[1].get_xaxis_transform())
    axes[1].scatter(x, paper_tt, color="C3", marker="_",
                    s=400, zorder=3, label="paper")
    axes[1].set_ylabel("transition time (s), successful episodes")
    axes[1].set_ylim(bottom=0.0)  # after every artist: the top still fits them all
    for ax in axes:
        ax.set_xticks(x, labels, fontsize=7, rotation=35, ha="right")
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Table 1: paper scenario, downwash {downwash} "
                 "(bars: 95% intervals; paper: with downwash)"
                 + (f"\n{criterion}" if criterion else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
