"""The committed PPO models, shipped with the package and addressable by name.

    dwenv eval --policy ppo:residual_orca_jet_sphere
    dwenv table1 --ppo residual_orca_sphere
    SB3Policy("residual_orca_jet_sphere")

Each model is ``<name>.json`` (its training arguments: the residual's planner and
shape, a handover's planner or a shield, the observation), ``<name>_eval.csv`` (its
held-out learning curve) and its weights: ``<name>.zip`` (the SB3 PPO), or, for a model
that flies another's network under other settings, a ``"weights"`` entry in its json
naming that model (``"weights": "distilled_sets"``), so that one network ships once.
README.md beside them gives their figures.
"""

from __future__ import annotations

import json
from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parent


def _weights_of(name: str) -> str | None:
    """The committed model whose ``.zip`` a committed model flies: its own name where it
    has one, its json's ``"weights"`` entry where it has not; ``None``: no such model."""
    if (MODELS_DIR / f"{name}.zip").is_file():
        return name
    entry = MODELS_DIR / f"{name}.json"
    if not entry.is_file():
        return None
    other = json.loads(entry.read_text()).get("weights")
    if other is None:
        return None
    if not (isinstance(other, str) and (MODELS_DIR / f"{other}.zip").is_file()):
        raise ValueError(f"{entry}: weights = {other!r} must name a committed model with its "
                         "own .zip")
    return other


def available() -> list[str]:
    """The names of the committed models."""
    names = {p.stem for p in MODELS_DIR.glob("*.zip")}
    names |= {p.stem for p in MODELS_DIR.glob("*.json") if _weights_of(p.stem)}
    return sorted(names)


def committed_name(model: str | Path) -> str | None:
    """The committed model a bare name (``"m"`` or ``"m.zip"``) means, unless a file of
    that name exists (a path wins); ``None`` for paths and unknown names."""
    path = Path(model)
    if path.name != str(path) or any(c.is_file() for c in (path, path.with_name(
            path.name + ".zip"))):
        return None
    stem = path.stem if path.suffix == ".zip" else path.name
    return stem if _weights_of(stem) else None


def resolve(model: str | Path) -> Path:
    """The ``.zip`` a model argument names: an existing file, else a committed model's
    weights (for a model that flies another's network, that network's ``.zip``).

    Raises:
        ValueError: neither a file nor a committed model, naming both kinds of answer.
    """
    path = Path(model)
    for cand in (path, path.with_name(path.name + ".zip")):  # SB3 adds .zip the same way
        if cand.is_file():
            return cand
    name = committed_name(model)
    if name is not None:
        return MODELS_DIR / f"{_weights_of(name)}.zip"
    if path.is_dir():  # a run's folder: say which file in it to give
        inside = sorted(p.name for p in path.glob("*.zip"))
        hint = f"one of its {inside}" if inside else "the .zip of a saved SB3 PPO"
        raise ValueError(f"model = {str(model)!r}: is a folder; give {hint} (a training run "
                         "saves final.zip)")
    raise ValueError(f"model = {str(model)!r}: no such file and no committed model of that "
                     f"name; give the path of a saved SB3 PPO .zip or one of {available()}")


def describe(model: str | Path) -> Path:
    """The file holding a model's training arguments: a committed model's own
    ``<name>.json`` (also where it flies another's weights), else the json beside the
    ``.zip`` that :func:`resolve` finds."""
    name = committed_name(model)
    if name is not None:
        return MODELS_DIR / f"{name}.json"
    return resolve(model).with_suffix(".json")


# the layers a committed model's json may put over its network, in the order they act
LAYERS = ("residual_base", "handover", "shield", "compensation", "goal_yield", "braking",
          "governor", "ground_barrier")


def catalogue() -> list[dict]:
    """One entry per committed model (``dwenv models``): its name, the model whose
    ``.zip`` it flies and that file's size, the layers its json puts over the network
    (``residual_base`` names the planner a residual corrects), the neighbours it
    observes, the altitude and the goal distance its observation is capped at (``None``:
    not capped) and the control steps it holds each action for."""
    out = []
    for name in available():
        args = json.loads((MODELS_DIR / f"{name}.json").read_text()) if (
            MODELS_DIR / f"{name}.json").is_file() else {}
        weights = _weights_of(name)
        layers = [k if k != "residual_base" else f"residual on {args[k]}"
                  for k in LAYERS if args.get(k)]
        out.append({"name": name, "weights": weights,
                    "size_mb": round((MODELS_DIR / f"{weights}.zip").stat().st_size / 1e6, 2),
                    "layers": layers, "n_neighbors": args.get("n_neighbors"),
                    "altitude_cap": (args.get("env") or {}).get(
                        "altitude_cap", args.get("altitude_cap")),
                    "goal_cap": (args.get("env") or {}).get("goal_cap", args.get("goal_cap")),
                    "action_repeat": args.get("action_repeat", 1)})
    return out
