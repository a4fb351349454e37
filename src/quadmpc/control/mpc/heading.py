"""The heading frame: roll/pitch, their rates and torques rotated by the measured yaw.

With ``(c, s) = (cos ψ, sin ψ)`` the world-aligned virtual tilts are ``θ_w = θ c + φ s``,
``φ_w = φ c − θ s`` (rates alike: ``(p_w, q_w) = R(ψ) (p, q)`` with ``R(ψ) = [[c, −s], [s,
c]]``, and so for a body angular acceleration ``(α_x, α_y)`` [rad/s²]), for which the yaw-0
hover model is the linearization at heading ψ. A heading-frame torque is the torque the yaw-0
model needs for the rotated angular acceleration, ``τ_w = I R(ψ) I⁻¹ τ`` with ``I =
diag(Ix, Iy)``: ``τx_w = c τx − s (Ix/Iy) τy``, ``τy_w = c τy + s (Iy/Ix) τx``, and back to the
body ``τx = c τx_w + s (Ix/Iy) τy_w``, ``τy = c τy_w − s (Iy/Ix) τx_w``. A frame that turns
by ``Δψ`` maps its torques as the frame at ``Δψ`` does (``R(ψ₁) R(−ψ₀) = R(ψ₁ − ψ₀)``). The
boxes of the rotated coordinates are scaled by ``κ_x = 1/(|c| + |s|)`` (tilts, rates) and
``κ_u = 1/(|c| + ρ |s|)`` (torques, ``ρ = max(Ix/Iy, Iy/Ix)``): the largest boxes whose
rotation stays inside the body boxes.

This is the only place these formulas live: the MPC, the offset-free MPC, its bias observer
and the benchmark call the functions here.

* :func:`cos_sin` — the rotation of a yaw, exactly the identity at a rounding-level yaw;
* :func:`rotate_state`, :func:`rotate_list` — states (arrays, lists of floats);
* :func:`state_rotation`, :func:`rate_rotation` — the same rotations as matrices;
* :func:`torques_to_heading`, :func:`torques_to_body` (arrays, in place) and
  :func:`heading_torques`, :func:`body_torques` (floats) — torques;
* :class:`HeadingFrame` — one step's rotation and the boxes it implies.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from quadmpc.constraints import Box
from quadmpc.vehicles.model import NU, NX, PHI, PSI, TAUX, TAUY, THETA
from quadmpc.vehicles.model import P as ROLL_RATE
from quadmpc.vehicles.model import Q as PITCH_RATE
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["YAW_ZERO", "HeadingFrame", "body_torques", "cos_sin", "heading_torques",
           "rate_rotation", "rotate_list", "rotate_state", "scale_boxes", "state_rotation",
           "torques_to_body", "torques_to_heading"]

Array = NDArray[np.float64]

YAW_ZERO = 1e-12
"""``|sin ψ|`` below this (with cos ψ > 0) counts as ψ = 0: the rounding-level yaw a plant picks
up at zero heading leaves the controller identical to its unrotated form."""

STATE_MASK = np.zeros(NX, dtype=bool)
STATE_MASK[[PHI, THETA, ROLL_RATE, PITCH_RATE]] = True
INPUT_MASK = np.zeros(NU, dtype=bool)
INPUT_MASK[[TAUX, TAUY]] = True


def cos_sin(psi: float) -> tuple[float, float]:
    """``(cos ψ, sin ψ)``, exactly ``(1, 0)`` for a rounding-level ψ (see :data:`YAW_ZERO`)."""
    c, s = math.cos(psi), math.sin(psi)
    if -YAW_ZERO < s < YAW_ZERO and c > 0.0:
        return 1.0, 0.0
    return c, s


def rotate_state(x: Array, c: float, s: float) -> None:
    """In place: (φ, θ) and (p, q) of ``x`` (12,) rotated by ``(c, s)`` into the heading
    frame (``s → −s`` is the inverse)."""
    phi, th, _, p, q = x[:5].tolist()
    x[THETA] = th * c + phi * s
    x[PHI] = phi * c - th * s
    x[PITCH_RATE] = q * c + p * s
    x[ROLL_RATE] = p * c - q * s


def rotate_list(x: list[float], c: float, s: float) -> None:
    """In place: (φ, θ) and (p, q) of the state ``x`` (12 floats) rotated by ``(c, s)``, the
    arithmetic of :func:`~quadmpc.control.mpc.heading.rotate_state` on floats."""
    phi, th, p, q = x[PHI], x[THETA], x[ROLL_RATE], x[PITCH_RATE]
    x[THETA] = th * c + phi * s
    x[PHI] = phi * c - th * s
    x[PITCH_RATE] = q * c + p * s
    x[ROLL_RATE] = p * c - q * s


def state_rotation(c: float, s: float, out: Array | None = None) -> Array:
    """(12, 12) matrix of :func:`rotate_state`: the identity but for the rows and columns of
    (φ, θ) and (p, q), which hold ``R = [[c, −s], [s, c]]``. ``out`` (12, 12), optional, is
    written in place (only those eight entries when it already holds such a matrix)."""
    T = np.eye(NX) if out is None else out
    for i, j in ((PHI, THETA), (ROLL_RATE, PITCH_RATE)):
        T[i, i] = T[j, j] = c
        T[i, j] = -s
        T[j, i] = s
    return T


def rate_rotation(c: float, s: float, out: Array | None = None) -> Array:
    """``R = [[c, −s], [s, c]]`` (2, 2): a body angular acceleration ``(α_x, α_y)`` [rad/s²]
    (or roll/pitch rates) into the heading frame; ``out`` (2, 2), optional, written in place."""
    R = np.empty((2, 2)) if out is None else out
    R[0, 0] = R[1, 1] = c
    R[0, 1] = -s
    R[1, 0] = s
    return R


def heading_torques(tx: float, ty: float, c: float, s: float, ixy: float
                    ) -> tuple[float, float]:
    """Body torques ``(τx, τy)`` [N·m] as heading-frame torques at ``(c, s)``, ``ixy =
    Ix/Iy``: ``I R I⁻¹ τ``. With ``(c, s)`` of a turn ``Δψ``, heading-frame torques of the
    frame before the turn as those of the frame after it."""
    return c * tx - s * ixy * ty, s / ixy * tx + c * ty


def body_torques(tx: float, ty: float, c: float, s: float, ixy: float
                 ) -> tuple[float, float]:
    """Heading-frame torques ``(τx_w, τy_w)`` [N·m] at ``(c, s)`` as body torques (the
    inverse of :func:`heading_torques`), ``ixy = Ix/Iy``."""
    return c * tx + s * ixy * ty, c * ty - s / ixy * tx


def torques_to_body(u: Array, c: float, s: float, ixy: float) -> None:
    """In place: heading-frame torques of ``u`` (4,) to body torques (:func:`body_torques`),
    ``ixy = Ix/Iy``."""
    u[TAUX], u[TAUY] = body_torques(float(u[TAUX]), float(u[TAUY]), c, s, ixy)


def torques_to_heading(u: Array, c: float, s: float, ixy: float) -> None:
    """In place: body torques of ``u`` (4,) to heading-frame torques (:func:`heading_torques`,
    the inverse of :func:`torques_to_body`), ``ixy = Ix/Iy``."""
    u[TAUX], u[TAUY] = heading_torques(float(u[TAUX]), float(u[TAUY]), c, s, ixy)


def scale_boxes(x_lo: Array, x_hi: Array, u_lo: Array, u_hi: Array,
                state_mask: NDArray[np.bool_], input_mask: NDArray[np.bool_],
                kappa: tuple[float, float]
                ) -> tuple[Array, Array, Array, Array]:
    """Boxes with the rotated coordinates (``state_mask``, ``input_mask``) scaled by
    ``kappa = (κ_x, κ_u)``; copies, exactly the nominal boxes at ``(1, 1)``."""
    if kappa == (1.0, 1.0) or not (state_mask.any() or input_mask.any()):
        return x_lo.copy(), x_hi.copy(), u_lo.copy(), u_hi.copy()
    sx = np.where(state_mask, kappa[0], 1.0)
    su = np.where(input_mask, kappa[1], 1.0)
    return x_lo * sx, x_hi * sx, u_lo * su, u_hi * su


class HeadingFrame:
    """This step's heading rotation and the boxes it implies.

    Parameters
    ----------
    params : QuadrotorParams
        For ``Ix/Iy``.
    state_box : Box, dim 12
    input_box : Box, dim 4
        Nominal (deviation) boxes; with ``enabled`` they must be symmetric and equal in
        (φ, θ), (p, q) and (τx, τy).
    enabled : bool
        False: the identity (the paper's yaw-0 model on the body angles).

    Attributes
    ----------
    c, s : float
        ``cos ψ``, ``sin ψ`` of the last :meth:`update` (``1, 0`` when disabled).
    kappa : tuple of float
        ``(κ_x, κ_u)`` box scale of the last update (see :meth:`boxes`).
    """

    state_mask = STATE_MASK
    input_mask = INPUT_MASK

    def __init__(self, params: QuadrotorParams, state_box: Box, input_box: Box,
                 enabled: bool = True) -> None:
        if not isinstance(enabled, (bool, np.bool_)):
            raise ValueError(f"heading_frame must be True or False, got {enabled!r}")
        self.enabled = bool(enabled)
        self.ixy = params.Ix / params.Iy
        self.rho = max(self.ixy, 1.0 / self.ixy)
        self.state_box, self.input_box = state_box, input_box
        if self.enabled:
            _check_symmetric(state_box, input_box)
        self._nominal = (state_box.lower, state_box.upper, input_box.lower, input_box.upper)
        self.c, self.s = 1.0, 0.0
        self.kappa = (1.0, 1.0)
        ib = input_box
        self._tau = (float(ib.lower[TAUX]), float(ib.upper[TAUX]), float(ib.lower[TAUY]),
                     float(ib.upper[TAUY]))

    def cos_sin(self, psi: float | None) -> tuple[float, float]:
        """``(cos ψ, sin ψ)`` of the rotation at ``psi`` [rad] (``(1, 0)`` when disabled)."""
        if not self.enabled or psi is None:
            return 1.0, 0.0
        return cos_sin(psi)

    def update(self, psi: float) -> None:
        """Set this step's rotation and box scale from the measured yaw ``psi`` [rad]."""
        if not self.enabled:
            return
        c, s = cos_sin(psi)
        self.c, self.s = c, s
        ac, as_ = abs(c), abs(s)
        self.kappa = (1.0 / (ac + as_), 1.0 / (ac + self.rho * as_))

    def boxes(self, kappa: tuple[float, float] | None = None
              ) -> tuple[Array, Array, Array, Array]:
        """``(x_lo (12,), x_hi, u_lo (4,), u_hi)``: the nominal boxes with the rotated
        coordinates scaled by ``kappa`` (default: this step's); copies."""
        return scale_boxes(*self._nominal, self.state_mask, self.input_mask,
                           self.kappa if kappa is None else kappa)

    # ------------------------------------------------------------------ conversions
    def to_frame(self, x: ArrayLike, psi: float | None = None) -> Array:
        """State (12,) rotated into the heading frame at ``psi`` (default ``x[ψ]``); a copy."""
        xa = np.array(x, dtype=float)
        c, s = self.cos_sin(float(xa[PSI]) if psi is None else float(psi))
        if s != 0.0 or c != 1.0:
            rotate_state(xa, c, s)
        return xa

    def from_frame(self, x_w: ArrayLike, psi: float | None = None) -> Array:
        """Inverse of :meth:`to_frame` (``psi`` defaults to ``x_w[ψ]``); a copy."""
        xa = np.array(x_w, dtype=float)
        c, s = self.cos_sin(float(xa[PSI]) if psi is None else float(psi))
        if s != 0.0 or c != 1.0:
            rotate_state(xa, c, -s)
        return xa

    def input_to_frame(self, u: ArrayLike, psi: float) -> Array:
        """Input (4,) with ``(τx, τy)`` mapped into the heading frame at ``psi``; a copy."""
        ua = np.array(u, dtype=float)
        c, s = self.cos_sin(float(psi))
        if s != 0.0 or c != 1.0:
            torques_to_heading(ua, c, s, self.ixy)
        return ua

    def input_from_frame(self, u_w: ArrayLike, psi: float) -> Array:
        """Inverse of :meth:`input_to_frame`; a copy."""
        ua = np.array(u_w, dtype=float)
        c, s = self.cos_sin(float(psi))
        if s != 0.0 or c != 1.0:
            torques_to_body(ua, c, s, self.ixy)
        return ua

    def command_to_body(self, u: Array) -> Array:
        """In place: the heading-frame torques of command ``u`` (4,) to the body at this
        step's rotation, clipped to the input box (only reachable by a fallback plan made
        at another yaw); returns ``u``."""
        c, s = self.c, self.s
        if s != 0.0 or c != 1.0:
            _, tx, ty, _ = u.tolist()
            bx, by = body_torques(tx, ty, c, s, self.ixy)
            lx, hx, ly, hy = self._tau
            u[TAUX] = min(max(bx, lx), hx)
            u[TAUY] = min(max(by, ly), hy)
        return u


def _check_symmetric(state_box: Box, input_box: Box) -> None:
    checks = ((state_box, ((PHI, THETA), (ROLL_RATE, PITCH_RATE)), "state_box"),
              (input_box, ((TAUX, TAUY),), "input_box"))
    for box, pairs, what in checks:
        for i, j in pairs:
            v = np.array([box.upper[i], box.upper[j], -box.lower[i], -box.lower[j]])
            if not np.allclose(v, v[0], rtol=1e-9, atol=0.0):
                raise ValueError(
                    f"heading_frame=True rotates ({box.names[i]}, {box.names[j]}) and "
                    f"needs {what} symmetric and equal in them (bounds ±b), got "
                    f"[{box.lower[i]}, {box.upper[i]}] and [{box.lower[j]}, "
                    f"{box.upper[j]}]; pass heading_frame=False")
