"""Vehicle presets, the mixing matrix from rotor geometry, and the vehicles page as a test."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from quadmpc import Quadrotor, QuadrotorParams, vehicles
from quadmpc.vehicles.model import mixing_matrix

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_names_and_unknown_name() -> None:
    assert vehicles.names() == ["bresciani", "crazyflie2", "hummingbird"]
    with pytest.raises(ValueError, match=r"unknown vehicle 'cf2'; expected one of \['bresciani'"):
        vehicles.get("cf2")


def test_bresciani_is_todays_default_exactly() -> None:
    assert vehicles.get("bresciani") == QuadrotorParams()
    assert vehicles.get("bresciani").to_dict() == QuadrotorParams().to_dict()


def test_crazyflie_numbers() -> None:
    p = vehicles.get("crazyflie2")
    assert (p.m, p.Ix, p.Iy, p.Iz, p.L, p.b, p.d) == (0.03, 1.43e-5, 1.43e-5, 2.89e-5, 0.043,
                                                      2.3e-8, 7.8e-10)
    assert (p.frame, p.omega_min, p.omega_max, p.motor_tau) == ("x", 0.0, 2500.0, 0.072)
    w = math.sqrt(0.03 * 9.81 / (4 * 2.3e-8))
    np.testing.assert_allclose(p.drag, [4 * w * 10.2506e-07, 4 * w * 10.2506e-07,
                                        4 * w * 7.553e-07], rtol=1e-15)
    assert p.drag[0] == pytest.approx(7.333e-3, rel=1e-3)


def test_hummingbird_numbers() -> None:
    p = vehicles.get("hummingbird")
    assert (p.m, p.Ix, p.Iy, p.Iz, p.L, p.b, p.d) == (0.5, 3.65e-3, 3.68e-3, 7.03e-3, 0.17,
                                                      5.57e-6, 1.36e-7)
    assert (p.frame, p.omega_max, p.motor_tau) == ("x", 1500.0, 0.005)
    assert p.hover_rotor_speed == pytest.approx(469.204, abs=1e-3)
    assert p.drag == pytest.approx((4 * 469.2042 * 1.19e-4, 4 * 469.2042 * 1.19e-4,
                                    4 * 469.2042 * 2.32e-4), rel=1e-6)


def test_rotor_drag_at_hover_closed_form() -> None:
    # m g = 4 k ω²  ->  ω = 10 rad/s for m g = 4, k = 0.01
    assert vehicles.rotor_drag_at_hover(4.0 / 9.81, 0.01, 0.5, 2.0) == pytest.approx(
        (20.0, 20.0, 80.0), rel=1e-14)


def test_plus_mixing_is_eq_7_bit_for_bit() -> None:
    p = QuadrotorParams()
    b, d, L = p.b, p.d, p.L
    eq7 = np.array([[b, b, b, b], [-b * L, 0.0, b * L, 0.0], [0.0, -b * L, 0.0, b * L],
                    [d, -d, d, -d]])
    M = mixing_matrix(p)
    assert M.tobytes() == eq7.tobytes()  # same values and the same signs of zero


def test_x_mixing_by_hand() -> None:
    p = QuadrotorParams(frame="x", L=0.2 * math.sqrt(2), b=1e-5, d=2e-7, omega_max=1000.0)
    # rotors at (±0.2, ±0.2): 1 front-right, 2 rear-right, 3 rear-left, 4 front-left
    bl = 1e-5 * 0.2
    hand = np.array([
        [1e-5, 1e-5, 1e-5, 1e-5],
        [-bl, -bl, bl, bl],      # τx = −Σ y_i b w_i: right rotors roll left
        [bl, -bl, -bl, bl],      # τy = Σ x_i b w_i: front rotors pitch the nose up
        [2e-7, -2e-7, 2e-7, -2e-7],
    ])
    np.testing.assert_allclose(mixing_matrix(p), hand, rtol=1e-15, atol=0)


@pytest.mark.parametrize("frame", ["+", "x"])
def test_mixing_is_the_moment_of_each_rotor_force(frame: str) -> None:
    p = QuadrotorParams(frame=frame)
    M = mixing_matrix(p)
    for i, (x, y) in enumerate(p.rotor_positions):
        # r × F with F = (0, 0, −b) per unit ω² (NED: thrust along body −z)
        moment = np.cross([x, y, 0.0], [0.0, 0.0, -p.b])
        np.testing.assert_allclose(M[1:3, i], moment[:2], rtol=1e-15, atol=1e-20)
    assert np.linalg.matrix_rank(M) == 4
    # hover: every rotor at the hover speed gives exactly m g and no torque
    u = M @ np.full(4, p.hover_rotor_speed**2)
    np.testing.assert_allclose(u, [p.hover_thrust, 0, 0, 0], atol=1e-14)


def test_x_frame_matches_rotorpy_allocation() -> None:
    pytest.importorskip("rotorpy")
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    f_to_tm = Multirotor(quad_params).f_to_TM  # rows T, Mx, My, Mz (FLU) per rotor thrust
    p = vehicles.get("crazyflie2")
    # FLU -> FRD flips y and z; our rotors 1-4 are RotorPy's r2, r3, r4, r1
    ours_from_rotorpy = np.diag([1.0, 1.0, -1.0, -1.0]) @ f_to_tm[:, [1, 2, 3, 0]] * p.b
    np.testing.assert_allclose(mixing_matrix(p), ours_from_rotorpy, rtol=1e-9)


def test_quadrotor_plant_uses_the_frame() -> None:
    quad = Quadrotor(vehicles.get("crazyflie2"))
    w = quad.rotor_speeds_squared([0.3, 1e-4, 0.0, 0.0])
    # a pure roll torque in an x frame moves all four rotors
    assert np.all(np.abs(w - w.mean()) > 0)


def _python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(encoding="utf-8"), re.S)


def test_vehicles_page_runs() -> None:
    blocks = _python_blocks(DOCS / "vehicles.md")
    assert len(blocks) >= 6
    namespace: dict[str, object] = {}
    for i, block in enumerate(blocks):
        exec(compile(block, f"docs/vehicles.md block {i + 1}", "exec"), namespace)
