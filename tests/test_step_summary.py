"""``step_summary()`` says what ``info`` says, for every built-in controller that offers it.

:func:`~quadmpc.sim.simulate` records the step summary instead of reading each step's
``info``; these tests fly the MPC controllers (decoupled, coupled, paper and preview, the
offset-free MPC with both observers, the measurement guard around them) through ordinary
steps, QP steps with slack, solver faults with their fallbacks, clipped references and
rejected measurements, and compare the two after every step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from quadmpc import Circle, QuadrotorParams
from quadmpc.control.base import StepInfo
from quadmpc.control.faults import MeasurementGuard
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, OffsetFreeMPC
from quadmpc.control.summary import IDLE_SUMMARY, StepSummary, summarize, summary_reader
from quadmpc.vehicles.plant import Plant
from test_faults import FaultSchedule, FaultySolver, faulty_controller

pytestmark = pytest.mark.filterwarnings(
    "ignore::quadmpc.control.mpc.clipping.ReferenceClippedWarning")

PRM = QuadrotorParams()
DT = 0.05
STEPS = 60
# faults on a few steps (each fault mode once), none on the others
PLAN: list[str | None] = [None] * STEPS
for k, mode in zip((7, 15, 23, 31, 39), ("iteration_limit", "infeasible_data", "non_finite",
                                          "out_of_bounds", "raise"), strict=True):
    PLAN[k] = mode


def _controller(variant: str, schedule: FaultSchedule) -> Any:
    """``test_faults``' controllers on the schedule's faulty daqp backends (preview, paper,
    coupled, offset_free), and the offset-free MPC's coupled form."""
    def factory() -> FaultySolver:
        return FaultySolver(schedule)

    if variant == "offset_free_coupled":
        return OffsetFreeMPC(CoupledMPC(PRM, DT, horizon=10, solver=factory))
    return faulty_controller(variant.removesuffix("_bias"), schedule)


def _fly(ctrl: Any, schedule: FaultSchedule, info_first: bool,
         corrupt: dict[int, float] | None = None) -> list[StepSummary]:
    """Fly a wide circle (its reference is clipped to the MPC's box at the start) from a
    displaced, tilted state on the nominal plant; compare after every step."""
    plant = Plant(PRM)
    plant.reset()
    ref = Circle(6.0, 2.5, (0.0, 0.0), -1.0)
    x = np.zeros(12)
    x[0], x[9], x[11] = 0.5, 4.0, -1.0
    ctrl.reset()
    assert ctrl.step_summary() == IDLE_SUMMARY == summarize(StepInfo())
    seen = []
    for k in range(STEPS):
        schedule.k = k
        xm = x.copy()
        if corrupt is not None and k in corrupt:
            xm[9] = corrupt[k]
        u = ctrl.step(k * DT, xm, ref)
        if info_first:
            want = summarize(ctrl.info)
            got = ctrl.step_summary()
        else:
            got = ctrl.step_summary()
            want = summarize(ctrl.info)
        assert got == want, k
        assert type(got.clipped) is bool
        seen.append(got)
        x = plant.advance(x, np.asarray(u), DT, t=k * DT)[0]
    return seen


@pytest.mark.parametrize("info_first", [False, True])
@pytest.mark.parametrize("variant", ["preview", "paper", "coupled", "offset_free_bias",
                                     "offset_free_coupled"])
def test_step_summary_equals_the_summary_of_info(variant: str, info_first: bool) -> None:
    schedule = FaultSchedule(list(PLAN))
    seen = _fly(_controller(variant, schedule), schedule, info_first)
    assert any(s.status == "fallback" for s in seen), "the faults reached no fallback"
    assert any(s.status == "ok" for s in seen)
    assert all(s.step_time_s > 0.0 for s in seen)
    if variant != "paper":  # preview targets are clipped into the box at the start
        assert any(s.clipped for s in seen)


@pytest.mark.parametrize("variant", ["preview", "offset_free_bias"])
def test_the_guards_summary_equals_the_summary_of_its_info(variant: str) -> None:
    """Through the measurement guard: measured steps, steps flown on the prediction (a
    100 m glitch) and the hover fallback once the prediction may no longer be held."""
    schedule = FaultSchedule([None] * STEPS)
    guard = MeasurementGuard(_controller(variant, schedule), params=PRM, max_hold_steps=2,
                             on_exhausted="hover")
    glitch = {k: 100.0 for k in range(20, 25)}  # 2 held, then hover
    seen = _fly(guard, schedule, False, glitch)
    actions = [f.action for f in guard.history]
    assert "predicted" in actions and "hover" in actions and "measured" in actions
    assert any(s.fallback == "hover" for s in seen)
    assert guard.info.extra["measurement"]["action"] == guard.last_flag.action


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


def test_a_delegated_step_summary_is_not_taken_for_the_wrappers_own() -> None:
    mpc = DecoupledMPC(PRM, DT, horizon=10)
    w = _Renaming(mpc)
    assert callable(w.step_summary)  # reachable through the delegation ...
    x = np.zeros(12)
    x[11] = -1.0
    w.step(0.0, x, Circle(1.0, 0.5, (0.0, 0.0), -1.0))
    got = summary_reader(w)()  # ... but the reader goes by the wrapper's own info
    assert (got.status, got.fallback) == ("wrapped", "wrapper")
    assert summary_reader(mpc)() == mpc.step_summary()
