"""The earlier offset-free observer: one steady-state Kalman filter per subsystem with a
full-state disturbance (``B_d = I``), kept as ``OffsetFreeMPC(..., observer="legacy")``.

Units: ``d`` is in subsystem-state units per sample (a constant acceleration ``a`` on ``vx``
shows up as ``d_vx ≈ a·Ts`` and ``d_x ≈ a·Ts²/2``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

__all__ = ["DisturbanceObserver"]

Array = NDArray[np.float64]


def _std(v: ArrayLike, n: int, name: str) -> Array:
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ValueError(f"{name} must be a positive number or {n} positive numbers, got {v!r}")
    return a


class DisturbanceObserver:
    """Steady-state Kalman filter for ``x⁺ = A x + B u + d``, ``d⁺ = d``, ``y = x + v``.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
        Discrete prediction model (deviation coordinates).
    measurement_std : float or (n,)
        Standard deviation of the measurement noise ``v`` [state units].
    state_std : float or (n,)
        Standard deviation of the process noise on ``x`` per step.
    disturbance_std : float or (n,)
        Standard deviation of the random-walk increment of ``d`` per step; its ratio to
        ``measurement_std`` sets how fast ``d̂`` follows a change (larger: faster, noisier).

    Attributes
    ----------
    L : ndarray, shape (2n, n)
        Kalman gain of the augmented state ``[x; d]`` (correction ``+ L (y − ŷ⁻)``).
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, measurement_std: ArrayLike = 1e-2,
                 state_std: ArrayLike = 1e-2, disturbance_std: ArrayLike = 2e-3) -> None:
        Am = np.atleast_2d(np.asarray(A, dtype=float))
        Bm = np.asarray(B, dtype=float)
        n = Am.shape[0]
        if Am.shape != (n, n) or not np.all(np.isfinite(Am)):
            raise ValueError(f"A has shape {Am.shape} but should be a finite (n, n) matrix")
        if Bm.ndim == 1:
            Bm = Bm[:, None]
        if Bm.shape[0] != n or not np.all(np.isfinite(Bm)):
            raise ValueError(f"B has shape {Bm.shape} but should be a finite ({n}, m) matrix")
        self.A, self.B, self.n, self.m = Am, Bm, n, Bm.shape[1]
        sv = _std(measurement_std, n, "measurement_std")
        sx = _std(state_std, n, "state_std")
        sd = _std(disturbance_std, n, "disturbance_std")
        I, Z = np.eye(n), np.zeros((n, n))
        self.A_aug = np.block([[Am, I], [Z, I]])
        self.C_aug = np.hstack([I, Z])
        Qw = np.diag(np.concatenate([sx**2, sd**2]))
        Rv = np.diag(sv**2)
        # prior covariance of the filter: DARE of the dual problem
        P = scipy.linalg.solve_discrete_are(self.A_aug.T, self.C_aug.T, Qw, Rv)
        S = self.C_aug @ P @ self.C_aug.T + Rv
        self.L: Array = np.linalg.solve(S, self.C_aug @ P).T
        err = (np.eye(2 * n) - self.L @ self.C_aug) @ self.A_aug
        rho = float(np.max(np.abs(np.linalg.eigvals(err))))
        if not rho < 1.0:  # pragma: no cover - the augmented pair is detectable
            raise ValueError(f"disturbance observer is not stable (spectral radius {rho:.4g})")
        self.spectral_radius = rho
        self.reset()

    def reset(self, d0: ArrayLike | None = None) -> None:
        """Forget the estimate; the next :meth:`update` initialises ``x̂`` from ``y``."""
        self.x_hat: Array | None = None
        self.d_hat: Array = np.zeros(self.n) if d0 is None else np.asarray(d0, float).copy()

    def predict_measurement(self, u_prev: ArrayLike) -> Array | None:
        """``ŷ⁻ = A x̂ + B u_prev + d̂`` (None before the first update)."""
        if self.x_hat is None:
            return None
        return self.A @ self.x_hat + self.B @ np.asarray(u_prev, float).reshape(self.m) \
            + self.d_hat

    def update(self, y: ArrayLike, u_prev: ArrayLike) -> tuple[Array, Array]:
        """Fuse measurement ``y`` (n,) given the input ``u_prev`` (m,) applied since the last one.

        Returns
        -------
        x_hat : ndarray, shape (n,)
        d_hat : ndarray, shape (n,)
        """
        ya = np.asarray(y, dtype=float).reshape(self.n)
        pred = self.predict_measurement(u_prev)
        if pred is None:
            self.x_hat = ya.copy()
            return self.x_hat.copy(), self.d_hat.copy()
        innov = ya - pred
        corr = self.L @ innov
        self.x_hat = pred + corr[: self.n]
        self.d_hat = self.d_hat + corr[self.n:]
        return self.x_hat.copy(), self.d_hat.copy()
