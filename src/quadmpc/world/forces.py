"""External forces on the vehicle: a constant force and torque, wind with gusts, their sum.

Each is a ``disturbance(t, x) -> (force (3,) [N] inertial NED, torque (3,) [N·m] body)``
callable for a :class:`~quadmpc.world.World` (see :mod:`quadmpc.world.disturbances` for the whole
set of perturbation models, which re-exports these). Frame: NED (z down), SI units.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.world.sines import sum_of_sines

__all__ = ["ConstantDisturbance", "DisturbanceSum", "Wind", "vector3"]

Array = NDArray[np.float64]
DisturbanceFn = Callable[[float, Array], tuple[ArrayLike, ArrayLike]]


def vector3(v: ArrayLike, name: str, n: int = 3, *, nonneg: bool = False,
         positive: bool = False) -> Array:
    """``v`` as an ``(n,)`` float vector: a scalar is broadcast; ``ValueError`` naming ``name``
    for a wrong shape, non-finite entries or (``nonneg``/``positive``) a sign violation."""
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ValueError(f"{name} must be a number or {n} numbers, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    if nonneg and np.any(a < 0):
        raise ValueError(f"{name} must be >= 0, got {a.tolist()}")
    if positive and np.any(a <= 0):
        raise ValueError(f"{name} must be > 0, got {a.tolist()}")
    return a


@dataclass(frozen=True, eq=False)
class ConstantDisturbance:
    """A constant external force and torque.

    Parameters
    ----------
    force : 3 floats
        Inertial force [N] (NED: a positive z pushes down).
    torque : 3 floats
        Body torque [N·m].
    """

    force: ArrayLike = (0.0, 0.0, 0.0)
    torque: ArrayLike = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", vector3(self.force, "force"))
        object.__setattr__(self, "torque", vector3(self.torque, "torque"))

    def __call__(self, t: float, x: Array) -> tuple[Array, Array]:
        """``(force (3,) [N], torque (3,) [N·m])`` at time ``t`` [s] and state ``x`` (12,)."""
        return np.array(self.force, dtype=float), np.array(self.torque, dtype=float)


@dataclass(frozen=True, eq=False)
class Wind:
    """Mean wind plus seeded gusts, applied to the vehicle as a force.

    The wind velocity is ``w(t) = velocity + g(t)`` with a gust ``g(t)`` per axis that is a
    sum of ``n_components`` sinusoids whose amplitudes follow a first-order (Gauss–Markov /
    Dryden-like) spectrum ``S(ω) ∝ 1 / (1 + (T ω)²)`` with correlation time ``T =
    gust_timescale``, random frequencies within log-spaced bands and random phases. Its
    standard deviation over a long window is ``gust_std``; it is a smooth, deterministic
    function of time for a given ``seed`` (so RK4 sub-steps see a consistent wind and a run is
    exactly repeatable).

    The force is ``F = c ⊙ w(t)`` (the force on a vehicle at rest), or with
    ``air_relative=True`` linear drag on the air-relative velocity, ``F = c ⊙ (w(t) − v)``.

    Parameters
    ----------
    velocity : 3 floats
        Mean wind velocity [m/s], inertial NED (e.g. ``(3, 0, 0)`` blows towards north).
    gust_std : float or 3 floats
        Standard deviation of the gusts per axis [m/s] (0: steady wind).
    gust_timescale : float
        Correlation time ``T`` of the gusts [s].
    drag_coefficient : float or 3 floats
        Linear drag coefficient ``c`` per inertial axis [N·s/m]. The default 0.3 N·s/m makes
        a 5 m/s wind push a 1 kg vehicle with 1.5 N (about 15 % of its weight).
    air_relative : bool
        Use the air-relative velocity ``w − v`` (drag) instead of ``w`` alone.
    seed : int
        Seed of the gust realisation.
    n_components : int
        Sinusoids per axis.
    """

    velocity: ArrayLike = (0.0, 0.0, 0.0)
    gust_std: ArrayLike = 0.0
    gust_timescale: float = 2.0
    drag_coefficient: ArrayLike = 0.3
    air_relative: bool = False
    seed: int = 0
    n_components: int = 24
    _freq: Array = field(init=False, repr=False, compare=False)
    _amp: Array = field(init=False, repr=False, compare=False)
    _phase: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", vector3(self.velocity, "Wind.velocity"))
        object.__setattr__(self, "gust_std", vector3(self.gust_std, "Wind.gust_std", nonneg=True))
        object.__setattr__(self, "drag_coefficient",
                           vector3(self.drag_coefficient, "Wind.drag_coefficient", nonneg=True))
        T = float(self.gust_timescale)
        if not (math.isfinite(T) and T > 0):
            raise ValueError(f"Wind.gust_timescale must be a positive time [s], got {T!r}")
        if isinstance(self.n_components, bool) or int(self.n_components) < 1:
            raise ValueError(f"Wind.n_components must be >= 1, got {self.n_components!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise ValueError(f"Wind.seed must be an integer, got {self.seed!r}")
        n = int(self.n_components)
        rng = np.random.default_rng(np.random.SeedSequence([int(self.seed), 0x57494E44]))
        # log-spaced bands from 0.02/T to 20/T rad/s, one random frequency in each
        edges = np.geomspace(0.02 / T, 20.0 / T, n + 1)
        freq = np.empty((3, n))
        amp = np.empty((3, n))
        for axis in range(3):
            w = edges[:-1] * (edges[1:] / edges[:-1]) ** rng.random(n)
            weight = (edges[1:] - edges[:-1]) / (1.0 + (T * w) ** 2)
            freq[axis] = w
            # sum of a_k² / 2 = σ²
            amp[axis] = self.gust_std[axis] * np.sqrt(2.0 * weight / weight.sum())  # type: ignore[index]
        phase = rng.uniform(0.0, 2.0 * np.pi, size=(3, n))
        object.__setattr__(self, "_freq", freq)
        object.__setattr__(self, "_amp", amp)
        object.__setattr__(self, "_phase", phase)

    def wind_velocity(self, t: float | ArrayLike) -> Array:
        """Wind velocity [m/s] at time(s) ``t`` [s]: shape (3,) for a scalar, (n, 3) for (n,)."""
        ta = np.asarray(t, dtype=float)
        # amp ⊙ sin(freq t + phase) summed over the components (:func:`sum_of_sines`: on
        # many evenly spaced times, such as a run's stage times, by angle addition)
        gust = sum_of_sines(np.atleast_1d(ta).reshape(-1), self._freq, self._phase, self._amp)
        w = np.asarray(self.velocity) + gust
        return w[0] if ta.ndim == 0 else w.reshape(*ta.shape, 3)

    def __call__(self, t: float, x: Array) -> tuple[Array, Array]:
        """``(force (3,) [N] inertial, torque (3,) [N·m] body)`` at ``t`` [s], state ``x`` (12,)."""
        rel = self.wind_velocity(t)
        if self.air_relative:
            rel = rel - np.asarray(x, float)[6:9]
        return np.asarray(self.drag_coefficient) * rel, np.zeros(3)


@dataclass(frozen=True, eq=False)
class DisturbanceSum:
    """The sum of several ``disturbance(t, x) -> (force, torque)`` callables."""

    parts: tuple[DisturbanceFn, ...]

    def __call__(self, t: float, x: Array) -> tuple[Array, Array]:
        """Summed ``(force (3,) [N], torque (3,) [N·m])``."""
        F = np.zeros(3)
        T = np.zeros(3)
        for p in self.parts:
            f, tq = p(t, x)
            F += np.asarray(f, float)
            T += np.asarray(tq, float)
        return F, T
