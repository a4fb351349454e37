"""Experiments: scenario files, the controller factory, sweeps, Monte-Carlo campaigns and the
paper reproduction (:func:`quadmpc.experiments.reproduce.reproduce`)."""

from quadmpc.experiments.factory import available_controllers, build_controller
from quadmpc.experiments.montecarlo import CampaignResult, run_campaign
from quadmpc.experiments.montecarlo_config import MonteCarloConfig
from quadmpc.experiments.parallel import map_tasks
from quadmpc.experiments.scenario import Scenario, builtin_scenarios, load_scenario, run_scenario
from quadmpc.experiments.sweep import SweepResult, run_sweep

__all__ = ["CampaignResult", "MonteCarloConfig", "Scenario", "SweepResult",
           "available_controllers", "build_controller", "builtin_scenarios", "load_scenario",
           "map_tasks", "run_campaign", "run_scenario", "run_sweep"]
