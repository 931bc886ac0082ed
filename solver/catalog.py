"""The built-in logical scenarios, read from the package's data files (solver/maps/*.json).

Reading packaged, read-only data is the one exception to "no I/O in solver/": the definitions
are part of the code release, not of the environment.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources

from solver.scenario import Scenario, ScenarioError


@cache
def scenarios() -> dict[str, Scenario]:
    found: dict[str, Scenario] = {}
    for entry in resources.files("solver.maps").iterdir():
        if entry.name.endswith(".json"):
            scenario = Scenario.from_dict(json.loads(entry.read_text()))
            found[scenario.key] = scenario
    return found


def get(key: str) -> Scenario:
    try:
        return scenarios()[key]
    except KeyError:
        raise ScenarioError(
            f"unknown scenario {key!r}; known: {', '.join(sorted(scenarios()))}"
        ) from None
