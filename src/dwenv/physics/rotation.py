"""Attitude <-> rotation for zero-yaw UAVs in the ENU frame.

The paper keeps yaw at zero (section II). With roll ``phi`` (the paper writes psi)
about x and pitch ``theta`` about y, body->world is ``R_IB = R_y(theta) @ R_x(phi)``,
so the thrust axis ``R_IB e3 = [sin(theta) cos(phi), -sin(phi), cos(theta) cos(phi)]``.
Positive pitch tilts thrust toward +x, positive roll toward -y.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def _rotation_kernel(att, rot):
    for i in range(att.shape[0]):
        cp, sp = math.cos(att[i, 0]), math.sin(att[i, 0])
        ct, st = math.cos(att[i, 1]), math.sin(att[i, 1])
        rot[i, 0, 0] = ct
        rot[i, 0, 1] = st * sp
        rot[i, 0, 2] = st * cp
        rot[i, 1, 0] = 0.0
        rot[i, 1, 1] = cp
        rot[i, 1, 2] = -sp
        rot[i, 2, 0] = -st
        rot[i, 2, 1] = ct * sp
        rot[i, 2, 2] = ct * cp


def rotation_matrix(att: np.ndarray) -> np.ndarray:
    """Body->world rotation ``R_IB`` from roll/pitch.

    Args:
        att: ``(..., 2)`` roll and pitch in rad.

    Returns:
        ``(..., 3, 3)`` rotation matrices.
    """
    att = np.ascontiguousarray(att, dtype=np.float64)
    rot = np.empty(att.shape[:-1] + (3, 3), dtype=np.float64)
    _rotation_kernel(att.reshape(-1, 2), rot.reshape(-1, 3, 3))
    return rot


def attitude_from_axis(axis: np.ndarray) -> np.ndarray:
    """Roll/pitch whose thrust axis ``R_IB e3`` points along ``axis``.

    Args:
        axis: ``(..., 3)`` non-zero vectors with a non-negative z component.

    Returns:
        ``(..., 2)`` roll and pitch in rad.
    """
    axis = np.ascontiguousarray(axis, dtype=np.float64)
    parts = np.empty((4,) + axis.shape[:-1])
    _axis_parts_kernel(axis.reshape(-1, 3), parts.reshape(4, -1))
    neg_ny, horiz, nx, nz = parts
    att = np.empty(axis.shape[:-1] + (2,), dtype=np.float64)
    att[..., 0] = np.arctan2(neg_ny, horiz)
    att[..., 1] = np.arctan2(nx, nz)
    return att


@numba.njit(cache=True)
def _axis_parts_kernel(axis, parts):
    """``(-ny, hypot(nx, nz), nx, nz)`` as contiguous rows, for numpy's ``arctan2`` (whose
    values the attitude is defined by; ``math.hypot`` gives numpy's bits)."""
    for i in range(axis.shape[0]):
        parts[0, i] = -axis[i, 1]
        parts[1, i] = math.hypot(axis[i, 0], axis[i, 2])
        parts[2, i] = axis[i, 0]
        parts[3, i] = axis[i, 2]


def tilt_angle(att: np.ndarray) -> np.ndarray:
    """Angle between the thrust axis and the vertical, rad: ``acos(cos(phi) cos(theta))``."""
    c = np.cos(att[..., 0]) * np.cos(att[..., 1])
    return np.arccos(np.clip(c, -1.0, 1.0))
