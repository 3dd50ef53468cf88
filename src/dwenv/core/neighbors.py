"""Neighbours through a hashed uniform grid (not all pairs): the k nearest within a range
(ORCA's neighbours, the observation's), and every pair within a range (collisions, the
shape penalty, the smallest separation). Used from ``GRID_FROM`` UAVs on.

Cells are cubes of side ``range``, so every neighbour within range lies in one of the 27
cells around a UAV. Cells are hashed into a table of twice the number of UAVs and
sorted by bucket (counting sort); a UAV checks only the UAVs of its 27 cells. The list
keeps the ``k`` nearest with centre distance strictly below ``range``, nearest first;
equal distances keep the lower index first, as RVO2's insertion keeps the earlier one.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _bucket(cx, cy, cz, mask):
    h = (cx * 73856093) ^ (cy * 19349663) ^ (cz * 83492791)
    return h & mask


@numba.njit(cache=True)
def _hash_cells(pos, inv, mask, cell, bucket, start, items):
    """Cubic cells of side ``1 / inv`` for ``pos (N, 3)``, hashed into ``mask + 1``
    buckets and sorted by bucket (counting sort): ``items[start[t]:start[t + 1]]`` are
    bucket t's UAVs, in index order."""
    n = pos.shape[0]
    for i in range(n):
        for a in range(3):
            cell[i, a] = int(math.floor(pos[i, a] * inv))
        bucket[i] = _bucket(cell[i, 0], cell[i, 1], cell[i, 2], mask)
    start[:] = 0
    for i in range(n):
        start[bucket[i] + 1] += 1
    for t in range(mask + 1):
        start[t + 1] += start[t]
    fill = start[:-1].copy()
    for i in range(n):  # stable: agents stay in index order within a bucket
        items[fill[bucket[i]]] = i
        fill[bucket[i]] += 1


@numba.njit(cache=True)
def knn_grid(pos, k, rng, idx, count):
    """Fill ``idx (N, k)`` and ``count (N,)`` for positions ``pos (N, 3)``."""
    n = pos.shape[0]
    if k == 0 or n < 2:
        count[:] = 0
        return
    inv = 1.0 / rng
    rng2 = rng * rng
    table = 1
    while table < 2 * n:
        table *= 2
    mask = table - 1
    cell = np.empty((n, 3), dtype=np.int64)
    bucket = np.empty(n, dtype=np.int64)
    start = np.zeros(table + 1, dtype=np.int64)
    items = np.empty(n, dtype=np.int64)
    _hash_cells(pos, inv, mask, cell, bucket, start, items)
    dist = np.empty(k)
    for i in range(n):
        m = 0
        for dx in range(-1, 2):
            for dy in range(-1, 2):
                for dz in range(-1, 2):
                    cx, cy, cz = cell[i, 0] + dx, cell[i, 1] + dy, cell[i, 2] + dz
                    bk = _bucket(cx, cy, cz, mask)
                    for s in range(start[bk], start[bk + 1]):
                        j = items[s]
                        if j == i or cell[j, 0] != cx or cell[j, 1] != cy or cell[j, 2] != cz:
                            continue
                        ex = pos[j, 0] - pos[i, 0]
                        ey = pos[j, 1] - pos[i, 1]
                        ez = pos[j, 2] - pos[i, 2]
                        d2 = ex * ex + ey * ey + ez * ez
                        if d2 >= rng2 or (m == k and (d2 > dist[k - 1] or (
                                d2 == dist[k - 1] and j > idx[i, k - 1]))):
                            continue
                        slot = m if m < k else k - 1
                        if m < k:
                            m += 1
                        # insertion: shift back while strictly nearer (or equal, lower index)
                        while slot > 0 and (d2 < dist[slot - 1] or (
                                d2 == dist[slot - 1] and j < idx[i, slot - 1])):
                            dist[slot] = dist[slot - 1]
                            idx[i, slot] = idx[i, slot - 1]
                            slot -= 1
                        dist[slot] = d2
                        idx[i, slot] = j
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
    scaled = np.empty((pos.shape[1], 3))
    for b in range(pos.shape[0]):
        for i in range(pos.shape[1]):
            scaled[i, 0] = pos[b, i, 0]
            scaled[i, 1] = pos[b, i, 1]
            scaled[i, 2] = pos[b, i, 2] * z_scale
        knn_grid(scaled, k, rng, idx[b], count[b])


@numba.njit(cache=True)
def _pairs_kernel(pos, rng, out):
    """Pairs (b, i, j), i < j, with centre distance strictly below ``rng``, in (b, i, j)
    order, written to ``out`` while it has room. Returns their number."""
    n_batch, n = pos.shape[0], pos.shape[1]
    inv = 1.0 / rng
    rng2 = rng * rng
    table = 1
    while table < 2 * n:
        table *= 2
    mask = table - 1
    cell = np.empty((n, 3), dtype=np.int64)
    bucket = np.empty(n, dtype=np.int64)
    start = np.zeros(table + 1, dtype=np.int64)
    items = np.empty(n, dtype=np.int64)
    row = np.empty(n, dtype=np.int64)
    total = 0
    for b in range(n_batch):
        _hash_cells(pos[b], inv, mask, cell, bucket, start, items)
        for i in range(n):
            m = 0
            for dx in range(-1, 2):
                for dy in range(-1, 2):
                    for dz in range(-1, 2):
                        cx, cy, cz = cell[i, 0] + dx, cell[i, 1] + dy, cell[i, 2] + dz
                        bk = _bucket(cx, cy, cz, mask)
                        for s in range(start[bk], start[bk + 1]):
                            j = items[s]
                            if j <= i or cell[j, 0] != cx or cell[j, 1] != cy or \
                                    cell[j, 2] != cz:
                                continue
                            ex = pos[b, j, 0] - pos[b, i, 0]
                            ey = pos[b, j, 1] - pos[b, i, 1]
                            ez = pos[b, j, 2] - pos[b, i, 2]
                            if ex * ex + ey * ey + ez * ez < rng2:
                                row[m] = j
                                m += 1
            row[:m].sort()
            for q in range(min(m, out.shape[0] - total)):
                out[total + q, 0] = b
                out[total + q, 1] = i
                out[total + q, 2] = row[q]
            total += m
    return total


def pairs_within(pos: np.ndarray, rng: float) -> np.ndarray:
    """``(P, 3)`` int array of every pair ``(b, i, j)``, ``i < j``, of ``pos (B, N, 3)``
    closer than ``rng`` (centre distance), ordered by ``b``, then ``i``, then ``j``: the
    order of ``np.nonzero`` over the upper triangle of a ``(B, N, N)`` mask."""
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    out = np.empty((4 * pos.shape[0] * pos.shape[1], 3), dtype=np.int64)  # usually enough
    total = _pairs_kernel(pos, float(rng), out)
    if total > out.shape[0]:  # a dense scene: once more with room for every pair
        out = np.empty((total, 3), dtype=np.int64)
        _pairs_kernel(pos, float(rng), out)
    return out[:total]
