"""Fault injection: the QP solver fails at hundreds of randomly chosen steps of closed-loop runs.

A shared :class:`FaultSchedule` decides, per controller step, whether (and how) every QP
backend of the controller fails at that step: a reported iteration limit, infeasible data
handed to the real solver (lower > upper), a "solved" answer that is NaN/inf, a "solved"
answer far outside the bounds, or an exception. Properties checked at every step: the applied
command is finite and within the MPC's input bounds, a fallback is recorded exactly at the
faulted steps (and nowhere else), and the vehicle keeps flying (the run completes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadmpc import Circle, Hover, Quadrotor, QuadrotorParams, simulate
from quadmpc.constraints import table_i_input_box
from quadmpc.control.base import StepInfo
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, OffsetFreeMPC
from quadmpc.control.qp import DAQPSolver, QPResult

PRM = QuadrotorParams()
DT = 0.05
BOX = table_i_input_box()
UBAR = Quadrotor(PRM).hover_input()
MODES = ("iteration_limit", "infeasible_data", "non_finite", "out_of_bounds", "raise")

@dataclass
class FaultSchedule:
    """Which failure (if any) every QP backend produces at controller step ``k``."""

    plan: list[str | None]
    k: int = -1
    failed_solves: int = 0
    calls_at: dict[int, int] = field(default_factory=dict)

    def mode(self) -> str | None:
        return self.plan[self.k] if 0 <= self.k < len(self.plan) else None


class FaultySolver:
    """A real daqp backend that fails on the schedule's faulted steps."""

    def __init__(self, schedule: FaultSchedule) -> None:
        self.schedule = schedule
        self.inner = DAQPSolver()

    def setup(self, H, f, A, upper, lower) -> None:
        self.n = H.shape[0]
        self.inner.setup(H, f, A, upper, lower)

    def solve(self, f, upper, lower) -> QPResult:
        s = self.schedule
        s.calls_at[s.k] = s.calls_at.get(s.k, 0) + 1
        mode = s.mode()
        if mode is None:
            return self.inner.solve(f, upper, lower)
        s.failed_solves += 1
        if mode == "iteration_limit":
            res = self.inner.solve(f, upper, lower)
            return QPResult(res.z, "iteration_limit", False, 1000)
        if mode == "infeasible_data":
            # every decision variable pinned far outside the MPC's bounds (each bound pair
            # consistent, the rows then unsatisfiable): the real solver either reports
            # infeasible or returns the pinned point, which the MPC's checks must refuse
            up, lo = np.array(upper, float), np.array(lower, float)
            up[: self.n] = 1e3
            lo[: self.n] = 1e3
            return self.inner.solve(f, up, lo)
        if mode == "non_finite":
            z = np.full(self.n, np.nan)
            z[::2] = np.inf
            return QPResult(z, "solved", True, 1)
        if mode == "out_of_bounds":
            return QPResult(np.full(self.n, 1e6), "solved", True, 1)
        if mode == "raise":
            raise RuntimeError("injected backend crash")
        raise AssertionError(mode)


class Counting:
    """Controller wrapper that tells the schedule which step is being solved."""

    def __init__(self, inner: object, schedule: FaultSchedule) -> None:
        self.inner = inner
        self.schedule = schedule
        self.dt = inner.dt  # type: ignore[attr-defined]

    def reset(self) -> None:
        self.schedule.k = -1
        self.inner.reset()  # type: ignore[attr-defined]

    @property
    def info(self) -> StepInfo:
        return self.inner.info  # type: ignore[attr-defined,no-any-return]

    def step(self, t: float, x: np.ndarray, reference: object) -> np.ndarray:
        self.schedule.k += 1
        return self.inner.step(t, x, reference)  # type: ignore[attr-defined,no-any-return]


def faulty_controller(variant: str, schedule: FaultSchedule) -> object:
    def factory() -> FaultySolver:
        return FaultySolver(schedule)

    if variant == "preview":
        return DecoupledMPC(PRM, DT, horizon=10, solver=factory)
    if variant == "paper":
        return DecoupledMPC(PRM, DT, horizon=10, mode="paper", solver=factory)
    if variant == "coupled":
        return CoupledMPC(PRM, DT, horizon=10, solver=factory)
    if variant == "offset_free":
        return OffsetFreeMPC(DecoupledMPC(PRM, DT, horizon=10, solver=factory))
    raise AssertionError(variant)


def _run(variant: str, scenario: str, p_fault: float, modes: list[str], seed: int,
         t_final: float = 8.0) -> tuple[FaultSchedule, object]:
    rng = np.random.default_rng(seed)
    n = round(t_final / DT)
    plan: list[str | None] = [str(rng.choice(modes)) if rng.random() < p_fault else None
                              for _ in range(n)]
    schedule = FaultSchedule(plan)
    ctrl = Counting(faulty_controller(variant, schedule), schedule)
    if scenario == "hover":
        x0 = np.zeros(12)
        x0[0] = math.radians(40.0)
        ref: object = Hover((0.0, 0.0, -1.0))
    else:
        x0 = np.zeros(12)
        x0[9] = 1.0
        ref = Circle(1.0, 0.5)
    res = simulate(Quadrotor(PRM), ctrl, ref, x0, t_final, DT)  # type: ignore[arg-type]
    return schedule, res


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(variant=st.sampled_from(["preview", "paper", "coupled", "offset_free"]),
       scenario=st.sampled_from(["hover", "circle"]),
       p_fault=st.floats(0.1, 0.6),
       modes=st.lists(st.sampled_from(MODES), min_size=1, max_size=5, unique=True),
       seed=st.integers(0, 2**31 - 1))
def test_injected_solver_faults_never_reach_the_plant(variant: str, scenario: str,
                                                      p_fault: float, modes: list[str],
                                                      seed: int) -> None:
    schedule, res = _run(variant, scenario, p_fault, modes, seed)
    _check_run(schedule, res)


def _check_run(schedule: FaultSchedule, res: object) -> int:
    """Assert the fault-injection properties of one run; return its number of faulted steps."""
    faulted = np.array([m is not None for m in schedule.plan])
    n = len(schedule.plan)
    assert res.exit_reason.value == "completed"  # type: ignore[attr-defined]
    u = res.u_cmd  # type: ignore[attr-defined]
    assert u.shape == (n, 4)
    # every command finite and inside the MPC's hard input bounds
    assert np.all(np.isfinite(u))
    assert np.all(BOX.contains(u - UBAR, tol=1e-6)), "a command left the input bounds"
    # every faulted step recorded a fallback, and no clean step did
    fb = np.array([f != "none" for f in res.fallback])  # type: ignore[attr-defined]
    assert np.array_equal(fb, faulted), (np.flatnonzero(fb != faulted), schedule.plan)
    assert res.metrics["fallbacks"] == int(faulted.sum())  # type: ignore[attr-defined]
    assert set(res.fallback) <= {"none", "shifted_plan", "saturated_lqr"}  # type: ignore[attr-defined]
    # the backends were really asked on every faulted step
    assert all(schedule.calls_at.get(k, 0) > 0 for k in np.flatnonzero(faulted))
    return int(faulted.sum())


@pytest.mark.parametrize("mode", MODES)
def test_every_step_failing_falls_back_to_lqr_and_keeps_flying(mode: str) -> None:
    """With no solve ever succeeding, the shifted plan is never available and the saturated
    LQR law flies the vehicle (hover recovery from a 40° roll)."""
    _, res = _run("preview", "hover", 1.0, [mode], 0, t_final=5.0)
    assert set(res.fallback) == {"saturated_lqr"}  # type: ignore[attr-defined]
    assert np.all(BOX.contains(res.u_cmd - UBAR, tol=1e-6))  # type: ignore[attr-defined]
    err = np.abs(res.x[-1, 9:12] - res.ref_position[-1])  # type: ignore[attr-defined]
    assert np.all(err < 0.2)


def test_a_single_fault_uses_the_shifted_plan() -> None:
    n = round(4.0 / DT)
    plan: list[str | None] = [None] * n
    plan[40] = "iteration_limit"
    schedule = FaultSchedule(plan)
    ctrl = Counting(faulty_controller("preview", schedule), schedule)
    res = simulate(Quadrotor(PRM), ctrl, Hover((0.0, 0.0, -1.0)), np.zeros(12), 4.0, DT)  # type: ignore[arg-type]
    assert res.fallback[40] == "shifted_plan"
    assert [k for k, f in enumerate(res.fallback) if f != "none"] == [40]


def test_fault_campaign_size() -> None:
    """A fixed, seeded campaign (every controller variant, both scenarios, every fault mode)
    exercises hundreds of faulted steps, each checked like the property above."""
    totals = {"runs": 0, "faulted_steps": 0, "failed_solves": 0}
    for i, variant in enumerate(("preview", "paper", "coupled", "offset_free")):
        for j, scenario in enumerate(("hover", "circle")):
            schedule, res = _run(variant, scenario, 0.3, list(MODES), seed=100 + 10 * i + j)
            totals["faulted_steps"] += _check_run(schedule, res)
            totals["failed_solves"] += schedule.failed_solves
            totals["runs"] += 1
    print(f"\nfault injection campaign: {totals}")
    assert totals["faulted_steps"] >= 300, totals
    assert totals["failed_solves"] >= totals["faulted_steps"], totals
