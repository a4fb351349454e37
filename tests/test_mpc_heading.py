"""MPC heading frame: tilts, rates and torques rotated by the measured yaw so the yaw-0
subsystem models hold at any heading. Closed forms first, then short closed loops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadmpc.constraints import Box, table_i_input_box, table_i_state_box
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, OffsetFreeMPC
from quadmpc.experiments.factory import build_controller
from quadmpc.linear import linearize
from quadmpc.references import Circle, Hover
from quadmpc.sim import simulate
from quadmpc.vehicles.model import PHI, POS, PSI, TAUX, TAUY, THETA, P, Q, Quadrotor
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.world.disturbances import Perturbation
from quadmpc.world.environment import perturbed_plant, perturbed_world
from quadmpc.world.forces import Wind

PRM = QuadrotorParams()
DT = 0.05
UBAR = np.array([PRM.hover_thrust, 0.0, 0.0, 0.0])


def _open_yaw_box() -> Box:
    """Table I with the yaw bound lifted (Table I holds |ψ| ≤ 45°, so a reference heading of
    90° or 180° would be clipped)."""
    lo, hi = table_i_state_box().lower.copy(), table_i_state_box().upper.copy()
    lo[PSI], hi[PSI] = -np.inf, np.inf
    return Box(lo, hi)


# ---------------------------------------------------------------- closed forms
@pytest.mark.parametrize("psi", [0.3, math.pi / 2, 2.5, -math.pi])
def test_rotation_makes_the_yaw0_model_the_yaw_psi_linearization(psi: float) -> None:
    """For the continuous hover model at yaw ψ: rotating the state into the heading frame
    and the heading-frame torques back to the body reproduces the yaw-0 model exactly, also
    with Ix ≠ Iy."""
    prm = QuadrotorParams(Ix=7e-3, Iy=9e-3)
    ctrl = DecoupledMPC(prm, DT, horizon=3)
    A0, B0 = linearize(prm, 0.0).A, linearize(prm, 0.0).B
    Ap, Bp = linearize(prm, psi).A, linearize(prm, psi).B
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=12)
        du_w = rng.normal(size=4)
        xw = ctrl.to_heading_frame(x, psi)
        du = ctrl.input_from_heading_frame(du_w, psi)
        # d/dt of the heading-frame state (ψ held, as in the linearization) vs yaw-0 model
        dx = Ap @ x + Bp @ du
        dxw = ctrl.to_heading_frame(dx, psi)
        np.testing.assert_allclose(dxw, A0 @ xw + B0 @ du_w, atol=1e-12)
        np.testing.assert_allclose(ctrl.from_heading_frame(xw, psi), x, atol=1e-14)
        np.testing.assert_allclose(ctrl.input_to_heading_frame(du, psi), du_w, atol=1e-14)


def test_helpers_are_the_identity_when_off_or_at_zero_yaw() -> None:
    x = np.random.default_rng(2).normal(size=12)
    on, off = DecoupledMPC(PRM, DT, horizon=3), DecoupledMPC(PRM, DT, 3, heading_frame=False)
    for c, psi in ((on, 0.0), (off, 1.0), (on, 1e-14)):
        np.testing.assert_array_equal(c.to_heading_frame(x, psi), x)
        np.testing.assert_array_equal(c.from_heading_frame(x, psi), x)
        np.testing.assert_array_equal(c.input_from_heading_frame(x[:4], psi), x[:4])
    # formulas of the brief at Ix = Iy: θ_w = θ cψ + φ sψ, τx = τx_w cψ + τy_w sψ
    psi = 0.4
    xw = on.to_heading_frame(x, psi)
    assert xw[THETA] == pytest.approx(x[THETA] * math.cos(psi) + x[PHI] * math.sin(psi))
    assert xw[PHI] == pytest.approx(x[PHI] * math.cos(psi) - x[THETA] * math.sin(psi))
    assert xw[Q] == pytest.approx(x[Q] * math.cos(psi) + x[P] * math.sin(psi))
    u = on.input_from_heading_frame(np.array([0.0, 0.3, -0.2, 0.0]), psi)
    assert u[TAUX] == pytest.approx(0.3 * math.cos(psi) - 0.2 * math.sin(psi))
    assert u[TAUY] == pytest.approx(-0.2 * math.cos(psi) - 0.3 * math.sin(psi))


@pytest.mark.parametrize("mode", ["paper", "preview"])
def test_zero_yaw_command_is_bit_identical(mode: str) -> None:
    """At ψ = 0 the heading frame changes nothing: same commands bit for bit, on the batched
    path, the per-subsystem path (infeasible state) and the coupled controller."""
    rng = np.random.default_rng(5)
    ref = Circle()
    pairs = [(DecoupledMPC(PRM, DT, horizon=8, mode=mode),
              DecoupledMPC(PRM, DT, horizon=8, mode=mode, heading_frame=False)),
             (CoupledMPC(PRM, DT, horizon=8, mode=mode),
              CoupledMPC(PRM, DT, horizon=8, mode=mode, heading_frame=False))]
    for on, off in pairs:
        for k in range(6):
            x = rng.uniform(0.6 * table_i_state_box().lower, 0.6 * table_i_state_box().upper)
            x[PSI] = 0.0
            if k % 3 == 0:
                x[6] = 2.0  # beyond the velocity bound: soft path
            np.testing.assert_array_equal(on.step(0.1 * k, x, ref), off.step(0.1 * k, x, ref))
            assert on.info.slack == off.info.slack


def test_commands_respect_the_body_input_box_at_any_heading() -> None:
    """The heading-frame boxes are shrunk so that the body torques stay in the box (a tight
    torque box, ±0.01 N·m, so that it binds)."""
    lo, hi = table_i_input_box().lower.copy(), table_i_input_box().upper.copy()
    lo[[TAUX, TAUY]], hi[[TAUX, TAUY]] = -0.01, 0.01
    box = Box(lo, hi)
    ctrl = DecoupledMPC(PRM, DT, horizon=8, state_box=_open_yaw_box(), input_box=box)
    rng = np.random.default_rng(7)
    hit = 0
    for k in range(20):
        x = rng.uniform(0.9 * table_i_state_box().lower, 0.9 * table_i_state_box().upper)
        x[PSI] = math.pi / 4 + 0.01 * k  # near the worst case for the box (45°)
        du = ctrl.step(0.0, x, Hover((0.0, 0.0, -1.0), float(x[PSI]))) - UBAR
        assert np.all(du <= box.upper + 1e-9) and np.all(du >= box.lower - 1e-9)
        hit += int(np.max(np.abs(du[[TAUX, TAUY]])) > 0.99 * box.upper[TAUX])
    assert hit > 0  # the torque bound was reached on some draws
    kappa = 1.0 / (abs(math.cos(x[PSI])) + abs(math.sin(x[PSI])))
    assert ctrl.frame.kappa[1] == pytest.approx(kappa)
    assert ctrl.stack is not None  # the stacked QP's input box: [δft, τx_w, τy_w, τz]
    np.testing.assert_allclose(ctrl.stack.mpc.boxes()[3], [10, 0.01 * kappa, 0.01 * kappa, 1.625])


def test_heading_frame_needs_symmetric_equal_boxes() -> None:
    lo, hi = table_i_input_box().lower.copy(), table_i_input_box().upper.copy()
    hi[TAUX] = 1.0
    with pytest.raises(ValueError, match=r"heading_frame=True .* symmetric"):
        DecoupledMPC(PRM, DT, horizon=3, input_box=Box(lo, hi))
    DecoupledMPC(PRM, DT, horizon=3, input_box=Box(lo, hi), heading_frame=False)
    with pytest.raises(ValueError, match="heading_frame must be True or False"):
        CoupledMPC(PRM, DT, horizon=3, heading_frame="yes")  # type: ignore[arg-type]
    assert not build_controller("mpc", {"heading_frame": False}, PRM, DT).heading_frame
    assert build_controller("mpc", {"coupled": True, "horizon": 3}, PRM, DT).heading_frame


# ---------------------------------------------------------------- closed loop
def _step_rmse(ctrl: object, yaw: float, t_final: float = 4.0) -> tuple[str, float]:
    """1 m step in x while the reference holds heading ``yaw`` (start: hover there)."""
    x0 = Quadrotor(PRM).hover_state(position=(0.0, 0.0, -1.0), yaw=yaw)
    res = simulate(Quadrotor(PRM), ctrl, Hover((1.0, 0.0, -1.0), yaw), x0,  # type: ignore[arg-type]
                   t_final, DT)
    e = np.linalg.norm(res.x[:, POS] - res.ref_position, axis=1)
    return res.exit_reason.value, float(np.sqrt(np.mean(e**2)))


@pytest.mark.parametrize("cls,yaw", [(DecoupledMPC, math.pi / 2), (DecoupledMPC, math.pi),
                                     (CoupledMPC, math.pi / 2)])
def test_step_at_large_heading_is_tracked_as_at_zero_heading(cls: type, yaw: float) -> None:
    sb = _open_yaw_box()
    exit0, ref0 = _step_rmse(cls(PRM, DT, state_box=sb), 0.0)
    exit_on, on = _step_rmse(cls(PRM, DT, state_box=sb), yaw)
    exit_off, off = _step_rmse(cls(PRM, DT, state_box=sb, heading_frame=False), yaw)
    assert exit0 == exit_on == "completed"
    assert on == pytest.approx(ref0, rel=1e-6)  # 90° and 180°: κ = 1, the same problem
    assert exit_off != "completed" or off > 3.0 * ref0  # the yaw-0 model at 90°/180°: wrong


def test_offset_free_wrapper_works_in_the_heading_frame() -> None:
    """Constant wind at a 90° heading: the offset-free MPC still removes the offset (its
    observers run in the heading frame), as at 0°."""
    world = Perturbation(wind=Wind((3.0, 1.0, 0.0)))
    sb = _open_yaw_box()
    errs = {}
    for yaw in (0.0, math.pi / 2):
        ctrl = OffsetFreeMPC(DecoupledMPC(PRM, DT, state_box=sb))
        x0 = Quadrotor(PRM).hover_state(position=(0.0, 0.0, -1.0), yaw=yaw)
        res = simulate(perturbed_plant(world, PRM), ctrl, Hover((0.0, 0.0, -1.0), yaw), x0,
                       10.0, DT, world=perturbed_world(world))
        assert res.exit_reason.value == "completed"
        e = np.linalg.norm(res.x[:, POS] - res.ref_position, axis=1)
        errs[yaw] = float(np.mean(e[res.t >= 8.0]))
    assert errs[0.0] < 1e-3 and errs[math.pi / 2] < 1e-3


def test_heading_frame_maps_are_inverse_and_scale_boxes_exactly() -> None:
    from quadmpc.control.mpc import HeadingFrame

    fr = HeadingFrame(PRM, table_i_state_box(), table_i_input_box())
    rng = np.random.default_rng(5)
    x, u = rng.normal(size=12), rng.normal(size=4)
    for psi in (0.0, 0.7, -2.9, math.pi):
        np.testing.assert_allclose(fr.from_frame(fr.to_frame(x, psi), psi), x, atol=1e-14)
        np.testing.assert_allclose(fr.input_from_frame(fr.input_to_frame(u, psi), psi), u,
                                   atol=1e-14)
        fr.update(psi)
        c, s = abs(math.cos(psi)), abs(math.sin(psi))
        assert fr.kappa == pytest.approx((1 / (c + s), 1 / (c + fr.rho * s)))
        _, x_hi, _, u_hi = fr.boxes()
        np.testing.assert_array_equal(x_hi[[0, 1, 3, 4]],
                                      table_i_state_box().upper[[0, 1, 3, 4]] * fr.kappa[0])
        np.testing.assert_array_equal(u_hi[[1, 2]], table_i_input_box().upper[[1, 2]]
                                      * fr.kappa[1])
        np.testing.assert_array_equal(x_hi[[2, 5, 6, 9]], table_i_state_box().upper[[2, 5, 6, 9]])
    fr.update(1e-15)  # rounding-level yaw: the identity, bit for bit
    assert (fr.c, fr.s, fr.kappa) == (1.0, 0.0, (1.0, 1.0))
    np.testing.assert_array_equal(fr.boxes()[1], table_i_state_box().upper)
