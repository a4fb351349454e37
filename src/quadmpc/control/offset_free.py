"""Former home of the offset-free MPC, now :mod:`quadmpc.control.mpc.offset_free`.

Nothing is importable from here: :class:`~quadmpc.control.mpc.offset_free.OffsetFreeMPC` is
exported by :mod:`quadmpc.control` (and :mod:`quadmpc.control.mpc`), the legacy observer
:class:`~quadmpc.control.mpc.observer_legacy.DisturbanceObserver` by
:mod:`quadmpc.control.mpc`. Importing either from here raises an ``ImportError`` that says
where it lives.
"""

from __future__ import annotations

__all__: list[str] = []

_MOVED = {"OffsetFreeMPC": "quadmpc.control", "DisturbanceObserver": "quadmpc.control.mpc"}


def __getattr__(name: str) -> object:
    home = _MOVED.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    raise ImportError(f"quadmpc.control.offset_free no longer exports {name}: import it from "
                      f"{home}")
