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
import numba.extending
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


def _per_uav(value, i, n):
    """``value`` (a number: every UAV's) or ``value[i % n]`` (an ``(n,)`` array: one a UAV
    of each scene of n, row i being UAV ``i % n``); compiled per type, so the float case
    costs nothing over a plain float (:func:`_per_uav_impl`)."""
    return value if np.ndim(value) == 0 else value[i % n]


@numba.extending.overload(_per_uav, inline="always")
def _per_uav_impl(value, i, n):
    if isinstance(value, numba.types.Number):
        return lambda value, i, n: value
    return lambda value, i, n: value[i % n]


# The step's kernels take each UAV-dependent constant as a float (a homogeneous fleet)
# or as an (n,) array (a mixed one: fleet_dynamics), through _per_uav.


@numba.njit(cache=True)
def _command_kernel(acc, g, tan_tilt, n, want, axis):
    """:func:`limit_tilt` into ``want (M, 3)``, and the setpoint's axis (``want`` with its
    vertical part at least 1e-12: level when no upward thrust is wanted) into ``axis``."""
    for i in range(acc.shape[0]):
        wx, wy, wz = _tilt_limited(acc[i, 0], acc[i, 1], acc[i, 2], g,
                                   _per_uav(tan_tilt, i, n))
        want[i, 0] = axis[i, 0] = wx
        want[i, 1] = axis[i, 1] = wy
        want[i, 2] = wz
        axis[i, 2] = max(wz, 1e-12)


@numba.njit(cache=True)
def _thrust_substep(want, rot, t_min, t_max, n, thrust):
    for i in range(want.shape[0]):
        thrust[i] = _thrust(rot, i, want[i, 0], want[i, 1], want[i, 2], t_min,
                            _per_uav(t_max, i, n))


@numba.njit(cache=True)
def _integrate_kernel(pos, vel, att, rate, thrust, rot, dw_lin, dw_ang, setpoint, g, h, w2,
                      damp, n, point, acc):
    """One semi-implicit Euler substep in place: ``acc = T/m R e3 + a_dw - g e3``, then
    velocity, position, and (unless ``point``) the attitude oscillator (``w2`` and ``damp``
    per UAV where arrays)."""
    for i in range(pos.shape[0]):
        for a in range(3):
            acc[i, a] = thrust[i] * rot[i, a, 2] + dw_lin[i, a]  # eq. 1 per unit mass, + a_dw
        acc[i, 2] -= g
        for a in range(3):
            vel[i, a] = vel[i, a] + acc[i, a] * h
            pos[i, a] = pos[i, a] + vel[i, a] * h
        if point:
            continue
        w2_i, damp_i = _per_uav(w2, i, n), _per_uav(damp, i, n)
        for a in range(2):
            att_acc = w2_i * (setpoint[i, a] - att[i, a]) - damp_i * rate[i, a] + dw_ang[i, a]
            rate[i, a] = rate[i, a] + att_acc * h
            att[i, a] = att[i, a] + rate[i, a] * h


def vehicle_dynamics(quad: QuadrotorParams, vehicle) -> QuadrotorParams:
    """The dynamics one UAV of a mixed fleet flies: its vehicle profile's tilt limit,
    thrust-to-weight ratio and attitude response, with ``quad``'s fleet-wide fields
    (``g``, ``thrust_min_ratio``, ``dynamics``)."""
    return QuadrotorParams.for_vehicle(vehicle, g=quad.g, thrust_min_ratio=quad.thrust_min_ratio,
                                       dynamics=quad.dynamics)


def _dynamics_constants(quad: QuadrotorParams) -> dict[str, float]:
    """The UAV-dependent constants of :func:`step` for one vehicle's dynamics."""
    return {"tan_tilt": _tan(quad.tilt_max), "t_max": float(quad.thrust_max),
            "w2": float(quad.att_omega**2), "damp": float(2.0 * quad.att_zeta * quad.att_omega)}


@functools.lru_cache(maxsize=64)
def fleet_dynamics(quad: QuadrotorParams, n_uav: int, vehicles: tuple
                   ) -> dict[str, np.ndarray]:
    """The UAV-dependent constants of :func:`step` for a mixed fleet, ``(n_uav,)`` each
    (read-only): ``tan_tilt``, ``t_max`` (largest T/m), ``w2`` and ``damp`` (the
    attitude oscillator's ``att_omega^2`` and ``2 att_zeta att_omega``), one profile per
    UAV (:func:`vehicle_dynamics`). Each entry is the very float a homogeneous step of
    that vehicle uses, so a fleet of one vehicle flies bit for bit as that vehicle."""
    if len(vehicles) != n_uav:
        raise ValueError(f"vehicles has {len(vehicles)} entries: expected one per UAV "
                         f"({n_uav})")
    per = [_dynamics_constants(vehicle_dynamics(quad, v)) for v in dict.fromkeys(vehicles)]
    of = dict(zip(dict.fromkeys(vehicles), per, strict=True))
    out = {k: np.array([of[v][k] for v in vehicles], dtype=np.float64) for k in per[0]}
    for a in out.values():
        a.setflags(write=False)
    return out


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


@functools.lru_cache(maxsize=64)
def _check_fleet_steps(quad: QuadrotorParams, vehicles: tuple, dt: float, substeps: int):
    """:func:`check_attitude_step` for every vehicle of a fleet (once per fleet and step)."""
    for v in dict.fromkeys(vehicles):
        check_attitude_step(vehicle_dynamics(quad, v), dt, substeps,
                            owner=f"step (vehicle {getattr(v, 'name', v)!r})")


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
        vehicles: One vehicle profile (name or :class:`~dwenv.physics.vehicles.Vehicle`)
            per UAV for a mixed fleet: each UAV flies its profile's tilt limit,
            thrust-to-weight ratio and attitude response (:func:`vehicle_dynamics`;
            ``quad`` gives ``g``, ``thrust_min_ratio`` and ``dynamics``), and the downwash
            takes each one's size, mass and jet constants
            (:func:`~dwenv.physics.downwash_effect`). ``None``: every UAV flies ``quad``.
        substeps: Physics substeps per control step (each ``dt / substeps`` long).

    Raises:
        ValueError: when ``att_omega * dt / substeps`` exceeds
            :func:`attitude_step_bound` (the attitude integrator would diverge).

    Returns:
        The new state and a :class:`StepInfo` of the last substep.
    """
    point = quad.dynamics == "point"
    if vehicles is not None and not isinstance(vehicles, tuple):
        vehicles = tuple(vehicles)
    acc_cmd = np.asarray(acc_cmd, dtype=np.float64)
    if acc_cmd.shape != state.pos.shape:
        raise ValueError(f"acc_cmd has shape {acc_cmd.shape}: expected {state.pos.shape}")
    lead = state.pos.shape[:-1]
    m = math.prod(lead)
    n = lead[-1]
    if not point:
        if vehicles is None:
            check_attitude_step(quad, dt, substeps)
        else:
            _check_fleet_steps(quad, vehicles, dt, substeps)
    # floats for one vehicle, arrays for a fleet (the kernels compile once for each)
    own = _dynamics_constants(quad) if vehicles is None else fleet_dynamics(quad, n, vehicles)
    want = np.empty((m, 3))
    axis = np.empty((m, 3))
    _command_kernel(np.ascontiguousarray(acc_cmd).reshape(m, 3), quad.g, own["tan_tilt"], n,
                    want, axis)
    setpoint = attitude_from_axis(axis)
    h = dt / substeps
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
        _thrust_substep(want, rot, quad.thrust_min, own["t_max"], n, thrust)
        if downwash is None:
            if zeros_lin is None:
                zeros_lin, zeros_ang = np.zeros((m, 3)), np.zeros((m, 2))
            dw_lin, dw_ang = zeros_lin, zeros_ang
        else:
            dw_lin, dw_ang = downwash_effect(pos.reshape(lead + (3,)), rot.reshape(lead + (3, 3)),
                                             thrust.reshape(lead), downwash, vehicles)
            dw_lin, dw_ang = dw_lin.reshape(m, 3), dw_ang.reshape(m, 2)
        _integrate_kernel(pos, vel, att, rate, thrust, rot, dw_lin, dw_ang, setpoint, quad.g,
                          h, own["w2"], own["damp"], n, point, acc)
    new_state = UAVState(pos=pos.reshape(lead + (3,)), vel=vel.reshape(lead + (3,)),
                         att=att.reshape(lead + (2,)), att_rate=rate.reshape(lead + (2,)))
    info = StepInfo(thrust=thrust.reshape(lead), att_setpoint=setpoint.reshape(lead + (2,)),
                    acc=acc.reshape(lead + (3,)), dw_lin=dw_lin.reshape(lead + (3,)),
                    dw_ang=dw_ang.reshape(lead + (2,)))
    return new_state, info
