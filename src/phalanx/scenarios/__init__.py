"""Scenarios: TOML files in, validated frozen dataclasses out."""

from .loader import builtin_names, builtin_path, load_scenario, parse_scenario
from .schema import (
    MODES,
    Gains,
    LeaderSpec,
    Limits,
    MetricsConfig,
    RobotSpec,
    Scenario,
    ScenarioError,
    SimulationConfig,
)

__all__ = [
    "MODES",
    "Gains",
    "LeaderSpec",
    "Limits",
    "MetricsConfig",
    "RobotSpec",
    "Scenario",
    "ScenarioError",
    "SimulationConfig",
    "builtin_names",
    "builtin_path",
    "load_scenario",
    "parse_scenario",
]
