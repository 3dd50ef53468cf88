"""Scenario generators: each draws starts and goals from the generator it is given."""

from __future__ import annotations

from dwenv.scenarios.base import ScenarioSample
from dwenv.scenarios.library import (
    ExplicitScenario,
    Fig4Scenario,
    PaperScenario,
    RandomScenario,
    StackScenario,
    SwapScenario,
    SwarmScenario,
)
from dwenv.scenarios.placement import place_separated

SCENARIOS = {
    "paper": PaperScenario,
    "fig4": Fig4Scenario,
    "swap": SwapScenario,
    "stack": StackScenario,
    "random": RandomScenario,
    "swarm": SwarmScenario,
    "explicit": ExplicitScenario,
}


def make_scenario(name: str, **params):
    """Build a scenario by name with its parameters (``docs/SCENARIOS.md``)."""
    if name not in SCENARIOS:
        raise ValueError(f"scenario = {name!r}: must be one of {tuple(SCENARIOS)}")
    from dataclasses import fields

    allowed = sorted(f.name for f in fields(SCENARIOS[name]))
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(f"scenario_params for {name!r}: unknown key(s) {unknown}; "
                         f"allowed: {allowed}")
    return SCENARIOS[name](**params)


__all__ = [
    "SCENARIOS",
    "ExplicitScenario",
    "Fig4Scenario",
    "PaperScenario",
    "RandomScenario",
    "ScenarioSample",
    "StackScenario",
    "SwapScenario",
    "SwarmScenario",
    "make_scenario",
    "place_separated",
]
