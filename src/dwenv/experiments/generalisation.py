"""The generalisation set: one policy against baselines at several fleet sizes and
densities, on the same held-out episodes, paired (docs/RL.md, "Generalisation").

``dwenv generalise --policy ppo:MODEL --against orca_jet orca`` flies the ``paper``
scenario at N = 10, 20 and 30 (half hovering, half crossing) at the paper's density and
at half of it (:func:`dwenv.curriculum.paper_mix`), every policy on the same episodes
(seeds from 300000, far from training and Table 1), through the sweep engine (Ray
workers where installed, resumable), and compares each baseline with the policy by
McNemar's exact test. Writes ``generalisation.csv``/``.json`` and ``generalisation.png``.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

from dwenv.curriculum import paper_mix
from dwenv.evaluation import paired_comparison
from dwenv.overrides import check_keys, labelled, merge
from dwenv.sweep.spec import Cell

SIZES = (10, 20, 30)
DENSITIES = (1.0, 0.5)


@dataclass(frozen=True)
class GeneralisationConfig:
    """What to fly. ``overrides`` are EnvConfig overrides under every cell (the shape,
    the downwash model, ...); each (N, density) entry is laid over them.
    ``policy_overrides`` are laid over those for the policy's cells alone (a planner's
    own interaction shape against baselines on theirs: ``{"shape": "cylinder", "r_alpha":
    0.4}``); with them the policy may be a planner that is also among the baselines."""

    policy: str
    against: tuple[str, ...] = ("orca_jet",)
    sizes: tuple[int, ...] = SIZES
    densities: tuple[float, ...] = DENSITIES
    episodes: int = 100
    seed: int = 300_000
    planner_rule: str = "vehicle"
    overrides: dict = field(default_factory=dict)
    policy_overrides: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        own = "GeneralisationConfig"
        if not isinstance(self.policy_overrides, dict):
            raise ValueError(f"{own}.policy_overrides = {self.policy_overrides!r}: must be a "
                             "dict of EnvConfig overrides")
        check_keys(self.policy_overrides)
        if self.policy in self.against and not self.policy_overrides:
            raise ValueError(f"{own}.against = {self.against!r} holds the policy itself "
                             "(with the same config: give it policy_overrides to compare "
                             "a planner with itself on another config)")
        for n in self.sizes:
            if not (isinstance(n, int) and n >= 2):
                raise ValueError(f"{own}.sizes: {n!r} must be an integer >= 2")
        for rho in self.densities:
            if not (isinstance(rho, (int, float)) and rho > 0):
                raise ValueError(f"{own}.densities: {rho!r} must be > 0")
        if not (isinstance(self.episodes, int) and self.episodes >= 1):
            raise ValueError(f"{own}.episodes = {self.episodes!r}: must be an integer >= 1")
        from dwenv.policy import make_policy

        for name in (self.policy, *self.against):  # a bad name stops it before any folder
            make_policy(name, rule=self.planner_rule, load=False)

    @property
    def label(self) -> str:
        """The policy's name, with its own overrides where it has any."""
        return labelled(self.policy, self.policy_overrides)

    def cells(self) -> list[tuple[dict, Cell]]:
        """``(label, cell)`` per (N, density, policy), the policy first in each group."""
        out = []
        for n in self.sizes:
            for rho, entry in zip(self.densities, paper_mix([n], self.densities), strict=True):
                over = merge(self.overrides, entry)
                mine = merge(over, self.policy_overrides)
                out.append(({"n": n, "density": rho, "role": "policy", "policy": self.policy},
                            Cell(self.policy, self.planner_rule, mine, {}, self.episodes,
                                 self.seed)))
                for policy in self.against:
                    out.append(({"n": n, "density": rho, "role": "against", "policy": policy},
                                Cell(policy, self.planner_rule, over, {}, self.episodes,
                                     self.seed)))
        return out


def run(cfg: GeneralisationConfig, out: str | Path, workers: int | None = 1,
        address: str | None = None, progress: bool = True) -> list[dict]:
    """One row per (N, density, baseline): both success rates with their intervals, the
    transition times, and the paired difference (policy minus baseline) with McNemar's
    p-value."""
    from dwenv.sweep.engine import run_cells

    labelled = cfg.cells()
    records = run_cells([c for _, c in labelled], out, chunk=min(50, cfg.episodes),
                        workers=workers, address=address, progress=progress)
    by = {(lab["n"], lab["density"], lab["role"], lab["policy"]): rec
          for (lab, _), rec in zip(labelled, records, strict=True)}
    rows = []
    for n in cfg.sizes:
        for rho in cfg.densities:
            mine = by[(n, rho, "policy", cfg.policy)]
            for other in cfg.against:
                theirs = by[(n, rho, "against", other)]
                cmp = paired_comparison(mine["records"], theirs["records"])
                a, b = mine["aggregates"], theirs["aggregates"]
                rows.append({
                    "n": n, "density": rho, "policy": cfg.label, "against": other,
                    "episodes": cfg.episodes, "seed": cfg.seed,
                    "success": a["success_rate"], "success_ci95": a["success_ci95"],
                    "against_success": b["success_rate"],
                    "against_success_ci95": b["success_ci95"],
                    "transition_time": a["transition_time_mean"],
                    "against_transition_time": b["transition_time_mean"],
                    "collision_rate": a["collision_rate"],
                    "against_collision_rate": b["collision_rate"],
                    "difference": cmp["difference"], "difference_ci95": cmp["difference_ci95"],
                    "only_policy": cmp["only_a"], "only_against": cmp["only_b"],
                    "p_value": cmp["p_value"]})
    return rows


def format_table(rows: list[dict]) -> str:
    """The rows as a markdown table."""
    lines = ["| N | density | against | policy success % [95% CI] | baseline % [95% CI] | "
             "difference, points [95% CI] | McNemar p | transition s (policy / baseline) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        (lo, hi), (blo, bhi) = r["success_ci95"], r["against_success_ci95"]
        dlo, dhi = r["difference_ci95"]
        lines.append(
            f"| {r['n']} | {r['density']:g} | {r['against']} | {100 * r['success']:.1f} "
            f"[{100 * lo:.1f}, {100 * hi:.1f}] | {100 * r['against_success']:.1f} "
            f"[{100 * blo:.1f}, {100 * bhi:.1f}] | {100 * r['difference']:+.1f} "
            f"[{100 * dlo:+.1f}, {100 * dhi:+.1f}] | {r['p_value']:.3g} | "
            f"{_seconds(r['transition_time'])} / {_seconds(r['against_transition_time'])} |")
    return "\n".join(lines)


def _seconds(t) -> str:
    """A mean transition time, or "-" where no episode succeeded (NaN, or None in JSON)."""
    return "-" if t is None or t != t else f"{t:.2f}"


def save(rows: list[dict], cfg: GeneralisationConfig, out: str | Path) -> list[Path]:
    """``generalisation.csv``, ``.json`` (with the config and provenance) and ``.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dwenv.provenance import provenance, write_json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "generalisation.csv"
    flat = [{k: (";".join(f"{x:.6g}" for x in v) if isinstance(v, list) else v)
             for k, v in r.items()} for r in rows]
    with csv_path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(flat[0]))
        w.writeheader()
        w.writerows(flat)
    json_path = write_json(out / "generalisation.json", {
        **provenance(), "policy": cfg.policy, "against": list(cfg.against),
        "sizes": list(cfg.sizes), "densities": list(cfg.densities), "episodes": cfg.episodes,
        "seed": cfg.seed, "planner_rule": cfg.planner_rule, "overrides": cfg.overrides,
        "policy_overrides": cfg.policy_overrides, "rows": rows})
    fig, axes = plt.subplots(1, len(cfg.densities), figsize=(5 * len(cfg.densities), 4),
                             squeeze=False, sharey=True)
    for ax, rho in zip(axes[0], cfg.densities, strict=True):
        sub = [r for r in rows if r["density"] == rho]
        series = {cfg.label: [(r["n"], r["success"], r["success_ci95"]) for r in sub
                               if r["against"] == cfg.against[0]]}
        for other in cfg.against:
            series[other] = [(r["n"], r["against_success"], r["against_success_ci95"])
                             for r in sub if r["against"] == other]
        for name, pts in series.items():
            ns = [p[0] for p in pts]
            ys = [100 * p[1] for p in pts]
            # at least 0: cells recorded before wilson_interval held its proportion may
            # carry an upper end a rounding below 100%
            err = [[max(0.0, 100 * (p[1] - p[2][0])) for p in pts],
                   [max(0.0, 100 * (p[2][1] - p[1])) for p in pts]]
            ax.errorbar(ns, ys, yerr=err, marker="o", capsize=3, label=name)
        ax.set_title(f"density {rho:g} x the paper's")
        ax.set_xlabel("UAVs (half hovering, half crossing)")
        ax.set_xticks(list(cfg.sizes))
    axes[0][0].set_ylabel("success % (95% CI)")
    axes[0][0].set_ylim(0, 100)
    axes[0][-1].legend(fontsize=8)
    fig.suptitle(f"held-out episodes from seed {cfg.seed}, {cfg.episodes} per point", fontsize=9)
    fig.tight_layout()
    png = out / "generalisation.png"
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return [csv_path, json_path, png]
