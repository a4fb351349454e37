"""The MPC on any vehicle: per-vehicle defaults, configurable boxes, clip warnings, the yaw
rule, tilt and drag feed-forward, and closed-loop runs on the presets."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from quadmpc import vehicles
from quadmpc.config import FieldError, MPCSettings, vehicle_overrides
from quadmpc.constraints import (
    limited_box,
    parse_limits,
    table_i_input_box,
    table_i_state_box,
    vehicle_input_box,
    vehicle_state_box,
)
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC
from quadmpc.control.mpc.clipping import ReferenceClippedWarning
from quadmpc.control.target import FlatTargets
from quadmpc.control.weights import vehicle_weights
from quadmpc.references import Circle, Helix, Hover
from quadmpc.sim import simulate
from quadmpc.vehicles.model import NX, PSI, THETA, VX, VZ, Quadrotor
from quadmpc.vehicles.params import QuadrotorParams

CF = vehicles.get("crazyflie2")


def _same(a, b):
    return (np.array_equal(a.lower, b.lower) and np.array_equal(a.upper, b.upper)
            and a.names == b.names)


def _fly(ctrl, ref, t_final, x0=None, params=None):
    x = np.zeros(NX) if x0 is None else np.asarray(x0, float)
    return simulate(Quadrotor(params or ctrl.params), ctrl, ref, x, t_final)


# ---------------------------------------------------------------- defaults per vehicle
def test_paper_vehicle_keeps_table1_and_identity_weights():
    c = DecoupledMPC()
    assert c.constraints == "table1" and c.weights == "paper" and not c.tilt_feedforward
    assert _same(c.state_box, table_i_state_box()) and _same(c.input_box, table_i_input_box())
    for mpc in c.mpcs.values():
        np.testing.assert_array_equal(mpc.Q, np.eye(mpc.n))
        np.testing.assert_array_equal(mpc.R, np.eye(1))


def test_other_vehicles_get_their_own_limits_and_weights():
    c = DecoupledMPC(CF, 0.02)
    assert c.constraints == "vehicle" and c.weights == "vehicle" and c.tilt_feedforward
    ibox = vehicle_input_box(CF)
    assert _same(c.input_box, ibox)
    assert _same(c.state_box, vehicle_state_box(CF, ibox))
    assert math.isinf(c.state_box.upper[PSI]) and math.isinf(c.state_box.lower[PSI])
    # lag-aware (the default here): the cap 1/(2 Ts), Q padded with 0 on the applied input
    w = vehicle_weights(CF, 0.02, state_box=c.state_box, input_box=c.input_box,
                        max_bandwidth=25.0)
    for name, mpc in c.mpcs.items():
        n = mpc.n - 1
        np.testing.assert_allclose(mpc.Q[:n, :n], w.Q[name], rtol=1e-12)
        assert not mpc.Q[n].any() and not mpc.Q[:, n].any()
        np.testing.assert_allclose(mpc.R, w.R[name], rtol=1e-12)
    blind = DecoupledMPC(CF, 0.02, lag_aware=False)
    w = vehicle_weights(CF, 0.02, state_box=c.state_box, input_box=c.input_box)
    for name, mpc in blind.mpcs.items():
        np.testing.assert_allclose(mpc.Q, w.Q[name], rtol=1e-12)
        np.testing.assert_allclose(mpc.R, w.R[name], rtol=1e-12)
    # explicit choices win; a float scales the design
    c2 = DecoupledMPC(CF, 0.02, Q=2.0, constraints="table1", weights="vehicle",
                      lag_aware=False)
    assert _same(c2.input_box, table_i_input_box())
    np.testing.assert_allclose(c2.mpcs["z"].Q, 2.0 * vehicle_weights(
        CF, 0.02, state_box=c2.state_box, input_box=c2.input_box).Q["z"], rtol=1e-12)
    assert CoupledMPC(CF, 0.02).weights == "vehicle"


def test_bad_choices_name_the_argument():
    with pytest.raises(ValueError, match="constraints must be one of"):
        DecoupledMPC(constraints="box")
    with pytest.raises(ValueError, match="weights must be one of"):
        DecoupledMPC(weights="bryson")
    with pytest.raises(ValueError, match="tilt_feedforward"):
        DecoupledMPC(tilt_feedforward="yes")  # type: ignore[arg-type]


def test_recommended_dt():
    assert vehicles.recommended_dt(QuadrotorParams()) == 0.05
    assert vehicles.recommended_dt(CF) == 0.02
    assert vehicles.is_paper_vehicle(QuadrotorParams().with_(m=1.2))
    assert not vehicles.is_paper_vehicle(vehicles.get("hummingbird"))


# ---------------------------------------------------------------- boxes
def test_limits_by_name_with_degrees_and_pairs():
    box = limited_box(table_i_state_box(), {"vx": 2.0, "psi_deg": 90, "z": [-3.0, 0.5]})
    i = box.names.index
    assert (box.lower[i("vx")], box.upper[i("vx")]) == (-2.0, 2.0)
    assert box.upper[i("psi")] == pytest.approx(math.pi / 2)
    assert (box.lower[i("z")], box.upper[i("z")]) == (-3.0, 0.5)
    assert box.upper[i("x")] == 5.0  # untouched
    with pytest.raises(ValueError, match="unknown key 'vx_deg'"):
        parse_limits({"vx_deg": 1}, box.names, "state_box")
    with pytest.raises(ValueError, match="lo <= 0 <= hi"):
        parse_limits({"z": [0.5, 1.0]}, box.names, "state_box")
    with pytest.raises(ValueError, match="given twice"):
        parse_limits({"psi": 1.0, "psi_deg": 30}, box.names, "state_box")
    c = DecoupledMPC(state_box={"vx": 2.0, "vy": 2.0}, input_box={"tau_z": 0.5})
    assert c.state_box.upper[VX] == 2.0 and c.input_box.upper[3] == 0.5


def test_settings_read_box_tables_and_round_trip():
    s = MPCSettings.from_dict({"state_box": {"theta_deg": 30, "phi_deg": 30, "vx": [-2, 2]},
                               "input_box": {"delta_ft": [-5, 8]}, "weights": "vehicle"})
    assert s.state_box["theta"] == pytest.approx((-math.pi / 6, math.pi / 6))
    assert MPCSettings.from_dict(s.to_dict()) == s
    kw = s.constructor_kwargs()
    c = DecoupledMPC(CF, 0.02, **kw)
    assert c.input_box.lower[0] == -5.0 and c.input_box.upper[0] == 8.0
    with pytest.raises(FieldError, match=r"controller\.mpc\.state_box: unknown key 'speed'"):
        MPCSettings.from_dict({"state_box": {"speed": 1}})
    with pytest.raises(FieldError, match=r"controller\.mpc\.state_box must be a table"):
        MPCSettings.from_dict({"state_box": 3})


def test_vehicle_overrides_replace_the_scenario_vehicle():
    from quadmpc.experiments.scenario import load_scenario

    sc = load_scenario("circle", vehicle_overrides("crazyflie2"))
    assert sc.params == CF and sc.dt == 0.02 and sc.motor_tau == CF.motor_tau
    ctrl = sc.build_controller()
    assert ctrl.constraints == "vehicle" and ctrl.weights == "vehicle"
    sc_b = load_scenario("circle", vehicle_overrides("bresciani"))
    assert sc_b.params == QuadrotorParams() and sc_b.dt == 0.05
    assert sc_b.build_controller().constraints == "table1"
    with pytest.raises(FieldError, match="must be one of"):
        vehicle_overrides("x500")


# ---------------------------------------------------------------- clip warnings, yaw
def test_a_clipped_reference_warns_once_and_is_counted():
    ctrl = DecoupledMPC(mode="preview")  # Table I: |v| <= 1 m/s
    ref = Circle(radius=3.0, omega=0.5)  # 1.5 m/s
    x0 = np.zeros(NX)
    x0[9] = 3.0
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = simulate(Quadrotor(), ctrl, ref, x0, 2.0)
    hits = [w for w in rec if issubclass(w.category, ReferenceClippedWarning)]
    assert len(hits) == 1
    msg = str(hits[0].message)
    assert "vy" in msg and "upper bound 1" in msg and "t=" in msg
    assert res.metrics["clipped_steps"] == len(res.status)  # every step clips
    assert ctrl.info.clipped and ctrl.info.clipped_steps == len(res.status)
    ctrl.reset()
    assert ctrl.clips.count == 0


def test_unclipped_runs_count_zero_and_do_not_warn():
    ctrl = DecoupledMPC()
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReferenceClippedWarning)
        res = simulate(Quadrotor(), ctrl, Hover((0.0, 0.0, -1.0)), np.zeros(NX), 1.0)
    assert res.metrics["clipped_steps"] == 0


@pytest.mark.parametrize("mode", ["paper", "preview"])
def test_one_yaw_rule_clip_then_nearest_heading(mode):
    """Both modes clip the reference yaw to the box first, then move the measured yaw to
    the equivalent heading nearest to it; they give the same yaw target and initial yaw."""
    ctrl = DecoupledMPC(mode=mode)  # yaw box ±45°
    x = np.zeros(NX)
    x[PSI] = 2 * math.pi + 0.1  # one turn plus 0.1 rad
    ref = Hover(yaw=math.radians(90))
    p = ctrl.plan(0.0, x, ref)  # plan() counts and warns nothing
    assert ctrl.clips.count == 0
    with pytest.warns(ReferenceClippedWarning, match="psi"):
        ctrl.step(0.0, x, ref)
    assert ctrl.clips.count == 1
    y_ref = p.x_ref[PSI] if p.x_ref.ndim == 1 else p.x_ref[0, PSI]
    assert y_ref == pytest.approx(math.pi / 4)
    assert p.x0[PSI] == pytest.approx(0.1)  # nearest to π/4, not 2π + 0.1


def test_paper_and_preview_agree_on_the_yaw_torque_at_a_clipped_heading():
    x = np.zeros(NX)
    x[PSI] = -3.0
    ref = Hover(yaw=3.0)
    u = {}
    for mode in ("paper", "preview"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ReferenceClippedWarning)
            u[mode] = DecoupledMPC(mode=mode).step(0.0, x, ref)
    # same sign (turning the short way to +45°... here 3 rad clipped to +π/4) and close
    assert np.sign(u["paper"][3]) == np.sign(u["preview"][3])
    assert abs(u["paper"][3] - u["preview"][3]) < 0.1


def test_crazyflie_settles_at_a_quarter_turn():
    ctrl = DecoupledMPC(params=CF, dt=0.02)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ReferenceClippedWarning)
        res = _fly(ctrl, Hover((0.0, 0.0, -0.5), yaw=math.pi / 2), 6.0)
    assert res.exit_reason.value == "completed"
    assert res.x[-1, PSI] == pytest.approx(math.pi / 2, abs=1e-3)
    assert res.metrics["clipped_steps"] == 0


# ---------------------------------------------------------------- feed-forward
def test_drag_enters_the_preview_targets():
    kx, kz = 0.02, 0.03
    prm = QuadrotorParams().with_(drag=(kx, kx, kz))
    K = 5
    pos = np.zeros((K, 3))
    vel = np.tile([1.0, 0.0, 0.5], (K, 1))
    acc = np.zeros((K, 3))
    out = FlatTargets(prm, 0.05, K).packed(pos, vel, acc, np.zeros(K), np.zeros(K))
    # steady flight at constant velocity: tilt and thrust balance the drag
    np.testing.assert_allclose(out[:, THETA], -kx * 1.0 / (prm.m * prm.g), rtol=1e-12)
    np.testing.assert_allclose(out[:, NX + 0], -kz * 0.5, rtol=1e-12)
    base = FlatTargets(QuadrotorParams(), 0.05, K).packed(pos, vel, acc, np.zeros(K),
                                                          np.zeros(K))
    assert base[0, THETA] == 0.0 and base[0, NX] == 0.0


@pytest.mark.parametrize("ref", [Circle(), Helix()], ids=["circle", "helix"])
def test_tilt_feedforward_steady_error_below_a_millimetre(ref):
    x0 = np.zeros(NX)
    x0[9] = 1.0
    res_off = simulate(Quadrotor(), DecoupledMPC(), ref, x0, 14.0)
    res_on = simulate(Quadrotor(), DecoupledMPC(tilt_feedforward=True), ref, x0, 14.0)
    for axis in ("x", "y", "z"):
        assert res_on.metrics["rmse_steady"][axis] < 1e-3
    assert res_off.metrics["rmse_steady"]["z"] > 2e-3  # the altitude sag it removes
    assert res_on.metrics["rmse_steady"]["z"] < 0.1 * res_off.metrics["rmse_steady"]["z"]


def test_drag_aware_targets_track_better_on_a_draggy_plant():
    prm = QuadrotorParams().with_(drag=(0.3, 0.3, 0.3))
    x0 = np.zeros(NX)
    x0[9] = 1.0
    kw = {"constraints": "table1", "weights": "paper", "tilt_feedforward": False}
    aware = simulate(Quadrotor(prm), DecoupledMPC(prm, **kw), Circle(), x0, 10.0)
    blind = simulate(Quadrotor(prm), DecoupledMPC(prm.with_(drag=(0.0, 0.0, 0.0)), **kw), Circle(),
                     x0, 10.0)
    assert aware.metrics["rmse_steady"]["xyz"] < 0.5 * blind.metrics["rmse_steady"]["xyz"]


# ---------------------------------------------------------------- presets in closed loop
@pytest.mark.parametrize("name", ["crazyflie2", "hummingbird"])
def test_presets_track_the_circle_with_their_motor_lag(name):
    prm = vehicles.get(name)
    x0 = np.zeros(NX)
    x0[9] = 1.0
    res = simulate(Quadrotor(prm), DecoupledMPC(prm, vehicles.recommended_dt(prm)), Circle(),
                   x0, 8.0)
    assert res.exit_reason.value == "completed"
    assert res.metrics["rmse_steady"]["xyz"] < 5e-3
    assert np.isfinite(res.x).all() and abs(res.x[:, VZ]).max() < 1.0


# ---------------------------------------------------------------- motor lag in the prediction
def test_lag_aware_prediction_is_on_by_default_when_the_lag_matters():
    assert DecoupledMPC(CF, 0.02).lag_aware  # 72 ms vs 20 ms
    assert not DecoupledMPC(CF.with_(motor_tau=0.001), 0.02).lag_aware  # < 0.1 Ts
    assert not DecoupledMPC().lag_aware and not DecoupledMPC(CF, 0.02, lag_aware=False).lag_aware
    with pytest.raises(ValueError, match=r"needs params\.motor_tau"):
        DecoupledMPC(lag_aware=True)
    with pytest.raises(ValueError, match="coupled MPC does not predict"):
        CoupledMPC(CF, 0.02, lag_aware=True)
    c = DecoupledMPC(CF, 0.02)
    assert c.stack is None and all(m.n == len(m.sub.state_indices) + 1
                                   for m in c.mpcs.values())


def test_lag_aware_tracks_the_applied_input_by_the_lag_law():
    c = DecoupledMPC(CF, 0.02)
    x = np.zeros(NX)
    x[9] = 0.05
    a = math.exp(-0.02 / CF.motor_tau)
    ua = np.zeros(4)
    for k in range(3):
        p = c.plan(0.02 * k, x, Hover())
        np.testing.assert_allclose(p.x0[NX:], ua, atol=1e-15)
        u = c.step(0.02 * k, x, Hover())
        ua = a * ua + (1 - a) * (u - np.array([CF.hover_thrust, 0, 0, 0]))
    c.reset()
    np.testing.assert_array_equal(c.plan(0.0, x, Hover()).x0[NX:], np.zeros(4))


def test_lag_aware_beats_lag_blind_on_a_72ms_plant():
    from quadmpc.control.weights import vehicle_weights

    x0 = np.zeros(NX)
    x0[9] = 1.0
    w = vehicle_weights(CF, 0.02, max_bandwidth=10.0)  # stiffer than the lag-blind cap
    rms = {}
    for lag in (False, True):
        res = _fly(DecoupledMPC(CF, 0.02, Q=w.Q, R=w.R, lag_aware=lag), Circle(), 8.0, x0)
        rms[lag] = (res.exit_reason.value, res.metrics["rmse"]["xyz"])
    assert rms[True][0] == "completed"
    assert rms[False][0] != "completed" or rms[False][1] > rms[True][1]
    # the defaults: lag-aware (cap 1/(2 Ts)) vs lag-blind (cap 1/(2 (tau + Ts)))
    aware = _fly(DecoupledMPC(CF, 0.02), Circle(), 8.0, x0).metrics["rmse"]["xyz"]
    blind = _fly(DecoupledMPC(CF, 0.02, lag_aware=False), Circle(), 8.0, x0)
    assert aware < blind.metrics["rmse"]["xyz"]


# ---------------------------------------------------------------- scaling
def test_scaled_dare_matches_the_unscaled_one_on_the_crazyflie():
    from quadmpc.control.mpc import LinearMPC

    c = DecoupledMPC(CF, 0.02, lag_aware=False)
    assert all(m.scaling is not None for m in c.mpcs.values())
    assert all(m.scaling is None for m in DecoupledMPC().mpcs.values())  # the paper's: as is
    for m in c.mpcs.values():
        plain = LinearMPC(m.A, m.B, 20, m.Q, m.R, m.state_box, m.input_box, scaling=False)
        np.testing.assert_allclose(m.P, plain.P, rtol=1e-7, atol=0.0)
        np.testing.assert_allclose(m.K, plain.K, rtol=1e-7, atol=1e-12 * abs(plain.K).max())
    with pytest.raises(ValueError, match="scaling must be"):
        LinearMPC(np.eye(1), np.eye(1), 2, 1.0, 1.0, *_boxes1(), scaling="yes")


def _scaled_vs_plain_moves(prm, dt, cls, **kw):
    """Max relative first-move difference, scaled QP vs unscaled, over 16 states (large and
    small offsets: QPs with active constraints and unconstrained optima), and the statuses."""
    from quadmpc.references import Circle

    a = cls(prm, dt, 20, scaling=True, **kw)
    b = cls(prm, dt, 20, scaling=False, **kw)
    rng = np.random.default_rng(7)
    worst, statuses = 0.0, set()
    for k in range(16):
        x = np.zeros(12)
        x[9:12] = rng.normal(size=3) * (0.05 if k % 2 else 1.5)
        x[6:9] = rng.normal(size=3) * 0.5
        x[0:2] = rng.normal(size=2) * 0.05
        x[2] = rng.normal()
        a.reset()
        b.reset()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ua, ub = a.step(0.3 * k, x, Circle()), b.step(0.3 * k, x, Circle())
        assert a.info.status == b.info.status == "ok"
        statuses |= {q.status for q in a.info.qps.values()}
        worst = max(worst, float(np.max(np.abs(ua - ub) / np.abs(ub).max())))
    return worst, statuses


@pytest.mark.parametrize(("vehicle", "kind"), [
    ("bresciani", "decoupled"), ("bresciani", "coupled"),  # the paper's vehicle has no lag
    ("crazyflie2", "decoupled"), ("crazyflie2", "decoupled_lag"), ("crazyflie2", "coupled")])
@pytest.mark.parametrize("mode", ["preview", "paper"])
def test_the_scaled_qp_gives_the_unscaled_first_moves(vehicle, kind, mode):
    from quadmpc.control.mpc import CoupledMPC

    prm = vehicles.get(vehicle)
    cls = CoupledMPC if kind == "coupled" else DecoupledMPC
    kw = {} if kind == "coupled" else {"lag_aware": kind == "decoupled_lag"}
    worst, statuses = _scaled_vs_plain_moves(prm, 0.05 if vehicle == "bresciani" else 0.02,
                                             cls, mode=mode, **kw)
    assert "solved" in statuses  # the QP itself was solved, not only the unconstrained optimum
    assert worst <= 1e-9


def test_scaling_conditions_the_crazyflies_qp():
    """The stacked (and the coupled) Crazyflie QP mixes thrust (0.1 N) and torques (mN·m):
    cond(H) 1.4e7 unscaled, 2.6e3 in the units of the input box."""
    from quadmpc.control.mpc import CoupledMPC
    from quadmpc.control.qp import ScaledQP

    c = DecoupledMPC(CF, 0.02, lag_aware=False)
    for m in (c.stack.mpc, CoupledMPC(CF, 0.02).mpc):
        assert isinstance(m.hard_solver, ScaledQP) and isinstance(m.solver, ScaledQP)
        nU = m.N * m.m
        cs = m.z_scale[:nU]
        np.testing.assert_array_equal(cs, np.tile(m.scaling.input, m.N))
        H, f, A, up, lo = m.qp_data(np.ones(12) * 0.1, np.zeros(12), np.zeros(4), soft=False)
        Hs, fs, As, ups, los = m.qp_data(np.ones(12) * 0.1, np.zeros(12), np.zeros(4),
                                         soft=False, as_solved=True)
        np.testing.assert_allclose(Hs, H * np.outer(cs, cs), rtol=1e-15)
        np.testing.assert_allclose(fs, f * cs, rtol=1e-15)
        np.testing.assert_allclose(ups[:nU], up[:nU] / cs, rtol=1e-15)
        np.testing.assert_allclose(los[:nU], lo[:nU] / cs, rtol=1e-15)
        # state rows in units of the state box: each row divided by its coordinate's scale
        rs = 1.0 / m.scaling.state[m.cd.sel % m.n]
        np.testing.assert_allclose(As[:rs.size], A[:rs.size] * rs[:, None] * cs[None, :],
                                   rtol=1e-15)
        np.testing.assert_allclose(np.linalg.inv(Hs) * np.outer(cs, cs), -m.cd.neg_Hinv,
                                   rtol=1e-9, atol=0.0)
        assert np.linalg.cond(H) > 1e6
        assert np.linalg.cond(Hs) < np.linalg.cond(H) / 1000
    # the paper's vehicle stays unscaled (its pinned numbers are those of the plain QP)
    paper = DecoupledMPC()
    assert paper.stack.mpc.scaling is None and not isinstance(paper.stack.mpc.hard_solver,
                                                              ScaledQP)
    np.testing.assert_array_equal(paper.stack.mpc.z_scale, 1.0)


def _boxes1():
    from quadmpc.constraints import Box

    return Box(np.array([-1.0]), np.array([1.0])), Box(np.array([-1.0]), np.array([1.0]))


# ---------------------------------------------------------------- command line
def test_cli_vehicle_flag(tmp_path, capsys):
    import json

    from quadmpc.cli import main

    out = tmp_path / "cf"
    assert main(["run", "circle", "--vehicle", "crazyflie2", "--duration", "1.0",
                 "--no-plot", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["settings"]["dt"] == 0.02 and m["settings"]["plant"]["motor_tau"] == 0.072
    assert m["settings"]["params"]["preset"] == "crazyflie2"
    assert m["settings"]["controller_settings"]["constraints"] == "auto"
    assert m["clipped_steps"] == 0 and "rmse_steady" in m
    assert main(["run", "circle", "--vehicle", "x500", "--no-plot",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "--vehicle must be one of" in capsys.readouterr().err
