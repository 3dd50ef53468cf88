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

import numba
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


@numba.njit(cache=True, inline="always")
def _tilt_limited(ax, ay, az, g, tan_tilt):
    """One UAV's :func:`limit_tilt`: ``(ax, ay, az + g)`` with its horizontal part scaled
    to the tilt limit (the same operations as the numpy form, so the same bits)."""
    vz = az + g
    horizontal = math.hypot(ax, ay)
    allowed = (vz if vz > 0.0 else 0.0) * tan_tilt
    if horizontal > allowed:
        scale = allowed / max(horizontal, 1e-300)
        ax *= scale
        ay *= scale
    return ax, ay, vz


@numba.njit(cache=True)
def _limit_tilt_kernel(acc, g, tan_tilt, out):
    for i in range(acc.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _tilt_limited(acc[i, 0], acc[i, 1], acc[i, 2], g,
                                                        tan_tilt)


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
    acc = np.ascontiguousarray(acc_cmd, dtype=np.float64)
    out = np.empty(acc.shape)
    _limit_tilt_kernel(acc.reshape(-1, 3), quad.g, _tan(quad.tilt_max), out.reshape(-1, 3))
    return out


@functools.lru_cache(maxsize=16)
def _tan(angle: float) -> float:
    return float(np.tan(angle))


@numba.njit(cache=True, inline="always")
def _thrust(rot, i, wx, wy, wz, t_min, t_max):
    """Eq. 2 per unit mass for UAV ``i`` of ``rot (M, 3, 3)``, clipped to the bounds."""
    t = rot[i, 0, 2] * wx + rot[i, 1, 2] * wy + rot[i, 2, 2] * wz  # eq. 2
    return min(max(t, t_min), t_max)


@numba.njit(cache=True)
def _thrust_kernel(want, rot, t_min, t_max, out):
    for i in range(want.shape[0]):
        out[i] = _thrust(rot, i, want[i, 0], want[i, 1], want[i, 2], t_min, t_max)


def collective_thrust(want: np.ndarray, rot: np.ndarray, quad: QuadrotorParams) -> np.ndarray:
    """Eq. 2 per unit mass, ``T/m = e3^T R_BI (a + g e3)``, clipped to the thrust bounds.

    Args:
        want: ``(..., 3)`` desired specific thrust vector (from :func:`limit_tilt`).
        rot: ``(..., 3, 3)`` current body->world rotation.
    """
    want = np.ascontiguousarray(want, dtype=np.float64)
    rot = np.ascontiguousarray(np.broadcast_to(rot, want.shape[:-1] + (3, 3)),
                               dtype=np.float64)
    out = np.empty(want.shape[:-1])
    _thrust_kernel(want.reshape(-1, 3), rot.reshape(-1, 3, 3), quad.thrust_min,
                   quad.thrust_max, out.reshape(-1))
    return out


@numba.njit(cache=True)
def _command_kernel(acc, g, tan_tilt, want, axis):
    """:func:`limit_tilt` into ``want (M, 3)``, and the setpoint's axis (``want`` with its
    vertical part at least 1e-12: level when no upward thrust is wanted) into ``axis``."""
    for i in range(acc.shape[0]):
        wx, wy, wz = _tilt_limited(acc[i, 0], acc[i, 1], acc[i, 2], g, tan_tilt)
        want[i, 0] = axis[i, 0] = wx
        want[i, 1] = axis[i, 1] = wy
        want[i, 2] = wz
        axis[i, 2] = max(wz, 1e-12)


@numba.njit(cache=True)
def _thrust_substep(want, rot, t_min, t_max, thrust):
    for i in range(want.shape[0]):
        thrust[i] = _thrust(rot, i, want[i, 0], want[i, 1], want[i, 2], t_min, t_max)


@numba.njit(cache=True)
def _integrate_kernel(pos, vel, att, rate, thrust, rot, dw_lin, dw_ang, setpoint, g, h, w2,
                      damp, point, acc):
    """One semi-implicit Euler substep in place: ``acc = T/m R e3 + a_dw - g e3``, then
    velocity, position, and (unless ``point``) the attitude oscillator."""
    for i in range(pos.shape[0]):
        for a in range(3):
            acc[i, a] = thrust[i] * rot[i, a, 2] + dw_lin[i, a]  # eq. 1 per unit mass, + a_dw
        acc[i, 2] -= g
        for a in range(3):
            vel[i, a] = vel[i, a] + acc[i, a] * h
            pos[i, a] = pos[i, a] + vel[i, a] * h
        if point:
            continue
        for a in range(2):
            att_acc = w2 * (setpoint[i, a] - att[i, a]) - damp * rate[i, a] + dw_ang[i, a]
            rate[i, a] = rate[i, a] + att_acc * h
            att[i, a] = att[i, a] + rate[i, a] * h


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
    lead = state.pos.shape[:-1]
    m = math.prod(lead)
    want = np.empty((m, 3))
    axis = np.empty((m, 3))
    _command_kernel(np.ascontiguousarray(acc_cmd).reshape(m, 3), quad.g, _tan(quad.tilt_max),
                    want, axis)
    setpoint = attitude_from_axis(axis)
    h = dt / substeps
    w2 = quad.att_omega**2
    damp = 2.0 * quad.att_zeta * quad.att_omega
    # flat (M, ...) copies, integrated in place
    pos = np.array(state.pos, dtype=np.float64).reshape(m, 3)
    vel = np.array(state.vel, dtype=np.float64).reshape(m, 3)
    if point:  # eq. 19's point mass: the attitude is the setpoint at once, nothing lags
        att, rate = setpoint.copy(), np.zeros_like(setpoint)
    else:
        att = np.array(state.att, dtype=np.float64).reshape(m, 2)
        rate = np.array(state.att_rate, dtype=np.float64).reshape(m, 2)
    acc = np.empty((m, 3))
    zeros_lin = zeros_ang = None
    for k in range(substeps):
        # the state's own rotation first (computed once, e.g. for the env's jet test)
        rot = state.rot.reshape(m, 3, 3) if k == 0 and not point else rotation_matrix(att)
        thrust = np.empty(m)
        _thrust_substep(want, rot, quad.thrust_min, quad.thrust_max, thrust)
        if downwash is None:
            if zeros_lin is None:
                zeros_lin, zeros_ang = np.zeros((m, 3)), np.zeros((m, 2))
            dw_lin, dw_ang = zeros_lin, zeros_ang
        else:
            dw_lin, dw_ang = downwash_effect(pos.reshape(lead + (3,)), rot.reshape(lead + (3, 3)),
                                             thrust.reshape(lead), downwash, vehicles)
            dw_lin, dw_ang = dw_lin.reshape(m, 3), dw_ang.reshape(m, 2)
        _integrate_kernel(pos, vel, att, rate, thrust, rot, dw_lin, dw_ang, setpoint, quad.g,
                          h, w2, damp, point, acc)
    new_state = UAVState(pos=pos.reshape(lead + (3,)), vel=vel.reshape(lead + (3,)),
                         att=att.reshape(lead + (2,)), att_rate=rate.reshape(lead + (2,)))
    info = StepInfo(thrust=thrust.reshape(lead), att_setpoint=setpoint.reshape(lead + (2,)),
                    acc=acc.reshape(lead + (3,)), dw_lin=dw_lin.reshape(lead + (3,)),
                    dw_ang=dw_ang.reshape(lead + (2,)))
    return new_state, info
