"""Offset-free MPC: a disturbance estimator in front of the linear MPC.

The standard offset-free construction (Muske & Badgwell 2002; Pannocchia & Rawlings 2003):
augment each prediction model with a constant disturbance,

    x⁺ = A x + B u + d,     d⁺ = d,     y = x + v,

estimate ``(x, d)`` with a steady-state Kalman filter on the augmented model, and hand the
estimate ``d̂`` to the MPC, where it enters both the **target selector** (the steady state
solves ``x_s = A x_s + B u_s + d̂``, ``C x_s = r``) and the **prediction** (``x_{k+1} = A x_k
+ B u_k + d̂``) through :meth:`DecoupledMPC.set_disturbance`. At a closed-loop steady state the
innovation is zero, so the model with ``d̂`` reproduces the plant exactly, and the target
selector puts the tracked output on the reference: constant disturbances (wind, a heavier
vehicle, a weak motor) are rejected with zero steady-state error.

The disturbance has the full state dimension (``B_d = I``, ``n_d = n``) for every subsystem,
the case in which offset-free tracking is guaranteed with a full-state measurement (the
augmented pair is detectable because ``C = I``). For the decoupled controller there are four
filters (x, y, z, yaw); for the coupled controller one 12-state filter.

Units: ``d`` is in subsystem-state units per sample (a constant acceleration ``a`` on ``vx``
shows up as ``d_vx ≈ a·Ts`` and ``d_x ≈ a·Ts²/2``).
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ...model import NU, NX, PSI, wrap_angle
from ...references import Reference
from ..base import StepInfo, check_step_args
from .coupled import CoupledMPC
from .decoupled import DecoupledMPC
from .result import MPCStepDetails

__all__ = ["DisturbanceObserver", "OffsetFreeMPC"]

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


class OffsetFreeMPC:
    """A :class:`DecoupledMPC` or :class:`CoupledMPC` with disturbance estimation.

    Each step: unwrap the measured yaw next to the previous estimate, update the observer(s)
    with the measurement and the previous move, set ``d̂`` on the MPC
    (:meth:`~quadmpc.control.mpc.DecoupledMPC.set_disturbance`), and solve the MPC from the
    filtered state ``x̂``. Follows the controller protocol.

    Parameters
    ----------
    mpc : DecoupledMPC or CoupledMPC
        The controller to make offset-free (any mode, terminal ingredient or solver).
    measurement_std, state_std, disturbance_std : float
        Observer tuning (see :class:`DisturbanceObserver`), the same for every subsystem.
        The defaults give a disturbance estimate that settles in about 1 s at Ts = 0.05 s.
    use_filtered_state : bool
        Give the MPC ``x̂`` (filtered) rather than the raw measurement.
    """

    def __init__(self, mpc: DecoupledMPC | CoupledMPC, measurement_std: float = 1e-2,
                 state_std: float = 1e-2, disturbance_std: float = 2e-3,
                 use_filtered_state: bool = True) -> None:
        if not isinstance(mpc, (DecoupledMPC, CoupledMPC)):
            raise ValueError(f"mpc must be a DecoupledMPC or CoupledMPC, got {type(mpc).__name__}")
        self.mpc = mpc
        self.dt = mpc.dt
        self.params = mpc.params
        self.use_filtered_state = bool(use_filtered_state)
        self._ubar = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        kw = {"measurement_std": measurement_std, "state_std": state_std,
              "disturbance_std": disturbance_std}
        self.observers: dict[str, DisturbanceObserver] = {}
        self._idx: dict[str, list[int]] = {}
        self._inp: dict[str, list[int]] = {}
        if isinstance(mpc, DecoupledMPC):
            for name, sub in mpc.subsystems.items():
                self.observers[name] = DisturbanceObserver(sub.system.A, sub.system.B, **kw)
                self._idx[name] = list(sub.state_indices)
                self._inp[name] = [sub.input_index]
        else:
            self.observers["full"] = DisturbanceObserver(mpc.system.A, mpc.system.B, **kw)
            self._idx["full"] = list(range(NX))
            self._inp["full"] = list(range(NU))
        self._du_prev = np.zeros(NU)
        self._psi_prev: float | None = None
        self._info = StepInfo()

    def _selector(self, name: str) -> Any:
        if isinstance(self.mpc, DecoupledMPC):
            return self.mpc.mpcs[name].selector
        return self.mpc.selector

    # ------------------------------------------------------------------ protocol
    @property
    def mode(self) -> str:
        """The wrapped MPC's target mode."""
        return self.mpc.mode

    @property
    def info(self) -> StepInfo:
        """Info of the last step; ``details.disturbance`` holds ``d̂`` per subsystem."""
        return self._info

    @property
    def disturbance_estimate(self) -> dict[str, Array]:
        """Current ``d̂`` per subsystem (``{"full": (12,)}`` for the coupled MPC)."""
        return {name: obs.d_hat.copy() for name, obs in self.observers.items()}

    def reset(self) -> None:
        """Clear the MPC's plans, the observers and the disturbance estimate."""
        for obs in self.observers.values():
            obs.reset()
        self.mpc.set_disturbance(None)
        self.mpc.reset()
        self._du_prev = np.zeros(NU)
        self._psi_prev = None
        self._info = StepInfo()

    def step(self, t: float, x: Array, reference: Reference) -> Array:
        """Absolute input ``u = [ft, τx, τy, τz]`` (4,) for the measured state ``x`` (12,)."""
        t0 = time.perf_counter()
        xa = check_step_args(t, x).copy()
        # keep yaw continuous for the filter (the MPC wraps it against the reference)
        if self._psi_prev is not None:
            xa[PSI] = self._psi_prev + float(wrap_angle(xa[PSI] - self._psi_prev))
        # the observers run in the MPC's heading frame (tilts, rates and torques rotated by
        # the measured yaw; the identity when the MPC's heading_frame is off or ψ = 0)
        psi_m = float(xa[PSI])
        xa = self.mpc.frame.to_frame(xa, psi_m)
        x_hat = xa.copy()
        d_hat: dict[str, Array] = {}
        for name, obs in self.observers.items():
            idx = self._idx[name]
            xh, dh = obs.update(xa[idx], self._du_prev[self._inp[name]])
            x_hat[idx] = xh
            d_hat[name] = dh
        if not (np.all(np.isfinite(x_hat)) and all(np.all(np.isfinite(v))
                                                   for v in d_hat.values())):
            # never hand a non-finite estimate on: restart the observers from this sample
            for obs in self.observers.values():
                obs.reset()
            x_hat = xa.copy()
            d_hat = {name: np.zeros(obs.n) for name, obs in self.observers.items()}
            for name, obs in self.observers.items():
                obs.update(xa[self._idx[name]], self._du_prev[self._inp[name]])
        self._psi_prev = float(x_hat[PSI])
        # the MPC gets the largest fraction of d̂ that still has a steady state inside the
        # boxes (a transient can push d̂ beyond what the inputs can compensate)
        d_used: dict[str, Array] = {}
        scale: dict[str, float] = {}
        for name, dh in d_hat.items():
            d_used[name], scale[name] = _admissible(self._selector(name), dh)
        if isinstance(self.mpc, DecoupledMPC):
            self.mpc.set_disturbance(dict(d_used))
        else:
            self.mpc.set_disturbance(d_used["full"])
        x_in = x_hat if self.use_filtered_state else xa
        # back to the body with the measured yaw's rotation; the MPC rotates by x_in[ψ]
        x_in = self.mpc.frame.from_frame(x_in, psi_m)
        u = self.mpc.step(t, x_in, reference)
        # the move the observers see next step, in the frame the MPC solved in
        self._du_prev = self.mpc.frame.input_to_frame(np.asarray(u, float) - self._ubar,
                                                        float(x_in[PSI]))
        base = self.mpc.info
        det = base.details if isinstance(base.details, MPCStepDetails) else MPCStepDetails({})
        det = dataclasses.replace(det, disturbance={k: v.tolist() for k, v in d_hat.items()},
                                  disturbance_scale=scale)
        self._info = dataclasses.replace(base, step_time_s=time.perf_counter() - t0,
                                         details=det)
        return u


_SCALES = (1.0, 0.5, 0.25, 0.1)


def _admissible(selector: Any, d: Array) -> tuple[Array, float]:
    """``(s d, s)`` for the largest ``s`` in ``_SCALES`` for which the target selector finds a
    steady state inside its boxes (``(0, 0.0)`` if none)."""
    r0 = np.zeros(selector.p)
    for s in _SCALES:
        try:
            selector.select(r0, s * d)
        except ValueError:
            continue
        return s * d, s
    return np.zeros_like(d), 0.0


def from_options(mpc: DecoupledMPC | CoupledMPC, options: Any | None = None) -> OffsetFreeMPC:
    """Wrap ``mpc``, reading the optional observer keys of a ``[controller.mpc]`` Section.

    Keys: ``observer_measurement_std`` (1e-2), ``observer_state_std`` (1e-2),
    ``observer_disturbance_std`` (2e-3) — all > 0.
    """
    if options is None:
        return OffsetFreeMPC(mpc)
    kw = {}
    for key, default in (("measurement_std", 1e-2), ("state_std", 1e-2),
                         ("disturbance_std", 2e-3)):
        v = options.number(f"observer_{key}", default, positive=True, max=1e3)
        if not math.isfinite(v):  # pragma: no cover - Section checks finiteness
            raise ValueError(f"observer_{key} must be finite")
        kw[key] = v
    return OffsetFreeMPC(mpc, **kw)
