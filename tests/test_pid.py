"""Cascaded PID baseline: equilibrium, convergence, integral action, anti-windup, yaw wrap,
motor loop, configuration errors and the CLI route."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from quadmpc import Actuators, Hover, Plant, Quadrotor, World, simulate
from quadmpc.cli import main
from quadmpc.control.base import Controller
from quadmpc.control.pid import CascadedPID
from quadmpc.errors import ConfigError
from quadmpc.experiments.factory import build_controller
from quadmpc.pid_gains import PRESETS, LoopGains, PIDSettings, preset_gains
from quadmpc.vehicles.model import PSI, TAUZ, X, Z, wrap_angle

DT = 0.05
QUAD = Quadrotor()
PRM = QUAD.params


def tuned(**changes: object) -> PIDSettings:
    p, a, m = preset_gains("tuned")
    return PIDSettings(p, a, m, **changes)  # type: ignore[arg-type]


# ----------------------------------------------------------------- equilibrium
def test_hover_at_set_point_is_an_equilibrium() -> None:
    ctrl = CascadedPID(PRM, DT)
    assert isinstance(ctrl, Controller)
    x = QUAD.hover_state(position=(1.0, -2.0, -3.0), yaw=0.4)
    ref = Hover((1.0, -2.0, -3.0), 0.4)
    for k in range(20):
        u = ctrl.step(k * DT, x, ref)
        np.testing.assert_allclose(u, QUAD.hover_input(), atol=1e-12)
        assert not ctrl.info.saturated
    for v in ctrl.integrators.values():
        np.testing.assert_array_equal(v, 0.0)
    # and the closed loop on the nonlinear plant does not move
    res = simulate(QUAD, ctrl, ref, x, 2.0, DT)
    assert np.max(np.abs(res.x - x)) < 1e-9
    for v in ctrl.integrators.values():
        assert np.max(np.abs(v)) < 1e-9


def test_hover_equilibrium_with_motor_loop_and_no_drift() -> None:
    ctrl = CascadedPID(PRM, DT)
    x = QUAD.hover_state(position=(0.0, 0.0, -1.0))
    res = simulate(Plant(QUAD, Actuators(motor_tau=0.03)), ctrl, Hover((0.0, 0.0, -1.0)), x, 2.0,
                   DT)
    assert res.rotor_speeds is not None
    np.testing.assert_allclose(res.rotor_speeds, PRM.hover_rotor_speed, rtol=1e-9)
    assert np.max(np.abs(res.x - x)) < 1e-9
    assert np.max(np.abs(ctrl.integrators["motor"])) < 1e-9


# ----------------------------------------------------------------- convergence
def test_z_step_converges_with_table_iii_gains() -> None:
    res = simulate(QUAD, CascadedPID(PRM, DT), Hover((0.0, 0.0, -1.0)), np.zeros(12), 10.0)
    assert res.exit_reason.value == "completed"
    assert np.max(np.abs(res.x[-40:, Z] + 1.0)) < 0.01
    assert np.max(np.abs(res.x[-1, 6:9])) < 0.01


def test_x_step_converges_with_the_tuned_preset() -> None:
    res = simulate(QUAD, CascadedPID(PRM, DT, tuned()), Hover((1.0, 0.0, 0.0)),
                   np.zeros(12), 20.0)
    assert res.exit_reason.value == "completed"
    # the integrator's slow mode (≈ 0.2 rad/s) leaves a small decaying tail
    assert np.max(np.abs(res.x[-40:, X] - 1.0)) < 0.01
    assert np.max(np.abs(res.x[-1, 0:9])) < 0.01


def test_table_iii_x_loop_keeps_oscillating() -> None:
    """Documented finding (docs/pid.md): Table III's position row on top of its angle row is
    an unstable cascade, held in a tilt-limited limit cycle, not a converging loop."""
    res = simulate(QUAD, CascadedPID(PRM, DT), Hover((1.0, 0.0, 0.0)), np.zeros(12), 10.0)
    assert np.max(np.abs(res.x[-100:, X] - 1.0)) > 0.3


def test_exact_and_hover_mappings_agree_near_hover() -> None:
    x = QUAD.hover_state()
    x[X] = -0.01
    ref = Hover((0.0, 0.0, 0.0))
    u1 = CascadedPID(PRM, DT, tuned()).step(0.0, x, ref)
    u2 = CascadedPID(PRM, DT, tuned(thrust_mapping="hover")).step(0.0, x, ref)
    np.testing.assert_allclose(u1, u2, rtol=1e-3, atol=1e-8)
    assert u1[2] < 0  # +x needs nose-down pitch: θ_d < 0, so a negative pitch torque


# -------------------------------------------------------------- integral action
def test_integrator_removes_a_constant_disturbance_force() -> None:
    force = np.array([0.3, -0.2, 0.8])  # N, inertial NED

    def dist(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return force, np.zeros(3)

    target = (0.0, 0.0, -1.0)
    x0 = QUAD.hover_state(position=target)
    res = simulate(QUAD, CascadedPID(PRM, DT, tuned()), Hover(target), x0, 25.0,
                   world=World(dist))
    err = res.x[-20:, 9:12] - np.array(target)
    assert np.max(np.abs(err)) < 0.01
    # without the integrator the offset stays at about F / (m KP)
    p, a, m = preset_gains("tuned")
    p0 = LoopGains(p.kp, 0.0, p.kd, 3, "position")
    res0 = simulate(QUAD, CascadedPID(PRM, DT, PIDSettings(p0, a, m)), Hover(target), x0,
                    25.0, world=World(dist))
    off = res0.x[-1, 9:12] - np.array(target)
    np.testing.assert_allclose(off, force / (PRM.m * p.kp), rtol=0.05, atol=2e-3)


@pytest.mark.parametrize(("target", "axis", "limit", "kind"), [
    ((0.0, 0.0, -10.0), Z, {"thrust_delta_max": 3.0}, "thrust"),   # climb at ≤ 3 N excess
    ((10.0, 0.0, 0.0), X, {"tilt_max": math.radians(15.0)}, "tilt"),
])
def test_anti_windup_bounds_overshoot_after_long_saturation(
        target: tuple[float, float, float], axis: int, limit: dict[str, float],
        kind: str) -> None:
    over = {}
    for aw in ("clamping", "none"):
        ctrl = CascadedPID(PRM, DT, tuned(anti_windup=aw, **limit))
        res = simulate(QUAD, ctrl, Hover(target), np.zeros(12), 20.0)
        sign = math.copysign(1.0, target[axis - X])
        over[aw] = float(np.max((res.x[:, axis] - target[axis - X]) * sign))
        assert ctrl.info.extra["saturation_counts"][kind] > 60  # saturated > 3 s
    # measured: z 1.41 m vs 5.23 m, x 3.33 m vs 8.48 m
    assert over["clamping"] < 0.5 * over["none"]


# ----------------------------------------------------------------------- yaw
def test_yaw_wrap_turns_two_degrees_not_358() -> None:
    x0 = QUAD.hover_state(yaw=math.radians(-179.0))
    ref = Hover((0.0, 0.0, 0.0), math.radians(179.0))
    ctrl = CascadedPID(PRM, DT)
    u = ctrl.step(0.0, x0, ref)
    assert u[TAUZ] < 0  # the short way is negative: −179° → −181° ≡ +179°
    res = simulate(QUAD, CascadedPID(PRM, DT), ref, x0, 4.0)
    psi = res.x[:, PSI]
    assert psi.min() > math.radians(-183.0) and psi.max() < math.radians(-178.9)
    assert abs(float(wrap_angle(psi[-1] - math.radians(179.0)))) < math.radians(0.05)


# ---------------------------------------------------------------- motor loop
def test_motor_loop_passes_through_without_reports_and_acts_with_them() -> None:
    x = QUAD.hover_state()
    x[X] = -0.2
    ref = Hover((0.0, 0.0, 0.0))
    a, b = CascadedPID(PRM, DT), CascadedPID(PRM, DT)
    u_pass = a.step(0.0, x, ref)
    w_d = np.sqrt(QUAD.rotor_speeds_squared(u_pass))
    # rotors exactly at their desired speeds: nothing to correct
    b.observe_rotor_speeds(w_d)
    np.testing.assert_allclose(b.step(0.0, x, ref), u_pass, rtol=1e-12, atol=1e-12)
    # rotors 10 rad/s slow: command = ω_d + KP (ω_d − ω) = ω_d + 10 (KP = 1)
    c = CascadedPID(PRM, DT)
    c.observe_rotor_speeds(w_d - 10.0)
    w_cmd = np.sqrt(QUAD.rotor_speeds_squared(c.step(0.0, x, ref)))
    np.testing.assert_allclose(w_cmd, w_d + 10.0, rtol=1e-9)
    np.testing.assert_allclose(c.integrators["motor"], 10.0 * DT)
    c.reset()
    assert all(np.all(v == 0) for v in c.integrators.values())
    with pytest.raises(ValueError, match="rotor speeds"):
        c.observe_rotor_speeds(np.array([1.0, 2.0, math.nan, 4.0]))


def test_step_converges_with_motor_lag_and_motor_loop() -> None:
    res = simulate(Plant(QUAD, Actuators(motor_tau=0.05)), CascadedPID(PRM, DT, tuned()),
                   Hover((0.5, 0.0, -0.5)), np.zeros(12), 10.0)
    assert res.exit_reason.value == "completed"
    assert np.max(np.abs(res.x[-20:, 9:12] - np.array([0.5, 0.0, -0.5]))) < 0.02


# -------------------------------------------------------------------- config
def test_table_defaults_are_the_tuned_preset_and_table3_is_selectable() -> None:
    ctrl = build_controller("pid", {}, PRM, DT)
    assert isinstance(ctrl, CascadedPID)
    for loop, row in PRESETS["tuned"].items():
        g = getattr(ctrl.settings, loop)
        np.testing.assert_array_equal(np.stack([g.kp, g.ki, g.kd]),
                                      np.repeat(np.array(row)[:, None], g.n, axis=1))
    s = build_controller("pid", {"preset": "table3"}, PRM, DT).settings  # type: ignore[attr-defined]
    for loop, row in PRESETS["table3"].items():
        g = getattr(s, loop)
        np.testing.assert_array_equal(np.stack([g.kp, g.ki, g.kd]),
                                      np.repeat(np.array(row)[:, None], g.n, axis=1))
    assert s.tilt_max == pytest.approx(math.radians(45.0))


def test_from_config_per_loop_and_per_axis_overrides() -> None:
    opts = {"preset": "tuned", "position": {"kp": [3.0, 3.0, 4.0], "z": {"ki": 0.7}},
            "angle": {"yaw": {"kp": 2.0}}, "motor": {"ki": 5.0}, "tilt_max_deg": 30.0,
            "anti_windup": "none", "derivative_filter_s": 0.01, "feedforward": True}
    s = build_controller("pid", opts, PRM, DT).settings  # type: ignore[attr-defined]
    np.testing.assert_array_equal(s.position.kp, [3.0, 3.0, 4.0])
    np.testing.assert_array_equal(s.position.ki, [0.5, 0.5, 0.7])
    np.testing.assert_array_equal(s.angle.kp, [5.0, 5.0, 2.0])
    np.testing.assert_array_equal(s.motor.ki, [5.0] * 4)
    assert s.anti_windup == "none" and s.feedforward and s.derivative_filter == 0.01
    assert s.tilt_max == pytest.approx(math.radians(30.0))


@pytest.mark.parametrize(("opts", "key"), [
    ({"position": {"kp": -1.0}}, "controller.pid.position.kp"),
    ({"angle": {"kd": math.nan}}, "controller.pid.angle.kd"),
    ({"motor": {"ki": [1.0, 2.0, -3.0, 4.0]}}, "controller.pid.motor.ki[2]"),
    ({"position": {"z": {"kd": -0.1}}}, "controller.pid.position.z.kd"),
    ({"position": {"kpp": 1.0}}, "controller.pid.position.kpp"),
    ({"position": {"w": {"kp": 1.0}}}, "controller.pid.position.w"),
    ({"angle": {"yaw": {"gain": 1.0}}}, "controller.pid.angle.yaw.gain"),
    ({"gains": 3}, "controller.pid.gains"),
    ({"position": {"kp": "fast"}}, "controller.pid.position.kp"),
    ({"position": {"kp": [1.0, 2.0]}}, "controller.pid.position.kp"),
    ({"tilt_max_deg": 95.0}, "controller.pid.tilt_max_deg"),
    ({"anti_windup": "maybe"}, "controller.pid.anti_windup"),
    ({"preset": "paper"}, "controller.pid.preset"),
    ({"derivative_filter_s": -1.0}, "controller.pid.derivative_filter_s"),
])
def test_invalid_config_names_the_key(opts: dict[str, object], key: str) -> None:
    with pytest.raises(ConfigError) as info:
        build_controller("pid", opts, PRM, DT)
    assert key in str(info.value)


def test_settings_validation_in_python() -> None:
    with pytest.raises(ValueError, match=r"position\.kp"):
        LoopGains(-1.0, 0.0, 0.0, 3, "position")
    with pytest.raises(ValueError, match="tilt_max"):
        PIDSettings(tilt_max=2.0)
    with pytest.raises(ValueError, match="dt"):
        CascadedPID(PRM, 0.0)


def test_step_rejects_nan_state_and_records_saturation() -> None:
    ctrl = CascadedPID(PRM, DT)
    x = np.zeros(12)
    x[3] = math.nan
    with pytest.raises(ValueError, match="non-finite"):
        ctrl.step(0.0, x, Hover())
    ctrl.step(0.0, np.zeros(12), Hover((5.0, 0.0, 0.0)))
    assert ctrl.info.saturated and {"tilt"} <= set(ctrl.info.extra["saturation"])
    assert ctrl.info.status == "ok" and ctrl.info.fallback == "none"


# ----------------------------------------------------------------------- CLI
def test_cli_run_circle_with_pid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["run", "circle", "--controller", "pid", "--out", str(out), "--no-plot",
                 "--duration", "4"]) == 0
    assert (out / "metrics.json").exists() and (out / "trajectory.csv").exists()
    assert "circle / pid" in capsys.readouterr().out
    bad = main(["run", "circle", "--controller", "pid", "--out", str(tmp_path / "b"),
                "--set", "controller.pid.position.kp=-2"])
    assert bad == 2
    assert "controller.pid.position.kp" in capsys.readouterr().err


def test_yaw_torque_has_the_lowest_priority_in_the_rotor_allocation() -> None:
    """A large yaw error must not push rotors out of [0, ω_max²] and so steal roll/pitch
    authority: τz is clipped to what the rotors can add on top of thrust and roll/pitch."""
    ctrl = CascadedPID(PRM, DT)
    x = QUAD.hover_state()
    x[PSI] = math.radians(170.0)
    x[0] = math.radians(25.0)  # a roll error too, so roll torque is demanded at the same time
    u = ctrl.step(0.0, x, Hover((0.0, 0.0, 0.0)))
    w2 = QUAD.rotor_speeds_squared(u)
    assert np.all(w2 >= -1e-9) and np.all(w2 <= PRM.omega_max**2 * (1 + 1e-12))
    assert abs(u[TAUZ]) > 0.0  # yaw still gets what is left
    assert "rotor" in ctrl.info.extra["saturation"]
    # roll torque is what the attitude loop asked for (unchanged by the yaw clip)
    ctrl2 = CascadedPID(PRM, DT)
    x2 = x.copy()
    x2[PSI] = 0.0
    u2 = ctrl2.step(0.0, x2, Hover((0.0, 0.0, 0.0)))
    assert u[1] == pytest.approx(u2[1])
