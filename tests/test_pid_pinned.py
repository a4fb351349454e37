"""The cascaded PID reproduces pinned closed-loop runs (to stated tolerances), in every
configuration.

The cases cover each option of :class:`~quadmpc.pid_gains.PIDSettings` (thrust mapping,
angle form, anti-windup, integrator limits, feed-forward, the motor loop under rotor lag)
on perturbed plants that drive the loops into their limits. ``python tests/test_pid_pinned.py``
rewrites ``tests/data/pid_pinned.json`` (only when a change is meant to alter results).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from quadmpc import Quadrotor, simulate
from quadmpc.control.pid import CascadedPID
from quadmpc.pid_gains import PIDSettings, preset_gains
from quadmpc.references import Circle, Helix, Hover
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.world import perturbed_plant, perturbed_world
from quadmpc.world.disturbances import ModelMismatch, Perturbation, WeakMotor
from quadmpc.world.forces import Wind

PINNED = Path(__file__).with_name("data") / "pid_pinned.json"
PRM = QuadrotorParams()
DT = 0.05

CASES: dict[str, dict[str, Any]] = {
    "table3": {},
    "tuned": {"preset": "tuned"},
    "hover_mapping": {"thrust_mapping": "hover"},
    "parallel": {"preset": "tuned", "angle_form": "parallel"},
    "no_anti_windup": {"anti_windup": "none"},
    "integrator_limit": {"preset": "tuned", "integrator_limit": (0.5, 0.2, 5.0)},
    "feedforward": {"preset": "tuned", "feedforward": True},
    "tight_tilt_torque": {"tilt_max": 0.2, "torque_max": (0.3, 0.3, 0.05)},
    "motor_lag": {"preset": "tuned", "motor_tau": 0.03},
    "motor_lag_table3": {"motor_tau": 0.05, "reference": "helix"},
    "hover_yaw": {"reference": "hover_yaw", "thrust_mapping": "hover"},
}


def _settings(opts: dict[str, Any]) -> PIDSettings:
    kw = {k: v for k, v in opts.items() if k not in ("preset", "motor_tau", "reference")}
    p, a, m = preset_gains(opts.get("preset", "table3"))
    return PIDSettings(p, a, m, **kw)


def run_case(name: str) -> dict[str, Any]:
    """The digest of case ``name``: a perturbed 6 s flight from a tilted, displaced start."""
    opts = CASES[name]
    ref = {"circle": Circle(1.0, 0.8, (0.0, 0.0), -2.0), "helix": Helix(),
           "hover_yaw": Hover((0.5, -0.5, -1.5), 3.0)}[opts.get("reference", "circle")]
    pert = Perturbation(wind=Wind((3.0, -2.0, 0.0), (0.8, 0.8, 0.4), 2.0, 0.3, True, 11),
                        mismatch=ModelMismatch(1.15, (0.85, 1.1, 0.9)),
                        weak_motor=WeakMotor(1, 0.7), motor_tau=opts.get("motor_tau"), seed=3)
    x0 = np.zeros(12)
    x0[9:12] = np.add(ref.sample(0.0).position, (0.8, -0.6, 0.5))
    x0[0:3] = (0.4, -0.3, 2.5)
    ctrl = CascadedPID(PRM, DT, _settings(opts))
    res = simulate(perturbed_plant(pert, PRM), ctrl, ref, x0, 6.0, world=perturbed_world(pert))
    return {"exit_reason": res.exit_reason.value,
            "u_last": res.u_cmd[-1].tolist(), "x_last": res.x[-1].tolist(),
            "saturation_counts": ctrl.info.extra["saturation_counts"],
            "integrators": {k: v.tolist() for k, v in ctrl.integrators.items()}}


def test_the_cases_reach_every_saturation() -> None:
    want = json.loads(PINNED.read_text())
    hit = {k for case in want.values() for k, n in case["saturation_counts"].items() if n}
    assert hit == {"tilt", "thrust", "torque", "rotor", "motor"}


@pytest.mark.parametrize("name", sorted(CASES))
def test_pid_runs_reproduce_the_pinned_results(name: str) -> None:
    """Every count and flag exactly, the floats to ``pins.RUN_ATOL`` absolute plus
    ``pins.RUN_RTOL`` relative (other BLAS kernels than the pins' differ by ≤ 3e-7, in the
    motor-lag cases, whose saturated motor loop amplifies rounding)."""
    from pins import mismatches

    want = json.loads(PINNED.read_text())[name]
    bad = mismatches(run_case(name), want)
    assert not bad, "\n".join(bad[:10])


def test_hover_input_is_exact_at_the_set_point() -> None:
    quad = Quadrotor(PRM)
    ctrl = CascadedPID(PRM, DT)
    x = quad.hover_state(position=(0.5, -0.5, -1.5), yaw=3.0)
    u = ctrl.step(0.0, x, Hover((0.5, -0.5, -1.5), 3.0))
    np.testing.assert_allclose(u, quad.hover_input(), rtol=0, atol=1e-12)


if __name__ == "__main__":
    data = {name: run_case(name) for name in CASES}
    PINNED.parent.mkdir(exist_ok=True)
    PINNED.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(data)} cases to {PINNED}", file=sys.stderr)
