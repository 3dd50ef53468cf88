"""The built-in scenarios (docs/SCENARIOS.md). Each is a frozen, validated dataclass
whose ``sample(rng)`` draws one episode from the generator it is given."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from dwenv.scenarios.base import ScenarioSample
from dwenv.scenarios.placement import place_separated
from dwenv.validation import check_int, check_positive


def _positive(obj, *names):
    for name in names:
        check_positive(type(obj).__name__, name, getattr(obj, name))


def _count(obj, name, minimum):
    check_int(type(obj).__name__, name, getattr(obj, name), minimum)


_SCENE_ATTEMPTS = 20


@dataclass(frozen=True)
class PaperScenario:
    """Table 1's setup: UAVs hovering in a box while others cross it (section IV.B).

    ``n_hover`` UAVs hover at random points inside a ``size`` box whose floor is at
    ``altitude``; ``n_travel`` UAVs fly from random points on one side of the box to random
    points on the opposite side: in slabs ``travel_depth`` deep beside the box (0: on its
    two faces). All starts, and all goals, are at least ``min_separation`` apart, and at
    least ``jet_clearance`` apart horizontally, so that no UAV starts or ends in the jet of
    another.

    Attributes:
        n_hover: Hovering UAVs (paper: 10).
        n_travel: Crossing UAVs (paper: 10).
        size: Box width (x), length (y), height (z), m (paper: 2 x 2 x 1).
        altitude: Height of the box floor above the ground, m.
        min_separation: Smallest distance between two starts (and two goals), m.
        jet_clearance: Smallest horizontal distance between two starts (and two goals), m.
            The default 0.3 is ``2 r_uav``: no start is inside another UAV's jet (eq. 9).
            0 lets starts stack vertically.
        travel_depth: Depth (along the crossing) of the start and goal slabs beside the
            box, m; 0 puts starts and goals on the box's two faces.
        side: ``"x"``: cross along +x; ``"random"``: along +x, +y, -x or -y, drawn per
            episode.
    """

    n_hover: int = 10
    n_travel: int = 10
    size: tuple[float, float, float] = (2.0, 2.0, 1.0)
    altitude: float = 1.0
    min_separation: float = 0.3
    jet_clearance: float = 0.3
    travel_depth: float = 1.0
    side: str = "x"

    # distances that keep bodies apart: an env fills the ones it is not given with two of
    # its largest body's radii where that is more (EnvConfig, docs/SCENARIOS.md)
    BODY_SPACED: ClassVar[tuple[str, ...]] = ("min_separation", "jet_clearance")

    def __post_init__(self):
        _count(self, "n_hover", 0)
        _count(self, "n_travel", 0)
        if self.n_hover + self.n_travel < 1:
            raise ValueError("PaperScenario needs at least one UAV")
        if len(self.size) != 3 or min(self.size) <= 0:
            raise ValueError(f"PaperScenario.size = {self.size!r}: must be three lengths > 0")
        _positive(self, "altitude", "min_separation")
        for name in ("jet_clearance", "travel_depth"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"PaperScenario.{name} = {value!r}: must be finite and >= 0")
        if self.side not in ("x", "random"):
            raise ValueError(f"PaperScenario.side = {self.side!r}: must be 'x' or 'random'")

    @property
    def n_uavs(self) -> int:
        return self.n_hover + self.n_travel

    def _slab_message(self) -> str:
        """Why the travellers did not fit: a slab ``travel_depth`` x ``size[1]`` seen from
        above holds only so many points ``jet_clearance`` apart sideways: placed at
        random, discs of that diameter fill about half of its area widened by one
        diameter (their centres may lie on its edges; measured: 26, 34 and 72 points
        in 1 x 2.92, 1 x 3.42 and 2.5 x 3.42 m at 0.3 m, the estimate 29, 34, 73)."""
        length = self.size[1]
        d, jet = self.travel_depth, self.jet_clearance
        disc = math.pi * (jet / 2.0) ** 2
        holds = (f", which holds about {int(0.5 * (d + jet) * (length + jet) / disc)} points "
                 "placed at random" if disc > 0 else "")
        return (f"PaperScenario: cannot place n_travel = {self.n_travel} starts or goals "
                f"{jet} m apart sideways (jet_clearance) and {self.min_separation} m apart "
                f"(min_separation) in a travel_depth = {d} m x {length} m slab beside the box, "
                f"clear of the hovering UAVs{holds}: raise travel_depth (the slabs' depth "
                "along the crossing) or lower jet_clearance")

    def sample(self, rng: np.random.Generator) -> ScenarioSample:
        w, l, h = self.size
        z0, sep, jet, d = self.altitude, self.min_separation, self.jet_clearance, self.travel_depth
        # start slab before the x = 0 face, goal slab beyond the x = w face
        start_region = np.array([[-d, 0, z0], [0, l, z0 + h]], dtype=float)
        goal_region = np.array([[w, 0, z0], [w + d, l, z0 + h]], dtype=float)
        for attempt in range(_SCENE_ATTEMPTS):  # hoverers near a face can crowd it out
            hover = place_separated(rng, self.n_hover, (0, 0, z0), (w, l, z0 + h), sep,
                                    min_horizontal=jet)
            try:
                starts = place_separated(rng, self.n_travel, *start_region, sep, fixed=hover,
                                         max_restarts=5, min_horizontal=jet)
                goals = place_separated(rng, self.n_travel, *goal_region, sep, fixed=hover,
                                        max_restarts=5, min_horizontal=jet)
                break
            except ValueError as err:
                if attempt == _SCENE_ATTEMPTS - 1:
                    raise ValueError(self._slab_message()) from err
        start = np.concatenate([hover, starts])
        goal = np.concatenate([hover, goals])
        if self.side == "random":
            # rotate the scene about the box's vertical axis by a multiple of 90 degrees
            k = int(rng.integers(4))
            centre = np.array([w / 2, l / 2, 0.0])
            c, s = round(math.cos(k * math.pi / 2)), round(math.sin(k * math.pi / 2))
            rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=float)
            start = (start - centre) @ rot.T + centre
            goal = (goal - centre) @ rot.T + centre
        hovering = np.arange(self.n_uavs) < self.n_hover
        return ScenarioSample(start=start, goal=goal, hovering=hovering)


@dataclass(frozen=True)
class Fig4Scenario:
    """The two-UAV downwash scenario of Fig. 4 (section IV.A): UAV 0 crosses over UAV 1."""

    top_start: tuple[float, float, float] = (0.0, 1.0, 1.8)
    top_goal: tuple[float, float, float] = (2.0, 1.0, 1.8)
    bottom: tuple[float, float, float] = (1.0, 1.0, 1.5)

    n_uavs = 2

    def sample(self, rng: np.random.Generator) -> ScenarioSample:
        start = np.array([self.top_start, self.bottom], dtype=float)
        goal = np.array([self.top_goal, self.bottom], dtype=float)
        return ScenarioSample(start=start, goal=goal, hovering=np.array([False, True]))


@dataclass(frozen=True)
class SwapScenario:
    """N UAVs on a horizontal circle (or a sphere) fly to the antipodal point.

    Attributes:
        n: Number of UAVs.
        radius: Circle or sphere radius, m.
        centre: Centre of the circle or sphere, m.
        sphere: Spread the UAVs over a sphere (Fibonacci lattice) instead of a circle.
        jitter: Random rotation of the whole formation about z, as a fraction of the
            angle between neighbours (0: the same formation every episode).
    """

    n: int = 8
    radius: float = 1.5
    centre: tuple[float, float, float] = (0.0, 0.0, 2.0)
    sphere: bool = False
    jitter: float = 1.0

    def __post_init__(self):
        _count(self, "n", 1)
        _positive(self, "radius")
        if not 0.0 <= self.jitter <= 1.0:
            raise ValueError(f"SwapScenario.jitter = {self.jitter!r}: must be in [0, 1]")
        if self.sphere and self.radius >= self.centre[2]:
            raise ValueError(f"SwapScenario.radius = {self.radius!r}: a sphere must stay above "
                             f"the ground (centre z = {self.centre[2]})")

    @property
    def n_uavs(self) -> int:
        return self.n

    def sample(self, rng: np.random.Generator) -> ScenarioSample:
        offset = self.jitter * rng.uniform(0.0, 2 * math.pi / self.n)
        k = np.arange(self.n)
        if self.sphere:
            z = 1.0 - (2 * k + 1) / self.n
            r = np.sqrt(1.0 - z**2)
            phi = k * math.pi * (3.0 - math.sqrt(5.0)) + offset
            unit = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)
        else:
            phi = 2 * math.pi * k / self.n + offset
            unit = np.stack([np.cos(phi), np.sin(phi), np.zeros(self.n)], axis=-1)
        c = np.asarray(self.centre, dtype=float)
        start = c + self.radius * unit
        goal = c - self.radius * unit
        return ScenarioSample(start=start, goal=goal, hovering=np.zeros(self.n, bool))


@dataclass(frozen=True)
class StackScenario:
    """Layers at different altitudes crossing over each other: downwash's worst case.

    Layer ``k`` flies along +x if ``k`` is even and -x if odd, its UAVs side by side in y;
    the layers are stacked ``gap`` apart, so every UAV crosses right above or below others.

    Attributes:
        n_layers: Number of altitude layers.
        per_layer: UAVs per layer.
        gap: Vertical distance between layers, m.
        length: Distance each UAV flies along x, m.
        spacing: Distance between UAVs of a layer in y, m.
        altitude: Altitude of the lowest layer, m.
        jitter: Uniform random offset of each start and goal, m.
    """

    n_layers: int = 2
    per_layer: int = 4
    gap: float = 0.4
    length: float = 3.0
    spacing: float = 0.6
    altitude: float = 1.0
    jitter: float = 0.05

    def __post_init__(self):
        _count(self, "n_layers", 1)
        _count(self, "per_layer", 1)
        _positive(self, "gap", "length", "spacing", "altitude")
        if not 0.0 <= self.jitter < min(self.gap, self.spacing) / 4:
            raise ValueError(f"StackScenario.jitter = {self.jitter!r}: must be in "
                             f"[0, min(gap, spacing) / 4 = {min(self.gap, self.spacing) / 4:g})"
                             f" (gap = {self.gap!r}, spacing = {self.spacing!r})")

    @property
    def n_uavs(self) -> int:
        return self.n_layers * self.per_layer

    def sample(self, rng: np.random.Generator) -> ScenarioSample:
        layer = np.repeat(np.arange(self.n_layers), self.per_layer)
        lane = np.tile(np.arange(self.per_layer), self.n_layers)
        y = (lane - (self.per_layer - 1) / 2) * self.spacing
        z = self.altitude + layer * self.gap
        direction = np.where(layer % 2 == 0, 1.0, -1.0)
        x0 = -direction * self.length / 2
        start = np.stack([x0, y, z], axis=-1)
        goal = np.stack([-x0, y, z], axis=-1)
        j = self.jitter
        start = start + rng.uniform(-j, j, size=start.shape)
        goal = goal + rng.uniform(-j, j, size=goal.shape)
        return ScenarioSample(start=start, goal=goal, hovering=np.zeros(self.n_uavs, bool))


@dataclass(frozen=True)
class RandomScenario:
    """Random starts and goals in a box, each set ``min_separation`` apart.

    Attributes:
        n: Number of UAVs.
        size: Box width, length, height, m.
        altitude: Height of the box floor, m.
        min_separation: Smallest distance between two starts (and two goals), m.
    """

    n: int = 10
    size: tuple[float, float, float] = (4.0, 4.0, 2.0)
    altitude: float = 0.5
    min_separation: float = 0.4

    BODY_SPACED: ClassVar[tuple[str, ...]] = ("min_separation",)  # as PaperScenario's

    def __post_init__(self):
        _count(self, "n", 1)
        if len(self.size) != 3 or min(self.size) <= 0:
            raise ValueError(f"RandomScenario.size = {self.size!r}: must be three lengths > 0")
        _positive(self, "altitude", "min_separation")

    @property
    def n_uavs(self) -> int:
        return self.n

    def sample(self, rng: np.random.Generator) -> ScenarioSample:
        lo = (0.0, 0.0, self.altitude)
        hi = (self.size[0], self.size[1], self.altitude + self.size[2])
        start = place_separated(rng, self.n, lo, hi, self.min_separation)
        goal = place_separated(rng, self.n, lo, hi, self.min_separation)
        return ScenarioSample(start=start, goal=goal, hovering=np.zeros(self.n, bool))


@dataclass(frozen=True)
class ExplicitScenario:
    """User-given starts and goals, the same every episode; a UAV whose goal equals its
    start counts as hovering."""

    start: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    goal: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self):
        start = np.array(self.start, dtype=np.float64)
        goal = np.array(self.goal, dtype=np.float64)
        if start.ndim != 2 or start.shape[1] != 3 or start.shape[0] < 1:
            raise ValueError(f"start has shape {start.shape}: expected (N, 3) with N >= 1")
        if goal.shape != start.shape:
            raise ValueError(f"goal has shape {goal.shape}: expected {start.shape} like start")
        if not (np.isfinite(start).all() and np.isfinite(goal).all()):
            raise ValueError("start and goal must be finite")
        for name, arr in (("start", start), ("goal", goal)):
            below = np.flatnonzero(arr[:, 2] < 0.0)
            if below.size:
                raise ValueError(f"{name}[{int(below[0])}] = {arr[below[0]].tolist()}: z must "
                                 "be >= 0 (the ground is at z = 0)")
        start.setflags(write=False)
        goal.setflags(write=False)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goal", goal)

    @property
    def n_uavs(self) -> int:
        return self.start.shape[0]

    def sample(self, rng: np.random.Generator) -> ScenarioSample:
        hovering = np.all(self.start == self.goal, axis=-1)
        return ScenarioSample(start=self.start.copy(), goal=self.goal.copy(), hovering=hovering)


SWARM_FORMATIONS = ("grid", "cube", "sphere", "wall")


def formation(kind: str, n: int, spacing: float) -> np.ndarray:
    """``n`` points of a formation, neighbours ``spacing`` apart, centred on the origin.

    ``grid``: a horizontal square lattice (a drone show's take-off pad); ``cube``: a 3D
    lattice; ``wall``: a vertical square lattice (x-z); ``sphere``: a shell of Fibonacci
    points whose radius puts neighbours about ``spacing`` apart.
    """
    if kind == "sphere":
        radius = spacing * math.sqrt(n / (4.0 * math.pi)) * 1.05 if n > 1 else 0.0
        k = np.arange(n) + 0.5
        phi = np.arccos(1.0 - 2.0 * k / n)
        theta = math.pi * (1.0 + math.sqrt(5.0)) * k
        return radius * np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi),
                                  np.cos(phi)], axis=-1)
    dims = 3 if kind == "cube" else 2
    side = math.ceil(n ** (1.0 / dims) - 1e-9)
    idx = np.indices((side,) * dims).reshape(dims, -1).T[:n].astype(np.float64)
    pts = (idx - (side - 1) / 2.0) * spacing
    if kind == "grid":
        return np.concatenate([pts, np.zeros((n, 1))], axis=-1)
    if kind == "wall":
        return np.stack([pts[:, 0], np.zeros(n), pts[:, 1]], axis=-1)
    return pts


@dataclass(frozen=True)
class SwarmScenario:
    """A drone show: N UAVs fly from one formation to another in a volume.

    Each episode turns the goal formation by a random angle about the vertical, jitters
    every point by up to ``jitter`` m and, with ``assignment="sorted"``, gives the i-th
    start (in (x, y, z) order) the i-th goal in the same order, so that paths cross
    little; ``"random"`` assigns goals at random (paths cross everywhere).

    Attributes:
        n: Number of UAVs (default 1000).
        spacing: Distance between neighbours in both formations, m: the density
            (one UAV per spacing^3 in a cube).
        start: Start formation, one of ``grid``, ``cube``, ``sphere``, ``wall``.
        goal: Goal formation.
        altitude: Height of the lowest start and of the goal formation's bottom, m.
        jitter: Largest random offset of each point along each axis, m (below spacing/2
            keeps neighbours apart).
        assignment: ``"sorted"`` or ``"random"``.
    """

    n: int = 1000
    spacing: float = 1.5
    start: str = "grid"
    goal: str = "sphere"
    altitude: float = 1.0
    jitter: float = 0.1
    assignment: str = "sorted"

    def __post_init__(self):
        from dwenv.validation import check_choice

        _count(self, "n", 1)
        _positive(self, "spacing", "altitude")
        check_choice("SwarmScenario", "start", self.start, SWARM_FORMATIONS)
        check_choice("SwarmScenario", "goal", self.goal, SWARM_FORMATIONS)
        check_choice("SwarmScenario", "assignment", self.assignment, ("sorted", "random"))
        if not (isinstance(self.jitter, (int, float)) and 0.0 <= self.jitter < self.spacing / 2):
            raise ValueError(f"SwarmScenario.jitter = {self.jitter!r}: must be in "
                             f"[0, spacing / 2 = {self.spacing / 2:g}) (spacing = "
                             f"{self.spacing!r}; a denser swarm needs a smaller jitter too)")

    @property
    def n_uavs(self) -> int:
        return self.n

    def sample(self, rng: np.random.Generator) -> ScenarioSample:
        start = formation(self.start, self.n, self.spacing)
        goal = formation(self.goal, self.n, self.spacing)
        a = rng.uniform(0.0, 2.0 * math.pi)
        c, s = math.cos(a), math.sin(a)
        goal = goal @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T
        start = start + rng.uniform(-self.jitter, self.jitter, start.shape)
        goal = goal + rng.uniform(-self.jitter, self.jitter, goal.shape)
        start[:, 2] += self.altitude - start[:, 2].min()
        goal[:, 2] += self.altitude - goal[:, 2].min()
        if self.assignment == "sorted":
            order_s = np.lexsort((start[:, 2], start[:, 1], start[:, 0]))
            order_g = np.lexsort((goal[:, 2], goal[:, 1], goal[:, 0]))
            matched = np.empty_like(goal)
            matched[order_s] = goal[order_g]
            goal = matched
        else:
            goal = goal[rng.permutation(self.n)]
        return ScenarioSample(start=start, goal=goal, hovering=np.zeros(self.n, bool))
