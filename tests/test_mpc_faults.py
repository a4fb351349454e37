"""Fault injection: QP backends that fail in every way still yield finite, in-bounds commands
with the fallback recorded (never a silent failure)."""

from __future__ import annotations

import numpy as np
import pytest

from quadmpc.constraints import table_i_input_box, table_i_state_box
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, SubsystemMPC
from quadmpc.control.qp import DAQPSolver, QPResult
from quadmpc.linear import subsystems
from quadmpc.references import Circle, Hover
from quadmpc.sim import simulate
from quadmpc.vehicles.model import Quadrotor
from quadmpc.vehicles.params import QuadrotorParams

PRM = QuadrotorParams()
DT = 0.05
BOX = table_i_input_box()


class FlakySolver:
    """Wraps DAQPSolver; after ``fail_from`` solves (or while ``switch["fail"]`` is true, if a
    shared switch is given) it fails in the chosen way."""

    def __init__(self, how: str, fail_from: int = 0, switch: dict[str, bool] | None = None
                 ) -> None:
        self.inner = DAQPSolver()
        self.how = how
        self.fail_from = fail_from
        self.switch = switch
        self.calls = 0

    def setup(self, H, f, A, upper, lower) -> None:
        self.inner.setup(H, f, A, upper, lower)
        self.n = H.shape[0]

    def solve(self, f, upper, lower) -> QPResult:
        self.calls += 1
        res = self.inner.solve(f, upper, lower)
        if self.switch is not None and not self.switch["fail"]:
            return res
        if self.switch is None and self.calls <= self.fail_from:
            return res
        if self.how == "iteration_limit":
            return QPResult(res.z, "iteration_limit", False, 1000)
        if self.how == "infeasible":
            return QPResult(np.zeros(self.n), "infeasible", False, 3)
        if self.how == "nan":  # claims success but returns NaN
            return QPResult(np.full(self.n, np.nan), "solved", True, 2)
        if self.how == "sentinel":  # claims success, returns a huge finite sentinel
            return QPResult(np.full(self.n, 1e30), "solved", True, 2)
        if self.how == "raise":
            raise RuntimeError("backend crashed")
        raise AssertionError(self.how)


def _in_bounds(u: np.ndarray) -> bool:
    du = u - np.array([PRM.hover_thrust, 0, 0, 0])
    return bool(np.all(np.isfinite(u)) and np.all(du <= BOX.upper + 1e-9)
                and np.all(du >= BOX.lower - 1e-9))


@pytest.mark.parametrize("how", ["iteration_limit", "infeasible", "nan", "sentinel", "raise"])
def test_subsystem_fallback_sequence(how: str) -> None:
    sub = subsystems(PRM, DT)["x"]
    N = 4
    mpc = SubsystemMPC(sub, N, 1.0, 1.0, table_i_state_box().select(sub.state_indices),
                       BOX.select([sub.input_index]), solver=FlakySolver(how, fail_from=1))
    x0 = np.array([0.3, 0.2, 0.5, 1.0])
    xr = np.zeros(4)
    good = mpc.solve(x0, xr, [0.0])
    assert good.fallback == "none" and (good.fallback == "none")
    seen = []
    for k in range(1, N + 2):
        res = mpc.solve(x0, xr, [0.0])
        seen.append(res.fallback)
        assert res.fallback != "none"
        assert np.all(np.isfinite(res.u_plan)) and np.all(np.abs(res.u_plan) <= 1.625 + 1e-12)
        if res.fallback == "shifted_plan":
            np.testing.assert_allclose(res.command, good.u_plan[k])
    assert seen == ["shifted_plan"] * (N - 1) + ["saturated_lqr"] * 2
    # the LQR fallback is the saturated law
    u_lqr = np.clip(mpc.K @ (x0 - xr), -1.625, 1.625)
    np.testing.assert_allclose(res.command, u_lqr)


def test_no_plan_goes_straight_to_lqr_and_reset_clears_plan() -> None:
    sub = subsystems(PRM, DT)["z"]
    mpc = SubsystemMPC(sub, 5, 1.0, 1.0, table_i_state_box().select(sub.state_indices),
                       BOX.select([sub.input_index]), solver=FlakySolver("infeasible", 1))
    mpc.solve(np.zeros(2), np.array([0.0, -1.0]), [0.0])
    mpc.reset()
    res = mpc.solve(np.zeros(2), np.array([0.0, -1.0]), [0.0])
    assert res.fallback == "saturated_lqr"
    assert res.status == "infeasible"


def test_real_daqp_iteration_limit_is_caught() -> None:
    sub = subsystems(PRM, DT)["x"]
    mpc = SubsystemMPC(sub, 20, 1.0, 1.0, table_i_state_box().select(sub.state_indices),
                       BOX.select([sub.input_index]), solver=DAQPSolver(iter_limit=1))
    res = mpc.solve(np.array([0.5, 0.3, 0.9, -4.0]), np.array([0, 0, 0, 4.0]), [0.0])
    assert res.status == "iteration_limit"
    assert res.fallback == "saturated_lqr"
    assert np.all(np.abs(res.u_plan) <= 1.625 + 1e-12)


@pytest.mark.parametrize("how", ["iteration_limit", "nan", "raise"])
def test_controllers_record_fallback(how: str) -> None:
    ref = Hover(position=(0.5, 0.0, -1.0))
    x = np.zeros(12)
    x[0] = 0.3
    switch = {"fail": False}

    def flaky() -> FlakySolver:
        return FlakySolver(how, switch=switch)

    # a factory: the hard-first fast path and the soft QP both get a failing backend
    dec = DecoupledMPC(PRM, DT, horizon=6,
                       solver={"x": flaky, "y": None, "z": None, "yaw": None})
    cou = CoupledMPC(PRM, DT, horizon=6, solver=flaky)
    assert dec.mpcs["x"].hard_first and cou.mpc.hard_first
    for ctrl in (dec, cou):
        switch["fail"] = False
        u = ctrl.step(0.0, x, ref)
        assert ctrl.info.fallback == "none"
        switch["fail"] = True
        u = ctrl.step(DT, x, ref)
        assert _in_bounds(u)
        assert ctrl.info.fallback == "shifted_plan"
        assert ctrl.info.status == "fallback"
    assert dec.info.qps["x"].fallback == "shifted_plan"
    assert dec.info.qps["y"].fallback == "none"


def test_simulation_with_always_failing_solver_stays_finite_and_logs() -> None:
    ctrl = DecoupledMPC(PRM, DT, horizon=10, solver=lambda: FlakySolver("nan", 0))
    x0 = np.zeros(12)
    x0[9] = 1.0
    res = simulate(Quadrotor(PRM), ctrl, Circle(), x0, 2.0)
    assert res.exit_reason.value == "completed"
    assert set(res.fallback) == {"saturated_lqr"}
    assert res.metrics["fallbacks"] == len(res.fallback)
    assert np.all(np.isfinite(res.u_cmd))
    du = res.u_cmd - np.array([PRM.hover_thrust, 0, 0, 0])
    assert np.all(du <= BOX.upper + 1e-9) and np.all(du >= BOX.lower - 1e-9)
