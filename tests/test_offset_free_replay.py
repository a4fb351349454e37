"""The bias observer's update against the plain Kalman step, replayed on recorded flights.

:class:`_PlainFilter` below is the filter written out step by step (the transition rebuilt,
the four rows of the heading turn rotated one by one, the prediction as separate products,
the gate's square roots taken on every step). Every call the offset-free MPC makes to
:meth:`BiasObserver.update` during a flight is replayed through it from the same state; the
state estimate, force, torque, state disturbance and covariance must agree to 1e-12 of
their largest entry on every step: perturbed Monte-Carlo draws of the paper's vehicle
(the heading turns with the measured yaw every step), and a Crazyflie with motor lag and the
tilt model turning by 1 rad with position outliers (gated, one re-initialised).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
import scipy.linalg
from scipy.linalg import lapack

from quadmpc import Hover, simulate, vehicles
from quadmpc.control.mpc import DecoupledMPC, OffsetFreeMPC
from quadmpc.control.mpc.heading import cos_sin, rotate_list, rotate_state, torques_to_heading
from quadmpc.control.mpc.observer import BiasObserver
from quadmpc.control.mpc.observer_targets import TargetCheck
from quadmpc.experiments import montecarlo as mc
from quadmpc.vehicles.model import NX, PHI, POS, PSI, THETA, VY, Y
from quadmpc.vehicles.model import P as ROLL_RATE
from quadmpc.vehicles.model import Q as PITCH_RATE
from quadmpc.vehicles.plant import Actuators, Plant
from quadmpc.world import World

REL = 1e-12
ND = 6


def _turn_rows(M: np.ndarray, c: float, s: float) -> None:
    for i, j in ((PHI, THETA), (ROLL_RATE, PITCH_RATE)):
        a = M[i].copy() if M.ndim > 1 else M[i]
        b = M[j].copy() if M.ndim > 1 else M[j]
        M[i] = c * a - s * b
        M[j] = s * a + c * b


def _pos_solve(S: np.ndarray, B: np.ndarray) -> np.ndarray:
    _, x, info = lapack.dposv(S, B)
    if info != 0:
        return np.asarray(scipy.linalg.solve(S, B, assume_a="pos"), dtype=float)
    return np.asarray(x, dtype=float)


class _PlainFilter:
    """The bias observer's Kalman step, written out plainly (same model and tuning)."""

    def __init__(self, obs: BiasObserver) -> None:
        self.A, self.B, self.G_a, self.G_alpha = obs.A, obs.B, obs.G_a, obs.G_alpha
        self.tuning, self.heading, self.m, self.lag = obs.tuning, obs.heading, obs.m, obs.lag
        self.ixy = obs.ixy
        tun = obs.tuning
        self._Rv = tun.measurement_std ** 2
        self._Qw = np.diag(np.concatenate([tun.state_std, tun.force_std, tun.torque_std]) ** 2)
        self._P0 = np.diag(np.concatenate([self._Rv, tun.force_prior ** 2,
                                           tun.torque_prior ** 2]))
        self._Rv_diag = np.diag(self._Rv)
        self.reset()

    def reset(self) -> None:
        self.x_hat: np.ndarray | None = None
        self.force = np.zeros(3)
        self.torque = np.zeros(3)
        self.P = self._P0.copy()
        self.rejected = np.zeros(NX, dtype=int)
        self.counts = {"gated": 0, "reinitialised": 0}
        self._psi = 0.0
        self._u_act = np.zeros(self.m)

    def _cs(self, psi: float) -> tuple[float, float]:
        return cos_sin(psi) if self.heading else (1.0, 0.0)

    def G(self, psi: float) -> np.ndarray:
        c, s = self._cs(psi)
        Ga = self.G_alpha
        G = np.empty((NX, ND))
        G[:, :3] = self.G_a
        G[:, 3] = c * Ga[:, 0] + s * Ga[:, 1]
        G[:, 4] = c * Ga[:, 1] - s * Ga[:, 0]
        G[:, 5] = Ga[:, 2]
        return G

    def state_disturbance(self, psi: float) -> np.ndarray:
        return self.G(psi) @ np.concatenate([self.force, self.torque])

    def update(self, y: np.ndarray, u_prev: np.ndarray, psi: float,
               accel: np.ndarray | None = None) -> np.ndarray:
        ya = np.asarray(y, dtype=float).reshape(NX)
        if self.x_hat is None:
            self.x_hat = ya.copy()
            self._psi = float(psi)
            return self.x_hat.copy()
        tun = self.tuning
        G = self.G(self._psi)
        F = np.eye(NX + ND)
        F[:NX, :NX] = self.A
        F[:NX, NX:] = G
        dv = np.concatenate([self.force, self.torque])
        up = np.asarray(u_prev, float).reshape(self.m)
        if self.lag is None:
            x_pred = self.A @ self.x_hat + self.B @ up + G @ dv
        else:
            B_act, B_cmd, a_lag = self.lag
            x_pred = self.A @ self.x_hat + B_act @ self._u_act + B_cmd @ up + G @ dv
            self._u_act = a_lag * self._u_act + (1.0 - a_lag) * up
        if accel is not None:
            x_pred = x_pred + self.G_a @ np.asarray(accel, float).reshape(3)
        c, s = self._cs(float(psi) - self._psi)
        if s != 0.0 or c != 1.0:
            _turn_rows(x_pred, c, s)
            _turn_rows(F, c, s)
            if self.lag is not None and self.m == 4:  # the heading module's torque turn
                torques_to_heading(self._u_act, c, s, self.ixy)
        P = F @ self.P @ F.T + self._Qw
        e = ya - x_pred
        Pxx = P[:NX, :NX]
        S_diag = Pxx.diagonal() + self._Rv
        z = np.concatenate([x_pred, dv])
        big = np.abs(e) > np.maximum(tun.gate * np.sqrt(S_diag), tun.gate_floor)
        if tun.max_rejected == 0 or not big.any():
            self.rejected[:] = 0
            PH = P[:, :NX]
            S = Pxx + self._Rv_diag
        else:
            reinit = big & (self.rejected >= tun.max_rejected)
            gated = big & ~reinit
            self.rejected = np.where(gated, self.rejected + 1, 0)
            self.counts["gated"] += int(gated.sum())
            self.counts["reinitialised"] += int(reinit.sum())
            if reinit.any():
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
        z = z + K @ e
        P = P - K @ PH.T
        P = 0.5 * (P + P.T)
        return self._finish(z, P, psi)

    def _finish(self, z: np.ndarray, P: np.ndarray, psi: float) -> np.ndarray:
        tun = self.tuning
        self.P = P
        self.x_hat = z[:NX]
        self.force = np.clip(z[NX:NX + 3], -tun.force_bound, tun.force_bound)
        self.torque = np.clip(z[NX + 3:], -tun.torque_bound, tun.torque_bound)
        self._psi = float(psi)
        return z[:NX].copy()


def _close(got: np.ndarray, want: np.ndarray) -> float:
    """Largest difference relative to the largest entry of ``want``."""
    scale = float(np.abs(want).max())
    return float(np.abs(got - want).max()) / scale if scale > 0 else float(np.abs(got).max())


@contextmanager
def _replayed(monkeypatch: pytest.MonkeyPatch) -> Iterator[dict[str, Any]]:
    """While active, every :meth:`BiasObserver.update` is also run through a
    :class:`_PlainFilter` from the same state and compared; yields the worst differences."""
    plain: dict[int, _PlainFilter] = {}
    worst: dict[str, Any] = {"steps": 0, "turned": 0, "gated": 0, "reinitialised": 0,
                             "x_hat": 0.0, "force": 0.0, "torque": 0.0, "d": 0.0, "P": 0.0}
    update = BiasObserver.update

    def both(self: BiasObserver, y: Any, u_prev: Any, psi: float, accel: Any = None) -> Any:
        ref = plain.setdefault(id(self), _PlainFilter(self))
        if self.x_hat is None:
            ref.reset()
        args = (np.array(y, float), np.array(u_prev, float), float(psi),
                None if accel is None else np.array(accel, float))
        turned = self.x_hat is not None and ref._cs(float(psi) - ref._psi) != (1.0, 0.0)
        want = ref.update(*args)
        got = update(self, *args)
        worst["steps"] += 1
        worst["turned"] += turned
        for key, a, b in (("x_hat", got, want), ("force", self.force, ref.force),
                          ("torque", self.torque, ref.torque), ("P", self.P, ref.P),
                          ("d", self.state_disturbance(psi), ref.state_disturbance(psi))):
            worst[key] = max(worst[key], _close(a, b))
        assert np.array_equal(self.rejected, ref.rejected)
        worst["gated"], worst["reinitialised"] = ref.counts["gated"], ref.counts["reinitialised"]
        return got

    monkeypatch.setattr(BiasObserver, "update", both)
    yield worst


def _assert_close(worst: dict[str, Any]) -> None:
    for key in ("x_hat", "force", "torque", "d", "P"):
        assert worst[key] <= REL, (key, worst[key])


def test_update_replays_the_monte_carlo_draws(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two 12 s perturbed draws (wind, gusts, a weak rotor, sensor noise): 480 updates, the
    heading frame turning on almost every step."""
    cfg = mc.MonteCarloConfig(runs=4, seed=2026)
    with _replayed(monkeypatch) as worst:
        rows = mc.run_chunk((cfg, "mpc_offset_free", [1, 2]))
    assert len(rows) == 2 and worst["steps"] == 480
    assert worst["turned"] >= 400
    _assert_close(worst)


def test_update_replays_a_turn_with_motor_lag_and_outliers(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A Crazyflie (72 ms motor lag, tilt model) in a constant push (0.3 m/s² sideways, a
    torque bias) turning from yaw 0 to 1 rad, a lasting 3 m jump of the measured y position
    for 6 samples (gated, then re-initialised) and single 1 m/s velocity spikes."""
    cf = vehicles.get("crazyflie2")

    def push(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0.01, -0.006, 0.004]), np.array([2e-6, -1e-6, 0.0])

    def outliers(t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        k = round(t / 0.02)
        x = x + rng.normal(scale=1e-3, size=NX)
        if 50 <= k < 56:
            x[Y] += 3.0
        if k in (120, 180):
            x[VY] += 1.0
        return x

    ref = Hover((0.0, 0.0, -1.0), yaw=1.0)
    x0 = np.zeros(NX)
    x0[POS] = (0.0, 0.0, -1.0)
    ctrl = OffsetFreeMPC(DecoupledMPC(cf, 0.02))
    assert ctrl.tilt_model and ctrl.bias is not None and ctrl.bias.lag is not None
    with _replayed(monkeypatch) as worst:
        res = simulate(Plant(cf, Actuators(motor_tau=cf.motor_tau)), ctrl, ref, x0, 5.0,
                       world=World(disturbance=push, measurement=outliers, seed=4))
    assert res.exit_reason.value == "completed"
    assert worst["steps"] == 250 and worst["turned"] >= 200
    assert worst["gated"] >= 5 and worst["reinitialised"] >= 1
    assert abs(float(res.x[-1, PSI]) - 1.0) < 0.05
    _assert_close(worst)


def test_rotate_list_is_the_heading_rotation() -> None:
    rng = np.random.default_rng(11)
    for _ in range(20):
        x = rng.normal(size=NX)
        psi = float(rng.uniform(-math.pi, math.pi))
        c, s = math.cos(psi), math.sin(psi)
        want = x.copy()
        rotate_state(want, c, s)
        got = x.tolist()
        rotate_list(got, c, s)
        assert got == want.tolist()  # bit for bit


def test_target_offsets_permutation_equals_the_scatter() -> None:
    """The closed-form offsets read as a permutation of the product equal the scatter into
    zeros, bit for bit (decoupled MPC, with and without the lag-aware selectors)."""
    rng = np.random.default_rng(5)
    for lag_aware in (False, True):
        ctrl = OffsetFreeMPC(DecoupledMPC(vehicles.get("crazyflie2"), 0.02,
                                          lag_aware=lag_aware))
        check = ctrl._check
        assert isinstance(check, TargetCheck)
        for _ in range(10):
            d = rng.normal(scale=1e-5, size=NX)
            got = check.offsets(d)
            assert got is not None
            z = check.M @ d
            off = np.zeros(16)
            off[check._dst] = z[check._src]
            assert np.array_equal(got[0], off[:NX]) and np.array_equal(got[1], off[NX:])


def test_a_copied_observer_continues_as_the_original() -> None:
    """A deep copy (or a pickled controller) carries its prediction matrix: both continue
    with the same estimates."""
    import copy
    import pickle

    cf = vehicles.get("crazyflie2")
    ctrl = OffsetFreeMPC(DecoupledMPC(cf, 0.02))
    obs = ctrl.bias
    assert obs is not None
    rng = np.random.default_rng(9)
    ys = [rng.normal(scale=1e-2, size=NX) for _ in range(30)]
    for k, y in enumerate(ys[:10]):
        obs.update(y, np.zeros(4), 0.05 * k)
    twins = [copy.deepcopy(obs), pickle.loads(pickle.dumps(obs))]
    for k, y in enumerate(ys[10:], start=10):
        want = obs.update(y, np.full(4, 1e-3), 0.05 * k)
        d = obs.state_disturbance(0.05 * k)
        for twin in twins:
            assert np.array_equal(twin.update(y, np.full(4, 1e-3), 0.05 * k), want)
            assert np.array_equal(twin.state_disturbance(0.05 * k), d)
