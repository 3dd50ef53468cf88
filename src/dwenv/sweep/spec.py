"""A sweep's spec: which cells to run. A cell is one policy on one config, for K episodes.

A spec is TOML (or JSON, or a dict)::

    episodes = 100            # per cell
    seed = 0                  # episode k of every cell uses seed + k (cells are paired)
    policies = ["orca", "flocking"]
    planner_rule = "vehicle"  # or "paper" (Table 1's horizons)
    chunk = 50                # episodes per Ray task (a cell's work is split in chunks)

    [base]                    # EnvConfig overrides every cell shares (as --set / --config)
    scenario = "paper"

    [grid]                    # every combination of these (dotted keys reach nested fields)
    shape = ["sphere", "cylinder"]
    r_alpha = [0.3, 0.45, 0.6, 0.75]
    h_alpha = [0.6, 1.2, 1.8, 2.4]
    "downwash_params.force_model" = ["jet", "bounded"]

``grid`` may also be an array of tables (``[[grid]]``), whose cells are joined, or be
replaced by ``cells = [{...}, {...}]``, an explicit list. Inside a grid or a cell, the
keys ``policy`` and ``planner_rule`` choose the policy and its horizons, and keys under
``planner.`` set planner parameters (``"planner.tau" = [0.6, 1.2]``: ``OrcaParams``
fields for ORCA, ``FlockingParams`` for flocking); every other key is an ``EnvConfig``
field. Cells that fly the same thing are run once: a sphere ignores ``h_alpha``, so a
sphere cell's ``h_alpha`` is dropped before cells are compared.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path

from dwenv.overrides import build_config, flatten, merge
from dwenv.policy import PLANNER_RULES
from dwenv.provenance import config_hash, config_record

SPEC_KEYS = ("episodes", "seed", "policies", "planner_rule", "chunk", "base", "grid", "cells")


def _nest(flat: dict) -> dict:
    """``{"a.b": 1, "c": 2}`` -> ``{"a": {"b": 1}, "c": 2}``."""
    out: dict = {}
    for key, value in flat.items():
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = value
    return out


@dataclass(frozen=True)
class Cell:
    """One policy on one config for ``episodes`` episodes from ``seed``.

    Attributes:
        policy: A policy name (``orca``, ``orca_jet``, ``flocking``, ``nav``, ``ppo:NAME``).
        planner_rule: The scripted planners' horizons, ``"vehicle"`` or ``"paper"``.
        overrides: EnvConfig overrides (nested dicts), ``base`` included.
        planner: Planner parameters (``OrcaParams`` / ``FlockingParams`` fields).
        episodes: Episodes in the cell.
        seed: Episode k uses ``seed + k``.
    """

    policy: str
    planner_rule: str
    overrides: dict
    planner: dict
    episodes: int
    seed: int

    def config(self):
        """The cell's :class:`~dwenv.config.EnvConfig` (validated)."""
        return build_config({}, self.overrides)

    @property
    def key(self) -> str:
        """8 hex digits naming the cell: a hash of what it flies, not of its label."""
        return config_hash(self.policy, self.planner_rule, self.planner,
                           config_record(self.config()), self.episodes, self.seed)

    def label(self) -> dict:
        """The cell's varying settings, flat (``{"policy": ..., "r_alpha": ...}``); a
        mixed fleet as one ``fleet`` entry, its :func:`~dwenv.config.fleet_label` (its
        counts alone would not tell two orders of one mix apart)."""
        over = flatten(self.overrides)
        if self.overrides.get("fleet") is not None:
            from dwenv.config import fleet_label

            over = {k: v for k, v in over.items() if k != "fleet" and not k.startswith("fleet.")}
            over["fleet"] = fleet_label(self.config().fleet)
        return {"policy": self.policy, "planner_rule": self.planner_rule, **over,
                **{f"planner.{k}": v for k, v in self.planner.items()}}


@dataclass(frozen=True)
class SweepSpec:
    """A parsed spec (see the module docstring)."""

    episodes: int = 100
    seed: int = 0
    policies: tuple = ("orca",)
    planner_rule: str = "vehicle"
    chunk: int = 50
    base: dict = field(default_factory=dict)
    grid: tuple = ()
    cells: tuple = ()

    def __post_init__(self) -> None:
        for name, lo in (("episodes", 1), ("seed", 0), ("chunk", 1)):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= lo):
                raise ValueError(f"sweep spec: {name} = {v!r}: must be an integer >= {lo}")
        if self.planner_rule not in PLANNER_RULES:
            raise ValueError(f"sweep spec: planner_rule = {self.planner_rule!r}: must be one of "
                             f"{PLANNER_RULES}")
        if not self.policies or not all(isinstance(p, str) for p in self.policies):
            raise ValueError(f"sweep spec: policies = {list(self.policies)!r}: must be a "
                             "non-empty list of policy names")
        for g in self.grid:
            for key, values in g.items():
                if not isinstance(values, list) or not values:
                    raise ValueError(f"sweep spec: grid key {key!r} = {values!r}: must be a "
                                     "non-empty list of values")

    @classmethod
    def from_dict(cls, data: dict) -> SweepSpec:
        unknown = sorted(set(data) - set(SPEC_KEYS))
        if unknown:
            raise ValueError(f"sweep spec: unknown key(s) {unknown}; allowed: {list(SPEC_KEYS)}")
        grid = data.get("grid", ())
        grid = (grid,) if isinstance(grid, dict) else tuple(grid)
        policies = data.get("policies", cls.policies)
        policies = (policies,) if isinstance(policies, str) else tuple(policies)
        return cls(episodes=data.get("episodes", cls.episodes), seed=data.get("seed", cls.seed),
                   policies=policies, planner_rule=data.get("planner_rule", cls.planner_rule),
                   chunk=data.get("chunk", cls.chunk), base=dict(data.get("base", {})),
                   grid=tuple(flatten(g) for g in grid),
                   cells=tuple(flatten(c) for c in data.get("cells", ())))

    def expand(self) -> list[Cell]:
        """Every cell, in the spec's order, each once (the first of any equal ones)."""
        points: list[dict] = []
        for g in self.grid:
            keys = list(g)
            points += [dict(zip(keys, combo, strict=True))
                       for combo in itertools.product(*(g[k] for k in keys))]
        points += [dict(c) for c in self.cells]
        if not points:
            points = [{}]
        out, seen = [], set()
        for point in points:
            policies = [point.pop("policy")] if "policy" in point else list(self.policies)
            rule = point.pop("planner_rule", self.planner_rule)
            planner = {k[len("planner."):]: point.pop(k) for k in list(point)
                       if k.startswith("planner.")}
            over = merge(self.base, _nest(point))
            if over.get("shape", "sphere") == "sphere":
                over.pop("h_alpha", None)  # a sphere ignores it: equal cells run once
            for policy in policies:
                cell = Cell(policy, rule, over, planner, self.episodes, self.seed)
                cell.config()  # refuse a bad override now, naming it
                if cell.key not in seen:
                    seen.add(cell.key)
                    out.append(cell)
        return out


def load_spec(source: str | Path | dict) -> SweepSpec:
    """A :class:`SweepSpec` from a TOML or JSON file, or a dict."""
    if isinstance(source, dict):
        return SweepSpec.from_dict(source)
    path = Path(source)
    if not path.is_file():
        what = "a folder, not a file" if path.is_dir() else "no such file"
        raise ValueError(f"sweep spec {str(path)!r}: {what}")
    if path.suffix == ".toml":
        import tomllib

        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"sweep spec {str(path)!r}: {exc}") from None
    elif path.suffix == ".json":
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"sweep spec {str(path)!r}: {exc}") from None
    else:
        raise ValueError(f"sweep spec {str(path)!r}: must end in .toml or .json")
    return SweepSpec.from_dict(data)

