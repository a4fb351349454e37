"""RotorPy vehicles ↔ QuadrotorParams: presets, rotor order, allocation, round trips."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rotorpy")

from rotorpy.vehicles.multirotor import Multirotor

from quadmpc import vehicles
from quadmpc.integrations.rotorpy import (
    allocation_matrix,
    hover_rotor_speeds,
    inputs_to_rotor_speeds,
    params_from_rotorpy,
    rotor_frame,
    rotor_order,
    rotor_speeds_to_package,
    rotor_speeds_to_rotorpy,
    rotorpy_params,
    rotorpy_vehicle,
)
from quadmpc.vehicles.model import mixing_matrix
from quadmpc.vehicles.params import QuadrotorParams

PRESETS = ("crazyflie2", "hummingbird")
FLU_TO_FRD = np.diag([1.0, 1.0, -1.0, -1.0])  # rows [T, Mx, My, Mz]: flip body y and z


@pytest.mark.parametrize("name", PRESETS)
def test_rotorpy_presets_are_the_package_presets(name: str) -> None:
    qp = rotorpy_vehicle(name)
    prm = params_from_rotorpy(qp)
    assert prm == vehicles.get(name)  # frame, omega_min, drag, motor_tau, geometry
    assert prm.frame == rotor_frame(qp) == "x"
    assert (prm.omega_min, prm.omega_max, prm.motor_tau) == (
        qp["rotor_speed_min"], qp["rotor_speed_max"], qp["tau_m"])
    # drag in closed form: 4 ω_hover (k_d, k_d, k_z)
    w = math.sqrt(qp["mass"] * 9.81 / (4 * qp["k_eta"]))
    np.testing.assert_allclose(prm.drag, 4 * w * np.array([qp["k_d"], qp["k_d"], qp["k_z"]]),
                               rtol=1e-15)
    np.testing.assert_allclose(hover_rotor_speeds(qp), prm.hover_rotor_speed, rtol=1e-12)


@pytest.mark.parametrize("name", PRESETS)
def test_package_mixing_is_rotorpy_allocation_in_rotorpy_order(name: str) -> None:
    qp = rotorpy_vehicle(name)
    order = rotor_order(qp)
    assert order == (1, 2, 3, 0)  # our rotors 1-4 are RotorPy's r2, r3, r4, r1
    f_to_tm = Multirotor(qp).f_to_TM  # RotorPy's own allocation (thrusts -> [T, M] FLU)
    np.testing.assert_allclose(allocation_matrix(qp), f_to_tm, rtol=1e-15, atol=1e-18)
    prm = params_from_rotorpy(qp)
    M = FLU_TO_FRD @ f_to_tm[:, list(order)] * prm.b
    np.testing.assert_allclose(mixing_matrix(prm), M, rtol=1e-9, atol=1e-20)


@pytest.mark.parametrize("name", [*PRESETS, "bresciani"])
def test_package_vehicle_to_rotorpy_and_back(name: str) -> None:
    prm = vehicles.get(name)
    qp = rotorpy_params(prm)
    assert rotor_frame(qp) == prm.frame and rotor_order(qp) == (1, 2, 3, 0)
    back = params_from_rotorpy(qp)
    tau = prm.motor_tau or 1e-3  # RotorPy always models a lag: 1 ms for an instant rotor
    assert back.with_(drag=prm.drag) == prm.with_(motor_tau=tau)
    np.testing.assert_allclose(back.drag, prm.drag, rtol=1e-14, atol=0)
    # RotorPy's allocation of the dict is the package's mixing matrix, columns reordered
    M = FLU_TO_FRD @ Multirotor(qp).f_to_TM[:, [1, 2, 3, 0]] * prm.b
    np.testing.assert_allclose(mixing_matrix(prm), M, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("name", PRESETS)
def test_preset_dict_matches_rotorpy_own_dict(name: str) -> None:
    ours, theirs = rotorpy_params(vehicles.get(name)), rotorpy_vehicle(name)
    for key in ("mass", "Ixx", "Iyy", "Izz", "k_eta", "k_m", "k_d", "k_z", "tau_m",
                "rotor_speed_min", "rotor_speed_max"):
        assert ours[key] == pytest.approx(theirs[key], rel=1e-14), key
    np.testing.assert_array_equal(ours["rotor_directions"], theirs["rotor_directions"])
    for k in ("r1", "r2", "r3", "r4"):
        np.testing.assert_allclose(ours["rotor_pos"][k], theirs["rotor_pos"][k], rtol=1e-10)


def test_plus_frame_keeps_the_paper_mixing() -> None:
    prm = QuadrotorParams(motor_tau=0.02)
    qp = rotorpy_params(prm)
    assert rotor_frame(qp) == "+"
    assert params_from_rotorpy(qp) == prm
    np.testing.assert_allclose(qp["rotor_pos"]["r1"], [prm.L, 0, 0])  # r1 = package rotor 4
    assert rotorpy_params(QuadrotorParams())["tau_m"] == 1e-3  # RotorPy always has a lag


def test_rotor_speeds_reorder_both_ways() -> None:
    qp = rotorpy_vehicle("crazyflie2")
    w_rp = np.array([10.0, 20.0, 30.0, 40.0])  # r1..r4
    w_pkg = rotor_speeds_to_package(qp, w_rp)
    np.testing.assert_array_equal(w_pkg, [20.0, 30.0, 40.0, 10.0])
    np.testing.assert_array_equal(rotor_speeds_to_rotorpy(qp, w_pkg), w_rp)
    two = rotor_speeds_to_package(qp, np.vstack([w_rp, 2 * w_rp]))
    np.testing.assert_array_equal(two[1], 2 * w_pkg)
    # a pure roll torque (FRD +x: right side down) speeds up the left rotors 3, 4
    prm = params_from_rotorpy(qp)
    w = rotor_speeds_to_package(qp, inputs_to_rotor_speeds(qp, [prm.hover_thrust, 1e-5, 0, 0]))
    assert w[2] > w[0] and w[3] > w[1]
    with pytest.raises(ValueError, match="shape"):
        rotor_speeds_to_package(qp, [1.0, 2.0])


def test_layouts_the_package_cannot_express_are_refused() -> None:
    qp = rotorpy_vehicle("hummingbird")
    qp["rotor_directions"] = -qp["rotor_directions"]
    with pytest.raises(ValueError, match="mirrored"):
        params_from_rotorpy(qp)
    skew = rotorpy_vehicle("hummingbird")
    skew["rotor_pos"]["r1"] = 0.17 * np.array([0.8, 0.6, 0.0])
    with pytest.raises(ValueError, match="neither"):
        rotor_order(skew)
    with pytest.raises(ValueError, match="rotor_drag"):
        rotorpy_params(QuadrotorParams(drag=(0.1, 0.2, 0.0)))
    assert rotorpy_params(QuadrotorParams(drag=(0.1, 0.2, 0.0)), rotor_drag=0.0)["k_d"] == 0.0


@pytest.mark.parametrize("name", PRESETS)
def test_carried_drag_makes_the_mpc_beat_se3_on_the_slow_circle(name: str) -> None:
    """The rotor drag that params_from_rotorpy carries is what the MPC's prediction needs:
    with it the preview MPC halves SE3Control's error, without it the MPC is worse than SE3."""
    from quadmpc.control.mpc import DecoupledMPC
    from quadmpc.integrations.rotorpy import simulate_rotorpy, simulate_se3
    from quadmpc.references import Circle

    qp = rotorpy_vehicle(name)
    prm = params_from_rotorpy(qp)
    ref = Circle(radius=1.0, omega=0.5)

    def rmse(p: QuadrotorParams) -> float:
        res = simulate_rotorpy(DecoupledMPC(p, dt=0.05), ref, vehicle=qp, duration=3.0)
        assert res.exit_reason.value == "completed"
        return float(res.metrics["rmse"]["xyz"])

    se3 = float(simulate_se3(ref, vehicle=qp, duration=3.0).metrics["rmse"]["xyz"])
    with_drag, blind = rmse(prm), rmse(prm.with_(drag=(0.0, 0.0, 0.0)))
    assert with_drag < 0.5 * se3 < se3 < blind
