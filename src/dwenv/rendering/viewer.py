"""Matplotlib 3D viewer: UAV discs, interaction shapes, goals, trails and jets.

A frame (1280 x 720 by default) shows hovering UAVs in blue and crossing ones in orange,
each crossing UAV joined to its goal by a dashed line, bodies filled by the downwash
push they feel (colour bar, in g), jet hits as lines, collided UAVs as red crosses and,
once the episode is over, UAVs that never arrived as black squares; the title carries
the time and the episode's counters. matplotlib is imported only when a viewer is made,
so an env that does not render never pays for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dwenv.physics import rotation_matrix
from dwenv.shapes import Shape


@dataclass(frozen=True)
class Frame:
    """What one picture shows (one episode at one instant)."""

    t: float
    pos: np.ndarray  # (N, 3) m
    att: np.ndarray  # (N, 2) rad
    goal: np.ndarray  # (N, 3) m
    dw_lin: np.ndarray  # (N, 3) downwash felt, m/s^2
    in_jet: np.ndarray  # (N, N) bool, [i, j]: j in i's jet; or (M, 2) int pairs (i, j)
    trail: np.ndarray  # (T, N, 3) recent positions, m
    hovering: np.ndarray | None = None  # (N,) bool, goal == start (None: unknown)
    arrived: np.ndarray | None = None  # (N,) bool, has been at its goal
    collided: np.ndarray | None = None  # (N,) bool, has collided
    done: bool = False  # the episode has ended
    success: bool = False  # ... in success

    @classmethod
    def from_state(cls, state, b: int, trail: np.ndarray | None = None) -> Frame:
        pos = state.uav.pos[b]
        return cls(t=float(state.t[b]), pos=pos, att=state.uav.att[b], goal=state.goal[b],
                   dw_lin=state.dw_lin[b], in_jet=state.in_jet[b],
                   trail=pos[None] if trail is None or len(trail) == 0 else trail,
                   hovering=state.hovering[b], arrived=state.arrived[b],
                   collided=state.collided[b], done=bool(state.done[b]),
                   success=bool(state.success[b]))


class Viewer:
    """Draws frames of one env into a matplotlib figure.

    Args:
        shape: The interaction shape to draw around each UAV (or ``None``).
        r_uav: Body disc radius, m: one for every UAV, or ``(N,)``, one each (a mixed
            fleet's; from a config, its ``body_radii``).
        size: Figure size in pixels ``(width, height)``.
        show_shapes: Draw the interaction shapes.
        bounds: ``((xmin, xmax), (ymin, ymax), (zmin, zmax))``; ``None`` fits the scene.
        push_scale: Push (in g) at the top of the colour scale; the measured jet pushes at
            most about 0.36 g under a hovering UAV.
    """

    def __init__(self, config=None, *, shape: Shape | None = None, r_uav: float | None = None,
                 size=(1280, 720), show_shapes: bool | None = None, bounds=None,
                 push_scale: float = 0.5):
        import matplotlib

        if matplotlib.get_backend().lower() not in ("agg",) and not _has_display():
            matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        self._plt = plt
        self.shape = shape if shape is not None else (config.interaction if config else None)
        if r_uav is None:
            r_uav = 0.15 if config is None else (
                config.downwash_params.r_uav if config.body_radii is None
                else config.body_radii)
        self.r_uav = r_uav if np.ndim(r_uav) == 0 else np.asarray(r_uav, dtype=np.float64)
        self.show_shapes = show_shapes if show_shapes is not None else (
            config.render_shapes if config else True)
        self.bounds = bounds
        dpi = 100
        self.fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.ax = self.fig.add_axes((0.0, 0.02, 0.78, 0.9), projection="3d")
        self._cmap = matplotlib.colormaps["plasma"]
        self.push_scale = float(push_scale)
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        bar_ax = self.fig.add_axes((0.86, 0.15, 0.015, 0.6))
        self.fig.colorbar(ScalarMappable(Normalize(0.0, self.push_scale), self._cmap),
                          cax=bar_ax, label="downwash push felt (g)")
        self._legend_handles = _legend_handles()

    def draw(self, state, b: int = 0, trail: np.ndarray | None = None) -> np.ndarray:
        """Draw episode ``b`` of a batched core state; returns an RGB ``uint8`` image."""
        return self.draw_frame(Frame.from_state(state, b, trail))

    def draw_frame(self, frame: Frame, render: bool = True) -> np.ndarray | None:
        """Draw one :class:`Frame`; returns an ``(H, W, 3)`` ``uint8`` image, or, with
        ``render=False``, only sets up the figure (``None``) for a caller that renders it
        itself (a movie writer's ``grab_frame``), so that no frame is rendered twice."""
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        ax = self.ax
        ax.cla()
        ax.computed_zorder = False  # draw in call order: the failure marks stay on top
        n = frame.pos.shape[0]
        # markers are sized for a 20-UAV scene; in a larger one their area shrinks as
        # sqrt(20 / N) (a 1000-UAV swarm's squares would otherwise cover it; there they
        # keep 14% of their area), in a smaller one it stays
        mark = min(1.0, (20.0 / max(n, 1)) ** 0.5)
        rot = rotation_matrix(frame.att)
        dw = np.linalg.norm(frame.dw_lin, axis=-1)
        strength = np.clip(dw / 9.81 / self.push_scale, 0.0, 1.0)
        hovering = (np.zeros(n, bool) if frame.hovering is None
                    else np.asarray(frame.hovering, bool))
        role = np.where(hovering, HOVER_COLOR, CROSS_COLOR)
        # Lines go in as a few collections, not one artist per line: a 3D line artist
        # rescales the axes on creation, which was most of a frame's cost at N = 20.
        groups: dict[str, tuple[list, list, list]] = {"solid": ([], [], []),
                                                        "dashed": ([], [], [])}

        def lines(seg_list, color, lw, alpha, style="solid"):
            from matplotlib.colors import to_rgba

            segs, rgba, widths = groups[style]
            for k, seg in enumerate(seg_list):
                segs.append(seg)
                rgba.append(to_rgba(color[k] if isinstance(color, list) else color, alpha))
                widths.append(lw)

        # trails, in each UAV's role colour
        if frame.trail.shape[0] > 1:
            lines([frame.trail[:, i] for i in range(n)], list(role), 0.7, 0.45)
        # goals: each crossing UAV joined to its own goal
        lines([np.stack([frame.pos[i], frame.goal[i]]) for i in np.flatnonzero(~hovering)],
              CROSS_COLOR, 0.6, 0.6, "dashed")
        ax.scatter(frame.goal[:, 0], frame.goal[:, 1], frame.goal[:, 2], marker="x",
                   c=list(role), s=22 * mark, linewidths=1.0)
        # jets: a stub down each body axis, and a line to each UAV it hits
        axis = rot[:, :, 2]
        lines([np.stack([frame.pos[i], frame.pos[i] - 0.5 * axis[i]]) for i in range(n)],
              "tab:cyan", 0.6, 0.5)
        hits = np.asarray(frame.in_jet)
        hit_i, hit_j = np.nonzero(hits) if hits.dtype == bool else (hits[:, 0], hits[:, 1])
        lines([np.stack([frame.pos[i], frame.pos[j]]) for i, j in zip(hit_i, hit_j, strict=True)],
              [self._cmap(strength[j]) for j in hit_j], 2.0, 0.95)
        if self.show_shapes and self.shape is not None:
            for i in range(n):
                wire = self._shape_lines(frame.pos[i])
                lines(wire, "tab:blue", 0.3, 0.35)
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        for style, (segs, rgba, widths) in groups.items():
            if segs:
                ax.add_collection3d(Line3DCollection(segs, colors=rgba, linewidths=widths,
                                                     linestyles=style))
        # bodies: tilted discs filled by the push felt, edged by role
        ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        ring = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=-1)
        radius = np.broadcast_to(self.r_uav, (n,))
        polys = [frame.pos[i] + radius[i] * ring @ rot[i].T for i in range(n)]
        colors = [self._cmap(s) for s in strength]
        ax.add_collection3d(Poly3DCollection(polys, facecolors=colors, edgecolors=list(role),
                                             linewidths=1.6, alpha=0.95))
        # what went wrong: collisions, and (once over) UAVs that never arrived
        n_coll = n_stuck = 0
        if frame.collided is not None and np.any(frame.collided):
            c = np.flatnonzero(frame.collided)
            n_coll = c.size
            ax.scatter(frame.pos[c, 0], frame.pos[c, 1], frame.pos[c, 2] + 0.12, marker="X",
                       s=260 * mark, color="red", edgecolors="k", depthshade=False, zorder=10)
        if frame.done and frame.arrived is not None and not frame.success:
            stuck = np.flatnonzero(~np.asarray(frame.arrived, bool))
            n_stuck = stuck.size
            if stuck.size:
                ax.scatter(frame.pos[stuck, 0], frame.pos[stuck, 1], frame.pos[stuck, 2],
                           marker="s", s=220 * mark, facecolors="none", edgecolors="k",
                           linewidths=1.5, depthshade=False, zorder=9)
        self._set_bounds(frame)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        arrived = "?" if frame.arrived is None else int(np.sum(frame.arrived))
        state = ("success" if frame.success else "over") if frame.done else "flying"
        ax.set_title(f"t = {frame.t:5.2f} s   {state}   arrived {arrived}/{n}   "
                     f"collided {n_coll}" + (f"   never arrived {n_stuck}" if frame.done else "")
                     + f"   peak push {dw.max() / 9.81:.2f} g", fontsize=11)
        ax.legend(handles=self._legend_handles, loc="upper left", fontsize=8,
                  bbox_to_anchor=(0.0, 1.0))
        if not render:
            return None
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def _shape_lines(self, centre: np.ndarray) -> list[np.ndarray]:
        """The interaction shape around ``centre`` as wireframe polylines."""
        # Half the interaction radius around each UAV: two such regions touch exactly when
        # the pair interacts (the pair's region has radius r_alpha).
        s = self.shape
        r = s.r_alpha / 2
        u = np.linspace(0, 2 * np.pi, 13)
        if s.kind == "sphere":
            v = np.linspace(0, np.pi, 7)
            x = centre[0] + r * np.outer(np.cos(u), np.sin(v))
            y = centre[1] + r * np.outer(np.sin(u), np.sin(v))
            z = centre[2] + r * np.outer(np.ones_like(u), np.cos(v))
        else:
            h = s.half_height / 2
            zz = np.array([-h, h])
            x = centre[0] + r * np.outer(np.cos(u), np.ones(2))
            y = centre[1] + r * np.outer(np.sin(u), np.ones(2))
            z = centre[2] + np.outer(np.ones_like(u), zz)
        grid = np.stack([x, y, z], axis=-1)  # (13, k, 3): rows along u, columns along v
        return [grid[:, k] for k in range(grid.shape[1])] + \
            [grid[m] for m in range(grid.shape[0] - 1)]

    def _set_bounds(self, frame: Frame) -> None:
        if self.bounds is None:  # fitted once, at the first frame; the floor at z = 0
            pts = np.concatenate([frame.pos, frame.goal, frame.trail.reshape(-1, 3)])
            lo, hi = pts.min(axis=0) - 0.4, pts.max(axis=0) + 0.4
            self.bounds = ((lo[0], hi[0]), (lo[1], hi[1]), (0.0, max(hi[2], 0.5)))
        (x0, x1), (y0, y1), (z0, z1) = self.bounds
        self.ax.set_xlim(x0, x1)
        self.ax.set_ylim(y0, y1)
        self.ax.set_zlim(z0, z1)
        self.ax.set_box_aspect((x1 - x0, y1 - y0, z1 - z0))  # metres look alike on all axes

    def show(self) -> None:
        """Show the figure in a window (human mode).

        Raises:
            RuntimeError: without a display, naming what to do instead.
        """
        if not _has_display():
            raise RuntimeError("render_mode='human' needs a display (DISPLAY or "
                               "WAYLAND_DISPLAY is unset); use render_mode='rgb_array', or "
                               "dwenv record then dwenv replay to make a GIF")
        self._plt.pause(0.001)

    def close(self) -> None:
        self._plt.close(self.fig)


HOVER_COLOR = "tab:blue"
CROSS_COLOR = "tab:orange"


def _legend_handles():
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], color=HOVER_COLOR, lw=2, label="hovering UAV (edge, trail, goal x)"),
        Line2D([], [], color=CROSS_COLOR, lw=2, label="crossing UAV (edge, trail, goal x)"),
        Line2D([], [], color=CROSS_COLOR, lw=1, ls="--", label="crossing UAV to its goal"),
        Line2D([], [], color="tab:purple", lw=2, label="jet hit (colour: push)"),
        Line2D([], [], marker="X", color="red", markeredgecolor="k", ls="", ms=10,
               label="collided"),
        Line2D([], [], marker="s", color="k", markerfacecolor="none", ls="", ms=8,
               label="never arrived (episode over)"),
    ]


def _has_display() -> bool:
    import os

    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
