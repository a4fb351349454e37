"""Simulator: analytic trajectories, early exits, hooks, motor lag, linear plant, result files."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from quadmpc import (
    Actuators,
    ExitReason,
    Hover,
    LQRController,
    Plant,
    Quadrotor,
    QuadrotorParams,
    SimResult,
    StepInfo,
    Stop,
    World,
    simulate,
)
from quadmpc.constraints import table_i_input_box, table_i_state_box
from quadmpc.vehicles.model import NX, PHI, POS, THETA, VX, VY, VZ, X, Y, Z

QUAD = Quadrotor()
G = QUAD.params.g


class Constant:
    """Open-loop controller holding a fixed absolute input (4,)."""

    def __init__(self, u: np.ndarray, dt: float = 0.05) -> None:
        self.u = np.asarray(u, float)
        self.dt = dt
        self.resets = 0
        self.seen: list[np.ndarray] = []
        self._info = StepInfo()

    def reset(self) -> None:
        self.resets += 1

    def step(self, t: float, x: np.ndarray, reference: object) -> np.ndarray:
        self.seen.append(x.copy())
        return self.u.copy()

    @property
    def info(self) -> StepInfo:
        return self._info


HOVER_U = QUAD.hover_input()


def test_free_fall_matches_the_analytic_trajectory() -> None:
    x0 = QUAD.hover_state(position=(1.0, 2.0, -100.0))
    x0[VX] = 0.5
    res = simulate(QUAD, Constant(np.zeros(4)), Hover(), x0, 3.0)
    assert res.exit_reason is ExitReason.COMPLETED
    t = res.t
    # RK4 integrates polynomials of degree <= 4 exactly
    np.testing.assert_allclose(res.x[:, Z], -100.0 + 0.5 * G * t**2, atol=1e-9)
    np.testing.assert_allclose(res.x[:, VZ], G * t, atol=1e-9)
    np.testing.assert_allclose(res.x[:, X], 1.0 + 0.5 * t, atol=1e-12)
    np.testing.assert_allclose(res.x[:, Y], 2.0, atol=0)
    np.testing.assert_allclose(res.u_applied, 0.0, atol=1e-12)
    assert res.t.shape == (61,) and res.x.shape == (61, NX) and res.u_cmd.shape == (60, 4)
    assert res.u is res.u_applied and res.ref is res.ref_position


def test_hover_hold_stays_exactly_at_the_equilibrium() -> None:
    x0 = QUAD.hover_state(position=(0.5, -0.5, -2.0), yaw=0.8)
    res = simulate(QUAD, Constant(HOVER_U), Hover(), x0, 5.0)
    # only round-off of the rotor mixing round trip (~1e-16 N) accumulates
    np.testing.assert_allclose(res.x, np.tile(x0, (res.t.size, 1)), atol=1e-10)
    np.testing.assert_allclose(res.u_applied, np.tile(HOVER_U, (100, 1)), atol=1e-12)


def test_constant_thrust_gives_the_analytic_vertical_acceleration() -> None:
    u = HOVER_U + np.array([2.0, 0.0, 0.0, 0.0])  # 2 N above hover: climbs at 2 m/s² (NED −z)
    res = simulate(QUAD, Constant(u), Hover(), QUAD.hover_state(), 2.0)
    np.testing.assert_allclose(res.x[:, Z], -0.5 * 2.0 * res.t**2, atol=1e-9)


def test_x_moves_with_tau_y_not_tau_x_in_the_nonlinear_sim() -> None:
    pulse = HOVER_U + np.array([0.0, 0.0, 1e-3, 0.0])
    res = simulate(QUAD, Constant(pulse), Hover(), QUAD.hover_state(), 1.0)
    assert abs(res.x[-1, X]) > 1e-3 and res.x[-1, THETA] > 0
    np.testing.assert_allclose(res.x[:, [PHI, VY, Y]], 0.0, atol=1e-10)  # mixing round-off only
    pulse = HOVER_U + np.array([0.0, 1e-3, 0.0, 0.0])
    res = simulate(QUAD, Constant(pulse), Hover(), QUAD.hover_state(), 1.0)
    assert abs(res.x[-1, Y]) > 1e-3 and res.x[-1, PHI] > 0
    np.testing.assert_allclose(res.x[:, [THETA, VX, X]], 0.0, atol=1e-10)  # mixing round-off only


def test_constant_disturbance_force_and_torque_give_the_analytic_response() -> None:
    F = np.array([0.3, -0.2, 0.1])

    def push(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return F, np.zeros(3)

    res = simulate(QUAD, Constant(HOVER_U), Hover(), QUAD.hover_state(), 2.0, world=World(push))
    np.testing.assert_allclose(res.x[:, POS], 0.5 * np.outer(res.t**2, F / QUAD.params.m),
                               atol=1e-9)
    np.testing.assert_allclose(res.x[:, :6], 0.0, atol=1e-10)  # mixing round-off only

    tau = 1e-4

    def twist(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(3), np.array([0.0, 0.0, tau])

    res = simulate(QUAD, Constant(HOVER_U), Hover(), QUAD.hover_state(), 1.0, world=World(twist))
    np.testing.assert_allclose(res.x[:, 5], tau / QUAD.params.Iz * res.t, atol=1e-12)
    np.testing.assert_allclose(res.x[:, 2], 0.5 * tau / QUAD.params.Iz * res.t**2, atol=1e-12)


def test_disturbance_also_acts_on_the_linear_plant() -> None:
    F = np.array([0.0, 0.0, -0.5])
    res = simulate(Plant(QUAD, linear=True), Constant(HOVER_U), Hover(), QUAD.hover_state(), 1.0,
                   world=World(lambda t, x: (F, np.zeros(3))))
    np.testing.assert_allclose(res.x[:, Z], -0.25 * res.t**2, atol=1e-9)


def test_nan_state_stops_with_non_finite_state_and_no_nan_in_the_result() -> None:
    def poison(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (np.full(3, np.nan) if t > 0.52 else np.zeros(3)), np.zeros(3)

    res = simulate(QUAD, Constant(HOVER_U), Hover(), QUAD.hover_state(), 5.0,
                   world=World(poison))
    assert res.exit_reason is ExitReason.NONFINITE_STATE
    assert res.metrics["exit_reason"] == "non_finite_state"
    assert np.all(np.isfinite(res.x)) and res.t[-1] == pytest.approx(0.5)
    assert res.u_cmd.shape[0] == res.t.size - 1 == len(res.status)
    assert all(v is None or math.isfinite(v) for v in res.metrics["rmse"].values())


def test_tilt_limit_stops_the_run() -> None:
    u = HOVER_U + np.array([0.0, 0.5, 0.0, 0.0])
    res = simulate(Plant(QUAD, Actuators(saturation=False)), Constant(u), Hover(),
                   QUAD.hover_state(), 5.0, stop=Stop(tilt_limit=math.radians(60.0)))
    assert res.exit_reason is ExitReason.TILT_LIMIT
    assert abs(res.x[-1, PHI]) > math.radians(60.0)
    assert np.all(np.abs(res.x[:-1, PHI]) <= math.radians(60.0))
    assert res.t[-1] < 5.0 and np.all(np.isfinite(res.x))


def test_position_bound_stops_the_run() -> None:
    res = simulate(QUAD, Constant(np.zeros(4)), Hover(), QUAD.hover_state(), 10.0,
                   stop=Stop(position_bound=10.0))
    assert res.exit_reason is ExitReason.POSITION_BOUND
    assert res.x[-1, Z] > 10.0 and np.all(res.x[:-1, Z] <= 10.0)
    # z = g t²/2 reaches 10 m at t = 1.43 s: the run stops at the next sample
    assert res.t[-1] == pytest.approx(1.45)


def test_lqr_on_the_linear_plant_and_agreement_with_the_nonlinear_one() -> None:
    x0 = QUAD.hover_state()
    x0[PHI] = math.radians(5.0)
    ref = Hover((0.2, -0.1, -0.3))
    lin = simulate(Plant(QUAD, linear=True), LQRController(), ref, x0, 6.0)
    nl = simulate(QUAD, LQRController(), ref, x0, 6.0)
    assert lin.exit_reason is ExitReason.COMPLETED
    np.testing.assert_allclose(lin.x[-1, POS], [0.2, -0.1, -0.3], atol=2e-2)
    # small excursion: the linear model predicts the nonlinear closed loop to a few cm
    assert np.max(np.abs(lin.x[:, POS] - nl.x[:, POS])) < 0.05


def test_motor_lag_path() -> None:
    prm = QuadrotorParams(motor_tau=0.03)
    quad = Quadrotor(prm)
    seen: list[np.ndarray] = []

    class Observing(LQRController):
        def observe_rotor_speeds(self, omega: np.ndarray) -> None:
            seen.append(omega)

    x0 = quad.hover_state()
    x0[PHI] = math.radians(20.0)
    res = simulate(quad, Observing(prm), Hover((0.0, 0.0, -1.0)), x0, 8.0)
    assert res.exit_reason is ExitReason.COMPLETED
    assert res.rotor_speeds is not None and res.rotor_speeds.shape == (res.t.size, 4)
    assert np.all(res.rotor_speeds >= 0) and np.all(res.rotor_speeds <= prm.omega_max + 1e-9)
    assert len(seen) == res.u_cmd.shape[0]
    np.testing.assert_allclose(seen[0], prm.hover_rotor_speed)
    np.testing.assert_allclose(res.x[-1, POS], [0.0, 0.0, -1.0], atol=2e-2)
    # the applied input lags the command
    assert np.max(np.abs(res.u_applied - res.u_cmd)) > 1e-3


def test_motor_lag_converges_to_the_first_order_response() -> None:
    tau = 0.05
    quad = Quadrotor(QuadrotorParams(motor_tau=tau))
    w_target = 1.2 * quad.params.hover_rotor_speed
    u = quad.inputs_from_rotor_speeds_squared(np.full(4, w_target**2))
    plant = Plant(quad, Actuators(saturation=False, motor_tau=tau))
    res = simulate(plant, Constant(u), Hover(), quad.hover_state(), 0.5)
    assert res.rotor_speeds is not None
    w0 = quad.params.hover_rotor_speed
    expected = w_target + (w0 - w_target) * np.exp(-res.t / tau)
    # RK4 local error at h/τ = 0.2 is ~(h/τ)⁵/120 per step: agreement to 1e-5
    np.testing.assert_allclose(res.rotor_speeds[:, 0], expected, rtol=1e-5)


def test_rotor_saturation_caps_what_is_applied() -> None:
    res = simulate(QUAD, Constant(np.array([100.0, 0.0, 0.0, 0.0])), Hover(),
                   QUAD.hover_state(), 0.5)
    max_ft = 4 * QUAD.params.b * QUAD.params.omega_max**2
    np.testing.assert_allclose(res.u_applied[:, 0], max_ft)
    np.testing.assert_allclose(res.u_cmd[:, 0], 100.0)


def test_measurement_hook_is_seeded_and_seen_by_the_controller() -> None:
    def noisy(t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return x + rng.normal(scale=0.01, size=x.shape)

    runs = []
    for _ in range(2):
        c = Constant(HOVER_U)
        simulate(QUAD, c, Hover(), QUAD.hover_state(), 0.5,
                 world=World(measurement=noisy, seed=42))
        runs.append(np.array(c.seen))
        assert c.resets == 1
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.std(runs[0][:, X]) > 1e-3
    with pytest.raises(ValueError, match="measurement returned shape"):
        simulate(QUAD, Constant(HOVER_U), Hover(), QUAD.hover_state(), 0.5,
                 world=World(measurement=lambda t, x, rng: x[:3]))


def test_controller_returning_garbage_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="controller returned an invalid command"):
        simulate(QUAD, Constant(np.full(4, np.nan)), Hover(), QUAD.hover_state(), 1.0)


@pytest.mark.parametrize(
    ("kwargs", "msg"),
    [
        ({"x0": np.zeros(11)}, r"x0 has shape \(11,\)"),
        ({"x0": np.full(12, np.nan)}, "x0 has non-finite entries"),
        ({"t_final": -1.0}, r"t_final must be a finite number in \(0.0, 3600.0\], got -1.0"),
        ({"t_final": 0.01}, r"dt \(0.05 s\) must not exceed t_final \(0.01 s\)"),
        ({"dt": 0.0}, r"dt must be a finite number in \[0.0001, 1.0\], got 0.0"),
    ],
)
def test_simulate_validates_its_arguments(kwargs: dict, msg: str) -> None:
    args = {"x0": QUAD.hover_state(), "t_final": 1.0, **kwargs}
    x0, t_final = args.pop("x0"), args.pop("t_final")
    with pytest.raises(ValueError, match=msg):
        simulate(QUAD, Constant(HOVER_U), Hover(), x0, t_final, **args)


def test_the_plant_validates_substeps_and_motor_lag() -> None:
    with pytest.raises(ValueError, match="substeps must be an integer"):
        Plant(QUAD, substeps=0)
    with pytest.raises(ValueError, match="motor_tau must be a positive"):
        Plant(QUAD, Actuators(motor_tau=-0.1))


def test_metrics_and_violation_counts_in_the_result() -> None:
    x0 = QUAD.hover_state()
    x0[PHI] = math.radians(40.0)
    res = simulate(QUAD, LQRController(), Hover((0.0, 0.0, -4.0)), x0, 10.0,
                   state_box=table_i_state_box(), input_box=table_i_input_box(),
                   step_targets=(0.0, 0.0, -4.0), metadata={"tag": "t1"})
    m = res.metrics
    assert set(m["rmse"]) == {"x", "y", "z", "xyz"} and m["exit_reason"] == "completed"
    assert res.rmse() == m["rmse"]
    # the 40° roll is inside Table I's ±45°, but the climb exceeds its ±1 m/s on vz
    assert m["violations"]["state_samples"] > 0
    assert m["settling_time"]["z"] is not None and m["steps"] == 200
    assert res.metadata == {"tag": "t1"}
    assert m["solve_time_us"]["max"] >= m["solve_time_us"]["median"] >= 0


def test_save_load_round_trip(tmp_path: Path) -> None:
    quad = Quadrotor(QuadrotorParams(motor_tau=0.02))
    x0 = quad.hover_state()
    x0[THETA] = 0.2
    res = simulate(quad, LQRController(), Hover((0.0, 0.0, -1.0)), x0, 2.0,
                   metadata={"note": "round trip", "params": quad.params.to_dict()})
    res.save(tmp_path)
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["result.json", "trajectory.csv"]  # CSV + JSON, never pickle
    json.loads((tmp_path / "result.json").read_text())
    back = SimResult.load(tmp_path)
    for name in ("t", "x", "u_cmd", "u_applied", "ref_position", "ref_yaw", "step_time_s",
                 "slack"):
        np.testing.assert_allclose(getattr(back, name), getattr(res, name), rtol=1e-9,
                                   atol=1e-12, err_msg=name)
    assert back.rotor_speeds is not None and res.rotor_speeds is not None
    np.testing.assert_allclose(back.rotor_speeds, res.rotor_speeds, rtol=1e-9)
    assert back.status == res.status and back.fallback == res.fallback
    assert back.exit_reason is res.exit_reason
    assert back.metrics["rmse"] == pytest.approx(res.metrics["rmse"])
    assert back.metadata["note"] == "round trip"
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "phi", "theta", "psi"] and "omega_4" in header


# ---------------------------------------------------------------- pinned results
def _pinned() -> dict[str, object]:
    import json as _json
    from pathlib import Path as _Path
    data: dict[str, object] = _json.loads(
        (_Path(__file__).with_name("data") / "pinned_runs.json").read_text())
    return data


@pytest.mark.parametrize("case", sorted(_pinned()))
def test_runs_reproduce_the_pinned_results(case: str) -> None:
    """Scenario, open-loop (every plant path) and Monte-Carlo runs equal the pinned numbers:
    exit reasons, lengths and counts exactly, states and RMSEs to ``pins.RUN_ATOL`` absolute
    plus ``pins.RUN_RTOL`` relative (another BLAS kernel or a reordered sum differs by
    ≤ 4e-12)."""
    import pin_cases as pc
    from pins import mismatches

    want = _pinned()[case]
    kind, *rest = case.split("/")
    if kind == "montecarlo":
        got_rows = pc.montecarlo_case(rest[0], 0.03 if rest[1:] == ["motor_lag"] else None)
        bad = mismatches(got_rows, want)
        assert not bad, "\n".join(bad[:10])
        return
    if kind == "scenario":
        over = {"motor_lag": {"plant.motor_tau": 0.03},
                "linear": {"plant.model": "linear"}}.get(rest[2] if len(rest) > 2 else "", {})
        got = pc.digest(pc.scenario_case(rest[0], rest[1], **over))
    else:
        got = pc.digest(pc.open_loop_case(rest[0]))
    assert isinstance(want, dict)
    bad = mismatches(got, want)
    assert not bad, "\n".join(bad[:10])


# ---------------------------------------------------------------- plant, world, new API
def test_dt_other_than_the_controllers_is_rejected_naming_both() -> None:
    with pytest.raises(ValueError, match=r"dt \(0\.2 s\).*controller\.dt \(0\.05 s\)"):
        simulate(QUAD, Constant(HOVER_U, dt=0.05), Hover(), QUAD.hover_state(), 1.0, 0.2)
    res = simulate(QUAD, Constant(HOVER_U, dt=0.05), Hover(), QUAD.hover_state(), 1.0, 0.05)
    assert res.t.size == 21


def test_a_bare_quadrotor_flies_as_the_default_plant_bit_for_bit() -> None:
    """A ``Quadrotor`` is flown in ``Plant(q, Actuators(motor_tau=q.params.motor_tau))``."""
    from quadmpc import Wind

    quad = Quadrotor(QuadrotorParams(motor_tau=0.02))
    wind = Wind((1.0, 0.0, 0.0), 0.4, 1.0, 0.3, True, 11)
    u = quad.hover_input() + np.array([0.3, 1e-3, 0.0, 0.0])
    bare = simulate(quad, Constant(u), Hover(), quad.hover_state(), 2.0, world=World(wind),
                    stop=Stop(tilt_limit=1.0))
    plant = Plant(quad, Actuators(True, None, 0.02), linear=False, substeps=5)
    built = simulate(plant, Constant(u), Hover(), quad.hover_state(), 2.0, world=World(wind),
                     stop=Stop(tilt_limit=1.0))
    assert np.array_equal(bare.x, built.x) and np.array_equal(bare.u_applied, built.u_applied)
    assert bare.rotor_speeds is not None and built.rotor_speeds is not None
    assert np.array_equal(bare.rotor_speeds, built.rotor_speeds)
    with pytest.raises(TypeError, match="plant must be a Plant or a Quadrotor"):
        simulate(quad.params, Constant(u), Hover(), quad.hover_state(), 1.0)  # type: ignore[arg-type]


@pytest.mark.parametrize(("keyword", "replacement"), [
    ("substeps", r"plant=Plant\(quadrotor, substeps=\.\.\.\)"),
    ("rotor_saturation", r"plant=Plant\(quadrotor, Actuators\(saturation=\.\.\.\)\)"),
    ("motor_tau", r"plant=Plant\(quadrotor, Actuators\(motor_tau=\.\.\.\)\)"),
    ("rotor_effectiveness", r"plant=Plant\(quadrotor, Actuators\(effectiveness=\.\.\.\)\)"),
    ("linear", r"plant=Plant\(quadrotor, linear=\.\.\.\)"),
    ("disturbance", r"world=World\(disturbance=\.\.\.\)"),
    ("measurement", r"world=World\(measurement=\.\.\.\)"),
    ("seed", r"world=World\(seed=\.\.\.\)"),
    ("tilt_limit", r"stop=Stop\(tilt_limit=\.\.\.\)"),
    ("position_bound", r"stop=Stop\(position_bound=\.\.\.\)"),
])
def test_removed_keywords_raise_a_type_error_naming_their_replacement(
        keyword: str, replacement: str) -> None:
    for plant in (QUAD, Plant(QUAD)):
        with pytest.raises(TypeError, match=rf"no longer takes {keyword} \(use {replacement}"):
            simulate(plant, Constant(HOVER_U), Hover(), QUAD.hover_state(), 1.0,
                     **{keyword: 1})


def test_an_unknown_keyword_is_a_type_error() -> None:
    with pytest.raises(TypeError, match=r"unexpected keyword arguments \['substep'\]"):
        simulate(QUAD, Constant(HOVER_U), Hover(), QUAD.hover_state(), 1.0, substep=3)
    with pytest.raises(TypeError, match=r"seed \(use world=World\(seed=.*tilt_limit \(use"):
        simulate(QUAD, Constant(HOVER_U), Hover(), QUAD.hover_state(), 1.0, tilt_limit=1.0,
                 seed=1, substep=3)


def test_plant_advance_returns_the_state_and_what_the_rotors_delivered() -> None:
    from quadmpc import Actuators, Plant

    plant = Plant(QUAD)
    big = np.array([200.0, 0.0, 0.0, 0.0])  # beyond 4 b ω_max²: saturated
    x1, ua = plant.advance(QUAD.hover_state(), big, 0.05)
    np.testing.assert_allclose(ua, QUAD.saturate(big), rtol=1e-12)
    assert ua[0] < big[0] and x1.shape == (NX,)
    lag = Plant(QUAD, Actuators(motor_tau=0.05))
    _, ua0 = lag.advance(QUAD.hover_state(), big, 0.05)
    np.testing.assert_allclose(ua0, HOVER_U, atol=1e-9)  # rotors start at hover speed
    assert lag.rotor_speeds is not None and np.all(lag.rotor_speeds > QUAD.params.hover_rotor_speed)
    lag.reset()
    assert np.allclose(lag.rotor_speeds, QUAD.params.hover_rotor_speed)
    with pytest.raises(ValueError, match="drag"):
        Plant(QUAD, drag=(0.1, -1.0, 0.0))
    with pytest.raises(ValueError, match="motor_tau"):
        Actuators(motor_tau=0.0)


class _ArrayQuad(Quadrotor):
    def f(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:  # forces the array path
        return super().f(x, u)


@pytest.mark.parametrize("drag", [(0.0, 0.0, 0.0), (0.3, 0.5, 0.2)])
def test_scalar_and_array_integrators_agree_on_random_states(drag: tuple[float, ...]) -> None:
    from quadmpc import ConstantDisturbance, Plant, Wind
    from quadmpc.world import World
    from quadmpc.world.forces import DisturbanceSum

    rng = np.random.default_rng(4)
    dist = DisturbanceSum((Wind((2.0, 1.0, 0.0), 0.5, 1.0, 0.3, True, 2),
                           ConstantDisturbance((0.1, 0.2, -0.3), (1e-3, -2e-3, 1e-3))))
    forcing = World(dist).forcing(4, 0.05, 5)
    fast, slow = Plant(QUAD, drag=drag), Plant(_ArrayQuad(QUAD.params), drag=drag)
    for _ in range(50):
        x = np.concatenate([rng.uniform(-0.6, 0.6, 3), rng.uniform(-2, 2, 3),
                            rng.uniform(-3, 3, 3), rng.uniform(-5, 5, 3)])
        u = HOVER_U + rng.uniform(-2, 2, 4) * np.array([1.0, 0.05, 0.05, 0.01])
        for d in (None, forcing):
            a, ua = fast.advance(x, u, 0.05, t=0.1, disturbance=d)
            b, ub = slow.advance(x, u, 0.05, t=0.1, disturbance=d)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
            assert np.array_equal(ua, ub)


@pytest.mark.parametrize("motor_tau", [None, 0.03])
def test_prepared_wind_term_is_bit_for_bit_the_winds_own_force(
        motor_tau: float | None) -> None:
    """Air-relative wind (the Monte-Carlo plant) read from the run's wind table gives the
    same bits as the wind called on the stage state, on random states, inputs, winds and
    times (including times off the prepared table)."""
    from quadmpc import Plant, Wind
    from quadmpc.vehicles.plant import Actuators
    from quadmpc.world import World

    rng = np.random.default_rng(8)
    plant = Plant(QuadrotorParams(m=0.9), Actuators(True, (1.0, 0.8, 1.0, 1.0), motor_tau))
    for k in range(40):
        wind = Wind(tuple(rng.uniform(-5, 5, 3)), tuple(rng.uniform(0, 1, 3)), 2.0,
                    tuple(rng.uniform(0.1, 0.5, 3)), True, int(rng.integers(1000)))
        forcing = World(wind).forcing(20, 0.05, 5)
        assert forcing is not None and len(forcing.tables) == 1

        def called(t: float, x: np.ndarray, wind: Any = wind) -> Any:
            return wind(t, x)

        x = np.concatenate([rng.uniform(-0.6, 0.6, 3), rng.uniform(-2, 2, 3),
                            rng.uniform(-3, 3, 3), rng.uniform(-5, 5, 3)])
        u = HOVER_U + rng.uniform(-2, 2, 4) * np.array([1.0, 0.05, 0.05, 0.01])
        t = 0.05 * (k % 20) if k % 5 else float(rng.uniform(0, 1))  # some off the table
        plant.reset()
        a, ua = plant.advance(x, u, 0.05, t=t, disturbance=forcing)
        wa = plant.rotor_speeds
        plant.reset()
        b, ub = plant.advance(x, u, 0.05, t=t, disturbance=called)
        assert np.array_equal(a, b) and np.array_equal(ua, ub)
        if motor_tau is not None:
            assert np.array_equal(wa, plant.rotor_speeds)
    blown = plant.advance(np.full(12, 1e300), HOVER_U, 0.05, disturbance=forcing)[0]
    assert np.all(np.isnan(blown))
    # a plant of other substeps than the table's reads the wind time by time: the same bits
    other = Plant(QuadrotorParams(m=0.9), Actuators(True, None, motor_tau), substeps=3)
    for k in range(6):
        t = 0.05 * k
        other.reset()
        a, _ = other.advance(x, u, 0.05, t=t, disturbance=forcing)
        other.reset()
        b, _ = other.advance(x, u, 0.05, t=t, disturbance=called)
        assert np.array_equal(a, b)


def test_zero_drag_is_bit_identical_to_no_drag() -> None:
    from quadmpc import Plant

    u = HOVER_U + np.array([0.5, 1e-3, -1e-3, 1e-4])
    a = simulate(Plant(QUAD), Constant(u), Hover(), QUAD.hover_state(), 2.0)
    b = simulate(Plant(QUAD, drag=(0.0, 0.0, 0.0)), Constant(u), Hover(), QUAD.hover_state(), 2.0)
    assert np.array_equal(a.x, b.x)


@pytest.mark.parametrize("yaw", [0.0, 0.7])
@pytest.mark.parametrize("linear", [False, True])
def test_rotor_drag_decays_velocity_exponentially(yaw: float, linear: bool) -> None:
    """Level hover thrust: v̇ = −R K Rᵀ v / m, so v(t) = R exp(−K t / m) Rᵀ v0."""
    from quadmpc import Plant
    from quadmpc.vehicles.model import rotation_matrix

    k = np.array([0.3, 0.6, 0.2])
    if linear:
        yaw = 0.0  # the linear model is the hover linearization at yaw 0
    x0 = QUAD.hover_state(position=(0.0, 0.0, -5.0), yaw=yaw)
    v0 = np.array([1.0, -0.5, 0.3])
    x0[VX:VZ + 1] = v0
    res = simulate(Plant(QUAD, drag=k, linear=linear), Constant(HOVER_U), Hover(), x0, 4.0)
    R = rotation_matrix(0.0, 0.0, yaw)
    m = QUAD.params.m
    want = np.array([R @ (np.exp(-k * t / m) * (R.T @ v0)) for t in res.t])
    np.testing.assert_allclose(res.x[:, VX:VZ + 1], want, atol=1e-9)
    # position: the integral, R diag(m/k (1 − e^{−k t/m})) Rᵀ v0
    pos = np.array([R @ (m / k * (1 - np.exp(-k * t / m)) * (R.T @ v0)) for t in res.t])
    np.testing.assert_allclose(res.x[:, POS] - x0[POS], pos, atol=1e-9)


def test_result_columns_pandas_and_load_by_header(tmp_path: Path) -> None:
    from quadmpc.sim.result import COLUMN_UNITS

    res = simulate(Plant(QUAD, Actuators(motor_tau=0.03)), Constant(HOVER_U + 0.1), Hover(),
                   QUAD.hover_state(), 1.0)
    cols = res.columns()
    assert list(cols)[:13] == ["t", *res.state_names]
    assert all(v.shape == res.t.shape for v in cols.values())
    np.testing.assert_array_equal(cols["vz"], res.x[:, VZ])
    np.testing.assert_array_equal(cols["applied_ft"][:-1], res.u_applied[:, 0])
    assert np.isnan(cols["cmd_tau_z"][-1]) and set(cols) <= set(COLUMN_UNITS)
    assert res.state_units[VZ] == "m/s" and res.input_units[0] == "N"
    df = res.to_pandas()
    np.testing.assert_array_equal(df["omega_2"].to_numpy(), res.rotor_speeds[:, 1])  # type: ignore[index]
    assert df.attrs["units"]["z"] == "m"
    res.save(tmp_path)
    # reorder the CSV's columns: load finds them by name
    lines = (tmp_path / "trajectory.csv").read_text().splitlines()
    rows = [ln.split(",") for ln in lines]
    perm = list(range(len(rows[0])))[::-1]
    (tmp_path / "trajectory.csv").write_text(
        "\n".join(",".join(r[i] for i in perm) for r in rows) + "\n")
    back = SimResult.load(tmp_path)
    np.testing.assert_allclose(back.x, res.x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(back.u_cmd, res.u_cmd, rtol=1e-9)
    np.testing.assert_allclose(back.rotor_speeds, res.rotor_speeds, rtol=1e-9)  # type: ignore[arg-type]
    assert back.exit_reason is res.exit_reason and back.status == res.status
    (tmp_path / "trajectory.csv").write_text("t,phi\n0,0\n")
    with pytest.raises(ValueError, match="lacks the columns"):
        SimResult.load(tmp_path)


@pytest.mark.parametrize(("n", "dt", "substeps"), [(240, 0.05, 5), (33, 0.013, 3)])
def test_stage_times_are_the_integrators_own_floats(n: int, dt: float, substeps: int) -> None:
    from quadmpc.world.environment import stage_times

    h, seen = dt / substeps, set()
    for k in range(n):
        t = k * dt
        for _ in range(substeps):
            seen.update((t, t + h / 2, t + h))
            t += h
    assert stage_times(n, dt, substeps).tolist() == sorted(seen)


def test_an_arbitrary_disturbance_callable_still_works_and_matches_prepared_wind() -> None:
    from quadmpc import Wind

    wind = Wind((1.0, 2.0, 0.0), 0.5, 1.0, 0.3, True, 9)
    prepared = simulate(QUAD, Constant(HOVER_U), Hover(), QUAD.hover_state(), 1.0,
                        world=World(wind))
    plain = simulate(QUAD, Constant(HOVER_U), Hover(), QUAD.hover_state(), 1.0,
                     world=World(lambda t, x: wind(t, x)))
    assert np.array_equal(prepared.x, plain.x)


@pytest.mark.parametrize("motor_tau", [None, 0.03])
def test_early_exits_keep_matching_signals_and_report_progress(motor_tau: float | None) -> None:
    """Every early exit keeps ``n + 1`` finite states, ``n`` commands, applied inputs and
    step records (and ``n + 1`` rotor-speed rows under lag), and reports progress for every
    step flown, the last included."""
    from quadmpc.errors import SensorLostError

    def poison(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (np.full(3, np.nan) if t > 0.52 else np.zeros(3)), np.zeros(3)

    class Lost(Constant):
        def step(self, t: float, x: np.ndarray, r: Any) -> np.ndarray:
            if t > 0.33:
                raise SensorLostError("gone")
            return super().step(t, x, r)

    tilt = HOVER_U + np.array([0.0, 0.5, 0.0, 0.0])
    cases = [  # (controller, saturation, keywords, exit reason, steps flown, states kept)
        (Constant(HOVER_U), True, {"world": World(poison)}, ExitReason.NONFINITE_STATE, 11, 11),
        (Constant(tilt), False, {"stop": Stop(tilt_limit=math.radians(60.0))},
         ExitReason.TILT_LIMIT, None, None),
        (Lost(HOVER_U), True, {"stop": Stop(on_sensor_lost="stop")}, ExitReason.SENSOR_LOST,
         7, 8),
        (Constant(HOVER_U), True, {}, ExitReason.COMPLETED, 100, 101),
    ]
    for ctrl, saturation, kw, reason, flown, kept in cases:
        seen: list[int] = []
        plant = Plant(QUAD, Actuators(saturation=saturation, motor_tau=motor_tau))
        res = simulate(plant, ctrl, Hover(), QUAD.hover_state(), 5.0,
                       progress=lambda k, n, seen=seen: seen.append(k), **kw)
        assert res.exit_reason is reason
        n = res.t.size - 1
        if kept is not None:
            assert n + 1 == kept and len(seen) == flown and seen == list(range(1, flown + 1))
        else:
            assert seen == list(range(1, n + 1))
        assert res.x.shape == (n + 1, NX) and np.all(np.isfinite(res.x))
        assert res.u_cmd.shape == res.u_applied.shape == (n, 4)
        assert len(res.status) == len(res.fallback) == res.step_time_s.size == \
            res.slack.size == n
        np.testing.assert_array_equal(res.t, np.arange(n + 1) * 0.05)
        if motor_tau is None:
            assert res.rotor_speeds is None
        else:
            assert res.rotor_speeds is not None and res.rotor_speeds.shape == (n + 1, 4)
