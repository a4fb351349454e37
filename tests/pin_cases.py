"""Reference runs pinned before the plant/world/simulate restructuring.

``python tests/pin_cases.py`` rewrites ``tests/data/pinned_runs.json`` (only do that when a
change is meant to alter results); ``tests/test_sim.py`` replays every case and compares.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from quadmpc.control.base import StepInfo
from quadmpc.experiments.montecarlo import run_chunk
from quadmpc.experiments.montecarlo_config import MonteCarloConfig
from quadmpc.experiments.scenario import load_scenario, run_scenario
from quadmpc.references import Circle
from quadmpc.sim import SimResult, simulate
from quadmpc.vehicles.model import Quadrotor
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.plant import Actuators, Plant
from quadmpc.world.disturbances import Perturbation, SensorNoise, WeakMotor
from quadmpc.world.environment import World, perturbed_world
from quadmpc.world.forces import ConstantDisturbance, Wind

PINNED = Path(__file__).with_name("data") / "pinned_runs.json"
SCENARIOS = ("hover", "circle", "helix")
CONTROLLERS = ("mpc", "lqr", "pid")


class _ArrayPlant(Quadrotor):
    """The nominal plant through the general (numpy) path: ``f`` is overridden."""

    def f(self, x: Any, u: Any) -> Any:
        return super().f(x, u)


class _Wobble:
    """Open-loop input: hover plus a slow torque wobble (exercises every plant path)."""

    dt = 0.05

    def __init__(self) -> None:
        self.info = StepInfo()
        self.ubar = Quadrotor().hover_input()

    def reset(self) -> None:
        pass

    def step(self, t: float, x: Any, reference: Any) -> Any:
        return self.ubar + np.array([0.5 * np.sin(t), 0.01 * np.sin(2 * t),
                                     -0.01 * np.cos(1.5 * t), 0.002])


def digest(res: SimResult) -> dict[str, Any]:
    return {"exit_reason": res.exit_reason.value,
            "rmse": res.metrics["rmse"], "x_last": res.x[-1].tolist(),
            "x_mid": res.x[len(res.x) // 2].tolist(), "n": int(res.x.shape[0])}


def scenario_case(name: str, kind: str, **overrides: Any) -> SimResult:
    """Built-in scenario ``name`` with controller ``kind`` (and dotted overrides)."""
    sc = load_scenario(name, {"controller.kind": kind, **overrides})
    return run_scenario(sc)


def open_loop_case(which: str) -> SimResult:
    """Open-loop runs through each plant path (fast/general, lag, effectiveness, world)."""
    prm = QuadrotorParams()
    wind = Wind((2.0, -1.0, 0.0), (0.5, 0.5, 0.2), 2.0, 0.3, True, 7)
    pert = Perturbation(wind=wind, force=ConstantDisturbance((0.1, 0.0, -0.2), (0.0, 1e-3, 0.0)),
                        weak_motor=WeakMotor(2, 0.8), noise=SensorNoise(0.01, 0.01, 0.02, 0.01),
                        seed=5)
    x0 = np.zeros(12)
    x0[11] = -2.0
    ref = Circle(1.0, 0.5, (0.0, 0.0), -2.0)
    quad: Quadrotor = Quadrotor(prm)
    if which.startswith("general"):
        quad = _ArrayPlant(prm)
    saturation, effectiveness, tau = True, None, prm.motor_tau
    world = World()
    if "lag" in which:
        tau = 0.03
    if "world" in which:
        world = perturbed_world(pert)
        effectiveness = pert.weak_motor.vector() if pert.weak_motor is not None else None
    if "still_wind" in which:
        world = replace(world, disturbance=Wind((1.0, 0.5, 0.0), 0.3, 1.0, 0.2, False, 3))
    if "nosat" in which:
        saturation, effectiveness = False, (1.0, 0.9, 1.0, 1.0)
    plant = Plant(quad, Actuators(saturation, effectiveness, tau),  # type: ignore[arg-type]
                  linear="linear" in which)
    return simulate(plant, _Wobble(), ref, x0, 3.0, 0.05, world=world)


OPEN_LOOP = ("fast", "fast_lag", "fast_world", "fast_lag_world", "fast_still_wind",
             "fast_nosat", "general", "general_lag_world", "general_world", "linear",
             "linear_world")


def montecarlo_case(name: str, motor_tau: float | None = None) -> list[dict[str, Any]]:
    """Two perturbed Monte-Carlo draws of controller ``name`` (seed 2026, draws 3 and 4)."""
    return run_chunk((MonteCarloConfig(runs=5, seed=2026, motor_tau=motor_tau), name, [3, 4]))


MC_CONTROLLERS = ("mpc_offset_free", "pid_tuned")


def compute_all() -> dict[str, Any]:
    """Every pinned case: ``{case name: digest}``."""
    out: dict[str, Any] = {}
    for s in SCENARIOS:
        for c in CONTROLLERS:
            out[f"scenario/{s}/{c}"] = digest(scenario_case(s, c))
    out["scenario/circle/mpc/motor_lag"] = digest(scenario_case("circle", "mpc",
                                                                 **{"plant.motor_tau": 0.03}))
    out["scenario/circle/pid/motor_lag"] = digest(scenario_case("circle", "pid",
                                                                 **{"plant.motor_tau": 0.03}))
    out["scenario/circle/mpc/linear"] = digest(scenario_case("circle", "mpc",
                                                              **{"plant.model": "linear"}))
    out["scenario/hover/lqr/linear"] = digest(scenario_case("hover", "lqr",
                                                             **{"plant.model": "linear"}))
    for w in OPEN_LOOP:
        out[f"open_loop/{w}"] = digest(open_loop_case(w))
    for name in MC_CONTROLLERS:
        out[f"montecarlo/{name}"] = montecarlo_case(name)
    out["montecarlo/mpc_paper/motor_lag"] = montecarlo_case("mpc_paper", 0.03)
    return out


if __name__ == "__main__":
    data = compute_all()
    PINNED.parent.mkdir(exist_ok=True)
    PINNED.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(data)} cases to {PINNED}", file=sys.stderr)
