"""The "simple UAV dynamics": a commanded acceleration flown through thrust and attitude.

Every planner (flocking, ORCA, a learned policy) gives a desired world-frame
acceleration per UAV; :func:`step` turns it into collective thrust (eq. 2) and a
roll/pitch setpoint under the tilt limit, lets the attitude follow that setpoint as a
second-order system disturbed by the downwash torque, and integrates translation
``a = (T/m) R e3 - g e3 + a_dw`` with semi-implicit Euler. All arrays carry leading
batch dimensions ``(..., N, ...)``; a single scene is batch ``(1, N)``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from dwenv.physics.downwash import downwash_effect
from dwenv.physics.params import DownwashParams, QuadrotorParams
from dwenv.physics.rotation import attitude_from_axis, rotation_matrix


@dataclass(frozen=True)
class UAVState:
    """Kinematic state of every UAV. Yaw is fixed at zero (paper, section II)."""

    pos: np.ndarray  # (..., N, 3) position, ENU world frame, m
    vel: np.ndarray  # (..., N, 3) velocity, world frame, m/s
    att: np.ndarray  # (..., N, 2) roll (paper: psi), pitch (theta), rad
    att_rate: np.ndarray  # (..., N, 2) roll and pitch rates, rad/s

    @classmethod
    def at_rest(cls, pos) -> UAVState:
        """UAVs hovering level and still at ``pos`` (``(..., N, 3)``)."""
        pos = np.array(pos, dtype=np.float64)
        lead = pos.shape[:-1]
        return cls(pos=pos, vel=np.zeros_like(pos), att=np.zeros(lead + (2,)),
                   att_rate=np.zeros(lead + (2,)))

    @functools.cached_property
    def rot(self) -> np.ndarray:
        """``(..., N, 3, 3)`` body->world rotations, computed once per state (the state's
        arrays are never changed in place)."""
        return rotation_matrix(self.att)


@dataclass(frozen=True)
class StepInfo:
    """What happened during one control step (values of its last physics substep)."""

    thrust: np.ndarray  # (..., N) collective thrust per mass T/m actually produced, m/s^2
    att_setpoint: np.ndarray  # (..., N, 2) commanded roll/pitch after the tilt limit, rad
    acc: np.ndarray  # (..., N, 3) total world-frame acceleration, m/s^2
    dw_lin: np.ndarray  # (..., N, 3) downwash linear acceleration, m/s^2
    dw_ang: np.ndarray  # (..., N, 2) downwash roll/pitch angular acceleration, rad/s^2


def limit_tilt(acc_cmd: np.ndarray, quad: QuadrotorParams) -> np.ndarray:
    """Desired specific thrust vector ``a_cmd + g e3`` with its tilt limited.

    Altitude has priority: the vertical part is kept and the horizontal part is scaled
    down until the vector is within ``tilt_max`` of vertical. A vector that asks for
    less than zero vertical thrust keeps no horizontal part (the UAV stays level).

    Args:
        acc_cmd: ``(..., 3)`` desired world-frame acceleration, m/s^2.

    Returns:
        ``(..., 3)`` the limited specific thrust vector, m/s^2.
    """
    want = np.array(acc_cmd, dtype=np.float64)
    want[..., 2] += quad.g
    vertical = want[..., 2]
    horizontal = np.hypot(want[..., 0], want[..., 1])
    allowed = np.maximum(vertical, 0.0) * np.tan(quad.tilt_max)
    scale = np.where(horizontal > allowed, allowed / np.maximum(horizontal, 1e-300), 1.0)
    want[..., 0] *= scale
    want[..., 1] *= scale
    return want


def collective_thrust(want: np.ndarray, rot: np.ndarray, quad: QuadrotorParams) -> np.ndarray:
    """Eq. 2 per unit mass, ``T/m = e3^T R_BI (a + g e3)``, clipped to the thrust bounds.

    Args:
        want: ``(..., 3)`` desired specific thrust vector (from :func:`limit_tilt`).
        rot: ``(..., 3, 3)`` current body->world rotation.
    """
    axis = rot[..., :, 2]  # R_IB e3, the thrust axis in world
    t = np.einsum("...k,...k->...", axis, want)  # eq. 2
    return np.clip(t, quad.thrust_min, quad.thrust_max)


def attitude_step_bound(zeta: float) -> float:
    """Largest ``att_omega * h`` (``h`` the physics substep) that :func:`step` accepts.

    The attitude is a damped oscillator ``x'' = -w^2 x - 2 zeta w x'`` integrated by
    semi-implicit Euler; its update matrix has determinant ``1 - 2 zeta u`` and trace
    ``2 - 2 zeta u - u^2`` (``u = w h``), so it is stable for
    ``u < 2 (sqrt(zeta^2 + 1) - zeta)`` (0.96 at zeta = 0.8). Half of that is accepted:
    at the limit itself the discrete attitude no longer decays. The default (10 rad/s,
    dt = 0.01 s) is u = 0.1; ``att_omega = 200`` at dt = 0.01 s needs 5 substeps.
    """
    return math.sqrt(zeta * zeta + 1.0) - zeta


def check_attitude_step(quad: QuadrotorParams, dt: float, substeps: int, owner: str = "step"):
    """Refuse an attitude response the physics step cannot follow (:func:`attitude_step_bound`)."""
    u = quad.att_omega * dt / substeps
    bound = attitude_step_bound(quad.att_zeta)
    if u > bound:
        need = math.ceil(quad.att_omega * dt / bound)
        raise ValueError(
            f"{owner}: att_omega * dt / substeps = {quad.att_omega!r} * {dt!r} / {substeps} = "
            f"{u:.3g} exceeds the stability bound {bound:.3g} of the attitude integrator "
            f"(sqrt(zeta^2 + 1) - zeta at att_zeta = {quad.att_zeta!r}); use substeps >= {need} "
            "or a smaller dt")


def step(state: UAVState, acc_cmd, dt: float, quad: QuadrotorParams,
         downwash: DownwashParams | None, substeps: int = 1,
         vehicles=None) -> tuple[UAVState, StepInfo]:
    """Advance every UAV by one control step of ``dt`` seconds.

    ``quad.dynamics == "point"`` flies the paper's eq. 19 instead: a double integrator
    whose acceleration is the tilt-limited command (thrust bounds included), the thrust
    axis (and so the jet) pointing along it at once, the downwash torque ignored.

    Args:
        state: Current state, arrays ``(..., N, ·)``.
        acc_cmd: ``(..., N, 3)`` desired world-frame acceleration, held over the step.
        dt: Control step, s.
        quad: Dynamics parameters.
        downwash: Downwash model, or ``None`` to fly without downwash.
        vehicles: One vehicle profile per UAV for a mixed fleet (passed to
            :func:`~dwenv.physics.downwash_effect`); ``None``: homogeneous.
        substeps: Physics substeps per control step (each ``dt / substeps`` long).

    Raises:
        ValueError: when ``att_omega * dt / substeps`` exceeds
            :func:`attitude_step_bound` (the attitude integrator would diverge).

    Returns:
        The new state and a :class:`StepInfo` of the last substep.
    """
    point = quad.dynamics == "point"
    if not point:
        check_attitude_step(quad, dt, substeps)
    acc_cmd = np.asarray(acc_cmd, dtype=np.float64)
    if acc_cmd.shape != state.pos.shape:
        raise ValueError(f"acc_cmd has shape {acc_cmd.shape}: expected {state.pos.shape}")
    want = limit_tilt(acc_cmd, quad)
    axis = want.copy()
    axis[..., 2] = np.maximum(axis[..., 2], 1e-12)  # level when no upward thrust is wanted
    setpoint = attitude_from_axis(axis)
    h = dt / substeps
    w2 = quad.att_omega**2
    damp = 2.0 * quad.att_zeta * quad.att_omega
    pos, vel, att, rate = state.pos, state.vel, state.att, state.att_rate
    if point:  # eq. 19's point mass: the attitude is the setpoint at once, nothing lags
        att, rate = setpoint, np.zeros_like(setpoint)
    for k in range(substeps):
        # the state's own rotation first (computed once, e.g. for the env's jet test)
        rot = state.rot if k == 0 and not point else rotation_matrix(att)
        thrust = collective_thrust(want, rot, quad)
        if downwash is None:
            dw_lin = np.zeros_like(pos)
            dw_ang = np.zeros_like(att)
        else:
            dw_lin, dw_ang = downwash_effect(pos, rot, thrust, downwash, vehicles)
        acc = thrust[..., None] * rot[..., :, 2] + dw_lin  # eq. 1 per unit mass, + a_dw
        acc[..., 2] -= quad.g
        vel = vel + acc * h
        pos = pos + vel * h
        if point:
            continue  # a point has no attitude for the downwash torque to turn
        att_acc = w2 * (setpoint - att) - damp * rate + dw_ang
        rate = rate + att_acc * h
        att = att + rate * h
    new_state = UAVState(pos=pos, vel=vel, att=att, att_rate=rate)
    info = StepInfo(thrust=thrust, att_setpoint=setpoint, acc=acc, dw_lin=dw_lin,
                    dw_ang=dw_ang)
    return new_state, info
