"""The committed PPO models, shipped with the package and addressable by name.

    dwenv eval --policy ppo:residual_orca_jet_sphere
    dwenv table1 --ppo residual_orca_sphere
    SB3Policy("residual_orca_jet_sphere")

Each model is ``<name>.zip`` (the SB3 PPO), ``<name>.json`` (its training arguments:
the residual's planner and shape, a handover's planner, the observation) and
``<name>_eval.csv`` (its held-out learning curve); README.md beside them gives their
figures.
"""

from __future__ import annotations

from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parent


def available() -> list[str]:
    """The names of the committed models."""
    return sorted(p.stem for p in MODELS_DIR.glob("*.zip"))


def resolve(model: str | Path) -> Path:
    """The ``.zip`` a model argument names: an existing file, else a committed model's name.

    Raises:
        ValueError: neither a file nor a committed model, naming both kinds of answer.
    """
    path = Path(model)
    for cand in (path, path.with_name(path.name + ".zip")):  # SB3 adds .zip the same way
        if cand.is_file():
            return cand
    if path.name == str(path) and (MODELS_DIR / f"{path.stem}.zip").is_file():
        return MODELS_DIR / f"{path.stem}.zip"  # a bare name: a committed model
    raise ValueError(f"model = {str(model)!r}: no such file and no committed model of that "
                     f"name; give the path of a saved SB3 PPO .zip or one of {available()}")
