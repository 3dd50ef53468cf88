"""``dwenv sweep --plot``: success over (r_alpha, h_alpha), one heat map per planner and model.

Each panel is one (policy, downwash model) pair: columns are r_alpha, rows are the
cylinder's h_alpha, and a bottom row ``sphere`` holds the sphere cells (which have no
h_alpha). A tile shows the success rate in % with its 95% Wilson interval below;
tiles the sweep did not run are blank. Cells that differ in anything else (another
scenario, planner parameter, ...) go to panels of their own, named by what differs.
A sweep that varies no shape (every panel would hold one tile: fleet sizes, force
models, planner parameters) is drawn instead as success over the numeric setting with the
most values, a line per combination of the others, or as bars where none is a number.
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
    if panels and all(len(cells) == 1 for cells in panels.values()):
        return _plot_profile(rows, path)  # nothing varies the shape: success over what does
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


_STATS = ("cell", "episodes", "seed", "success_rate", "success_lo", "success_hi",
          "transition_time_mean", "collision_rate", "stuck_rate", "wall_s")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _plot_profile(rows: list[dict], path: Path) -> Path:
    """A sweep that does not vary the shape: success (with its interval) over the numeric
    setting with the most values, one line per combination of the other settings that
    vary (the policy, the force model ...); a bar per cell where no setting is a number."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    keys = list(dict.fromkeys(k for r in rows for k in r if k not in _STATS))
    varying = [k for k in keys if len({str(r.get(k)) for r in rows}) > 1]
    shared = "; ".join(f"{k} {rows[0].get(k)}" for k in keys if k not in varying)
    columns = {k: tuple(str(r.get(k)) for r in rows) for k in varying}
    # one setting under two names (downwash_params.force_model and force_model): the shorter
    vary = [k for k in varying if not any(columns[o] == columns[k] and (len(o), o) < (len(k), k)
                                          for o in varying)]
    numeric = [k for k in vary if all(_number(r.get(k)) for r in rows)]
    x_key = max(numeric, key=lambda k: len({r[k] for r in rows}), default=None)
    fig, ax = plt.subplots(figsize=(7.2, 4.6))
    if x_key is not None:
        others = [k for k in vary if k != x_key]
        series: dict[str, list[dict]] = {}
        for r in rows:
            label = ", ".join(f"{k} {r.get(k)}" for k in others) or "all"
            series.setdefault(label, []).append(r)
        values = [r[x_key] for r in rows]
        span = (max(values) - min(values)) or 1.0
        for k, (label, part) in enumerate(series.items()):
            part = sorted(part, key=lambda r: r[x_key])
            dodge = (k - (len(series) - 1) / 2) * 0.012 * span  # equal points side by side
            x = np.array([r[x_key] for r in part], dtype=float) + dodge
            y = np.array([100 * r["success_rate"] for r in part])
            err = np.array([[100 * (r["success_rate"] - r["success_lo"]) for r in part],
                            [100 * (r["success_hi"] - r["success_rate"]) for r in part]])
            ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=label)
        ax.set_xlabel(x_key)
        if len(series) > 1:
            ax.legend(fontsize=7)
    else:
        labels = [", ".join(f"{k} {r.get(k)}" for k in vary) or r["cell"] for r in rows]
        y = np.array([100 * r["success_rate"] for r in rows])
        err = np.array([[100 * (r["success_rate"] - r["success_lo"]) for r in rows],
                        [100 * (r["success_hi"] - r["success_rate"]) for r in rows]])
        ax.bar(range(len(rows)), y, yerr=err, capsize=3, color="C0")
        ax.set_xticks(range(len(rows)), labels, rotation=30, ha="right", fontsize=7)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success % [95% Wilson CI]")
    ax.grid(alpha=0.3)
    episodes = sorted({r["episodes"] for r in rows})
    ax.set_title(f"Sweep: success ({'/'.join(map(str, episodes))} episodes a point)"
                 + (f"\n{shared}" if shared else ""), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
