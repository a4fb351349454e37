"""The offset-free MPC at large tilt and its fast step.

* The hover model's sideways acceleration is ``g θ``; the vehicle gets ``g tan θ`` (with the
  tilt feed-forward's thrust). The estimator predicts with the known difference
  (:func:`~quadmpc.control.mpc.observer_model.tilt_model_error`) and the MPC gets it with the
  force estimate, so the estimate is the real disturbance only.
* The step's shortcuts (LAPACK ``posv``, in-place rotations, the selectors' closed-form
  targets handed to ``set_disturbance``) reproduce the straightforward arithmetic to rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from quadmpc import Circle, Hover, QuadrotorParams, simulate, vehicles
from quadmpc.control.mpc import DecoupledMPC
from quadmpc.control.mpc.heading import torques_to_heading
from quadmpc.control.mpc.observer import BiasObserver
from quadmpc.control.mpc.observer_model import (
    disturbance_columns,
    lagged_input_model,
    tilt_model_error,
)
from quadmpc.control.mpc.observer_targets import TargetCheck, admissible
from quadmpc.control.mpc.observer_tuning import vehicle_tuning
from quadmpc.control.mpc.offset_free import OffsetFreeMPC
from quadmpc.experiments.factory import build_controller
from quadmpc.linear import full_discrete
from quadmpc.vehicles.model import PHI, POS, PSI, THETA, VEL
from quadmpc.vehicles.model import P as ROLL_RATE
from quadmpc.vehicles.model import Q as PITCH_RATE
from quadmpc.vehicles.plant import Actuators, Plant
from quadmpc.world.disturbances import Perturbation
from quadmpc.world.environment import perturbed_plant, perturbed_world
from quadmpc.world.forces import Wind

CF = vehicles.get("crazyflie2")


# ------------------------------------------------------------------ the thrust direction
def test_tilt_model_error_closed_forms() -> None:
    p = CF
    x = np.zeros(12)
    hover = p.hover_thrust
    np.testing.assert_allclose(tilt_model_error(hover, hover, x, x, p), 0.0, atol=1e-15)
    th = math.radians(22.0)
    x[THETA] = th  # pitched, yaw 0: the feed-forward's thrust m g / cos θ
    e = tilt_model_error(hover / math.cos(th), hover, x, x, p)
    assert e[0] == pytest.approx(-p.g * (math.tan(th) - th), rel=1e-12)  # 0.2 m/s² at 22°
    assert abs(e[0]) == pytest.approx(0.1967, abs=1e-4)
    assert e[1] == 0.0 and abs(e[2]) < 1e-14  # vertical: the feed-forward meets it exactly
    # without the feed-forward the lost vertical thrust is part of it
    assert tilt_model_error(hover, hover, x, x, p)[2] == pytest.approx(
        p.g * (1 - math.cos(th)), rel=1e-12)
    # at a heading ψ the body tilt points the thrust the same way as the heading-frame tilt
    xb = np.zeros(12)
    xb[PHI], xb[PSI] = 0.3, 0.7
    xh = xb.copy()
    xh[THETA], xh[PHI] = 0.3 * math.sin(0.7), 0.3 * math.cos(0.7)
    e = tilt_model_error(hover / math.cos(0.3), hover, xb, xh, p)
    a = p.g * math.tan(0.3)
    assert e[0] == pytest.approx(-a * math.sin(0.7) + p.g * xh[THETA], abs=1e-12)
    assert e[1] == pytest.approx(a * math.cos(0.7) - p.g * xh[PHI], abs=1e-12)


def test_tilt_model_defaults_follow_the_feed_forward() -> None:
    assert OffsetFreeMPC(DecoupledMPC(CF, 0.02, lag_aware=False)).tilt_model
    assert not OffsetFreeMPC(DecoupledMPC(QuadrotorParams(), 0.05)).tilt_model  # the paper's
    assert OffsetFreeMPC(DecoupledMPC(QuadrotorParams(), 0.05), tilt_model=True).tilt_model
    with pytest.raises(ValueError, match="tilt_model"):
        OffsetFreeMPC(DecoupledMPC(CF, 0.02), tilt_model="yes")  # type: ignore[arg-type]


def _trimmed_fast_circle() -> tuple[Circle, np.ndarray]:
    """The circle r = 1 m at 2 rad/s and a start on it in steady flight (≈ 22° of tilt)."""
    ref = Circle(radius=1.0, omega=2.0)
    s = ref.sample(0.0)
    x0 = np.zeros(12)
    x0[POS], x0[VEL] = s.position, s.velocity
    acc = np.asarray(s.acceleration)
    x0[THETA], x0[PHI] = math.atan2(-acc[0], CF.g), math.atan2(acc[1], CF.g)
    x0[PITCH_RATE] = ref.omega * x0[PHI]  # the tilt turns with the circle
    x0[ROLL_RATE] = -ref.omega * x0[THETA]
    return ref, x0


def test_crazyflie_fast_circle_completes() -> None:
    """The Crazyflie on the circle at 2 rad/s with the package's defaults, its motor lag in
    the plant: 12 s complete with a 3-D RMSE of 3 cm (measured 0.0298 m). Reading the
    ``g (tan θ − θ)`` the hover model leaves out as a turning force, the estimate and the
    MPC's answer to it grew into an oscillation that hit the tilt limit after 8.7 s."""
    ref, x0 = _trimmed_fast_circle()
    ctrl = build_controller("mpc", {"mode": "preview", "offset_free": True}, CF, 0.02)
    assert isinstance(ctrl, OffsetFreeMPC) and ctrl.tilt_model
    res = simulate(Plant(CF, Actuators(motor_tau=CF.motor_tau)), ctrl, ref, x0, 12.0)
    assert res.exit_reason.value == "completed"
    assert res.metrics["rmse"]["xyz"] < 0.05
    assert np.abs(ctrl.force_estimate).max() < 0.5  # no disturbance: a small estimate


def test_steady_tilt_is_offset_free_and_the_force_estimate_physical() -> None:
    """Hummingbird hovering in a 7 m/s wind (2.1 N of drag, 23° of tilt): zero offset, and
    the force estimate is the drag per unit mass; the observer alone, without the MPC
    getting the known error, would leave the MPC's g θ short of g tan θ (3 cm offset)."""
    p = vehicles.get("hummingbird")
    world = Perturbation(wind=Wind((7.0, 0.0, 0.0)))
    ctrl = OffsetFreeMPC(DecoupledMPC(p, 0.02, lag_aware=False))
    x0 = np.zeros(12)
    x0[POS] = (0.0, 0.0, -1.0)
    res = simulate(perturbed_plant(world, p), ctrl, Hover((0.0, 0.0, -1.0)), x0, 15.0, 0.02,
                   world=perturbed_world(world))
    assert res.exit_reason.value == "completed"
    e = res.x[:, POS] - res.ref_position
    assert np.abs(e[res.t >= 12.0]).max() < 1e-6
    assert math.degrees(res.x[-1, THETA]) == pytest.approx(-23.18, abs=0.05) or \
        math.degrees(abs(res.x[-1, THETA])) == pytest.approx(23.18, abs=0.05)
    assert ctrl.force_estimate[0] == pytest.approx(0.3 * 7.0 / p.m, rel=1e-6)


# ------------------------------------------------------------------ the fast arithmetic
def _rotation(c: float, s: float) -> np.ndarray:
    """(12, 12) rotation of (φ, θ) and (p, q) into a heading turned by (c, s)."""
    T = np.eye(12)
    for i, j in ((PHI, THETA), (ROLL_RATE, PITCH_RATE)):
        T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def _reference_update(obs: BiasObserver, st: dict, y: np.ndarray, up: np.ndarray, psi: float,
                      accel: np.ndarray | None) -> np.ndarray:
    """The filter step written out plainly (full matrices, scipy's solve)."""
    tun = obs.tuning
    if st["x"] is None:
        st.update(x=y.copy(), psi=psi)
        return y.copy()
    c, s = math.cos(st["psi"]), math.sin(st["psi"])
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    G = np.hstack([obs.G_a, obs.G_alpha @ Rz])
    F = np.eye(18)
    F[:12, :12], F[:12, 12:] = obs.A, G
    dv = np.concatenate([st["f"], st["t"]])
    B_act, B_cmd, a = obs.lag  # type: ignore[misc]
    xp = obs.A @ st["x"] + B_act @ st["u"] + B_cmd @ up + G @ dv
    st["u"] = a * st["u"] + (1 - a) * up
    if accel is not None:
        xp = xp + obs.G_a @ accel
    c, s = math.cos(psi - st["psi"]), math.sin(psi - st["psi"])
    T = _rotation(c, s)
    xp = T @ xp
    F[:12] = T @ F[:12]
    torques_to_heading(st["u"], c, s, obs.ixy)  # the lagged torques turn as torques
    P = F @ st["P"] @ F.T + obs._Qw
    e = y - xp
    big = np.abs(e) > np.maximum(tun.gate * np.sqrt(np.diag(P)[:12] + obs._Rv), tun.gate_floor)
    reinit = big & (st["rej"] >= tun.max_rejected)
    gated = big & ~reinit
    st["rej"] = np.where(gated, st["rej"] + 1, 0)
    z = np.concatenate([xp, dv])
    idx = np.flatnonzero(reinit)
    z[idx], e[idx] = y[idx], 0.0
    P[idx, :], P[:, idx] = 0.0, 0.0
    P[idx, idx] = obs._Rv[idx]
    use = np.flatnonzero(~gated & ~reinit)
    if use.size:
        S = P[np.ix_(use, use)] + np.diag(obs._Rv[use])
        K = scipy.linalg.solve(S, P[:, use].T, assume_a="pos").T
        z = z + K @ e[use]
        P = P - K @ P[:, use].T
        P = 0.5 * (P + P.T)
    st.update(P=P, x=z[:12], psi=psi, f=np.clip(z[12:15], -tun.force_bound, tun.force_bound),
              t=np.clip(z[15:], -tun.torque_bound, tun.torque_bound))
    return z[:12].copy()


def test_fast_update_matches_the_plain_filter() -> None:
    """200 updates with a turning heading, known accelerations, the motor lag, outliers
    (gated, then re-initialised): the state and estimates agree to 1e-12, the covariance to
    1e-13 of its largest entry."""
    p, dt = CF, 0.02
    A, B_act, B_cmd, a = lagged_input_model(p, dt, 0.072)
    G_a, G_al = disturbance_columns(p, dt)
    obs = BiasObserver(A, full_discrete(p, dt).B, G_a, G_al, vehicle_tuning(p, dt),
                       lag=(B_act, B_cmd, a))
    st = {"x": None, "psi": 0.0, "P": obs.P.copy(), "f": np.zeros(3), "t": np.zeros(3),
          "u": np.zeros(4), "rej": np.zeros(12, dtype=int)}
    rng = np.random.default_rng(7)
    y = np.zeros(12)
    for k in range(200):
        y = y + rng.normal(scale=1e-3, size=12)
        psi = 0.3 * math.sin(0.05 * k)
        y[PSI] = psi
        if 50 <= k < 56:
            y = y.copy()
            y[9] += 100.0  # a lasting 100 m jump: gated 4 times, then re-initialised
        up = rng.normal(scale=1e-3, size=4)
        acc = rng.normal(scale=0.1, size=3) if k % 3 else None
        want = _reference_update(obs, st, y, up, psi, acc)
        got = obs.update(y, up, psi, acc)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(obs.P, st["P"], rtol=0,
                                   atol=1e-13 * float(np.abs(st["P"]).max()))
        np.testing.assert_allclose(obs.force, st["f"], atol=1e-12)
        np.testing.assert_allclose(obs.torque, st["t"], atol=1e-12)
    assert obs.counts["gated"] >= 4 and obs.counts["reinitialised"] >= 1


def test_target_check_equals_the_selectors() -> None:
    """The closed-form targets handed to ``set_disturbance`` equal the selectors' own, and
    the prediction offsets they give equal those of the selectors' calls."""
    ctrl = OffsetFreeMPC(DecoupledMPC(CF, 0.02, lag_aware=False))
    mpc = ctrl.mpc
    rng = np.random.default_rng(3)
    for _ in range(20):
        d12 = rng.normal(scale=1e-4, size=12)
        off = ctrl._check.offsets(d12)
        assert off is not None
        parts = {n: d12[idx] for n, idx in ctrl._idx.items()}
        mpc.set_disturbance(dict(parts))
        want = (mpc.planner.x_off.copy(), mpc.planner.u_off.copy())
        np.testing.assert_allclose(off[0], want[0], rtol=0, atol=1e-15)
        np.testing.assert_allclose(off[1], want[1], rtol=0, atol=1e-15)
        mpc.set_disturbance(dict(parts), off)
        np.testing.assert_array_equal(mpc.planner.x_off, off[0])
    huge = np.full(12, 10.0)  # far outside the boxes: no closed form, the selectors decide
    assert ctrl._check.offsets(huge) is None and not ctrl._check.inside(huge)
    assert isinstance(ctrl._check, TargetCheck)


def test_lag_aware_mpc_gets_the_disturbance() -> None:
    """A lag-aware MPC's selectors have the applied input as a fifth state: the estimate is
    padded with zero there (it was rejected as the wrong size and dropped, scale 0)."""
    mpc = DecoupledMPC(CF, 0.05)
    assert mpc.lag_aware
    sel = mpc.mpcs["x"].selector
    d = np.array([1e-5, 0.0, 1e-4, 0.0])
    assert admissible(sel, d, 1)[1] == 1.0
    assert admissible(sel, d)[1] == 0.0  # the size the selector rejects
    ctrl = OffsetFreeMPC(mpc)
    ref = Hover((0.0, 0.0, -1.0))
    x0 = np.zeros(12)
    x0[POS] = (0.0, 0.0, -1.0)
    world = Perturbation(wind=Wind((0.1, 0.0, 0.0)))  # 0.03 N: 1 m/s² on 30 g
    simulate(perturbed_plant(world, CF), ctrl, ref, x0, 2.0, 0.05, world=perturbed_world(world))
    assert ctrl.info.disturbance_scale == {"x": 1.0, "y": 1.0, "z": 1.0, "yaw": 1.0}


def test_level_start_on_the_fast_circle_with_a_lag_aware_mpc() -> None:
    """Started level (no tilt) on the Crazyflie's circle at 2 rad/s: around a lag-aware MPC
    the offset-free MPC flies the 22° start transient (measured: 12 s, 0.035 m, the whole
    estimate used; before, the estimate was dropped as the wrong size); around an MPC that
    does not predict the 72 ms motor lag (what ``offset_free = true`` builds) it reaches the
    tilt limit within 2 s."""
    ref = Circle(radius=1.0, omega=2.0)
    s = ref.sample(0.0)
    x0 = np.zeros(12)
    x0[POS], x0[VEL] = s.position, s.velocity
    plant = Plant(CF, Actuators(motor_tau=CF.motor_tau))
    ctrl = OffsetFreeMPC(DecoupledMPC(CF, 0.02))
    res = simulate(plant, ctrl, ref, x0, 6.0)
    assert res.exit_reason.value == "completed"
    assert ctrl.info.disturbance_scale == {"x": 1.0, "y": 1.0, "z": 1.0, "yaw": 1.0}
    assert res.metrics["rmse"]["xyz"] < 0.1


def test_a_full_disturbance_vector_sets_what_the_per_subsystem_parts_set() -> None:
    import numpy as np

    from quadmpc.control.mpc import DecoupledMPC
    from quadmpc.references import Circle

    rng = np.random.default_rng(4)
    d12 = 1e-3 * rng.normal(size=12)
    a, b = DecoupledMPC(), DecoupledMPC()
    parts = {name: d12[list(m.sub.state_indices)] for name, m in a.mpcs.items()}
    off = (1e-3 * rng.normal(size=12), 1e-3 * rng.normal(size=4))
    a.set_disturbance(dict(parts), off, d12)
    b.set_disturbance(dict(parts), off)
    assert a.stack is not None and b.stack is not None
    np.testing.assert_array_equal(a.stack.d, b.stack.d)
    for da, db in zip(a.disturbances, b.disturbances, strict=True):
        np.testing.assert_array_equal(da, db)
    x = np.zeros(12)
    x[9] = 0.9
    np.testing.assert_array_equal(a.step(0.1, x, Circle()), b.step(0.1, x, Circle()))
    pa, pb = DecoupledMPC(mode="paper"), DecoupledMPC(mode="paper")
    pa.set_disturbance(dict(parts), off, d12)
    pb.set_disturbance(dict(parts), off)
    np.testing.assert_array_equal(pa.step(0.1, x, Circle()), pb.step(0.1, x, Circle()))
    bad = d12.copy()
    bad[0] = np.nan  # not finite: the entries are checked one by one, and refused
    parts_bad = {name: bad[list(m.sub.state_indices)] for name, m in a.mpcs.items()}
    import pytest
    with pytest.raises(ValueError, match="finite"):
        a.set_disturbance(parts_bad, off, bad)


def test_the_disturbance_vector_sets_what_the_parts_set() -> None:
    """``set_disturbance_vector`` is ``set_disturbance`` with the parts made on request: the
    same disturbances, stacked vector and steps (paper and preview mode); it refuses, changing
    nothing, what it does not apply to."""
    rng = np.random.default_rng(5)
    d12 = 1e-3 * rng.normal(size=12)
    off = (1e-3 * rng.normal(size=12), 1e-3 * rng.normal(size=4))
    x = np.zeros(12)
    x[9] = 0.9
    for mode in ("preview", "paper"):
        a, b = DecoupledMPC(mode=mode), DecoupledMPC(mode=mode)
        parts = {name: d12[list(m.sub.state_indices)] for name, m in a.mpcs.items()}
        assert a.set_disturbance_vector(d12, off)
        b.set_disturbance(dict(parts), off, d12)
        assert a.stack is not None and b.stack is not None
        np.testing.assert_array_equal(a.stack.d, b.stack.d)
        for da, db in zip(a.disturbances, b.disturbances, strict=True):
            np.testing.assert_array_equal(da, db)
        for k in range(3):
            np.testing.assert_array_equal(a.step(0.1 * k, x, Circle()),
                                          b.step(0.1 * k, x, Circle()))
    held = [d.copy() for d in a.disturbances if d is not None]
    bad = d12.copy()
    bad[3] = np.inf
    for refused in (bad, d12[:6], d12.astype(np.float32), list(d12)):
        assert not a.set_disturbance_vector(refused, off)  # type: ignore[arg-type]
    for d, h in zip([d for d in a.disturbances if d is not None], held, strict=True):
        np.testing.assert_array_equal(d, h)
    lag = DecoupledMPC(QuadrotorParams(motor_tau=0.03), 0.05, lag_aware=True)
    assert not lag.set_disturbance_vector(d12, off)


def test_offset_free_info_reports_the_disturbance_handed_on_whole() -> None:
    """When the offset-free MPC hands d̂ on as one vector, its record still lists it per
    subsystem, at scale 1, as the parts the MPC then holds."""
    mpc = DecoupledMPC()  # (no motor lag: not the lag-aware MPC)
    assert not mpc.lag_aware
    ctrl = OffsetFreeMPC(mpc)
    x = np.zeros(12)
    for k in range(5):
        x[9] = 0.01 * k
        ctrl.step(0.05 * k, x, Hover())
    det = ctrl.info
    assert det.disturbance_scale == {"x": 1.0, "y": 1.0, "z": 1.0, "yaw": 1.0}
    for name, d in zip(mpc.mpcs, mpc.disturbances, strict=True):
        assert d is not None
        assert det.disturbance[name] == d.tolist()
