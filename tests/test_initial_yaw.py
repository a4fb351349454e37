"""The MPC recovers from any initial heading on every vehicle preset.

The campaign draws the initial yaw over ±180° together with a tilt and a position offset;
the MPC's linear model holds the heading fixed over its prediction, so a small vehicle that
turned at its full yaw authority (the Crazyflie reached 10 rad/s within 0.2 s) rotated its
tilt under the model and flipped. The vehicle state box caps the yaw rate
(:func:`quadmpc.constraints.vehicle_state_box`, ``max_yaw_rate``); here every preset flies
a sweep of initial yaws over the whole circle, each with a campaign draw's tilt and offset,
in an unperturbed world, and tracks every time.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from quadmpc import vehicles
from quadmpc.constraints import vehicle_state_box
from quadmpc.experiments.montecarlo import DrawOutcome, draw_spec
from quadmpc.experiments.montecarlo_config import MonteCarloConfig, draw
from quadmpc.experiments.tasks import run_spec

YAWS_DEG = (-180.0, -135.0, -90.0, -45.0, 30.0, 90.0, 135.0, 179.0)


def _calm(d: object, yaw: float) -> object:
    """Draw ``d`` with its start's yaw set to ``yaw`` [rad] and no perturbation."""
    x0 = list(d.x0)  # type: ignore[attr-defined]
    x0[2] = yaw
    return dataclasses.replace(d, x0=tuple(x0), mass_scale=1.0,  # type: ignore[type-var]
                               inertia_scale=(1.0, 1.0, 1.0), wind_velocity=(0.0, 0.0, 0.0),
                               gust_std=(0.0, 0.0, 0.0), weak_effectiveness=1.0)


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", vehicles.names())
def test_every_initial_heading_is_recovered(vehicle: str) -> None:
    cfg = MonteCarloConfig(runs=len(YAWS_DEG), seed=0, vehicle=vehicle, duration=8.0,
                           controllers=("mpc_offset_free",))
    outcome = DrawOutcome.of(cfg)
    lost = []
    for i, yaw in enumerate(YAWS_DEG):
        d = _calm(draw(cfg, i), math.radians(yaw))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rec = run_spec(draw_spec(cfg, "mpc_offset_free", i, d, outcome))
        assert rec.error is None, rec.error
        if not rec.metrics["tracked"]:
            lost.append((yaw, rec.metrics["exit_reason"], rec.metrics["t_end"]))
    assert not lost, f"{vehicle}: lost the flights starting at (yaw °, exit, t) {lost}"


def test_the_yaw_rate_cap_is_an_eighth_of_a_turn_per_second_and_can_be_lifted() -> None:
    prm = vehicles.get("crazyflie2")
    capped = vehicle_state_box(prm)
    free = vehicle_state_box(prm, max_yaw_rate=math.inf)
    assert capped.upper[5] == pytest.approx(math.pi / 4) and capped.lower[5] == -capped.upper[5]
    assert free.upper[5] > 10.0  # the stopping-distance bound of the Crazyflie's yaw torque
    np.testing.assert_array_equal(np.delete(capped.upper, 5), np.delete(free.upper, 5))
    with pytest.raises(ValueError, match="max_yaw_rate"):
        vehicle_state_box(prm, max_yaw_rate=0.0)
