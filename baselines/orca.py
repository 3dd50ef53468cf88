"""ORCA in 3D (eq. 26) for spheres and upright cylinders, batched and compiled.

``orca_velocities`` gives every UAV of every episode the velocity of eq. 26: closest to
its preferred velocity inside the intersection of its ORCA half-spaces (or the least
violating one when they are infeasible). ``OrcaPolicy`` flies it through the env's
quadrotor dynamics by tracking that velocity. docs/ORCA.md has the details.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from dwenv.baselines.orca_lp import solve
from dwenv.baselines.orca_planes import cylinder_plane, sphere_plane
from dwenv.config import PairColumns
from dwenv.core.neighbors import GRID_FROM, knn_grid
from dwenv.policy import PLANNER_RULES
from dwenv.shapes import Shape
from dwenv.validation import (
    check_choice,
    check_int,
    check_optional_positive,
    check_optional_share,
    check_positive,
)


@dataclass(frozen=True)
class OrcaParams:
    """ORCA settings (docs/ORCA.md).

    Attributes:
        tau: Time horizon, s; ``None``: set by ``rule``.
        rule: ``"vehicle"`` (default): ``tau = EnvConfig.response_time``, the time the
            vehicle needs to change its velocity (1.26 s for the paper vehicle);
            ``"paper"``: the paper's ``r_alpha / V_max`` (0.3 s at r_alpha 0.45), which a
            quadrotor cannot follow (docs/BASELINES.md). Table 1 uses ``"paper"``.
        neighbor_dist: Neighbours are searched within this centre distance, m.
        max_neighbors: At most this many (nearest first) give a half-space.
        approach_gain: Preferred speed ``min(V_max, approach_gain * distance)`` toward
            the goal, 1/s; ``None``: RVO's ``min(V_max, distance / dt)``.
        velocity_source: ``"actual"``: the planes use the UAVs' measured velocities;
            ``"planned"``: the velocities ORCA chose at the previous step (RVO2's rule).
        overlap_horizon: A pair already inside its interaction region is pushed out of
            it within ``"tau"`` (default) or within one time step ``"dt"`` (RVO2's rule,
            meant for touching bodies; here the region is a safety margin and leaving it
            in 0.01 s asks for tens of m/s, docs/ORCA.md).
        jet_column: Also keep every neighbour out of the UAV's jet column (an upright
            cylinder of radius 3 r_uav and half-height ``jet_reach(a_max)``, the one the
            ``jet_column`` reward uses): one more half-space per neighbour, from the
            column's velocity obstacle. The region avoided is the union of the shape and
            the column; satisfying both half-spaces keeps the velocity outside both
            velocity obstacles. Off by default (the paper's ORCA knows no downwash).
    """

    tau: float | None = None
    rule: str = "vehicle"
    neighbor_dist: float = 2.0
    max_neighbors: int = 10
    approach_gain: float | None = 1.5
    velocity_source: str = "actual"
    overlap_horizon: str = "tau"
    jet_column: bool = False
    arrived_share: float | None = None

    def __post_init__(self) -> None:
        for name in ("tau", "approach_gain"):
            check_optional_positive("OrcaParams", name, getattr(self, name))
        check_positive("OrcaParams", "neighbor_dist", self.neighbor_dist)
        check_int("OrcaParams", "max_neighbors", self.max_neighbors, 0)
        check_choice("OrcaParams", "overlap_horizon", self.overlap_horizon, ("tau", "dt"))
        check_optional_share("OrcaParams", "arrived_share", self.arrived_share)
        check_choice("OrcaParams", "rule", self.rule, PLANNER_RULES)
        check_choice("OrcaParams", "velocity_source", self.velocity_source,
                     ("actual", "planned"))


@dataclass(frozen=True)
class PairOverride:
    """A second ORCA region that some pairs of a mixed fleet's vehicles fly in place of
    the call's own shape, horizon and lead (a shield's strong-jet shape where only some
    vehicles out-push others, :func:`dwenv.shield.shield_actions`).

    Attributes:
        use: ``(K, K)`` bool, symmetric (both UAVs of a pair must build the same
            velocity obstacle): the pairs of vehicles that fly this region.
        shape: The region's kind (``"sphere"`` or ``"cylinder"``) and, where ``columns``
            is ``None``, its lengths for every pair.
        columns: Per pair lengths (:class:`~dwenv.config.PairColumns`, its ``kind`` the
            UAVs' vehicles, which index ``use`` too); ``None``: ``shape``'s.
        kind: ``(N,)`` each UAV's vehicle (an index into ``use``), read where
            ``columns`` is ``None``.
        tau: Its time horizon, s; its overlap horizon too (as the shield flies both).
        lead: Its pairs' offsets are built ``lead`` s further on than the positions the
            call is given, ``p + lead v`` (negative: earlier), s.
    """

    use: np.ndarray
    shape: Shape
    tau: float
    lead: float = 0.0
    columns: PairColumns | None = None
    kind: np.ndarray | None = None

    def __post_init__(self) -> None:
        use = np.asarray(self.use)
        if use.ndim != 2 or use.shape[0] != use.shape[1] or use.dtype != np.bool_:
            raise ValueError(f"PairOverride.use has shape {use.shape} and dtype {use.dtype}: "
                             "expected a square (K, K) bool table")
        if not np.array_equal(use, use.T):
            raise ValueError("PairOverride.use must be symmetric (both UAVs of a pair build "
                             "the same velocity obstacle)")
        if not isinstance(self.shape, Shape):
            raise ValueError(f"PairOverride.shape = {self.shape!r}: must be a dwenv.Shape")
        check_positive("PairOverride", "tau", self.tau)
        if not np.isfinite(self.lead):
            raise ValueError(f"PairOverride.lead = {self.lead!r}: must be finite")
        if (self.columns is None) == (self.kind is None):
            raise ValueError("PairOverride: give exactly one of columns (per pair lengths) "
                             "and kind (each UAV's vehicle)")
        if self.columns is not None and self.columns.radius.shape != use.shape:
            raise ValueError(f"PairOverride: columns are for {self.columns.radius.shape[0]} "
                             f"vehicles, use for {use.shape[0]}")

    def tables(self, n: int) -> tuple:
        """The kernel's arguments for ``n`` UAVs."""
        kind = self.columns.kind if self.columns is not None else np.asarray(self.kind)
        if kind.shape != (n,):
            raise ValueError(f"PairOverride is for {kind.shape[0]} UAVs: expected {n}")
        if int(kind.max(initial=0)) >= self.use.shape[0] or int(kind.min(initial=0)) < 0:
            raise ValueError(f"PairOverride.kind holds {int(kind.min())}..{int(kind.max())}:"
                             f" must index its {self.use.shape[0]} vehicles")
        k = self.use.shape[0]
        if self.columns is not None:
            r, h, off = self.columns.radius, self.columns.half_height, self.columns.offset
        else:
            r = np.full((k, k), float(self.shape.r_alpha))
            h = np.full((k, k), float(self.shape.half_height))
            off = np.zeros((k, k))
        if self.shape.kind == "sphere":
            h, off = np.zeros((k, k)), np.zeros((k, k))
        return (np.ascontiguousarray(self.use, dtype=np.bool_),
                np.ascontiguousarray(kind, dtype=np.int64), self.shape.kind == "cylinder",
                np.ascontiguousarray(r, dtype=np.float64),
                np.ascontiguousarray(h, dtype=np.float64),
                np.ascontiguousarray(off, dtype=np.float64), 1.0 / self.tau, float(self.lead))


NO_OVERRIDE = (np.zeros((0, 0), dtype=np.bool_), np.zeros(0, dtype=np.int64), False,
               np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)), 1.0, 0.0)


@numba.njit(cache=True)
def _orca_kernel(pos, vel, pref, radius, half_h, cylinder, inv_tau, inv_dt, v_max,
                 neighbor_dist, max_neighbors, jet_r, jet_h, pair_kind, pair_r, pair_h,
                 pair_off, shape_kind, shape_r, shape_h, shape_off, given, given_idx,
                 given_count, arrived, lead, alt_use, alt_kind, alt_cyl, alt_r, alt_h,
                 alt_off, alt_inv_tau, alt_lead, out, feasible):
    n_batch, n_uav = pos.shape[0], pos.shape[1]
    k = max_neighbors
    pairs = pair_kind.shape[0] > 0  # a mixed fleet's column per pair of vehicles
    sized = shape_kind.shape[0] > 0  # a mixed fleet's shape per pair of vehicles
    alt = alt_use.shape[0] > 0  # a second region for some pairs of vehicles
    column = jet_r > 0.0 or pairs
    idx = np.zeros((n_uav, max(k, 1)), dtype=np.int64)
    count = np.zeros(n_uav, dtype=np.int64)
    q = np.empty((2 * max(k, 1), 3))
    nrm = np.empty((2 * max(k, 1), 3))
    res = np.empty(3)
    opt = np.empty(3)
    for b in range(n_batch):
        if given:  # the neighbours knn_grid gives, found by the caller
            idx = given_idx[b]
            count = given_count[b]
        else:
            knn_grid(pos[b], k, neighbor_dist, idx, count)
        for i in range(n_uav):
            ax, ay, az = vel[b, i, 0], vel[b, i, 1], vel[b, i, 2]
            m = count[i]
            for s in range(m):
                j = idx[i, s]
                px = pos[b, j, 0] - pos[b, i, 0]
                py = pos[b, j, 1] - pos[b, i, 1]
                pz = pos[b, j, 2] - pos[b, i, 2]
                vx, vy, vz = ax - vel[b, j, 0], ay - vel[b, j, 1], az - vel[b, j, 2]
                if alt and alt_use[alt_kind[i], alt_kind[j]]:
                    ai, aj = alt_kind[i], alt_kind[j]
                    # its offset alt_lead s on: p_j - p_i + alt_lead (v_j - v_i)
                    ox, oy, oz = px - alt_lead * vx, py - alt_lead * vy, pz - alt_lead * vz
                    if alt_cyl:
                        cylinder_plane(ox, oy, oz - alt_off[ai, aj], vx, vy, vz, alt_r[ai, aj],
                                       alt_h[ai, aj], alt_inv_tau, alt_inv_tau, ax, ay, az,
                                       q, nrm, s)
                    else:
                        sphere_plane(ox, oy, oz, vx, vy, vz, alt_r[ai, aj], alt_inv_tau,
                                     alt_inv_tau, ax, ay, az, q, nrm, s)
                elif sized:
                    si, sj = shape_kind[i], shape_kind[j]
                    if cylinder:
                        cylinder_plane(px, py, pz - shape_off[si, sj], vx, vy, vz,
                                       shape_r[si, sj], shape_h[si, sj], inv_tau, inv_dt,
                                       ax, ay, az, q, nrm, s)
                    else:
                        sphere_plane(px, py, pz, vx, vy, vz, shape_r[si, sj], inv_tau,
                                     inv_dt, ax, ay, az, q, nrm, s)
                elif cylinder:
                    cylinder_plane(px, py, pz, vx, vy, vz, radius, half_h, inv_tau, inv_dt,
                                   ax, ay, az, q, nrm, s)
                else:
                    sphere_plane(px, py, pz, vx, vy, vz, radius, inv_tau, inv_dt, ax, ay, az,
                                 q, nrm, s)
                if pairs:
                    ki, kj = pair_kind[i], pair_kind[j]
                    cylinder_plane(px, py, pz - pair_off[ki, kj], vx, vy, vz, pair_r[ki, kj],
                                   pair_h[ki, kj], inv_tau, inv_dt, ax, ay, az, q, nrm, m + s)
                elif column:
                    cylinder_plane(px, py, pz, vx, vy, vz, jet_r, jet_h, inv_tau, inv_dt,
                                   ax, ay, az, q, nrm, m + s)
                if lead >= 0.0 and arrived[b, i] != arrived[b, j]:
                    for half in range(2 if column else 1):
                        row = s + half * m
                        ux, uy, uz = q[row, 0] - ax, q[row, 1] - ay, q[row, 2] - az
                        inside = ux * nrm[row, 0] + uy * nrm[row, 1] + uz * nrm[row, 2] > 0.0
                        # the arrived UAV makes `lead` of a needed change, and leaves the
                        # other `lead` of the slack
                        mine = lead if arrived[b, i] == inside else 1.0 - lead
                        if mine == 0.5:
                            continue  # ORCA's own half, bit for bit
                        scale = 2.0 * mine
                        q[row, 0] = ax + ux * scale
                        q[row, 1] = ay + uy * scale
                        q[row, 2] = az + uz * scale
            opt[0], opt[1], opt[2] = pref[b, i, 0], pref[b, i, 1], pref[b, i, 2]
            feasible[b, i] = solve(q, nrm, 2 * m if column else m, v_max, opt, res)
            out[b, i, 0], out[b, i, 1], out[b, i, 2] = res[0], res[1], res[2]


def orca_velocities(pos, vel, pref, shape, v_max: float, tau: float, dt: float,
                    neighbor_dist: float = 2.0, max_neighbors: int = 10, column=None,
                    memo=None, arrived=None, arrived_share: float | None = None,
                    shape_pairs: PairColumns | None = None,
                    override: PairOverride | None = None):
    """Eq. 26 for every UAV: ``(new_velocity (B, N, 3), feasible (B, N) bool)``.

    Args:
        pos: ``(B, N, 3)`` positions.
        vel: ``(B, N, 3)`` velocities the half-spaces are built from.
        pref: ``(B, N, 3)`` preferred velocities.
        shape: The pair's interaction :class:`~dwenv.shapes.Shape`: combined radius
            ``r_alpha``; for a cylinder combined half-height ``h_alpha / 2``.
        v_max: Speed limit (the LP's ball), m/s.
        tau: Time horizon, s.
        dt: Horizon within which a pair already inside its region leaves it, s (RVO2
            uses the time step).
        column: A second cylinder :class:`~dwenv.shapes.Shape` to keep neighbours out
            of as well (the jet column), a mixed fleet's
            :class:`~dwenv.config.PairColumns` (one such cylinder per pair of vehicles,
            offset vertically: deeper below a heavy UAV), or ``None``.
        memo: A :class:`~dwenv.core.neighbor_list.NeighborMemo` (the state's) whose
            lists, kept across steps, find the neighbours from ``GRID_FROM`` UAVs on:
            the same neighbours, at less cost.
        arrived: ``(B, N)`` bool, with ``arrived_share``: pairs of an arrived and a
            travelling UAV share their avoidance that way (:class:`OrcaParams`);
            ``None`` (default): half and half.
        shape_pairs: A mixed fleet's shape per pair of vehicles (a
            :class:`~dwenv.config.PairColumns`, :meth:`dwenv.EnvConfig.sized_shape`),
            flown in place of ``shape``'s lengths (``shape`` gives the kind; a sphere
            reads the tables' ``radius`` alone); ``None`` (default): ``shape`` for every
            pair.
        override: A second region (:class:`PairOverride`) that the pairs of vehicles it
            names fly in place of ``shape``, ``tau``, ``dt`` and the positions given
            (its ``lead``); ``None`` (default): none. The neighbours are those of
            ``pos`` either way.
    """
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    b, n, _ = pos.shape
    out = np.empty((b, n, 3))
    feasible = np.empty((b, n), dtype=np.bool_)
    given = memo is not None and n >= GRID_FROM and max_neighbors > 0
    if given:
        idx, count = memo.nearest(pos, int(max_neighbors), float(neighbor_dist))
    else:
        idx, count = np.zeros((1, 1, 1), dtype=np.int64), np.zeros((1, 1), dtype=np.int64)
    if (arrived is None) != (arrived_share is None):
        raise ValueError("orca_velocities: give arrived and arrived_share together (got "
                         f"arrived {'None' if arrived is None else 'an array'}, arrived_share "
                         f"= {arrived_share!r})")
    if arrived_share is not None and not 0.0 <= arrived_share <= 1.0:
        raise ValueError(f"orca_velocities: arrived_share = {arrived_share!r}: must be in [0, 1]")
    if arrived is not None and np.shape(arrived) != pos.shape[:2]:
        raise ValueError(f"orca_velocities: arrived has shape {np.shape(arrived)}: expected "
                         f"{pos.shape[:2]}")
    arr = (np.zeros((1, 1), dtype=np.bool_) if arrived is None
           else np.ascontiguousarray(arrived, dtype=np.bool_))
    no_pairs = np.zeros((0, 0))
    if isinstance(column, PairColumns):
        if column.kind.shape != (n,):
            raise ValueError(f"orca_velocities: the pair columns are for {column.kind.shape[0]}"
                             f" UAVs: expected {n}")
        tables = (column.kind, column.radius, column.half_height, column.offset)
        jet_r = jet_h = 0.0
    else:
        tables = (np.zeros(0, dtype=np.int64), no_pairs, no_pairs, no_pairs)
        jet_r = 0.0 if column is None else float(column.r_alpha)
        jet_h = 0.0 if column is None else float(column.half_height)
    if shape_pairs is not None:
        if not isinstance(shape_pairs, PairColumns):
            raise ValueError(f"orca_velocities: shape_pairs is a {type(shape_pairs).__name__}"
                             ": must be a dwenv.config.PairColumns or None")
        if shape_pairs.kind.shape != (n,):
            raise ValueError(f"orca_velocities: shape_pairs are for "
                             f"{shape_pairs.kind.shape[0]} UAVs: expected {n}")
        sized = (shape_pairs.kind, shape_pairs.radius, shape_pairs.half_height,
                 shape_pairs.offset)
    else:
        sized = (np.zeros(0, dtype=np.int64), no_pairs, no_pairs, no_pairs)
    if override is not None and not isinstance(override, PairOverride):
        raise ValueError(f"orca_velocities: override is a {type(override).__name__}: must be "
                         "a PairOverride or None")
    alt = NO_OVERRIDE if override is None else override.tables(n)
    _orca_kernel(pos, np.ascontiguousarray(vel, dtype=np.float64),
                 np.ascontiguousarray(pref, dtype=np.float64), float(shape.r_alpha),
                 float(shape.half_height), shape.kind == "cylinder", 1.0 / tau, 1.0 / dt,
                 float(v_max), float(neighbor_dist), int(max_neighbors), jet_r, jet_h,
                 *tables, *sized, given, idx, count, arr,
                 -1.0 if arrived_share is None else float(arrived_share), *alt, out,
                 feasible)
    return out, feasible


def preferred_velocity(pos, goal, v_max: float, dt: float, approach_gain: float | None):
    """Toward the goal at ``min(V_max, gain * distance)`` (or RVO's ``distance / dt``)."""
    delta = np.asarray(goal) - np.asarray(pos)
    dist = np.linalg.norm(delta, axis=-1, keepdims=True)
    rate = (1.0 / dt) if approach_gain is None else approach_gain
    speed = np.minimum(v_max, rate * dist)
    return delta * (speed / np.maximum(dist, 1e-12))


class OrcaPolicy:
    """ORCA as a :class:`dwenv.policy.Policy`.

    Each step: preferred velocity toward the goal, ORCA's new velocity (eq. 26), then the
    acceleration ``velocity_gain * (v_new - v)`` (the env's velocity-tracking gain),
    limited to ``a_max`` and flown through the quadrotor dynamics.
    """

    def __init__(self, params: OrcaParams | None = None):
        self.params = params or OrcaParams()
        self._planned = None
        self.last_feasible = None

    def reset(self, config, state) -> None:
        self._planned = state.uav.vel.copy()

    def compact(self, keep) -> None:
        """Keep the planned velocities of the episodes that go on (:class:`dwenv.policy.Policy`)."""
        if self._planned is not None:
            self._planned = self._planned[keep]
        if self.last_feasible is not None:
            self.last_feasible = self.last_feasible[keep]

    def tau(self, config) -> float:
        if self.params.tau is not None:
            return self.params.tau
        if self.params.rule == "paper":
            return config.r_alpha / config.v_max
        return config.response_time

    def act(self, config, state) -> np.ndarray:
        from dwenv.policy import acceleration_to_action

        p = self.params
        pos, vel = state.uav.pos, state.uav.vel
        pref = preferred_velocity(pos, state.goal, config.v_max, config.action_dt,
                                  p.approach_gain)
        basis = vel
        if p.velocity_source == "planned":
            if self._planned is None or self._planned.shape != vel.shape:
                self._planned = vel.copy()
            basis = self._planned
        tau = self.tau(config)
        overlap_dt = tau if p.overlap_horizon == "tau" else config.action_dt
        column = None
        if p.jet_column:  # a mixed fleet's per pair of vehicles
            column = config.pair_jet_columns or config.jet_column
        new, feasible = orca_velocities(pos, basis, pref, config.interaction, config.v_max,
                                        tau, overlap_dt, p.neighbor_dist, p.max_neighbors,
                                        column, state.neighbor_memo,
                                        None if p.arrived_share is None else state.arrived,
                                        p.arrived_share)
        self._planned = new
        self.last_feasible = feasible
        acc = config.velocity_gain * (new - vel)
        return acceleration_to_action(config, acc)
