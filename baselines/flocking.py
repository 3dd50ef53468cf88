"""The flocking planner of Semnani et al. as the paper uses it (section III.A).

Batched over ``(B, N, 3)`` arrays: the navigational feedback (eq. 23), the repulsion
over a spherical (eqs. 21-22) or cylindrical (eqs. 24-25) interaction region, the
velocity rule (eq. 20) and the acceleration limiter (section III.C). The region is the
env's :class:`dwenv.shapes.Shape`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from dwenv.validation import check_choice, check_optional_positive, check_positive

FLOCKING_ORDERS = ("rule_then_limit", "limit_then_rule")


@dataclass(frozen=True)
class NavigationParams:
    """Gains and limits of the navigational feedback (paper, section IV).

    Attributes:
        c1: Position gain of eq. 23, 1/s^2 (paper: 7).
        c2: Velocity gain of eq. 23, 1/s (paper: 9).
        v_max: Speed above which eq. 20 stops accelerating further, m/s (paper: 1.5).
        a_max: Acceleration limiter on the resulting command, m/s^2, or ``None`` for
            none (the paper lists a_max = 5 for the flocking runs of section IV.B only).
    """

    c1: float = 7.0
    c2: float = 9.0
    v_max: float = 1.5
    a_max: float | None = None

    def __post_init__(self) -> None:
        for name in ("c1", "c2", "v_max"):
            check_positive("NavigationParams", name, getattr(self, name))
        check_optional_positive("NavigationParams", "a_max", self.a_max)


def navigational_feedback(pos, vel, goal, c1: float, c2: float) -> np.ndarray:
    """Eq. 23: ``f_gamma = -c1 (p - T) - c2 v``."""
    return -c1 * (np.asarray(pos) - np.asarray(goal)) - c2 * np.asarray(vel)


def velocity_rule(force, vel, v_max: float) -> np.ndarray:
    """Eq. 20: no force while the UAV is at or above ``v_max`` and the force speeds it up."""
    force = np.asarray(force, dtype=np.float64)
    vel = np.asarray(vel, dtype=np.float64)
    speeding_up = np.einsum("...k,...k->...", vel, force) > 0.0
    too_fast = np.linalg.norm(vel, axis=-1) >= v_max
    return np.where((speeding_up & too_fast)[..., None], 0.0, force)


def limit_acceleration(force, a_max: float | None) -> np.ndarray:
    """Scale each command down to a norm of at most ``a_max`` (section III.C's limiter)."""
    force = np.asarray(force, dtype=np.float64)
    if a_max is None:
        return force
    norm = np.linalg.norm(force, axis=-1, keepdims=True)
    return force * np.minimum(1.0, a_max / np.maximum(norm, 1e-300))


def navigation_command(pos, vel, goal, params: NavigationParams) -> np.ndarray:
    """Acceleration command of a UAV flying to its goal with no neighbour in range."""
    f = navigational_feedback(pos, vel, goal, params.c1, params.c2)
    f = velocity_rule(f, vel, params.v_max)
    return limit_acceleration(f, params.a_max)


class NavigationPolicy:
    """Every UAV flies eq. 23's navigational feedback alone (no avoidance).

    A :class:`dwenv.policy.Policy`; the flocking planner adds the repulsion of eqs.
    21-25 on top of it.
    """

    def __init__(self, params: NavigationParams | None = None):
        self.params = params or NavigationParams()

    def reset(self, config, state) -> None:
        pass

    def compact(self, keep) -> None:
        """No memory per episode: nothing to drop (see :class:`dwenv.policy.Policy`)."""

    def act(self, config, state) -> np.ndarray:
        from dwenv.policy import acceleration_to_action

        acc = navigation_command(state.uav.pos, state.uav.vel, state.goal, self.params)
        return acceleration_to_action(config, acc)


@dataclass(frozen=True)
class FlockingParams:
    """Parameters of the flocking planner (paper, section IV.B).

    Attributes:
        nav: Navigational feedback gains and the velocity rule's V_max.
        rho: Repulsion gradient of eqs. 22 and 25 (paper: 1000).
        a_max: Acceleration limiter on the total command, m/s^2 (paper: 5), or ``None``.
        lookahead: Horizon of the repulsion, s: each neighbour repels from the offset of
            closest approach within ``lookahead`` at the current relative velocity,
            instead of today's offset. 0 (default) is the paper's eqs. 21-25; a vehicle
            that needs T seconds to change its velocity wants ``lookahead = T``
            (``FlockingPolicy(rule="vehicle")``, docs/BASELINES.md).
        nav_limit: Limit on the navigational feedback alone before the repulsion is
            added, m/s^2, or ``None`` (default, the paper's). With ``a_max / 2`` (the
            vehicle rule) the repulsion, which reaches ``a_max / 2`` within
            ``sqrt(a_max / (2 rho))`` = 5 cm of the region's edge, always overrides the
            goal's pull; without it a goal 1.5 m away pulls at 10 m/s^2 and the
            repulsion wins only 10 cm inside the region, 5 cm from a collision.
        order: ``"rule_then_limit"`` (default): eq. 20's velocity rule on the raw force,
            then the limiter; ``"limit_then_rule"``: the limiter first. The paper states
            both steps but not their order (docs/BASELINES.md, "Flocking's failures").
    """

    nav: NavigationParams = field(default_factory=NavigationParams)
    rho: float = 1000.0
    a_max: float | None = 5.0
    lookahead: float = 0.0
    nav_limit: float | None = None
    order: str = "rule_then_limit"

    def __post_init__(self) -> None:
        check_positive("FlockingParams", "rho", self.rho)
        if not (isinstance(self.lookahead, (int, float)) and 0.0 <= self.lookahead < 1e3):
            raise ValueError(f"FlockingParams.lookahead = {self.lookahead!r}: must be a "
                             "number in [0, 1000) s")
        check_optional_positive("FlockingParams", "a_max", self.a_max)
        check_choice("FlockingParams", "order", self.order, FLOCKING_ORDERS)


def repulsion(pos: np.ndarray, shape, rho: float, vel: np.ndarray | None = None,
              lookahead: float = 0.0) -> np.ndarray:
    """Repulsive force ``f_R`` on every UAV, ``(B, N, 3)`` from ``(B, N, 3)`` positions.

    With ``lookahead > 0`` (and ``vel``) the offset ``dp`` is the one of closest approach
    within ``lookahead`` seconds at the current relative velocity; 0 is the paper's.

    Sphere (eqs. 21-22): ``sum_j -rho (|dp| - r_alpha)^2 dp / |dp|`` over neighbours with
    ``0 < |dp| < r_alpha``. Cylinder (eqs. 24-25): the horizontal components use the
    horizontal distance against ``r_alpha``, the vertical one ``|dp_z|`` against
    ``h_alpha / 2``, each scaled by ``dp / |dp|``, over neighbours inside the cylinder.
    ``dp = p_j - p_i``; the force pushes UAV i away from j.
    """
    dp = pos[:, None, :, :] - pos[:, :, None, :]  # [b, i, j] = p_j - p_i
    if lookahead > 0.0 and vel is not None:
        dv = vel[:, None, :, :] - vel[:, :, None, :]
        dv2 = np.einsum("bijk,bijk->bij", dv, dv)
        t = np.clip(-np.einsum("bijk,bijk->bij", dp, dv) / np.where(dv2 > 0, dv2, 1.0),
                    0.0, lookahead)
        dp = dp + dv * t[..., None]
    inside = shape.contains(dp)  # excludes i == j (zero offset)
    norm = np.sqrt(np.einsum("bijk,bijk->bij", dp, dp))
    unit = dp / np.where(norm > 0, norm, 1.0)[..., None]
    if shape.kind == "sphere":
        mag = -rho * (norm - shape.r_alpha) ** 2  # eq. 22
        f = mag[..., None] * unit  # eq. 21
    else:
        horiz = np.hypot(dp[..., 0], dp[..., 1])
        mag_h = -rho * (horiz - shape.r_alpha) ** 2  # eq. 25, x and y rows
        mag_v = -rho * (np.abs(dp[..., 2]) - shape.half_height) ** 2  # eq. 25, z row
        f = np.concatenate([mag_h[..., None] * unit[..., :2], mag_v[..., None] * unit[..., 2:]],
                           axis=-1)
    return np.where(inside[..., None], f, 0.0).sum(axis=2)  # eq. 24


def flocking_command(pos, vel, goal, shape, params: FlockingParams) -> np.ndarray:
    """Eqs. 20-25 with the limiter: ``(B, N, 3)`` commanded acceleration."""
    nav = limit_acceleration(navigational_feedback(pos, vel, goal, params.nav.c1,
                                                   params.nav.c2), params.nav_limit)
    f = repulsion(pos, shape, params.rho, vel, params.lookahead) + nav
    if params.order == "limit_then_rule":
        return velocity_rule(limit_acceleration(f, params.a_max), vel, params.nav.v_max)
    f = velocity_rule(f, vel, params.nav.v_max)  # eq. 20
    return limit_acceleration(f, params.a_max)


class FlockingPolicy:
    """The paper's flocking planner as a :class:`dwenv.policy.Policy`.

    The interaction shape, V_max and a_max come from the env config unless ``params``
    are given, so the planner and the env always agree on the region. ``rule="vehicle"``
    (default) repels over the vehicle's response time (``EnvConfig.response_time``) and
    keeps half of ``a_max`` for the repulsion (``nav_limit``); ``rule="paper"`` is eqs.
    20-25 as written (Table 1).
    """

    def __init__(self, params: FlockingParams | None = None, order: str = "rule_then_limit",
                 rule: str = "vehicle", overrides: dict | None = None):
        from dwenv.policy import PLANNER_RULES

        self.params = params
        # FlockingParams fields laid over the params derived from the config (a sweep's or
        # the shape tuner's planner parameters), checked now
        self.overrides = dict(overrides or {})
        if self.overrides:
            allowed = {f.name for f in fields(FlockingParams)}
            bad = sorted(set(self.overrides) - allowed)
            if bad:
                raise ValueError(f"unknown FlockingParams field(s) {bad}; allowed: "
                                 f"{sorted(allowed)}")
            replace(FlockingParams(), **self.overrides)
        check_choice("FlockingPolicy", "order", order, FLOCKING_ORDERS)
        check_choice("FlockingPolicy", "rule", rule, PLANNER_RULES)
        self.order = order
        self.rule = rule

    def _params(self, config) -> FlockingParams:
        if self.params is not None:
            return self.params
        vehicle = self.rule == "vehicle"
        derived = FlockingParams(nav=NavigationParams(v_max=config.v_max), a_max=config.a_max,
                                 lookahead=config.response_time if vehicle else 0.0,
                                 nav_limit=0.5 * config.a_max if vehicle else None,
                                 order=self.order)
        return replace(derived, **self.overrides) if self.overrides else derived

    def reset(self, config, state) -> None:
        pass

    def compact(self, keep) -> None:
        """No memory per episode: nothing to drop (see :class:`dwenv.policy.Policy`)."""

    def act(self, config, state) -> np.ndarray:
        from dwenv.policy import acceleration_to_action

        acc = flocking_command(state.uav.pos, state.uav.vel, state.goal, config.interaction,
                               self._params(config))
        return acceleration_to_action(config, acc)
