"""Typed, validated reading of TOML-like tables (dicts) into Python values.

:class:`Section` wraps one table, hands out validated values by key, and at the end
(:meth:`Section.finish`) rejects every key nobody asked for. Every error is a
:class:`FieldError` (a :class:`~quadmpc.errors.ConfigError`) naming the dotted field path and
the expected form; its :attr:`FieldError.field` attribute carries that path, so a front end
(the CLI) can say which of its own flags was wrong.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

from quadmpc.argcheck import truncate
from quadmpc.errors import ConfigError

__all__ = ["Section"]

T = TypeVar("T")
_MISSING = object()


class FieldError(ConfigError):
    """A :class:`~quadmpc.errors.ConfigError` about one named field.

    Parameters
    ----------
    message : str
        The full message; it starts with the dotted field name.
    field : str
        Dotted name of the offending field (``"controller.mpc.horizon"``, ``"runs"``); empty
        when the error concerns several fields or the table as a whole.
    """

    def __init__(self, message: str, field: str = "") -> None:
        super().__init__(message)
        self.field = field


class Section:
    """A validated view on one table of a configuration.

    Parameters
    ----------
    data : mapping
        The table (e.g. from :func:`tomllib.load`).
    path : str
        Dotted name of the table, used in messages (``"controller.mpc"``).
    """

    def __init__(self, data: Mapping[str, Any] | None, path: str) -> None:
        if data is None:
            data = {}
        if not isinstance(data, Mapping):
            raise FieldError(f"{path or 'config'} must be a table, got {type(data).__name__}",
                             path)
        self.data = dict(data)
        self.path = path
        self._used: set[str] = set()

    def field_name(self, key: str) -> str:
        """Dotted name of ``key`` in this table (``"controller.mpc.horizon"``)."""
        return f"{self.path}.{key}" if self.path else key

    _name = field_name

    def has(self, key: str) -> bool:
        """True if ``key`` is present."""
        return key in self.data

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        """The unvalidated value of ``key`` (marks it used)."""
        self._used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise FieldError(f"{self.field_name(key)} is required", self.field_name(key))
            return default
        return self.data[key]

    def section(self, key: str) -> Section:
        """Sub-table ``key`` (empty if absent)."""
        return Section(self.raw(key, {}), self.field_name(key))

    def number(self, key: str, default: float | object | None = _MISSING, *,
               min: float | None = None, max: float | None = None, positive: bool = False,
               allow_none: bool = False, unit: str = "") -> Any:
        """A finite real number, optionally bounded; ``min``/``max`` inclusive."""
        v = self.raw(key, default)
        if v is None and allow_none:
            return None
        return self.check_number(v, self.field_name(key), min=min, max=max, positive=positive,
                                 unit=unit)

    @staticmethod
    def check_number(v: Any, name: str, *, min: float | None = None, max: float | None = None,
                     positive: bool = False, unit: str = "") -> float:
        """Validate ``v`` as a finite real number (see :meth:`number`)."""
        u = f" [{unit}]" if unit else ""
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise FieldError(f"{name} must be a number{u}, got {truncate(v)}", name)
        f = float(v)
        if not math.isfinite(f):
            raise FieldError(f"{name} must be finite{u}, got {truncate(v)}", name)
        if positive and f <= 0:
            raise FieldError(f"{name} must be > 0{u}, got {truncate(v)}", name)
        if min is not None and f < min:
            raise FieldError(f"{name} must be >= {min}{u}, got {truncate(v)}", name)
        if max is not None and f > max:
            raise FieldError(f"{name} must be <= {max}{u}, got {truncate(v)}", name)
        return f

    def integer(self, key: str, default: int | object = _MISSING, *, min: int | None = None,
                max: int | None = None) -> int:
        """An integer, optionally bounded."""
        v = self.raw(key, default)
        n = self.field_name(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise FieldError(f"{n} must be an integer, got {truncate(v)}", n)
        if min is not None and v < min:
            raise FieldError(f"{n} must be >= {min}, got {truncate(v)}", n)
        if max is not None and v > max:
            raise FieldError(f"{n} must be <= {max}, got {truncate(v)}", n)
        return int(v)

    def boolean(self, key: str, default: bool | object = _MISSING) -> bool:
        """A boolean (``true``/``false``)."""
        v = self.raw(key, default)
        n = self.field_name(key)
        if not isinstance(v, bool):
            raise FieldError(f"{n} must be true or false, got {truncate(v)}", n)
        return v

    def choice(self, key: str, options: Sequence[str], default: str | object = _MISSING) -> str:
        """A string from ``options``."""
        v = self.raw(key, default)
        n = self.field_name(key)
        if not isinstance(v, str) or v not in options:
            raise FieldError(f"{n} must be one of {list(options)}, got {truncate(v)}", n)
        return v

    def string(self, key: str, default: str | object = _MISSING) -> str:
        """Any string."""
        v = self.raw(key, default)
        n = self.field_name(key)
        if not isinstance(v, str):
            raise FieldError(f"{n} must be a string, got {truncate(v)}", n)
        return v

    def vector(self, key: str, length: int | None, default: Sequence[float] | object = _MISSING,
               *, unit: str = "", min: float | None = None, max: float | None = None,
               positive: bool = False) -> list[float]:
        """A list of finite numbers (of a given length if ``length`` is set)."""
        v = self.raw(key, default)
        name = self.field_name(key)
        if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
            form = f"a list of {length} numbers" if length else "a list of numbers"
            raise FieldError(f"{name} must be {form}" + (f" [{unit}]" if unit else "")
                              + f", got {truncate(v)}", name)
        if length is not None and len(v) != length:
            raise FieldError(f"{name} must have {length} entries, got {len(v)}", name)
        return [self.check_number(e, f"{name}[{i}]", min=min, max=max, positive=positive,
                                  unit=unit) for i, e in enumerate(v)]

    def scalar_or_vector(self, key: str, length: int, default: float | object = _MISSING, *,
                         min: float | None = None, positive: bool = False) -> list[float]:
        """A number (repeated ``length`` times) or a list of ``length`` numbers."""
        v = self.raw(key, default)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            f = self.check_number(v, self.field_name(key), min=min, positive=positive)
            return [f] * length
        self.data[key] = v
        return self.vector(key, length, min=min, positive=positive)

    def checked(self, key: str, check: Callable[[Any, str], T], default: Any = _MISSING) -> T:
        """Value of ``key`` passed through ``check(value, dotted_name)``, one of the checks of
        :mod:`quadmpc.defaults` (its :class:`TypeError` or :class:`ValueError` becomes a
        :class:`FieldError` with the same message), so a table refuses what the Python API
        refuses, in the same words."""
        name = self.field_name(key)
        value = self.raw(key, default)
        try:
            return check(value, name)
        except (TypeError, ValueError) as exc:
            raise FieldError(str(exc), name) from exc

    def custom(self, key: str, convert: Callable[[Any, str], T], default: Any = _MISSING) -> T:
        """Value converted by ``convert(value, dotted_name)`` (which raises ConfigError)."""
        return convert(self.raw(key, default), self.field_name(key))

    def finish(self) -> None:
        """Reject keys that were never read (typos, unsupported options)."""
        unknown = sorted(set(self.data) - self._used)
        if unknown:
            names = ", ".join(self.field_name(k) for k in unknown)
            allowed = ", ".join(sorted(self._used)) or "(none)"
            raise FieldError(f"unknown key(s) {names}; allowed keys here: {allowed}",
                             self.field_name(unknown[0]))
