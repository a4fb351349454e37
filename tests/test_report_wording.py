"""The reproduction report's wording on known margins: a step not solved is an infeasible
step, a soft constraint's slack is not; a soft bound exceeded is said as the value and its
excess, not as a percentage of the bound."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from quadmpc.experiments.findings import BIND_FRACTION, constraint_usage, usage_text
from quadmpc.experiments.flight_check import DECREASE_TOL, SLACK_TOL
from quadmpc.experiments.paper_blocks import feasibility_text, flight_check_blocks
from quadmpc.experiments.report import to_markdown


def _merged(unsolved: int, slack_steps: int, max_slack: float) -> dict[str, Any]:
    return {"runs": 2, "steps": 100, "unsolved_steps": unsolved, "slack_steps": slack_steps,
            "increase_steps": 0, "max_slack": max_slack, "max_slack_run": "mpc/hover/paper/x",
            "max_relative_increase": -0.1, "max_relative_increase_run": "mpc/hover/paper/x",
            "runs_with_increase": [], "feasible": unsolved == 0 and slack_steps == 0,
            "decreasing": True, "slack_tol": SLACK_TOL, "decrease_tol": DECREASE_TOL}


def test_slack_alone_is_not_called_infeasible() -> None:
    text = feasibility_text(_merged(0, 7, 9.075))
    assert text.startswith("every step solved, with no fallback; ")
    assert "slack at 7 of 100 steps (worst 9.075" in text and "not an unsolved step" in text
    assert "infeasible" not in text and "**" not in text


def test_unsolved_steps_are_stated_in_bold() -> None:
    text = feasibility_text(_merged(3, 7, 2.0))
    assert text.startswith("**3 of 100 step(s) not solved or on a fallback**; ")
    assert feasibility_text(_merged(0, 0, 0.0)) == (
        f"every step solved, with no fallback; no soft-constraint slack above {SLACK_TOL:g}")


def test_the_body_says_what_the_headline_says() -> None:
    m = _merged(0, 7, 9.075)
    md = to_markdown(flight_check_blocks(m, {"mpc/hover/paper/x": m}))
    assert f"**recursive feasibility** — {feasibility_text(m)}; " in md


def test_soft_bound_exceeded_is_said_as_value_and_excess() -> None:
    from quadmpc.experiments.studies import RunRecord

    n = 10
    rec = RunRecord("k", "hover", {}, t=np.arange(n) * 0.05, x=np.zeros((n, 12)),
                    ref_position=np.zeros((n, 3)), u_applied=np.zeros((n - 1, 4)),
                    exit_reason="completed")
    rec.u_applied[:, 0] = 9.81
    rec.x[4, 0] = BIND_FRACTION * math.pi / 4  # roll at 98 % of 45°: binds, not exceeded
    assert constraint_usage(rec, 9.81)["exceeded"] == []
    rec.x[2, 3] = -2.0  # the roll rate p at 5 × its 0.4 rad/s soft bound, at t = 0.1 s
    rec.u_applied[:, 1] = 0.8125  # tau_x at half its 1.625 N·m bound
    u = constraint_usage(rec, 9.81)
    assert u["inputs"] == {"fraction": pytest.approx(0.5), "which": "tau_x"}
    assert u["states"]["which"] == "p" and u["fraction"] == pytest.approx(5.0)
    (e,) = u["exceeded"]
    assert (e["name"], e["unit"], e["samples"]) == ("p", "rad/s", 1)
    assert e["peak"] == pytest.approx(2.0) and e["excess"] == pytest.approx(1.6)
    assert e["t_peak"] == pytest.approx(0.1)
    text = usage_text(u)
    assert "%" not in text.split("soft state bounds exceeded")[1]
    assert "50.0% of their hard Table I bounds (tau_x)" in text
    assert "p (bound 0.4 rad/s) reaches 2 rad/s at t = 0.10 s" in text
    assert "at 1 of 10 samples, by up to 1.6 rad/s" in text
    assert usage_text(constraint_usage(None, 9.81)) == ""
