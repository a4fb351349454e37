"""Closed-loop simulation of a controller against the plant, and its result."""

from quadmpc.sim.loop import MAX_SAMPLES, Stop, simulate
from quadmpc.sim.result import COLUMN_UNITS, INPUT_UNITS, STATE_UNITS, ExitReason, SimResult

__all__ = [
    "COLUMN_UNITS",
    "INPUT_UNITS",
    "MAX_SAMPLES",
    "STATE_UNITS",
    "ExitReason",
    "SimResult",
    "Stop",
    "simulate",
]
