"""Experiments: scenario files, the controller factory, sweeps and the paper reproduction."""

from .scenario import Scenario, apply_overrides, builtin_scenarios, load_scenario, run_scenario

__all__ = ["Scenario", "apply_overrides", "builtin_scenarios", "load_scenario", "run_scenario"]
