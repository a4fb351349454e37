"""What one MPC step solves: reference sampling over the horizon, the heading frame, the
yaw handling and the targets, gathered in a public :class:`StepPlan`.

:meth:`~quadmpc.control.mpc.DecoupledMPC.plan` (and the coupled controller's) returns the QP
inputs of a step without solving anything; ``step`` is ``plan`` → solve → assemble.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple, NoReturn

import numpy as np
from numpy.typing import NDArray

from quadmpc.argcheck import all_finite, check_reference
from quadmpc.constraints import INPUT_BOX_NAMES
from quadmpc.control.base import MAX_REFERENCE, check_reference_range
from quadmpc.control.mpc.heading import HeadingFrame, rotate_state
from quadmpc.control.target import FlatTargets
from quadmpc.references.linear_map import linear_horizon
from quadmpc.references.sample import Reference
from quadmpc.references.shapes import horizon_sampler
from quadmpc.vehicles.model import NU, NX, PSI, STATE_NAMES, wrap_angle
from quadmpc.vehicles.params import QuadrotorParams

__all__ = ["BOX_NAMES", "Clip", "Planner", "StepPlan"]

Array = NDArray[np.float64]
Features = Callable[[float, Array], None]


class StepPlan(NamedTuple):
    """The QP inputs of one controller step (deviation coordinates, heading frame).

    Attributes
    ----------
    t : float
        Step time [s].
    x0 : ndarray, shape (12,) or (16,)
        Initial state: tilts and rates rotated into the heading frame, yaw moved next to the
        reference yaw (the error wrapped to (−π, π]); a lag-aware decoupled MPC appends the
        applied inputs ``[δft, τx, τy, τz]`` (heading frame), and its ``x_ref`` has 16
        columns alike (their targets: the input targets).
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
        Box scale ``(κ_x, κ_u)`` of the rotated coordinates (this step's boxes:
        ``controller.frame.boxes(kappa)``, per QP ``LinearMPC.boxes(kappa)``).
    packed : ndarray, shape (N + 1, 16), or None
        Preview mode on the 12-state QP: the one array whose column blocks ``x_ref``
        (``[:, :12]``) and ``u_ref`` (``[:-1, 12:]``) are (None otherwise).
    """

    t: float
    x0: Array
    x_ref: Array
    u_ref: Array
    unreachable: tuple[bool, ...]
    heading: tuple[float, float, float]
    kappa: tuple[float, float]
    packed: Array | None = None


def __getattr__(name: str) -> Any:
    if name == "wrap_pi":  # removed: name its replacement on import
        raise ImportError("quadmpc.control.mpc.plan.wrap_pi was removed: use "
                          "float(quadmpc.vehicles.model.wrap_angle(a))")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _wrap_ref(a: float) -> float:
    """Reference yaw in (−π, π]: unchanged (exactly) if already there, else wrapped."""
    if -math.pi < a <= math.pi:
        return a
    return float(wrap_angle(a))


def _shaped(a: object, shape: tuple[int, ...]) -> Array:
    out = a if type(a) is np.ndarray and a.dtype == np.float64 else np.asarray(a, float)
    return out if out.shape == shape else out.reshape(shape)


def sample(reference: Reference, times: Array, t: float, check: bool = True
           ) -> tuple[Array, ...]:
    """``(pos (K, 3), vel, acc, yaw (K,), yaw_rate)`` at ``times``; with ``check`` all
    finite (else the caller checks what it derives from them)."""
    try:
        s = reference.sample(times)
    except AttributeError:
        check_reference(reference)
        raise
    K = times.shape[0]
    pos = _shaped(s.position, (K, 3))
    vel = _shaped(s.velocity, (K, 3))
    acc = _shaped(s.acceleration, (K, 3))
    yaw = _shaped(s.yaw, (K,))
    yaw_rate = _shaped(s.yaw_rate, (K,))
    if check and not math.isfinite(pos.sum() + vel.sum() + acc.sum() + yaw.sum()
                                   + yaw_rate.sum()):
        not_finite(t)
    return pos, vel, acc, yaw, yaw_rate


def reference_fault(t: float, reference: Reference, offsets: Array) -> NoReturn:
    """Raise the error of a reference whose horizon (at ``t + offsets``) gave non-finite
    targets: :func:`~quadmpc.control.base.check_reference_range`'s (the error of every
    controller), or :func:`not_finite`'s."""
    s = reference.sample(t + offsets)
    for v in (s.position, s.velocity, s.acceleration):
        check_reference_range(t, np.asarray(v, float).reshape(-1).tolist())
    not_finite(t)


def not_finite(t: float) -> NoReturn:
    """Raise the error of a non-finite reference."""
    raise ValueError(f"reference at t={t} (over the horizon) is not finite; "
                     "refusing to command")


class Clip(NamedTuple):
    """The first reference value a step clipped to the box.

    Attributes
    ----------
    name : str
        The state or input (box coordinate name, e.g. ``"vx"``, ``"psi"``, ``"delta_ft"``)
        or, for a paper-mode selector that could not reach the reference, the subsystem.
    value : float
        The unclipped target [state/input units; nan for a subsystem].
    bound : float
        The bound it was clipped to [same units; nan for a subsystem].
    t : float
        Time of the reference sample [s].
    """

    name: str
    value: float
    bound: float
    t: float


BOX_NAMES: tuple[str, ...] = (*STATE_NAMES, *INPUT_BOX_NAMES)
"""Column names of the packed (16,) targets."""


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
        self.offsets: Array = np.arange(horizon + 1, dtype=float) * dt
        self.flat = FlatTargets(params, dt, horizon + 1)
        self._off = np.zeros(NX + NU)
        self.set_offsets(np.zeros(NX), np.zeros(NU))
        self._t1 = np.zeros(1)
        self._ts = np.zeros(horizon + 1)
        self._s1 = np.zeros((1, 11))
        self._S11 = self.flat.samples  # one view, so that a reference can keep its columns
        self._kappa: tuple[float, float] | None = None
        self.last_clip: Clip | None = None
        """What the last :meth:`reference_targets` clipped first (None: nothing)."""
        self.packed: Array | None = None
        """The last preview step's packed (N+1, 16) targets (see :class:`StepPlan`)."""
        self._lin_ref: object = None
        self._lin: tuple[Array, Features, Array] | None = None

    def set_offsets(self, x_off: Array, u_off: Array) -> None:
        """Steady-state disturbance compensation added to every preview target."""
        self.x_off, self.u_off = x_off, u_off
        off = self._off  # [x_off; u_off] (16,), written in place (cheaper than a concatenation)
        off[:NX] = x_off
        off[NX:] = u_off
        self._off_nonzero = np.count_nonzero(self._off) != 0  # (NaN counts, as ≠ 0)

    def _bounds(self) -> tuple[Array, Array]:
        """(K, 16) clip bounds of the packed targets at this step's box scale (the last
        stage's input is not a target: unbounded)."""
        fr = self.frame
        if self._kappa != fr.kappa:
            if self._kappa is None:
                K = self.horizon + 1
                lohi = np.empty((2, K, NX + NU))
                lohi[0] = np.concatenate([fr.state_box.lower, fr.input_box.lower])
                lohi[1] = np.concatenate([fr.state_box.upper, fr.input_box.upper])
                lohi[0, -1, NX:], lohi[1, -1, NX:] = -np.inf, np.inf
                self._lohi0 = lohi
                self._lohi = lohi.copy()
                self._lohi_v = (self._lohi[0], self._lohi[1])
                # column scale: 1, κ_x (rotated states) or κ_u (rotated inputs)
                self._pick = np.concatenate([fr.state_mask.astype(np.intp),
                                             2 * fr.input_mask.astype(np.intp)])
                self._kv = np.ones(3)
                self._scale = np.ones(NX + NU)
            kv = self._kv
            kv[1], kv[2] = fr.kappa
            kv.take(self._pick, out=self._scale)
            np.multiply(self._lohi0, self._scale, out=self._lohi)
            self._kappa = fr.kappa
        return self._lohi_v

    def reference_targets(self, t: float, x: Array, reference: Reference
                          ) -> tuple[Array, Array, Array, NDArray[np.bool_] | None]:
        """This step's rotation, and ``(x0 (12,), xs, us, clipped)``: paper mode ``xs`` the
        current reference as a (12,) state (position, yaw), ``us`` empty; preview ``xs``
        (N+1, 12), ``us`` (N, 4) projected targets and ``clipped`` (12 + 4,) booleans of the
        projected columns (None when nothing was projected)."""
        fr = self.frame
        fr.update(float(x[PSI]))
        clipped: NDArray[np.bool_] | None = None
        self.last_clip = None
        if self.mode == "paper":
            fill = horizon_sampler(reference)
            self._t1[0] = t
            xs = np.zeros(NX)
            if fill is not None:
                fill(self._t1, self._s1, False)
                px, py, pz, *_, yw, _ = self._s1[0].tolist()
                # a sum within the bound has every entry finite and within it (as the PID)
                if not (abs(px) + abs(py) + abs(pz) <= MAX_REFERENCE and math.isfinite(yw)):
                    check_reference_range(t, (px, py, pz))
                    if not math.isfinite(yw):
                        not_finite(t)
                xs[9], xs[10], xs[11] = px, py, pz
                y_raw = _wrap_ref(yw)
            else:
                pos, _, _, yaw, _ = sample(reference, self._t1, t)
                check_reference_range(t, pos[0].tolist())
                xs[9:12] = pos[0]
                y_raw = _wrap_ref(float(yaw[0]))
            lo_y, hi_y = float(fr.state_box.lower[PSI]), float(fr.state_box.upper[PSI])
            xs[PSI] = min(max(y_raw, lo_y), hi_y)  # one yaw rule: clip, then nearest heading
            if xs[PSI] != y_raw:
                self.last_clip = Clip("psi", y_raw, float(xs[PSI]), float(t))
            us = np.zeros(0)
            y_ref = float(xs[PSI])
        else:
            lin = self._linear(reference)
            raw = None
            if lin is not None:  # the whole horizon as one product (see _linear)
                L, feat, q = lin
                feat(t, q)
                if not all_finite(q):
                    not_finite(t)
                raw = L.dot(q).reshape(self.horizon + 1, NX + NU)
                if not -math.pi < float(raw[0, PSI]) <= math.pi:
                    raw = None
            if raw is None:
                raw = self._sampled_targets(t, reference)
            if not all_finite(raw):  # finite samples whose targets overflowed (1e308)
                reference_fault(t, reference, self.offsets)
            if self._off_nonzero:  # (adding zeros would change nothing but signs of zero)
                raw += self._off
            lo, hi = self._bounds()
            out = np.maximum(raw, lo)
            np.minimum(out, hi, out=out)  # = np.clip (finite), cheaper
            if np.count_nonzero(np.equal(out, raw)) != out.size:
                big = np.abs(out - raw) > 1e-9
                clipped = np.asarray(big.any(axis=0))
                if clipped.any():
                    k, j = np.argwhere(big)[0]
                    self.last_clip = Clip(BOX_NAMES[j], float(raw[k, j]), float(out[k, j]),
                                          float(t + self.offsets[k]))
            xs, us = out[:, :NX], out[:-1, NX:]
            self.packed = out
            y_ref = float(xs[0, PSI])
        x0 = x.copy()
        x0[PSI] = y_ref + float(wrap_angle(float(x[PSI]) - y_ref))  # shortest way round
        if fr.s != 0.0 or fr.c != 1.0:
            rotate_state(x0, fr.c, fr.s)
        return x0, xs, us, clipped

    def _linear(self, reference: Reference) -> tuple[Array, Features, Array] | None:
        """``(L (K·16, p), features, q (p,))`` of a reference with a linear horizon
        (:func:`~quadmpc.references.linear_map.linear_horizon`): the packed targets are
        ``(L q(t)).reshape(K, 16)``; None otherwise. Built once per reference object."""
        if reference is self._lin_ref:
            return self._lin
        got = linear_horizon(reference, self.offsets)
        lin = None
        if got is not None:
            B, feat = got
            p = B.shape[0]
            L = np.empty(((self.horizon + 1) * (NX + NU), p))
            try:
                for j in range(p):
                    L[:, j] = self.flat.packed(B[j, :, 0:3], B[j, :, 3:6], B[j, :, 6:9],
                                               B[j, :, 9], B[j, :, 10]).reshape(-1)
                lin = (L, feat, np.zeros(p))
            except ValueError:
                lin = None
        self._lin_ref, self._lin = reference, lin
        return lin

    def _sampled_targets(self, t: float, reference: Reference) -> Array:
        """The packed (K, 16) targets from the reference's samples (yaw made continuous
        over the horizon, its first sample in (−π, π])."""
        S = self._S11
        ts = self._ts
        np.add(self.offsets, t, out=ts)
        constant_yaw = False
        fill = horizon_sampler(reference)
        if fill is not None:
            constant_yaw = fill(ts, S)
        else:
            S[:, 0:3], S[:, 3:6], S[:, 6:9], S[:, 9], S[:, 10] = sample(
                reference, ts, t, False)
        yaw = S[:, 9]
        y0 = float(yaw[0])
        if not constant_yaw and max(float(np.maximum.reduce(yaw)) - y0, y0 - float(
                np.minimum.reduce(yaw))) > 3.0:  # = max |yaw − y0|
            yaw[:] = np.unwrap(yaw)
            y0 = float(yaw[0])
        y0w = _wrap_ref(y0)
        if y0w != y0:  # first sample into (−π, π], the rest continuous with it
            yaw += y0w - y0
            yaw[0] = y0w
        try:
            return self.flat.packed_samples()
        except ValueError:
            not_finite(t)

    def make_plan(self, t: float, x0: Array, xr: Array, ur: Array,
                  unreachable: tuple[bool, ...], packed: Array | None = None) -> StepPlan:
        """Gather a :class:`StepPlan` (no copies: the arrays are this step's own)."""
        fr = self.frame
        return StepPlan(float(t), x0, xr, ur, unreachable, (fr.c, fr.s, fr.ixy), fr.kappa,
                        packed)
