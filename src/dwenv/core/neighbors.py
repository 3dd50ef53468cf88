"""Neighbours through a uniform grid (not all pairs): the k nearest within a range
(ORCA's neighbours, the observation's), and the pairs near enough to matter in one scan
(:func:`proximity`: collisions, the smallest separation, the shape penalty). Used from
``GRID_FROM`` UAVs on.

Cells are cubes of side at least ``range`` over the UAVs' bounding box (grown when the
box would hold more than ``8 N`` cells), so every neighbour within range lies in one of
the 27 cells around a UAV. UAVs are counting-sorted by cell, ``(x, y, z)`` row-major, and
their positions copied in that order: the three cells of a vertical run are one
contiguous slice, so a UAV scans 9 slices. The list keeps the ``k`` nearest with centre
distance strictly below ``range``, nearest first; equal distances keep the lower index
first, as RVO2's insertion keeps the earlier one. That order is a total order on
``(distance, index)``, so the result does not depend on the order cells are visited in.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dwenv.physics._sort import sort_head
from dwenv.physics.downwash import NO_RADII, pair_hit_r2
from dwenv.shapes import penetration_of


@numba.njit(cache=True)
def _build_cells(pos, rng, order, spos):
    """Sort ``pos (N, 3)`` into cubic cells of side >= ``rng``.

    Fills ``order`` (UAV indices by cell, index order within a cell) and ``spos`` (their
    positions in that order). Returns ``(start, lo, side, nx, ny, nz, cell)``:
    ``order[start[c]:start[c + 1]]`` are cell c's UAVs, ``cell[i]`` UAV i's cell
    ``(ix, iy, iz)``."""
    n = pos.shape[0]
    lo = np.empty(3)
    ext = np.empty(3)
    for a in range(3):
        lo[a] = pos[0, a]
        hi = pos[0, a]
        for i in range(n):
            lo[a] = min(lo[a], pos[i, a])
            hi = max(hi, pos[i, a])
        ext[a] = hi - lo[a]
    side = rng
    while True:
        nx = int(ext[0] / side) + 1
        ny = int(ext[1] / side) + 1
        nz = int(ext[2] / side) + 1
        if nx * ny * nz <= 8 * n + 64:
            break
        side *= 1.25
    cell = np.empty((n, 3), dtype=np.int64)
    start = np.zeros(nx * ny * nz + 1, dtype=np.int64)
    dims = (nx, ny, nz)
    for i in range(n):
        for a in range(3):
            cell[i, a] = min(int((pos[i, a] - lo[a]) / side), dims[a] - 1)
        start[(cell[i, 0] * ny + cell[i, 1]) * nz + cell[i, 2] + 1] += 1
    for c in range(nx * ny * nz):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    for i in range(n):  # stable: UAVs stay in index order within a cell
        c = (cell[i, 0] * ny + cell[i, 1]) * nz + cell[i, 2]
        order[fill[c]] = i
        spos[fill[c], 0] = pos[i, 0]
        spos[fill[c], 1] = pos[i, 1]
        spos[fill[c], 2] = pos[i, 2]
        fill[c] += 1
    return start, side, nx, ny, nz, cell


@numba.njit(cache=True, inline="always")
def _window(cell, i, nx, ny, nz):
    """The cells around UAV i's, clipped to the grid: ``(x0, x1, y0, y1, z0, z1)``, ranges
    of columns and of heights (end excluded); column ``(x, y)``'s heights ``z0..z1`` are
    the slice ``start[(x ny + y) nz + z0]:start[(x ny + y) nz + z1]`` of the sorted UAVs."""
    cx, cy, cz = cell[i, 0], cell[i, 1], cell[i, 2]
    return (max(cx - 1, 0), min(cx + 2, nx), max(cy - 1, 0), min(cy + 2, ny), max(cz - 1, 0),
            min(cz + 2, nz))


@numba.njit(cache=True, inline="always")
def offer(d2, j, dist, row, m, k):
    """Offer UAV j, at squared distance ``d2``, to a list of the ``m`` nearest so far
    (``row[:m]``, their squared distances ``dist[:m]``), at most ``k``, kept ascending by
    ``(distance, index)``: the caller has checked that ``d2`` is not beyond the list's
    last entry once it is full. Returns the list's new length."""
    if m == k and d2 == dist[k - 1] and j > row[k - 1]:
        return m
    slot = m if m < k else k - 1
    if m < k:
        m += 1
    # insertion: shift back while strictly nearer (or equal, lower index)
    while slot > 0 and (d2 < dist[slot - 1] or (d2 == dist[slot - 1] and j < row[slot - 1])):
        dist[slot] = dist[slot - 1]
        row[slot] = row[slot - 1]
        slot -= 1
    dist[slot] = d2
    row[slot] = j
    return m


@numba.njit(cache=True, inline="always")
def offer_nearer(d2, j, dist, row, m, k, lim):
    """:func:`offer` UAV j at squared distance ``d2`` (already checked against ``lim``,
    the full list's last squared distance, or the range while it is filling); returns
    the list's new length and its new limit."""
    m = offer(d2, j, dist, row, m, k)
    return m, (dist[k - 1] if m == k else lim)


@numba.njit(cache=True, inline="always")
def sq_dist(pos, j, px, py, pz):
    """Squared distance from ``(px, py, pz)`` to ``pos[j]``, summed x, y, z."""
    ex = pos[j, 0] - px
    ey = pos[j, 1] - py
    ez = pos[j, 2] - pz
    return ex * ex + ey * ey + ez * ez


_COLUMN_ORDER = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1],
                          [-1, -1]], dtype=np.int64)  # own column first, corners last


@numba.njit(cache=True)
def knn_grid(pos, k, rng, idx, count):
    """Fill ``idx (N, k)`` and ``count (N,)`` for positions ``pos (N, 3)``.

    Each UAV scans its own column of cells first, then the eight around it; once its list
    is full, a column whose horizontal distance from the UAV exceeds the list's farthest
    entry is skipped (it holds no nearer UAV)."""
    n = pos.shape[0]
    if k == 0 or n < 2:
        count[:] = 0
        return
    rng2 = rng * rng
    order = np.empty(n, dtype=np.int64)
    spos = np.empty((n, 3))
    start, side, nx, ny, nz, cell = _build_cells(pos, rng, order, spos)
    lox, loy = pos[0, 0], pos[0, 1]  # the grid's corner, as _build_cells takes it
    for i in range(n):
        lox = min(lox, pos[i, 0])
        loy = min(loy, pos[i, 1])
    # cell assignment rounds at the coordinates' scale
    tol = 1e-9 * (1.0 + abs(lox) + abs(loy) + (nx + ny) * side)
    dist = np.empty(k)
    for i in range(n):
        m = 0
        lim = rng2  # nothing farther can enter: the range, then the list's k-th once full
        px, py, pz = pos[i, 0], pos[i, 1], pos[i, 2]
        cx0, cy0, cz0 = cell[i, 0], cell[i, 1], cell[i, 2]
        z0, z1 = max(cz0 - 1, 0), min(cz0 + 2, nz)
        fx, fy = px - (lox + cx0 * side), py - (loy + cy0 * side)  # place in its column
        for q in range(9):
            ox, oy = _COLUMN_ORDER[q, 0], _COLUMN_ORDER[q, 1]
            cx, cy = cx0 + ox, cy0 + oy
            if cx < 0 or cx >= nx or cy < 0 or cy >= ny:
                continue
            if m == k:  # the column's nearest point, less a margin for rounding
                gx = 0.0 if ox == 0 else max((side - fx if ox > 0 else fx) - tol, 0.0)
                gy = 0.0 if oy == 0 else max((side - fy if oy > 0 else fy) - tol, 0.0)
                if gx * gx + gy * gy > lim:
                    continue
            col = (cx * ny + cy) * nz
            for s in range(start[col + z0], start[col + z1]):
                d2 = sq_dist(spos, s, px, py, pz)
                if d2 > lim or d2 >= rng2:
                    continue
                j = order[s]
                if j == i:
                    continue
                m, lim = offer_nearer(d2, j, dist, idx[i], m, k, lim)
        count[i] = m


def nearest_within(pos: np.ndarray, k: int, rng: float):
    """Python front end: ``(idx (N, k), count (N,))`` for ``pos (N, 3)``."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    idx = np.zeros((pos.shape[0], k), dtype=np.int64)
    count = np.zeros(pos.shape[0], dtype=np.int64)
    knn_grid(pos, k, float(rng), idx, count)
    return idx, count


GRID_FROM = 64  # the env's pair searches use the grid from this many UAVs on


@numba.njit(cache=True)
def knn_grid_batched(pos, k, rng, z_scale, idx, count):
    """:func:`knn_grid` for every episode of ``pos (B, N, 3)``, distances measured with
    vertical offsets multiplied by ``z_scale``; fills ``idx (B, N, k)``, ``count (B, N)``."""
    for b in range(pos.shape[0]):
        scaled = pos[b].copy()  # (a fresh copy runs the search faster than a filled buffer)
        if z_scale != 1.0:
            for i in range(scaled.shape[0]):
                scaled[i, 2] = scaled[i, 2] * z_scale
        knn_grid(scaled, k, rng, idx[b], count[b])


@numba.njit(cache=True)
def slot_validity(pos, z_scale, rng, sensing2, count, idx, valid):
    """The observation's valid slots of ``idx (B, N, k)``, the k nearest within ``rng``
    in coordinates whose vertical offsets count ``z_scale``: filled (``q < count``) and,
    by the true (unscaled) distance, within the sensing range (``sensing2``, squared).
    Invalid slots get index 0."""
    # unscaled, the range is the sensing range: what the search found is within it
    recheck = z_scale != 1.0 or rng * rng != sensing2
    for b in range(pos.shape[0]):
        for i in range(pos.shape[1]):
            for q in range(idx.shape[2]):
                ok = q < count[b, i]
                if ok and recheck:
                    j = idx[b, i, q]
                    ex = pos[b, j, 0] - pos[b, i, 0]
                    ey = pos[b, j, 1] - pos[b, i, 1]
                    ez = pos[b, j, 2] - pos[b, i, 2]
                    ok = ex * ex + ey * ey + ez * ez < sensing2
                valid[b, i, q] = ok
                if not ok:
                    idx[b, i, q] = 0


@numba.njit(cache=True)
def _observed_kernel(pos, k, rng, z_scale, sensing2, idx, valid):
    """:func:`knn_grid_batched`, then each slot's validity (:func:`slot_validity`)."""
    count = np.zeros((pos.shape[0], pos.shape[1]), dtype=np.int64)
    knn_grid_batched(pos, k, rng, z_scale, idx, count)
    slot_validity(pos, z_scale, rng, sensing2, count, idx, valid)


def observed_neighbors(pos: np.ndarray, k: int, sensing_range: float, z_scale: float):
    """The ``k`` nearest others of every UAV of ``pos (B, N, 3)``, ranked with vertical
    offsets multiplied by ``z_scale``, and which of them lie within ``sensing_range``
    (3D distance): ``(idx (B, N, k), valid (B, N, k))``, index 0 where not valid.

    A UAV within the sensing range lies within ``range * max(1, z_scale)`` in the scaled
    coordinates, so the k nearest within that scaled range hold every valid neighbour."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    idx = np.zeros(pos.shape[:2] + (k,), dtype=np.int64)
    valid = np.zeros(pos.shape[:2] + (k,), dtype=np.bool_)
    _observed_kernel(pos, k, float(sensing_range * max(1.0, z_scale)), float(z_scale),
                     float(sensing_range) ** 2, idx, valid)
    return idx, valid


@numba.njit(cache=True)
def _typical_spacing(pos_b):
    """``(volume of the bounding box / N) ** (1/3)``: the spacing of N UAVs spread evenly
    over their box (each extent at least 1 mm)."""
    vol = 1.0
    for a in range(3):
        lo = hi = pos_b[0, a]
        for i in range(pos_b.shape[0]):
            lo = min(lo, pos_b[i, a])
            hi = max(hi, pos_b[i, a])
        vol *= max(hi - lo, 1e-3)
    return (vol / pos_b.shape[0]) ** (1.0 / 3.0)


@numba.njit(cache=True)
def _proximity_kernel(pos, live, contact_r2, radii, body_height, reach, closest_range, sphere,
                      r_alpha, half_height, pen_reach, out, closest, depth):
    """Per live episode b of ``pos (B, N, 3)``, in one scan of one grid:

    - the body contacts ``(b, i, j)``, ``i < j``: horizontal centre distance squared below
      ``contact_r2`` (a mixed fleet's ``(r_i + r_j)^2``, ``radii`` not empty:
      :func:`~dwenv.physics.downwash.pair_hit_r2`) and vertical offset below
      ``body_height`` (every contact is closer than ``reach``), in (b, i, j) order,
      written to ``out`` while it has room;
    - ``closest[b]``: the smallest squared centre distance of a pair nearer than
      ``closest_range[b]`` (``inf`` where none is; an infinite range asks for the closest
      pair of all);
    - ``depth[b, i]``: the deepest :func:`~dwenv.shapes.penetration_of` of another UAV into
      UAV i's shape (``sphere``, ``r_alpha``, ``half_height``; no UAV farther than
      ``pen_reach`` can be inside it).

    The cells are as wide as the largest of the three ranges (the typical spacing for an
    infinite one). Where the closest range is wider than the cells and no pair was found
    within them, the closest pair is searched again with cells twice as large, until it
    is found or one cell holds the whole scene. Ended episodes are skipped (no contacts,
    ``inf``, depth 0). Returns the number of contacts."""
    n_batch, n = pos.shape[0], pos.shape[1]
    order = np.empty(n, dtype=np.int64)
    spos = np.empty((n, 3))
    row = np.empty(n, dtype=np.int64)
    pen2 = pen_reach * pen_reach
    total = 0
    for b in range(n_batch):
        closest[b] = np.inf
        depth[b, :] = 0.0
        if not live[b]:
            continue
        want = closest_range[b]
        side = max(reach, pen_reach)
        side = max(side, want if want < np.inf else _typical_spacing(pos[b]))
        first = True
        while True:
            start, used, nx, ny, nz, cell = _build_cells(pos[b], side, order, spos)
            best = np.inf
            for i in range(n):
                m = 0
                deep = 0.0
                px, py, pz = pos[b, i, 0], pos[b, i, 1], pos[b, i, 2]
                x0, x1, y0, y1, z0, z1 = _window(cell, i, nx, ny, nz)
                for cx in range(x0, x1):
                    for cy in range(y0, y1):
                        col = (cx * ny + cy) * nz
                        for s in range(start[col + z0], start[col + z1]):
                            j = order[s]
                            if j == i:
                                continue
                            ex = spos[s, 0] - px
                            ey = spos[s, 1] - py
                            ez = spos[s, 2] - pz
                            horiz2 = ex * ex + ey * ey
                            d2 = horiz2 + ez * ez
                            if d2 < best:
                                best = d2
                            if not first:
                                continue
                            if j > i and horiz2 < pair_hit_r2(radii, i, j, contact_r2) \
                                    and abs(ez) < body_height:
                                row[m] = j
                                m += 1
                            if d2 < pen2:
                                deep = max(deep, penetration_of(sphere, r_alpha, half_height,
                                                                ex, ey, ez))
                if first:
                    depth[b, i] = deep
                    sort_head(row, m)
                    for q in range(min(m, out.shape[0] - total)):
                        out[total + q, 0] = b
                        out[total + q, 1] = i
                        out[total + q, 2] = row[q]
                    total += m
            first = False
            if best < used * used or want <= used or nx * ny * nz == 1:
                if best < want * want:
                    closest[b] = best
                break
            side = 2.0 * used
    return total


def contact_args(contact_radius: float, radii) -> tuple[float, np.ndarray]:
    """``(contact_radius, radii)`` for the contact kernels: as given with no radii (every
    pair touches within ``contact_radius``), or, given ``radii (N,)`` (a mixed fleet, a
    pair touching within ``r_i + r_j``), the largest such sum and the radii."""
    if radii is None:
        return float(contact_radius), NO_RADII
    radii = np.ascontiguousarray(radii, dtype=np.float64)
    return 2.0 * float(radii.max(initial=0.0)), radii


def proximity(pos: np.ndarray, contact_radius: float, body_height: float, shape,
              closest_range=None, live=None, radii=None):
    """Body contacts, closest pairs and shape depths of every episode of ``pos (B, N, 3)``,
    through the grid, in one scan (:func:`_proximity_kernel`).

    Args:
        pos: ``(B, N, 3)`` positions, N >= 2.
        contact_radius: A pair is in contact when its horizontal centre distance is
            below this and its vertical offset below ``body_height``.
        shape: The :class:`~dwenv.shapes.Shape` whose depth is measured.
        closest_range: ``(B,)``: the closest pair is wanted only where nearer than this
            (``None``: everywhere).
        live: ``(B,)`` bool, the episodes to search (``None``: all).
        radii: ``(N,)`` body radii of a mixed fleet: a pair touches within ``r_i + r_j``
            (``contact_radius`` is then not read); ``None``: every pair within
            ``contact_radius``.

    Returns:
        ``(contacts (P, 3), closest (B,), depth (B, N))``: contacts ``(b, i, j)``, ``i < j``,
        ordered by ``b``, ``i``, ``j``; the closest centre distance nearer than the range
        (``inf`` where none is); each UAV's deepest penetration (0..1) by another UAV.
    """
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    b, n = pos.shape[:2]
    want = np.full(b, np.inf) if closest_range is None else np.asarray(closest_range, float)
    live = np.ones(b, dtype=bool) if live is None else np.asarray(live, dtype=bool)
    contact_radius, radii = contact_args(contact_radius, radii)
    reach = math.hypot(contact_radius, body_height) * (1.0 + 1e-9)
    pen_reach = shape.r_alpha if shape.kind == "sphere" else math.hypot(shape.r_alpha,
                                                                        shape.half_height)
    closest = np.empty(b)
    depth = np.empty((b, n))
    out = np.empty((4 * b * n, 3), dtype=np.int64)  # usually enough
    args = (pos, live, contact_radius**2, radii, float(body_height), reach, want,
            shape.kind == "sphere", shape.r_alpha, shape.half_height,
            pen_reach * (1.0 + 1e-9))
    total = _proximity_kernel(*args, out, closest, depth)
    if total > out.shape[0]:  # a dense scene: once more with room for every contact
        out = np.empty((total, 3), dtype=np.int64)
        _proximity_kernel(*args, out, closest, depth)
    return out[:total], np.sqrt(closest), depth
