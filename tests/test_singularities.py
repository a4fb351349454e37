"""Angles and singularities: wrapped yaw errors, the Euler singularity, NaN caught by the checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc import (
    Actuators,
    ExitReason,
    Hover,
    Plant,
    Quadrotor,
    QuadrotorParams,
    Stop,
    World,
    simulate,
)
from quadmpc.control.base import StepInfo
from quadmpc.experiments.factory import available_controllers, build_controller
from quadmpc.sim.loop import _check_state
from quadmpc.vehicles.model import PHI, PSI, THETA, X, Z

PRM = QuadrotorParams()
UNSATURATED = Plant(Quadrotor(PRM), Actuators(saturation=False))
"""Open-loop flips need rotor speeds beyond the limits."""
DT = 0.05
KINDS = [k for k in ("lqr", "mpc", "pid") if k in available_controllers()]


class Open:
    """Open-loop controller: a fixed absolute command."""

    dt = DT

    def __init__(self, u: np.ndarray) -> None:
        self.u = np.asarray(u, float)

    def reset(self) -> None:
        pass

    @property
    def info(self) -> StepInfo:
        return StepInfo()

    def step(self, t: float, x: np.ndarray, reference: object) -> np.ndarray:
        return self.u.copy()


def _controller(kind: str):
    return build_controller(kind, {}, PRM, DT)


_CACHE: dict[str, object] = {}


def _cached(kind: str):
    """One controller per kind for the property tests (reset before every use)."""
    if kind not in _CACHE:
        _CACHE[kind] = _controller(kind)
    return _CACHE[kind]


# ----------------------------------------------------------------------------- yaw wrapping
# the MPC's Table I state box holds |ψ| ≤ 45°: keep its yaw draws inside it
YAW_BOX = math.radians(44.0)


def _same_command(kind: str, psi: float, psi_ref: float, turns: int, ref_turns: int) -> None:
    x = Quadrotor(PRM).hover_state(position=(0.3, -0.2, -1.0), yaw=psi)
    x_turned = x.copy()
    x_turned[PSI] += 2 * math.pi * turns
    ref = Hover((0.0, 0.0, -1.0), psi_ref)
    ref_turned = Hover((0.0, 0.0, -1.0), psi_ref + 2 * math.pi * ref_turns)
    c = _cached(kind)
    c.reset()
    u1 = c.step(0.0, x, ref)
    c.reset()
    u2 = c.step(0.0, x_turned, ref_turned)
    np.testing.assert_allclose(u2, u1, atol=1e-6)


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=40, deadline=None)
@given(psi=st.floats(-YAW_BOX, YAW_BOX), psi_ref=st.floats(-YAW_BOX, YAW_BOX),
       turns=st.integers(-3, 3))
def test_command_is_invariant_to_full_turns_of_state_yaw(kind: str, psi: float, psi_ref: float,
                                                         turns: int) -> None:
    """ψ and ψ + 2πk are the same attitude: every controller must command the same input."""
    _same_command(kind, psi, psi_ref, turns, 0)


@pytest.mark.parametrize("kind", KINDS)
def test_command_is_invariant_to_full_turns_of_reference_yaw(kind: str) -> None:
    for psi, psi_ref, ref_turns in ((0.1, -0.2, 1), (-0.5, 0.3, -2), (0.0, 0.0, 3)):
        _same_command(kind, psi, psi_ref, 0, ref_turns)


@pytest.mark.parametrize("kind", [k for k in KINDS if k != "mpc"])
def test_yaw_across_pi_takes_the_short_way(kind: str) -> None:
    """State yaw −179°, reference +179°: the error is 2°, not 358°; the vehicle turns the short
    way (ψ decreases through −180°) and settles at the reference. (Not for the MPC: its
    Table I box holds |ψ| ≤ 45°, so a 179° reference is rejected by the config checks.)"""
    x0 = Quadrotor(PRM).hover_state(position=(0.0, 0.0, -1.0), yaw=math.radians(-179.0))
    ref = Hover((0.0, 0.0, -1.0), math.radians(179.0))
    res = simulate(Quadrotor(PRM), _controller(kind), ref, x0, 6.0, DT)
    assert res.exit_reason == ExitReason.COMPLETED
    psi = np.unwrap(res.x[:, PSI])
    # short way: ψ goes from −179° down to −181° (≡ +179°), never up through 0
    assert np.max(psi) <= math.radians(-179.0) + 1e-3
    err = np.angle(np.exp(1j * (res.x[-1, PSI] - math.radians(179.0))))
    assert abs(err) < math.radians(0.5)


# ----------------------------------------------------------------------------- Euler singularity
def test_pitch_through_ninety_degrees_stops_with_singularity() -> None:
    """An open-loop pitch torque flips the vehicle; with the tilt limit out of the way the run
    must stop at the Euler singularity with a finite state, whatever the sampling."""
    u = Quadrotor(PRM).hover_input() + np.array([0.0, 0.0, 0.05, 0.0])
    for dt in (0.01, 0.05, 0.1):
        ctrl = Open(u)
        ctrl.dt = dt
        res = simulate(UNSATURATED, ctrl, Hover(), np.zeros(12), 3.0, dt,
                       stop=Stop(tilt_limit=math.pi))
        assert res.exit_reason == ExitReason.SINGULARITY, dt
        assert np.all(np.isfinite(res.x))
        assert res.t[-1] < 3.0
        assert res.x.shape[0] == res.t.shape[0] == res.u_cmd.shape[0] + 1


def test_roll_and_pitch_torque_near_singularity_never_yields_nan() -> None:
    # with a little roll, φ̇ and ψ̇ grow like tan θ and 1/cos θ near θ = ±90°
    u = Quadrotor(PRM).hover_input() + np.array([0.0, 0.002, 0.05, 0.001])
    res = simulate(UNSATURATED, Open(u), Hover(), np.zeros(12), 3.0, DT,
                   stop=Stop(tilt_limit=math.pi))
    assert res.exit_reason == ExitReason.SINGULARITY
    assert np.all(np.isfinite(res.x))


def test_default_tilt_limit_stops_before_the_singularity() -> None:
    u = Quadrotor(PRM).hover_input() + np.array([0.0, 0.0, 0.05, 0.0])
    res = simulate(UNSATURATED, Open(u), Hover(), np.zeros(12), 3.0, DT)
    assert res.exit_reason == ExitReason.TILT_LIMIT
    assert abs(res.x[-1, THETA]) > math.radians(85.0)


@pytest.mark.parametrize("theta", [math.pi / 2, -math.pi / 2, math.pi / 2 + 1e-6])
def test_initial_state_at_the_singularity_is_rejected(theta: float) -> None:
    x0 = np.zeros(12)
    x0[THETA] = theta
    with pytest.raises(ValueError, match="singular"):
        simulate(Quadrotor(PRM), Open(Quadrotor(PRM).hover_input()), Hover(), x0, 1.0, DT)


# ----------------------------------------------------------------------------- NaN in the checks
def test_nan_compares_false_against_every_limit() -> None:
    """The trap the simulator must avoid: a NaN passes every ``abs(v) > limit`` test."""
    nan = float("nan")
    assert not (abs(nan) > math.radians(85.0))
    assert not (abs(nan) < math.inf)
    assert not (abs(math.cos(nan)) < 1e-3)


@settings(max_examples=200, deadline=None)
@given(i=st.integers(0, 11), bad=st.sampled_from([math.nan, math.inf, -math.inf]))
def test_check_state_flags_any_non_finite_entry(i: int, bad: float) -> None:
    x = np.zeros(12)
    x[i] = bad
    assert _check_state(x, math.radians(85.0), 1e3) == ExitReason.NONFINITE_STATE


def test_check_state_reasons() -> None:
    x = np.zeros(12)
    assert _check_state(x, math.radians(85.0), 1e3) is None
    x[PHI] = math.radians(86.0)
    assert _check_state(x, math.radians(85.0), 1e3) == ExitReason.TILT_LIMIT
    x[PHI] = 0.0
    x[X] = 1e3 + 1
    assert _check_state(x, math.radians(85.0), 1e3) == ExitReason.POSITION_BOUND
    x[X] = 0.0
    for th in (math.pi / 2, -math.pi / 2, 2.0, math.pi):  # at or beyond ±90°
        x[THETA] = th
        assert _check_state(x, math.pi, 1e3) == ExitReason.SINGULARITY, th


def test_nan_disturbance_ends_run_without_nan_states() -> None:
    def disturbance(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        f = np.array([0.0, 0.0, math.nan if t >= 0.5 else 0.0])
        return f, np.zeros(3)

    res = simulate(Quadrotor(PRM), Open(Quadrotor(PRM).hover_input()), Hover(), np.zeros(12),
                   2.0, DT, world=World(disturbance))
    assert res.exit_reason == ExitReason.NONFINITE_STATE
    assert np.all(np.isfinite(res.x))
    # the interval [0.45, 0.5] evaluates the NaN force at its end: the state at 0.5 is NaN and
    # dropped, 0.45 s is the last finite sample
    assert res.t[-1] == pytest.approx(0.45)
    assert res.x.shape[0] == res.u_cmd.shape[0] + 1
    assert res.metrics["exit_reason"] == "non_finite_state"


def test_nan_measurement_is_refused_by_the_controller() -> None:
    def measurement(t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        y = x.copy()
        y[Z] = math.nan
        return y

    kind = KINDS[0]
    with pytest.raises(ValueError, match="non-finite"):
        simulate(Quadrotor(PRM), _controller(kind), Hover(), np.zeros(12), 1.0, DT,
                 world=World(measurement=measurement))


def test_nan_command_is_refused_by_the_simulator() -> None:
    u = np.array([math.nan, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="invalid command"):
        simulate(Quadrotor(PRM), Open(u), Hover(), np.zeros(12), 1.0, DT)
