"""What one MPC solve returns, and the typed step details of the MPC controllers."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.base import StepInfo

__all__ = ["MPCResult", "MPCStepDetails", "QPDetails", "objective", "qp_details", "step_details",
           "step_record"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MPCResult:
    """Outcome of one MPC solve.

    Attributes
    ----------
    u0 : ndarray, shape (m,)
        First move (deviation input) — the one to apply.
    u : ndarray, shape (N, m)
        The input plan.
    x : ndarray, shape (N + 1, n)
        Predicted states (``x[0] = x0``) under ``u`` and the model.
    status : str
        Solver status (``"solved"``, ``"unconstrained"`` when the unconstrained optimum was
        feasible and no QP was solved, ``"iteration_limit"``, ``"not_finite"``, …).
    qp_time_s : float
        Wall time from the first check of the unconstrained optimum to the accepted
        solution (or the fallback decision) [s].
    slack : float
        Largest state-constraint slack in the plan [constraint units].
    iterations : int
        Solver iterations (0 when no QP was solved).
    fallback : str
        ``"none"``, ``"shifted_plan"`` or ``"saturated_lqr"``.
    solved : bool
        True if the QP solution passed every check and was used.
    cost : float
        Value of the MPC objective (incl. the slack penalty) for the returned plan.
    """

    u0: Array
    u: Array
    x: Array
    status: str
    qp_time_s: float
    slack: float
    iterations: int
    fallback: str
    solved: bool
    cost: float

    @property
    def solve_time_s(self) -> float:
        """Alias of :attr:`qp_time_s` (read-only)."""
        return self.qp_time_s


def objective(X: Array, U: Array, xr: Array, ur: Array, s: Array, Q: Array, R: Array,
              P: Array | None, rho: float, eps: float) -> float:
    """MPC objective of states ``X`` (N+1, n), inputs ``U`` (N, m), targets ``xr``
    (N+1, n) or (n,), ``ur`` (N, m) or (m,), slacks ``s`` (negative parts ignored);
    ``P`` None for no terminal cost."""
    N = U.shape[0]
    e = X - xr
    du = U - ur
    J = float(np.einsum("ki,ij,kj->", e[:N], Q, e[:N]))
    J += float(np.einsum("ki,ij,kj->", du, R, du))
    if P is not None:
        J += float(e[N] @ P @ e[N])
    sp = np.maximum(np.asarray(s, float), 0.0)
    return J + float(rho * sp.sum() + 0.5 * eps * sp @ sp)


@dataclass(frozen=True)
class QPDetails:
    """One QP's outcome within a controller step.

    Attributes
    ----------
    status : str
        As :attr:`MPCResult.status`.
    fallback : str
    slack : float
    iterations : int
    target_unreachable : bool
    """

    status: str
    fallback: str
    slack: float
    iterations: int
    target_unreachable: bool


@dataclass(frozen=True)
class MPCStepDetails:
    """Typed details of one MPC controller step (``StepInfo.details``).

    Attributes
    ----------
    qps : dict of str to QPDetails
        Per QP: ``"x"``, ``"y"``, ``"z"``, ``"yaw"`` (decoupled) or ``"full"`` (coupled).
    stacked : bool
        The decoupled controller solved its four hard QPs as one stacked QP.
    unconstrained : bool
        The unconstrained optimum was feasible: no QP solver call was made.
    disturbance : dict of str to list of float, optional
        The offset-free wrapper's estimate ``d̂`` per subsystem.
    disturbance_scale : dict of str to float, optional
        The fraction of ``d̂`` handed to the MPC per subsystem (offset-free wrapper).
    clipped : bool
        This step's reference was clipped to the boxes (preview targets, paper-mode yaw) or
        the paper-mode selector could not reach it.
    clipped_steps : int
        Clipped steps of the run so far, this one included (since the last ``reset``).
    """

    qps: dict[str, QPDetails]
    stacked: bool = False
    unconstrained: bool = False
    disturbance: dict[str, list[float]] | None = None
    disturbance_scale: dict[str, float] | None = None
    clipped: bool = False
    clipped_steps: int = 0

    def with_clips(self, clipped: bool, count: int) -> MPCStepDetails:
        """A copy with the clip fields set."""
        return replace(self, clipped=clipped, clipped_steps=count)


_QP_DETAILS: dict[tuple[str, str, float, int, bool], QPDetails] = {}
_QP_DETAILS_MAX = 512


def qp_details(status: str, fallback: str, slack: float, iterations: int,
               target_unreachable: bool) -> QPDetails:
    """``QPDetails(...)``, shared between steps with the same fields (the record is frozen,
    so a shared one cannot change; most steps repeat a few outcomes, e.g. unconstrained
    with no slack)."""
    key = (status, fallback, slack, iterations, target_unreachable)
    got = _QP_DETAILS.get(key)
    if got is None:
        if len(_QP_DETAILS) >= _QP_DETAILS_MAX:
            _QP_DETAILS.clear()
        got = _QP_DETAILS[key] = QPDetails(status, fallback, slack, iterations,
                                           target_unreachable)
    return got


def step_details(qps: dict[str, QPDetails], stacked: bool, unconstrained: bool,
                 clipped: bool, clipped_steps: int) -> MPCStepDetails:
    """``MPCStepDetails(qps, stacked, unconstrained, clipped=..., clipped_steps=...)`` built
    without the frozen dataclass's per-field set-up (the controllers build one every step;
    the fields are theirs, already of the right types)."""
    det = object.__new__(MPCStepDetails)
    det.__dict__.update(qps=qps, stacked=stacked, unconstrained=unconstrained,
                        disturbance=None, disturbance_scale=None, clipped=clipped,
                        clipped_steps=clipped_steps)
    return det


def step_record(base: StepInfo, step_time_s: float, disturbance: dict[str, Array],
                scale: dict[str, float]) -> StepInfo:
    """The offset-free step's record: the MPC's ``base`` with the whole step's time [s] and
    the disturbance handed on (per subsystem) and its scale in the details (a copy; the MPC's
    record is left as it is)."""
    det = base.details if isinstance(base.details, MPCStepDetails) else MPCStepDetails({})
    dist = {k: v.tolist() for k, v in disturbance.items()}
    if type(det) is MPCStepDetails:  # a frozen dataclass, copied without its checks
        new_det = object.__new__(MPCStepDetails)
        new_det.__dict__.update(det.__dict__)
        new_det.__dict__["disturbance"] = dist
        new_det.__dict__["disturbance_scale"] = scale
    else:
        new_det = dataclasses.replace(det, disturbance=dist, disturbance_scale=scale)
    if type(base) is StepInfo:
        new = object.__new__(StepInfo)
        new.__dict__.update(base.__dict__)
        new.step_time_s = step_time_s
        new.details = new_det
        return new
    return dataclasses.replace(base, step_time_s=step_time_s, details=new_det)
