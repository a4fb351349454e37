"""A plain Python function as a reference: :class:`FunctionReference`.

Re-exported by :mod:`quadmpc.references`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.references.sample import ReferenceSample, finish_sample, sample_times

__all__ = ["FunctionReference"]

Array = NDArray[np.float64]


def _as_columns(out: object, n: int, width: int, layout: str) -> Array | None:
    """``out`` of a vectorised call on ``n`` times as (n, width) (``width = 0``: (n,)) in
    ``layout`` ("rows": (n, w) or a sequence of w components; "cols": (w, n)), or None."""
    try:
        if width == 0:
            a = np.asarray(out, float)
            return np.array(np.broadcast_to(a, (n,))) if a.shape in ((), (n,)) else None
        if isinstance(out, (tuple, list)) and len(out) == width:
            cols = [np.asarray(c, float) for c in out]
            if any(c.shape not in ((), (n,)) for c in cols):
                return None
            res = np.empty((n, width))
            for k, c in enumerate(cols):
                res[:, k] = c
            return res
        a = np.asarray(out, float)
        if a.shape == (width,):
            return np.array(np.broadcast_to(a, (n, width)))
        if layout == "rows" and a.shape == (n, width):
            return np.array(a)
        if layout == "cols" and a.shape == (width, n):
            return np.array(a.T)
    except (TypeError, ValueError):
        return None
    return None


def _vector_layout(fn: Callable[..., object], t0: float, width: int) -> str:
    """How ``fn`` answers an array of times: "rows", "cols" or "loop" (it does not
    vectorise, or its vectorised answer differs from its per-time one)."""
    probe = np.array([t0, t0 + 0.37])
    try:
        out = fn(probe)
        ref = [np.asarray(fn(float(v)), float) for v in probe]
    except Exception:
        return "loop"
    want = np.array(ref) if width else np.array(ref).reshape(2)
    for layout in ("rows", "cols"):
        got = _as_columns(out, 2, width, layout)
        if got is not None and got.shape == want.shape and bool(
                np.all(np.abs(got - want) <= 1e-9 * (1.0 + np.abs(want)))):
            return layout
    return "loop"


@dataclass(frozen=True)
class FunctionReference:
    """Wrap a function ``position(t) -> (3,)`` (and optionally yaw) as a reference.

    Velocity and acceleration are taken by central differences with step ``h`` unless
    ``velocity``/``acceleration`` functions are given; the yaw rate likewise unless
    ``yaw_rate`` is given.

    Functions that accept an array of times are called **once per sample** of the whole
    horizon (numpy functions do: ``lambda t: (np.cos(t), np.sin(t), -1.0)``); they may
    return an (n, 3) or (3, n) array, or three components each a scalar or (n,). Whether a
    function vectorises is probed once, on two times, against its per-time answers; one
    that does not (``math.sin``, branches on ``t``) is called per time, as before.

    Parameters
    ----------
    position : callable
        ``position(t) -> array_like (3,)`` [m], NED.
    yaw : callable, optional
        ``yaw(t) -> float`` [rad]; default 0.
    velocity, acceleration : callable, optional
        ``(3,)`` [m/s], [m/s²].
    h : float
        Differencing step [s].
    yaw_rate : callable, optional
        ``yaw_rate(t) -> float`` [rad/s] (default: central difference of ``yaw``).
    """

    position: Callable[[float], ArrayLike]
    yaw: Callable[[float], float] | None = None
    velocity: Callable[[float], ArrayLike] | None = None
    acceleration: Callable[[float], ArrayLike] | None = None
    h: float = field(default=1e-4)
    yaw_rate: Callable[[float], float] | None = None

    def _call(self, name: str, ts: Array, width: int) -> Array:
        fn = getattr(self, name)
        modes: dict[str, str] = self.__dict__.setdefault("_layouts", {})
        layout = modes.get(name)
        if layout is None:
            layout = _vector_layout(fn, float(ts[0]), width)
            modes[name] = layout
        out = None
        if layout != "loop":
            out = _as_columns(fn(ts), ts.size, width, layout)
        if out is None:
            out = self._loop(name, fn, ts, width)
        bad = ~np.isfinite(out) if width == 0 else ~np.all(np.isfinite(out), axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            what = f"{width} finite numbers" if width else "a finite number"
            raise ValueError(f"reference {name}({float(ts[k])!r}) must return {what}, got "
                             f"{out[k].tolist() if width else float(out[k])!r}")
        return out

    @staticmethod
    def _loop(name: str, fn: Callable[..., object], ts: Array, width: int) -> Array:
        """``fn`` called per time: (n, width), or (n,) for ``width = 0``."""
        out = np.empty((ts.size, width) if width else ts.size)
        what = f"{width} finite numbers" if width else "a finite number"
        for k, v in enumerate(ts):
            raw = fn(float(v))
            try:
                val = np.asarray(raw, float)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"reference {name}({float(v)!r}) must return {what}: "
                                 f"{type(exc).__name__}: {exc}") from exc
            if val.size != max(width, 1):
                raise ValueError(f"reference {name}({float(v)!r}) must return {what}, got "
                                 f"{val.tolist()!r}")
            out[k] = val.reshape(-1) if width else val.reshape(())
        return out

    def _pos(self, ts: Array) -> Array:
        return self._call("position", ts, 3)

    def _yaw(self, ts: Array) -> Array:
        if self.yaw is None:
            return np.zeros(ts.size)
        return self._call("yaw", ts, 0)

    def sample(self, t: float | ArrayLike) -> ReferenceSample:
        """Reference at time(s) ``t`` [s]."""
        ts, scalar = sample_times(t)
        h = self.h
        pos = self._pos(ts)
        if self.velocity is not None:
            vel = self._call("velocity", ts, 3)
        else:
            vel = (self._pos(ts + h) - self._pos(ts - h)) / (2 * h)
        if self.acceleration is not None:
            acc = self._call("acceleration", ts, 3)
        else:
            acc = (self._pos(ts + h) - 2 * pos + self._pos(ts - h)) / h**2
        yaw = self._yaw(ts)
        if self.yaw_rate is not None:
            yaw_rate = self._call("yaw_rate", ts, 0)
        else:
            yaw_rate = (self._yaw(ts + h) - self._yaw(ts - h)) / (2 * h)
        return finish_sample(pos, vel, acc, yaw, yaw_rate, scalar)


FunctionReference.__module__ = "quadmpc.references"  # documented and pickled there
