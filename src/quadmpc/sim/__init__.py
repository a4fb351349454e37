"""Closed-loop simulation of a controller against the plant, its result and its metrics."""

from quadmpc.sim.loop import (
    MAX_SAMPLES,
    Disturbance,
    Measurement,
    Stop,
    simulate,
)
from quadmpc.sim.metrics import compute_metrics, settling_time_and_overshoot
from quadmpc.sim.result import (
    COLUMN_UNITS,
    INPUT_UNITS,
    STATE_UNITS,
    ExitReason,
    SimResult,
)

__all__ = [
    "COLUMN_UNITS",
    "INPUT_UNITS",
    "MAX_SAMPLES",
    "STATE_UNITS",
    "Disturbance",
    "ExitReason",
    "Measurement",
    "SimResult",
    "Stop",
    "compute_metrics",
    "settling_time_and_overshoot",
    "simulate",
]
