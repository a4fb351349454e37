"""Experiments: scenario files, the controller factory, sweeps and the paper reproduction
(:func:`quadmpc.experiments.reproduce.reproduce`)."""

from quadmpc.experiments.scenario import (
           Scenario,
           apply_overrides,
           builtin_scenarios,
           load_scenario,
           run_scenario,
)
from quadmpc.experiments.sweep import SweepResult, map_tasks, run_sweep

__all__ = ["Scenario", "SweepResult", "apply_overrides", "builtin_scenarios", "load_scenario",
           "map_tasks", "run_scenario", "run_sweep"]
