"""The world around the plant: external forces and what the controller's sensors report.

A :class:`World` bundles a disturbance ``(t, x) -> (force [N] inertial NED, torque [N·m]
body)``, a measurement model ``(t, x, rng) -> x_measured`` and the seed of the measurement's
random generator. :func:`~quadmpc.sim.simulate` takes one (``world=``); the models of
:mod:`quadmpc.world.disturbances` (:class:`~quadmpc.world.forces.Wind`,
:class:`~quadmpc.world.forces.ConstantDisturbance`, their sums, sensor noise) plug in.

For a run of known sample times :meth:`World.forcing` evaluates the wind's gust series once
for every RK4 stage time of the run (one vectorized call instead of 24 sinusoids per axis at
every stage) and serves the force on Python floats; the numbers are the same as calling the
disturbance at each stage. The last few tables are kept per process (a Monte-Carlo draw is
flown by every controller), and a single air-relative wind is handed to the integrator's
fused path (:mod:`quadmpc.vehicles.rk4_wind`).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.vehicles.params import QuadrotorParams
from quadmpc.vehicles.plant import Actuators, Plant
from quadmpc.vehicles.rk4_wind import WindTable
from quadmpc.world.disturbances import Perturbation
from quadmpc.world.forces import ConstantDisturbance, DisturbanceSum, Wind

__all__ = ["TABLE_CACHE_SIZE", "Measurement", "StageForcing", "World", "clear_wind_tables",
           "interval_stage_times", "perturbed_plant", "perturbed_world", "stage_times"]

Array = NDArray[np.float64]
DisturbanceFn = Callable[[float, Array], tuple[ArrayLike, ArrayLike]]
Measurement = Callable[[float, Array, np.random.Generator], Array]
"""``measurement(t, x, rng) -> x_measured (12,)``: what the controller sees."""
ScalarForce = Callable[[float, float, float, float], tuple[float, ...]]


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
        return StageForcing(d, stage_times(n, dt, substeps), (n, dt, substeps))


def stage_times(n: int, dt: float, substeps: int) -> Array:
    """Every time [s] at which RK4 evaluates the plant over ``n`` intervals of ``dt``.

    The times are formed with the integrator's own float arithmetic (``t = k dt``, then
    ``t + h/2``, ``t + h`` and ``t += h`` per step, ``h = dt / substeps``), so they equal the
    stage times bit for bit.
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

    Callable like the disturbance, ``(t, x) -> (force (3,), torque (3,))``, and on floats
    through :meth:`scalar`; a time outside the prepared ones falls back to the disturbance.

    Parameters
    ----------
    disturbance : Wind, ConstantDisturbance or DisturbanceSum of those
    times : ndarray, shape (m,)
        Stage times [s] (see :func:`stage_times`).
    grid : (n, dt, substeps), optional
        The run the times are of (``times = stage_times(n, dt, substeps)``): then a single
        air-relative wind also gets its per-interval table (:attr:`WindTable.steps
        <quadmpc.vehicles.rk4_wind.WindTable.steps>`).
    """

    def __init__(self, disturbance: DisturbanceFn, times: Array,
                 grid: tuple[int, float, int] | None = None) -> None:
        self.disturbance = disturbance
        self._parts: list[ScalarForce]
        self.relative_wind: WindTable | None = None
        """The wind table when the disturbance is one air-relative :class:`Wind` (the
        integrator's fused path, :mod:`quadmpc.vehicles.rk4_wind`), else ``None``."""
        if isinstance(disturbance, Wind) and disturbance.air_relative:
            wt = self.relative_wind = _wind_table(disturbance, times, grid)
            at = wt.at
            c0, c1, c2 = wt.drag

            def force(t: float, vx: float, vy: float, vz: float) -> tuple[float, ...]:
                w = at(t)
                return c0 * (w[0] - vx), c1 * (w[1] - vy), c2 * (w[2] - vz), 0.0, 0.0, 0.0

            self._parts = [force]
        else:
            self._parts = _terms(disturbance, times)
        self._sum = isinstance(disturbance, DisturbanceSum)

    def __call__(self, t: float, x: Array) -> tuple[Array, Array]:
        """``(force (3,) [N], torque (3,) [N·m])`` at time ``t`` [s] and state ``x`` (12,)."""
        return self.disturbance(t, x)  # type: ignore[return-value]

    def scalar(self, t: float, vx: float, vy: float, vz: float) -> tuple[float, ...]:
        """``(Fx, Fy, Fz, Tx, Ty, Tz)`` [N, N·m] at ``t`` [s] for inertial velocity ``v``."""
        if not self._sum:
            return self._parts[0](t, vx, vy, vz)
        f0 = f1 = f2 = g0 = g1 = g2 = 0.0
        for part in self._parts:
            a0, a1, a2, b0, b1, b2 = part(t, vx, vy, vz)
            f0, f1, f2, g0, g1, g2 = f0 + a0, f1 + a1, f2 + a2, g0 + b0, g1 + b1, g2 + b2
        return f0, f1, f2, g0, g1, g2


def _terms(d: Any, times: Array) -> list[ScalarForce]:
    if isinstance(d, DisturbanceSum):
        return [f for p in d.parts for f in _terms(p, times)]
    if isinstance(d, ConstantDisturbance):
        F = np.asarray(d.force, float).tolist()
        T = np.asarray(d.torque, float).tolist()
        const = (F[0], F[1], F[2], T[0], T[1], T[2])

        def constant(t: float, vx: float, vy: float, vz: float) -> tuple[float, ...]:
            return const

        return [constant]
    wt = _wind_table(d, times, None)
    at = wt.at
    c0, c1, c2 = wt.drag
    rel = d.air_relative

    def force(t: float, vx: float, vy: float, vz: float) -> tuple[float, ...]:
        w = at(t)
        if rel:
            return c0 * (w[0] - vx), c1 * (w[1] - vy), c2 * (w[2] - vz), 0.0, 0.0, 0.0
        return c0 * w[0], c1 * w[1], c2 * w[2], 0.0, 0.0, 0.0

    return [force]


TABLE_CACHE_SIZE = 16
"""Wind tables kept per process (:func:`_wind_table`): a Monte-Carlo draw is flown by every
controller, so the same process often needs the same table again (about 0.6 MB each)."""

_TABLES: OrderedDict[tuple[Any, ...], WindTable] = OrderedDict()
_TABLES_LOCK = threading.Lock()


def clear_wind_tables() -> None:
    """Forget the wind tables this process keeps (see :data:`TABLE_CACHE_SIZE`)."""
    with _TABLES_LOCK:
        _TABLES.clear()


def _wind_key(wind: Wind, times: Array, grid: tuple[int, float, int] | None
              ) -> tuple[Any, ...]:
    """Everything :meth:`Wind.wind_velocity` at ``times`` depends on (and the run's grid)."""
    return (np.asarray(wind.velocity, float).tobytes(), np.asarray(wind.gust_std, float).tobytes(),
            float(wind.gust_timescale), int(wind.seed), int(wind.n_components),
            np.asarray(wind.drag_coefficient, float).tobytes(), times.tobytes(), grid)


def _wind_table(wind: Wind, times: Array, grid: tuple[int, float, int] | None) -> WindTable:
    """The :class:`~quadmpc.vehicles.rk4_wind.WindTable` of ``wind`` at ``times`` (with the
    per-interval table of ``grid = (n, dt, substeps)`` when given).

    The table is a pure function of the wind's parameters and the times, so the last
    :data:`TABLE_CACHE_SIZE` are reused (least recently used dropped).
    """
    key = _wind_key(wind, times, grid)
    with _TABLES_LOCK:
        wt = _TABLES.get(key)
        if wt is not None:
            _TABLES.move_to_end(key)
            return wt
    values = wind.wind_velocity(times)  # (m, 3): every stage time's wind, once
    steps: dict[float, list[float]] = {}
    h, substeps = math.nan, 0
    if grid is not None:
        n, dt, substeps = grid
        h = dt / substeps
        stage = interval_stage_times(n, dt, substeps)
        rows = values[np.searchsorted(times, stage)].reshape(n, -1)
        steps = dict(zip(stage[:, 0].tolist(), rows.tolist(), strict=True))

    def wind_at(t: float) -> list[float]:
        w: list[float] = wind.wind_velocity(t).tolist()
        return w

    c0, c1, c2 = np.asarray(wind.drag_coefficient, float).tolist()

    def build_table() -> dict[float, list[float]]:
        return dict(zip(times.tolist(), values.tolist(), strict=True))

    wt = WindTable(steps, h, substeps, build_table, wind_at, (c0, c1, c2))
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
