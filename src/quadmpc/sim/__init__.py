"""Closed-loop simulation of a controller against the plant, its result and its metrics."""

from quadmpc.sim.loop import MAX_SAMPLES, Stop, simulate
from quadmpc.sim.metrics import (
    compute_metrics,
    result_metrics,
    settling_time_and_overshoot,
    solve_time_stats,
)
from quadmpc.sim.result import COLUMN_UNITS, INPUT_UNITS, STATE_UNITS, ExitReason, SimResult

__all__ = [
    "COLUMN_UNITS",
    "INPUT_UNITS",
    "MAX_SAMPLES",
    "STATE_UNITS",
    "ExitReason",
    "SimResult",
    "Stop",
    "compute_metrics",
    "result_metrics",
    "settling_time_and_overshoot",
    "simulate",
    "solve_time_stats",
]
