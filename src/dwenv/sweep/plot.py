"""``dwenv sweep --plot``: success over (r_alpha, h_alpha), one heat map per planner and model.

Each panel is one (policy, downwash model) pair: columns are r_alpha, rows are the
cylinder's h_alpha, and a bottom row ``sphere`` holds the sphere cells (which have no
h_alpha). A tile shows the success rate in % with its 95% Wilson interval below;
tiles the sweep did not run are blank. Cells that differ in anything else (another
scenario, planner parameter, ...) go to panels of their own, named by what differs.
The numbers behind the figure are ``cells.jsonl`` and the ``summary.csv`` written beside.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

AXES = ("shape", "r_alpha", "h_alpha")


def summary_rows(records: list[dict]) -> list[dict]:
    """One flat row per cell: its label and headline aggregates."""
    rows = []
    for r in records:
        a = r["aggregates"]
        label = {k: v for k, v in r.items() if k not in (
            "cell", "config", "dwenv_version", "aggregates", "records", "wall_s", "planner",
            "episodes", "seed")}
        cfg = r["config"]
        label.setdefault("shape", cfg["shape"])
        label.setdefault("r_alpha", cfg["r_alpha"])
        if label["shape"] == "cylinder":
            label.setdefault("h_alpha", cfg["h_alpha"])
        label["force_model"] = cfg["downwash_params"]["force_model"] if cfg["downwash"] else "off"
        lo, hi = a["success_ci95"]
        rows.append({"cell": r["cell"], **label, "episodes": r["episodes"], "seed": r["seed"],
                     "success_rate": a["success_rate"], "success_lo": lo, "success_hi": hi,
                     "transition_time_mean": a["transition_time_mean"],
                     "collision_rate": a["collision_rate"], "stuck_rate": a["stuck_rate"],
                     "wall_s": r["wall_s"]})
    return rows


def write_summary(records: list[dict], path: Path) -> Path:
    rows = summary_rows(records)
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    return path


def plot_sweep(records: list[dict], path: Path) -> Path:
    """The heat maps of ``records`` (cell records) as one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = summary_rows(records)
    fixed = ("cell", "episodes", "seed", "success_rate", "success_lo", "success_hi",
             "transition_time_mean", "collision_rate", "stuck_rate", "wall_s", *AXES)
    panels: dict[tuple, list[dict]] = {}
    for r in rows:
        key = tuple(sorted((k, str(v)) for k, v in r.items() if k not in fixed))
        panels.setdefault(key, []).append(r)
    # what every panel shares goes to the figure's title, what tells them apart to theirs
    common = set.intersection(*(set(k) for k in panels)) if panels else set()
    n = len(panels)
    ncol = min(n, 2)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.4 * ncol, 4.6 * nrow), squeeze=False)
    for ax, (key, cells) in zip(axes.flat, panels.items(), strict=False):
        rs = sorted({c["r_alpha"] for c in cells})
        hs = sorted({c["h_alpha"] for c in cells if c["shape"] == "cylinder"})
        has_sphere = any(c["shape"] == "sphere" for c in cells)
        ylabels = [f"cyl h {h:g}" for h in hs] + (["sphere"] if has_sphere else [])
        grid = np.full((len(ylabels), len(rs)), np.nan)
        text = {}
        for c in cells:
            row = len(hs) if c["shape"] == "sphere" else hs.index(c["h_alpha"])
            col = rs.index(c["r_alpha"])
            grid[row, col] = 100 * c["success_rate"]
            text[(row, col)] = (f"{100 * c['success_rate']:.0f}\n[{100 * c['success_lo']:.0f}, "
                                f"{100 * c['success_hi']:.0f}]")
        im = ax.imshow(grid, vmin=0, vmax=100, cmap="viridis", aspect="auto", origin="lower")
        for (row, col), t in text.items():
            ax.text(col, row, t, ha="center", va="center", fontsize=7,
                    color="w" if grid[row, col] < 60 else "k")
        ax.set_xticks(range(len(rs)), [f"{r:g}" for r in rs])
        ax.set_yticks(range(len(ylabels)), ylabels)
        ax.set_xlabel("r_alpha (m)")
        ax.set_title(", ".join(f"{k} {v}" for k, v in key if (k, v) not in common) or "all",
                     fontsize=9)
        fig.colorbar(im, ax=ax, label="success % [95% CI]")
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    episodes = sorted({c["episodes"] for c in rows})
    shared = "; ".join(f"{k} {v}" for k, v in sorted(common))
    fig.suptitle(f"Sweep: success over the interaction shape ({'/'.join(map(str, episodes))} "
                 "episodes a tile; 95% Wilson intervals)" + (f"\n{shared}" if shared else ""),
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
