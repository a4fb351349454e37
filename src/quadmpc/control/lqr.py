"""Discrete LQR from a validated DARE, on the four subsystems or the full 12-state model.

Sign convention (used throughout quadmpc): the gain ``K`` acts as ``u = K x``, so the closed
loop is ``A_K = A + B K`` and ``K = −(R + BᵀPB)⁻¹ BᵀPA``.

States and references are in the paper's NED frame (z down), SI units; the controller
returns the absolute input ``[ft, τx, τy, τz]`` [N, N·m]. Gains are designed at zero yaw and
applied to heading-frame errors, which is exact for the hover linearization at any yaw.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from quadmpc.argcheck import check_reference
from quadmpc.constraints import TABLE_I_INPUT, Box
from quadmpc.control.base import StepInfo, check_reference_range, check_step_args
from quadmpc.defaults import DT, check_dt, check_params
from quadmpc.linear.hover import linearize, subsystems
from quadmpc.linear.lti import LinearSystem, check_ab, discretize
from quadmpc.references.sample import Reference
from quadmpc.vehicles.model import NX, PHI, POS, PSI, THETA, VEL, VX, VY, X, Y, wrap_angle
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["LQRController", "dlqr", "heading_frame_error", "reference_state",
           "validate_weights"]

Array = NDArray[np.float64]


def _as_matrix(M: ArrayLike, name: str, n: int) -> Array:
    a = np.asarray(M, dtype=float)
    if a.ndim == 0:
        a = a * np.eye(n)
    elif a.ndim == 1:
        if a.size != n:
            raise ValueError(f"{name} has {a.size} diagonal entries but should have {n}")
        a = np.diag(a)
    if a.shape != (n, n):
        raise ValueError(f"{name} has shape {a.shape} but should be ({n}, {n})")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return a


def validate_weights(Q: ArrayLike, R: ArrayLike, n: int, m: int) -> tuple[Array, Array]:
    """Check and normalize LQR/MPC weights.

    Parameters
    ----------
    Q : array_like
        State weight: scalar (times identity), diagonal (n,), or matrix (n, n); symmetric
        positive semidefinite.
    R : array_like
        Input weight: scalar, diagonal (m,) or (m, m); symmetric positive definite.
    n, m : int
        State and input dimensions.

    Returns
    -------
    Q : ndarray, shape (n, n)
    R : ndarray, shape (m, m)

    Raises
    ------
    ValueError
        One message per violated condition (shape, finiteness, symmetry, definiteness).
    """
    Qm = _as_matrix(Q, "Q", n)
    Rm = _as_matrix(R, "R", m)
    for name, M in (("Q", Qm), ("R", Rm)):
        if not np.allclose(M, M.T, atol=1e-12 * max(1.0, np.abs(M).max())):
            raise ValueError(f"{name} must be symmetric")
    q_min = float(np.linalg.eigvalsh(Qm).min())
    if q_min < -1e-12 * max(1.0, np.abs(Qm).max()):
        raise ValueError(f"Q must be positive semidefinite (smallest eigenvalue {q_min:.3g})")
    r_min = float(np.linalg.eigvalsh(Rm).min())
    if r_min <= 0:
        raise ValueError(f"R must be positive definite (smallest eigenvalue {r_min:.3g})")
    return Qm, Rm


def _check_stabilizable(A: Array, B: Array) -> None:
    n = A.shape[0]
    for lam in np.linalg.eigvals(A):
        if abs(lam) >= 1.0 - 1e-12:
            rank = np.linalg.matrix_rank(np.hstack([A - lam * np.eye(n), B]), tol=1e-9)
            if rank < n:
                raise ValueError(
                    f"(A, B) is not stabilizable: mode λ = {lam:.6g} (|λ| ≥ 1) is uncontrollable"
                )


def dlqr(A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike) -> tuple[Array, Array]:
    """Discrete LQR gain and DARE solution after validation.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    Q : array_like
        PSD state weight (see :func:`validate_weights`).
    R : array_like
        PD input weight.

    Returns
    -------
    K : ndarray, shape (m, n)
        Gain with ``u = K x`` (negative feedback built in).
    P : ndarray, shape (n, n)
        Solution of ``P = AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA + Q`` (eq. 22).

    Raises
    ------
    ValueError
        Wrong shapes, bad weights, or an unstabilizable pair.
    """
    A, B = check_ab(A, B)
    n = A.shape[0]
    Qm, Rm = validate_weights(Q, R, n, B.shape[1])
    _check_stabilizable(A, B)
    try:
        P = scipy.linalg.solve_discrete_are(A, B, Qm, Rm)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"the DARE has no stabilizing solution for these weights: {exc}") from exc
    if not np.all(np.isfinite(P)):
        raise ValueError("the DARE solver returned a non-finite solution for these weights")
    P = 0.5 * (P + P.T)
    K = -np.linalg.solve(Rm + B.T @ P @ B, B.T @ P @ A)
    rho = float(np.max(np.abs(np.linalg.eigvals(A + B @ K))))
    if rho >= 1.0:
        raise ValueError(
            f"the DARE solution does not stabilize (A, B): spectral radius of A + B K is "
            f"{rho:.6g} >= 1 (Q leaves a mode on the unit circle unobserved; increase Q)"
        )
    return K, P


def reference_state(sample_pos: Array, sample_vel: Array, sample_acc: Array,
                    yaw: float, g: float) -> Array:
    """Full-state target (12,) consistent with a reference sample at hover linearization.

    Position [m] and velocity [m/s] (NED) and yaw [rad] from the reference, and the
    roll/pitch [rad] that produce the reference's horizontal acceleration [m/s²] in the
    hover linearization at that yaw ψ: ``v̇x = −g (φ sin ψ + θ cos ψ)``,
    ``v̇y = −g (θ sin ψ − φ cos ψ)`` (for ψ = 0: ``θ = −ax/g``, ``φ = ay/g``).
    """
    xr = np.zeros(NX)
    xr[POS] = sample_pos
    xr[VEL] = sample_vel
    xr[PSI] = yaw
    c, s = np.cos(yaw), np.sin(yaw)
    # acceleration expressed in the yaw-aligned (heading) frame
    a_fwd = c * sample_acc[0] + s * sample_acc[1]
    a_right = -s * sample_acc[0] + c * sample_acc[1]
    xr[THETA] = -a_fwd / g
    xr[PHI] = a_right / g
    return xr


def heading_frame_error(e: Array, yaw: float) -> Array:
    """Rotate the horizontal position and velocity parts of a state error into the heading frame.

    The hover linearization at yaw ψ equals the one at ψ = 0 once the horizontal position
    and velocity are expressed in the frame rotated by ψ about z (see ``docs/model.md``), so
    gains designed at ψ = 0 apply at any yaw to ``Rz(−ψ)``-rotated errors.

    Parameters
    ----------
    e : ndarray, shape (12,)
        State error (NED).
    yaw : float
        Heading ψ [rad].

    Returns
    -------
    ndarray, shape (12,)
        A copy with ``(x, y)`` and ``(vx, vy)`` rotated by ``−ψ``.
    """
    out = np.array(e, dtype=float)
    c, s = np.cos(yaw), np.sin(yaw)
    for i, j in ((X, Y), (VX, VY)):
        a, b = out[i], out[j]
        out[i] = c * a + s * b
        out[j] = -s * a + c * b
    return out


def _pick(W: ArrayLike | dict[str, ArrayLike], name: str, label: str) -> ArrayLike:
    if not isinstance(W, dict):
        return W
    unknown = sorted(set(W) - {"x", "y", "z", "yaw"})
    if unknown:
        raise ValueError(f"{label} has unknown subsystem key(s) {unknown}; "
                         "expected 'x', 'y', 'z', 'yaw'")
    if name not in W:
        raise ValueError(f"{label} has no weight for subsystem {name!r}")
    return W[name]


class LQRController:
    """Saturated discrete LQR tracking a reference around hover.

    ``u = ū + u_ff + K (x − x_ref)``, clipped to ``input_box`` (deviation form). The yaw
    error is wrapped to (−π, π]. ``x_ref`` takes position, velocity and yaw from the
    reference and the roll/pitch matching its acceleration (see :func:`reference_state`);
    ``u_ff`` is zero (the hover linearization has no input feed-forward for translation).

    Parameters
    ----------
    params : QuadrotorParams, optional
    dt : float
        Sample time [s].
    Q, R : array_like
        Weights: for ``structure="decoupled"`` a scalar (applied to every subsystem) or a
        dict ``{"x": Q_x, ...}``; for ``"full"`` a scalar, (12,) or (12, 12) / scalar, (4,)
        or (4, 4).
    structure : {"decoupled", "full"}
        Four subsystem LQRs (block-diagonal gain) or one 12-state LQR.
    input_box : Box, optional
        Saturation on ``[δft, τx, τy, τz]``; default Table I; ``None`` disables clipping.
    """

    def __init__(
        self,
        params: QuadrotorParams | None = None,
        dt: float = DT,
        Q: ArrayLike | dict[str, ArrayLike] = 1.0,
        R: ArrayLike | dict[str, ArrayLike] = 1.0,
        structure: Literal["decoupled", "full"] = "decoupled",
        input_box: Box | None = TABLE_I_INPUT,
    ) -> None:
        self.params = check_params(params)
        self.dt = check_dt(dt)
        if input_box is not None and not isinstance(input_box, Box):
            raise TypeError(f"input_box must be a Box or None, got {type(input_box).__name__}")
        self.structure = structure
        self.input_box = input_box
        if structure == "full":
            if isinstance(Q, dict) or isinstance(R, dict):
                raise ValueError("structure='full' takes matrix weights, not per-subsystem dicts")
            sysd: LinearSystem = discretize(linearize(self.params), self.dt)
            self.K, self.P = dlqr(sysd.A, sysd.B, Q, R)
        elif structure == "decoupled":
            subs = subsystems(self.params, self.dt)
            K = np.zeros((4, NX))
            for name, sub in subs.items():
                q = _pick(Q, name, "Q")
                r = _pick(R, name, "R")
                try:
                    Ks, _ = dlqr(sub.system.A, sub.system.B, q, r)
                except ValueError as exc:
                    raise ValueError(f"subsystem {name!r}: {exc}") from exc
                K[sub.input_index, list(sub.state_indices)] = Ks[0]
            self.K = K
        else:
            raise ValueError(f"structure must be 'decoupled' or 'full', got {structure!r}")
        self._ubar = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        self._info = StepInfo()

    def reset(self) -> None:
        """No internal state to clear (stateless law)."""
        self._info = StepInfo()

    @property
    def info(self) -> StepInfo:
        """Info of the last step."""
        return self._info

    def step(self, t: float, x: Array, reference: Reference) -> Array:
        """Absolute input ``u`` (4,) for state ``x`` (12,) at time ``t`` [s]."""
        t0 = time.perf_counter()
        xa = check_step_args(t, x)
        try:
            s = reference.sample(t)
        except AttributeError:
            check_reference(reference)
            raise
        xr = reference_state(np.asarray(s.position), np.asarray(s.velocity),
                             np.asarray(s.acceleration), float(s.yaw), self.params.g)
        check_reference_range(t, xr.tolist())
        e = xa - xr
        e[PSI] = wrap_angle(e[PSI])
        # the gains are designed at ψ = 0; at any other heading they act on errors in the
        # heading frame (exact for the hover linearization at that yaw)
        e = heading_frame_error(e, float(xa[PSI]))
        du = self.K.dot(e)  # numpy's matrix-vector product, as ``@``
        saturated = False
        if self.input_box is not None:
            clipped = du.clip(self.input_box.lower, self.input_box.upper)
            saturated = clipped.tolist() != du.tolist()
            du = clipped
        u = self._ubar + du
        self._info = StepInfo("ok", 0.0, saturated=saturated, command=u.copy())
        self._info.step_time_s = time.perf_counter() - t0
        return u
