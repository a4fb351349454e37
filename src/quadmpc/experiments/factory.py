"""Build controllers from validated settings.

:func:`controller_settings` validates a controller's option table into its typed settings
(:class:`~quadmpc.config.MPCSettings`, :class:`~quadmpc.config.LQRSettings`,
:class:`~quadmpc.config.PIDSettings`, or :class:`~quadmpc.config.PluginSettings` for a
``"module:attribute"`` plug-in); :func:`controller_from_settings` turns settings into a
controller by passing their values to the controller's constructor. :func:`build_controller`
does both. :func:`guard_controller` wraps a controller in the run-time guards its
:class:`~quadmpc.config.GuardSettings` ask for (measurement screening, solver deadline), and
:func:`guard_summary` reads their counts back after a run.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Mapping
from typing import Any

from quadmpc.config import (
    ControllerSettings,
    FieldError,
    GuardSettings,
    LQRSettings,
    MPCSettings,
    PIDSettings,
    PluginSettings,
    Section,
    is_plugin,
    load_plugin,
    pid_settings_from_dict,
)
from quadmpc.config.plugins import PluginController, call_plugin
from quadmpc.control.base import Controller
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["CONTROLLERS", "available_controllers", "build_controller",
           "controller_from_settings", "controller_settings", "guard_controller",
           "guard_summary", "settings_to_dict"]

CONTROLLERS: dict[str, str] = {
    "lqr": "quadmpc.control.lqr",
    "mpc": "quadmpc.control.mpc",
    "pid": "quadmpc.control.pid",
}
"""Built-in controller name → module that defines it. Any other controller flies as a
plug-in named ``"module:attribute"``."""


def available_controllers() -> list[str]:
    """Names in :data:`CONTROLLERS` whose module is importable in this installation."""
    return [k for k, mod in CONTROLLERS.items() if importlib.util.find_spec(mod) is not None]


def controller_settings(kind: str, options: Mapping[str, Any] | Section | None,
                        path: str = "") -> ControllerSettings:
    """Validate controller ``kind``'s option table into its typed settings.

    Parameters
    ----------
    kind : str
        ``"mpc"``, ``"lqr"``, ``"pid"``, or a plug-in ``"module:attribute"``.
    options : mapping or Section
        The option table (``[controller.<kind>]``; for a plug-in, its keyword arguments).
    path : str
        Dotted name of the table for messages (default ``controller.<kind>``).

    Raises
    ------
    FieldError
        An unknown kind, or an invalid option (naming the dotted key).
    """
    if is_plugin(kind):
        data = options.data if isinstance(options, Section) else options
        return PluginSettings.from_dict(kind, data)
    p = path or f"controller.{kind}"
    if kind == "mpc":
        return MPCSettings.from_dict(options, p)
    if kind == "lqr":
        return LQRSettings.from_dict(options, p)
    if kind == "pid":
        return pid_settings_from_dict(options, p)
    raise FieldError(f"controller must be one of {sorted(CONTROLLERS)} or a plug-in "
                     f"'module:attribute', got {kind!r}", "controller.kind")


def settings_to_dict(settings: ControllerSettings) -> dict[str, Any]:
    """Plain-data description of controller settings (for run metadata)."""
    if isinstance(settings, PIDSettings):
        return settings.as_dict()
    return settings.to_dict()


def controller_from_settings(settings: ControllerSettings, params: QuadrotorParams,
                             dt: float, path: str = "controller") -> Controller:
    """Construct the controller that ``settings`` describe.

    Parameters
    ----------
    settings : MPCSettings, LQRSettings, PIDSettings or PluginSettings
    params : QuadrotorParams
        The controller's model parameters.
    dt : float
        Sample time [s].
    path : str
        Dotted name used in messages.

    Raises
    ------
    ConfigError
        The constructor rejected the combination (e.g. a terminal set that cannot be built),
        or a plug-in factory did not return a controller.
    """
    try:
        if isinstance(settings, MPCSettings):
            from quadmpc.control.mpc import CoupledMPC, DecoupledMPC

            cls = CoupledMPC if settings.coupled else DecoupledMPC
            mpc = cls(params, dt, **settings.constructor_kwargs())
            if settings.observer is None:
                return mpc
            from quadmpc.control.mpc import OffsetFreeMPC

            return OffsetFreeMPC(mpc, **settings.observer.constructor_kwargs())
        if isinstance(settings, LQRSettings):
            from quadmpc.constraints import table_i_input_box
            from quadmpc.control.lqr import LQRController

            box = table_i_input_box() if settings.input_bounds == "table1" else None
            return LQRController(params, dt, input_box=box, **settings.constructor_kwargs())
        if isinstance(settings, PIDSettings):
            from quadmpc.control.pid import CascadedPID

            return CascadedPID(params, dt, settings)
    except ValueError as exc:
        if isinstance(exc, FieldError):
            raise
        raise FieldError(f"{path}: {exc}", path) from exc
    if isinstance(settings, PluginSettings):
        return _plugin_controller(settings, params, dt)
    raise TypeError(f"settings must be MPCSettings, LQRSettings, PIDSettings or "
                    f"PluginSettings, got {type(settings).__name__}")


def _plugin_controller(settings: PluginSettings, params: QuadrotorParams,
                       dt: float) -> Controller:
    factory = load_plugin(settings.target, "controller.kind")
    ctrl = call_plugin(settings.target, "while building its controller", factory, params, dt,
                       **dict(settings.options))
    missing = [m for m in ("step", "reset") if not callable(getattr(ctrl, m, None))]
    if missing or not hasattr(ctrl, "info"):
        raise FieldError(
            f"controller.kind: {settings.target} returned {type(ctrl).__name__}, which is not "
            "a controller (it needs step(t, x, reference), reset() and an info attribute)",
            "controller.kind")
    return PluginController(ctrl, settings.target)


def build_controller(kind: str, options: Mapping[str, Any] | Section | ControllerSettings
                     | None, params: QuadrotorParams, dt: float, path: str = "") -> Controller:
    """Construct controller ``kind`` from its options table (or its settings).

    Parameters
    ----------
    kind : str
        ``"mpc"``, ``"lqr"``, ``"pid"`` or a plug-in ``"module:attribute"``.
    options : mapping, Section or settings
        The controller's option table (e.g. ``[controller.mpc]``), or settings already
        validated by :func:`controller_settings`.
    params : QuadrotorParams
        The controller's model parameters.
    dt : float
        Sample time [s].
    path : str
        Dotted name of the table for messages (default ``controller.<kind>``).
    """
    if isinstance(options, (MPCSettings, LQRSettings, PIDSettings, PluginSettings)):
        settings: ControllerSettings = options
    else:
        settings = controller_settings(kind, options, path)
    return controller_from_settings(settings, params, dt, path or f"controller.{kind}")


def guard_controller(ctrl: Controller, guards: GuardSettings | None,
                     params: QuadrotorParams | None = None) -> Controller:
    """``ctrl`` wrapped in the guards ``guards`` asks for (``None``, or a controller that
    already has guards around it: returned as is).

    The measurement guard (:class:`~quadmpc.control.faults.MeasurementGuard`) is inside the
    deadline guard (:class:`~quadmpc.control.deadline.DeadlineGuard`), so the deadline times
    the screening too and the screen sees the measurement as measured.

    Parameters
    ----------
    ctrl : Controller
    guards : GuardSettings or None
    params : QuadrotorParams, optional
        The model the measurement guard predicts with (default: the controller's).
    """
    if guards is None or guard_summary(ctrl):  # none asked for, or already guarded
        return ctrl
    out: Any = ctrl  # the guards have the controller protocol (dt read-only)
    if guards.measurement_guard:
        from quadmpc.control.faults import MeasurementGuard

        out = MeasurementGuard(out, params, max_hold_steps=guards.max_hold_steps,
                               on_exhausted="hover" if guards.on_sensor_lost == "hover"
                               else "raise")
    if guards.deadline_s is not None:
        from quadmpc.control.deadline import DeadlineGuard

        out = DeadlineGuard(out, guards.deadline_s,
                            on_overrun="previous" if guards.on_overrun == "previous"
                            else "flag")
    return out


def guard_summary(ctrl: Any) -> dict[str, Any]:
    """Counts of the guards wrapped around ``ctrl`` since its last reset (for metrics).

    Returns
    -------
    dict
        ``"measurement_guard"``: ``{"replaced": steps whose measurement was replaced by the
        prediction, "hover": steps in the hover fallback, "resync": ..., plus one count per
        reason}``, and ``"deadline"``: :meth:`DeadlineGuard.summary`, for the guards
        present (an unguarded controller gives ``{}``).
    """
    from quadmpc.control.deadline import DeadlineGuard
    from quadmpc.control.faults import MeasurementGuard

    out: dict[str, Any] = {}
    node, depth = ctrl, 0
    while node is not None and depth < 16:
        if isinstance(node, MeasurementGuard):
            c = node.counts
            out["measurement_guard"] = {"replaced": int(c.get("predicted", 0)),
                                        "hover": int(c.get("hover", 0)),
                                        "resync": int(c.get("resync", 0)),
                                        **{k: int(c.get(k, 0)) for k in
                                           ("complex", "non_finite", "out_of_range", "jump")}}
        elif isinstance(node, DeadlineGuard):
            out["deadline"] = node.summary()
        node = node.__dict__.get("controller") if hasattr(node, "__dict__") else None
        depth += 1
    return out
