"""Shield: ORCA as a safety filter over a learned policy's actions.

A learned policy asks for an acceleration ``a`` (its normalised action times ``a_max``,
the norm limited as the env limits it). The shield reads that as a wish for the velocity
``v + a / velocity_gain`` (the one the env's velocity loop would reach in one time
constant) and hands it to ORCA as the preferred velocity, with the shield's own shape
and a short horizon. Where the wish satisfies every neighbour's ORCA half-space, the
policy's action is flown as it is, bit for bit; where it does not, ORCA's velocity
nearest the wish is tracked as the scripted planners track theirs,
``velocity_gain * (v_new - v)``. ORCA's speed limit is lifted (the LP's ball is
``UNBOUNDED`` m/s): only the half-spaces bind, so the shield changes nothing but the
approaches that would break them. Unlike a handover (:mod:`dwenv.handover`), which gives
the last metres to a planner, a shield acts wherever a neighbour is close, and only then
(docs/RL.md, "A shield over the network").

It filters; it does not guarantee. ORCA's proof assumes velocities change at once, and
a quadrotor needs its response time (1.26 s for the paper vehicle) to change its own: a
pair flying straight at each other stays apart under the default 0.5 s horizon at 0.5
m/s (0.31 m between centres at the closest) but touches at 0.75-1.5 m/s (0.22 m); with a
1.26 s horizon it stays apart up to 1.0 m/s (0.36 m). The shorter horizon was kept
because it succeeds more often on the paper scenario, where it filters less of the
network's flight (docs/RL.md). A shield that leads (``ShieldSpec.lead``: half-spaces
built from ``p + lead v``) starts filtering a fast pair earlier, by its closing speed
times ``lead``: 0.15 s keeps the head-on pair apart at 0.5-1.5 m/s (0.35-0.38 m), 0.25 s
(``distilled_sets_shield_comp_yield_lead``, chosen on the paper scenario) up to 0.75 m/s
and to 0.27-0.28 m beyond.

What to keep apart depends on the force law. Under the measured jet a UAV can fly over
another (the push never beats ``a_max``); under the paper's literal law one pass within
0.5 m flips the UAV below (``dwenv overflight``). A spec's ``strong_jet`` is a second
shield flown instead wherever the downwash in use can out-push the vehicle
(``EnvConfig.strong_downwash``); the committed ``distilled_sets_shield_strong`` keeps an
upright cylinder of 0.40 m by 3.0 m there, and flies ``distilled_sets_shield`` bit for
bit under the measured jet (``distilled_sets_shield_comp`` adds push
compensation: :mod:`dwenv.compensation`). In a mixed fleet where only some pairs of
vehicles out-push one another, ``strong_pairs`` flies ``strong_jet`` for those pairs
alone (``distilled_sets_shield_comp_yield_lead_brake_sized_pairs``; model (a) is that
entry with its altitude and goal-distance readings capped, ``EnvConfig.altitude_cap``
and ``goal_cap``, a speed governor far from the goal, :mod:`dwenv.governor`, and a
ground barrier, :mod:`dwenv.floor`: ``..._capped_goal_governed_floor``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dwenv.physics.vehicles import VEHICLES
from dwenv.shapes import Shape
from dwenv.validation import check_entry, check_int, check_non_negative, check_positive

UNBOUNDED = 1e3  # m/s: ORCA's speed ball, far beyond any wish (a_max / gain + v)
CHANGED = 1e-9  # m/s: a velocity ORCA moved by more than this is the shield's


@dataclass(frozen=True)
class ShieldSpec:
    """The ORCA filter that keeps a learned policy's UAVs apart.

    Attributes:
        shape: The pair's interaction shape (combined radius; a cylinder's combined
            height), a :class:`dwenv.Shape`; default a sphere of 0.35 m, just outside
            the 0.30 m at which two paper UAVs touch.
        tau: ORCA's time horizon, s (> 0): how far ahead a closing pair is filtered.
        neighbor_dist: Neighbours are searched within this centre distance, m.
        max_neighbors: At most this many (nearest first) give a half-space.
        strong_jet: The shield flown instead where the downwash in use can push a
            hovering UAV harder than ``a_max`` (``EnvConfig.strong_downwash``: the
            ``"bounded"`` and ``"paper"`` laws, not the measured jet, unless a mixed
            fleet's heavier vehicle out-pushes a lighter one), for example a tall
            cylinder that keeps UAVs from flying over one another; ``None`` (default):
            this shield under every law. It has no ``strong_jet`` of its own.
        lead: s (>= 0): the half-spaces are built from where the UAVs will be ``lead``
            s on at their present velocities, ``p + lead v``, not from where they are: a
            quadrotor's velocity answers a new command only once its attitude has turned
            (``att_omega``, ``att_zeta`` of :class:`dwenv.QuadrotorParams`) and its
            velocity loop has followed, so a closing pair's avoidance can begin only
            from there. A pair then looks closer by its closing speed times ``lead`` and
            is filtered earlier the faster it closes. Within ``lead`` of its closest
            approach a pair looks as if it had passed it, and is left alone: too late
            for the vehicle to answer anyway, but a pair flying exactly head-on at 1-1.5
            m/s each then still touches (module docstring). 0 (default): ORCA's own
            rule, the present positions.
        sized_for: The vehicle profile ``shape`` is given for (a name in
            ``dwenv.physics.vehicles.VEHICLES``): flown with other vehicles, the shape
            is sized for each pair of them, its radius by their contact distance and a
            cylinder's extent below and above a UAV by how deep each one's jet
            out-pushes the other
            (:meth:`dwenv.EnvConfig.sized_shape`); with the reference vehicle alone it is
            ``shape``, the same floats. ``None`` (default): ``shape`` for every vehicle.
        strong_pairs: With a ``strong_jet``, in a mixed fleet where only some pairs of
            vehicles out-push one another (:attr:`dwenv.EnvConfig.strong_pairs`), those
            pairs fly ``strong_jet`` (its shape, horizon and lead) and the others this
            shield, in one ORCA call (:class:`dwenv.baselines.orca.PairOverride`; the
            neighbours this shield's). False (default): ``strong_jet`` for every pair
            once any pair is strong.
    """

    shape: Shape = Shape("sphere", 0.35)
    tau: float = 0.5
    neighbor_dist: float = 2.0
    max_neighbors: int = 10
    strong_jet: ShieldSpec | None = None
    lead: float = 0.0
    sized_for: str | None = None
    strong_pairs: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.shape, Shape):
            raise ValueError(f"ShieldSpec.shape = {self.shape!r}: must be a dwenv.Shape")
        for name in ("tau", "neighbor_dist"):
            check_positive("ShieldSpec", name, getattr(self, name))
        check_int("ShieldSpec", "max_neighbors", self.max_neighbors, 1)
        check_non_negative("ShieldSpec", "lead", self.lead)
        if self.sized_for is not None and not (isinstance(self.sized_for, str)
                                               and self.sized_for in VEHICLES):
            raise ValueError(f"ShieldSpec.sized_for = {self.sized_for!r}: must be None or "
                             f"one of {sorted(VEHICLES)}")
        if self.strong_jet is not None and not (isinstance(self.strong_jet, ShieldSpec)
                                                and self.strong_jet.strong_jet is None):
            raise ValueError(f"ShieldSpec.strong_jet = {self.strong_jet!r}: must be None or a "
                             "ShieldSpec without a strong_jet of its own")
        if not isinstance(self.strong_pairs, bool):
            raise ValueError(f"ShieldSpec.strong_pairs = {self.strong_pairs!r}: must be True "
                             "or False")
        if self.strong_pairs and (self.strong_jet is None or self.strong_jet.strong_pairs):
            raise ValueError("ShieldSpec.strong_pairs = True needs a strong_jet (without "
                             "strong_pairs of its own)")

    def for_config(self, config) -> ShieldSpec:
        """The shield flown under ``config``: ``strong_jet`` where its downwash is strong
        (``config.strong_downwash``) and one is given, else this one; this one, with
        ``strong_jet`` for some pairs (:meth:`pair_override`), where ``strong_pairs``
        and only some pairs are strong."""
        if self.strong_jet is not None and config.strong_downwash:
            if self.strong_pairs and self._some_pairs(config):
                return self
            return self.strong_jet
        return self

    def _some_pairs(self, config) -> bool:
        table = config.strong_pairs
        return table is not None and not bool(table.all())

    def pair_override(self, config):
        """The :class:`~dwenv.baselines.orca.PairOverride` that flies ``strong_jet`` for
        the strong pairs of ``config``'s fleet (``strong_pairs``, some pairs strong);
        ``None`` elsewhere."""
        if not (self.strong_pairs and config.strong_downwash and self._some_pairs(config)):
            return None
        cache = config.__dict__.setdefault("_pair_overrides", {})  # built once per config
        if self not in cache:
            from dwenv.baselines.orca import PairOverride

            strong = self.strong_jet
            shape, columns = _sized(config, strong)
            kind = None if columns is not None else config.pair_jet_columns.kind
            cache[self] = PairOverride(use=config.strong_pairs, shape=shape, tau=strong.tau,
                                       lead=strong.lead - self.lead, columns=columns,
                                       kind=kind)
        return cache[self]

    @classmethod
    def from_dict(cls, data: dict) -> ShieldSpec:
        """From a model's ``"shield"`` entry: ``{"shape": {"kind", "r_alpha", "h_alpha"},
        "tau", "neighbor_dist", "max_neighbors", "strong_jet": {...}, "lead", "sized_for",
        "strong_pairs"}``
        (absent keys: the defaults; ``"strong_jet"`` an entry of the same kind, without
        its own)."""
        check_entry("shield", data, {"shape", "tau", "neighbor_dist", "max_neighbors",
                                     "strong_jet", "lead", "sized_for", "strong_pairs"})
        kw = {k: v for k, v in data.items() if k not in ("shape", "strong_jet")}
        if data.get("strong_jet") is not None:
            kw["strong_jet"] = cls.from_dict(data["strong_jet"])
        if "shape" in data:
            shape = data["shape"]
            if not isinstance(shape, dict):
                raise ValueError(f"shield.shape = {shape!r}: must be a dict of kind, "
                                 "r_alpha, h_alpha")
            try:
                kw["shape"] = Shape(**shape)
            except TypeError as err:
                raise ValueError(f"shield.shape = {shape!r}: {err}; its keys are kind, "
                                 "r_alpha, h_alpha") from None
        return cls(**kw)

    def to_dict(self) -> dict:
        s = self.shape
        out = {"shape": {"kind": s.kind, "r_alpha": s.r_alpha, "h_alpha": s.h_alpha},
               "tau": self.tau, "neighbor_dist": self.neighbor_dist,
               "max_neighbors": self.max_neighbors}
        if self.strong_jet is not None:
            out["strong_jet"] = self.strong_jet.to_dict()
        if self.lead:  # older entries (no lead) stay as they were
            out["lead"] = self.lead
        if self.sized_for is not None:
            out["sized_for"] = self.sized_for
        if self.strong_pairs:
            out["strong_pairs"] = True
        return out


def _sized(config, spec: ShieldSpec):
    """``(shape, PairColumns or None)``: the shape ``spec`` flies under ``config``, sized
    for its vehicles where ``spec.sized_for`` says so."""
    if spec.sized_for is None:
        return spec.shape, None
    sized = config.sized_shape(spec.shape, spec.sized_for)
    if isinstance(sized, Shape):
        return sized, None
    return spec.shape, sized


def shield_actions(config, state, action: np.ndarray, spec: ShieldSpec) -> np.ndarray:
    """The actions flown: ``action`` (``(B, N, 3)``, normalised, in [-1, 1]) where its
    velocity wish keeps every ORCA half-space of ``spec``, ORCA's nearest velocity
    tracked where it does not (``spec.strong_jet`` in its place where the downwash is
    strong, :meth:`ShieldSpec.for_config`). Needs ``config.action_type ==
    "acceleration"``."""
    from dwenv.baselines.orca import orca_velocities
    from dwenv.policy import acceleration_to_action

    if config.action_type != "acceleration":
        raise ValueError(f"action_type = {config.action_type!r}: the shield reads "
                         "acceleration actions (action_type='acceleration')")
    action = np.asarray(action, dtype=np.float64)
    vel = state.uav.vel
    acc = action * config.a_max
    norm = np.linalg.norm(acc, axis=-1, keepdims=True)
    acc = acc * np.minimum(1.0, config.a_max / np.maximum(norm, 1e-300))  # as the env limits it
    wish = vel + acc / config.velocity_gain
    override = spec.pair_override(config)
    spec = spec.for_config(config)
    pos = state.uav.pos + spec.lead * vel if spec.lead else state.uav.pos
    shape, pairs = _sized(config, spec)
    new, _ = orca_velocities(pos, vel, wish, shape, UNBOUNDED, spec.tau,
                             spec.tau, spec.neighbor_dist, spec.max_neighbors, None,
                             state.neighbor_memo, shape_pairs=pairs, override=override)
    moved = np.linalg.norm(new - wish, axis=-1) > CHANGED
    filtered = acceleration_to_action(config, config.velocity_gain * (new - vel))
    return np.where(moved[..., None], filtered, action)
