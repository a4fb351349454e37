"""User plug-ins named ``"module:attribute"``: a controller factory or a reference factory.

A plug-in is any importable object: ``"my_pkg.ctrl:make_controller"`` imports ``my_pkg.ctrl``
and takes its attribute ``make_controller`` (dots after the colon walk nested attributes). The
module must be importable where the run happens (for a sweep on a process pool or a Dask
cluster: in every worker).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from quadmpc.argcheck import truncate
from quadmpc.config.reader import FieldError

__all__ = ["PluginSettings", "is_plugin", "load_plugin"]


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
