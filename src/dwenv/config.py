"""``EnvConfig``: the one configuration every part of dwenv reads (docs/ENV.md).

Frozen and validated: a bad value raises ``ValueError`` naming the field, the value
and the allowed range. Change it with ``dataclasses.replace`` or ``EnvConfig.from_kwargs``.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np

from dwenv.physics import DownwashParams, QuadrotorParams, jet_reach
from dwenv.physics.dynamics import check_attitude_step, vehicle_dynamics
from dwenv.physics.vehicles import VEHICLES, Vehicle, get_vehicle
from dwenv.scenarios import SCENARIOS, ExplicitScenario, make_scenario
from dwenv.shapes import Shape
from dwenv.validation import (
    check_bool,
    check_choice,
    check_finite,
    check_int,
    check_optional_positive,
    check_positive,
)

ACTION_TYPES = ("acceleration", "velocity")
ARRIVAL_RULES = ("simultaneous", "latched")
NEIGHBOR_METRICS = ("euclidean", "jet")
RENDER_MODES = (None, "human", "rgb_array")
# the fields a mixed fleet takes from each UAV's profile (EnvConfig.fleet)
_PER_VEHICLE = {"quad": ("tilt_max", "thrust_max_ratio", "att_omega", "att_zeta"),
                "downwash_params": ("mass", "rotor_radius", "jet_efficiency", "jet_origin")}


def _check_known(owner: str, values: dict, cls) -> None:
    allowed = {f.name for f in fields(cls)}
    bad = sorted(set(values) - allowed)
    if bad:
        raise ValueError(f"{owner}: unknown field(s) {bad}; allowed: {sorted(allowed)}")


def fleet_label(fleet) -> str:
    """A fleet's profiles, one per UAV, in a short text that keeps their order: runs of
    one profile as ``count x name``, and a fleet that repeats a shorter pattern as that
    pattern times its repeats: ``"20 x paper"``, ``"10 x crazyflie_large + 10 x
    crazyflie"``, ``"10 x (crazyflie_large + crazyflie)"``."""
    names = [get_vehicle(v).name for v in fleet]
    n = len(names)
    period = next(p for p in range(1, n + 1) if n % p == 0 and names == names[:p] * (n // p))
    runs: list[list] = []
    for name in names[:period]:
        if runs and runs[-1][0] == name:
            runs[-1][1] += 1
        else:
            runs.append([name, 1])
    unit = " + ".join(name if c == 1 else f"{c} x {name}" for name, c in runs)
    if period == n:
        return unit
    return f"{n // period} x " + (unit if len(runs) == 1 else f"({unit})")


def _fleet_counts(fleet: dict, n: int, own: str = "EnvConfig") -> dict:
    """How many of ``n`` UAVs fly each profile of a ``{name: count}`` or ``{name: share}``
    fleet, in the order given. Counts are integers summing to ``n``; shares are floats in
    [0, 1] summing to 1, which fit any fleet size: each profile gets ``floor(share n)``
    UAVs and the UAVs left over go one each to the largest remainders (the earlier
    profile first on a tie), so ``{"a": 0.5, "b": 0.5}`` is 5 + 5 at N = 10 and 3 + 2 at
    N = 5. One dict holds counts or shares, not both."""
    def is_count(v):
        return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

    def is_share(v):
        return isinstance(v, (float, np.floating))

    values = list(fleet.values())
    if values and all(is_share(v) for v in values):
        for name, share in fleet.items():
            if not (math.isfinite(share) and 0.0 <= share <= 1.0):
                raise ValueError(f"{own}.fleet[{name!r}] = {share!r}: a share must be in "
                                 "[0, 1]")
        total = math.fsum(values)
        if abs(total - 1.0) > 1e-9:
            raise ValueError(f"{own}.fleet = {fleet!r}: shares sum to {total:g}, not 1")
        exact = [share * n for share in values]
        counts = [math.floor(x + 1e-9) for x in exact]
        left = n - sum(counts)
        order = sorted(range(len(values)), key=lambda k: (-(exact[k] - counts[k]), k))
        for k in order[:left]:
            counts[k] += 1
        return dict(zip(fleet, counts, strict=True))
    if any(is_share(v) for v in values) and any(is_count(v) for v in values):
        raise ValueError(f"{own}.fleet = {fleet!r} mixes counts (integers) and shares "
                         "(floats): give every profile a count, summing to the fleet size, "
                         "or a share, summing to 1")
    for name, count in fleet.items():
        if not (is_count(count) and count >= 0):
            raise ValueError(f"{own}.fleet[{name!r}] = {count!r}: must be an integer >= 0 "
                             "(a count of UAVs; or give every profile a float share, "
                             "summing to 1)")
    total = sum(int(c) for c in values)
    if total != n:
        raise ValueError(f"{own}.fleet = {fleet!r} counts {total} UAVs: the scenario has {n}"
                         " (shares, floats summing to 1, fit any fleet size)")
    return {name: int(count) for name, count in fleet.items()}


def warn_touching(config, what: str, points: np.ndarray, starts: bool,
                  stacklevel: int = 2) -> None:
    """Warn (a UserWarning) where two of ``points`` (``(N, 3)``: starts if ``starts``, else
    goals) put bodies in contact: two UAVs touching at the start collide in the first
    step (a test may plant a collision so), and two goals in contact cannot both be
    reached (contact: within ``2 r_uav``, in a mixed fleet ``r_i + r_j``, sideways and
    ``body_height`` vertically). The env's own contact test, through its grid from
    ``GRID_FROM`` UAVs (it was all pairs, N x N x 3 floats: 600 MB at N = 5000)."""
    from dwenv.core.engine import _collisions  # the env's own contact test

    p = np.asarray(points)
    pairs = _collisions(config, p[None]) if len(p) >= 2 else np.zeros((0, 3), int)
    if not len(pairs):
        return
    r = config.body_radii
    a, b = int(pairs[0, 1]), int(pairs[0, 2])
    short = "start" if starts else "goal"
    outcome = ("they collide in the first step" if starts else
               "both cannot be reached without a collision")
    reach = (f"2 r_uav = {2 * config.downwash_params.r_uav:g}" if r is None
             else f"r_{a} + r_{b} = {r[a] + r[b]:g}")
    warnings.warn(
        f"{what}[{a}] = {p[a].tolist()} and {short}[{b}] = {p[b].tolist()} touch (closer than "
        f"{reach} m sideways and body_height = {config.body_height:g} m vertically): "
        f"{outcome}" + (f" ({len(pairs)} such pairs)" if len(pairs) > 1 else ""),
        stacklevel=stacklevel)


@dataclass(frozen=True, eq=False)
class PairColumns:
    """Jet columns per pair of a mixed fleet's vehicles (:attr:`EnvConfig.pair_jet_columns`):
    ``kind`` ``(N,)`` each UAV's vehicle (an index into ``names``); ``(K, K)`` tables,
    row the UAV planning, column the neighbour: ``radius``, ``half_height`` and
    ``offset`` (the centre's height above the UAV) of the cylinder the neighbour's
    offset stays out of, and ``reach[a, b]``, how deep a's jet reaches b, m."""

    kind: np.ndarray
    radius: np.ndarray
    half_height: np.ndarray
    offset: np.ndarray
    reach: np.ndarray
    names: tuple[str, ...]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the per-agent reward terms (docs/ENV.md, "Reward").

    Attributes:
        progress: Per metre of distance to the goal gained in a step.
        arrival: Once, when the UAV first comes within the arrival tolerance.
        success: To every UAV, once, when the episode succeeds.
        collision: Once, when the UAV collides (a body or the ground); usually < 0.
        team_collision: To every UAV of the episode, once per step in which any of its
            UAVs collides; usually < 0. A cooperative cost: the UAV whose jet pushed
            another into the ground pays for it too, which ``collision`` alone does not do.
        downwash: Per (m/s^2 x s) of downwash acceleration felt; usually < 0.
        downwash_caused: Per (m/s^2 x s) of downwash acceleration the UAV's own jet causes
            on the UAVs below it (a hit UAV's push is shared equally among the jets that
            hit it); usually < 0. Makes the UAV above share the blame for a jet contact.
        jet_column: Per second, times the deepest penetration (0..1) of any other UAV
            into the UAV's jet column: an upright cylinder of radius 3 r_uav and
            half-height ``max(jet_reach(a_max), 2 r_uav)`` (0.30 m under the measured jet,
            0.84 m under ``"bounded"``), the gap within which a
            push beats what a_max can climb against; in a mixed fleet each pair's own
            column (:attr:`EnvConfig.pair_jet_columns`). Charges the UAV above and the
            one below before a jet hits; usually < 0.
        effort: Per (normalised action^2 x s); usually < 0.
        waiting: Per second the UAV spends farther than ``arrival_tol`` from its goal;
            usually < 0. A time cost that progress (paid per metre) does not give: a UAV
            held up by its planner keeps paying until it gets through.
        shape: Per second, times the deepest penetration (0..1) of any neighbour into
            the UAV's interaction shape; usually < 0. Teaches the r_alpha / h_alpha shape.
    """

    progress: float = 1.0
    arrival: float = 1.0
    success: float = 5.0
    collision: float = -10.0
    team_collision: float = 0.0
    downwash: float = -0.05
    downwash_caused: float = 0.0
    jet_column: float = 0.0
    effort: float = -0.01
    shape: float = -0.5
    waiting: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            check_finite("RewardWeights", f.name, getattr(self, f.name))


@dataclass(frozen=True)
class EnvConfig:
    """Everything an episode depends on.

    Attributes:
        scenario: Name of a built-in scenario (``paper``, ``fig4``, ``swap``, ``stack``,
            ``random``), or ``explicit`` with ``start`` and ``goal``.
        scenario_params: Parameters of that scenario (see docs/SCENARIOS.md).
        start: ``(N, 3)`` starts for the ``explicit`` scenario, m.
        goal: ``(N, 3)`` goals for the ``explicit`` scenario, m.
        shape: Interaction shape, ``"sphere"`` or ``"cylinder"``.
        r_alpha: Interaction radius, m.
        h_alpha: Interaction height of the cylinder, m.
        vehicle: The vehicle profile every UAV flies (``"paper"``, ``"crazyflie"``,
            ``"crazyflie_large"``, or a :class:`~dwenv.physics.vehicles.Vehicle`): its size,
            mass, response and jet constants (docs/MODEL.md, "Vehicle profiles").
        fleet: A mixed fleet (docs/ENV.md, "Mixed fleets"): one vehicle profile per UAV,
            as a sequence of ``n_uavs`` names or :class:`~dwenv.physics.vehicles.Vehicle`
            objects, as ``{name: count}`` (counts summing to ``n_uavs``), or as
            ``{name: share}`` (floats summing to 1, which fit any fleet size: largest
            remainders; see ``_fleet_counts``); UAVs in the order given. Each UAV
            flies its own profile's size, mass, tilt limit,
            thrust-to-weight ratio, attitude response and jet constants, and two bodies
            touch within ``r_i + r_j``. ``vehicle`` must be one of the fleet's profiles: it
            is the reference that sizes what the fleet shares (the jet column, the
            planners' horizon ``response_time``, ``downwash_params``' model constants).
            Stored as a tuple, one entry per UAV. ``None`` (default): every UAV flies
            ``vehicle``.
        downwash: Fly with the downwash model (``False``: no downwash at all).
        downwash_params: The downwash model (or a dict of its fields). ``None`` (default):
            ``DownwashParams.for_vehicle(vehicle)``, the measured ``"jet"`` model sized for
            the vehicle. One given explicitly must have the vehicle's ``r_uav``.
        quad: The quadrotor dynamics (or a dict of its fields). ``None`` (default):
            ``QuadrotorParams.for_vehicle``.
        dt: Control step, s: collisions, arrivals, rewards and statistics are checked
            once per control step.
        substeps: Physics substeps per control step.
        action_repeat: Control steps per env step: the policy acts once every
            ``action_repeat * dt`` seconds and its action is held in between (as
            gym-pybullet-drones and PyFlyt act at 30-48 Hz over a faster physics step).
            Rewards are summed over the repeated control steps and events merged; an
            episode that ends inside them stops there. Every planner acts at this rate
            too. 1 (default): the policy acts every ``dt``, at 100 Hz.
        max_time: Episode time limit, s; reaching it truncates the episode.
        v_max: Largest speed, m/s: scales velocity actions, feeds the planners.
        a_max: Largest commanded acceleration, m/s^2: scales acceleration actions.
        action_type: ``"acceleration"``: the action times ``a_max`` is the commanded
            acceleration; ``"velocity"``: the action times ``v_max`` is a velocity
            setpoint tracked by ``velocity_gain`` (docs/ENV.md).
        velocity_gain: Gain of the velocity-tracking inner loop, 1/s.
        n_neighbors: K, the nearest neighbours each UAV observes.
        neighbor_metric: How "nearest" is measured. ``"euclidean"``: 3D distance;
            ``"jet"``: distance in units of the jet column (``EnvConfig.jet_column``:
            horizontal over its radius 0.45 m, vertical over its half-height: 0.84 m under
            ``"bounded"``, 0.30 m under the measured jet), so under the bounded law a
            UAV 0.8 m straight below counts as near as one 0.43 m beside: downwash reaches
            further down than sideways.
        sensing_range: Neighbours farther than this (3D distance) are masked out, m.
        observe_size: Add each body's radius ``r_uav`` (m) to the observation: the last
            feature of the own block and of each neighbour slot (docs/ENV.md,
            "Observation"), so a policy can tell the vehicles of a mixed fleet apart.
        altitude_cap: The observation's altitude feature reads at most this, m; ``None``
            (default): the altitude itself. A learned policy reads its altitude to keep
            off the ground, which its training showed it only up to a few metres: a
            committed model that meets 8-10 m in a drone show (docs/RL.md, "A cap on the
            altitude the network reads") stops short of its goal there, and with the
            feature capped at 4 m flies through. Only feature 11 of the own block changes.
        goal_cap: The observation's goal offset (features 3-5) reads at most this long,
            m: a longer offset is scaled along itself to this length, a waypoint ``cap``
            m toward the goal; ``None`` (default): the offset itself. A learned policy
            has seen only the goal distances of its training (the paper scenario's
            reach 5.5 m); a committed model that meets goals 22-41 m away in a
            1000-UAV drone show (docs/RL.md, "A cap on the goal distance the network
            reads") flies at up to 14 m/s there and collides, and with the offset capped
            at 6 m flies the show without a collision. Only features 3-5 of the own block
            change, and only for UAVs beyond the cap.
        arrival_tol: A UAV is at its goal within this distance, m.
        arrival_rule: ``"latched"`` (default, as in every door and Table 1): success
            when every UAV has been at its goal at least once (a hovering UAV counts from
            the start); ``"simultaneous"``: when every UAV is at its goal at the same time.
        body_height: Height of a UAV's body disc (radius ``r_uav``) for collisions, m.
        terminate_on_collision: End the episode at the first collision.
        reward: Reward weights (``RewardWeights`` or a dict of its fields).
        render_mode: ``None``, ``"human"`` or ``"rgb_array"``.
        render_shapes: Draw each UAV's interaction shape.
        render_trail: Trail length drawn behind each UAV, in steps.
    """

    scenario: str = "paper"
    scenario_params: dict[str, Any] = field(default_factory=dict)
    start: Any = None
    goal: Any = None
    shape: Literal["sphere", "cylinder"] = "sphere"
    r_alpha: float = 0.45
    h_alpha: float = 1.2
    vehicle: str | Vehicle = "paper"
    fleet: Any = None
    downwash: bool = True
    downwash_params: DownwashParams | None = None
    quad: QuadrotorParams | None = None
    dt: float = 0.01
    substeps: int = 1
    action_repeat: int = 1
    max_time: float = 20.0
    v_max: float = 1.5
    a_max: float = 5.0
    action_type: Literal["acceleration", "velocity"] = "acceleration"
    velocity_gain: float = 4.0
    n_neighbors: int = 6
    neighbor_metric: Literal["euclidean", "jet"] = "euclidean"
    sensing_range: float = 3.0
    observe_size: bool = False
    altitude_cap: float | None = None
    goal_cap: float | None = None
    arrival_tol: float = 0.1
    arrival_rule: Literal["simultaneous", "latched"] = "latched"
    body_height: float = 0.05
    terminate_on_collision: bool = True
    reward: RewardWeights = field(default_factory=RewardWeights)
    render_mode: str | None = None
    render_shapes: bool = True
    render_trail: int = 150

    def __post_init__(self) -> None:
        own = "EnvConfig"
        check_choice(own, "scenario", self.scenario, tuple(SCENARIOS))
        if not isinstance(self.scenario_params, dict):
            raise ValueError(f"{own}.scenario_params = {self.scenario_params!r}: must be a dict")
        if (self.start is None) != (self.goal is None):
            raise ValueError(f"{own}.start and {own}.goal: give both or neither")
        if self.start is not None:
            object.__setattr__(self, "scenario", "explicit")
            # nested tuples: hashable and comparable, unlike arrays
            for name in ("start", "goal"):
                arr = np.asarray(getattr(self, name), dtype=np.float64)
                value = tuple(map(tuple, arr.tolist())) if arr.ndim == 2 else arr.tolist()
                object.__setattr__(self, name, value)
        if self.scenario == "explicit" and self.start is None:
            raise ValueError(f"{own}.scenario = 'explicit' needs start and goal arrays")
        for name in ("r_alpha", "h_alpha", "dt", "max_time", "v_max", "a_max",
                     "velocity_gain", "sensing_range", "arrival_tol", "body_height"):
            check_positive(own, name, getattr(self, name))
        Shape(self.shape, self.r_alpha, self.h_alpha)  # validates shape kind
        for name in ("downwash", "terminate_on_collision", "render_shapes", "observe_size"):
            check_bool(own, name, getattr(self, name))
        check_optional_positive(own, "altitude_cap", self.altitude_cap)
        check_optional_positive(own, "goal_cap", self.goal_cap)
        for name, lo in (("substeps", 1), ("action_repeat", 1), ("n_neighbors", 0),
                         ("render_trail", 0)):
            check_int(own, name, getattr(self, name), lo)
        check_choice(own, "action_type", self.action_type, ACTION_TYPES)
        check_choice(own, "neighbor_metric", self.neighbor_metric, NEIGHBOR_METRICS)
        check_choice(own, "arrival_rule", self.arrival_rule, ARRIVAL_RULES)
        check_choice(own, "render_mode", self.render_mode, RENDER_MODES)
        if self.max_time < self.dt:
            raise ValueError(f"{own}.max_time = {self.max_time!r}: must be >= dt = {self.dt}")
        self._fill_vehicle_defaults()
        for name, cls in (("downwash_params", DownwashParams), ("quad", QuadrotorParams),
                          ("reward", RewardWeights)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{own}.{name}: must be a {cls.__name__}")
        if self.quad.dynamics == "quadrotor":
            check_attitude_step(self.quad, self.dt, self.substeps, owner=own)
        # Build the scenario once so that bad scenario parameters fail here.
        object.__setattr__(self, "_scenario", self._build_scenario())
        self._check_fleet()
        self._space_scenario_for_bodies()
        if self.start is not None:
            self._check_no_contact()

    def _check_fleet(self) -> None:
        """Normalise ``fleet`` to one profile per UAV and check it against the scenario,
        the reference ``vehicle`` and the per-vehicle fields of ``quad`` and
        ``downwash_params`` (which a fleet takes from each profile, so one set here
        would not be flown)."""
        own = "EnvConfig"
        if self.fleet is None:
            return
        n = self.n_uavs
        fleet = self.fleet
        if isinstance(fleet, dict):
            counts = _fleet_counts(fleet, n, own)
            fleet = [name for name, count in counts.items() for _ in range(count)]
        elif isinstance(fleet, (str, Vehicle)) or not hasattr(fleet, "__len__"):
            raise ValueError(f"{own}.fleet = {fleet!r}: must be one vehicle profile per UAV "
                             "(a list of names or Vehicles), {name: count} or {name: share}")
        elif len(fleet) != n:
            raise ValueError(f"{own}.fleet has {len(fleet)} entries: the scenario has {n} "
                             "UAVs (one profile per UAV)")
        fleet = tuple(fleet)
        for k, v in enumerate(fleet):
            if not isinstance(v, Vehicle) and v not in VEHICLES:
                raise ValueError(f"{own}.fleet[{k}] = {v!r}: must be a Vehicle or one of "
                                 f"{tuple(VEHICLES)}")
        object.__setattr__(self, "fleet", fleet)
        ref = get_vehicle(self.vehicle)
        profiles = dict.fromkeys(get_vehicle(v) for v in fleet)
        if ref not in profiles:
            names = tuple(p.name for p in profiles)
            raise ValueError(f"{own}.vehicle = {ref.name!r} is not in the fleet {names}: set "
                             "vehicle to one of them (the reference that sizes what the "
                             "fleet shares, e.g. its largest)")
        derived = {"quad": QuadrotorParams.for_vehicle(ref),
                   "downwash_params": DownwashParams.for_vehicle(ref)}
        for name, fields_ in _PER_VEHICLE.items():
            given, default = getattr(self, name), derived[name]
            for f in fields_:
                if getattr(given, f) != getattr(default, f):
                    raise ValueError(
                        f"{own}.{name}.{f} = {getattr(given, f)!r}: a mixed fleet flies each "
                        "vehicle's own; give the fleet Vehicle profiles that carry it "
                        "(dataclasses.replace(get_vehicle(name), ...))")
        if self.quad.dynamics == "quadrotor":
            for v in profiles:
                check_attitude_step(vehicle_dynamics(self.quad, v), self.dt, self.substeps,
                                    owner=f"{own} (fleet vehicle {v.name!r})")

    def _space_scenario_for_bodies(self) -> None:
        """A scenario's body distances (its ``BODY_SPACED`` fields: the ``paper`` scenario's
        ``min_separation`` and ``jet_clearance``, the ``random`` one's ``min_separation``)
        that ``scenario_params`` does not give are at least two of the largest body's radii
        (``2 r_uav``; the largest of a mixed fleet), so that no two starts touch and none
        starts in another's jet. The scenarios' defaults are sized for the paper vehicle
        (0.3 m); every built-in profile fits them, so only a larger custom ``Vehicle``
        changes them. A ``min_separation`` given below that is flown as given, with a
        ``UserWarning`` (starts may touch)."""
        names = getattr(type(self._scenario), "BODY_SPACED", ())
        if not names:
            return
        radii = self.body_radii
        need = 2.0 * (self.downwash_params.r_uav if radii is None else float(radii.max()))
        fill = {name: need for name in names
                if name not in self.scenario_params and getattr(self._scenario, name) < need}
        if fill:
            object.__setattr__(self, "_scenario",
                               make_scenario(self.scenario, **self.scenario_params, **fill))
        given = self.scenario_params.get("min_separation")
        if "min_separation" in names and given is not None and given < need:
            warnings.warn(
                f"EnvConfig.scenario_params.min_separation = {given!r} is below two of the "
                f"largest body's radii ({need:g} m): starts (and goals) may touch and "
                "collide in the first step; leave it out to have it sized for the bodies",
                stacklevel=4)  # the caller of EnvConfig(...)

    def _check_no_contact(self) -> None:
        """Explicit starts, and goals, whose bodies touch are warned of
        (:func:`warn_touching`)."""
        for name in ("start", "goal"):
            warn_touching(self, f"EnvConfig.{name}", np.asarray(getattr(self, name)),
                          name == "start", stacklevel=5)

    def _fill_vehicle_defaults(self) -> None:
        """Size the physics for the vehicle: derive what is not given, check what is.

        A value equal to another profile's derived default (what ``replace(config,
        vehicle=...)`` carries over) is derived anew for this vehicle.
        """
        own = "EnvConfig"
        if not isinstance(self.vehicle, Vehicle) and self.vehicle not in VEHICLES:
            raise ValueError(f"{own}.vehicle = {self.vehicle!r}: must be a Vehicle or one of "
                             f"{tuple(VEHICLES)}")
        v = get_vehicle(self.vehicle)
        # dicts (a config file, --set, or a keyword argument) become the dataclasses
        for name, build in (("downwash_params", DownwashParams.for_vehicle),
                            ("quad", QuadrotorParams.for_vehicle)):
            value = getattr(self, name)
            if isinstance(value, dict):
                _check_known(f"{own}.{name}", value, DownwashParams if name == "downwash_params"
                             else QuadrotorParams)
                object.__setattr__(self, name, build(v, **value))
        if isinstance(self.reward, dict):
            _check_known(f"{own}.reward", self.reward, RewardWeights)
            object.__setattr__(self, "reward", RewardWeights(**self.reward))
        others = [p for p in VEHICLES.values() if p.name != v.name]
        dw = self.downwash_params
        if dw is None or (isinstance(dw, DownwashParams)
                          and any(dw == DownwashParams.for_vehicle(p) for p in others)):
            object.__setattr__(self, "downwash_params", DownwashParams.for_vehicle(v))
        elif isinstance(dw, DownwashParams) and abs(dw.r_uav - v.r_uav) > 1e-12:
            raise ValueError(
                f"{own}.downwash_params.r_uav = {dw.r_uav!r} does not match vehicle "
                f"{v.name!r} (r_uav {v.r_uav!r}): build it with "
                f"DownwashParams.for_vehicle({v.name!r}, ...)")
        q = self.quad
        if q is None or (isinstance(q, QuadrotorParams)
                         and any(q == QuadrotorParams.for_vehicle(p) for p in others)):
            object.__setattr__(self, "quad", QuadrotorParams.for_vehicle(v))

    @property
    def vehicle_profile(self) -> Vehicle:
        """The :class:`Vehicle` this config flies (a mixed fleet's reference)."""
        return get_vehicle(self.vehicle)

    @property
    def vehicles_label(self) -> str:
        """What the UAVs fly, for a summary line: the vehicle's name, or a mixed fleet's
        :func:`fleet_label` with its reference:
        ``"10 x crazyflie_large + 10 x crazyflie (reference crazyflie_large)"``."""
        if self.fleet is None:
            return self.vehicle_profile.name
        return f"{fleet_label(self.fleet)} (reference {self.vehicle_profile.name})"

    @functools.cached_property
    def body_radii(self) -> np.ndarray | None:
        """``(N,)`` body radius ``r_uav`` of each UAV of a mixed fleet (read-only), m;
        ``None`` for a homogeneous one (every UAV ``downwash_params.r_uav``)."""
        if self.fleet is None:
            return None
        radii = np.array([get_vehicle(v).r_uav for v in self.fleet], dtype=np.float64)
        radii.setflags(write=False)
        return radii

    def _build_scenario(self):
        if self.scenario == "explicit":
            return ExplicitScenario(start=np.asarray(self.start), goal=np.asarray(self.goal))
        return make_scenario(self.scenario, **self.scenario_params)

    @classmethod
    def from_kwargs(cls, **kwargs) -> EnvConfig:
        """Build a config from keyword arguments, naming any unknown one."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise ValueError(f"unknown EnvConfig field(s) {unknown}; known: {sorted(known)}")
        return cls(**kwargs)

    def replace(self, **changes) -> EnvConfig:
        return replace(self, **changes)

    @property
    def scenario_obj(self):
        """The scenario generator this config describes."""
        return self._scenario

    @property
    def n_uavs(self) -> int:
        return self._scenario.n_uavs

    @functools.cached_property
    def interaction(self) -> Shape:
        """The interaction shape (one concept for env, planners and renderer); built once
        per config (the env reads it every step)."""
        return Shape(self.shape, self.r_alpha, self.h_alpha)

    @property
    def jet_column(self) -> Shape:
        """The region around a UAV where another UAV's jet (or its own, on the other)
        would push harder than ``a_max``: an upright cylinder of radius 3 r_uav and
        half-height ``jet_reach(a_max)`` at hover, at least 2 r_uav: 0.30 m under the
        measured jet (which never beats a_max at hover), 0.84 m under ``"bounded"``.
        One concept for the ``jet_column`` reward, ``orca_jet`` and the ``"jet"``
        neighbour metric (in a mixed fleet the reward and ``orca_jet`` read
        :attr:`pair_jet_columns` instead)."""
        p = self.downwash_params
        reach = jet_reach(p, self.a_max, self.quad.g)
        return Shape("cylinder", r_alpha=3.0 * p.r_uav, h_alpha=2.0 * max(reach, 2.0 * p.r_uav))

    @functools.cached_property
    def pair_jet_columns(self) -> PairColumns | None:
        """A mixed fleet's jet column for each pair of its vehicles (``orca_jet`` flies
        it); ``None`` for a fleet of one vehicle, which keeps :attr:`jet_column`.

        For UAVs of vehicles a and b, ``R[a, b]`` is how deep below an a its centred jet
        pushes a b harder than ``a_max`` at hover (:func:`dwenv.physics.downwash.
        pair_reach`), at least ``r_a + r_b``: a heavy UAV's jet reaches a light one much
        deeper than the light one's reaches it (1 kg over 67 g: 2.83 m under the measured
        jet; 67 g over 1 kg: none). The region the offset of b from a, ``pos_b - pos_a``,
        stays out of is an upright cylinder of radius ``1.5 (r_a + r_b)`` from ``R[a, b]``
        below to ``R[b, a]`` above: half-height ``(R[a, b] + R[b, a]) / 2``, centred
        ``(R[b, a] - R[a, b]) / 2`` above a. Seen from b it is the same set mirrored, so
        ORCA's reciprocity holds; for two UAVs of one vehicle it is :attr:`jet_column`
        (radius 3 r_uav, half-height ``max(jet_reach(a_max), 2 r_uav)``, no offset)."""
        if self.fleet is None:
            return None
        profiles = list(dict.fromkeys(get_vehicle(v) for v in self.fleet))
        if len(profiles) < 2:
            return None
        kind, reach, contact = self._pair_kinds(profiles)
        radius = 3.0 * contact / 2.0  # 3 r_uav exactly for one vehicle
        half = 0.5 * (reach + reach.T)
        offset = 0.5 * (reach.T - reach)
        for arr in (radius, half, offset):
            arr.setflags(write=False)
        return PairColumns(kind=kind, radius=radius, half_height=half, offset=offset,
                           reach=reach, names=tuple(v.name for v in profiles))

    def _pair_kinds(self, profiles: list[Vehicle]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(kind, R, contact)`` for ``profiles``: each UAV's index into them (``(N,)``),
        ``R[a, b]``, how deep below an a its centred jet pushes a b harder than ``a_max``
        at hover (:func:`dwenv.physics.downwash.pair_reach_table`), at least the contact
        distance ``contact[a, b] = r_a + r_b``; all read-only. One UAV of ``profiles[0]``
        each when the fleet is homogeneous."""
        from dwenv.physics.downwash import pair_reach_table

        index = {v: k for k, v in enumerate(profiles)}
        fleet = self.fleet if self.fleet is not None else (profiles[0],) * self.n_uavs
        kind = np.array([index[get_vehicle(v)] for v in fleet], dtype=np.int64)
        contact = np.array([[va.r_uav + vb.r_uav for vb in profiles] for va in profiles])
        reach = np.maximum(pair_reach_table(self.downwash_params, tuple(profiles),
                                            self.a_max, self.quad.g), contact)
        for arr in (kind, reach, contact):
            arr.setflags(write=False)
        return kind, reach, contact

    def sized_shape(self, shape: Shape, reference: str) -> Shape | PairColumns:
        """``shape``, given for two UAVs of the ``reference`` vehicle, sized for each pair
        of the vehicles flown (a shield's ``sized_for``, :class:`dwenv.shield.ShieldSpec`).

        For UAVs of vehicles a and b, the radius scales by the contact distances,
        ``(r_a + r_b) / (2 r_ref)``; a cylinder's extent below a by ``R[a, b] / R_ref``
        and above it by ``R[b, a] / R_ref``, ``R`` the depth at which one's jet pushes
        the other harder than ``a_max`` at hover (at least the contact distance; as
        :attr:`pair_jet_columns` reads it) and ``R_ref`` the reference's own (its
        contact distance ``2 r_ref`` where its jet never out-pushes it, as under the
        measured jet at hover; a model's strong-jet shield is not flown there,
        :meth:`dwenv.shield.ShieldSpec.for_config`). Under the
        literal law a jet's reach grows with the body (``sqrt`` of the area it hits), so
        a homogeneous fleet's shape scales by ``r_uav / r_ref`` either way; between two
        vehicles the heavier one's extent below it grows with the mass ratio. Returns
        ``shape`` itself (the same floats) for a fleet of the reference vehicle, a
        :class:`~dwenv.shapes.Shape` for a fleet of one other vehicle, and a mixed fleet's
        :class:`PairColumns` (for a sphere its ``radius`` alone is read). Built once per
        config and shape."""
        if not isinstance(shape, Shape):
            raise ValueError(f"sized_shape: shape = {shape!r}: must be a dwenv.Shape")
        if not (isinstance(reference, str) and reference in VEHICLES):
            raise ValueError(f"sized_shape: reference = {reference!r}: must be one of "
                             f"{sorted(VEHICLES)}")
        cache = self.__dict__.setdefault("_sized_shapes", {})  # a frozen dataclass: no setattr
        key = (shape, reference)
        if key not in cache:
            cache[key] = self._size_shape(shape, reference)
        return cache[key]

    def _size_shape(self, shape: Shape, reference: str) -> Shape | PairColumns:
        ref = get_vehicle(reference)
        flown = list(dict.fromkeys(get_vehicle(v) for v in (self.fleet or (self.vehicle,))))
        if flown == [ref]:
            return shape
        profiles = flown if ref in flown else [*flown, ref]
        kind, reach, contact = self._pair_kinds(profiles)
        grow = contact / (2.0 * ref.r_uav)
        own = profiles.index(ref)
        below = reach / reach[own, own]  # the extent below a, for a neighbour b
        if len(flown) == 1:
            if shape.kind == "sphere":
                return Shape("sphere", float(shape.r_alpha * grow[0, 0]), shape.h_alpha)
            return Shape("cylinder", float(shape.r_alpha * grow[0, 0]),
                         float(shape.h_alpha * below[0, 0]))
        k = len(flown)
        radius = shape.r_alpha * grow[:k, :k]
        half_h = shape.half_height
        half = half_h * 0.5 * (below + below.T)[:k, :k]
        offset = half_h * 0.5 * (below.T - below)[:k, :k]
        if shape.kind == "sphere":
            half, offset = np.zeros((k, k)), np.zeros((k, k))
        for arr in (radius, half, offset):
            arr.setflags(write=False)
        return PairColumns(kind=kind, radius=radius, half_height=half, offset=offset,
                           reach=reach[:k, :k], names=tuple(v.name for v in flown))

    @functools.cached_property
    def strong_downwash(self) -> bool:
        """Whether the downwash in use can push a hovering UAV harder than ``a_max``: a
        centred jet beats it within ``jet_reach(a_max) > 0`` of gap. False without
        downwash and under the measured jet (its push never exceeds ``jet_efficiency g``
        = 3.5 m/s^2 at hover); True under ``"bounded"`` and ``"paper"`` (0.84 m),
        ``"gpd"`` (0.32 m) and ``"omnidrones"`` (1.34 m). In a mixed fleet, whether any
        of its vehicles' jets can push any of them so (``pair_reach > 0`` for some pair:
        under the measured jet a 1 kg paper vehicle out-pushes a 67 g ``crazyflie_large``
        2.83 m down, a ``crazyflie_large`` a ``crazyflie`` 0.30 m down, though no vehicle
        out-pushes its own kind; before the thirty-first session the reference vehicle's
        own jet alone decided). A shield's ``strong_jet`` (:class:`dwenv.shield.ShieldSpec`)
        is flown where it is True."""
        p = self.active_downwash
        if p is None:
            return False
        profiles = list(dict.fromkeys(get_vehicle(v) for v in self.fleet or ()))
        if len(profiles) < 2:
            return jet_reach(p, self.a_max, self.quad.g) > 0.0
        from dwenv.physics.downwash import pair_reach_table

        return bool((pair_reach_table(p, tuple(profiles), self.a_max, self.quad.g) > 0.0).any())

    @functools.cached_property
    def strong_pairs(self) -> np.ndarray | None:
        """A mixed fleet's ``(K, K)`` bool table (read-only; rows and columns its vehicles
        in :attr:`pair_jet_columns`' order): whether either vehicle of the pair pushes the
        other harder than ``a_max`` at hover at some gap (``pair_reach > 0`` one way or
        the other; symmetric, as ORCA's reciprocity needs). Under the measured jet
        between a paper vehicle and a ``crazyflie_large`` True, between two of one kind
        False. ``None`` for a fleet of one vehicle or without downwash (see
        :attr:`strong_downwash`). A shield's ``strong_pairs`` reads it
        (:class:`dwenv.shield.ShieldSpec`)."""
        p = self.active_downwash
        profiles = list(dict.fromkeys(get_vehicle(v) for v in self.fleet or ()))
        if p is None or len(profiles) < 2:
            return None
        from dwenv.physics.downwash import pair_reach_table

        reach = pair_reach_table(p, tuple(profiles), self.a_max, self.quad.g)
        table = (reach > 0.0) | (reach.T > 0.0)
        table.setflags(write=False)
        return table

    @property
    def response_time(self) -> float:
        """How long the vehicle needs to change its velocity, s: the planners' horizon
        outside Table 1 (ORCA's tau, flocking's lookahead; docs/BASELINES.md).

        ``v_max / a_h`` (stopping from full speed at ``a_h = min(a_max, g tan(tilt_max))``,
        the horizontal acceleration the tilt limit allows) ``+ 1 / velocity_gain`` (the
        velocity loop's time constant) ``+ 4 / (att_zeta att_omega)`` (the attitude's 2%
        settling time; 0 for the point-mass dynamics). 1.26 s for the paper vehicle,
        against the paper's ORCA tau of ``r_alpha / V_max`` = 0.3 s.
        """
        q = self.quad
        a_h = min(self.a_max, q.g * math.tan(q.tilt_max))
        settle = 0.0 if q.dynamics == "point" else 4.0 / (q.att_zeta * q.att_omega)
        return self.v_max / a_h + 1.0 / self.velocity_gain + settle

    @property
    def active_downwash(self) -> DownwashParams | None:
        """The downwash model the physics flies with, or ``None`` when it is off."""
        return self.downwash_params if self.downwash else None

    @property
    def max_steps(self) -> int:
        """Control steps (of ``dt``) before the time limit truncates an episode."""
        return int(math.ceil(self.max_time / self.dt - 1e-9))

    @property
    def action_dt(self) -> float:
        """Seconds between two policy actions, ``action_repeat * dt``."""
        return self.action_repeat * self.dt
