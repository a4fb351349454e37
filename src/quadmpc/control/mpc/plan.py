"""What one MPC step solves: reference sampling over the horizon, the heading frame, the
yaw handling and the targets, gathered in a public :class:`StepPlan`.

:meth:`~quadmpc.control.mpc.DecoupledMPC.plan` (and the coupled controller's) returns the QP
inputs of a step without solving anything; ``step`` is ``plan`` → solve → assemble.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
import numpy as np
from numpy.typing import NDArray

from ...model import NU, NX, PSI, wrap_angle
from ...params import QuadrotorParams
from ...references import Reference
from ..target import FlatTargets
from .heading import HeadingFrame, rotate_state

__all__ = ["Planner", "StepPlan", "wrap_pi"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class StepPlan:
    """The QP inputs of one controller step (deviation coordinates, heading frame).

    Attributes
    ----------
    t : float
        Step time [s].
    x0 : ndarray, shape (12,)
        Initial state: tilts and rates rotated into the heading frame, yaw moved next to the
        reference yaw (the error wrapped to (−π, π]).
    x_ref : ndarray, shape (12,) or (N + 1, 12)
        State target: constant over the horizon (paper mode) or per stage (preview),
        projected onto :attr:`x_lo`/:attr:`x_hi`.
    u_ref : ndarray, shape (4,) or (N, 4)
        Deviation input target, constant or per stage.
    unreachable : tuple of bool
        Per QP (``qp_names`` order of the controller): the target had to be projected onto
        the boxes (preview) or the selector could not reach the reference (paper).
    heading : tuple of float
        ``(cos ψ, sin ψ, Ix/Iy)`` of this step's rotation (``(1, 0, ·)`` when off or ψ = 0).
    kappa : tuple of float
        Box scale ``(κ_x, κ_u)`` of the rotated coordinates.
    x_lo, x_hi : ndarray, shape (12,)
    u_lo, u_hi : ndarray, shape (4,)
        This step's boxes (nominal, rotated coordinates scaled by ``kappa``).
    """

    t: float
    x0: Array
    x_ref: Array
    u_ref: Array
    unreachable: tuple[bool, ...]
    heading: tuple[float, float, float]
    kappa: tuple[float, float]
    x_lo: Array
    x_hi: Array
    u_lo: Array
    u_hi: Array


def wrap_pi(a: float) -> float:
    """Angle wrapped to (−π, π]."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w <= 0.0:
        w += 2.0 * math.pi
    return w - math.pi


def _wrap_ref(a: float) -> float:
    """Reference yaw in (−π, π]: unchanged (bit for bit) if already there, else wrapped."""
    if -math.pi < a <= math.pi:
        return a
    return float(wrap_angle(a))


def sample(reference: Reference, times: Array, t: float) -> tuple[Array, ...]:
    """``(pos (K, 3), vel, acc, yaw (K,), yaw_rate)`` at ``times``, checked finite."""
    s = reference.sample(times)
    pos = np.asarray(s.position, float).reshape(-1, 3)
    vel = np.asarray(s.velocity, float).reshape(-1, 3)
    acc = np.asarray(s.acceleration, float).reshape(-1, 3)
    yaw = np.asarray(s.yaw, float).reshape(-1)
    yaw_rate = np.asarray(s.yaw_rate, float).reshape(-1)
    total = pos.sum() + vel.sum() + acc.sum() + yaw.sum() + yaw_rate.sum()
    if not math.isfinite(total):  # one test for all: NaN or inf make the sum non-finite
        raise ValueError(f"reference at t={t} (over the horizon) is not finite; "
                         "refusing to command")
    return pos, vel, acc, yaw, yaw_rate


class Planner:
    """Reference sampling and preview targets of one controller (shared by both).

    Parameters
    ----------
    params : QuadrotorParams
    dt : float
        Sample time [s].
    horizon : int
    mode : {"paper", "preview"}
    frame : HeadingFrame
        The controller's heading frame (updated here every step).
    """

    def __init__(self, params: QuadrotorParams, dt: float, horizon: int, mode: str,
                 frame: HeadingFrame) -> None:
        self.mode, self.horizon, self.frame = mode, horizon, frame
        self.offsets = np.arange(horizon + 1) * dt
        self.flat = FlatTargets(params, dt, horizon + 1)
        self.x_off = np.zeros(NX)  # steady-state disturbance compensation (preview)
        self.u_off = np.zeros(NU)
        self._t1 = np.zeros(1)

    def reference_targets(self, t: float, x: Array, reference: Reference
                          ) -> tuple[Array, Array, Array, Array | None]:
        """This step's rotation, and ``(x0 (12,), xs, us, clipped)``: paper mode ``xs`` the
        current reference as a (12,) state (position, yaw), ``us`` empty; preview ``xs``
        (N+1, 12), ``us`` (N, 4) projected targets and ``clipped`` (12 + 4,) booleans of the
        projected columns (None when nothing was projected)."""
        fr = self.frame
        fr.update(float(x[PSI]))
        clipped: Array | None = None
        if self.mode == "paper":
            self._t1[0] = t
            pos, _, _, yaw, _ = sample(reference, self._t1, t)
            xs = np.zeros(NX)
            xs[9:12] = pos[0]
            xs[PSI] = _wrap_ref(float(yaw[0]))
            us = np.zeros(0)
            y_ref = float(xs[PSI])
        else:
            pos, vel, acc, yaw, yaw_rate = sample(reference, t + self.offsets, t)
            if np.abs(yaw - yaw[0]).max() > 3.0:
                yaw = np.unwrap(yaw)
            y0 = float(yaw[0])
            y0w = _wrap_ref(y0)
            if y0w != y0:  # first sample into (−π, π], the rest continuous with it
                yaw = yaw + (y0w - y0)
                yaw[0] = y0w
            xs_raw, us_raw = self.flat(pos, vel, acc, yaw, yaw_rate)
            xs_raw += self.x_off
            us_raw = us_raw[:-1] + self.u_off
            xs = np.minimum(np.maximum(xs_raw, fr.x_lo), fr.x_hi)  # = np.clip (finite)
            us = np.minimum(np.maximum(us_raw, fr.u_lo), fr.u_hi)
            if not ((xs == xs_raw).all() and (us == us_raw).all()):
                clipped = np.concatenate([(np.abs(xs - xs_raw) > 1e-9).any(axis=0),
                                          (np.abs(us - us_raw) > 1e-9).any(axis=0)])
            y_ref = float(xs[0, PSI])
        x0 = x.copy()
        x0[PSI] = y_ref + wrap_pi(float(x[PSI]) - y_ref)  # shortest way round
        if fr.s != 0.0 or fr.c != 1.0:
            rotate_state(x0, fr.c, fr.s)
        return x0, xs, us, clipped

    def make_plan(self, t: float, x0: Array, xr: Array, ur: Array,
                  unreachable: tuple[bool, ...]) -> StepPlan:
        """Gather a :class:`StepPlan` (no copies: the arrays are this step's own)."""
        fr = self.frame
        return StepPlan(float(t), x0, xr, ur, unreachable, (fr.c, fr.s, fr.ixy), fr.kappa,
                        fr.x_lo, fr.x_hi, fr.u_lo, fr.u_hi)

