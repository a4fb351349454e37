"""Metrics of a closed-loop run: RMSE, max error, settling time, overshoot, effort, violations.

Positions and errors in metres (NED frame, as everywhere in quadmpc), times in seconds,
control effort in the units of ``∫‖u − ū‖² dt`` (N²·s for thrust, N²·m²·s for torques).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..constraints import Box

__all__ = ["compute_metrics", "settling_time_and_overshoot"]

Array = NDArray[np.float64]
AXES = ("x", "y", "z")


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
        ``rmse`` and ``max_error`` per axis ``x, y, z`` [m] and 3-D ``xyz``; ``control_effort``
        (∫‖u − ū‖² dt); ``violations`` (counts); ``settling_time``/``overshoot`` per axis if
        ``step_targets`` is given.
    """
    from ..model import POS

    err = x[:, POS] - ref_position
    out: dict[str, Any] = {}
    if err.shape[0] == 0:
        nan_axes = {a: None for a in (*AXES, "xyz")}
        return {"rmse": nan_axes, "max_error": dict(nan_axes), "control_effort": 0.0,
                "violations": {"state_samples": 0, "input_samples": 0}}
    rmse = np.sqrt(np.mean(err**2, axis=0))
    out["rmse"] = {a: float(v) for a, v in zip(AXES, rmse, strict=True)}
    out["rmse"]["xyz"] = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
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
