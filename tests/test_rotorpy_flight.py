"""RotorPy bridge: references both ways, the controller wrapper, flights, NaN, SE3 baseline."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rotorpy")

from rotorpy.trajectories.circular_traj import ThreeDCircularTraj

from quadmpc.control.base import StepInfo
from quadmpc.control.lqr import LQRController
from quadmpc.control.mpc import DecoupledMPC
from quadmpc.integrations.rotorpy import (
    FromRotorPy,
    RotorPyController,
    RotorPyDivergence,
    ToRotorPy,
    as_reference,
    as_trajectory,
    params_from_rotorpy,
    rotorpy_vehicle,
    simulate_rotorpy,
    simulate_se3,
    state_to_rotorpy,
    trimmed_state,
)
from quadmpc.references import Circle, Helix, Hover
from quadmpc.sim import ExitReason
from quadmpc.vehicles.params import QuadrotorParams

CF = rotorpy_vehicle("crazyflie2")
CF_PARAMS = params_from_rotorpy(CF)


# ------------------------------------------------------------------ references
def test_rotorpy_trajectory_as_reference_previews_the_future() -> None:
    traj = ThreeDCircularTraj(center=np.array([0.0, 0.0, 1.0]), radius=np.array([1.0, 1.0, 0.0]),
                              freq=np.array([0.25, 0.25, 0.25]))
    ref = FromRotorPy(traj)
    ts = np.array([0.0, 0.3, 1.7])
    s = ref.sample(ts)
    w = 2 * math.pi * 0.25
    # RotorPy's circle is x = cos, y = sin in ENU, 1 m up: NED north = ENU y, down = -up
    np.testing.assert_allclose(s.position, np.column_stack(
        [np.sin(w * ts), np.cos(w * ts), -np.ones(3)]), atol=1e-12)
    np.testing.assert_allclose(s.velocity[:, 0], w * np.cos(w * ts), atol=1e-12)
    np.testing.assert_allclose(s.yaw, math.pi / 2)  # RotorPy yaw 0 faces east: ψ = π/2
    one = ref.sample(0.3)
    assert one.position.shape == (3,) and np.ndim(one.yaw) == 0
    np.testing.assert_allclose(one.position, s.position[1])


def test_quadmpc_reference_as_rotorpy_trajectory_and_back() -> None:
    ref = Helix(radius=1.0, omega=1.0, yaw=0.4)
    traj = ToRotorPy(ref)
    f = traj.update(0.7)
    s = ref.sample(0.7)
    np.testing.assert_allclose(f["x"], [s.position[1], s.position[0], -s.position[2]])
    assert f["x_dot"][2] == pytest.approx(0.1)  # the helix climbs at 0.1 m/s
    assert f["yaw"] == pytest.approx(math.pi / 2 - 0.4)
    # jerk of the circle in closed form: d/dt of a = -w^2 r (cos, sin)
    jerk_ned = np.array([math.sin(0.7), -math.cos(0.7), 0.0])
    np.testing.assert_allclose(f["x_dddot"], [jerk_ned[1], jerk_ned[0], 0.0], atol=1e-5)
    back = FromRotorPy(traj).sample(np.linspace(0, 3, 7))
    fwd = ref.sample(np.linspace(0, 3, 7))
    for a, b in ((back.position, fwd.position), (back.velocity, fwd.velocity),
                 (back.acceleration, fwd.acceleration), (back.yaw, fwd.yaw)):
        np.testing.assert_allclose(a, b, atol=1e-12)
    assert as_trajectory(FromRotorPy(traj)) is traj


def test_per_step_values_are_refused_with_a_clear_message() -> None:
    ref = Circle()
    with pytest.raises(TypeError, match="not a ReferenceSample"):
        as_reference(ref.sample(0.0))
    with pytest.raises(TypeError, match="not a dict"):
        as_reference(ToRotorPy(ref).update(0.0))
    with pytest.raises(TypeError, match="got int"):
        as_reference(3)
    with pytest.raises(TypeError, match="not a dict"):
        RotorPyController(LQRController(CF_PARAMS, 0.05), {"x": np.zeros(3)}, CF)
    with pytest.raises(TypeError, match="not a ReferenceSample"):
        simulate_rotorpy(LQRController(CF_PARAMS, 0.05), ref.sample(0.0), duration=0.1)
    assert as_reference(ToRotorPy(ref)) is ref
    traj = ThreeDCircularTraj()
    assert isinstance(as_reference(traj), FromRotorPy)


@pytest.mark.parametrize("bad", [Circle().sample(0.0), {"x": np.zeros(3), "yaw": 0.0}])
def test_package_simulate_refuses_per_step_values(bad: Any) -> None:
    from quadmpc.sim import simulate
    from quadmpc.vehicles.model import Quadrotor

    quad = Quadrotor(CF_PARAMS)
    with pytest.raises(TypeError, match="reference must be a Reference .* got "
                       + type(bad).__name__):
        simulate(quad, LQRController(CF_PARAMS, 0.05), bad, quad.hover_state(), 0.1)


def test_trimmed_state_produces_the_reference_acceleration() -> None:
    ref = Circle(radius=1.0, omega=2.0, yaw=0.3)
    x = trimmed_state(ref)
    from quadmpc.vehicles.model import Quadrotor

    thrust = CF_PARAMS.m * np.linalg.norm(np.array([0, 0, 9.81]) - ref.sample(0.0).acceleration)
    dx = Quadrotor(CF_PARAMS.with_(g=9.81)).f(x, [thrust, 0, 0, 0])
    np.testing.assert_allclose(dx[6:9], ref.sample(0.0).acceleration, atol=1e-12)
    assert x[2] == pytest.approx(0.3)


# ------------------------------------------------------------------ wrapper
class _Recorder:
    """A controller that records when it is called and commands hover."""

    def __init__(self, dt: float, thrust: float) -> None:
        self.dt = dt
        self.thrust = thrust
        self.times: list[float] = []
        self.info = StepInfo()

    def reset(self) -> None:
        self.times = []

    def step(self, t: float, x: np.ndarray, reference: Any) -> np.ndarray:
        self.times.append(t)
        return np.array([self.thrust, 0.0, 0.0, 0.0])


def test_zero_order_hold_on_the_plant_clock() -> None:
    rec = _Recorder(0.05, CF_PARAMS.hover_thrust)
    res = simulate_rotorpy(rec, Hover((0.0, 0.0, -1.0)), duration=0.5, plant_rate=200.0)
    np.testing.assert_allclose(rec.times, np.arange(10) * 0.05, atol=1e-12)
    np.testing.assert_allclose(res.t, np.arange(11) * 0.05, atol=1e-12)
    assert res.u_cmd.shape == (10, 4) and res.rotor_speeds is not None
    with pytest.raises(ValueError, match="whole number of plant steps"):
        simulate_rotorpy(_Recorder(0.033, 0.3), Hover(), duration=0.5, plant_rate=100.0)
    # the wrapper itself: RotorPy calls it every plant step, it samples every dt
    wrap = RotorPyController(_Recorder(0.05, 0.3), Hover(), CF)
    s = state_to_rotorpy(np.zeros(12))
    fresh = [wrap.update(k * 0.01, s, None) and wrap.sampled for k in range(12)]
    assert fresh == [True, False, False, False, False] * 2 + [True, False]
    out = wrap.update(0.12, s, None)
    assert set(out) >= {"cmd_thrust", "cmd_moment", "cmd_motor_speeds", "cmd_q"}


@pytest.mark.parametrize(("make", "yaw"), [
    (lambda: LQRController(CF_PARAMS, 0.05), 2.5),
    # the MPC's default (Table I) state box holds yaw within ±45°
    (lambda: DecoupledMPC(CF_PARAMS, 0.05, horizon=10), -0.7),
], ids=["lqr", "mpc"])
def test_hover_at_a_nonzero_heading_stays_put(make: Any, yaw: float) -> None:
    target = (0.3, -0.2, -1.0)
    x0 = np.zeros(12)
    x0[2], x0[9:12] = yaw, target
    res = simulate_rotorpy(make(), Hover(target, yaw=yaw), x0=x0, duration=2.0)
    assert res.exit_reason is ExitReason.COMPLETED
    err = res.x[:, 9:12] - np.array(target)
    assert np.max(np.abs(err)) < 5e-3  # drag-free hover in RotorPy: no drift
    assert np.max(np.abs(res.x[:, 2] - yaw)) < 2e-3
    assert np.max(np.abs(res.x[:, :2])) < 2e-3


def test_motor_speed_commands_fly_like_thrust_and_moments() -> None:
    ref = Hover((0.0, 0.0, -1.0), yaw=0.5, initial=(0.0, 0.0, -0.8), step_time=0.0)
    x0 = np.zeros(12)
    x0[2], x0[11] = 0.5, -0.8
    runs = [simulate_rotorpy(LQRController(CF_PARAMS, 0.05), ref, x0=x0, duration=1.0,
                             command=c) for c in ("ctbm", "motor_speeds")]
    np.testing.assert_allclose(runs[0].x, runs[1].x, atol=1e-6)
    assert runs[0].metrics["rmse"]["z"] > 0.02  # it did move (a 20 cm step)


class _Observer(_Recorder):
    """Commands a small roll torque and records the rotor speeds it is shown."""

    def __init__(self, dt: float, thrust: float) -> None:
        super().__init__(dt, thrust)
        self.seen: list[np.ndarray] = []

    def observe_rotor_speeds(self, omega: np.ndarray) -> None:
        self.seen.append(np.array(omega))

    def step(self, t: float, x: np.ndarray, reference: Any) -> np.ndarray:
        return np.array([self.thrust, 2e-6, 0.0, 0.0])


def test_rotor_speeds_reach_the_controller_in_the_package_order() -> None:
    obs = _Observer(0.05, CF_PARAMS.hover_thrust)
    res = simulate_rotorpy(obs, Hover(), x0=np.zeros(12), duration=0.3)
    assert len(obs.seen) == 6 and res.metadata["rotor_order"] == "package"
    np.testing.assert_allclose(obs.seen[-1], res.rotor_speeds[-2], rtol=1e-12)
    # a roll torque (right side down in FRD) speeds up the package's left rotors 3 and 4
    w = res.rotor_speeds[-1]
    assert w[2] > w[0] + 0.1 and w[3] > w[1] + 0.1
    np.testing.assert_allclose(w[0], w[1], rtol=1e-9)


def test_rotor_speeds_are_reported_only_with_a_motor_lag() -> None:
    from quadmpc.integrations.rotorpy import rotorpy_params

    instant = rotorpy_params(QuadrotorParams())  # motor_tau None: RotorPy's 1 ms stand-in
    thrust = QuadrotorParams().hover_thrust
    quiet = _Observer(0.05, thrust)
    simulate_rotorpy(quiet, Hover(), vehicle=instant, x0=np.zeros(12), duration=0.2)
    assert quiet.seen == []  # as the package's plant without its motor-lag model
    forced = _Observer(0.05, thrust)
    simulate_rotorpy(forced, Hover(), vehicle=instant, x0=np.zeros(12), duration=0.2,
                     report_rotor_speeds=True)
    assert len(forced.seen) == 4


def test_package_vehicle_flies_the_same_in_rotorpy_and_in_the_package_plant() -> None:
    from quadmpc.experiments.rotorpy_study import run_scenario_rotorpy
    from quadmpc.experiments.scenario import load_scenario, run_scenario

    sc = load_scenario("circle", {"duration": 2.0, "controller.kind": "lqr"})
    native = run_scenario(sc)
    flown = run_scenario_rotorpy(sc)  # Bresciani's vehicle: no drag, 1 ms motor stand-in
    assert flown.metadata["vehicle"] == "bresciani"
    np.testing.assert_allclose(flown.x[:, 9:12], native.x[:, 9:12], atol=2e-4)
    assert flown.metrics["rmse"]["xyz"] == pytest.approx(native.metrics["rmse"]["xyz"],
                                                         rel=2e-3)


# ------------------------------------------------------------------ stop conditions
class _BadWind:
    """A wind model that goes wrong at 0.3 s (RotorPy's own safety check misses NaN)."""

    def __init__(self, value: float) -> None:
        self.value = value

    def update(self, t: float, position: np.ndarray) -> np.ndarray:
        return np.full(3, self.value) if t >= 0.3 else np.zeros(3)


@pytest.mark.parametrize("value", [np.nan, 1e300], ids=["nan", "huge"])
def test_nan_state_stops_the_flight_and_is_dropped(value: float) -> None:
    ref = Hover((0.0, 0.0, -1.0))
    x0 = np.zeros(12)
    x0[11] = -1.0
    res = simulate_rotorpy(LQRController(CF_PARAMS, 0.05), ref, x0=x0, duration=2.0,
                           wind=_BadWind(value), aero=True)
    assert res.exit_reason is ExitReason.NONFINITE_STATE
    assert np.all(np.isfinite(res.x)) and 0.25 < res.t[-1] < 0.5
    assert res.metrics["exit_reason"] == "non_finite_state"
    assert len(res.u_cmd) == len(res.t) - 1 == len(res.status)
    # the wrapper alone refuses a NaN state instead of commanding from it
    wrap = RotorPyController(LQRController(CF_PARAMS, 0.05), ref, CF)
    s = state_to_rotorpy(x0)
    s["v"] = np.array([np.nan, 0.0, 0.0])
    with pytest.raises(RotorPyDivergence, match="non_finite_state") as info:
        wrap.update(0.0, s, None)
    assert info.value.reason is ExitReason.NONFINITE_STATE


class _Spinner(_Recorder):
    def step(self, t: float, x: np.ndarray, reference: Any) -> np.ndarray:
        return np.array([self.thrust, 2e-4, 0.0, 0.0])  # a steady roll torque: it flips


def test_tilt_limit_stops_a_diverging_flight() -> None:
    res = simulate_rotorpy(_Spinner(0.05, CF_PARAMS.hover_thrust), Hover(), x0=np.zeros(12),
                           duration=5.0, tilt_limit=math.radians(60))
    assert res.exit_reason is ExitReason.TILT_LIMIT
    assert abs(res.x[-1, 0]) > math.radians(60) and res.t[-1] < 2.0


# ------------------------------------------------------------------ SE3 baseline
def _se3_by_hand(omega: float, duration: float) -> float:
    """RotorPy's SE3Control on its own circle, with RotorPy's own loop, no quadmpc code."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.multirotor import Multirotor
    from scipy.spatial.transform import Rotation

    traj = ThreeDCircularTraj(center=np.zeros(3), radius=np.array([1.0, 1.0, 0.0]),
                              freq=np.full(3, omega / (2 * math.pi)))
    f0 = traj.update(0.0)
    F = f0["x_ddot"] + np.array([0, 0, 9.81])
    b3 = F / np.linalg.norm(F)
    b2 = np.cross(b3, [1.0, 0, 0])
    b2 /= np.linalg.norm(b2)
    q = Rotation.from_matrix(np.column_stack([np.cross(b2, b3), b2, b3])).as_quat()
    speed = math.sqrt(CF["mass"] * np.linalg.norm(F) / (4 * CF["k_eta"]))
    s = {"x": f0["x"], "v": f0["x_dot"], "q": q, "w": np.zeros(3), "wind": np.zeros(3),
         "rotor_speeds": np.full(4, speed)}
    veh = Multirotor(CF, initial_state=copy.deepcopy(s), control_abstraction="cmd_ctbm")
    ctl = SE3Control(CF)
    errs = []
    for k in range(round(duration * 100) + 1):
        t = k * 0.01
        f = traj.update(t)
        errs.append(s["x"] - f["x"])
        s = veh.step(s, ctl.update(t, s, f), 0.01)
    return float(np.sqrt(np.mean(np.sum(np.array(errs) ** 2, axis=1))))


def test_se3_baseline_matches_rotorpy_flown_by_hand() -> None:
    traj = ThreeDCircularTraj(center=np.zeros(3), radius=np.array([1.0, 1.0, 0.0]),
                              freq=np.full(3, 2.0 / (2 * math.pi)))
    res = simulate_se3(traj, duration=2.0)
    assert res.exit_reason is ExitReason.COMPLETED
    assert res.metadata["controller"] == "rotorpy.SE3Control"
    assert res.metrics["rmse"]["xyz"] == pytest.approx(_se3_by_hand(2.0, 2.0), rel=1e-9)
