"""Optimal target selection (paper eqs 28–33) and the reference-preview targets.

Steady-state selector (paper mode)
----------------------------------
For a discrete system ``x⁺ = A x + B u + d`` (``d`` a constant additive disturbance, zero in
the paper) with tracked output ``y = C x + D u``, the target ``(x_ref, u_ref)`` solves::

    min  u_refᵀ u_ref                                     (eq. 32)
    s.t. x_ref = A x_ref + B u_ref + d                     (eq. 30)
         r     = C x_ref + D u_ref                         (eq. 31)
         x_ref ∈ X,  u_ref ∈ U                             (eqs 28, 29)

The equality-constrained part has a closed-form solution (a fixed linear map of ``(d, r)``
computed once); if that point violates the boxes, ``r`` is unreachable and the selector
solves eq. 33 instead — the closest reachable output::

    min  ‖r − C x_ref − D u_ref‖² (+ 1e-8 ‖(x, u)‖² for uniqueness)
    s.t. x_ref = A x_ref + B u_ref + d,  x_ref ∈ X,  u_ref ∈ U

and :attr:`Target.unreachable` is set.

Preview targets (preview mode)
------------------------------
:class:`FlatTargets` turns a reference sampled over the horizon into a state/input target per
stage using the hover linearization's flat outputs (position, velocity, tilt from acceleration,
body rate and torque by finite differences along the horizon), so a moving reference is tracked
without the constant-target lag (design erratum 7). Targets outside the boxes are projected
(clipped) onto them and flagged unreachable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.argcheck import all_finite
from quadmpc.constraints import Box
from quadmpc.vehicles.model import NU, NX, PHI, PSI, THETA, VX, VZ, P, Q, R, X, Z
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["FlatTargets", "Target", "TargetSelector"]

Array = NDArray[np.float64]


@dataclass
class Target:
    """A selected target.

    Attributes
    ----------
    x : ndarray, shape (n,)
        Steady state ``x_ref``.
    u : ndarray, shape (m,)
        Steady input ``u_ref`` (deviation form).
    unreachable : bool
        True if ``r`` could not be met inside the constraints and eq. 33 was used.
    output_error : float
        ``‖r − C x_ref − D u_ref‖`` (0 when reachable).
    """

    x: Array
    u: Array
    unreachable: bool
    output_error: float


class TargetSelector:
    """Steady-state target selector for one linear system (eqs 28–33).

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m)
        Discrete model and tracked output.
    state_box : Box, dim n, optional
    input_box : Box, dim m, optional
        Constraints on the target (deviation coordinates); ``None`` = unconstrained.
    tol : float
        Tolerance of the box check.
    """

    def __init__(self, A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike,
                 state_box: Box | None = None, input_box: Box | None = None,
                 tol: float = 1e-9) -> None:
        A = np.asarray(A, float)
        B = np.asarray(B, float)
        C = np.atleast_2d(np.asarray(C, float))
        D = np.atleast_2d(np.asarray(D, float))
        n, m = B.shape
        p = C.shape[0]
        if A.shape != (n, n):
            raise ValueError(f"A has shape {A.shape} but should be ({n}, {n})")
        if C.shape != (p, n) or D.shape != (p, m):
            raise ValueError(f"C, D have shapes {C.shape}, {D.shape}; "
                             f"expected ({p}, {n}), ({p}, {m})")
        self.n, self.m, self.p = n, m, p
        self.C, self.D = C, D
        self.tol = float(tol)
        inf = np.inf
        self.x_lo = np.full(n, -inf) if state_box is None else state_box.lower.copy()
        self.x_hi = np.full(n, inf) if state_box is None else state_box.upper.copy()
        self.u_lo = np.full(m, -inf) if input_box is None else input_box.lower.copy()
        self.u_hi = np.full(m, inf) if input_box is None else input_box.upper.copy()
        if self.x_lo.size != n or self.u_lo.size != m:
            raise ValueError(f"target boxes must have dimensions {n} (state) and {m} (input)")
        # equality constraints E z = [-d; r], z = (x, u)
        E = np.block([[A - np.eye(n), B], [C, D]])
        self._E = E
        Ep = np.linalg.pinv(E)
        Nsp = _null_space(E)
        S = np.hstack([np.zeros((m, n)), np.eye(m)])
        if Nsp.shape[1]:
            SN = S @ Nsp
            corr = np.eye(n + m) - Nsp @ np.linalg.pinv(SN) @ S
            # any residual freedom that u'u does not fix: take the least-norm one
            Nrest = Nsp @ _null_space(SN)
            corr = corr - Nrest @ Nrest.T @ corr
        else:
            corr = np.eye(n + m)
        self._map = corr @ Ep  # (n+m, n+p): [-d; r] -> z
        self._exact = bool(np.allclose(E @ self._map, np.eye(n + p), atol=1e-9))
        # eq. 33 fallback QP: variables z, equality rows (A - I) x + B u = -d
        G = np.hstack([C, D])
        self._G = G
        H = G.T @ G + 1e-8 * np.eye(n + m)
        Aeq = np.hstack([A - np.eye(n), B])
        lo = np.concatenate([self.x_lo, self.u_lo, np.zeros(n)])
        hi = np.concatenate([self.x_hi, self.u_hi, np.zeros(n)])
        self._nz = n + m
        self._qp_setup = (H, Aeq, lo, hi)
        self._rhs = np.zeros(n + p)
        tol_ = self.tol  # the box check of select(), on z = (x, u) at once
        self._z_lo = np.concatenate([self.x_lo - tol_, self.u_lo - tol_])
        self._z_hi = np.concatenate([self.x_hi + tol_, self.u_hi + tol_])

    @property
    def exact(self) -> bool:
        """True if the equality constraints are always solvable (the linear map is exact)."""
        return self._exact

    @property
    def selection_map(self) -> Array:
        """The linear map ``[−d; r] (n + p,) → [x_ref; u_ref] (n + m,)`` of the reachable
        case, shape (n + m, n + p) (do not modify)."""
        return self._map

    def _solve_qp(self, r: Array, d: Array) -> Array:
        import daqp

        H, Aeq, lo, hi = self._qp_setup
        lo = lo.copy()
        hi = hi.copy()
        lo[self._nz:] = -d
        hi[self._nz:] = -d
        f = -self._G.T @ r
        sense = np.zeros(lo.size, dtype=np.int32)
        sense[self._nz:] = 5  # equality
        z, _, flag, _ = daqp.solve(H, f, Aeq, hi, lo, sense)
        z = np.asarray(z, float)
        if flag <= 0 or not np.all(np.isfinite(z)):
            raise ValueError(
                "the target selector found no steady state inside the constraints "
                f"(daqp exit flag {flag}); is the disturbance too large for the input box?"
            )
        return z

    def select(self, r: ArrayLike, d: ArrayLike | None = None) -> Target:
        """Target for reference output ``r`` (p,) and disturbance ``d`` (n,) (default 0).

        Returns
        -------
        Target
        """
        n, p = self.n, self.p
        if type(r) is np.ndarray and r.dtype == np.float64:  # no conversion needed
            ra = r.reshape(-1)
        else:
            ra = np.asarray(r, float).reshape(-1)
        if ra.size != p:
            raise ValueError(f"reference r has {ra.size} entries but should have {p}")
        if not all_finite(ra):
            raise ValueError(f"reference r is not finite: {ra}")
        rhs = self._rhs
        if d is None:
            rhs[:n] = 0.0
        else:
            da = (d.reshape(-1) if type(d) is np.ndarray and d.dtype == np.float64
                  else np.asarray(d, float).reshape(-1))
            if da.size != n or not all_finite(da):
                raise ValueError(f"disturbance d must be {n} finite numbers, got {d!r}")
            np.negative(da, out=rhs[:n])
        rhs[n:] = ra
        z = self._map.dot(rhs)
        nz = z.size
        ok = (self._exact and np.count_nonzero(np.greater_equal(z, self._z_lo)) == nz
              and np.count_nonzero(np.less_equal(z, self._z_hi)) == nz)
        if ok:  # z is a fresh array: its slices need no copies
            return Target(z[:n], z[n:], False, 0.0)
        z = self._solve_qp(ra, -rhs[:n])
        err = float(np.linalg.norm(ra - self._G @ z))
        return Target(z[:n].copy(), z[n:].copy(), err > 1e-6, err)


def _null_space(M: Array, rtol: float = 1e-10) -> Array:
    _, s, vh = np.linalg.svd(M)
    rank = int(np.sum(s > rtol * max(1.0, s.max() if s.size else 0.0)))
    return vh[rank:].T.conj()


class FlatTargets:
    """Full-state and deviation-input targets per stage from a sampled reference.

    Hover-linearization flat outputs (NED): ``θ = −a_x/g``, ``φ = a_y/g``, body rates ``q = θ̇``,
    ``p = φ̇`` by finite differences of the tilt along the samples (second-order, as
    :func:`numpy.gradient`), torques ``τy = Iy q̇``, ``τx = Ix ṗ``, ``τz = Iz ṙ`` likewise,
    thrust deviation ``δft = −m a_z``, yaw rate from the reference. With linear drag
    ``params.drag = (kx, ky, kz)`` the tilt and thrust also balance it: ``θ = −(a_x + kx v_x /
    m)/g``, ``φ = (a_y + ky v_y / m)/g``, ``δft = −m a_z − kz v_z`` (rates and torques alike).

    Every target is linear in the samples ``S = [pos, vel, acc, yaw, yaw_rate]`` (K, 11):
    ``[xs, us] = S W₀ + (D S) W₁ + (D² S) W₂`` with the difference matrix ``D`` (K, K) and
    fixed selection/scale matrices ``W`` (11, 16), all built once; a call is two matrix
    products.

    Parameters
    ----------
    params : QuadrotorParams
    dt : float
        Sample spacing [s].
    samples : int
        Number of samples ``K`` (horizon + 1), ≥ 1.
    """

    def __init__(self, params: QuadrotorParams, dt: float, samples: int) -> None:
        if samples < 1:
            raise ValueError(f"samples must be >= 1, got {samples}")
        self.params = params
        K = self.K = int(samples)
        Dm: Array = (np.asarray(np.gradient(np.eye(K), dt, axis=0), float) if K >= 2
                     else np.zeros((1, 1)))
        self.Dm = Dm
        self._D12 = np.vstack([Dm, Dm @ Dm])  # (2K, K)
        g = params.g
        W = np.zeros((3, 11, NX + NU))  # [S, D S, D² S] -> [xs (12), us (4)]
        for i, col in enumerate((X, X + 1, Z)):
            W[0, i, col] = 1.0
        for i, col in enumerate((VX, VX + 1, VZ)):
            W[0, 3 + i, col] = 1.0
        W[0, 6, THETA], W[0, 7, PHI] = -1.0 / g, 1.0 / g
        W[0, 9, PSI], W[0, 10, R] = 1.0, 1.0
        W[0, 8, NX + 0] = -params.m
        W[1, 6, Q], W[1, 7, P] = -1.0 / g, 1.0 / g
        W[1, 10, NX + 3] = params.Iz
        W[2, 7, NX + 1] = params.Ix / g
        W[2, 6, NX + 2] = -params.Iy / g
        kx, ky, kz = params.drag  # linear drag: the tilt and thrust that balance it too
        if kx or ky or kz:
            m = params.m
            W[0, 3, THETA], W[0, 4, PHI] = -kx / (m * g), ky / (m * g)
            W[0, 6, Q], W[0, 7, P] = -kx / (m * g), ky / (m * g)
            W[1, 6, NX + 2] += -params.Iy * kx / (m * g)
            W[1, 7, NX + 1] += params.Ix * ky / (m * g)
            W[0, 5, NX + 0] = -kz
        self._W = W.reshape(33, NX + NU)
        self._S = np.zeros((K, 33))
        self._S3 = self._S.reshape(K, 3, 11).transpose(1, 0, 2)  # [S, D S, D² S] view
        self._s11 = self._S[:, :11]

    def packed(self, pos: Array, vel: Array, acc: Array, yaw: Array, yaw_rate: Array
               ) -> Array:
        """Targets as one new array (K, 16): columns 0–11 the state target, 12–15 the
        deviation input target of each sample (arguments as :meth:`__call__`).

        Raises
        ------
        ValueError
            If a sample is not finite.
        """
        S = self._S
        S[:, 0:3] = pos
        S[:, 3:6] = vel
        S[:, 6:9] = acc
        S[:, 9] = yaw
        S[:, 10] = yaw_rate
        return self.packed_samples()

    @property
    def samples(self) -> Array:
        """The (K, 11) sample buffer ``[pos, vel, acc, yaw, yaw_rate]`` that
        :meth:`packed_samples` reads (a view; fill it in place)."""
        return self._s11

    def packed_samples(self) -> Array:
        """:meth:`packed` of the samples already in :attr:`samples`: a new (K, 16) array.

        Raises
        ------
        ValueError
            If a sample is not finite.
        """
        S = self._S
        K = self.K
        s11 = self._s11
        if not all_finite(s11):
            raise ValueError("the reference samples are not finite (NaN or inf)")
        self._S3[1:] = (self._D12 @ s11).reshape(2, K, 11)
        out: Array = S @ self._W
        return out

    def __call__(self, pos: Array, vel: Array, acc: Array, yaw: Array,
                 yaw_rate: Array) -> tuple[Array, Array]:
        """Targets for samples at ``t + k dt``, ``k = 0..K−1``.

        Parameters
        ----------
        pos, vel, acc : ndarray, shape (K, 3)
            Position [m], velocity [m/s], acceleration [m/s²] (NED).
        yaw, yaw_rate : ndarray, shape (K,)
            [rad], [rad/s].

        Returns
        -------
        xs : ndarray, shape (K, 12)
            State target per stage.
        us : ndarray, shape (K, 4)
            Deviation input target ``[δft, τx, τy, τz]`` per stage.
        """
        out = self.packed(pos, vel, acc, yaw, yaw_rate)
        return out[:, :NX].copy(), out[:, NX:].copy()
