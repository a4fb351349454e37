"""Metrics of a closed-loop run: RMSE, max error, settling time, overshoot, effort, violations.

Positions and errors in metres (NED frame, as everywhere in quadmpc), times in seconds,
control effort in the units of ``∫‖u − ū‖² dt`` (N²·s for thrust, N²·m²·s for torques).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from quadmpc.constraints import Box
from quadmpc.vehicles.model import POS

__all__ = ["STEADY_AFTER_S", "compute_metrics", "result_metrics", "settling_time_and_overshoot",
           "solve_time_stats"]

Array = NDArray[np.float64]
AXES = ("x", "y", "z")
STEADY_AFTER_S = 5.0
"""``rmse_steady`` averages the samples with ``t ≥ STEADY_AFTER_S`` [s]."""


class RunSignals(Protocol):
    """What :func:`result_metrics` reads of a run (a :class:`~quadmpc.sim.SimResult`)."""

    t: Array
    x: Array
    u_applied: Array
    ref_position: Array
    exit_reason: Any
    fallback: list[str]
    status: list[str]
    step_time_s: Array
    slack: Array


def settling_time_and_overshoot(
    t: Array, y: Array, target: float, band: float = 0.02, abs_band: float = 0.01
) -> tuple[float | None, float]:
    """Settling time and overshoot of a scalar response to a constant target.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s].
    y : ndarray, shape (n,)
        Response (e.g. a position [m]).
    target : float
        Final value.
    band : float
        Settling band as a fraction of the initial distance ``|target − y[0]|`` (2 %).
    abs_band : float
        Smallest band, in the units of ``y`` (1 cm for positions): used when the response
        starts at (or very near) the target, where a relative band would be empty — e.g. the
        x and y axes of the hover test, which start on target and are knocked off it.

    Returns
    -------
    settling_time : float or None
        First time after which ``y`` stays within ``max(band·|target − y[0]|, abs_band)`` of
        the target [s]; ``None`` if it never settles within the run.
    overshoot : float
        Largest excursion past the target, as a fraction of the initial distance (0 if none,
        and 0 when the response starts at the target).
    """
    y = np.asarray(y, float)
    dist = float(target - y[0])
    err = np.abs(y - target)
    tol = max(band * abs(dist), abs_band)
    outside = np.flatnonzero(err > tol)
    if outside.size == 0:
        ts: float | None = float(t[0])
    elif outside[-1] == y.size - 1:
        ts = None
    else:
        ts = float(t[outside[-1] + 1])
    if abs(dist) < 1e-12:
        return ts, 0.0
    past = (y - target) * np.sign(dist)
    overshoot = float(max(0.0, past.max()) / abs(dist))
    return ts, overshoot


def compute_metrics(
    t: Array,
    x: Array,
    ref_position: Array,
    u: Array,
    u_hover: Array,
    state_box: Box | None = None,
    input_box: Box | None = None,
    step_targets: Array | None = None,
) -> dict[str, Any]:
    """Metrics of a run (JSON-serializable).

    Parameters
    ----------
    t : ndarray, shape (n + 1,)
        Sample times [s].
    x : ndarray, shape (n + 1, 12)
        States at the sample times.
    ref_position : ndarray, shape (n + 1, 3)
        Reference positions [m].
    u : ndarray, shape (n, 4)
        Applied inputs (absolute) [N, N·m].
    u_hover : ndarray, shape (4,)
        Hover input (for the effort, which is measured as a deviation from hover).
    state_box, input_box : Box, optional
        Constraint boxes; counts of samples violating them (input box in deviation form).
    step_targets : ndarray, shape (3,), optional
        For set-point runs, the constant position target: settling time and overshoot per axis.

    Returns
    -------
    dict
        ``rmse`` and ``max_error`` per axis ``x, y, z`` [m] and 3-D ``xyz``; ``rmse_steady``
        the same RMSE over the samples with ``t ≥ 5 s`` (after the start-up transient;
        ``None`` when the run ends before 5 s); ``control_effort``
        (∫‖u − ū‖² dt); ``violations`` (counts); ``settling_time``/``overshoot`` per axis if
        ``step_targets`` is given.
    """
    err = x[:, POS] - ref_position
    out: dict[str, Any] = {}
    if err.shape[0] == 0:
        nan_axes = {a: None for a in (*AXES, "xyz")}
        return {"rmse": nan_axes, "max_error": dict(nan_axes), "rmse_steady": None,
                "control_effort": 0.0,
                "violations": {"state_samples": 0, "input_samples": 0}}
    rmse = np.sqrt(np.mean(err**2, axis=0))
    out["rmse"] = {a: float(v) for a, v in zip(AXES, rmse, strict=True)}
    out["rmse"]["xyz"] = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    steady = np.asarray(t) >= STEADY_AFTER_S - 1e-9
    if float(t[-1]) >= STEADY_AFTER_S - 1e-9 and steady.any():
        es = err[steady]
        rs = np.sqrt(np.mean(es**2, axis=0))
        out["rmse_steady"] = {a: float(v) for a, v in zip(AXES, rs, strict=True)}
        out["rmse_steady"]["xyz"] = float(np.sqrt(np.mean(np.sum(es**2, axis=1))))
    else:
        out["rmse_steady"] = None
    mx = np.max(np.abs(err), axis=0)
    out["max_error"] = {a: float(v) for a, v in zip(AXES, mx, strict=True)}
    out["max_error"]["xyz"] = float(np.max(np.linalg.norm(err, axis=1)))
    if u.shape[0] > 0:
        dt = np.diff(t[: u.shape[0] + 1])
        du = u - u_hover
        out["control_effort"] = float(np.sum(np.sum(du**2, axis=1) * dt))
    else:
        out["control_effort"] = 0.0
    viol: dict[str, int] = {"state_samples": 0, "input_samples": 0}
    if state_box is not None:
        viol["state_samples"] = int(np.sum(~state_box.contains(x, tol=1e-6)))
    if input_box is not None and u.shape[0] > 0:
        viol["input_samples"] = int(np.sum(~input_box.contains(u - u_hover, tol=1e-6)))
    out["violations"] = viol
    if step_targets is not None:
        st: dict[str, float | None] = {}
        ov: dict[str, float] = {}
        for i, a in enumerate(AXES):
            ts, os_ = settling_time_and_overshoot(t, x[:, 9 + i], float(step_targets[i]))
            st[a], ov[a] = ts, os_
        out["settling_time"] = st
        out["overshoot"] = ov
    return out


def solve_time_stats(solve_t: Array) -> dict[str, float]:
    """Median, 99th percentile and maximum of per-step times ``solve_t`` [s] (a run's
    :attr:`~quadmpc.sim.SimResult.step_time_s`, the whole controller steps), in µs."""
    if solve_t.size == 0:
        return {"median": 0.0, "p99": 0.0, "max": 0.0}
    us = solve_t * 1e6
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99)),
            "max": float(us.max())}


def result_metrics(result: RunSignals, u_hover: Array, state_box: Box | None = None,
                   input_box: Box | None = None, step_targets: Array | None = None
                   ) -> dict[str, Any]:
    """All metrics of a finished run: :func:`compute_metrics` plus run statistics.

    Parameters
    ----------
    result : SimResult
        The raw signals of a run.
    u_hover : ndarray, shape (4,)
        Hover input of the plant [N, N·m].
    state_box, input_box, step_targets
        As :func:`compute_metrics`.

    Returns
    -------
    dict
        :func:`compute_metrics` entries and ``exit_reason``, ``t_end`` [s],
        ``solve_time_us`` (:func:`solve_time_stats` of the whole controller steps
        times, ``step_time_s``), ``fallbacks`` (steps with a fallback),
        ``slack_steps`` (steps with slack > 1e-9) and ``steps``.
    """
    ts = result.t
    metrics = compute_metrics(ts, result.x, result.ref_position,
                              result.u_applied[: max(len(ts) - 1, 0)], u_hover, state_box,
                              input_box, step_targets)
    metrics["exit_reason"] = str(getattr(result.exit_reason, "value", result.exit_reason))
    metrics["t_end"] = float(ts[-1]) if ts.size else 0.0
    metrics["solve_time_us"] = solve_time_stats(result.step_time_s)
    metrics["fallbacks"] = int(sum(1 for f in result.fallback if f != "none"))
    metrics["slack_steps"] = int(np.sum(result.slack > 1e-9))
    metrics["steps"] = len(result.status)
    return metrics
