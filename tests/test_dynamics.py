"""Quadrotor dynamics: thrust (eq. 2), tilt limit, attitude response, integration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dwenv.physics import (
    DownwashParams,
    QuadrotorParams,
    UAVState,
    attitude_from_axis,
    collective_thrust,
    limit_tilt,
    rotation_matrix,
    step,
    tilt_angle,
)

Q = QuadrotorParams()


def test_rotation_is_orthonormal_and_axis_roundtrips():
    rng = np.random.default_rng(0)
    att = rng.uniform(-1.2, 1.2, size=(50, 2))
    rot = rotation_matrix(att)
    eye = np.broadcast_to(np.eye(3), rot.shape)
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rot), 1.0)
    np.testing.assert_allclose(attitude_from_axis(rot[..., :, 2]), att, atol=1e-12)
    # positive pitch tilts thrust to +x, positive roll to -y
    r = rotation_matrix(np.array([[0.0, 0.2], [0.2, 0.0]]))
    assert r[0, 0, 2] > 0 and r[1, 1, 2] < 0
    np.testing.assert_allclose(tilt_angle(np.array([0.3, 0.0])), 0.3)


def test_hover_thrust_is_g_and_state_stays_put():
    state = UAVState.at_rest(np.array([[[0.0, 0.0, 1.0], [2.0, 0.0, 1.0]]]))
    for _ in range(100):
        state, info = step(state, np.zeros((1, 2, 3)), 0.01, Q, DownwashParams())
    np.testing.assert_allclose(info.thrust, Q.g)  # eq. 2 at hover: T/m = g
    np.testing.assert_allclose(state.pos, [[[0, 0, 1], [2, 0, 1]]], atol=1e-12)
    np.testing.assert_allclose(state.att, 0.0, atol=1e-15)


def test_tilt_limit_keeps_vertical_part():
    want = limit_tilt(np.array([14.0, 0.0, 0.0]), Q)
    assert want[2] == pytest.approx(Q.g)
    assert math.atan2(want[0], want[2]) == pytest.approx(Q.tilt_max)
    small = limit_tilt(np.array([0.5, -0.3, 1.0]), Q)
    np.testing.assert_allclose(small, [0.5, -0.3, 1.0 + Q.g])
    # asking for more than free fall: level, no horizontal part, zero thrust
    down = limit_tilt(np.array([3.0, 0.0, -15.0]), Q)
    np.testing.assert_allclose(down[:2], 0.0)
    assert collective_thrust(down, np.eye(3), Q) == 0.0


def test_thrust_is_projection_on_current_axis_and_clipped():
    rot = rotation_matrix(np.array([0.0, 0.2]))
    want = np.array([1.0, 0.0, Q.g])
    assert collective_thrust(want, rot, Q) == pytest.approx(math.sin(0.2) + Q.g * math.cos(0.2))
    assert collective_thrust(np.array([0, 0, 100.0]), np.eye(3), Q) == Q.thrust_max


def test_commanded_horizontal_acceleration_is_reached():
    state = UAVState.at_rest(np.zeros((1, 1, 3)))
    cmd = np.array([[[1.5, -1.0, 0.0]]])
    for _ in range(300):
        state, info = step(state, cmd, 0.01, Q, None)
    np.testing.assert_allclose(info.acc, cmd, atol=1e-6)
    # and a command beyond the tilt limit gives g tan(tilt_max) horizontally, altitude held
    state = UAVState.at_rest(np.zeros((1, 1, 3)))
    for _ in range(300):
        state, info = step(state, np.array([[[20.0, 0.0, 0.0]]]), 0.01, Q, None)
    np.testing.assert_allclose(info.acc[0, 0], [Q.g * math.tan(Q.tilt_max), 0, 0], atol=1e-6)


def test_attitude_is_second_order_with_given_frequency():
    # Step response of the attitude: the time to peak of an underdamped second-order
    # system is pi / (omega sqrt(1 - zeta^2)).
    q = QuadrotorParams(att_omega=10.0, att_zeta=0.3)
    state = UAVState.at_rest(np.zeros((1, 1, 3)))
    pitch = []
    for _ in range(600):
        state, _ = step(state, np.array([[[1.0, 0.0, 0.0]]]), 0.001, q, None)
        pitch.append(state.att[0, 0, 1])
    t_peak = (int(np.argmax(pitch)) + 1) * 0.001
    assert t_peak == pytest.approx(math.pi / (10 * math.sqrt(1 - 0.09)), rel=0.02)


def test_substeps_converge_to_the_same_motion():
    start = UAVState.at_rest(np.array([[[0, 0, 1.0]]]))
    cmd = np.array([[[2.0, 1.0, 0.5]]])
    a, b = start, start
    for _ in range(100):
        a, _ = step(a, cmd, 0.01, Q, None, substeps=1)
        b, _ = step(b, cmd, 0.01, Q, None, substeps=10)
    np.testing.assert_allclose(a.pos, b.pos, atol=0.05)


def test_downwash_enters_the_translation():
    state = UAVState.at_rest(np.array([[[1, 1, 1.8], [1, 1, 1.5]]]))
    new, info = step(state, np.zeros((1, 2, 3)), 0.01, Q, DownwashParams.paper())
    expected = 25 * 1.28 * 0.15**2 / (2 * 0.09) * Q.g
    np.testing.assert_allclose(info.acc[0, 1], [0, 0, -expected], rtol=1e-12)
    assert new.vel[0, 1, 2] == pytest.approx(-expected * 0.01)


def test_step_rejects_wrong_command_shape():
    state = UAVState.at_rest(np.zeros((1, 2, 3)))
    with pytest.raises(ValueError, match=r"acc_cmd has shape \(1, 3, 3\): expected \(1, 2, 3\)"):
        step(state, np.zeros((1, 3, 3)), 0.01, Q, None)


def test_quadrotor_params_validation():
    with pytest.raises(ValueError, match="tilt_max = 2.0"):
        QuadrotorParams(tilt_max=2.0)
    with pytest.raises(ValueError, match="thrust_max_ratio = 0.9"):
        QuadrotorParams(thrust_max_ratio=0.9)
    with pytest.raises(ValueError, match="att_omega = 0"):
        QuadrotorParams(att_omega=0)
    assert Q.tilt_envelope == pytest.approx(math.pi / 3)


def test_many_steps_bit_for_bit_deterministic():
    rng = np.random.default_rng(11)
    pos = rng.uniform([0, 0, 0.5], [1, 1, 1.5], size=(4, 10, 3))

    def fly():
        s = UAVState.at_rest(pos)
        r = np.random.default_rng(5)
        for _ in range(200):
            s, _ = step(s, r.uniform(-4, 4, size=(4, 10, 3)), 0.01, Q, DownwashParams())
        return s

    a, b = fly(), fly()
    for name in ("pos", "vel", "att", "att_rate"):
        assert np.array_equal(getattr(a, name), getattr(b, name))


def test_unstable_attitude_step_is_refused():
    # att_omega 200 rad/s at dt 0.01 s: omega dt = 2, far past the bound 0.48 (zeta 0.8)
    from dwenv.config import EnvConfig
    from dwenv.physics.dynamics import attitude_step_bound

    assert attitude_step_bound(0.8) == pytest.approx(math.sqrt(1.64) - 0.8)
    fast = QuadrotorParams(att_omega=200.0)
    state = UAVState.at_rest(np.array([[[0.0, 0.0, 2.0]]]))
    cmd = np.array([[[3.0, 0.0, 1.0]]])  # forward and up
    with pytest.raises(ValueError, match=r"att_omega \* dt / substeps = 200.0 \* 0.01 / 1 = 2 "
                                         r"exceeds the stability bound 0.481.*substeps >= 5"):
        step(state, cmd, 0.01, fast, None)
    with pytest.raises(ValueError, match=r"EnvConfig: att_omega \* dt / substeps"):
        EnvConfig(quad=fast)
    assert EnvConfig(quad=fast, substeps=5).substeps == 5
    # with 5 substeps the same command is flown: no flip, the UAV climbs
    for _ in range(45):
        state, _ = step(state, cmd, 0.01, fast, None, substeps=5)
    assert np.abs(state.att).max() < fast.tilt_max + 0.05
    assert state.vel[0, 0, 2] > 0.0 and state.vel[0, 0, 0] > 0.5


def test_point_dynamics_is_eq19_with_the_tilt_limit():
    point = QuadrotorParams(dynamics="point")
    state = UAVState.at_rest(np.array([[[0.0, 0.0, 2.0], [1.0, 0.0, 2.0]]]))
    cmd = np.array([[[1.0, 0.5, 0.2], [8.0, 0.0, 0.0]]])
    new, info = step(state, cmd, 0.01, point, None)
    acc = (new.vel - state.vel) / 0.01
    np.testing.assert_allclose(acc[0, 0], cmd[0, 0], atol=1e-12)  # within limits: exact
    # beyond the tilt limit the horizontal part is cut to g tan(0.3), no lag at all
    np.testing.assert_allclose(acc[0, 1], [9.81 * math.tan(0.3), 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(new.att, info.att_setpoint)
    np.testing.assert_array_equal(new.att_rate, 0.0)
    # no attitude step bound applies to a point mass
    step(state, cmd, 0.01, QuadrotorParams(dynamics="point", att_omega=500.0), None)
    with pytest.raises(ValueError, match=r"dynamics = 'rigid'.*\('quadrotor', 'point'\)"):
        QuadrotorParams(dynamics="rigid")


def _numpy_step(state, acc_cmd, dt, quad, downwash, substeps):
    """The dynamics as numpy expressions (the form the compiled kernels replaced)."""
    from dwenv.physics import downwash_effect

    def rotation_matrix(att):
        cp, sp, ct, st = np.cos(att[..., 0]), np.sin(att[..., 0]), np.cos(att[..., 1]), np.sin(
            att[..., 1])
        zero = np.zeros_like(cp)
        return np.stack([np.stack([ct, st * sp, st * cp], -1), np.stack([zero, cp, -sp], -1),
                         np.stack([-st, ct * sp, ct * cp], -1)], -2)

    def attitude_from_axis(axis):
        nx, ny, nz = axis[..., 0], axis[..., 1], axis[..., 2]
        return np.stack([np.arctan2(-ny, np.hypot(nx, nz)), np.arctan2(nx, nz)], -1)

    want = np.array(acc_cmd, dtype=np.float64)
    want[..., 2] += quad.g
    horizontal = np.hypot(want[..., 0], want[..., 1])
    allowed = np.maximum(want[..., 2], 0.0) * np.tan(quad.tilt_max)
    scale = np.where(horizontal > allowed, allowed / np.maximum(horizontal, 1e-300), 1.0)
    want[..., 0] *= scale
    want[..., 1] *= scale
    axis = want.copy()
    axis[..., 2] = np.maximum(axis[..., 2], 1e-12)
    setpoint = attitude_from_axis(axis)
    h = dt / substeps
    pos, vel, att, rate = state.pos, state.vel, state.att, state.att_rate
    for _ in range(substeps):
        rot = rotation_matrix(att)
        t = (rot[..., 0, 2] * want[..., 0] + rot[..., 1, 2] * want[..., 1]
             + rot[..., 2, 2] * want[..., 2])
        thrust = np.clip(t, quad.thrust_min, quad.thrust_max)
        dw_lin, dw_ang = downwash_effect(pos, rot, thrust, downwash)
        acc = thrust[..., None] * rot[..., :, 2] + dw_lin
        acc[..., 2] -= quad.g
        vel = vel + acc * h
        pos = pos + vel * h
        att_acc = quad.att_omega**2 * (setpoint - att) - (
            2.0 * quad.att_zeta * quad.att_omega) * rate + dw_ang
        rate = rate + att_acc * h
        att = att + rate * h
    return pos, vel, att, rate, thrust, acc


@pytest.mark.parametrize("substeps", [1, 3])
def test_compiled_step_equals_the_numpy_formulas_bit_for_bit(substeps):
    from dwenv.physics import DownwashParams, UAVState, step

    rng = np.random.default_rng(11)
    pos = rng.uniform(0, 1.5, (4, 12, 3)) + [0, 0, 1]
    state = UAVState(pos=pos, vel=rng.normal(0, 1, pos.shape),
                     att=rng.normal(0, 0.2, (4, 12, 2)), att_rate=rng.normal(0, 1, (4, 12, 2)))
    quad = QuadrotorParams(thrust_min_ratio=0.2)
    dw = DownwashParams()
    cmd = rng.uniform(-15, 15, pos.shape)  # tilt and thrust limits both bind
    new, info = step(state, cmd, 0.01, quad, dw, substeps=substeps)
    ref = _numpy_step(state, cmd, 0.01, quad, dw, substeps)
    for got, want in zip((new.pos, new.vel, new.att, new.att_rate, info.thrust, info.acc), ref,
                         strict=True):
        np.testing.assert_array_equal(got, want)
    assert (np.abs(info.dw_lin) > 0).any()  # the downwash took part
