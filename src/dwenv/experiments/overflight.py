"""How far above another UAV a UAV may fly: the overflight envelope.

Fig. 4's crossing (a UAV flies over one that hovers, section IV.A) flown again at other
vertical gaps and with the hovering UAV moved sideways off the track, under the downwash
model in use. Each (gap, offset) gives the hovering UAV's drop, its largest sideways
excursion and tilt, and whether it left the attitude envelope; the safe gap is the
smallest gap from which every larger gap flown keeps the drop within a tolerance and the
attitude within the envelope. It is the physical side of the shape question: a cylinder
taller than twice the safe gap keeps UAVs apart that could pass each other unharmed
(docs/MODEL.md, "The overflight envelope").
"""

from __future__ import annotations

import csv
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from dwenv.experiments.fig4 import CASES, Fig4Config, case_metrics, simulate
from dwenv.physics.params import describe
from dwenv.provenance import provenance, write_json

# what each row keeps of the Fig. 4 metrics
FIELDS = ("drop", "horizontal", "max_tilt_bottom", "flipped", "bottom_back", "min_gap",
          "peak_dw", "dw_impulse")


@dataclass(frozen=True)
class OverflightConfig:
    """The envelope's grid.

    Attributes:
        gaps: Heights of the crossing UAV's track above the hovering UAV, m (> 0).
        offsets: Horizontal distances of the hovering UAV from the track, m (>= 0),
            across it (along +y; the track runs along +x).
        case: Fig. 4 case flown: ``"c"`` (tilted jet and torque, the full model),
            ``"b"`` (tilted jet, no torque) or ``"a"`` (vertical jet, no torque).
        drop_tol: A gap is safe when the hovering UAV drops at most this much, m (>= 0),
            and stays within the attitude envelope.
        base: Everything else: dynamics, downwash model, controller, duration; its
            scenario gives the hovering UAV's position and the track's ends.
    """

    gaps: tuple[float, ...] = (0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0)
    offsets: tuple[float, ...] = (0.0, 0.15, 0.3)
    case: str = "c"
    drop_tol: float = 0.05
    base: Fig4Config = field(default_factory=Fig4Config)

    def __post_init__(self) -> None:
        own = "OverflightConfig"
        for name, low, strict in (("gaps", 0.0, True), ("offsets", 0.0, False)):
            values = tuple(getattr(self, name))
            if not values:
                raise ValueError(f"{own}.{name} is empty: give at least one value")
            for v in values:
                ok = isinstance(v, (int, float)) and math.isfinite(v) and (
                    v > low if strict else v >= low)
                if not ok:
                    bound = "> 0" if strict else ">= 0"
                    raise ValueError(f"{own}.{name}: {v!r} must be a finite number {bound} (m)")
            object.__setattr__(self, name, tuple(sorted(float(v) for v in values)))
        if self.case not in CASES:
            raise ValueError(f"{own}.case = {self.case!r}: must be one of {tuple(CASES)}")
        if not (math.isfinite(self.drop_tol) and self.drop_tol >= 0):
            raise ValueError(f"{own}.drop_tol = {self.drop_tol!r}: must be a finite number "
                             ">= 0 (m)")


def flight_at(base: Fig4Config, gap: float, offset: float) -> Fig4Config:
    """``base`` with its crossing flown ``gap`` above the hovering UAV, which is moved
    ``offset`` across the track (the track's ends stay where they are in x and y)."""
    sc = base.scenario
    bx, by, bz = sc.bottom
    top_start = (sc.top_start[0], sc.top_start[1], bz + gap)
    top_goal = (sc.top_goal[0], sc.top_goal[1], bz + gap)
    return replace(base, scenario=replace(sc, top_start=top_start, top_goal=top_goal,
                                          bottom=(bx, by + offset, bz)))


def run(config: OverflightConfig, progress: bool = False) -> list[dict]:
    """One row per (offset, gap): the gap, the offset and the Fig. 4 metrics of
    :data:`FIELDS` for the hovering UAV."""
    from tqdm import tqdm

    grid = [(o, g) for o in config.offsets for g in config.gaps]
    rows = []
    for offset, gap in tqdm(grid, desc="overflight", disable=not progress, leave=False):
        flight = flight_at(config.base, gap, offset)
        m = case_metrics(simulate(flight, config.case), flight)
        rows.append({"gap": gap, "offset": offset, **{k: m[k] for k in FIELDS}})
    return rows


def safe_gaps(rows: list[dict], drop_tol: float) -> dict[float, float | None]:
    """Per offset, the smallest gap flown from which every larger gap flown keeps the
    drop within ``drop_tol`` and the attitude within the envelope (``None``: not even
    the largest)."""
    out: dict[float, float | None] = {}
    for offset in sorted({r["offset"] for r in rows}):
        safe = None
        for r in sorted((r for r in rows if r["offset"] == offset), key=lambda r: -r["gap"]):
            if r["drop"] > drop_tol or r["flipped"]:
                break
            safe = r["gap"]
        out[offset] = safe
    return out


def _fmt(x: float | None, digits: int = 3) -> str:
    return "-" if x is None else ("never" if math.isnan(x) else f"{x:.{digits}f}")


def format_table(rows: list[dict], config: OverflightConfig) -> str:
    """A markdown table (one line per gap, a column group per offset) and the safe gaps."""
    d = config.base.downwash
    offsets = sorted({r["offset"] for r in rows})
    by = {(r["offset"], r["gap"]): r for r in rows}
    head = "| gap m | " + " | ".join(f"offset {o:g} m: drop m, tilt rad" for o in offsets) + " |"
    lines = [f"Overflight envelope: Fig. 4 case ({config.case}), force {d.force_model}, "
             f"overlap {d.overlap}, torque {d.torque_model}/{d.torque_sign}, vehicle "
             f"{config.base.vehicle} (r_uav {d.r_uav:.4g} m)", "",
             head, "| --- |" + " --- |" * len(offsets)]
    for gap in sorted({r["gap"] for r in rows}):
        cells = []
        for o in offsets:
            r = by[(o, gap)]
            cells.append(f"{_fmt(r['drop'])}, {_fmt(r['max_tilt_bottom'], 2)}"
                         + (" (flipped)" if r["flipped"] else ""))
        lines.append(f"| {gap:g} | " + " | ".join(cells) + " |")
    safe = safe_gaps(rows, config.drop_tol)
    lines.append("")
    lines.append(f"safe gap (drop <= {config.drop_tol:g} m, attitude within "
                 f"{config.base.quad.tilt_envelope:.3f} rad, at this and every larger gap "
                 "flown): " + "; ".join(
                     f"offset {o:g} m: " + ("beyond the largest gap flown" if g is None
                                            else f"{g:g} m") for o, g in safe.items()))
    return "\n".join(lines)


def save(rows: list[dict], config: OverflightConfig, out: str | Path,
         plot: bool = True) -> list[Path]:
    """Write ``overflight.csv``, ``overflight.json`` (with the config and the safe gaps)
    and ``overflight.png`` (drop and tilt over the gap, a line per offset)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    path = out / "overflight.csv"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["gap", "offset", *FIELDS])
        w.writeheader()
        w.writerows(rows)
    written.append(path)
    path = out / "overflight.json"
    safe = safe_gaps(rows, config.drop_tol)
    meta = {k: v for k, v in asdict(config).items() if k != "base"}
    meta["base"] = {"dt": config.base.dt, "duration": config.base.duration,
                    "scenario": describe(config.base.scenario), "quad": describe(config.base.quad),
                    "downwash": describe(config.base.downwash), "vehicle": config.base.vehicle}
    write_json(path, {**provenance(), "config": meta, "rows": rows,
                      "safe_gap": [{"offset": o, "gap": g} for o, g in safe.items()]})
    written.append(path)
    if plot:
        written.append(plot_envelope(rows, config, out / "overflight.png"))
    return written


def plot_envelope(rows: list[dict], config: OverflightConfig, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for o in sorted({r["offset"] for r in rows}):
        sub = sorted((r for r in rows if r["offset"] == o), key=lambda r: r["gap"])
        gaps = [r["gap"] for r in sub]
        ax1.plot(gaps, [max(r["drop"], 1e-4) for r in sub], marker="o", label=f"offset {o:g} m")
        ax2.plot(gaps, [r["max_tilt_bottom"] for r in sub], marker="o", label=f"offset {o:g} m")
    ax1.axhline(config.drop_tol, color="k", ls=":", lw=0.8, label="drop tolerance")
    ax2.axhline(config.base.quad.tilt_envelope, color="r", ls=":", lw=0.8,
                label="attitude envelope")
    ax1.set_yscale("log")
    ax1.set_ylabel("drop of the hovering UAV (m; under 1e-4 drawn at 1e-4)")
    ax2.set_ylabel("largest tilt of the hovering UAV (rad)")
    for ax in (ax1, ax2):
        ax.set_xlabel("gap above the hovering UAV (m)")
        ax.legend(fontsize=8)
    d = config.base.downwash
    fig.suptitle(f"Overflight envelope, case ({config.case}): force {d.force_model}, torque "
                 f"{d.torque_model}/{d.torque_sign}, vehicle {config.base.vehicle}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
