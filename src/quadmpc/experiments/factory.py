"""Build controllers by name from validated option tables.

Each controller module provides ``from_config(options: Section, params, dt) -> Controller``,
reads its own keys and rejects unknown ones, so adding a controller means adding one entry to
:data:`CONTROLLERS`.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

from ..configio import Section
from ..control.base import Controller
from ..errors import ConfigError
from ..params import QuadrotorParams

__all__ = ["CONTROLLERS", "available_controllers", "build_controller"]

CONTROLLERS: dict[str, str] = {
    "lqr": "quadmpc.control.lqr",
    "mpc": "quadmpc.control.mpc",
    "pid": "quadmpc.control.pid",
}
"""Controller name → module that defines ``from_config``."""


def available_controllers() -> list[str]:
    """Names in :data:`CONTROLLERS` whose module is importable in this installation."""
    return [k for k, mod in CONTROLLERS.items() if importlib.util.find_spec(mod) is not None]


def build_controller(kind: str, options: dict[str, Any] | Section | None,
                     params: QuadrotorParams, dt: float, path: str = "") -> Controller:
    """Construct controller ``kind`` from its options table.

    Parameters
    ----------
    kind : str
        One of :data:`CONTROLLERS`.
    options : dict or Section
        The controller's option table (e.g. ``[controller.mpc]``).
    params : QuadrotorParams
        The controller's model parameters.
    dt : float
        Sample time [s].
    path : str
        Dotted name of the table for messages (default ``controller.<kind>``).
    """
    if kind not in CONTROLLERS:
        raise ConfigError(f"controller must be one of {sorted(CONTROLLERS)}, got {kind!r}")
    try:
        module = importlib.import_module(CONTROLLERS[kind])
    except ModuleNotFoundError as exc:
        if exc.name != CONTROLLERS[kind]:
            raise
        raise ConfigError(f"controller {kind!r} is not available in this version of quadmpc; "
                          f"available: {available_controllers()}") from exc
    sec = options if isinstance(options, Section) else Section(
        options, path or f"controller.{kind}")
    ctrl: Controller = module.from_config(sec, params, dt)
    sec.finish()
    return ctrl
