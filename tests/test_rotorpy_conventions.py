"""RotorPy bridge: frame, quaternion, rate, velocity, yaw and input conversions; vehicles."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("rotorpy")

from scipy.spatial.transform import Rotation

from patience import patience
from quadmpc.integrations.rotorpy import (
    attitude_from_quaternion,
    inputs_from_rotorpy,
    inputs_to_rotor_speeds,
    inputs_to_rotorpy,
    params_from_rotorpy,
    quaternion_from_attitude,
    rotor_speeds_to_inputs,
    rotorpy_vehicle,
    state_from_rotorpy,
    state_to_rotorpy,
    vehicle_names,
    yaw_from_rotorpy,
    yaw_rate_from_rotorpy,
    yaw_rate_to_rotorpy,
    yaw_to_rotorpy,
)
from quadmpc.vehicles.model import Quadrotor, rotation_matrix

ROOT = Path(__file__).resolve().parents[1]
angle = st.floats(-1.4, 1.4)
heading = st.floats(-3.1, 3.1)
small = st.floats(-5.0, 5.0)


def _state(phi: float, theta: float, psi: float, rest: list[float]) -> np.ndarray:
    return np.array([phi, theta, psi, *rest])


@settings(max_examples=60, deadline=None)
@given(angle, angle, heading, st.lists(small, min_size=9, max_size=9))
def test_state_round_trip(phi: float, theta: float, psi: float, rest: list[float]) -> None:
    x = _state(phi, theta, psi, rest)
    back = state_from_rotorpy(state_to_rotorpy(x))
    np.testing.assert_allclose(back, x, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(angle, angle, heading)
def test_quaternion_is_the_rotated_frame(phi: float, theta: float, psi: float) -> None:
    q = quaternion_from_attitude(phi, theta, psi)
    assert q[3] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
    R = Rotation.from_quat(q).as_matrix()
    R_ned = rotation_matrix(phi, theta, psi)
    C = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
    # thrust: RotorPy body +z in ENU is the NED thrust direction (body -z) mapped to ENU
    np.testing.assert_allclose(R @ [0, 0, 1], C @ (R_ned @ [0, 0, -1]), atol=1e-12)
    # the nose: body x is the same physical axis in both
    np.testing.assert_allclose(R @ [1, 0, 0], C @ (R_ned @ [1, 0, 0]), atol=1e-12)
    np.testing.assert_allclose(attitude_from_quaternion(q), [phi, theta, psi], atol=1e-9)
    np.testing.assert_allclose(attitude_from_quaternion(-q), [phi, theta, psi], atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(heading, st.floats(-10, 10))
def test_yaw_helpers(psi: float, rate: float) -> None:
    y = float(yaw_to_rotorpy(psi))
    assert float(yaw_from_rotorpy(y)) == pytest.approx(psi, abs=1e-12)
    assert float(yaw_rate_from_rotorpy(yaw_rate_to_rotorpy(rate))) == pytest.approx(rate)
    # level attitude: RotorPy's yaw is the heading of the nose, from east towards north
    R = Rotation.from_quat(quaternion_from_attitude(0.0, 0.0, psi)).as_matrix()
    nose = R @ [1, 0, 0]
    assert math.remainder(math.atan2(nose[1], nose[0]) - y, 2 * math.pi) == pytest.approx(
        0.0, abs=1e-9)


def test_velocity_rates_and_positions_map_axis_by_axis() -> None:
    x = np.zeros(12)
    x[3:6] = [0.1, 0.2, 0.3]  # p, q, r (FRD)
    x[6:9] = [1.0, 2.0, 3.0]  # north, east, down
    x[9:12] = [4.0, 5.0, -6.0]  # 6 m up
    s = state_to_rotorpy(x, wind=(1.0, 0.0, 0.0))
    np.testing.assert_allclose(s["w"], [0.1, -0.2, -0.3])
    np.testing.assert_allclose(s["v"], [2.0, 1.0, -3.0])
    np.testing.assert_allclose(s["x"], [5.0, 4.0, 6.0])
    np.testing.assert_allclose(s["wind"], [0.0, 1.0, 0.0])  # a north wind blows along ENU y


def test_yaw_hint_keeps_the_heading_continuous() -> None:
    x = np.zeros(12)
    x[2] = 3.1
    s = state_to_rotorpy(x)
    assert state_from_rotorpy(s, yaw_hint=-3.0)[2] == pytest.approx(3.1 - 2 * math.pi)
    assert state_from_rotorpy(s, yaw_hint=9.4)[2] == pytest.approx(3.1 + 2 * math.pi)


@settings(max_examples=40, deadline=None)
@given(st.floats(0, 20), small, small, small)
def test_inputs_round_trip(ft: float, tx: float, ty: float, tz: float) -> None:
    thrust, moment = inputs_to_rotorpy([ft, tx, ty, tz])
    np.testing.assert_allclose(inputs_from_rotorpy(thrust, moment), [ft, tx, ty, tz])


def test_state_from_rotorpy_rejects_what_is_not_a_state() -> None:
    with pytest.raises(TypeError, match="keys"):
        state_from_rotorpy({"x": np.zeros(3)})
    with pytest.raises(TypeError, match="state dict"):
        state_from_rotorpy(np.zeros(12))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="shape"):
        state_to_rotorpy(np.zeros(13))


def test_nan_quaternion_gives_nan_angles_not_an_error() -> None:
    s = state_to_rotorpy(np.zeros(12))
    s["q"] = np.full(4, np.nan)
    x = state_from_rotorpy(s)
    assert np.all(np.isnan(x[:3])) and np.all(np.isfinite(x[3:]))


@pytest.mark.parametrize("vehicle", ["crazyflie2", "hummingbird"])
@settings(max_examples=15, deadline=None)
@given(angle, angle, heading, st.lists(st.floats(-2, 2), min_size=3, max_size=3),
       st.floats(0.7, 1.3), st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3))
def test_rotorpy_dynamics_match_the_package_model(vehicle: str, phi: float, theta: float,
                                                  psi: float, rates: list[float], thrust: float,
                                                  torque: list[float]) -> None:
    """RotorPy's accelerations (drag off) are the package model's, converted: every frame,
    sign and rate convention at once."""
    from rotorpy.vehicles.multirotor import Multirotor

    qp = rotorpy_vehicle(vehicle)
    prm = params_from_rotorpy(qp)
    x = np.zeros(12)
    x[:3] = phi, theta, psi
    x[3:6] = rates
    # torques scaled by the vehicle's inertia, inside what the rotors give at that thrust
    u = np.array([thrust * prm.hover_thrust, *(np.array(torque) * prm.Ix * 10)])
    omega = inputs_to_rotor_speeds(qp, u)
    np.testing.assert_allclose(rotor_speeds_to_inputs(qp, omega), u, rtol=1e-9, atol=1e-12)
    s = state_to_rotorpy(x, rotor_speeds=omega)
    veh = Multirotor(qp, initial_state=s, control_abstraction="cmd_motor_speeds", aero=False)
    sd = veh.statedot(s, {"cmd_motor_speeds": omega}, 0.01)
    dx = Quadrotor(prm).f(x, u)
    C = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
    np.testing.assert_allclose(sd["vdot"], C @ dx[6:9], rtol=0, atol=1e-12)
    np.testing.assert_allclose(sd["wdot"], dx[3:6] * [1, -1, -1], rtol=0, atol=1e-10)


def test_vehicle_names_and_errors() -> None:
    assert {"crazyflie2", "hummingbird"} <= set(vehicle_names())
    assert rotorpy_vehicle("crazyflie")["mass"] == 0.03
    with pytest.raises(ValueError, match="crazyflie2"):
        rotorpy_vehicle("nope")
    qp = rotorpy_vehicle("hummingbird")
    qp["num_rotors"] = 6
    with pytest.raises(ValueError, match="quadrotor"):
        params_from_rotorpy(qp)
    with pytest.raises(TypeError, match="dict"):
        params_from_rotorpy([1, 2])  # type: ignore[arg-type]


def test_missing_rotorpy_is_a_clear_import_error() -> None:
    code = ("import sys; sys.modules['rotorpy'] = None\n"
            "import quadmpc.integrations.rotorpy")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"PYTHONPATH": str(ROOT / "src"), "PATH": ""}, timeout=patience(120))
    assert proc.returncode != 0
    assert 'pip install "quadmpc[rotorpy]"' in proc.stderr


def test_nothing_else_in_quadmpc_imports_rotorpy() -> None:
    src = ROOT / "src" / "quadmpc"
    offenders = []
    for path in src.rglob("*.py"):
        rel = path.relative_to(src).as_posix()
        if rel.startswith("integrations/rotorpy/") or rel == "experiments/rotorpy_study.py":
            continue
        text = path.read_text()
        if "import rotorpy" in text or "from rotorpy" in text:
            offenders.append(rel)
    assert offenders == []
