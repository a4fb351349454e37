"""A Kalman filter for a world-frame force and a body-frame torque bias, with innovation gating.

The offset-free MPC's default estimator (:class:`BiasObserver`). Its model is the MPC's own
discrete hover model in the heading frame (``x⁺ = A x + B u``, 12 states) driven by two
constant unknowns of physical meaning:

* ``a`` (3,) [m/s²]: a force per unit mass in the **world** frame (wind drag, a mass error,
  lost thrust) — it enters the velocity rows;
* ``α`` (3,) [rad/s²]: a torque bias per unit inertia in the **body** frame (a weak rotor,
  an offset centre of mass) — rotated into the heading frame by the yaw, it enters the rate
  rows.

    x⁺ = A x + B u + G_a a + G_α R(ψ) α,    a⁺ = a,  α⁺ = α,   y = x + v,

with ``G_a``, ``G_α`` the zero-order-hold images of unit accelerations on the velocity and
rate rows (``Ts²/2`` on positions and angles, ``Ts`` on velocities and rates, plus the
tilt-to-velocity coupling) and ``R(ψ)`` the rotation of ``(α_x, α_y)`` by the heading. Because
``α`` is kept in the body frame, a weak rotor's bias stays constant while the vehicle turns
(a disturbance estimated in the heading frame would rotate and have to be re-learnt).

The filter is the time-varying Kalman filter of this model (its gain follows the heading).
Between samples the heading frame turns with the measured yaw; the prediction is rotated
with it, and with a motor lag so are the lagged (applied) torques, as torques: ``I R(Δψ) I⁻¹``
with ``I = diag(Ix, Iy)`` (:func:`~quadmpc.control.mpc.heading.heading_torques`), so that the
angular acceleration they give turns with the frame. Every rotation is one of
:mod:`~quadmpc.control.mpc.heading`'s, a rounding-level yaw or turn (``|sin| < 1e-12``) none.

**Known model error.** :func:`tilt_model_error` is what the hover model leaves out of the
thrust's direction (``g tan θ`` against ``g θ`` sideways at a steady tilt); passed to
:meth:`BiasObserver.update` as ``accel``, the prediction adds it, so the force estimate
is the real disturbance only (the offset-free MPC does this by default wherever its MPC
uses the tilt feed-forward).

**Arithmetic.** The update is the plain Kalman step, written with few array operations:
the prediction of the state and the disturbance is one product ``W v`` of a kept matrix
``W = [[A, G(ψ), B, G_a]; [0, I, 0]]`` (``B_cmd`` and ``B_act`` with the motor lag) and
``v = [x̂; a; α; u; accel]``, whose first 18 columns are the transition of the covariance;
the heading turn is one 12 × 12 product on ``W``'s rows; only the two columns of ``G(ψ)``
that depend on the heading are rewritten when it changes; the gate takes its square roots
only when an innovation exceeds its floor (below the floor no component can be gated); the
innovation covariance is solved with LAPACK's Cholesky ``posv`` (what
``scipy.linalg.solve(..., assume_a="pos")`` computes, without its checks). The estimates
are the step-by-step arithmetic's to rounding (1e-12 of their size, tested on recorded
flights).

**Innovation gating.** Each measured component whose innovation exceeds ``gate`` standard
deviations of its predicted spread (``√S_ii``) is left out of the update, so a single outlier
(a 100 m position glitch) moves neither the state nor the disturbance estimate. A component
rejected on ``max_rejected`` consecutive samples is taken as a lasting change: on the next
sample it is re-initialised from the measurement (its correlations cleared), the
disturbance estimate kept.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack

from quadmpc.control.mpc.heading import cos_sin, heading_torques, rate_rotation, state_rotation
from quadmpc.control.mpc.observer_model import (
    ND,
)
from quadmpc.control.mpc.observer_tuning import ObserverTuning
from quadmpc.vehicles.model import NX, TAUX, TAUY
from quadmpc.vehicles.model import P as ROLL_RATE
from quadmpc.vehicles.model import Q as PITCH_RATE

__all__ = ["BiasObserver"]

Array = NDArray[np.float64]

_POSV = lapack.dposv
_HALF = np.array(0.5)


class BiasObserver:
    """Time-varying Kalman filter for ``[x (12); a (3); α (3)]`` (see the module docstring).

    Parameters
    ----------
    A : array_like, shape (12, 12)
    B : array_like, shape (12, 4)
        The MPC's discrete hover model (deviation coordinates, heading frame).
    G_a, G_alpha : array_like, shape (12, 3)
        Disturbance columns (:func:`disturbance_columns`).
    tuning : ObserverTuning
        Noise levels, gate.
    heading : bool
        The states are in the heading frame (rotate ``α`` and the prediction with the yaw);
        False: the body frame of the yaw-0 model.
    lag : tuple, optional
        ``(B_act, B_cmd, a)`` of :func:`lagged_input_model` (with its ``A`` passed as
        ``A``): the inputs reach the vehicle through a first-order lag (motor lag), which
        the prediction then follows instead of reading it as a disturbance.
    ixy : float, optional
        The vehicle's ``Ix/Iy``, with which the lagged torques turn with the heading (see the
        module docstring). Default: the model's own, ``B[q, τy] / B[p, τx]`` (4 inputs;
        1 otherwise).

    Attributes
    ----------
    x_hat : ndarray (12,) or None
        State estimate (None before the first update).
    force : ndarray (3,)
        World-frame force estimate per unit mass [m/s²].
    torque : ndarray (3,)
        Body-frame torque-bias estimate per unit inertia [rad/s²].
    applied_input : ndarray (m,)
        The lagged (applied) input deviation the prediction assumes, heading frame at the
        last update's yaw (zeros without ``lag``).
    rejected : ndarray of int (12,)
        Consecutive samples each component has been gated out.
    counts : dict
        ``{"gated": components left out, "reinitialised": components re-initialised}``
        since the last reset.
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, G_a: ArrayLike, G_alpha: ArrayLike,
                 tuning: ObserverTuning, heading: bool = True,
                 lag: tuple[Array, Array, float] | None = None,
                 ixy: float | None = None) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        if self.A.shape != (NX, NX) or self.B.ndim != 2 or self.B.shape[0] != NX:
            raise ValueError(f"A must be (12, 12) and B (12, m), got {self.A.shape} and "
                             f"{self.B.shape}")
        self.G_a = np.asarray(G_a, dtype=float)
        self.G_alpha = np.asarray(G_alpha, dtype=float)
        if self.G_a.shape != (NX, 3) or self.G_alpha.shape != (NX, 3):
            raise ValueError("G_a and G_alpha must be (12, 3)")
        if not isinstance(tuning, ObserverTuning):
            raise TypeError(f"tuning must be an ObserverTuning, got {type(tuning).__name__}")
        self.tuning = tuning
        self.heading = bool(heading)
        self.m = self.B.shape[1]
        self.lag = lag
        if ixy is None:
            ixy = (float(self.B[PITCH_RATE, TAUY] / self.B[ROLL_RATE, TAUX])
                   if self.m == 4 and self.B[ROLL_RATE, TAUX] != 0.0 else 1.0)
        if not (isinstance(ixy, (int, float)) and math.isfinite(ixy) and ixy > 0):
            raise ValueError(f"ixy (Ix/Iy) must be a positive number, got {ixy!r}")
        self.ixy = float(ixy)
        self._Rv = tuning.measurement_std ** 2
        self._Qw = np.diag(np.concatenate([tuning.state_std, tuning.force_std,
                                           tuning.torque_std]) ** 2)
        self._P0 = np.diag(np.concatenate([self._Rv, tuning.force_prior ** 2,
                                           tuning.torque_prior ** 2]))
        self._Rv_diag = np.diag(self._Rv)
        self._lo = -np.concatenate([tuning.force_bound, tuning.torque_bound])
        self._hi = -self._lo
        self._floor = np.broadcast_to(np.asarray(tuning.gate_floor, float), (NX,)).copy()
        # the prediction in one product: z⁺ = [x⁺; a; α] = W v with v = [x; a; α; u; u_act;
        # accel] and W = [[A, G(ψ), B (B_cmd), (B_act), G_a]; [0, I, 0]], whose first 18
        # columns are the transition F of the covariance
        m = self.m
        n_in = m if lag is None else 2 * m
        W = np.zeros((NX + ND, NX + ND + n_in + 3))
        W[:NX, :NX] = self.A
        W[NX:, NX:NX + ND] = np.eye(ND)
        W[:NX, NX:NX + 3] = self.G_a
        W[:NX, NX + 5] = self.G_alpha[:, 2]
        W[:NX, NX + ND:NX + ND + m] = self.B if lag is None else lag[1]
        if lag is not None:
            W[:NX, NX + ND + m:NX + ND + 2 * m] = lag[0]
        W[:NX, -3:] = self.G_a
        self._W = W
        self._keep = 0.0 if lag is None else 1.0 - lag[2]
        self._Ga01 = self.G_alpha[:, :2].copy()
        self._G_cs: tuple[float, float] | None = None
        self._T = np.eye(NX)  # the heading turn: rows (φ, θ), (p, q) set when it turns
        self._Wt = W.copy()  # W turned (rows [:12] rewritten when the heading turns)
        self._v = np.zeros(W.shape[1])  # the prediction's input, written in place
        self._views()
        self._no_accel = np.zeros(3)
        self._G_psi = math.nan  # the heading of G(ψ) in W
        self._R = np.eye(2)  # R(ψ) of the last G(ψ)
        self.reset()

    _VIEWS = ("_W12", "_Wt12", "_F", "_Ft", "_Gview", "_vseg")

    def _views(self) -> None:
        """Views made once: the rows the heading turn rewrites, the transitions ``F``,
        ``G(ψ)`` and the segments of ``v = [x; a; α; u; (u_act;) accel]``."""
        W, Wt = self._W, self._Wt
        self._W12, self._Wt12 = W[:NX], Wt[:NX]
        self._F, self._Ft = W[:, :NX + ND], Wt[:, :NX + ND]
        self._Gview = W[:NX, NX:NX + ND]
        m = self.m
        ends = np.cumsum([NX, 3, 3, m] + ([m] if self.lag is not None else []) + [3]).tolist()
        self._vseg = [self._v[a:b] for a, b in zip([0, *ends[:-1]], ends, strict=True)]

    def __getstate__(self) -> dict[str, Any]:
        # a copy or a pickle would detach the views from their arrays: made again on load
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._views()

    def reset(self) -> None:
        """Forget everything; the next :meth:`update` initialises ``x̂`` from ``y``."""
        self.x_hat: Array | None = None
        self.force = np.zeros(3)
        self.torque = np.zeros(3)
        self.P = self._P0.copy()
        self.rejected = np.zeros(NX, dtype=int)
        self.counts = {"gated": 0, "reinitialised": 0}
        self._psi: float = 0.0
        self._u_act = np.zeros(self.m)
        self._rejecting = False  # some entry of ``rejected`` is non-zero

    @property
    def applied_input(self) -> Array:
        """See the class docstring (a copy)."""
        return self._u_act.copy()

    def _cs(self, psi: float) -> tuple[float, float]:
        """The heading rotation at ``psi`` (the identity without ``heading``)."""
        if not self.heading:
            return 1.0, 0.0
        return cos_sin(psi)

    def G(self, psi: float) -> Array:
        """(12, 6) disturbance matrix at heading ``psi`` [rad]: ``[G_a, G_α R(ψ)]``."""
        return self._G_at(psi).copy()

    def _G_at(self, psi: float) -> Array:
        """:meth:`G`, cached for the last heading (do not modify)."""
        c, s = self._cs(psi)
        if (c, s) != self._G_cs:
            R = rate_rotation(c, s, self._R)
            self._W[:NX, NX + 3:NX + 5] = self._Ga01.dot(R)  # G_α R(ψ)
            self._G_cs = (c, s)
        self._G_psi = psi
        return self._Gview

    def state_disturbance(self, psi: float) -> Array:
        """The estimate as the additive disturbance ``d`` (12,) of ``x⁺ = A x + B u + d`` at
        heading ``psi`` [rad] (heading-frame state units per sample)."""
        return self._G_at(psi).dot(np.concatenate([self.force, self.torque]))

    def update(self, y: ArrayLike, u_prev: ArrayLike, psi: float,
               accel: ArrayLike | None = None) -> Array:
        """Fuse measurement ``y`` (12,), taken at heading ``psi`` [rad], given the input
        deviation ``u_prev`` (m,) applied since the last one; returns ``x̂`` (12,).

        ``accel`` (3,) [m/s²], optional: a known world-frame acceleration over the last
        sample beyond what the hover model predicts (:func:`tilt_model_error`); the
        prediction adds it, so the force estimate reads only what is left.
        """
        ya = y if type(y) is np.ndarray and y.dtype == np.float64 and y.shape == (NX,) else \
            np.asarray(y, dtype=float).reshape(NX)
        if self.x_hat is None:
            self.x_hat = ya.copy()
            self._psi = float(psi)
            return self.x_hat.copy()
        tun = self.tuning
        if self._psi != self._G_psi:
            self._G_at(self._psi)  # G(ψ) of the last sample, in W
        up = (u_prev if type(u_prev) is np.ndarray and u_prev.dtype == np.float64
              and u_prev.shape == (self.m,) else np.asarray(u_prev, float).reshape(self.m))
        acc = self._no_accel if accel is None else np.asarray(accel, float).reshape(3)
        v, seg = self._v, self._vseg  # v = [x̂; a; α; u; (u_act;) accel], written in place
        seg[0][...] = self.x_hat
        seg[1][...] = self.force
        seg[2][...] = self.torque
        seg[3][...] = up
        seg[-1][...] = acc
        if self.lag is not None:
            u_act = self._u_act
            seg[4][...] = u_act
            self._u_act = self.lag[2] * u_act + self._keep * up
        c, s = self._cs(float(psi) - self._psi)
        W = self._W
        if s != 0.0 or c != 1.0:  # the heading frame turned with the yaw: rotate the rows
            state_rotation(c, s, self._T).dot(self._W12, out=self._Wt12)
            W, F = self._Wt, self._Ft
            if self.lag is not None and self.m == 4:  # the lagged torques turn as torques
                ua = self._u_act
                ua[TAUX], ua[TAUY] = heading_torques(float(ua[TAUX]), float(ua[TAUY]), c, s,
                                                     self.ixy)
        else:
            F = self._F
        z = W.dot(v)  # [x_pred; a; α]
        P = F.dot(self.P).dot(F.T)
        P += self._Qw
        e = ya - z[:NX]
        # a component is gated when |e| exceeds max(gate √S_ii, floor): none is when no |e|
        # exceeds its floor (the common case, tested without the square roots)
        if tun.max_rejected == 0 or not np.count_nonzero(np.abs(e) > self._floor):
            big = None
        else:
            S_diag = P.diagonal()[:NX] + self._Rv
            big = np.abs(e) > np.maximum(tun.gate * np.sqrt(S_diag), tun.gate_floor)
            if not big.any():
                big = None
        if big is None:  # fuse all 12
            if self._rejecting:
                self.rejected[:] = 0
                self._rejecting = False
            PH = P[:, :NX]
            S = P[:NX, :NX] + self._Rv_diag
        else:
            reinit = big & (self.rejected >= tun.max_rejected)
            gated = big & ~reinit
            self.rejected = np.where(gated, self.rejected + 1, 0)
            self._rejecting = bool(gated.any())
            self.counts["gated"] += int(gated.sum())
            self.counts["reinitialised"] += int(reinit.sum())
            if reinit.any():  # a lasting change: restart those components from y
                idx = np.flatnonzero(reinit)
                z[idx] = ya[idx]
                e[idx] = 0.0
                P[idx, :] = 0.0
                P[:, idx] = 0.0
                P[idx, idx] = self._Rv[idx]
            use = np.flatnonzero(~gated & ~reinit)
            if not use.size:
                return self._finish(z, P, psi)
            e = e[use]
            S = P[np.ix_(use, use)] + np.diag(self._Rv[use])
            PH = P[:, use]
        K = _pos_solve(S, PH.T).T
        z += K.dot(e)
        P -= K.dot(PH.T)
        P = P + P.T
        np.multiply(P, _HALF, out=P)  # (a 0-d array: cheaper than the float 0.5)
        return self._finish(z, P, psi)

    def _finish(self, z: Array, P: Array, psi: float) -> Array:
        """Store the update's results; returns a copy of ``x̂``."""
        self.P = P
        self.x_hat = z[:NX]
        dv = np.minimum(np.maximum(z[NX:], self._lo), self._hi)
        self.force = dv[:3]
        self.torque = dv[3:]
        self._psi = float(psi)
        return z[:NX].copy()


def _pos_solve(S: Array, B: Array) -> Array:
    """``S⁻¹ B`` for a symmetric positive-definite ``S`` (n, n) and ``B`` (n, k): LAPACK's
    Cholesky solve ``posv`` called directly (what ``scipy.linalg.solve(..., assume_a="pos")``
    computes, exactly, without its argument checks); ``scipy.linalg.solve`` when the
    factorisation fails, for its error."""
    _, x, info = _POSV(S, B)
    if info != 0:
        return np.asarray(scipy.linalg.solve(S, B, assume_a="pos"), dtype=float)
    return np.asarray(x, dtype=float)
