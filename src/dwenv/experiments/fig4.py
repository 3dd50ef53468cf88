"""The paper's Fig. 4 downwash scenario (section IV.A).

The top UAV flies from (0, 1, 1.8) to (2, 1, 1.8) over a UAV hovering at (1, 1, 1.5);
both fly the navigational feedback of eq. 23 through the quadrotor dynamics. Three
cases: (a) vertical jet, no torque; (b) tilted jet, no torque; (c) the full model.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from dwenv.baselines.flocking import NavigationParams, navigation_command
from dwenv.physics import DownwashParams, QuadrotorParams, UAVState, step, tilt_angle
from dwenv.physics.params import describe
from dwenv.provenance import provenance, write_json
from dwenv.scenarios import Fig4Scenario

CASES = {
    "a": dict(tilt=False, torque=False),
    "b": dict(tilt=True, torque=False),
    "c": dict(tilt=True, torque=True),
}
CASE_TITLES = {
    "a": "(a) without tilted downwash",
    "b": "(b) tilted downwash force",
    "c": "(c) downwash force and torque",
}
# Section IV.A of the paper.
PAPER = {
    "a": {"drop": 1.29, "horizontal": None, "both_back": 3.56},
    "b": {"drop": 0.97, "horizontal": 1.12, "both_back": 3.35},
    "c": {"drop": 0.91, "horizontal": 1.06, "both_back": 3.29},
    "top_travel": 2.88,
}


@dataclass(frozen=True)
class Fig4Config:
    """Everything the Fig. 4 run depends on.

    Attributes:
        dt: Control and physics step, s (paper: 0.01).
        duration: Simulated time, s; long enough for both UAVs to settle.
        arrival_tol: A UAV is at its target once it stays within this distance, m.
        scenario: Where the top UAV starts and goes and where the bottom UAV hovers.
        nav: Navigational feedback gains (eq. 23) and V_max.
        quad: Quadrotor dynamics.
        downwash: Downwash model; each case overrides ``tilt`` and ``torque``.
        vehicle: The name of the vehicle profile ``quad`` and ``downwash`` came from (a
            label for the outputs' titles; ``dwenv fig4 --vehicle`` sets all three).
    """

    dt: float = 0.01
    duration: float = 8.0
    arrival_tol: float = 0.1
    scenario: Fig4Scenario = field(default_factory=Fig4Scenario)
    nav: NavigationParams = field(default_factory=NavigationParams)
    quad: QuadrotorParams = field(default_factory=QuadrotorParams)
    downwash: DownwashParams = field(default_factory=DownwashParams)
    vehicle: str = "paper"

    def __post_init__(self) -> None:
        for name in ("dt", "duration", "arrival_tol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"Fig4Config.{name} = {value!r}: must be a finite number > 0")
        if self.duration < 10 * self.dt:
            raise ValueError(f"Fig4Config.duration = {self.duration!r}: must be >= 10 * dt")


@dataclass(frozen=True)
class Trajectory:
    """One simulated case; index 0 is the top UAV, 1 the bottom one."""

    t: np.ndarray  # (T,) time, s
    pos: np.ndarray  # (T, 2, 3) positions, m
    att: np.ndarray  # (T, 2, 2) roll, pitch, rad
    dw_lin: np.ndarray  # (T, 2, 3) downwash acceleration, m/s^2
    dw_ang: np.ndarray  # (T, 2, 2) downwash angular acceleration, rad/s^2


def simulate(config: Fig4Config, case: str) -> Trajectory:
    """Fly one case of Fig. 4 and record both UAVs at every step (t = 0 included)."""
    if case not in CASES:
        raise ValueError(f"case = {case!r}: must be one of {tuple(CASES)}")
    dw = replace(config.downwash, **CASES[case])
    sample = config.scenario.sample(np.random.default_rng(0))  # deterministic scenario
    goal = sample.goal[None]  # (1, 2, 3)
    state = UAVState.at_rest(sample.start[None])
    n_steps = int(round(config.duration / config.dt))
    pos = np.empty((n_steps + 1, 2, 3))
    att = np.empty((n_steps + 1, 2, 2))
    dw_lin = np.zeros((n_steps + 1, 2, 3))
    dw_ang = np.zeros((n_steps + 1, 2, 2))
    pos[0], att[0] = state.pos[0], state.att[0]
    for k in range(n_steps):
        cmd = navigation_command(state.pos, state.vel, goal, config.nav)
        state, info = step(state, cmd, config.dt, config.quad, dw)
        pos[k + 1], att[k + 1] = state.pos[0], state.att[0]
        dw_lin[k + 1], dw_ang[k + 1] = info.dw_lin[0], info.dw_ang[0]
    t = np.arange(n_steps + 1) * config.dt
    return Trajectory(t=t, pos=pos, att=att, dw_lin=dw_lin, dw_ang=dw_ang)


def settle_time(t: np.ndarray, dist: np.ndarray, tol: float) -> float:
    """First time from which ``dist`` stays within ``tol`` to the end; NaN if never."""
    outside = np.flatnonzero(dist > tol)
    if outside.size == 0:
        return 0.0
    k = outside[-1] + 1
    return float(t[k]) if k < t.size else math.nan


def case_metrics(traj: Trajectory, config: Fig4Config) -> dict:
    """The Fig. 4 numbers of one case, plus the attitude figures the acceptance needs."""
    bottom0 = np.asarray(config.scenario.bottom)
    rel = traj.pos[:, 1] - bottom0
    horizontal = np.hypot(rel[:, 0], rel[:, 1])
    step_xy = np.hypot(np.diff(traj.pos[:, 1, 0]), np.diff(traj.pos[:, 1, 1]))
    top_dist = np.linalg.norm(traj.pos[:, 0] - np.asarray(config.scenario.top_goal), axis=-1)
    bottom_dist = np.linalg.norm(rel, axis=-1)
    top_time = settle_time(traj.t, top_dist, config.arrival_tol)
    bottom_time = settle_time(traj.t, bottom_dist, config.arrival_tol)
    tilt = tilt_angle(traj.att)
    gap = traj.pos[:, 0, 2] - traj.pos[:, 1, 2]
    dw_norm = np.linalg.norm(traj.dw_lin[:, 1], axis=-1)
    return {
        "drop": float(max(0.0, -rel[:, 2].min())),
        "horizontal": float(horizontal.max()),
        "horizontal_path": float(step_xy.sum()),
        "both_back": math.nan if math.isnan(top_time + bottom_time) else max(top_time,
                                                                             bottom_time),
        "top_travel": top_time,
        "bottom_back": bottom_time,
        "max_tilt_bottom": float(tilt[:, 1].max()),
        "max_tilt_top": float(tilt[:, 0].max()),
        "tilt_envelope": config.quad.tilt_envelope,
        "flipped": bool(tilt.max() > config.quad.tilt_envelope),
        "min_gap": float(gap.min()),
        "peak_dw": float(dw_norm.max()),
        "exposure_time": float(np.count_nonzero(dw_norm > 0.0) * config.dt),
        "dw_impulse": float(dw_norm.sum() * config.dt),
    }


def run(config: Fig4Config) -> tuple[dict, dict]:
    """Simulate the three cases. Returns ``(metrics, trajectories)`` keyed by case."""
    trajs = {case: simulate(config, case) for case in CASES}
    return {case: case_metrics(tr, config) for case, tr in trajs.items()}, trajs


def _fmt(x, digits=2) -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and math.isnan(x):
        return "never"
    return f"{x:.{digits}f}"


def format_table(metrics: dict, config: Fig4Config) -> str:
    """Our numbers beside the paper's, as a plain-text table."""
    lines = [
        f"Fig. 4 reproduction (vehicle {config.vehicle}, arrival tolerance {config.arrival_tol} m,"
        f" dt {config.dt} s, force {config.downwash.force_model}"
        + (f", overlap {config.downwash.overlap}"
           if config.downwash.force_model in ("bounded", "paper") else "")
        + f", torque {config.downwash.torque_model}/{config.downwash.torque_sign}, "
        f"r_uav {config.downwash.r_uav:.4g} m)",
        f"{'case':<34}{'drop m':>14}{'horiz. m':>14}{'both back s':>14}{'max tilt':>10}",
        f"{'':<34}{'ours / paper':>14}{'ours / paper':>14}{'ours / paper':>14}{'rad':>10}",
    ]
    for case, m in metrics.items():
        p = PAPER[case]
        horiz = "-" if case == "a" else _fmt(m["horizontal"])
        lines.append(
            f"{CASE_TITLES[case]:<34}"
            f"{_fmt(m['drop']) + ' / ' + _fmt(p['drop']):>14}"
            f"{horiz + ' / ' + _fmt(p['horizontal']):>14}"
            f"{_fmt(m['both_back']) + ' / ' + _fmt(p['both_back']):>14}"
            f"{_fmt(m['max_tilt_bottom'], 3):>10}"
        )
    top = metrics["c"]["top_travel"]
    lines.append(f"top UAV travel time: {_fmt(top)} s (paper {PAPER['top_travel']} s)")
    lines.append(
        "horiz. = largest horizontal distance of the bottom UAV from its start; "
        "the horizontal path length travelled is in the JSON ('horizontal_path')."
    )
    flips = [c for c, m in metrics.items() if m["flipped"]]
    envelope = metrics["a"]["tilt_envelope"]
    lines.append(
        f"attitude envelope {envelope:.3f} rad (full thrust still carries the weight): "
        + (f"LEFT in case(s) {', '.join(flips)}" if flips else "never left")
    )
    return "\n".join(lines)


def save_outputs(metrics: dict, trajs: dict, config: Fig4Config, out_dir: Path,
                 plot: bool = True) -> list[Path]:
    """Write ``fig4_metrics.json``, ``fig4_trajectories.csv`` and ``fig4.png``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    meta = {
        "config": {
            "dt": config.dt, "duration": config.duration, "arrival_tol": config.arrival_tol,
            "scenario": describe(config.scenario), "nav": describe(config.nav),
            "quad": describe(config.quad),
            "downwash": describe(config.downwash),
        },
        "ours": metrics,
        "paper": PAPER,
    }
    path = out_dir / "fig4_metrics.json"
    write_json(path, {**provenance(), **meta})
    written.append(path)
    path = out_dir / "fig4_trajectories.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["case", "t", "uav", "x", "y", "z", "roll", "pitch", "dw_x", "dw_y", "dw_z"])
        for case, tr in trajs.items():
            for k in range(tr.t.size):
                for u, name in enumerate(("top", "bottom")):
                    w.writerow([case, f"{tr.t[k]:.2f}", name,
                                *(f"{v:.6f}" for v in tr.pos[k, u]),
                                *(f"{v:.6f}" for v in tr.att[k, u]),
                                *(f"{v:.6f}" for v in tr.dw_lin[k, u])])
    written.append(path)
    if plot:
        written.append(plot_fig4(metrics, trajs, config, out_dir / "fig4.png"))
    return written


def figure_title(config: Fig4Config) -> str:
    """The figure's title: the downwash model, the vehicle and the settling criterion."""
    d = config.downwash
    return (f"Bottom UAV under the top UAV's downwash: force {d.force_model}, torque "
            f"{d.torque_model}/{d.torque_sign}, vehicle {config.vehicle} (r_uav {d.r_uav:.4g} m);"
            f" settled = stays within {config.arrival_tol} m of its target")


def plot_fig4(metrics: dict, trajs: dict, config: Fig4Config, path: Path) -> Path:
    """A figure like the paper's Fig. 4: the bottom UAV's position in each case."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5), sharex="row")
    bottom0 = np.asarray(config.scenario.bottom)
    for col, (case, tr) in enumerate(trajs.items()):
        ax = axes[0, col]
        for k, lab in enumerate(("x", "y", "z")):
            ax.plot(tr.t, tr.pos[:, 1, k], label=f"bottom {lab}")
        ax.plot(tr.t, tr.pos[:, 0, 0], "k--", lw=0.8, label="top x")
        ax.set_title(CASE_TITLES[case])
        ax.set_xlabel("time (s)")
        ax.set_ylabel("position (m)")
        ax.grid(alpha=0.3)
        m = metrics[case]
        # lower right: the curves have settled there, clear of the top UAV's rise
        ax.text(0.98, 0.04, f"drop {m['drop']:.2f} m\nhoriz {m['horizontal']:.2f} m\n"
                f"back {_fmt(m['both_back'])} s", transform=ax.transAxes, fontsize=8,
                va="bottom", ha="right",
                bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
        ax2 = axes[1, col]
        ax2.plot(tr.pos[:, 0, 0], tr.pos[:, 0, 2], "k-", lw=1, label="top UAV")
        ax2.plot(tr.pos[:, 1, 0], tr.pos[:, 1, 2], "C3-", lw=1.5, label="bottom UAV")
        ax2.plot(*bottom0[[0, 2]], "C3o", ms=5)
        ax2.set_xlabel("x (m)")
        ax2.set_ylabel("z (m)")
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    axes[1, 0].legend(fontsize=7)
    fig.suptitle(figure_title(config), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sensitivity_variants(base: Fig4Config) -> list[tuple[str, Fig4Config]]:
    """One-at-a-time variations of every choice the paper leaves unstated."""
    q, dw, nav = base.quad, base.downwash, base.nav
    v = [("default profile", base)]
    for w in (10.0, 40.0):
        v.append((f"attitude omega {w:g} rad/s", replace(base, quad=replace(q, att_omega=w))))
    for z in (0.5, 1.0):
        v.append((f"attitude zeta {z:g}", replace(base, quad=replace(q, att_zeta=z))))
    for r in (1.5, 3.0):
        v.append((f"thrust cap {r:g} g", replace(base, quad=replace(q, thrust_max_ratio=r))))
    v.append(("A_exert = pi r^2 / 2", replace(
        base, downwash=replace(dw, a_exert=0.5 * dw.exposed_area))))
    v.append(("overlap paper (full force)", replace(base, downwash=replace(dw, overlap="paper"))))
    v.append(("torque model paper (eq 17-18)", replace(
        base, downwash=replace(dw, torque_model="paper"))))
    v.append(("torque sign paper", replace(base, downwash=replace(dw, torque_sign="paper"))))
    v.append(("torque paper + sign paper", replace(
        base, downwash=replace(dw, torque_model="paper", torque_sign="paper"))))
    v.append(("force model paper", replace(base, downwash=replace(dw, force_model="paper"))))
    v.append(("force paper + sign paper", replace(
        base, downwash=replace(dw, force_model="paper", torque_sign="paper"))))
    v.append(("all paper (literal eqs)", replace(base, downwash=DownwashParams.paper())))
    v.append(("a_max 5 m/s^2 limiter", replace(base, nav=replace(nav, a_max=5.0))))
    for tol in (0.05, 0.2):
        v.append((f"arrival tol {tol:g} m", replace(base, arrival_tol=tol)))
    return v


def sensitivity_table(base: Fig4Config, progress: bool = True) -> str:
    """Markdown table: how the Fig. 4 numbers move under each unstated choice."""
    from tqdm import tqdm

    head = ("| variant | drop a | drop b | drop c | horiz b | horiz c | back a | back b "
            "| back c | top | max tilt c (rad) |")
    rows = [head, "|" + "---|" * 11,
            "| paper | 1.29 | 0.97 | 0.91 | 1.12 | 1.06 | 3.56 | 3.35 | 3.29 | 2.88 | - |"]
    variants = sensitivity_variants(base)
    for label, cfg in tqdm(variants, desc="sensitivity", disable=not progress):
        m, _ = run(cfg)
        tilt = _fmt(m["c"]["max_tilt_bottom"], 3) + (" FLIP" if m["c"]["flipped"] else "")
        rows.append(
            f"| {label} | {_fmt(m['a']['drop'])} | {_fmt(m['b']['drop'])} | "
            f"{_fmt(m['c']['drop'])} | {_fmt(m['b']['horizontal'])} | "
            f"{_fmt(m['c']['horizontal'])} | {_fmt(m['a']['both_back'])} | "
            f"{_fmt(m['b']['both_back'])} | {_fmt(m['c']['both_back'])} | "
            f"{_fmt(m['c']['top_travel'])} | {tilt} |"
        )
    return "\n".join(rows)
