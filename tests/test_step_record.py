"""The step record (:class:`~quadmpc.control.StepInfo`) of every built-in controller.

The MPC controllers (decoupled, coupled, paper and preview, the offset-free MPC with both
observers, the measurement guard around them) fly ordinary steps, QP steps with slack,
solver faults with their fallbacks, clipped references and rejected measurements; after
every step the record's timings and its per-QP records must agree with each other. Names
of older versions must fail, naming their replacement.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from quadmpc import Circle, Hover, QuadrotorParams
from quadmpc.control import LQRController
from quadmpc.control.base import StepInfo
from quadmpc.control.deadline import DeadlineGuard
from quadmpc.control.faults import MeasurementGuard
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, OffsetFreeMPC
from quadmpc.control.pid import CascadedPID
from quadmpc.control.qp import QPResult
from quadmpc.sim import simulate
from quadmpc.vehicles.plant import Plant
from test_faults import FaultSchedule, FaultySolver, faulty_controller

pytestmark = pytest.mark.filterwarnings(
    "ignore::quadmpc.control.mpc.clipping.ReferenceClippedWarning")

PRM = QuadrotorParams()
DT = 0.05
STEPS = 60
_RANK = {"none": 0, "shifted_plan": 1, "saturated_lqr": 2}
# faults on a few steps (each fault mode once), none on the others
PLAN: list[str | None] = [None] * STEPS
for k, mode in zip((7, 15, 23, 31, 39), ("iteration_limit", "infeasible_data", "non_finite",
                                          "out_of_bounds", "raise"), strict=True):
    PLAN[k] = mode


def _controller(variant: str, schedule: FaultSchedule) -> Any:
    """``test_faults``' controllers on the schedule's faulty daqp backends (preview, paper,
    coupled, offset_free), and the coupled offset-free MPC."""
    def factory() -> FaultySolver:
        return FaultySolver(schedule)

    if variant == "offset_free_coupled":
        return OffsetFreeMPC(CoupledMPC(PRM, DT, horizon=10, solver=factory))
    return faulty_controller(variant.removesuffix("_bias"), schedule)


def _check(info: StepInfo, u: np.ndarray) -> None:
    """One step's record against itself."""
    assert info is not None and info.step_time_s > 0.0
    np.testing.assert_array_equal(info.command, u)
    qps = info.qps
    if info.fallback == "hover":  # the measurement guard's own command: no QP
        assert qps is None and math.isnan(info.qp_time_s)
        return
    assert qps is not None
    if info.unconstrained:  # no solver call anywhere: no QP time
        assert math.isnan(info.qp_time_s)
        assert all(q.status == "unconstrained" and math.isnan(q.qp_time_s)
                   for q in qps.values())
    else:
        assert 0.0 < info.qp_time_s <= info.step_time_s
        assert all(math.isnan(q.qp_time_s) == (q.status == "unconstrained")
                   for q in qps.values())
        assert all(q.qp_time_s <= info.qp_time_s for q in qps.values()
                   if not math.isnan(q.qp_time_s))
    assert info.slack == max(q.slack for q in qps.values())
    assert info.iterations == (next(iter(qps.values())).iterations if info.stacked
                               else sum(q.iterations for q in qps.values()))
    worst = max((q.fallback for q in qps.values()), key=_RANK.__getitem__)
    assert info.fallback in (worst, "hover")
    assert (info.status == "ok") == (worst == "none")
    for q in qps.values():  # each QP's plan, built when read
        assert q.u_plan is not None and q.x_plan is not None
        assert q.x_plan.shape[0] == q.u_plan.shape[0] + 1 and math.isfinite(q.cost)
        np.testing.assert_array_equal(q.command, q.u_plan[0])


def _fly(ctrl: Any, schedule: FaultSchedule,
         corrupt: dict[int, float] | None = None) -> list[StepInfo]:
    """Fly a wide circle (its reference is clipped to the MPC's box at the start) from a
    displaced, tilted state on the nominal plant; check the record after every step."""
    plant = Plant(PRM)
    plant.reset()
    ref = Circle(6.0, 2.5, (0.0, 0.0), -1.0)
    x = np.zeros(12)
    x[0], x[9], x[11] = 0.5, 4.0, -1.0
    ctrl.reset()
    assert ctrl.info.command is None  # the record before any step
    seen = []
    for k in range(STEPS):
        schedule.k = k
        xm = x.copy()
        if corrupt is not None and k in corrupt:
            xm[9] = corrupt[k]
        u = ctrl.step(k * DT, xm, ref)
        info = ctrl.info
        assert ctrl.info is info  # built once per step
        _check(info, u)
        seen.append(info)
        x = plant.advance(x, np.asarray(u), DT, t=k * DT)[0]
    return seen


@pytest.mark.parametrize("variant", ["preview", "paper", "coupled", "offset_free_bias",
                                     "offset_free_coupled"])
def test_the_mpc_step_records_agree_with_their_qps(variant: str) -> None:
    schedule = FaultSchedule(list(PLAN))
    seen = _fly(_controller(variant, schedule), schedule)
    assert any(s.status == "fallback" for s in seen), "the faults reached no fallback"
    assert any(s.status == "ok" and not s.unconstrained for s in seen)
    if variant != "paper":  # preview targets are clipped into the box at the start
        assert any(s.clipped for s in seen)
    assert seen[-1].clipped_steps == sum(s.clipped for s in seen)
    if variant.startswith("offset_free"):
        assert all(s.disturbance is not None and s.disturbance_scale is not None
                   and set(s.disturbance) == set(s.qps) for s in seen)


def test_the_offset_free_step_time_covers_the_mpcs() -> None:
    ctrl = OffsetFreeMPC(DecoupledMPC(PRM, DT, horizon=10))
    x = np.zeros(12)
    x[9] = 0.5
    for k in range(5):
        ctrl.step(k * DT, x, Hover())
        assert ctrl.mpc.info.step_time_s < ctrl.info.step_time_s  # observer included
        assert ctrl.info.qps is not None


@pytest.mark.parametrize("variant", ["preview", "offset_free_bias"])
def test_the_guards_record_is_the_wrapped_controllers_with_its_flags(variant: str) -> None:
    """Through the measurement guard: measured steps, steps flown on the prediction (a
    100 m glitch) and the hover fallback once the prediction may no longer be held."""
    schedule = FaultSchedule([None] * STEPS)
    guard = MeasurementGuard(_controller(variant, schedule), params=PRM, max_hold_steps=2,
                             on_exhausted="hover")
    glitch = {k: 100.0 for k in range(20, 25)}  # 2 held, then hover
    seen = _fly(guard, schedule, glitch)
    actions = [f.action for f in guard.history]
    assert "predicted" in actions and "hover" in actions and "measured" in actions
    assert any(s.fallback == "hover" for s in seen)
    assert guard.info.extra["measurement"]["action"] == guard.last_flag.action


@pytest.mark.parametrize("make", [lambda: LQRController(PRM, DT), lambda: CascadedPID(PRM, DT)])
def test_an_explicit_law_has_no_qp_time(make: Any) -> None:
    ctrl = DeadlineGuard(make(), budget_s=10.0)
    x = np.zeros(12)
    x[9] = 0.3
    u = ctrl.step(0.0, x, Hover())
    info = ctrl.info
    assert info.status == "ok" and info.step_time_s > 0 and math.isnan(info.qp_time_s)
    assert info.qps is None and info.u_plan is None
    np.testing.assert_array_equal(info.command, u)
    assert info.extra["deadline"]["overrun"] is False


class _Renaming:
    """A wrapper that changes the status of what it wraps and delegates everything else
    through ``__getattr__`` (as wrappers often do)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    @property
    def info(self) -> StepInfo:
        info = self.inner.info
        return StepInfo("wrapped", info.step_time_s, "wrapper", info.slack)


def test_the_simulator_records_a_wrappers_own_record() -> None:
    res = simulate(Plant(PRM), _Renaming(DecoupledMPC(PRM, DT, horizon=10)), Hover(),
                   np.zeros(12), 0.2)
    assert set(res.status) == {"wrapped"} and set(res.fallback) == {"wrapper"}
    assert np.all(res.step_time_s > 0)


# ------------------------------------------------------------------ older names fail loudly
def test_old_step_record_names_fail_naming_the_replacement() -> None:
    ctrl = DecoupledMPC(PRM, DT, horizon=8)
    ctrl.step(0.0, np.zeros(12), Hover())
    info = ctrl.info
    with pytest.raises(AttributeError, match=r"step_time_s \(the whole controller step\) "
                                             r"or qp_time_s"):
        _ = info.solve_time_s
    with pytest.raises(AttributeError, match=r"info\.qps"):
        _ = info.details
    with pytest.raises(TypeError, match="step_time_s"):
        StepInfo(solve_time_s=1.0)
    with pytest.raises(TypeError, match=r"info\.qps"):
        StepInfo(details=None)
    res = ctrl.mpcs["x"].solve(np.zeros(4), np.zeros(4), [0.0])
    for old, new in (("u0", "command"), ("u", "u_plan"), ("x", "x_plan"), ("solved", "fallback")):
        with pytest.raises(AttributeError, match=new):
            getattr(res, old)
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        _ = info.nonsense


def test_old_record_types_fail_naming_the_replacement() -> None:
    import quadmpc.control as control
    import quadmpc.control.mpc as mpc

    for module in (control, mpc):
        with pytest.raises(ImportError, match="StepInfo"):
            _ = module.MPCResult
    with pytest.raises(ImportError, match="StepInfo"):
        from quadmpc.control.mpc import MPCStepDetails  # noqa: F401
    with pytest.raises(ImportError, match="StepInfo"):
        from quadmpc.control.mpc import QPDetails  # noqa: F401
    with pytest.raises(ImportError, match=r"controller\.info"):
        from quadmpc.control.summary import StepSummary  # noqa: F401
    with pytest.raises(AttributeError):
        _ = mpc.nonsense


def test_old_timing_names_of_the_qp_and_sim_results_fail_naming_the_replacement() -> None:
    r = QPResult(np.zeros(2), "solved", True, 3, 1e-5)
    assert r.qp_time_s == 1e-5
    with pytest.raises(AttributeError, match="qp_time_s"):
        _ = r.solve_time_s
    with pytest.raises(TypeError, match="qp_time_s"):
        QPResult(np.zeros(2), "solved", True, solve_time_s=1e-5)  # type: ignore[call-arg]
    res = simulate(Plant(PRM), LQRController(PRM, DT), Hover(), np.zeros(12), 0.1)
    with pytest.raises(AttributeError, match="step_time_s"):
        _ = res.solve_time_s
    assert "solve_time_s" in res.columns()  # the file's column keeps its name


def test_a_user_record_with_only_the_old_time_fails_in_the_simulator() -> None:
    class Old:
        status, fallback, slack, solve_time_s = "ok", "none", 0.0, 0.0

    class Law:
        dt = DT
        info = Old()

        def reset(self) -> None:
            pass

        def step(self, t: float, x: Any, reference: Any) -> np.ndarray:
            return np.array([PRM.hover_thrust, 0.0, 0.0, 0.0])

    with pytest.raises(AttributeError, match="step_time_s"):
        simulate(Plant(PRM), Law(), Hover(), np.zeros(12), 0.1)


def test_old_extra_keys_and_the_step_summary_fail_naming_the_replacement() -> None:
    ctrl = OffsetFreeMPC(DecoupledMPC(PRM, DT, horizon=8))
    ctrl.step(0.0, np.zeros(12), Hover())
    info = ctrl.info
    for key, field in (("qp_time_s", "info.qp_time_s"), ("disturbance", "info.disturbance"),
                       ("disturbance_scale", "info.disturbance_scale"),
                       ("batched", "info.stacked")):
        with pytest.raises(KeyError, match=field):
            _ = info.extra[key]
    with pytest.raises(KeyError, match="'nothing'"):
        _ = info.extra["nothing"]
    for c in (ctrl, ctrl.mpc, MeasurementGuard(ctrl.mpc, params=PRM),
              DeadlineGuard(ctrl.mpc, budget_s=1.0)):
        assert not hasattr(c, "step_summary")
        with pytest.raises(AttributeError, match=r"controller\.info"):
            c.step_summary()
    guarded = DeadlineGuard(ctrl, budget_s=1.0)
    guarded.step(DT, np.zeros(12), Hover())
    assert set(guarded.info.extra) == {"deadline"}
    with pytest.raises(KeyError, match=r"info\.qp_time_s"):
        _ = guarded.info.extra["qp_time_s"]


def test_dataclasses_replace_copies_a_record_with_its_lazy_fields() -> None:
    import dataclasses

    ctrl = CoupledMPC(PRM, DT, horizon=8)
    ctrl.step(0.0, np.zeros(12), Circle(6.0, 2.5, (0.0, 0.0), -1.0))
    info = ctrl.info
    got = dataclasses.replace(info, status="fallback", fallback="mine")
    assert (got.status, got.fallback, info.status, info.fallback) == (
        "fallback", "mine", "ok", "none")
    assert got.qps is info.qps and got.step_time_s == info.step_time_s
    assert got == info.replace(status="fallback", fallback="mine")
    assert dataclasses.asdict(got)["qps"]["full"]["status"] == info.qps["full"].status
