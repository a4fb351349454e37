"""Any quadmpc controller as a RotorPy controller (``update(t, state, flat_output)``).

:class:`RotorPyController` wraps an object with the controller protocol
(:class:`quadmpc.control.base.Controller`: ``dt``, ``reset()``, ``step(t, x, reference)``,
``info``). At every call from RotorPy's plant clock it converts RotorPy's state to the
package's NED state (:mod:`~quadmpc.integrations.rotorpy.conventions`); every ``dt`` it asks
the wrapped controller for a new input and holds it in between (zero-order hold on the
plant's faster clock). The command goes back as collective thrust and body moments
(RotorPy's ``cmd_ctbm`` abstraction, so RotorPy's own allocation and rotor limits apply) and
also as rotor speeds (``cmd_motor_speeds``, from the vehicle's geometry) for a ``Multirotor``
built with that abstraction.

The controller tracks its own reference (a quadmpc Reference or a RotorPy trajectory) so that
it can preview the future; RotorPy's per-step ``flat_output`` argument is not used. A
controller with ``observe_rotor_speeds`` (a motor loop, or a model of the motor lag) is given
RotorPy's rotor speeds, in the package's rotor order, before each of its steps when the
vehicle has a motor lag (``tau_m`` above
:data:`~quadmpc.integrations.rotorpy.vehicles.INSTANT_MOTOR_TAU`, the stand-in for an instant
rotor), as :func:`quadmpc.sim.simulate` does only when its motor-lag model is on.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.control.base import Controller, StepInfo
from quadmpc.defaults import POSITION_BOUND, TILT_LIMIT, check_dt
from quadmpc.integrations.rotorpy.conventions import (
    inputs_to_rotorpy,
    quaternion_from_attitude,
    state_from_rotorpy,
)
from quadmpc.integrations.rotorpy.references import as_reference, as_trajectory
from quadmpc.integrations.rotorpy.safety import RotorPyDivergence, divergence_reason
from quadmpc.integrations.rotorpy.vehicles import (
    INSTANT_MOTOR_TAU,
    inputs_to_rotor_speeds,
    rotor_order,
)
from quadmpc.vehicles.model import PSI

__all__ = ["COMMANDS", "RotorPyController"]

Array = NDArray[np.float64]

COMMANDS = ("ctbm", "motor_speeds")
"""Control abstractions :class:`RotorPyController` is meant for: the ``Multirotor``'s
``control_abstraction`` must be ``"cmd_ctbm"`` or ``"cmd_motor_speeds"``."""


class RotorPyController:
    """A quadmpc controller behind RotorPy's controller interface.

    Parameters
    ----------
    controller : Controller
        Any object with the controller protocol; its ``dt`` [s] is the sample time.
    reference : Reference or RotorPy trajectory
        What the controller tracks (a RotorPy trajectory is wrapped in
        :class:`~quadmpc.integrations.rotorpy.references.FromRotorPy`).
    quad_params : dict
        The RotorPy vehicle flown (its geometry turns the command into rotor speeds for
        ``cmd_motor_speeds``).
    tilt_limit : float
        Stop (raise :class:`~quadmpc.integrations.rotorpy.safety.RotorPyDivergence`) past
        this roll or pitch [rad].
    position_bound : float
        Stop past this position magnitude on any axis [m].
    report_rotor_speeds : bool, optional
        Call the controller's ``observe_rotor_speeds`` (if it has one) before each step.
        Default: when the vehicle's ``tau_m`` exceeds :data:`INSTANT_MOTOR_TAU`.

    Attributes
    ----------
    trajectory : RotorPy trajectory
        The reference as a RotorPy trajectory, to hand to RotorPy's ``Environment``.
    sampled : bool
        Whether the last :meth:`update` ran the wrapped controller (False: held input).
    x, u : ndarray
        The NED state (12,) the controller last saw and the input (4,) it returned.
    samples : int
        Controller steps taken since :meth:`reset`.

    Raises
    ------
    RotorPyDivergence
        From :meth:`update`, when the state is non-finite or past the limits.
    """

    def __init__(self, controller: Controller, reference: Any, quad_params: dict[str, Any], *,
                 tilt_limit: float = TILT_LIMIT, position_bound: float = POSITION_BOUND,
                 report_rotor_speeds: bool | None = None) -> None:
        for attr in ("step", "reset", "dt"):
            if not hasattr(controller, attr):
                raise TypeError(f"controller must follow the controller protocol (dt, reset(), "
                                f"step(t, x, reference)); {type(controller).__name__} has no "
                                f"{attr!r}")
        dt = check_dt(controller.dt, "controller.dt")
        self.controller = controller
        self.dt = dt
        self.reference = as_reference(reference, "reference")
        self.trajectory = as_trajectory(reference, "reference")
        if not isinstance(quad_params, dict) or "k_eta" not in quad_params:
            raise TypeError("quad_params must be the RotorPy vehicle's parameter dict, got "
                            f"{type(quad_params).__name__}")
        self.quad_params = quad_params
        self.k_eta = float(quad_params["k_eta"])
        observe = getattr(controller, "observe_rotor_speeds", None)
        if report_rotor_speeds is None:
            report_rotor_speeds = float(quad_params.get("tau_m", 0.0)) > INSTANT_MOTOR_TAU
        self._observe = observe if callable(observe) and report_rotor_speeds else None
        self._order = list(rotor_order(quad_params)) if self._observe is not None else None
        self.tilt_limit = float(tilt_limit)
        self.position_bound = float(position_bound)
        self.reset()

    def reset(self) -> None:
        """Reset the wrapped controller and the hold; the next :meth:`update` samples."""
        self.controller.reset()
        self._t0: float | None = None
        self.samples = 0
        self.sampled = False
        self.x: Array = np.full(12, np.nan)
        self.u: Array = np.zeros(4)
        self._control: dict[str, Any] = {}

    @property
    def info(self) -> StepInfo:
        """The wrapped controller's info of its last step."""
        info: StepInfo = getattr(self.controller, "info", StepInfo())
        return info

    def _check(self, t: float, x: Array) -> None:
        reason = divergence_reason(x, self.tilt_limit, self.position_bound)
        if reason is not None:
            raise RotorPyDivergence(reason, t, x)

    def update(self, t: float, state: dict[str, Any], flat_output: Any = None) -> dict[str, Any]:
        """RotorPy's controller call: the control dict for ``state`` at time ``t`` [s].

        Returns
        -------
        dict
            ``cmd_thrust`` [N], ``cmd_moment`` (3,) [N·m] body FLU, ``cmd_motor_speeds`` (4,)
            [rad/s], ``cmd_motor_thrusts`` (4,) [N], and ``cmd_q`` (the attitude at the last
            sample, scalar-last: quadmpc controllers command torques, not an attitude; it is
            there for RotorPy's plots).
        """
        t = float(t)
        hint = None if self.samples == 0 else float(self.x[PSI])
        x = state_from_rotorpy(state, yaw_hint=hint)
        self._check(t, x)
        if self._t0 is None:
            self._t0 = t
        due = self._t0 + self.samples * self.dt
        self.sampled = t >= due - 1e-9 * max(1.0, abs(due))
        if self.sampled:
            if self._observe is not None and "rotor_speeds" in state:
                w = np.asarray(state["rotor_speeds"], dtype=float).reshape(-1)
                self._observe(w[self._order].copy())
            u = np.asarray(self.controller.step(t, x.copy(), self.reference), dtype=float)
            if u.shape != (4,) or not np.all(np.isfinite(u)):
                raise ValueError(f"controller returned an invalid command at t = {t:.3f} s: "
                                 f"{u!r} (expected 4 finite numbers)")
            self.x, self.u = x, u
            self.samples += 1
            thrust, moment = inputs_to_rotorpy(u)
            speeds = inputs_to_rotor_speeds(self.quad_params, u)
            self._control = {"cmd_thrust": thrust, "cmd_moment": moment,
                             "cmd_motor_speeds": speeds,
                             "cmd_motor_thrusts": self.k_eta * speeds**2,
                             "cmd_q": quaternion_from_attitude(*x[:3]),
                             "cmd_w": np.zeros(3)}
        return {k: (v.copy() if isinstance(v, np.ndarray) else v)
                for k, v in self._control.items()}
