"""Analysis: metrics of simulated runs and the stability certificate."""

from quadmpc.sim.metrics import compute_metrics, settling_time_and_overshoot

__all__ = ["compute_metrics", "settling_time_and_overshoot"]
