"""Neighbour lists kept across steps (Verlet lists): the k nearest within a range of
every UAV found among a few candidates per UAV, and the pairs near enough to matter,
instead of through a fresh grid search each step. Used from ``GRID_FROM`` UAVs on, for
the observation's neighbours and for the step's contacts, closest pair and shape depth.

When the list is built, from positions ``P0``, UAV i keeps as candidates every UAV
nearer than ``R_i = min(d_k, range) + skin``, where ``d_k`` is its k-th nearest distance
at ``P0``, nearest first. A query ranks only those, then checks itself
(:func:`_still_exact`): a UAV outside them is now at least ``R_i - moved_i - max moved``
away, so the answer stands while that is beyond the k-th neighbour found (or the
range). Where it is not, the episode's lists are built again and the query repeated.

The answer is the same as :func:`~dwenv.core.neighbors.knn_grid`'s, bit for bit: the same
distances, computed in the same order, ranked by the same total order on
``(distance, index)``, so it does not depend on when the list was built, or on which
positions it was built from; only the cost does. Ranges are measured, as in the
observation, with vertical offsets multiplied by ``z_scale``.

A pair list (:func:`_proximity_listed`) holds every pair nearer than its radius ``R`` at
its build; while every UAV has moved less than ``(R - need) / 2``, it holds every pair
nearer than ``need``, which is all :func:`~dwenv.core.neighbors.proximity` looks at.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dwenv.core.neighbors import (
    _build_cells,
    contact_args,
    offer_nearer,
    slot_validity,
    sq_dist,
)
from dwenv.physics._sort import sort_head
from dwenv.physics.downwash import pair_hit_r2
from dwenv.shapes import penetration_of

# the skins, as fractions of the range a list must cover (benchmarks/bench_physics.py,
# its env rows): a wider skin means fewer builds and more candidates per query
SKIN = 0.25  # the observation's k nearest, of the sensing range
PAIR_SKIN = 1.0  # the pairs, of the largest of the contact, shape and closest-pair ranges
MAX_ENTRIES = 4  # lists kept per memo, one per (batch, N, k, range, z_scale)


@numba.njit(cache=True)
def _build(sp, k, rng, skin, start, cand, reach):
    """Build the candidate lists of one episode, scaled positions ``sp (N, 3)``, into
    ``start (N + 1,)``, ``cand`` and ``reach (N,)``: UAV i's candidates, nearest first,
    are ``cand[start[i]:start[i + 1]]``, every UAV nearer than ``reach[i] = min(d_k,
    rng) + skin``. Returns the number of candidates; where it exceeds ``cand``'s length,
    the list is incomplete and must be built again with room for that many.

    Branch-free where the branches would be random (collecting, ranking): a taken or
    untaken branch per candidate cost more than the arithmetic."""
    n = sp.shape[0]
    most = rng + skin
    most2 = most * most
    order = np.empty(n, dtype=np.int64)
    spos = np.empty((n, 3))
    # cells of half the widest reach (or more, where the grid would be too large), a
    # window of w cells each way, its columns beyond that reach left out: about half
    # the scan of cells as wide as the reach
    cells, side, nx, ny, nz, cell = _build_cells(sp, 0.5 * most, order, spos)
    w = int(math.ceil(most / side))
    lox, loy = sp[0, 0], sp[0, 1]  # the grid's corner, as _build_cells takes it
    for i in range(n):
        lox = min(lox, sp[i, 0])
        loy = min(loy, sp[i, 1])
    tol = 1e-9 * (1.0 + abs(lox) + abs(loy) + (nx + ny) * side)  # cells round at this scale
    tmp_j = np.empty(n, dtype=np.int64)
    tmp_d = np.empty(n)
    kept_j = np.empty(n, dtype=np.int64)
    kept_d = np.empty(n)
    total = 0
    for i in range(n):
        px, py, pz = sp[i, 0], sp[i, 1], sp[i, 2]
        m = 0
        x0, x1 = max(cell[i, 0] - w, 0), min(cell[i, 0] + w + 1, nx)
        y0, y1 = max(cell[i, 1] - w, 0), min(cell[i, 1] + w + 1, ny)
        z0, z1 = max(cell[i, 2] - w, 0), min(cell[i, 2] + w + 1, nz)
        for cx in range(x0, x1):
            gx = max(lox + cx * side - px, px - (lox + (cx + 1) * side), 0.0)
            gx = max(gx - tol, 0.0)
            for cy in range(y0, y1):
                gy = max(loy + cy * side - py, py - (loy + (cy + 1) * side), 0.0)
                gy = max(gy - tol, 0.0)
                if gx * gx + gy * gy >= most2:
                    continue
                col = (cx * ny + cy) * nz
                for s in range(cells[col + z0], cells[col + z1]):
                    j = order[s]
                    ex = spos[s, 0] - px
                    ey = spos[s, 1] - py
                    ez = spos[s, 2] - pz
                    d2 = ex * ex + ey * ey + ez * ez
                    tmp_j[m] = j  # written always, kept when near enough and not i
                    tmp_d[m] = d2
                    m += (d2 < most2) & (j != i)
        # the k-th smallest squared distance: the largest with fewer than k below it
        dk2 = np.inf
        if 0 < k <= m:
            dk2 = -1.0
            for q in range(m):
                dq = tmp_d[q]
                below = 0
                for r in range(m):
                    below += tmp_d[r] < dq
                if below < k and dq > dk2:
                    dk2 = dq
        reach[i] = min(math.sqrt(dk2), rng) + skin
        cut2 = reach[i] * reach[i] * (1.0 + 1e-9)  # one candidate too many is harmless
        kept = 0
        for q in range(m):
            kept_j[kept] = tmp_j[q]
            kept_d[kept] = tmp_d[q]
            kept += tmp_d[q] < cut2
        # nearest first, so that a query meets its candidates nearly in order: each at
        # its rank by (distance, index)
        start[i] = total
        for q in range(kept):
            dq, jq = kept_d[q], kept_j[q]
            rank = 0
            for r in range(kept):
                rank += (kept_d[r] < dq) | ((kept_d[r] == dq) & (kept_j[r] < jq))
            if total + rank < cand.shape[0]:
                cand[total + rank] = jq
        total += kept
    start[n] = total
    return total


@numba.njit(cache=True)
def _query(sp, k, rng, start, cand, idx, count, last):
    """The k nearest within ``rng`` of every UAV of ``sp (N, 3)`` among its candidates,
    into ``idx (N, k)`` and ``count (N,)``, as :func:`~dwenv.core.neighbors.knn_grid`;
    ``last[i]``: the k-th one's distance, or ``rng`` where fewer than k were found."""
    rng2 = rng * rng
    dist = np.empty(max(k, 1))
    for i in range(sp.shape[0]):
        px, py, pz = sp[i, 0], sp[i, 1], sp[i, 2]
        m = 0
        lim = rng2
        for s in range(start[i], start[i + 1]):
            j = cand[s]
            d2 = sq_dist(sp, j, px, py, pz)
            if d2 > lim or d2 >= rng2:
                continue
            m, lim = offer_nearer(d2, j, dist, idx[i], m, k, lim)
        count[i] = m
        last[i] = math.sqrt(dist[k - 1]) if 0 < k == m else rng


@numba.njit(cache=True)
def _still_exact(sp, ref, reach, last):
    """Whether the lists built at ``ref`` gave every UAV of ``sp`` its true neighbours:
    a UAV outside i's candidates was at least ``reach[i]`` away at the build, so it is
    now at least ``reach[i] - moved[i] - max(moved)`` away, and the answer stands where
    that is beyond ``last[i]`` (less a margin for rounding). False before any build
    (``ref`` NaN)."""
    n = sp.shape[0]
    moved = np.empty(n)
    most = 0.0
    scale = 0.0
    for i in range(n):
        ex = sp[i, 0] - ref[i, 0]
        ey = sp[i, 1] - ref[i, 1]
        ez = sp[i, 2] - ref[i, 2]
        moved[i] = math.sqrt(ex * ex + ey * ey + ez * ez)
        if not moved[i] <= most:
            if moved[i] != moved[i]:
                return False
            most = moved[i]
        scale = max(scale, abs(sp[i, 0]), abs(sp[i, 1]), abs(sp[i, 2]))
    for i in range(n):
        margin = 1e-9 * (1.0 + scale + reach[i])
        if not reach[i] - moved[i] - most - margin > last[i]:
            return False
    return True


@numba.njit(cache=True)
def _listed_kernel(pos, k, rng, z_scale, skin, ref, start, cand, reach, idx, count):
    """Per episode b of ``pos (B, N, 3)``: the k nearest within ``rng`` (vertical offsets
    times ``z_scale``) into ``idx (B, N, k)`` and ``count (B, N)``, as
    :func:`~dwenv.core.neighbors.knn_grid`, from its lists (``ref[b]``, ``start[b]``,
    ``cand[b]``, ``reach[b]``), built again first where none exists and after a query
    the lists could not vouch for (:func:`_still_exact`). Returns ``(rebuilt, need)``:
    how many episodes were rebuilt, and the candidate room an incomplete build asked
    for (0: none was; the caller grows ``cand`` and calls again)."""
    n_batch, n = pos.shape[0], pos.shape[1]
    last = np.empty(n)
    rebuilt = 0
    need = 0
    for b in range(n_batch):
        sp = pos[b]
        if z_scale != 1.0:
            sp = pos[b].copy()
            for i in range(n):
                sp[i, 2] = sp[i, 2] * z_scale
        exact = False
        if ref[b, 0, 0] == ref[b, 0, 0]:  # built before
            _query(sp, k, rng, start[b], cand[b], idx[b], count[b], last)
            exact = _still_exact(sp, ref[b], reach[b], last)
        if not exact:
            total = _build(sp, k, rng, skin, start[b], cand[b], reach[b])
            rebuilt += 1
            if total > cand.shape[1]:
                need = max(need, total)
                ref[b, :, :] = np.nan
                continue
            ref[b, :, :] = sp
            _query(sp, k, rng, start[b], cand[b], idx[b], count[b], last)
    return rebuilt, need


@numba.njit(cache=True)
def _moved_within(pos_b, ref, limit):
    """Whether every UAV of ``pos_b (N, 3)`` lies nearer than ``limit`` to its place in
    ``ref``, less a margin for rounding at the coordinates' scale (NaN in ``ref``, as
    before any list is built: never)."""
    worst = 0.0
    scale = 0.0
    for i in range(pos_b.shape[0]):
        ex = pos_b[i, 0] - ref[i, 0]
        ey = pos_b[i, 1] - ref[i, 1]
        ez = pos_b[i, 2] - ref[i, 2]
        d2 = ex * ex + ey * ey + ez * ez
        if not d2 <= worst:
            if d2 != d2:
                return False
            worst = d2
        scale = max(scale, abs(pos_b[i, 0]), abs(pos_b[i, 1]), abs(pos_b[i, 2]))
    limit = limit - 1e-9 * (1.0 + scale + limit)
    return limit > 0.0 and worst < limit * limit


@numba.njit(cache=True)
def _build_pairs(pos_b, radius, start, partner):
    """The pairs ``i < j`` of one episode nearer than ``radius``: UAV i's partners,
    ascending, are ``partner[start[i]:start[i + 1]]``. Returns their number (where it
    exceeds ``partner``'s length, the list is incomplete, as in :func:`_build`)."""
    n = pos_b.shape[0]
    r2 = radius * radius * (1.0 + 1e-9)
    order = np.empty(n, dtype=np.int64)
    spos = np.empty((n, 3))
    cells, side, nx, ny, nz, cell = _build_cells(pos_b, radius, order, spos)
    row = np.empty(n, dtype=np.int64)
    total = 0
    for i in range(n):
        px, py, pz = pos_b[i, 0], pos_b[i, 1], pos_b[i, 2]
        m = 0
        x0, x1 = max(cell[i, 0] - 1, 0), min(cell[i, 0] + 2, nx)
        y0, y1 = max(cell[i, 1] - 1, 0), min(cell[i, 1] + 2, ny)
        z0, z1 = max(cell[i, 2] - 1, 0), min(cell[i, 2] + 2, nz)
        for cx in range(x0, x1):
            for cy in range(y0, y1):
                col = (cx * ny + cy) * nz
                for s in range(cells[col + z0], cells[col + z1]):
                    j = order[s]
                    if j <= i:
                        continue
                    ex = spos[s, 0] - px
                    ey = spos[s, 1] - py
                    ez = spos[s, 2] - pz
                    if ex * ex + ey * ey + ez * ez < r2:
                        row[m] = j
                        m += 1
        sort_head(row, m)
        start[i] = total
        for q in range(m):
            if total < partner.shape[0]:
                partner[total] = row[q]
            total += 1
    start[n] = total
    return total


@numba.njit(cache=True)
def _proximity_listed(pos, live, contact_r2, radii, body_height, base, want, sphere, r_alpha,
                      half_height, pen_reach, skin, ref, radius, start, partner, out,
                      closest, depth):
    """:func:`~dwenv.core.neighbors._proximity_kernel` through pair lists kept across
    steps: the same contacts, closest distances and depths, bit for bit.

    Episode b needs every pair nearer than ``need = max(base, want[b])``. Its list holds
    the pairs nearer than ``radius[b]`` at positions ``ref[b]``; it still holds those
    while every UAV has moved less than ``(radius[b] - need) / 2`` since, and is built
    again, ``skin`` (a fraction of ``need``) wider, when one has not. Returns
    ``(contacts, rebuilt, room)``: the contact count, the episodes rebuilt, and the pair
    room an incomplete build asked for (0: none; the caller grows ``partner`` and calls
    again)."""
    n_batch, n = pos.shape[0], pos.shape[1]
    pen2 = pen_reach * pen_reach
    total = 0
    rebuilt = 0
    room = 0
    for b in range(n_batch):
        closest[b] = np.inf
        depth[b, :] = 0.0
        if not live[b]:
            continue
        need = max(base, want[b])
        if not _moved_within(pos[b], ref[b], 0.5 * (radius[b] - need)):
            radius[b] = need * (1.0 + skin)
            got = _build_pairs(pos[b], radius[b], start[b], partner[b])
            rebuilt += 1
            if got > partner.shape[1]:
                room = max(room, got)
                ref[b, :, :] = np.nan
                continue
            ref[b, :, :] = pos[b]
        best = np.inf
        for i in range(n):
            px, py, pz = pos[b, i, 0], pos[b, i, 1], pos[b, i, 2]
            for s in range(start[b, i], start[b, i + 1]):
                j = partner[b, s]
                ex = pos[b, j, 0] - px
                ey = pos[b, j, 1] - py
                ez = pos[b, j, 2] - pz
                horiz2 = ex * ex + ey * ey
                d2 = horiz2 + ez * ez
                if d2 < best:
                    best = d2
                if horiz2 < pair_hit_r2(radii, i, j, contact_r2) and abs(ez) < body_height:
                    if total < out.shape[0]:
                        out[total, 0] = b
                        out[total, 1] = i
                        out[total, 2] = j
                    total += 1
                if d2 < pen2:  # the depth is symmetric in the offset
                    depth[b, i] = max(depth[b, i], penetration_of(sphere, r_alpha,
                                                                  half_height, ex, ey, ez))
                    depth[b, j] = max(depth[b, j], penetration_of(sphere, r_alpha,
                                                                  half_height, -ex, -ey, -ez))
        if best < want[b] * want[b]:
            closest[b] = best
    return total, rebuilt, room


class _Lists:
    """The lists of one batch shape and one query: ``ref`` the positions they were built
    from (NaN: none yet), ``start`` and ``items`` each episode's lists, ``radius`` their
    reach (pair lists), ``reach`` each UAV's (candidate lists)."""

    def __init__(self, b: int, n: int, room: int):
        self.ref = np.full((b, n, 3), np.nan)
        self.start = np.zeros((b, n + 1), dtype=np.int64)
        self.items = np.zeros((b, room), dtype=np.int64)
        self.radius = np.zeros(b)
        self.reach = np.zeros((b, n))

    def grow(self, need: int) -> None:
        """Room for ``need`` items per episode, and half as many again; the episodes'
        lists already built are kept."""
        items = np.zeros((self.items.shape[0], need + need // 2), dtype=np.int64)
        items[:, :self.items.shape[1]] = self.items
        self.items = items


class NeighborMemo:
    """Lists kept across steps: candidates for :meth:`nearest` (ORCA's neighbours) and
    :meth:`observed` (the observation's), and pairs for :meth:`proximity` (contacts,
    the closest pair, the shape's depth).

    One memo may serve any sequence of states, in any order (a branch, a reset, a
    subset of episodes): every answer is the fresh search's, and a memo only saves work
    while consecutive queries come from nearby positions. It keeps lists per query
    kind and batch shape (and, for :meth:`nearest`, per k, range and vertical scale),
    the ``MAX_ENTRIES`` most recently used.

    Attributes:
        skin: The candidate lists' margin, as a fraction of the range.
        pair_skin: The pair lists' margin, as a fraction of the range they must cover.
        builds: Episode lists built so far (a measure of the work saved).
        queries: Episode queries answered so far.
    """

    def __init__(self, skin: float = SKIN, pair_skin: float = PAIR_SKIN):
        for name, value in (("skin", skin), ("pair_skin", pair_skin)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"NeighborMemo {name} = {value!r}: must be a finite number "
                                 "> 0 (a fraction of the range)")
        self.skin = float(skin)
        self.pair_skin = float(pair_skin)
        self.builds = 0
        self.queries = 0
        self._entries: dict[tuple, _Lists] = {}

    def _lists(self, key: tuple, b: int, n: int) -> _Lists:
        lists = self._entries.pop(key, None)
        if lists is None:
            lists = _Lists(b, n, 16 * n)
            while len(self._entries) >= MAX_ENTRIES:
                self._entries.pop(next(iter(self._entries)))
        self._entries[key] = lists  # most recent last
        return lists

    def nearest(self, pos: np.ndarray, k: int, rng: float, z_scale: float = 1.0):
        """``(idx (B, N, k), count (B, N))``: each UAV's k nearest others within ``rng``,
        nearest first, vertical offsets multiplied by ``z_scale``, as
        :func:`dwenv.core.neighbors.knn_grid` gives them (slots past ``count`` are 0)."""
        if not (isinstance(k, (int, np.integer)) and k >= 0):
            raise ValueError(f"NeighborMemo.nearest k = {k!r}: must be an integer >= 0")
        if not (math.isfinite(rng) and rng > 0 and math.isfinite(z_scale) and z_scale > 0):
            raise ValueError(f"NeighborMemo.nearest rng = {rng!r}, z_scale = {z_scale!r}: "
                             "each must be a finite number > 0")
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        b, n = pos.shape[:2]
        if k == 0 or n < 2:
            return np.zeros((b, n, k), dtype=np.int64), np.zeros((b, n), dtype=np.int64)
        lists = self._lists(("nearest", b, n, int(k), float(rng), float(z_scale)), b, n)
        idx = np.zeros((b, n, k), dtype=np.int64)
        count = np.zeros((b, n), dtype=np.int64)
        while True:
            rebuilt, need = _listed_kernel(pos, int(k), float(rng), float(z_scale),
                                           self.skin * float(rng), lists.ref, lists.start,
                                           lists.items, lists.reach, idx, count)
            self.builds += rebuilt
            if not need:
                break
            lists.grow(need)
        self.queries += b
        return idx, count

    def observed(self, pos: np.ndarray, k: int, sensing_range: float, z_scale: float):
        """``(idx (B, N, k), valid (B, N, k))``: as
        :func:`dwenv.core.neighbors.observed_neighbors`, the same arrays bit for bit."""
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        rng = float(sensing_range * max(1.0, z_scale))
        idx, count = self.nearest(pos, k, rng, z_scale)
        valid = np.empty(idx.shape, dtype=np.bool_)
        slot_validity(pos, float(z_scale), rng, float(sensing_range) ** 2, count, idx, valid)
        return idx, valid

    def proximity(self, pos: np.ndarray, contact_radius: float, body_height: float, shape,
                  closest_range, live=None, radii=None):
        """As :func:`dwenv.core.neighbors.proximity`, the same arrays bit for bit, for a
        finite ``closest_range`` (``(B,)``)."""
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        b, n = pos.shape[:2]
        want = np.ascontiguousarray(closest_range, dtype=np.float64)
        if want.shape != (b,) or not math.isfinite(want.max()):
            raise ValueError(f"closest_range {want!r}: expected {b} finite distances")
        live = np.ones(b, dtype=bool) if live is None else np.asarray(live, dtype=bool)
        contact_radius, radii = contact_args(contact_radius, radii)
        reach = math.hypot(contact_radius, body_height) * (1.0 + 1e-9)
        pen_reach = shape.r_alpha if shape.kind == "sphere" else math.hypot(
            shape.r_alpha, shape.half_height)
        pen_reach *= 1.0 + 1e-9
        lists = self._lists(("proximity", b, n), b, n)
        closest = np.empty(b)
        depth = np.empty((b, n))
        out = np.empty((4 * b * n, 3), dtype=np.int64)
        while True:
            total, rebuilt, room = _proximity_listed(
                pos, live, contact_radius**2, radii, float(body_height), max(reach, pen_reach),
                want, shape.kind == "sphere", shape.r_alpha, shape.half_height, pen_reach,
                self.pair_skin, lists.ref, lists.radius, lists.start, lists.items, out, closest,
                depth)
            self.builds += rebuilt
            if room:
                lists.grow(room)
            elif total > out.shape[0]:  # a dense scene: once more with room for all
                out = np.empty((total, 3), dtype=np.int64)
            else:
                break
        self.queries += b
        return out[:total], np.sqrt(closest), depth
