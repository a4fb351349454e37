"""Offset-free MPC: a disturbance estimator in front of the linear MPC.

The standard offset-free construction (Muske & Badgwell 2002; Pannocchia & Rawlings 2003):
augment the prediction model with a constant disturbance,

    x⁺ = A x + B u + d,     d⁺ = d,     y = x + v,

estimate ``(x, d)`` and hand the estimate ``d̂`` to the MPC, where it enters both the
**target selector** (the steady state solves ``x_s = A x_s + B u_s + d̂``, ``C x_s = r``) and
the **prediction** (``x_{k+1} = A x_k + B u_k + d̂``) through
:meth:`DecoupledMPC.set_disturbance`. At a closed-loop steady state the innovation is zero,
so the model with ``d̂`` reproduces the plant, and the target selector puts the tracked output
on the reference: constant disturbances (wind, a heavier vehicle, a weak motor) are rejected
with zero steady-state error.

The estimator (:class:`~quadmpc.control.mpc.observer.BiasObserver`): ``d = G_a a + G_α R(ψ) α``
with a world-frame force ``a`` [m/s²] and a body-frame torque bias ``α`` [rad/s²], a
time-varying Kalman filter with innovation gating, tuned for the vehicle
(:mod:`.observer_tuning`), predicting with the vehicle's motor lag when it has one. Six
disturbances and a full-state measurement: the augmented pair is detectable (``rank G = 6``),
and a constant force or torque, the effect of any constant mismatch at a hover steady state,
is matched exactly. It runs in the MPC's heading frame; every rotation into and out of it is
one of :mod:`~quadmpc.control.mpc.heading`'s.

**Large tilts** (``tilt_model``, on by default wherever the MPC divides its thrust by
``cos φ cos θ``): the hover model's sideways acceleration is ``g θ``, the vehicle's
``g tan θ``. The bias observer predicts with the difference
(:func:`~quadmpc.control.mpc.observer_model.tilt_model_error`), so its force estimate is the real
disturbance only, and the MPC gets the difference with the estimate, so a steady tilt has no
offset. Without it the Crazyflie's circle at 2 rad/s (22° of tilt) reached the tilt limit
after 8–10 s in RotorPy; with it the 3-D RMSE is 0.030 m, 0.23× RotorPy's SE3 controller's
(``run_study(controllers=("mpc_offset_free",))`` of
:mod:`~quadmpc.experiments.rotorpy_study`; the full table is in the documentation's observer
page).

**Cost.** The estimate's steady states come from one matrix product
(:class:`~quadmpc.control.mpc.observer_targets.TargetCheck`), so no target selector is called
on most steps, and ``d̂`` then goes to the MPC as one vector
(:meth:`DecoupledMPC.set_disturbance_vector`); the rotations into and out of the heading frame
are done on floats, and the step record is built when :attr:`info` is read. The times are in
the documentation's performance page.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.argcheck import all_finite
from quadmpc.control.base import StepInfo, check_step_args
from quadmpc.control.mpc.coupled import CoupledMPC
from quadmpc.control.mpc.decoupled import DecoupledMPC
from quadmpc.control.mpc.heading import heading_torques, rotate_list
from quadmpc.control.mpc.observer import BiasObserver
from quadmpc.control.mpc.observer_model import (
    observer_matrices,
    tilt_error_terms,
)
from quadmpc.control.mpc.observer_targets import TargetCheck, admissible
from quadmpc.control.mpc.observer_tuning import ObserverTuning, vehicle_tuning
from quadmpc.control.mpc.result import step_record
from quadmpc.control.removed_names import removed_step_summary
from quadmpc.references.sample import Reference
from quadmpc.vehicles.model import NU, NX, PHI, PSI, THETA, wrap_angle

OBSERVERS = ("bias",)
"""Estimators of :class:`OffsetFreeMPC`."""

REMOVED_OBSERVER = (
    "observer='legacy' (the per-subsystem filter with a full-state disturbance) was removed: "
    "the default observer='bias' replaces it (tune it with tuning=ObserverTuning(...) or "
    "vehicle_tuning(params, dt, ...))")
"""The message of a request for the removed ``"legacy"`` observer."""

__all__ = ["OBSERVERS", "REMOVED_OBSERVER", "OffsetFreeMPC"]

Array = NDArray[np.float64]


class OffsetFreeMPC:
    """A :class:`DecoupledMPC` or :class:`CoupledMPC` with disturbance estimation.

    Each step: unwrap the measured yaw next to the previous estimate, update the estimator
    with the measurement and the previous move, set ``d̂`` on the MPC
    (:meth:`~quadmpc.control.mpc.DecoupledMPC.set_disturbance`), and solve the MPC from the
    filtered state ``x̂``. Follows the controller protocol.

    Parameters
    ----------
    mpc : DecoupledMPC or CoupledMPC
        The controller to make offset-free (any mode, terminal ingredient or solver).
    measurement_std : float, optional
        The position noise [m] of :func:`~quadmpc.control.mpc.observer_tuning.vehicle_tuning`
        (default 0.05); give it or ``tuning``.
    state_std, disturbance_std : None
        Tuning of the removed ``"legacy"`` observer: a value raises TypeError (use
        ``tuning``).
    use_filtered_state : bool
        Give the MPC ``x̂`` (filtered) rather than the raw measurement.
    observer : {"bias"}
        :class:`~quadmpc.control.mpc.observer.BiasObserver`, a world-frame force and a
        body-frame torque bias with innovation gating, tuned for the vehicle (the only
        estimator; ``"legacy"`` was removed and raises ValueError).
    tuning : ObserverTuning, optional
        Per-state noise levels of the observer (default
        ``vehicle_tuning(mpc.params, mpc.dt)``).
    tilt_model : bool or None
        Predict with, and hand the MPC, the thrust-direction error of the hover model
        (:func:`~quadmpc.control.mpc.observer_model.tilt_model_error`). None (the
        default): on when the MPC uses the tilt feed-forward (every vehicle but the
        paper's, whose published results stay as they are).

    Notes
    -----
    A lag-aware MPC (``lag_aware=True``) gets no disturbance on its applied-input states.
    """

    def __init__(self, mpc: DecoupledMPC | CoupledMPC, measurement_std: float | None = None,
                 state_std: float | None = None, disturbance_std: float | None = None,
                 use_filtered_state: bool = True, observer: str = "bias",
                 tuning: ObserverTuning | None = None, tilt_model: bool | None = None
                 ) -> None:
        if not isinstance(mpc, (DecoupledMPC, CoupledMPC)):
            raise ValueError(f"mpc must be a DecoupledMPC or CoupledMPC, got {type(mpc).__name__}")
        if observer == "legacy":
            raise ValueError(REMOVED_OBSERVER)
        if observer not in OBSERVERS:
            raise ValueError(f"observer must be one of {list(OBSERVERS)}, got {observer!r}")
        for key, v in (("state_std", state_std), ("disturbance_std", disturbance_std)):
            if v is not None:
                raise TypeError(f"{key} tuned the removed legacy observer; tune the bias "
                                "observer with tuning=ObserverTuning(...) (or "
                                "vehicle_tuning(...))")
        self.mpc = mpc
        self.dt = mpc.dt
        self.params = mpc.params
        self.observer_kind = observer
        self.use_filtered_state = bool(use_filtered_state)
        if tilt_model is not None and not isinstance(tilt_model, (bool, np.bool_)):
            raise ValueError(f"tilt_model must be True, False or None, got {tilt_model!r}")
        self.tilt_model = bool(mpc.tilt_feedforward) if tilt_model is None else bool(tilt_model)
        self._ubar = np.array([self.params.hover_thrust, 0.0, 0.0, 0.0])
        self._idx: dict[str, list[int]] = {}
        self._inp: dict[str, list[int]] = {}
        if isinstance(mpc, DecoupledMPC):
            for name, sub in mpc.subsystems.items():
                self._idx[name] = list(sub.state_indices)
                self._inp[name] = [sub.input_index]
        else:
            self._idx["full"] = list(range(NX))
            self._inp["full"] = list(range(NU))
        if tuning is None:
            tuning = (vehicle_tuning(self.params, self.dt) if measurement_std is None
                      else vehicle_tuning(self.params, self.dt, position_std=measurement_std))
        elif measurement_std is not None:
            raise ValueError("give measurement_std or tuning, not both")
        A, B, G_a, G_al, lag = observer_matrices(
            self.params, self.dt, mpc.system if isinstance(mpc, CoupledMPC) else None)
        self.bias: BiasObserver = BiasObserver(A, B, G_a, G_al, tuning, mpc.heading_frame, lag,
                                               ixy=mpc.frame.ixy)
        self._du_prev = np.zeros(NU)
        self._acc_prev: Array | None = None
        self._psi_prev: float | None = None
        self._info = StepInfo()
        self._pending: tuple[float, dict[str, Array] | Array, dict[str, float] | None] | None = None
        self._ix = {name: np.array(idx, dtype=np.intp) for name, idx in self._idx.items()}
        # every subsystem's entries of a 12-vector in one take, then split by slices
        self._cat = np.concatenate(list(self._ix.values())).astype(np.intp)
        ends = np.cumsum([len(ix) for ix in self._ix.values()]).tolist()
        self._spans = [(name, a, b) for name, a, b in zip(self._ix, [0, *ends[:-1]], ends,
                                                           strict=True)]
        # the disturbance that reaches each subsystem's selector: (slice of the 12-vector,
        # zeros appended for the lag-aware MPC's applied-input state)
        self._pad = {name: self._selector(name).n - len(idx) for name, idx in self._idx.items()}
        self._check = TargetCheck([self._selector(n) for n in self._idx],
                                  list(self._idx.values()), list(self._inp.values()))

    def _selector(self, name: str) -> Any:
        if isinstance(self.mpc, DecoupledMPC):
            return self.mpc.mpcs[name].selector
        return self.mpc.selector

    # ------------------------------------------------------------------ protocol
    @property
    def mode(self) -> str:
        """The wrapped MPC's target mode."""
        return self.mpc.mode

    step_summary = removed_step_summary

    @property
    def info(self) -> StepInfo:
        """Info of the last step; ``details.disturbance`` holds the disturbance handed to the
        MPC per subsystem (``d̂``, with the known thrust-direction error under
        ``tilt_model``) before ``details.disturbance_scale``."""
        if self._pending is not None:
            step_time, d_hat, scale = self._pending
            self._pending = None

            def handed() -> tuple[dict[str, Array], dict[str, float]]:
                if scale is None:  # handed on whole (every subsystem at scale 1)
                    assert isinstance(d_hat, np.ndarray)
                    parts = self._split(d_hat)
                    return parts, dict.fromkeys(parts, 1.0)
                assert isinstance(d_hat, dict)
                return d_hat, scale

            self._info = step_record(self.mpc.info, step_time, handed)
        return self._info

    def _split(self, d12: Array) -> dict[str, Array]:
        """The 12-vector ``d12`` per subsystem (or ``{"full": d12}``)."""
        dcat = d12.take(self._cat)
        return {name: dcat[a:b] for name, a, b in self._spans}

    @property
    def disturbance_estimate(self) -> dict[str, Array]:
        """Current ``d̂`` per subsystem (``{"full": (12,)}`` for the coupled MPC) in the
        MPC's model ``x⁺ = A x + B u + d`` (heading frame, state units per sample)."""
        d = self.bias.state_disturbance(self.bias._psi if self.bias.x_hat is not None
                                        else 0.0)
        return {name: d[idx].copy() for name, idx in self._idx.items()}

    @property
    def force_estimate(self) -> Array:
        """World-frame force per unit mass (3,) [m/s²] (NED)."""
        return self.bias.force.copy()

    @property
    def torque_estimate(self) -> Array:
        """Body-frame torque bias per unit inertia (3,) [rad/s²]."""
        return self.bias.torque.copy()

    def reset(self) -> None:
        """Clear the MPC's plans, the observer and the disturbance estimate."""
        self.bias.reset()
        self.mpc.set_disturbance(None)
        self.mpc.reset()
        self._du_prev = np.zeros(NU)
        self._acc_prev = None
        self._psi_prev = None
        self._info = StepInfo()
        self._pending = None

    def _estimate_bias(self, xa: Array, psi: float) -> tuple[Array, Array]:
        obs = self.bias
        x_hat = obs.update(xa, self._du_prev, psi, self._acc_prev)
        d = obs.state_disturbance(psi)
        if not (all_finite(x_hat) and all_finite(d)):
            obs.reset()  # never hand a non-finite estimate on: restart from this sample
            x_hat = obs.update(xa, self._du_prev, psi)
            d = np.zeros(NX)
        return x_hat, d

    def step(self, t: float, x: Array, reference: Reference) -> Array:
        """Absolute input ``u = [ft, τx, τy, τz]`` (4,) for the measured state ``x`` (12,)."""
        t0 = time.perf_counter()
        xl = check_step_args(t, x).tolist()
        # keep yaw continuous for the filter (the MPC wraps it against the reference)
        psi_m = xl[PSI]
        if self._psi_prev is not None:
            psi_m = xl[PSI] = self._psi_prev + float(wrap_angle(psi_m - self._psi_prev))
        # the observer runs in the MPC's heading frame (tilts, rates and torques rotated by
        # the measured yaw; the identity when the MPC's heading_frame is off or ψ = 0)
        frame = self.mpc.frame
        c, s = frame.cos_sin(psi_m)
        turned = s != 0.0 or c != 1.0
        if turned:
            rotate_list(xl, c, s)
        xa = np.array(xl, dtype=float)  # (a given dtype: no dtype discovery)
        whole: Array | None = None  # d̂ handed on whole as the 12-vector (then split on request)
        offsets: tuple[Array, Array] | None = None
        x_hat, d12 = self._estimate_bias(xa, psi_m)
        self._psi_prev = float(x_hat[PSI])
        x_h = x_hat if self.use_filtered_state else xa
        # back to the body with the measured yaw's rotation; the MPC rotates by x_in[ψ]
        hl = x_h.tolist()
        il = hl.copy()
        if turned:
            rotate_list(il, c, -s)
        x_in = np.array(il, dtype=float)
        if self.tilt_model:  # the MPC also gets the hover model's known thrust error
            ft_m = float(self._du_prev[0]) + self.params.hover_thrust
            k = (math.cos(il[PHI]) * math.cos(il[THETA]) if self.mpc.tilt_feedforward
                 else 1.0)
            e_now = tilt_error_terms(ft_m / max(k, 1e-3), ft_m, il[PHI], il[THETA],
                                     il[PSI], hl[PHI], hl[THETA], self.params)
            d12 = d12 + self.bias.G_a.dot(np.array(e_now, dtype=float))
        # the MPC gets the largest fraction of d̂ that still has a steady state inside
        # the boxes (a transient can push d̂ beyond what the inputs can compensate)
        offsets = self._check.offsets(d12)
        if (offsets is not None and isinstance(self.mpc, DecoupledMPC)
                and self.mpc.set_disturbance_vector(d12, offsets)):
            whole = d12  # all of d̂ has a steady state inside the boxes (most steps)
        else:
            d_hat = self._split(d12)
        if whole is None:
            if offsets is not None:
                d_used, scale = d_hat, dict.fromkeys(d_hat, 1.0)
            else:
                d_used, scale = {}, {}
                for name, dh in d_hat.items():
                    d_used[name], scale[name] = admissible(self._selector(name), dh,
                                                           self._pad[name])
            if isinstance(self.mpc, DecoupledMPC):
                self.mpc.set_disturbance(d_used, offsets)  # (it copies the dict)
            else:
                self.mpc.set_disturbance(d_used["full"])
        u = self.mpc.step(t, x_in, reference)
        # the move the observer sees next step, in the frame the MPC solved in, with the
        # thrust as the hover model sees it (:func:`hover_model_input`)
        ft, tx, ty, tz = u.tolist()
        ft_model = (ft * (math.cos(il[PHI]) * math.cos(il[THETA]))
                    if self.mpc.tilt_feedforward else ft)
        c2, s2 = (c, s) if il[PSI] == psi_m else frame.cos_sin(il[PSI])
        if s2 != 0.0 or c2 != 1.0:
            tx, ty = heading_torques(tx, ty, c2, s2, frame.ixy)
        self._du_prev = np.array((ft_model - self.params.hover_thrust, tx, ty, tz), dtype=float)
        if self.tilt_model:  # what the applied thrust does beyond the hover model's g·θ
            self._acc_prev = np.array(tilt_error_terms(ft, ft_model, il[PHI], il[THETA],
                                                       il[PSI], hl[PHI], hl[THETA],
                                                       self.params), dtype=float)
        # the record is built when :attr:`info` is read
        step_time = time.perf_counter() - t0
        self._pending = ((step_time, d_hat, scale) if whole is None
                         else (step_time, whole, None))
        return u
