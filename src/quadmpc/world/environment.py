"""The world around the plant: external forces and what the controller's sensors report.

A :class:`World` bundles a disturbance ``(t, x) -> (force [N] inertial NED, torque [N·m]
body)``, a measurement model ``(t, x, rng) -> x_measured`` and the seed of the measurement's
random generator. :func:`~quadmpc.sim.simulate` takes one (``world=``); the models of
:mod:`quadmpc.world.disturbances` (:class:`~quadmpc.world.forces.Wind`,
:class:`~quadmpc.world.forces.ConstantDisturbance`, their sums, sensor noise) plug in.

For a run of known sample times :meth:`World.forcing` evaluates the wind's gust series once
for every RK4 stage time of the run (one vectorized call instead of 24 sinusoids per axis at
every stage) and serves the force on Python floats, a term of the plant's equations of motion
(:data:`quadmpc.vehicles.dynamics.Term`); the numbers are the same as calling the disturbance
at each stage. The last few tables are kept per process (a Monte-Carlo draw is flown by every
controller).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.vehicles.dynamics import Term
from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.plant import Actuators, Plant
from quadmpc.world.disturbances import Perturbation
from quadmpc.world.forces import ConstantDisturbance, DisturbanceSum, Wind

__all__ = ["TABLE_CACHE_SIZE", "Measurement", "StageForcing", "WindTable", "World",
           "clear_wind_tables", "interval_stage_times", "perturbed_plant", "perturbed_world",
           "stage_times"]

Array = NDArray[np.float64]
DisturbanceFn = Callable[[float, Array], tuple[ArrayLike, ArrayLike]]
Measurement = Callable[[float, Array, np.random.Generator], Array]
"""``measurement(t, x, rng) -> x_measured (12,)``: what the controller sees."""


@dataclass(frozen=True, eq=False)
class World:
    """External forces and sensing for a run.

    Parameters
    ----------
    disturbance : callable, optional
        ``(t, x) -> (force (3,) [N] inertial, torque (3,) [N·m] body)``.
    measurement : callable, optional
        ``(t, x, rng) -> x_measured (12,)``; default: the controller sees the true state.
    seed : int or numpy.random.Generator, optional
        Source of the measurement's randomness (explicit for reproducibility).
    """

    disturbance: DisturbanceFn | None = None
    measurement: Measurement | None = None
    seed: int | np.random.Generator | None = None

    def rng(self) -> np.random.Generator:
        """A generator for one run (the same stream for the same integer seed)."""
        s = self.seed
        return s if isinstance(s, np.random.Generator) else np.random.default_rng(s)

    def forcing(self, n: int, dt: float, substeps: int) -> DisturbanceFn | None:
        """The disturbance prepared for ``n`` intervals of ``dt`` [s] in ``substeps`` steps.

        Returns the disturbance itself when it is not built from the models of
        :mod:`quadmpc.world.disturbances` (an arbitrary callable is evaluated as given).
        """
        d = self.disturbance
        if d is None or not _compilable(d):
            return d
        return StageForcing(d, stage_times(n, dt, substeps))


def stage_times(n: int, dt: float, substeps: int) -> Array:
    """Every time [s] at which RK4 evaluates the plant over ``n`` intervals of ``dt``.

    The times are formed with the integrator's own float arithmetic (``t = k dt``, then
    ``t + h/2``, ``t + h`` and ``t += h`` per step, ``h = dt / substeps``), so they equal the
    stage times exactly.
    """
    return np.unique(interval_stage_times(n, dt, substeps))


def interval_stage_times(n: int, dt: float, substeps: int) -> Array:
    """The stage times [s] of each of ``n`` intervals of ``dt``, shape ``(n, 2 substeps +
    1)``, in integration order: ``t``, ``t + h/2``, then ``t + h`` as the next step's ``t``
    (``t += h``), ..., the last step's ``t + h``; the floats of :func:`stage_times`."""
    h = dt / substeps
    steps = np.full((n, substeps + 1), h)
    steps[:, 0] = np.arange(n, dtype=float) * dt
    starts = np.cumsum(steps, axis=1)[:, :-1]  # sequential sums: the loop's t += h
    out = np.empty((n, 2 * substeps + 1))
    out[:, 0:-1:2] = starts
    out[:, 1::2] = starts + h / 2
    out[:, -1] = starts[:, -1] + h
    return out


def _compilable(d: Any) -> bool:
    if isinstance(d, (Wind, ConstantDisturbance)):
        return True
    return isinstance(d, DisturbanceSum) and all(_compilable(p) for p in d.parts)


class StageForcing:
    """A disturbance of :mod:`quadmpc.world.disturbances` evaluated ahead for known stage times.

    Callable like the disturbance, ``(t, x) -> (force (3,), torque (3,))``, on floats through
    :meth:`scalar`, and as a term of the plant's equations of motion through :attr:`term`; a
    time outside the prepared ones falls back to the disturbance.

    Parameters
    ----------
    disturbance : Wind, ConstantDisturbance or DisturbanceSum of those
    times : ndarray, shape (m,)
        Stage times [s] (see :func:`stage_times`).

    Attributes
    ----------
    term : callable
        ``term(t, φ, θ, ψ, p, q, r, vx, vy, vz, x, y, z) -> (Fx, Fy, Fz, Tx, Ty, Tz)`` [N,
        N·m] (a :data:`quadmpc.vehicles.dynamics.Term`): the force and torque at time ``t``
        [s] and the state's 12 components.
    tables : tuple of WindTable
        The wind tables the force is read from, one per :class:`Wind` in ``disturbance``.
    """

    def __init__(self, disturbance: DisturbanceFn, times: Array) -> None:
        self.disturbance = disturbance
        tables: list[WindTable] = []
        parts = _terms(disturbance, times, tables)
        self.tables: tuple[WindTable, ...] = tuple(tables)
        self.term: Term = parts[0] if len(parts) == 1 else _summed(parts)

    def __call__(self, t: float, x: Array) -> tuple[Array, Array]:
        """``(force (3,) [N], torque (3,) [N·m])`` at time ``t`` [s] and state ``x`` (12,)."""
        return self.disturbance(t, x)  # type: ignore[return-value]

    def scalar(self, t: float, vx: float, vy: float, vz: float) -> tuple[float, ...]:
        """``(Fx, Fy, Fz, Tx, Ty, Tz)`` [N, N·m] at ``t`` [s] for inertial velocity ``v``."""
        return tuple(self.term(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, vx, vy, vz, 0.0, 0.0, 0.0))


def _summed(parts: list[Term]) -> Term:
    def total(t: float, phi: float, th: float, psi: float, p: float, q: float, r: float,
              vx: float, vy: float, vz: float, px: float, py: float, pz: float
              ) -> tuple[float, ...]:
        f0 = f1 = f2 = g0 = g1 = g2 = 0.0
        for part in parts:
            a0, a1, a2, b0, b1, b2 = part(t, phi, th, psi, p, q, r, vx, vy, vz, px, py, pz)
            f0, f1, f2, g0, g1, g2 = f0 + a0, f1 + a1, f2 + a2, g0 + b0, g1 + b1, g2 + b2
        return f0, f1, f2, g0, g1, g2

    return total


def _terms(d: Any, times: Array, tables: list[WindTable]) -> list[Term]:
    if isinstance(d, DisturbanceSum):
        return [f for p in d.parts for f in _terms(p, times, tables)]
    if isinstance(d, ConstantDisturbance):
        F = np.asarray(d.force, float).tolist()
        T = np.asarray(d.torque, float).tolist()
        const = (F[0], F[1], F[2], T[0], T[1], T[2])

        def constant(t: float, phi: float, th: float, psi: float, p: float, q: float,
                     r: float, vx: float, vy: float, vz: float, px: float, py: float,
                     pz: float) -> tuple[float, ...]:
            return const

        return [constant]
    wt = _wind_table(d, times)
    tables.append(wt)
    table, wind_at = wt.table, wt.wind_at
    c0, c1, c2 = wt.drag
    if d.air_relative:
        def relative(t: float, phi: float, th: float, psi: float, p: float, q: float,
                     r: float, vx: float, vy: float, vz: float, px: float, py: float,
                     pz: float) -> tuple[float, ...]:
            w = table.get(t)
            if w is None:
                w = wind_at(t)
            return c0 * (w[0] - vx), c1 * (w[1] - vy), c2 * (w[2] - vz), 0.0, 0.0, 0.0

        return [relative]

    def still(t: float, phi: float, th: float, psi: float, p: float, q: float, r: float,
              vx: float, vy: float, vz: float, px: float, py: float, pz: float
              ) -> tuple[float, ...]:
        w = table.get(t)
        if w is None:
            w = wind_at(t)
        return c0 * w[0], c1 * w[1], c2 * w[2], 0.0, 0.0, 0.0

    return [still]


class WindTable:
    """The wind velocity [m/s] of one run at its RK4 stage times.

    Parameters
    ----------
    table : dict
        Stage time [s] → wind velocity (3 floats) over every distinct stage time.
    wind_at : callable
        The wind (3 floats) at a time missing from the table.
    drag : 3 floats
        Drag coefficients ``c`` [N·s/m] per inertial axis.
    """

    def __init__(self, table: dict[float, list[float]], wind_at: Callable[[float], list[float]],
                 drag: tuple[float, float, float]) -> None:
        self.table, self.wind_at, self.drag = table, wind_at, drag

    def at(self, t: float) -> list[float]:
        """The wind velocity (3 floats) [m/s] at time ``t`` [s]: the table's where it has
        ``t``, else :attr:`wind_at`."""
        w = self.table.get(t)
        return self.wind_at(t) if w is None else w


TABLE_CACHE_SIZE = 16
"""Wind tables kept per process (:func:`_wind_table`): a Monte-Carlo draw is flown by every
controller, so the same process often needs the same table again (about 0.6 MB each)."""

_TABLES: OrderedDict[tuple[Any, ...], WindTable] = OrderedDict()
_TABLES_LOCK = threading.Lock()


def clear_wind_tables() -> None:
    """Forget the wind tables this process keeps (see :data:`TABLE_CACHE_SIZE`)."""
    with _TABLES_LOCK:
        _TABLES.clear()


def _wind_key(wind: Wind, times: Array) -> tuple[Any, ...]:
    """Everything :meth:`Wind.wind_velocity` at ``times`` depends on."""
    return (np.asarray(wind.velocity, float).tobytes(), np.asarray(wind.gust_std, float).tobytes(),
            float(wind.gust_timescale), int(wind.seed), int(wind.n_components),
            np.asarray(wind.drag_coefficient, float).tobytes(), times.tobytes())


def _wind_table(wind: Wind, times: Array) -> WindTable:
    """The :class:`WindTable` of ``wind`` at ``times``.

    The table is a pure function of the wind's parameters and the times, so the last
    :data:`TABLE_CACHE_SIZE` are reused (least recently used dropped).
    """
    key = _wind_key(wind, times)
    with _TABLES_LOCK:
        wt = _TABLES.get(key)
        if wt is not None:
            _TABLES.move_to_end(key)
            return wt
    values = wind.wind_velocity(times)  # (m, 3): every stage time's wind, once

    def wind_at(t: float) -> list[float]:
        w: list[float] = wind.wind_velocity(t).tolist()
        return w

    c0, c1, c2 = np.asarray(wind.drag_coefficient, float).tolist()
    wt = WindTable(dict(zip(times.tolist(), values.tolist(), strict=True)), wind_at,
                   (c0, c1, c2))
    with _TABLES_LOCK:
        _TABLES[key] = wt
        while len(_TABLES) > TABLE_CACHE_SIZE:
            _TABLES.popitem(last=False)
    return wt


def perturbed_plant(perturbation: Perturbation, model_params: QuadrotorParams,
                    substeps: int = 5, rotor_saturation: bool = True) -> Plant:
    """The true :class:`~quadmpc.vehicles.plant.Plant` of a perturbation.

    Parameters
    ----------
    perturbation : Perturbation
        Mass/inertia mismatch, weak motor and motor lag (``motor_tau=None``: the
        parameters' own lag) are taken from it.
    model_params : QuadrotorParams
        The controller's (nominal) model.
    substeps : int
        RK4 steps per sample.
    rotor_saturation : bool
        Clip rotor speeds to ``[0, ω_max]``.
    """
    prm = perturbation.mismatch.apply(model_params)
    tau = perturbation.motor_tau if perturbation.motor_tau is not None else prm.motor_tau
    wm = perturbation.weak_motor
    eff = None if wm is None else tuple(float(v) for v in wm.vector())
    return Plant(prm, Actuators(rotor_saturation, eff, tau),  # type: ignore[arg-type]
                 substeps=substeps)


def perturbed_world(perturbation: Perturbation) -> World:
    """The :class:`World` of a perturbation: wind and force, sensor noise and its seed."""
    return World(perturbation.disturbance(), perturbation.measurement(),
                 int(perturbation.seed))
