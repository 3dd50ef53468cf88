"""Real-time pacing for ``render_mode="human"``: the episode plays at the speed it flies.

The physics steps much faster than real time (0.5 ms per 10 ms step at N = 20) and a
3D matplotlib frame draws much slower than one step (about 0.1 s), so human mode
neither draws every step nor runs as fast as it can. :class:`RealTimePacer` holds
simulated time to the wall clock: it sleeps while the simulation is ahead, and asks
for a frame at most ``fps`` times per simulated second, dropping frames while drawing
has left the simulation behind. The episode therefore plays at real time whatever the
drawing costs; a slow frame shows as a lower frame rate, never as slow motion.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class RealTimePacer:
    """Decides, step by step, whether to draw, and sleeps to keep real time.

    Args:
        fps: The most frames per simulated second.
        clock: Wall clock in seconds (``time.perf_counter``; tests pass a fake one).
        sleep: Sleeps for a given number of seconds (``time.sleep``).
    """

    def __init__(self, fps: float, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep):
        if not (fps > 0):
            raise ValueError(f"fps = {fps!r}: must be > 0")
        self.period = 1.0 / float(fps)
        self.clock, self.sleep = clock, sleep
        self._wall0 = self._sim0 = self._next = 0.0
        self.drawn = self.dropped = 0

    def start(self, t_sim: float) -> None:
        """A new episode at simulated time ``t_sim``: its first frame is drawn now."""
        self._wall0, self._sim0 = self.clock(), float(t_sim)
        self._next = float(t_sim) + self.period
        self.drawn, self.dropped = 1, 0

    def lag(self, t_sim: float) -> float:
        """Wall time minus simulated time since :meth:`start`, s (> 0: behind)."""
        return (self.clock() - self._wall0) - (float(t_sim) - self._sim0)

    def due(self, t_sim: float, last: bool = False) -> bool:
        """Whether to draw the frame at simulated time ``t_sim``.

        Sleeps first while the simulation is ahead of the wall clock. ``last`` (the
        episode's final frame) is always drawn.
        """
        lag = self.lag(t_sim)
        if lag < 0.0:
            self.sleep(-lag)
            lag = 0.0
        if not last and t_sim + 1e-9 < self._next:
            return False
        while self._next <= t_sim + 1e-9:
            self._next += self.period
        if not last and lag > self.period:  # behind: skip drawing until caught up
            self.dropped += 1
            return False
        self.drawn += 1
        return True
