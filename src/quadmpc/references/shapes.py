"""Reference trajectories.

A reference is **any object** with a method ``sample(t)`` returning a
:class:`ReferenceSample` (structural typing: no subclassing needed). ``t`` may be a float
or an array of times ``(n,)``; controllers ask for their whole horizon at once. A
reference may also have ``sample_into(ts, out, full=True) -> bool`` writing the same
numbers into a (K, 11) buffer and saying whether its yaw is constant
(:meth:`Circle.sample_into`); the MPC uses it where the class that defines ``sample``
defines it too (:func:`horizon_sampler`). The built-in ``sample_into`` keeps work buffers
on the instance: do not call it on one reference object from several threads at once
(``sample`` has no such state).

All positions are in the paper's NED frame (z down) [m]; yaw [rad].

Built in: :class:`Hover` (a fixed set point, optionally switched at a time: a step),
:class:`Circle`, :class:`Helix`, :class:`FigureEight`, and :class:`FunctionReference`
to wrap a plain Python function.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.references.linear_map import circle_basis, circle_features, hover_basis
from quadmpc.references.sample import ReferenceSample, finish_sample, sample_times

__all__ = [
    "Circle",
    "FigureEight",
    "Helix",
    "Hover",
    "Step",
    "horizon_sampler",
]

Array = NDArray[np.float64]
_Work = tuple[Array, Array, Array, Array, tuple[Array, Array]]


def _vec3(v: ArrayLike, name: str) -> tuple[float, float, float]:
    a = np.asarray(v, float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers [m], got {v!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


def _finite(value: float, name: str, positive: bool = False) -> float:
    v = float(value)
    if not math.isfinite(v) or (positive and v <= 0):
        kind = "a positive finite" if positive else "a finite"
        raise ValueError(f"{name} must be {kind} number, got {value!r}")
    return v


@dataclass(frozen=True)
class Hover:
    """Hold a fixed position and yaw; with ``step_time`` it switches from ``initial``.

    Parameters
    ----------
    position : 3 floats
        Set point [m] (NED: a negative z is above the origin).
    yaw : float
        Yaw set point [rad].
    initial : 3 floats, optional
        Position before ``step_time`` (default: same as ``position``, i.e. no step).
    step_time : float
        Time of the step [s].
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    initial: tuple[float, float, float] | None = None
    step_time: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec3(self.position, "position"))
        if self.initial is not None:
            object.__setattr__(self, "initial", _vec3(self.initial, "initial"))
        _finite(self.yaw, "yaw")
        _finite(self.step_time, "step_time")

    def sample(self, t: float | ArrayLike) -> ReferenceSample:
        """Reference at time(s) ``t`` [s]."""
        ts, scalar = sample_times(t)
        n = ts.size
        pos = np.tile(np.asarray(self.position), (n, 1))
        if self.initial is not None:
            before = ts < self.step_time
            pos[before] = np.asarray(self.initial)
        z = np.zeros((n, 3))
        return finish_sample(pos, z, z.copy(), np.full(n, float(self.yaw)), np.zeros(n), scalar)

    def sample_into(self, ts: Array, out: Array, full: bool = True) -> bool:
        """:meth:`sample` at the times ``ts`` (K,) written into ``out`` (K, 11) as columns
        ``[position (3), velocity (3), acceleration (3), yaw, yaw_rate]``, the same numbers
        exactly (a controller's horizon without the per-call allocations); ``full``
        False: only the position and yaw columns. Returns True: the yaw is constant."""
        pos = self.__dict__.get("_pos")
        if pos is None:
            pos = (np.array(self.position, float),
                   None if self.initial is None else np.array(self.initial, float))
            object.__setattr__(self, "_pos", pos)
        out[:, 0:3] = pos[0]
        if pos[1] is not None:
            out[ts < self.step_time, 0:3] = pos[1]
        out[:, 9] = float(self.yaw)
        if full:
            out[:, 3:9] = 0.0
            out[:, 10] = 0.0
        return True

    def linear_horizon(self, offsets: Array) -> Array | None:
        """The horizon as a fixed basis (1, K, 11) of the feature ``[1]``
        (:mod:`~quadmpc.references.linear_map`); None with a step (not linear in time)."""
        if self.initial is not None:
            return None
        return hover_basis(self.position, float(self.yaw), offsets)

    def horizon_features(self, t: float, out: Array) -> None:
        """Write the feature ``[1]`` at ``t`` [s] into ``out`` (1,)."""
        out[0] = 1.0


Step = Hover
"""A step is a :class:`Hover` with ``initial`` and ``step_time`` set."""


@dataclass(frozen=True)
class Circle:
    """Horizontal circle at constant altitude.

    ``p(t) = centre + radius (cos(ω t + phase), sin(ω t + phase), 0)``, ``z = altitude``.

    Parameters
    ----------
    radius : float
        [m], positive.
    omega : float
        Angular speed [rad/s] (sign sets the direction).
    centre : 2 floats
        Horizontal centre (x, y) [m].
    altitude : float
        Constant z [m] (NED, z down).
    phase : float
        Initial angle [rad].
    yaw : float
        Constant yaw [rad].
    climb_rate : float
        Rate of change of z [m/s] (NED: negative climbs). Zero for a circle; see :class:`Helix`.
    """

    radius: float = 1.0
    omega: float = 0.5
    centre: tuple[float, float] = (0.0, 0.0)
    altitude: float = 0.0
    phase: float = 0.0
    yaw: float = 0.0
    climb_rate: float = 0.0

    def __post_init__(self) -> None:
        _finite(self.radius, "radius", positive=True)
        for name in ("omega", "altitude", "phase", "yaw", "climb_rate"):
            _finite(getattr(self, name), name)
        c = np.asarray(self.centre, float).reshape(-1)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ValueError(f"centre must be 2 finite numbers (x, y) [m], got {self.centre!r}")
        object.__setattr__(self, "centre", (float(c[0]), float(c[1])))

    def sample(self, t: float | ArrayLike) -> ReferenceSample:
        """Reference at time(s) ``t`` [s]."""
        ts, scalar = sample_times(t)
        a = self.omega * ts + self.phase
        r, w = self.radius, self.omega
        ca, sa = np.cos(a), np.sin(a)
        n = ts.size
        # filled column by column (the same arithmetic as stacking them, without the
        # overhead of np.column_stack: this runs at every controller step)
        pos = np.empty((n, 3))
        pos[:, 0] = self.centre[0] + r * ca
        pos[:, 1] = self.centre[1] + r * sa
        pos[:, 2] = self.altitude + self.climb_rate * ts
        vel = np.empty((n, 3))
        vel[:, 0] = -r * w * sa
        vel[:, 1] = r * w * ca
        vel[:, 2] = self.climb_rate
        acc = np.zeros((n, 3))
        acc[:, 0] = -r * w * w * ca
        acc[:, 1] = -r * w * w * sa
        return finish_sample(pos, vel, acc, np.full(n, float(self.yaw)), np.zeros(n), scalar)

    def sample_into(self, ts: Array, out: Array, full: bool = True) -> bool:
        """:meth:`sample` at the times ``ts`` (K,) written into ``out`` (K, 11) as columns
        ``[position (3), velocity (3), acceleration (3), yaw, yaw_rate]``, the same numbers
        exactly (a controller's horizon without the per-call allocations; one time with
        ``full`` False in scalar arithmetic, ``math.cos``/``math.sin``, which are numpy's
        where numpy uses the C library's, as on the x86-64 Linux wheels); ``full`` False:
        only the position and yaw columns. Returns True: the yaw is constant."""
        K = ts.shape[0]
        if K == 1 and not full:  # one time (paper mode): scalar arithmetic, same formulas
            t = float(ts[0])
            ang = self.omega * t + self.phase
            r = self.radius
            row = out[0]
            row[0] = r * math.cos(ang) + self.centre[0]
            row[1] = r * math.sin(ang) + self.centre[1]
            row[2] = self.climb_rate * t + self.altitude
            row[9] = float(self.yaw)
            return True
        work: _Work | None = self.__dict__.get("_work")
        if work is None or work[0].shape[1] != K:
            work = self._work_buffers(K)
        T, a, CS, centre, kv = work  # T: the (11, K) samples, row-contiguous
        np.multiply(ts, self.omega, out=a)
        a += self.phase
        np.cos(a, out=CS[0])
        np.sin(a, out=CS[1])
        np.multiply(CS, self.radius, out=T[0:2])
        T[0:2] += centre
        if self.climb_rate != 0.0:  # else T[2] holds altitude + 0.0 (set once)
            np.multiply(ts, self.climb_rate, out=T[2])
            T[2] += self.altitude
        if full:
            np.multiply(CS[::-1], kv[0], out=T[3:5])
            np.multiply(CS, kv[1], out=T[6:8])
            out[...] = T.T
        else:
            out[:, 0:3] = T[0:3].T
            out[:, 9] = T[9]
        return True

    def _work_buffers(self, K: int) -> _Work:
        """Work buffers of :meth:`sample_into` for K samples (kept on the instance): the
        samples transposed (11, K) with the constant rows (z of a level circle, vz, az, yaw,
        yaw rate) set, the angle (K,), ``[cos a; sin a]`` (2, K), the centre (2, 1) and the
        factors
        ``[[−r ω], [r ω]]``, ``[[−r ω²], [−r ω²]]`` (the arithmetic of :meth:`sample`)."""
        r, w = self.radius, self.omega
        T = np.zeros((11, K))
        T[2] = self.altitude + 0.0  # the altitude row of a level circle (``+ 0.0 · t``)
        T[5] = self.climb_rate
        T[9] = float(self.yaw)
        work: _Work = (T, np.empty(K), np.empty((2, K)),
                       np.array(self.centre, float)[:, None],
                       (np.array([[-r * w], [r * w]]), np.array([[-r * w * w], [-r * w * w]])))
        object.__setattr__(self, "_work", work)
        return work

    def linear_horizon(self, offsets: Array) -> Array | None:
        """The horizon ``t + offsets`` (K,) as a fixed basis (4, K, 11) of the features
        ``[cos a, sin a, 1, t]``, ``a = ω t + phase`` (:mod:`~quadmpc.references.linear_map`)."""
        return circle_basis(self.radius, self.omega, self.centre, self.altitude,
                            self.climb_rate, float(self.yaw), offsets)

    def horizon_features(self, t: float, out: Array) -> None:
        """Write the features ``[cos a, sin a, 1, t]`` at ``t`` [s] into ``out`` (4,)."""
        circle_features(self.omega, self.phase, t, out)


@dataclass(frozen=True)
class Helix(Circle):
    """The circle plus a constant climb: ``z(t) = altitude + climb_rate t``.

    Default climb 0.1 m/s **upwards**, i.e. ``climb_rate = −0.1`` in NED (design erratum 6).
    """

    climb_rate: float = -0.1


@dataclass(frozen=True)
class FigureEight:
    """Lemniscate of Gerono in the horizontal plane at constant altitude.

    ``x = cx + a sin(ω t)``, ``y = cy + a sin(ω t) cos(ω t)``.

    Parameters
    ----------
    amplitude : float
        [m], positive.
    omega : float
        [rad/s].
    centre : 2 floats
        [m].
    altitude : float
        [m] (NED).
    yaw : float
        [rad].
    """

    amplitude: float = 1.0
    omega: float = 0.5
    centre: tuple[float, float] = (0.0, 0.0)
    altitude: float = 0.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        _finite(self.amplitude, "amplitude", positive=True)
        for name in ("omega", "altitude", "yaw"):
            _finite(getattr(self, name), name)
        c = np.asarray(self.centre, float).reshape(-1)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ValueError(f"centre must be 2 finite numbers (x, y) [m], got {self.centre!r}")
        object.__setattr__(self, "centre", (float(c[0]), float(c[1])))

    def sample(self, t: float | ArrayLike) -> ReferenceSample:
        """Reference at time(s) ``t`` [s]."""
        ts, scalar = sample_times(t)
        a, w = self.amplitude, self.omega
        s, c = np.sin(w * ts), np.cos(w * ts)
        s2, c2 = np.sin(2 * w * ts), np.cos(2 * w * ts)
        n = ts.size
        pos = np.column_stack([self.centre[0] + a * s, self.centre[1] + 0.5 * a * s2,
                               np.full(n, self.altitude)])
        vel = np.column_stack([a * w * c, a * w * c2, np.zeros(n)])
        acc = np.column_stack([-a * w * w * s, -2 * a * w * w * s2, np.zeros(n)])
        return finish_sample(pos, vel, acc, np.full(n, float(self.yaw)), np.zeros(n), scalar)


_SAMPLERS: dict[type, bool] = {}


def horizon_sampler(reference: object) -> Callable[..., bool] | None:
    """``reference.sample_into`` if it gives the numbers of ``reference.sample`` (the class
    that defines ``sample`` also defines ``sample_into``: a subclass overriding only
    ``sample`` does not get its parent's ``sample_into``), else None.

    Parameters
    ----------
    reference : object
        Any reference.

    Returns
    -------
    callable or None
        ``fill(ts (K,), out (K, 11), full=True) -> bool`` (True: the yaw written is
        constant).
    """
    cls = type(reference)
    ok = _SAMPLERS.get(cls)
    if ok is None:
        def owner(name: str) -> type | None:
            return next((k for k in cls.__mro__ if name in k.__dict__), None)
        ok = owner("sample_into") is not None and owner("sample_into") is owner("sample")
        _SAMPLERS[cls] = ok
    fill: Callable[..., bool] | None = (reference.sample_into  # type: ignore[attr-defined]
                                        if ok else None)
    return fill
