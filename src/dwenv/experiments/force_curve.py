"""Every downwash model of the zoo against the measured flight data, for one vehicle.

``dwenv force-curve --vehicle V --out DIR [--update-doc docs/MODEL.md]`` writes the
figure (centreline and lateral profiles, measured points with their p10-p90 bars), the
curves as CSV, the zoo-against-data scores as markdown and JSON, and, with
``--update-doc``, rewrites the score table between the ``zoo-table`` markers of that
file, so the table in docs/MODEL.md and the figure come from one command.

Gaps and offsets are in units of the vehicle's ``r_uav`` (the jet model is scale-free);
measured points are those of the equal-size pairs, each scaled by its own ``r_uav``.
``--data BINS.csv [--stacks STACKS.csv] --type NAME=PROFILE ...`` draws and scores
another measured data set in the same columns (:func:`calibration.load_flight_data`).
"""

from __future__ import annotations

import csv
import re
from dataclasses import asdict
from pathlib import Path

import numpy as np

from dwenv.experiments.calibration import (
    MIN_PASSES,
    FlightData,
    load_flight_data,
    pair_push,
    zoo_scores,
    zoo_table,
)
from dwenv.physics import DownwashParams
from dwenv.physics.params import FORCE_MODELS
from dwenv.physics.vehicles import get_vehicle
from dwenv.provenance import write_json

MAX_LATERAL_PANELS = 6  # lateral profiles drawn: the data's gap bands, lowest first
MARKER_START = "<!-- zoo-table -->"
MARKER_END = "<!-- /zoo-table -->"


def model_curves(vehicle: str, gaps_r: np.ndarray, offsets_r: np.ndarray, gap_r: float):
    """Push (in weights, negative = down) of every model for two UAVs of ``vehicle``:
    centreline against ``gaps_r`` and lateral at ``gap_r`` against ``offsets_r``."""
    v = get_vehicle(vehicle)
    out = {}
    for model in FORCE_MODELS:
        p = DownwashParams.for_vehicle(v, force_model=model)
        out[model] = (pair_push(p, v, v, gaps_r * v.r_uav, 0.0),
                      pair_push(p, v, v, gap_r * v.r_uav, offsets_r * v.r_uav))
    return out


def _measured(data: FlightData, vehicle: str):
    """Equal-size bins to draw: the vehicle's own pair, or (a profile the data do not
    cover) every equal-size pair, scaled by their own r_uav."""
    own = get_vehicle(vehicle).name
    equal = [t for t in data.types if any(r["upper_type"] == r["lower_type"] == t
                                          for r in data.bins)]
    types = [t for t in equal if get_vehicle(data.types[t]).name == own] or equal
    return {t: [r for r in data.bins if r["upper_type"] == r["lower_type"] == t]
            for t in types}


def save_force_curve(out_dir: Path, vehicle: str = "paper",
                     update_doc: Path | None = None,
                     data: FlightData | None = None) -> list[Path]:
    """Write the figure, curves, scores (and the doc's table) for ``vehicle``, against
    ``data`` (default: the Neural-Swarm data set)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    data = load_flight_data() if data is None else data
    rows = data.bins
    gaps_r = np.linspace(0.3, 12.0, 300)
    offsets_r = np.linspace(0.0, 4.5, 91)
    bands = sorted({(r["dz_lo"], r["dz_hi"]) for r in rows
                    if r["profile"] == "lateral"})[:MAX_LATERAL_PANELS]
    fig = plt.figure(figsize=(12, 7.5 if bands else 4.5))
    grid = fig.add_gridspec(2 if bands else 1, max(len(bands), 1))
    ax_c = fig.add_subplot(grid[0, :])
    centre = model_curves(vehicle, gaps_r, offsets_r, 1.0)
    styles = {"jet": dict(lw=2.4, color="C0"), "gpd": dict(color="C1"),
              "omnidrones": dict(color="C2"), "bounded": dict(color="C3"),
              "paper": dict(color="C4", ls="--")}
    for model, (cl, _) in centre.items():
        label = f"{model} (default)" if model == DownwashParams().force_model else model
        ax_c.plot(gaps_r, cl, label=label, **styles[model])
    measured = _measured(data, vehicle)
    marks = dict(zip(measured, "osD^v<>ph*", strict=False))
    for t, part in measured.items():
        profile = get_vehicle(data.types[t])
        r_uav = profile.r_uav
        cl = [r for r in part if r["profile"] == "centreline"]
        for keep, alpha in ((True, 1.0), (False, 0.35)):
            sel = [r for r in cl if (r["n_passes"] >= MIN_PASSES) == keep]
            if not sel:
                continue
            x = np.array([r["dz_mean"] for r in sel]) / r_uav
            y = np.array([r["fc_mean"] for r in sel])
            err = np.array([[r["fc_mean"] - r["fc_p10"] for r in sel],
                            [r["fc_p90"] - r["fc_mean"] for r in sel]])
            ax_c.errorbar(x, y, yerr=np.abs(err), fmt=marks.get(t, "o"), color="k",
                          alpha=alpha, ms=4, capsize=2,
                          label=f"measured {profile.name} over {profile.name}"
                          + ("" if keep else f" (< {MIN_PASSES} passes)"))
    ax_c.set_xlim(0, gaps_r[-1])
    ax_c.set_ylim(-1.5, 0.05)
    ax_c.set_xlabel("vertical gap below a hovering UAV (r_uav)")
    ax_c.set_ylabel("push (weights; < 0 down)")
    ax_c.set_title(f"Centreline, vehicle '{vehicle}' (r_uav = {get_vehicle(vehicle).r_uav:.4g} m);"
                   f" bars: measured p10-p90 ({data.name})")
    ax_c.grid(alpha=0.3)
    ax_c.legend(fontsize=7, ncol=3, loc="lower right")
    lateral_rows = []
    for k, (lo, hi) in enumerate(bands):
        ax = fig.add_subplot(grid[1, k])
        for t, part in measured.items():
            r_uav = get_vehicle(data.types[t]).r_uav
            band = [r for r in part if r["profile"] == "lateral" and r["dz_lo"] == lo]
            if not band:
                continue
            gap_r = float(np.mean([r["dz_mean"] for r in band])) / r_uav
            curves = model_curves(vehicle, gaps_r[:1], offsets_r, gap_r)
            for model, (_, lat) in curves.items():
                ax.plot(offsets_r, lat, **styles[model])
                lateral_rows.extend((t, lo, hi, model, f"{gap_r:.4f}", f"{o:.4f}", f"{v:.6f}")
                                    for o, v in zip(offsets_r, lat, strict=True))
            x = np.array([r["dxy_mean"] for r in band]) / r_uav
            y = np.array([r["fc_mean"] for r in band])
            err = np.array([[r["fc_mean"] - r["fc_p10"] for r in band],
                            [r["fc_p90"] - r["fc_mean"] for r in band]])
            ax.errorbar(x, y, yerr=np.abs(err), fmt=marks.get(t, "o"), color="k", ms=3,
                        capsize=1.5)
        ax.set_title(f"lateral, dz {lo:.2f}-{hi:.2f} m", fontsize=9)
        ax.set_xlabel("horizontal offset (r_uav)")
        ax.set_ylim(-1.2, 0.1)
        ax.grid(alpha=0.3)
        if k == 0:
            ax.set_ylabel("push (weights)")
    fig.tight_layout()
    png = out_dir / "force_curve.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)

    csv_c = out_dir / "force_curve.csv"
    with csv_c.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["gap_r_uav", "gap_m"] + [f"{m}_weights" for m in FORCE_MODELS])
        r_uav = get_vehicle(vehicle).r_uav
        for k, g in enumerate(gaps_r):
            w.writerow([f"{g:.4f}", f"{g * r_uav:.5f}"]
                       + [f"{centre[m][0][k]:.6f}" for m in FORCE_MODELS])
    csv_l = out_dir / "force_curve_lateral.csv"
    with csv_l.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["data_type", "dz_lo", "dz_hi", "model", "gap_r_uav", "offset_r_uav",
                    "push_weights"])
        w.writerows(lateral_rows)
    scores = zoo_scores(rows, data.types)
    table = zoo_table(scores)
    md = out_dir / "zoo_scores.md"
    md.write_text(table + "\n")
    js = out_dir / "zoo_scores.json"
    write_json(js, [asdict(s) for s in scores], indent=1)
    written = [png, csv_c, csv_l, md, js]
    if update_doc is not None:
        text = update_doc.read_text()
        pattern = re.compile(re.escape(MARKER_START) + ".*?" + re.escape(MARKER_END), re.S)
        if not pattern.search(text):
            raise ValueError(f"{update_doc} has no {MARKER_START} ... {MARKER_END} block")
        update_doc.write_text(pattern.sub(
            lambda _: f"{MARKER_START}\n{table}\n{MARKER_END}", text))
        written.append(update_doc)
    return written
