"""Scenarios: TOML files describing a drilling run, with inheritance, overrides and validation.

>>> from drillsim.scenario import load_scenario, scenario_value
>>> sc = load_scenario("fig9", overrides=("bit.wob_initial=52e3",))
>>> scenario_value(sc, "bit.wob_initial")
52000.0

Every key, its unit, default and range is in :data:`SCHEMA`.
"""

from .loader import (
    SCENARIO_DIR,
    ScenarioError,
    load_scenario,
    scenario_value,
    schedule_arrays,
    shipped_scenarios,
)
from .schema import SCHEMA, Field
from .writer import scenario_toml

__all__ = [
    "load_scenario",
    "ScenarioError",
    "shipped_scenarios",
    "schedule_arrays",
    "SCHEMA",
    "Field",
    "scenario_value",
    "SCENARIO_DIR",
    "scenario_toml",
]
