"""Measurement faults survived: a wrapper that screens each measured state before any
controller sees it.

:class:`MeasurementGuard` wraps any controller with the controller protocol
(:mod:`quadmpc.control.base`). Every step it checks the measured state ``x`` (12,) against
the **plausibility rule** below. A plausible measurement is passed on unchanged. An
implausible one is replaced by the state *predicted* from the last state the controller acted
on and the input it then commanded: one sample ``dt`` of the nonlinear model (eqs 1–7,
:meth:`quadmpc.vehicles.model.Quadrotor.f`, classical RK4, rotor saturation applied to the
input). For an MPC this is the shifted plan's first state, so the controller keeps following its
plan and an offset-free MPC's disturbance observer sees a measurement its model explains (an
outlier cannot throw its estimate). Replacement lasts at most ``max_hold_steps`` consecutive
steps; then the **fallback** below applies.

Plausibility rule
-----------------
A measurement is implausible when (checked in this order; the first failing test names the
``reason`` recorded):

1. ``"complex"`` — it has a non-zero imaginary part;
2. ``"non_finite"`` — an entry is NaN or infinite;
3. ``"out_of_range"`` — a speed ``|vx|, |vy|, |vz| > max_speed``, a body rate
   ``|p|, |q|, |r| > max_rate``, a position ``|x|, |y|, |z| > max_position``, or the pitch
   ``|θ| ≥ π/2 − 10⁻³`` (the Euler-angle singularity, where the model stops);
4. ``"jump"`` — some component differs from the prediction by more than the change the
   bounds allow in the time ``s·dt`` since the last accepted measurement (``s`` = steps
   since then): ``max_speed·s·dt + position_noise`` for positions,
   ``max_accel·s·dt + velocity_noise`` for velocities, ``max_angular_accel·s·dt +
   rate_noise`` for body rates, and ``max_rate·(1 + 2/|cos θ|)·s·dt + angle_noise`` for the
   Euler angles (the largest Euler rate body rates of ``max_rate`` produce; yaw differences
   are wrapped to (−π, π]).

:meth:`PlausibilityBounds.for_vehicle` derives the acceleration bounds from the vehicle: the
most thrust and torque the rotors deliver at ``ω_max``, doubled for disturbances.

Fallback after ``max_hold_steps``
---------------------------------
* A measurement that is still a ``"jump"`` is accepted (the guard re-synchronizes,
  ``action="resync"``): a persistent disagreement with the prediction is the prediction's
  fault, not an outlier's.
* A measurement that is still **complex, non-finite or out of range** is a lost sensor. With
  ``on_exhausted="raise"`` (default) :class:`MeasurementLostError` is raised: a vehicle
  without state feedback must hand over to its own failsafe (land, cut, operator). With
  ``"hover"`` the wrapper commands ``[m g, 0, 0, 0]`` (hover thrust, zero torques: open loop,
  it holds a level attitude only if the vehicle is level and unperturbed) until a finite
  measurement within range returns, which is then accepted as is (``"resync"``).

A bad measurement on the very first step (nothing to predict from) goes straight to the
fallback.

Flags
-----
:attr:`MeasurementGuard.last_flag` and :attr:`MeasurementGuard.history` hold a
:class:`MeasurementFlag` per step (accepted or not, why, how many steps held, what was
done); ``info.extra["measurement"]`` carries the same as a dict; :attr:`counts` sums them.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.control.base import Controller, StepInfo, with_extra
from quadmpc.control.measurement import (
    FALLBACK_HOVER,
    MeasurementFlag,
    MeasurementLostError,
)
from quadmpc.control.plausibility import (
    PlausibilityBounds,
    ReachTest,
    diagnose,
    predict_floats,
)
from quadmpc.control.removed_names import removed_step_summary
from quadmpc.references.sample import Reference
from quadmpc.vehicles.model import NU, NX, THETA, Quadrotor
from quadmpc.vehicles.params import QuadrotorParams

__all__ = [
    "MeasurementGuard",
]

Array = NDArray[np.float64]

_SINGULAR_PITCH = math.pi / 2 - 1e-3
_INF = math.inf
_TWO_PI = 2 * math.pi


_MEASURED = MeasurementFlag()
_RESYNC = MeasurementFlag(action="resync")


class MeasurementGuard:
    """Wrap ``controller`` so implausible measurements are replaced by predictions.

    Parameters
    ----------
    controller : Controller
        Any object with the controller protocol; its ``dt`` is the guard's.
    params : QuadrotorParams, optional
        Model used for the prediction; default ``controller.params`` if it has one, else the
        default parameters.
    max_hold_steps : int
        Most consecutive measurements replaced before the fallback (default 20: 1 s at
        ``dt = 0.05``).
    bounds : PlausibilityBounds, optional
        Default :meth:`PlausibilityBounds.for_vehicle` of ``params``.
    on_exhausted : {"raise", "hover"}
        Fallback for a sensor lost beyond ``max_hold_steps`` (module docstring).
    substeps : int
        RK4 steps per sample in the prediction (2: at ``dt = 0.05`` s the prediction of a
        hover or circle agrees with the simulator's 5-step integration to well under the
        noise allowances).
    saturate : bool
        Saturate the commanded input through the rotors before predicting (what the vehicle
        can deliver).

    Notes
    -----
    The prediction is computed only when a decision needs it: a measurement within the
    allowance of everywhere the prediction can land
    (:func:`~quadmpc.control.plausibility.prediction_reach`) is accepted without it, with
    the same flags as the full test. Attributes the guard does not define (``params``,
    ``set_disturbance``, ...) are looked up on the wrapped controller.
    """

    def __init__(self, controller: Controller, params: QuadrotorParams | None = None, *,
                 max_hold_steps: int = 20, bounds: PlausibilityBounds | None = None,
                 on_exhausted: Literal["raise", "hover"] = "raise", substeps: int = 2,
                 saturate: bool = True) -> None:
        if not (hasattr(controller, "step") and hasattr(controller, "dt")):
            raise TypeError("controller must have the controller protocol (dt, reset, step, "
                            f"info), got {type(controller).__name__}")
        prm = params if params is not None else getattr(controller, "params", None)
        prm = prm if prm is not None else QuadrotorParams()
        if not isinstance(prm, QuadrotorParams):
            raise TypeError(f"params must be a QuadrotorParams, got {type(prm).__name__}")
        if isinstance(max_hold_steps, bool) or not isinstance(max_hold_steps, int) \
                or max_hold_steps < 0:
            raise ValueError(f"max_hold_steps must be an integer >= 0, got {max_hold_steps!r}")
        if on_exhausted not in ("raise", "hover"):
            raise ValueError(f"on_exhausted must be 'raise' or 'hover', got {on_exhausted!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
        self.controller = controller
        self.params = prm
        self.max_hold_steps = max_hold_steps
        self.bounds = bounds if bounds is not None else PlausibilityBounds.for_vehicle(prm)
        self.on_exhausted = on_exhausted
        self.substeps = substeps
        self.saturate = bool(saturate)
        self._plant = Quadrotor(prm)
        self._hover = self._plant.hover_input()
        self._M = self._plant.mixing
        self._Minv = self._plant.mixing_inverse
        self._w_max = prm.omega_max**2
        self._w_lo, self._w_hi = np.zeros(NU), np.full(NU, self._w_max)  # (as arrays: cheaper)
        self.history: list[MeasurementFlag] = []
        self._reach: ReachTest | None = None  # surely_within's constants, built on first use
        self._reset_state()

    # ------------------------------------------------------------------ protocol
    @property
    def dt(self) -> float:
        """Sample time of the wrapped controller [s]."""
        return float(self.controller.dt)

    def reset(self) -> None:
        """Reset the wrapped controller, the prediction and the flags."""
        self.controller.reset()
        self.history = []
        self._reset_state()

    def _reset_state(self) -> None:
        self._pred: Array | None = None  # predicted state at the next sample
        self._pred_list: list[float] | None = None  # the same as floats
        # (state, input) of a prediction not computed yet (see _prediction)
        self._pending: tuple[list[float], list[float]] | None = None
        self._held = 0  # consecutive replaced steps
        self._lost = False  # in the hover fallback
        self._info: StepInfo | None = StepInfo()
        self._elapsed = 0.0  # the last step's time [s]
        self.last_flag = MeasurementFlag()

    step_summary = removed_step_summary

    @property
    def info(self) -> StepInfo:
        """The wrapped controller's info, with ``extra["measurement"]`` (a flag dict) and
        ``step_time_s`` the guard's whole step (the screening included)."""
        info = self._info
        if info is None:  # built when first read after a step
            info = self._info = with_extra(self.controller.info, "measurement",
                                           self.last_flag.as_dict())
            info.step_time_s = self._elapsed
        return info

    @property
    def counts(self) -> dict[str, int]:
        """Steps per action and per reason since :meth:`reset` (``{"measured": 380,
        "predicted": 20, "non_finite": 20, ...}``; absent keys are 0)."""
        c: Counter[str] = Counter()
        for f in self.history:
            c[f.action] += 1
            if f.reason is not None:
                c[f.reason] += 1
        return dict(c)

    def step(self, t: float, x: ArrayLike, reference: Reference) -> Array:
        """Screen ``x`` (12,), then return the wrapped controller's input (4,) [N, N·m].

        Raises
        ------
        ValueError
            ``x`` does not have 12 entries (a programming error, not a sensor fault).
        MeasurementLostError
            ``on_exhausted="raise"`` and no usable measurement for more than
            ``max_hold_steps`` steps (or on the first step).
        """
        t0 = time.perf_counter()
        u = self._guarded_step(t, x, reference)
        self._elapsed = time.perf_counter() - t0
        if self._info is not None:  # the guard's own record (the hover fallback)
            self._info.step_time_s = self._elapsed
        return u

    def _guarded_step(self, t: float, x: ArrayLike, reference: Reference) -> Array:
        raw = np.asarray(x)
        if raw.shape != (NX,):
            raise ValueError(f"state x has shape {raw.shape} but should be ({NX},)")
        reason, comp, xm = self._screen(raw)
        if reason is None:
            return self._act(t, xm, reference, _RESYNC if self._lost else _MEASURED, held=0)
        held = self._held + 1
        sensor_lost = reason != "jump"  # complex, non-finite or physically impossible
        pred = self._prediction()
        if pred is not None and held <= self.max_hold_steps and not self._lost:
            flag = MeasurementFlag(False, "predicted", reason, held, comp)
            return self._act(t, pred, reference, flag, held=held)
        if not sensor_lost:  # consistent but far from the prediction: trust the sensor again
            flag = MeasurementFlag(True, "resync", reason, 0, comp)
            return self._act(t, xm, reference, flag, held=0)
        if self.on_exhausted == "raise":
            why = ("with no earlier state to predict from" if pred is None and held == 1
                   else
                   f"for {held} consecutive steps (max_hold_steps = {self.max_hold_steps})")
            raise MeasurementLostError(
                f"no usable measurement at t={t:.3f} s: the state was {reason.replace('_', '-')} "
                f"{why}; refusing to fly blind")
        self._held, self._lost, self._pred, self._pred_list = held, True, None, None
        self._pending = None
        self.last_flag = MeasurementFlag(False, "hover", reason, held, comp)
        self.history.append(self.last_flag)
        self._info = StepInfo(status="fallback", fallback=FALLBACK_HOVER,
                              extra={"measurement": self.last_flag.as_dict()},
                              command=self._hover.copy())
        return self._hover.copy()

    # ------------------------------------------------------------------ internals
    def _screen(self, raw: NDArray[Any]) -> tuple[str | None, int | None, Array]:
        if raw.dtype == np.float64:
            xm = raw.copy()
            if self._plausible(xm.tolist()):
                return None, None, xm
        return self._diagnose(raw)

    def _plausible(self, xl: list[float]) -> bool:
        """The plausibility rule on floats, without saying why: True exactly when
        :meth:`_diagnose` finds nothing (a few comparisons per component; a failing
        measurement is then diagnosed by :meth:`_diagnose`)."""
        b = self.bounds
        if type(b) is not PlausibilityBounds:  # a subclass may change the allowance
            return False
        phi, th, psi, p, q, r, vx, vy, vz, px, py, pz = xl
        w, v, s = b.max_rate, b.max_speed, b.max_position
        # every comparison is False for NaN, so a non-finite entry fails here too
        if not (-_INF < phi < _INF and -_INF < psi < _INF and abs(th) < _SINGULAR_PITCH
                and abs(p) <= w and abs(q) <= w and abs(r) <= w
                and abs(vx) <= v and abs(vy) <= v and abs(vz) <= v
                and abs(px) <= s and abs(py) <= s and abs(pz) <= s):
            return False
        if self._lost:
            return True
        dt = self.dt
        el = (self._held + 1) * dt
        pend = self._pending
        if pend is not None:
            rt = self._reach
            if rt is None or rt.dt != dt or rt.bounds is not b or rt.params is not self.params:
                rt = self._reach = ReachTest(b, self.params, dt)
            if rt.surely_within(xl, pend[0], pend[1], el):
                return True  # within the allowance of wherever the prediction lands
        pl = self._prediction_list()
        if pl is None:
            return True
        # PlausibilityBounds.allowance, term for term
        aa = b.max_rate * (1.0 + 2.0 / max(abs(math.cos(pl[1])), 1e-3)) * el + b.angle_noise
        ar = b.max_angular_accel * el + b.rate_noise
        av = b.max_accel * el + b.velocity_noise
        ap = b.max_speed * el + b.position_noise
        return (abs(phi - pl[0]) <= aa and abs(th - pl[1]) <= aa
                and abs(math.remainder(psi - pl[2], _TWO_PI)) <= aa
                and abs(p - pl[3]) <= ar and abs(q - pl[4]) <= ar and abs(r - pl[5]) <= ar
                and abs(vx - pl[6]) <= av and abs(vy - pl[7]) <= av and abs(vz - pl[8]) <= av
                and abs(px - pl[9]) <= ap and abs(py - pl[10]) <= ap
                and abs(pz - pl[11]) <= ap)

    def _diagnose(self, raw: NDArray[Any]) -> tuple[str | None, int | None, Array]:
        """The plausibility rule with the first failing test and component."""
        return diagnose(self.bounds, raw, lambda: None if self._lost else self._prediction(),
                        (self._held + 1) * self.dt)

    def _act(self, t: float, xs: Array, reference: Reference, flag: MeasurementFlag,
             held: int) -> Array:
        u = np.asarray(self.controller.step(t, xs.copy(), reference), dtype=float)
        self._held, self._lost = held, False
        self.last_flag = flag
        self.history.append(flag)
        self._info = None  # built from the wrapped controller's record when read
        self._set_prediction(xs, u)
        return u

    def _set_prediction(self, x0: Array, u: Array) -> None:
        """Remember ``(x0, u)``: the state expected at the next sample is computed from them
        when it is needed (:meth:`_prediction`)."""
        self._pred = self._pred_list = self._pending = None
        if u.shape != (NU,):
            return
        ul = u.tolist()
        if not all(map(math.isfinite, ul)):
            return
        if self.saturate:
            w = self._Minv.dot(u)
            ul = self._M.dot(np.minimum(np.maximum(w, self._w_lo), self._w_hi)).tolist()
        self._pending = (x0.tolist(), ul)

    def _prediction_list(self) -> list[float] | None:
        """The predicted state (12 floats), computed now if it was pending, or None when
        there is nothing sensible to hold (no state acted on, or the prediction blew up)."""
        pend = self._pending
        if pend is not None:
            self._pending = None
            xl = predict_floats(self.params, pend[0], pend[1], self.dt, self.substeps)
            if xl is not None and all(map(math.isfinite, xl)) \
                    and abs(xl[THETA]) < _SINGULAR_PITCH:
                self._pred, self._pred_list = np.array(xl, dtype=float), xl
        return self._pred_list

    def _prediction(self) -> Array | None:
        """:meth:`_prediction_list` as an array (12,)."""
        self._prediction_list()
        return self._pred

    def __getattr__(self, name: str) -> Any:
        # only called for attributes not found normally: delegate to the wrapped controller
        inner = self.__dict__.get("controller")
        if inner is None or name.startswith("__"):
            raise AttributeError(name)
        return getattr(inner, name)
