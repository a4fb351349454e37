"""Statistics of a Monte-Carlo campaign: Wilson intervals and the per-controller summary."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

__all__ = ["definitions", "summarize", "wilson_interval"]


class _Campaign(Protocol):
    @property
    def controllers(self) -> tuple[str, ...]: ...


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default).

    Parameters
    ----------
    successes, n : int
        ``0 ≤ successes ≤ n``, ``n ≥ 1``.
    z : float
        Normal quantile (1.96 for 95 %).

    Returns
    -------
    (low, high) : floats in [0, 1]
    """
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {successes}, {n}")
    p = successes / n
    denom = 1 + z**2 / n
    centre = (p + z**2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact ends, no round-off
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def summarize(rows: Sequence[dict[str, Any]], cfg: _Campaign) -> dict[str, Any]:
    """Per-controller summary of run rows (see
    :func:`~quadmpc.experiments.montecarlo.run_chunk`), in the order of ``cfg.controllers``."""
    out: dict[str, Any] = {}
    for name in cfg.controllers:
        rs = [r for r in rows if r["controller"] == name]
        n = len(rs)
        if n == 0:
            continue
        tracked = sum(1 for r in rs if r["tracked"])
        lo, hi = wilson_interval(tracked, n)
        err = np.array([r["rmse_after_settle"] for r in rs
                        if r["rmse_after_settle"] is not None], float)
        exits: dict[str, int] = {}
        for r in rs:
            if r["exit_reason"] != "completed":
                exits[r["exit_reason"]] = exits.get(r["exit_reason"], 0) + 1
        out[name] = {
            "runs": n,
            "tracked": tracked,
            "fraction_tracked": tracked / n,
            "fraction_tracked_wilson95": [lo, hi],
            "rmse_p50_m": float(np.percentile(err, 50)) if err.size else None,
            "rmse_p95_m": float(np.percentile(err, 95)) if err.size else None,
            "rmse_max_m": float(err.max()) if err.size else None,
            "completed_runs": int(err.size),
            "input_violation_steps": int(sum(r["input_violations"] for r in rs)),
            "runs_with_input_violations": int(sum(1 for r in rs if r["input_violations"])),
            "fallback_steps": int(sum(r["fallback_steps"] for r in rs)),
            "runs_with_fallbacks": int(sum(1 for r in rs if r["fallback_steps"])),
            "early_exits": exits,
        }
    return out


def definitions(settle_time: float, threshold: float) -> dict[str, str]:
    """What each summary field of ``montecarlo.json`` means, for a campaign measuring the RMSE
    after ``settle_time`` [s] against ``threshold`` [m]."""
    return {
        "tracked": (f"run completed and its 3-D position RMSE over t >= "
                    f"{settle_time} s is below {threshold} m"),
        "fraction_tracked_wilson95": "95 % Wilson score interval of fraction_tracked",
        "rmse_p50_m/rmse_p95_m": "percentiles of that RMSE over the completed runs",
        "input_violation_steps": ("steps whose commanded input lies outside the "
                                  "Table I input box (δft ±10 N, τ ±1.625 N·m)"),
        "fallback_steps": "steps where the MPC used a fallback (shifted plan / LQR)",
        "early_exits": "runs stopped early, by the simulator's exit reason",
        "draws": ("initial position ±1 m per axis about the reference start, roll/pitch "
                  "±30°, yaw ±180°; mass and each inertia ×[0.8, 1.2]; horizontal wind "
                  "0–5 m/s any direction + gusts (std 0–1 m/s) as air-relative drag; "
                  "one rotor at 65–100 % effectiveness"),
    }
