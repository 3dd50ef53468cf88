"""How many threads the downwash kernel may use (default 1).

``set_threads(n)``, or the ``DWENV_THREADS`` environment variable read at import. With
n > 1, :func:`~dwenv.physics.downwash_effect` runs its threaded kernel: whole episodes
per thread in a batch of at least n, or, for one large episode (from
``THREADED_FROM`` UAVs), the jets' sources shared among the threads. The sums are taken
in the one-thread order, so the forces are the same bits on any number of threads
(docs/MODEL.md, "Threads"). The default stays 1 because the parallel runners (Ray
sweeps, `dwenv table1`, the generalisation set) already put one process on each core.
"""

from __future__ import annotations

import os

import numba

THREADED_FROM = 64  # UAVs in one episode from which a lone episode's sources are shared


def max_threads() -> int:
    """The most threads numba was started with (``NUMBA_NUM_THREADS``, by default the
    machine's cores)."""
    return int(numba.config.NUMBA_NUM_THREADS)


def _checked(n, source: str) -> int:
    top = max_threads()
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= top:
        raise ValueError(f"{source} = {n!r}: must be an integer in [1, {top}] (the "
                         f"threads numba was started with, NUMBA_NUM_THREADS)")
    return n


def _from_environment() -> int:
    raw = os.environ.get("DWENV_THREADS", "1").strip()
    try:
        n = int(raw)
    except ValueError:
        raise ValueError(f"DWENV_THREADS = {raw!r}: must be an integer in "
                         f"[1, {max_threads()}]") from None
    return _checked(n, "DWENV_THREADS")


_threads = _from_environment()


def set_threads(n: int) -> None:
    """Let the downwash kernel use ``n`` threads (1: the one-thread kernel)."""
    global _threads
    _threads = _checked(n, "threads")


def get_threads() -> int:
    """The threads the downwash kernel may use."""
    return _threads
