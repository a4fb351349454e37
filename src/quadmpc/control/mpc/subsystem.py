"""One decoupled subsystem's MPC (paper §III, System-X/Y/Z/Yaw) and terminal sets.

Everything a subsystem QP is made of is decided here (model, weights, boxes, terminal set,
target selector), so augmenting a subsystem (e.g. with actuator states) is a local change.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc import sets
from quadmpc.constraints import Box, Polyhedron
from quadmpc.control.lqr import dlqr, validate_weights
from quadmpc.control.mpc.condensed import LinearMPC, Terminal
from quadmpc.control.target import TargetSelector
from quadmpc.linear.hover import Subsystem
from quadmpc.linear.lti import add_actuator_lag

__all__ = ["SubsystemMPC", "compute_terminal_set", "lagged"]


def lagged(sub: Subsystem, tau: float, dt: float, state_box: Box, Q: ArrayLike
           ) -> tuple[Subsystem, Box, NDArray[Any]]:
    """A **continuous** subsystem with a first-order lag ``tau`` [s] on its input,
    discretized at ``dt`` [s] (:func:`~quadmpc.linear.lti.add_actuator_lag`): states
    ``[x_s; u_applied]``, input the commanded one.

    Returns the subsystem (``state_indices`` still those of ``x_s`` in the 12 states), its
    state box (the applied input unbounded: the commanded input's box bounds it) and ``Q``
    padded with a zero weight on the applied input, shape (n_s + 1, n_s + 1).
    """
    n = len(sub.state_indices)
    system = add_actuator_lag(sub.system, tau, dt)
    box = Box(np.append(state_box.lower, -np.inf), np.append(state_box.upper, np.inf),
              (*state_box.names, f"{sub.name}_applied"))
    Qm, _ = validate_weights(Q, 1.0, n, 1)
    Qa = np.zeros((n + 1, n + 1))
    Qa[:n, :n] = Qm
    return Subsystem(sub.name, sub.state_indices, sub.input_index, system), box, Qa


class SubsystemMPC(LinearMPC):
    """MPC for one decoupled subsystem.

    Parameters
    ----------
    sub : Subsystem
        A **discrete** subsystem (``subsystems(params, dt)``).
    horizon : int
    Q, R : array_like
        Weights (scalar, diagonal or matrix).
    state_box : Box
        Soft bounds on the subsystem state (dimension ``n_s``).
    input_box : Box
        Hard bounds on its input (dimension 1, deviation form).
    terminal : {"none", "cost", "set"}
    terminal_set : Polyhedron, optional
        For ``"set"``; if omitted, the maximal positively invariant set of ``A + B K``
        inside the boxes (:func:`compute_terminal_set`).
    solver : QPSolver, factory or "daqp", optional
    **kwargs
        Passed to :class:`LinearMPC`.

    Attributes
    ----------
    selector : TargetSelector
        The subsystem's steady-state target selector (eqs 28–33).
    """

    def __init__(self, sub: Subsystem, horizon: int, Q: ArrayLike, R: ArrayLike,
                 state_box: Box, input_box: Box, terminal: Terminal = "cost",
                 terminal_set: Polyhedron | None = None, solver: object | None = None,
                 **kwargs: Any) -> None:
        if not isinstance(sub, Subsystem):
            raise ValueError(f"sub must be a Subsystem, got {type(sub).__name__}")
        if not sub.system.is_discrete:
            raise ValueError(f"subsystem {sub.name!r} is continuous; pass subsystems(params, dt)")
        self.sub = sub
        self.name = sub.name
        A, B = sub.system.A, sub.system.B
        if terminal == "set" and terminal_set is None:
            Qm, Rm = validate_weights(Q, R, A.shape[0], B.shape[1])
            K, _ = dlqr(A, B, Qm, Rm)
            terminal_set = compute_terminal_set(A, B, K, state_box, input_box, sub.name)
        super().__init__(A, B, horizon, Q, R, state_box, input_box, terminal, terminal_set,
                         solver, **kwargs)
        self.selector = TargetSelector(A, B, sub.system.C, sub.system.D, state_box, input_box)


def compute_terminal_set(A: NDArray[Any], B: NDArray[Any], K: NDArray[Any], state_box: Box,
                         input_box: Box, name: str = "") -> Polyhedron:
    """Maximal positively invariant set of ``A + B K`` in ``{x ∈ X, K x ∈ U}``
    (:func:`quadmpc.sets.terminal_set`).

    Raises
    ------
    ValueError
        If the iteration did not converge.
    """
    res = sets.terminal_set(A, B, K, state_box, input_box)
    if not res.converged:
        raise ValueError(f"terminal set{' of ' + name if name else ''} did not converge in "
                         f"{res.iterations} iterations")
    return res.polyhedron
