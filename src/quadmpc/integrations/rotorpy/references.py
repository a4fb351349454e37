"""References both ways: RotorPy trajectories as quadmpc references, and the reverse.

A RotorPy trajectory is any object with ``update(t) -> flat_output`` (a dict with ``x``,
``x_dot``, ``x_ddot``, ``x_dddot``, ``x_ddddot``, ``yaw``, ``yaw_dot`` in ENU); a quadmpc
reference is any object with ``sample(t)`` over a time or an array of times, returning a
:class:`~quadmpc.references.ReferenceSample` in NED. :class:`FromRotorPy` and
:class:`ToRotorPy` convert one into the other (frames and yaw as in
:mod:`~quadmpc.integrations.rotorpy.conventions`); :func:`as_reference` accepts either and
rejects, with a message saying what to pass instead, the per-step values that are easily
passed by mistake (a flat-output dict or a :class:`ReferenceSample`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.integrations.rotorpy.conventions import (
    enu_to_ned,
    yaw_from_rotorpy,
    yaw_rate_from_rotorpy,
    yaw_rate_to_rotorpy,
    yaw_to_rotorpy,
)
from quadmpc.references.sample import Reference, ReferenceSample
from quadmpc.vehicles.model import ned_to_enu

__all__ = ["FromRotorPy", "ToRotorPy", "as_reference", "as_trajectory"]

Array = NDArray[np.float64]


class FromRotorPy:
    """A RotorPy trajectory as a quadmpc :class:`~quadmpc.references.Reference`.

    ``sample(t)`` calls ``trajectory.update`` at every requested time, so controllers that
    preview the reference over their horizon (MPC in preview mode) see the trajectory's
    future, not only its present.

    Parameters
    ----------
    trajectory : object
        Anything with ``update(t) -> dict`` (RotorPy's trajectory interface).

    Raises
    ------
    TypeError
        If ``trajectory`` has no ``update`` method.
    """

    def __init__(self, trajectory: Any) -> None:
        if not callable(getattr(trajectory, "update", None)):
            raise TypeError(f"trajectory must have an update(t) method (RotorPy's trajectory "
                            f"interface), got {type(trajectory).__name__}")
        self.trajectory = trajectory

    def sample(self, t: float | ArrayLike) -> ReferenceSample:
        """Reference at time(s) ``t`` [s], in NED (shapes as :class:`ReferenceSample`)."""
        ts = np.asarray(t, dtype=float)
        if ts.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array of times, got shape {ts.shape}")
        if not np.all(np.isfinite(ts)):
            raise ValueError("reference time must be finite")
        flat = ts.reshape(-1)
        n = flat.size
        pos, vel, acc = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        yaw, yaw_dot = np.empty(n), np.empty(n)
        for i, ti in enumerate(flat.tolist()):
            out = self.trajectory.update(ti)
            if not isinstance(out, dict) or "x" not in out:
                raise TypeError(f"trajectory.update({ti}) must return a flat-output dict with "
                                f"key 'x', got {type(out).__name__}")
            pos[i] = np.asarray(out["x"], dtype=float).reshape(3)
            vel[i] = np.asarray(out.get("x_dot", np.zeros(3)), dtype=float).reshape(3)
            acc[i] = np.asarray(out.get("x_ddot", np.zeros(3)), dtype=float).reshape(3)
            yaw[i] = float(np.asarray(out.get("yaw", 0.0), dtype=float))
            yaw_dot[i] = float(np.asarray(out.get("yaw_dot", 0.0), dtype=float))
        res = (enu_to_ned(pos), enu_to_ned(vel), enu_to_ned(acc), yaw_from_rotorpy(yaw),
               yaw_rate_from_rotorpy(yaw_dot))
        if ts.ndim == 0:
            return ReferenceSample(res[0][0], res[1][0], res[2][0], res[3][0], res[4][0])
        return ReferenceSample(*res)


class ToRotorPy:
    """A quadmpc reference as a RotorPy trajectory (``update(t) -> flat_output``, ENU).

    Position, velocity, acceleration, yaw and yaw rate come from ``reference.sample``; jerk,
    snap and the yaw acceleration, which a quadmpc reference does not carry, are central
    differences of its acceleration and yaw rate with step ``h`` (RotorPy's SE3 controller
    uses none of them).

    Parameters
    ----------
    reference : Reference
    h : float
        Differencing step [s].
    """

    def __init__(self, reference: Reference, h: float = 1e-3) -> None:
        self.reference = as_reference(reference, "reference")
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"h must be a positive step in seconds, got {h!r}")
        self.h = float(h)

    def update(self, t: float) -> dict[str, Any]:
        """Flat outputs at time ``t`` [s]: ``x, x_dot, x_ddot, x_dddot, x_ddddot`` (3,) ENU,
        ``yaw`` [rad], ``yaw_dot`` [rad/s], ``yaw_ddot`` [rad/s²] (RotorPy's convention)."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"trajectory time must be finite, got {t!r}")
        h = self.h
        s = self.reference.sample(np.array([t - h, t, t + h]))
        acc = np.asarray(s.acceleration, dtype=float)
        yr = np.asarray(s.yaw_rate, dtype=float)
        jerk = (acc[2] - acc[0]) / (2 * h)
        snap = (acc[2] - 2 * acc[1] + acc[0]) / h**2
        return {"x": ned_to_enu(np.asarray(s.position[1], dtype=float)),
                "x_dot": ned_to_enu(np.asarray(s.velocity[1], dtype=float)),
                "x_ddot": ned_to_enu(acc[1]), "x_dddot": ned_to_enu(jerk),
                "x_ddddot": ned_to_enu(snap),
                "yaw": float(yaw_to_rotorpy(float(s.yaw[1]))),
                "yaw_dot": float(yaw_rate_to_rotorpy(float(yr[1]))),
                "yaw_ddot": float(-(yr[2] - yr[0]) / (2 * h))}


def as_reference(obj: Any, name: str = "reference") -> Reference:
    """Return ``obj`` as a quadmpc :class:`~quadmpc.references.Reference`.

    A Reference (anything with ``sample``) is returned as it is; a RotorPy trajectory
    (anything with ``update`` and no ``sample``) is wrapped in :class:`FromRotorPy`, except a
    :class:`ToRotorPy`, which gives back the reference it wraps.

    Raises
    ------
    TypeError
        For a per-step flat-output dict, a :class:`ReferenceSample` or anything else, with a
        message naming ``name`` and what to pass instead.
    """
    if isinstance(obj, ReferenceSample):
        raise TypeError(f"{name} must be a Reference (an object with sample(t) over times), "
                        "not a ReferenceSample: a sample holds the values at fixed times only; "
                        "pass the reference it was sampled from")
    if isinstance(obj, dict):
        raise TypeError(f"{name} must be a Reference (an object with sample(t)) or a RotorPy "
                        "trajectory (an object with update(t)), not a dict of values: a "
                        "per-step flat output cannot be previewed; pass the trajectory object")
    if isinstance(obj, ToRotorPy):
        return obj.reference
    if callable(getattr(obj, "sample", None)):
        ref: Reference = obj
        return ref
    if callable(getattr(obj, "update", None)):
        return FromRotorPy(obj)
    raise TypeError(f"{name} must be a Reference (an object with sample(t)) or a RotorPy "
                    f"trajectory (an object with update(t)), got {type(obj).__name__}")


def as_trajectory(obj: Any, name: str = "trajectory") -> Any:
    """Return ``obj`` as a RotorPy trajectory (``update(t)``), wrapping a quadmpc Reference.

    A :class:`FromRotorPy` gives back the trajectory it wraps. Errors as :func:`as_reference`.
    """
    if isinstance(obj, FromRotorPy):
        return obj.trajectory
    if not isinstance(obj, (dict, ReferenceSample)) and callable(getattr(obj, "update", None)) \
            and not callable(getattr(obj, "sample", None)):
        return obj
    return ToRotorPy(as_reference(obj, name))
