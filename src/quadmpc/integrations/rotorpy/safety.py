"""Stop conditions for flights in RotorPy: NaN, tilt, position, Euler singularity.

RotorPy's own safety check (speed above 20 m/s, rates above 100 rad/s) compares numbers
against limits, and NaN compares false against every limit, so a state that has become NaN
flies on unnoticed. :func:`divergence_reason` tests finiteness first, then the same limits as
the package's own plant (:func:`quadmpc.sim.simulate`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from quadmpc.sim.result import ExitReason
from quadmpc.vehicles.model import PHI, POS, THETA

__all__ = ["SINGULAR_PITCH", "RotorPyDivergence", "divergence_reason"]

SINGULAR_PITCH = math.pi / 2 - 1e-3
"""``|θ|`` [rad] at which the ZYX Euler angles a quadmpc controller sees become singular."""


class RotorPyDivergence(RuntimeError):
    """The flight was stopped: the state became non-finite or left its limits.

    Attributes
    ----------
    reason : ExitReason
        Why (``non_finite_state``, ``tilt_limit``, ``position_bound``, ``euler_singularity``).
    t : float
        Simulation time of the offending state [s].
    state : ndarray, shape (12,)
        The offending state (NED; may hold NaN).
    """

    def __init__(self, reason: ExitReason, t: float, state: NDArray[np.float64]) -> None:
        self.reason = reason
        self.t = float(t)
        self.state = np.array(state, dtype=float)
        super().__init__(f"RotorPy flight stopped at t = {self.t:.3f} s: {reason.value} "
                         f"(state {np.round(self.state, 4).tolist()})")


def divergence_reason(x: NDArray[np.float64], tilt_limit: float = math.radians(85.0),
                      position_bound: float = 1e3) -> ExitReason | None:
    """Why a quadmpc state (12,) ends a flight, or ``None`` if it may go on.

    Parameters
    ----------
    x : ndarray, shape (12,)
        State in NED (from :func:`~quadmpc.integrations.rotorpy.conventions.state_from_rotorpy`).
    tilt_limit : float
        Largest ``|φ|`` and ``|θ|`` [rad].
    position_bound : float
        Largest ``|x|``, ``|y|``, ``|z|`` [m].
    """
    if not np.all(np.isfinite(x)):
        return ExitReason.NONFINITE_STATE
    if abs(x[THETA]) >= SINGULAR_PITCH:
        return ExitReason.SINGULARITY
    if abs(x[PHI]) > tilt_limit or abs(x[THETA]) > tilt_limit:
        return ExitReason.TILT_LIMIT
    if np.any(np.abs(x[POS]) > position_bound):
        return ExitReason.POSITION_BOUND
    return None
