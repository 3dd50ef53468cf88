"""A small in-place sort for numba kernels."""

from __future__ import annotations

import numba


@numba.njit(cache=True)
def sort_head(a, m):
    """Sort ``a[:m]`` in place, ascending.

    Insertion sort for the usual handful of entries (a neighbour list, a jet's
    candidates): numpy's ``sort`` costs about a microsecond a call, more than sorting
    a few dozen integers; longer heads go to it.
    """
    if m > 48:
        a[:m].sort()
        return
    for p in range(1, m):
        v = a[p]
        q = p
        while q > 0 and a[q - 1] > v:
            a[q] = a[q - 1]
            q -= 1
        a[q] = v
