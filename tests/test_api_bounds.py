"""API argument checks (types and bounds naming the argument), the tuned PID's feed-forward and
its input box with motor lag."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from quadmpc.config import MAX_HORIZON, FieldError, MPCSettings, pid_settings_from_dict
from quadmpc.constraints import table_i_input_box
from quadmpc.control.lqr import LQRController
from quadmpc.control.pid import CascadedPID
from quadmpc.experiments.montecarlo import run_chunk
from quadmpc.experiments.montecarlo_config import MonteCarloConfig
from quadmpc.experiments.scenario import load_scenario, run_scenario
from quadmpc.references import Hover
from quadmpc.sim import simulate
from quadmpc.vehicles.model import Quadrotor
from quadmpc.vehicles.params import UPPER_BOUNDS, QuadrotorParams

PRM = QuadrotorParams()
QUAD = Quadrotor(PRM)


# ------------------------------------------------------------------ the tuned PID
def test_tuned_pid_feeds_the_reference_forward() -> None:
    """On the built-in circle the feed-forward takes the x RMSE from 0.062 m to 0.0067 m."""
    on = run_scenario(load_scenario("circle", {"controller.kind": "pid"}))
    off = run_scenario(load_scenario("circle", {"controller.kind": "pid",
                                                "controller.pid.feedforward": False}))
    assert on.metrics["rmse"]["x"] == pytest.approx(0.00672, abs=2e-4)
    assert off.metrics["rmse"]["x"] == pytest.approx(0.0617, abs=1e-3)
    assert pid_settings_from_dict({"preset": "table3"}).feedforward is False  # the paper's


@pytest.mark.parametrize("draw", [18, 27])
def test_tuned_pid_stays_in_its_input_box_with_motor_lag(draw: int) -> None:
    """Draws of seed 7 where the motor loop used to command outside the Table I box."""
    cfg = MonteCarloConfig(runs=30, seed=7, motor_tau=0.05, controllers=("pid_tuned",))
    (row,) = run_chunk((cfg, "pid_tuned", [draw]))
    assert row["input_violations"] == 0 and row["steps"] > 0


def test_pid_motor_loop_output_is_clipped_to_the_box() -> None:
    pid = CascadedPID(PRM, 0.05, pid_settings_from_dict({}))
    box = table_i_input_box()
    x = QUAD.hover_state()
    x[9] = 3.0  # far from the target: every loop saturates
    for omega in (np.zeros(4), np.full(4, PRM.omega_max)):
        pid.reset()
        pid.observe_rotor_speeds(omega)  # rotors lagging far behind, or far ahead
        u = pid.step(0.0, x, Hover((0.0, 0.0, -2.0)))
        assert box.contains(u - QUAD.hover_input(), tol=1e-9)


# ------------------------------------------------------------------ constructors, simulate
@pytest.mark.parametrize("cls", [CascadedPID, LQRController])
def test_controllers_check_their_arguments(cls: Any) -> None:
    with pytest.raises(TypeError, match="params must be a QuadrotorParams or None, got dict"):
        cls({"m": 1.0}, 0.05)
    with pytest.raises(TypeError, match="dt must be a real number"):
        cls(PRM, "0.05")
    for bad in (0.0, -1.0, float("nan"), 1e300):
        with pytest.raises(ValueError, match="dt must be a finite number"):
            cls(PRM, bad)


def test_pid_and_lqr_settings_types() -> None:
    with pytest.raises(TypeError, match="settings must be a PIDSettings"):
        CascadedPID(PRM, 0.05, {"preset": "tuned"})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="input_box must be a Box"):
        LQRController(PRM, 0.05, input_box=(1, 2))  # type: ignore[arg-type]


@pytest.mark.parametrize(("kwargs", "exc", "msg"), [
    ({"reference": None}, TypeError, "reference must be a Reference"),
    ({"reference": {"position": [0, 0, 0]}}, TypeError, "reference must be a Reference"),
    ({"controller": None}, TypeError, "controller must have the controller protocol"),
    ({"plant": {"m": 1.0}}, TypeError, "plant must be a Plant or a Quadrotor, got dict"),
    ({"x0": np.zeros(12, complex)}, TypeError, "x0 must be real"),
    ({"t_final": 1e300}, ValueError, r"t_final must be a finite number in \(0.0, 3600.0\]"),
])
def test_simulate_checks_its_arguments(kwargs: dict[str, Any], exc: type, msg: str) -> None:
    args: dict[str, Any] = {"plant": QUAD, "controller": LQRController(PRM, 0.05),
                            "reference": Hover((0.0, 0.0, -1.0)), "x0": QUAD.hover_state(),
                            "t_final": 1.0}
    args.update(kwargs)
    with pytest.raises(exc, match=msg):
        simulate(args["plant"], args["controller"], args["reference"], args["x0"],
                 args["t_final"])


@pytest.mark.parametrize("name", sorted(UPPER_BOUNDS))
def test_params_have_upper_bounds(name: str) -> None:
    with pytest.raises(ValueError, match=f"QuadrotorParams.{name} must be at most"):
        QuadrotorParams(**{name: UPPER_BOUNDS[name] * 10})


# ------------------------------------------------------------------ config bounds
def test_horizon_bound_in_the_config_layer() -> None:
    assert MPCSettings.from_dict({"horizon": MAX_HORIZON}).horizon == MAX_HORIZON
    with pytest.raises(FieldError, match=r"controller\.mpc\.horizon must be an integer in "
                                         r"\[1, 200\], got 201") as ei:
        MPCSettings.from_dict({"horizon": MAX_HORIZON + 1})
    assert ei.value.field == "controller.mpc.horizon"
    with pytest.raises(ValueError):
        MPCSettings(horizon=100_000)


@pytest.mark.parametrize(("key", "value", "msg"), [
    ("mismatch.mass_scale", 1e-300, "mismatch.mass_scale"),
    ("mismatch.mass_scale", 1e300, "mismatch.mass_scale"),
    ("controller.pid.position.kp", 1e300, "controller.pid.position.kp"),
    ("controller.pid.angle.kd", 1e9, "controller.pid.angle.kd"),
    ("params.d", 10.0, "params.d"),
    ("params.L", 1e3, "params.L"),
    ("plant.motor_tau", 1e3, "plant.motor_tau"),
])
def test_scenario_bounds(key: str, value: float, msg: str) -> None:
    with pytest.raises(FieldError, match=msg):
        load_scenario("circle", {"controller.kind": "pid", key: value})


def test_montecarlo_config_bounds() -> None:
    with pytest.raises(ValueError, match=r"^runs must be an integer in \[1, 1000000\]"):
        MonteCarloConfig(runs=10**12)
    with pytest.raises(ValueError, match=r"names \['pid'\] more than once"):
        MonteCarloConfig(controllers=("pid", "pid"))


@pytest.mark.parametrize("cls", [CascadedPID, LQRController])
@pytest.mark.parametrize("value", [1e308, -1e308, 1e7])
def test_huge_references_are_refused_not_turned_into_nan(cls: Any, value: float) -> None:
    ctrl = cls(PRM, 0.05)
    with pytest.raises(ValueError, match=r"reference at t=0\.0 has an entry of magnitude"):
        ctrl.step(0.0, QUAD.hover_state(), Hover((value, 0.0, -1.0)))
    u = ctrl.step(0.0, QUAD.hover_state(), Hover((1e5, 0.0, -1.0)))  # large but accepted
    assert np.all(np.isfinite(u))


# ------------------------------------------------------------------ the MPC's own checks
def test_mpc_refuses_a_solver_instance_shared_by_its_subsystems() -> None:
    from quadmpc.control.mpc import CoupledMPC, DecoupledMPC
    from quadmpc.control.qp import DAQPSolver

    with pytest.raises(ValueError, match="solver: one QPSolver instance would be shared"):
        DecoupledMPC(solver=DAQPSolver(), horizon=5)
    DecoupledMPC(solver=DAQPSolver, horizon=5)  # a factory: one solver per subsystem
    CoupledMPC(solver=DAQPSolver(), horizon=5)  # one QP: an instance is fine


def test_mpc_horizon_has_the_config_layers_upper_bound() -> None:
    from quadmpc.config import MAX_HORIZON as CONFIG_MAX
    from quadmpc.control.mpc import DecoupledMPC
    from quadmpc.defaults import MAX_HORIZON

    assert MAX_HORIZON is CONFIG_MAX  # one definition, read by the config layer
    with pytest.raises(ValueError, match=r"horizon must be an integer in \[1, 200\], got 201"):
        DecoupledMPC(horizon=MAX_HORIZON + 1)


def test_mpc_and_lqr_refuse_a_complex_state() -> None:
    from quadmpc.control.lqr import LQRController
    from quadmpc.control.mpc import DecoupledMPC
    from quadmpc.references import Hover

    x = np.zeros(12, dtype=complex)
    x[9] = 1j
    for ctrl in (DecoupledMPC(horizon=5), LQRController()):
        with pytest.raises(TypeError, match="complex"):
            ctrl.step(0.0, x, Hover())


# ------------------------------------------------------------------ one set of bounds
def _all_controllers() -> list[Any]:
    from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, OffsetFreeMPC

    return [DecoupledMPC(PRM, 0.05, horizon=5), CoupledMPC(PRM, 0.05, horizon=5),
            OffsetFreeMPC(DecoupledMPC(PRM, 0.05, horizon=5)), LQRController(PRM, 0.05),
            CascadedPID(PRM, 0.05)]


@pytest.mark.parametrize("name", ["DecoupledMPC", "CoupledMPC"])
def test_mpc_constructors_refuse_before_building(name: str) -> None:
    """A horizon of 10000 is refused at once (it used to build for minutes), with the
    message of the config layer; a dict of parameters and a string dt are type errors."""
    from quadmpc.control import mpc

    cls = getattr(mpc, name)
    with pytest.raises(ValueError, match=r"^horizon must be an integer in \[1, 200\], got "
                                         r"10000$"):
        cls(PRM, 0.05, horizon=10000)
    with pytest.raises(TypeError, match=r"^horizon must be an integer in \[1, 200\], got "
                                        r"'20'$"):
        cls(PRM, 0.05, horizon="20")
    with pytest.raises(TypeError, match=r"^params must be a QuadrotorParams or None, got "
                                        r"dict$"):
        cls({"m": 1}, 0.05)
    with pytest.raises(TypeError, match=r"^dt must be a real number in \[0.0001, 1.0\], got "
                                        r"'0.05'$"):
        cls(PRM, "0.05")
    with pytest.raises(ValueError, match=r"^dt must be a finite number in \[0.0001, 1.0\]"):
        cls(PRM, 5.0)


def test_linear_mpc_shares_the_horizon_bound() -> None:
    from quadmpc.constraints import table_i_input_box, table_i_state_box
    from quadmpc.control.mpc import LinearMPC
    from quadmpc.linear.hover import discretize, linearize

    sysd = discretize(linearize(PRM), 0.05)
    with pytest.raises(ValueError, match=r"^horizon must be an integer in \[1, 200\], got 201"):
        LinearMPC(sysd.A, sysd.B, 201, 1.0, 1.0, table_i_state_box(), table_i_input_box())


@pytest.mark.parametrize("cls", [CascadedPID, LQRController])
def test_lqr_and_pid_take_the_same_dt_bounds(cls: Any) -> None:
    from quadmpc.control.mpc import DecoupledMPC

    for bad in (5e-5, 2.0):
        messages = []
        for make in (cls, DecoupledMPC):
            with pytest.raises(ValueError) as ei:
                make(PRM, bad)
            messages.append(str(ei.value))
        assert messages[0] == messages[1]
        assert messages[0].startswith("dt must be a finite number in [0.0001, 1.0]")


@pytest.mark.parametrize("index", range(5))
def test_every_step_refuses_strings_and_a_missing_reference(index: int) -> None:
    ctrl = _all_controllers()[index]
    x = QUAD.hover_state()
    with pytest.raises(TypeError, match=r"^state x must be an array of 12 real numbers"):
        ctrl.step(0.0, np.array(["0"] * 12), Hover((0.0, 0.0, -1.0)))
    with pytest.raises(TypeError, match=r"^state x must be an array of 12 real numbers"):
        ctrl.step(0.0, ["0"] * 12, Hover((0.0, 0.0, -1.0)))
    with pytest.raises(TypeError, match=r"^reference must be a Reference .* got NoneType"):
        ctrl.step(0, x, None)
    with pytest.raises(TypeError, match=r"^time t must be a real number \[s\], got '0'"):
        ctrl.step("0", x, Hover((0.0, 0.0, -1.0)))
    u = ctrl.step(0, x, Hover((0.0, 0.0, -1.0)))  # an int time is a real number
    assert u.shape == (4,) and np.all(np.isfinite(u))


@pytest.mark.parametrize(("kwargs", "exc", "msg"), [
    ({"x0": {}}, TypeError, r"^x0 must be an array of real numbers, got \{\}"),
    ({"x0": ["0"] * 12}, TypeError, r"^x0 must be an array of real numbers"),
    ({"x0": None}, TypeError, r"^x0 must be an array of real numbers, got None"),
    ({"dt": "0.05"}, TypeError, r"^dt must be a real number in \[0.0001, 1.0\], got '0.05'"),
    ({"t_final": "1.0"}, TypeError, r"^t_final must be a real number in \(0.0, 3600.0\]"),
    ({"t_final": 3601.0}, ValueError, r"^t_final must be a finite number in \(0.0, 3600.0\]"),
])
def test_simulate_refuses_strings_and_what_the_cli_refuses(kwargs: dict[str, Any], exc: type,
                                                             msg: str) -> None:
    args: dict[str, Any] = {"x0": QUAD.hover_state(), "t_final": 1.0, "dt": None}
    args.update(kwargs)
    with pytest.raises(exc, match=msg):
        simulate(QUAD, LQRController(PRM, 0.05), Hover((0.0, 0.0, -1.0)), args["x0"],
                 args["t_final"], args["dt"])


def test_simulate_and_scenario_refuse_the_same_run_length() -> None:
    """duration / dt * substeps beyond 1e7 integration steps: the same words in both."""
    from quadmpc.defaults import MAX_STEPS

    with pytest.raises(FieldError, match=r"integration steps; at most 1e\+07") as ei:
        load_scenario("hover", {"controller.kind": "lqr", "duration": 3600.0, "dt": 1e-4})
    assert ei.value.field == "duration"
    ctrl = LQRController(PRM, 1e-4)
    with pytest.raises(ValueError, match=r"integration steps; at most 1e\+07"):
        simulate(QUAD, ctrl, Hover((0.0, 0.0, -1.0)), QUAD.hover_state(), 3600.0)
    assert 3600.0 / 1e-4 * 5 > MAX_STEPS


@pytest.mark.parametrize(("key", "value", "exc"), [
    ("horizon", 10000, ValueError), ("horizon", "20", TypeError), ("horizon", 0, ValueError),
    ("dt", 2.0, ValueError), ("dt", "0.05", TypeError), ("duration", 1e9, ValueError),
])
def test_config_and_api_give_the_same_message(key: str, value: Any, exc: type) -> None:
    """The scenario's field error is the constructor's error with the dotted field name."""
    from quadmpc.control.mpc import DecoupledMPC

    path = {"horizon": "controller.mpc.horizon"}.get(key, key)
    with pytest.raises(FieldError) as cfg_err:
        load_scenario("hover", {path: value})
    if key == "duration":
        with pytest.raises(exc) as api_err:
            simulate(QUAD, LQRController(PRM, 0.05), Hover((0.0, 0.0, -1.0)),
                     QUAD.hover_state(), value)
        assert str(cfg_err.value) == str(api_err.value).replace("t_final", "duration")
        return
    with pytest.raises(exc) as api_err:
        DecoupledMPC(PRM, **{"dt": 0.05, "horizon": 5, key: value})
    assert str(cfg_err.value) == str(api_err.value).replace(key, path, 1)
