"""The interaction shape of a UAV: a sphere, or a vertical cylinder (paper, eqs. 22, 25).

One concept, used by the env (interaction flags and statistics), the flocking and ORCA
planners and the renderer. A *pair* interacts when the offset between the two centres
lies in the shape: ``|dp| < r_alpha`` for a sphere, horizontal distance below
``r_alpha`` and vertical distance below ``h_alpha / 2`` for a cylinder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np

from dwenv.validation import check_choice, check_positive

SHAPE_KINDS = ("sphere", "cylinder")


@dataclass(frozen=True)
class Shape:
    """Interaction region of a pair of UAVs.

    Attributes:
        kind: ``"sphere"`` (eq. 22) or ``"cylinder"`` (eq. 25).
        r_alpha: Interaction radius, m (paper: 0.45 or 0.50).
        h_alpha: Interaction height of the cylinder, m (paper: h_alpha / 2 = 0.6);
            ignored by the sphere.
    """

    kind: Literal["sphere", "cylinder"] = "sphere"
    r_alpha: float = 0.45
    h_alpha: float = 1.2

    def __post_init__(self) -> None:
        check_choice("Shape", "kind", self.kind, SHAPE_KINDS)
        for name in ("r_alpha", "h_alpha"):
            check_positive("Shape", name, getattr(self, name))

    @property
    def half_height(self) -> float:
        """Vertical reach of the region from a UAV's centre, m."""
        return self.h_alpha / 2.0 if self.kind == "cylinder" else self.r_alpha

    def contains(self, offset: np.ndarray) -> np.ndarray:
        """Whether each offset ``(..., 3)`` between two centres lies inside the region.

        The centre itself (a zero offset, a UAV and itself) is not inside: eqs. 22 and 25
        act on ``0 < distance``.
        """
        offset = np.asarray(offset, dtype=np.float64)
        horiz = np.hypot(offset[..., 0], offset[..., 1])
        if self.kind == "sphere":
            dist = np.sqrt(horiz**2 + offset[..., 2] ** 2)
            return (dist > 0.0) & (dist < self.r_alpha)
        return (horiz > 0.0) & (horiz < self.r_alpha) & (np.abs(offset[..., 2]) < self.half_height)

    def penetration(self, offset: np.ndarray) -> np.ndarray:
        """How deep each offset lies inside the region, as a fraction in [0, 1].

        0 on or outside the boundary; 1 at the centre. For the cylinder it is the smaller
        of the horizontal and the vertical depth, so it is 0 as soon as either eq. 25
        condition fails.
        """
        offset = np.ascontiguousarray(offset, dtype=np.float64)
        out = np.empty(offset.shape[:-1])
        _penetration_kernel(offset.reshape(-1, 3), self.kind == "sphere", self.r_alpha,
                            self.half_height, out.reshape(-1))
        return out


@numba.njit(cache=True, inline="always")
def penetration_of(sphere, r_alpha, half_height, ox, oy, oz):
    """:meth:`Shape.penetration` of one offset (``sphere``: the kind; ``half_height``:
    :attr:`Shape.half_height`), for compiled kernels."""
    horiz = math.hypot(ox, oy)
    if sphere:
        dist = math.sqrt(horiz * horiz + oz * oz)
        return min(max(1.0 - dist / r_alpha, 0.0), 1.0)
    h = min(max(1.0 - horiz / r_alpha, 0.0), 1.0)
    v = min(max(1.0 - abs(oz) / half_height, 0.0), 1.0)
    return min(h, v)


@numba.njit(cache=True)
def _penetration_kernel(offset, sphere, r_alpha, half_height, out):
    for i in range(offset.shape[0]):
        out[i] = penetration_of(sphere, r_alpha, half_height, offset[i, 0], offset[i, 1],
                                offset[i, 2])
