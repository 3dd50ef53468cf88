"""Config overrides from the command line or a file: ``--set KEY=VALUE`` and ``--config FILE``.

Keys name :class:`~dwenv.config.EnvConfig` fields; a dot reaches into the nested ones:
``scenario_params.n_hover=5``, ``downwash_params.force_model=gpd``, ``quad.att_omega=40``,
``reward.collision=-20``. A value is read as JSON where it parses (``5``, ``0.3``,
``true``, ``null``, ``[1, 2]``, ``{"a": 1}``) and as a string otherwise (``gpd``). A
file is TOML (``.toml``) or JSON (``.json``) holding the same keys, nested tables for
the nested fields. Everything ends in ``EnvConfig``'s own validation; an unknown key
is refused with the allowed ones listed.
"""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any

# EnvConfig fields whose value is a dataclass or a dict that dotted keys reach into.
NESTED = ("scenario_params", "downwash_params", "quad", "reward")


def parse_value(text: str) -> Any:
    """JSON where it parses, else the string itself."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_sets(items: list[str] | None, flag: str = "--set",
               example: str = "scenario_params.n_hover=5") -> dict[str, Any]:
    """``["a=1", "b.c=x"]`` -> ``{"a": 1, "b": {"c": "x"}}``; errors name ``flag`` (and
    show ``example``)."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"{flag} {item!r}: expected KEY=VALUE, for example "
                             f"{flag} {example}")
        _put(out, key.split("."), parse_value(value.strip()), f"{flag} {item!r}")
    return out


def _put(tree: dict, path: list[str], value: Any, item: str) -> None:
    for part in path[:-1]:
        node = tree.setdefault(part, {})
        if not isinstance(node, dict):
            raise ValueError(f"{item}: {part!r} already has the value {node!r}")
        tree = node
    tree[path[-1]] = value


def load_config_file(path: str | Path, flag: str = "--config") -> dict[str, Any]:
    """The overrides in a TOML or JSON file; errors name it as ``flag`` gave it."""
    path = Path(path)
    if not path.is_file():
        what = "a folder, not a file" if path.is_dir() else "no such file"
        raise ValueError(f"{flag} {str(path)!r}: {what}")
    text = path.read_text()
    if path.suffix == ".toml":
        try:
            import tomllib
        except ModuleNotFoundError:  # Python 3.10
            raise ValueError(f"{flag} {str(path)!r}: TOML needs Python >= 3.11; "
                             "use a .json file") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{flag} {str(path)!r}: {exc}") from None
    elif path.suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{flag} {str(path)!r}: {exc}") from None
    else:
        raise ValueError(f"{flag} {str(path)!r}: must end in .toml or .json")
    if not isinstance(data, dict):
        raise ValueError(f"{flag} {str(path)!r}: must hold a table of settings")
    return data


def json_value(text: str):
    """An argparse type for a flag that takes JSON (``--net-arch '[64, 64]'``); a bad
    value reads ``invalid JSON value: '...'``, the type named by this function's name."""
    return json.loads(text)


json_value.__name__ = "JSON"


def merge(base: dict, extra: dict) -> dict:
    """``extra`` over ``base``, nested dicts merged key by key."""
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def check_keys(overrides: dict) -> None:
    """Refuse unknown top-level or nested keys, listing the allowed ones."""
    from dwenv.config import EnvConfig, RewardWeights
    from dwenv.physics import DownwashParams, QuadrotorParams

    known = {f.name for f in fields(EnvConfig)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise ValueError(f"unknown EnvConfig field(s) {unknown}; allowed: {sorted(known)}")
    for name, cls in (("downwash_params", DownwashParams), ("quad", QuadrotorParams),
                      ("reward", RewardWeights)):
        sub = overrides.get(name)
        if isinstance(sub, dict):
            allowed = {f.name for f in fields(cls)}
            bad = sorted(set(sub) - allowed)
            if bad:
                raise ValueError(f"unknown {name} field(s) {bad}; allowed: {sorted(allowed)}")


def build_config(base: dict | None = None, overrides: dict | None = None):
    """An :class:`~dwenv.config.EnvConfig` from keyword defaults and overrides.

    Nested dicts for ``downwash_params``, ``quad`` and ``reward`` become their
    dataclasses (``EnvConfig`` does that itself); ``scenario_params`` stays a dict.
    """
    from dwenv.config import EnvConfig

    kwargs = merge(base or {}, overrides or {})
    check_keys(kwargs)
    return EnvConfig(**kwargs)


def flatten(tree: dict, prefix: str = "") -> dict:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}``, in the tree's order (TOML's dotted keys
    arrive nested)."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def labelled(name: str, overrides: dict) -> str:
    """``name``, with the overrides (or planner parameters) it flies with where it has
    any: ``orca (shape=cylinder, r_alpha=0.4)``, ``orca (tau=0.3)``."""
    if not overrides:
        return name
    return f"{name} ({', '.join(f'{k}={v}' for k, v in flatten(overrides).items())})"
