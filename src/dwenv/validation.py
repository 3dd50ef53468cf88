"""Validation helpers shared by every config dataclass: each error names the owner,
the field, the bad value and the allowed range."""

from __future__ import annotations

import math
import operator


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_positive(owner: str, name: str, value) -> None:
    """A finite number > 0."""
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        raise ValueError(f"{owner}.{name} = {value!r}: must be a finite number > 0")


def check_non_negative(owner: str, name: str, value) -> None:
    """A finite number >= 0."""
    if not (_is_number(value) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{owner}.{name} = {value!r}: must be a finite number >= 0")


def check_entry(entry: str, data, allowed: set) -> dict:
    """A json entry (``"shield"``, ``"compensation"``, ...) read into a dataclass: a dict
    whose keys are among ``allowed``; returns it."""
    if not isinstance(data, dict):
        raise ValueError(f"{entry} = {data!r}: must be a dict with keys "
                         f"{', '.join(sorted(allowed))}")
    unknown = set(data) - allowed
    if unknown:
        raise ValueError(f"{entry} has unknown key(s) {sorted(unknown)}: allowed are "
                         f"{', '.join(sorted(allowed))}")
    return data


def check_finite(owner: str, name: str, value) -> None:
    """A finite number."""
    if not (_is_number(value) and math.isfinite(value)):
        raise ValueError(f"{owner}.{name} = {value!r}: must be a finite number")


def check_int(owner: str, name: str, value, minimum: int) -> None:
    """An integer >= minimum."""
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= minimum):
        raise ValueError(f"{owner}.{name} = {value!r}: must be an integer >= {minimum}")


def check_seed(name: str, value, optional: bool = True) -> int | None:
    """A seed as numpy's generators take it: an integer >= 0 (a numpy integer too, as
    ``rng.integers`` gives), or ``None`` where ``optional``. Returns it as an ``int``."""
    if value is None and optional:
        return None
    try:
        seed = operator.index(value)  # int and numpy integers, not floats or strings
    except TypeError:
        seed = -1
    if isinstance(value, bool) or seed < 0:
        allowed = "None or an integer >= 0" if optional else "an integer >= 0"
        raise ValueError(f"{name} = {value!r}: must be {allowed}")
    return seed


def check_bool(owner: str, name: str, value) -> None:
    """True or False."""
    if not isinstance(value, bool):
        raise ValueError(f"{owner}.{name} = {value!r}: must be True or False")


def check_choice(owner: str, name: str, value, allowed: tuple) -> None:
    """One of ``allowed``."""
    if value not in allowed:
        raise ValueError(f"{owner}.{name} = {value!r}: must be one of {allowed}")


def check_optional_positive(owner: str, name: str, value) -> None:
    """None or a finite number > 0."""
    if value is not None and not (_is_number(value) and math.isfinite(value) and value > 0):
        raise ValueError(f"{owner}.{name} = {value!r}: must be None or a finite number > 0")


def check_optional_share(owner: str, name: str, value) -> None:
    """None or a number in [0, 1]."""
    if value is not None and not (_is_number(value) and 0.0 <= value <= 1.0):
        raise ValueError(f"{owner}.{name} = {value!r}: must be None or a share in [0, 1]")
