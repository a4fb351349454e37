"""User plug-ins named ``"module:attribute"``: a controller factory or a reference factory.

A plug-in is any importable object: ``"my_pkg.ctrl:make_controller"`` imports ``my_pkg.ctrl``
and takes its attribute ``make_controller`` (dots after the colon walk nested attributes). The
module must be importable where the run happens (for a sweep on a process pool or a Dask
cluster: in every worker).

A plug-in controller flies as :class:`PluginController`, which names the plug-in in any
error it raises (:class:`~quadmpc.errors.PluginError`): an exception, ``SystemExit`` or a
``KeyboardInterrupt`` raised by the plug-in's code is reported as the plug-in's, never as
an error of quadmpc, a clean exit, or a Ctrl-C.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, NoReturn

from quadmpc.argcheck import truncate
from quadmpc.config.reader import FieldError
from quadmpc.errors import PluginError, SensorLostError
from quadmpc.runtime.interrupts import from_signal

__all__ = ["PluginController", "PluginSettings", "call_plugin", "is_plugin", "load_plugin",
           "plugin_error"]


def is_plugin(name: object) -> bool:
    """True if ``name`` has the plug-in form ``"module:attribute"``."""
    return isinstance(name, str) and ":" in name


def load_plugin(spec: str, field_name: str = "plugin") -> Any:
    """Import ``"module:attribute"`` and return the attribute.

    Raises
    ------
    FieldError
        A malformed spec, a module that cannot be imported, or a missing attribute.
    """
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name.strip() or not attr.strip():
        raise FieldError(f"{field_name} must be 'module:attribute', got {truncate(spec)}",
                         field_name)
    try:
        obj: Any = importlib.import_module(module_name.strip())
    except ImportError as exc:
        raise FieldError(f"{field_name}: cannot import module {truncate(module_name)} ({exc})",
                         field_name) from exc
    for part in attr.strip().split("."):
        if not hasattr(obj, part):
            raise FieldError(f"{field_name}: module {truncate(module_name)} has no attribute "
                             f"{truncate(attr)}", field_name)
        obj = getattr(obj, part)
    return obj


@dataclass(frozen=True)
class PluginSettings:
    """A plug-in controller: the factory's name and its keyword arguments.

    Attributes
    ----------
    target : str
        ``"module:attribute"`` of a callable ``factory(params, dt, **options) -> Controller``
        (a controller class with that constructor works too).
    options : dict
        Keyword arguments for the factory (the scenario's ``[controller.plugin]`` table).
    """

    target: str
    options: Mapping[str, Any] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, target: str, data: Mapping[str, Any] | None,
                  path: str = "controller") -> PluginSettings:
        """Check that ``target`` imports to a callable; ``data`` are the factory's options.

        Raises
        ------
        FieldError
            ``target`` does not import or is not callable, or ``data`` is not a table.
        """
        obj = load_plugin(target, f"{path}.kind")
        if not callable(obj):
            raise FieldError(f"{path}.kind: {truncate(target)} is not callable", f"{path}.kind")
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise FieldError(f"{path}.plugin must be a table, got {type(data).__name__}",
                             f"{path}.plugin")
        return cls(target, dict(data))

    def to_dict(self) -> dict[str, Any]:
        """``{"target": ..., "options": {...}}``."""
        return {"target": self.target, "options": dict(self.options)}


def plugin_error(exc: BaseException, target: str, doing: str) -> PluginError | None:
    """The :class:`~quadmpc.errors.PluginError` that reports ``exc``, raised by plug-in
    ``target`` while ``doing`` (e.g. ``"in step()"``); ``None`` for what must go through as
    it is: a real interrupt (:func:`~quadmpc.runtime.interrupts.from_signal`) and
    :class:`~quadmpc.errors.SensorLostError` (part of the controller protocol)."""
    if isinstance(exc, SensorLostError) or from_signal(exc):
        return None
    where = f"the plug-in {truncate(target)} "
    if isinstance(exc, SystemExit):
        what = f"called sys.exit({truncate(exc.code, 60)}) {doing}"
    elif isinstance(exc, KeyboardInterrupt):
        what = f"raised KeyboardInterrupt {doing}, with no interrupt signal received"
    else:
        text = str(exc)
        what = (f"failed {doing}: {type(exc).__name__}"
                + (f": {text[:300]}{'...' if len(text) > 300 else ''}" if text else ""))
    return PluginError(where + what + "; the error is in the plug-in's code, not in quadmpc",
                       target)


def _reraise(exc: BaseException, target: str, doing: str) -> NoReturn:
    err = plugin_error(exc, target, doing)
    if err is None:
        raise exc
    raise err from exc


def call_plugin(target: str, doing: str, func: Callable[..., Any], *args: Any,
                **kwargs: Any) -> Any:
    """``func(*args, **kwargs)``, an exception of the plug-in ``target`` re-raised as
    :func:`plugin_error` (the original as its ``__cause__``).

    Raises
    ------
    PluginError
        ``func`` raised (``SystemExit`` and a ``KeyboardInterrupt`` not from a signal
        included).
    """
    try:
        return func(*args, **kwargs)
    except BaseException as exc:
        _reraise(exc, target, doing)


class PluginController:
    """A plug-in controller as flown: the controller protocol, delegated to the object the
    plug-in's factory returned, with every error it raises named as the plug-in's.

    ``step``, ``reset``, ``info`` and any other method read through this object raise
    :class:`~quadmpc.errors.PluginError` (see :func:`plugin_error`) instead of the plug-in's
    exception; other attributes (``dt``, ``params``, …) are the plug-in's own.

    Parameters
    ----------
    controller : object
        What the factory returned (``step(t, x, reference)``, ``reset()``, ``info``).
    target : str
        The plug-in's ``"module:attribute"``.
    """

    def __init__(self, controller: Any, target: str) -> None:
        self.controller = controller
        self.target = target

    def step(self, t: float, x: Any, reference: Any) -> Any:
        """The plug-in's ``step(t, x, reference)``: its command, shape (4,)."""
        try:
            return self.controller.step(t, x, reference)
        except BaseException as exc:
            _reraise(exc, self.target, "in step()")

    def reset(self) -> None:
        """The plug-in's ``reset()``."""
        try:
            self.controller.reset()
        except BaseException as exc:
            _reraise(exc, self.target, "in reset()")

    @property
    def info(self) -> Any:
        """The plug-in's ``info`` (its record of the last step)."""
        try:
            return self.controller.info
        except BaseException as exc:
            _reraise(exc, self.target, "reading info")

    def __getattr__(self, name: str) -> Any:
        inner = self.__dict__.get("controller")
        if inner is None or name.startswith("__"):
            raise AttributeError(name)
        value = getattr(inner, name)
        if not inspect.ismethod(value):
            return value
        target = self.__dict__["target"]

        def method(*args: Any, **kwargs: Any) -> Any:
            return call_plugin(target, f"in {name}()", value, *args, **kwargs)

        return method

    def __repr__(self) -> str:
        return f"PluginController({self.controller!r}, {self.target!r})"
