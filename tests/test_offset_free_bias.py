"""The offset-free MPC's default observer (world-frame force, body-frame torque bias): closed
forms of its model, convergence while the vehicle turns, the vehicle-scaled tuning, the
innovation gate (a 100 m outlier), and 60 s flights of every vehicle preset."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quadmpc import Circle, Helix, Hover, QuadrotorParams, simulate, vehicles
from quadmpc.control.mpc import DecoupledMPC, OffsetFreeMPC
from quadmpc.control.mpc.observer import BiasObserver
from quadmpc.control.mpc.observer_model import disturbance_columns
from quadmpc.control.mpc.observer_tuning import (
    ObserverTuning,
    disturbance_scales,
    sensor_std,
    vehicle_tuning,
)
from quadmpc.linear import full_discrete
from quadmpc.vehicles.model import POS, X
from quadmpc.vehicles.plant import Actuators, Plant
from quadmpc.world import World
from quadmpc.world.disturbances import ModelMismatch, Perturbation, WeakMotor
from quadmpc.world.environment import perturbed_plant, perturbed_world
from quadmpc.world.forces import Wind

PRM = QuadrotorParams()
DT = 0.05


def _observer(params: QuadrotorParams = PRM, dt: float = DT, **kw: float) -> BiasObserver:
    sysd = full_discrete(params, dt)
    G_a, G_al = disturbance_columns(params, dt)
    return BiasObserver(sysd.A, sysd.B, G_a, G_al, vehicle_tuning(params, dt, **kw))


def test_disturbance_columns_are_the_zero_order_hold_images() -> None:
    G_a, G_al = disturbance_columns(PRM, DT)
    # a unit acceleration: Ts on the velocity, Ts²/2 on the position
    np.testing.assert_allclose(G_a[6:9], DT * np.eye(3), atol=1e-15)
    np.testing.assert_allclose(G_a[9:12], DT**2 / 2 * np.eye(3), atol=1e-15)
    assert np.all(G_a[:6] == 0)
    # a unit angular acceleration about y: q += Ts, θ += Ts²/2, vx −= g Ts³/6, x −= g Ts⁴/24
    col = G_al[:, 1]
    assert col[4] == pytest.approx(DT)
    assert col[1] == pytest.approx(DT**2 / 2)
    assert col[6] == pytest.approx(-PRM.g * DT**3 / 6)
    assert col[9] == pytest.approx(-PRM.g * DT**4 / 24)


def test_vehicle_tuning_scales_with_the_vehicle() -> None:
    for name in vehicles.names():
        p = vehicles.get(name)
        a_s, al_s = disturbance_scales(p)
        rotor = p.m * p.g / 4
        assert al_s[0] == pytest.approx(rotor * p.moment_arm / p.Ix)
        assert al_s[2] == pytest.approx(rotor * p.d / p.b / p.Iz)
        np.testing.assert_allclose(a_s, 0.25 * p.g)
        t = vehicle_tuning(p, 0.02, torque_time=0.5)
        np.testing.assert_allclose(t.torque_std, al_s * math.sqrt(0.02 / 0.5))
        np.testing.assert_allclose(t.torque_bound, al_s)
    np.testing.assert_allclose(sensor_std(0.05)[9:], 0.05)
    np.testing.assert_allclose(sensor_std(0.01)[:3], math.radians(0.2))


@pytest.mark.parametrize("kw", [{"dt": 0.0}, {"force_time": -1.0}, {"state_fraction": -0.1},
                                {"position_std": 0.0}, {"gate": math.nan}])
def test_tuning_rejects_bad_values(kw: dict) -> None:
    args = {"dt": DT, **kw}
    with pytest.raises(ValueError, match=next(iter(kw))):
        vehicle_tuning(PRM, args.pop("dt"), **args)


def test_tuning_rejects_bad_arrays() -> None:
    t = vehicle_tuning(PRM, DT)
    with pytest.raises(ValueError, match="measurement_std"):
        ObserverTuning(**{**t.__dict__, "measurement_std": np.ones(3)})
    with pytest.raises(ValueError, match="max_rejected"):
        ObserverTuning(**{**t.__dict__, "max_rejected": -1})


def test_body_torque_bias_is_constant_while_the_vehicle_turns() -> None:
    """A body-frame torque bias and a world force, the yaw sweeping 3 rad: the observer finds
    both (the per-axis filter sees the bias rotate)."""
    obs = _observer()
    sysd = full_discrete(PRM, DT)
    a = np.array([0.5, -0.3, 1.0])
    alpha = np.array([8.0, -5.0, 0.5])
    x = np.zeros(12)
    rng = np.random.default_rng(0)
    u = np.zeros(4)
    for k in range(200):
        psi = 3.0 * min(1.0, k / 100)
        obs.update(x, u, psi)
        u = rng.normal(scale=[0.1, 0.01, 0.01, 0.01])
        # truth in the heading frame at this yaw; the next sample's frame turns with it
        x = sysd.A @ x + sysd.B @ u + obs.G(psi) @ np.concatenate([a, alpha])
        psi_next = 3.0 * min(1.0, (k + 1) / 100)
        c, s = math.cos(psi_next - psi), math.sin(psi_next - psi)
        for i, j in ((0, 1), (3, 4)):
            x[i], x[j] = c * x[i] - s * x[j], s * x[i] + c * x[j]
    np.testing.assert_allclose(obs.force, a, atol=1e-3)
    np.testing.assert_allclose(obs.torque, alpha, atol=1e-2)
    assert obs.counts["gated"] == 0


def test_gate_rejects_an_outlier_and_accepts_a_lasting_change() -> None:
    obs = _observer()
    y = np.zeros(12)
    for _ in range(20):
        obs.update(y, np.zeros(4), 0.0)
    glitch = y.copy()
    glitch[X] = 100.0
    xh = obs.update(glitch, np.zeros(4), 0.0)
    assert abs(xh[X]) < 1e-9 and np.all(obs.force == 0) and obs.counts["gated"] == 1
    moved = y.copy()
    moved[X] = 5.0
    n = obs.tuning.max_rejected
    for _ in range(n):  # the glitch counted as the first of the rejections
        xh = obs.update(moved, np.zeros(4), 0.0)
    assert xh[X] == 5.0 and obs.counts["reinitialised"] == 1
    assert np.all(np.abs(obs.force) < 1e-9)


def test_one_100_m_outlier_does_not_throw_the_offset_free_mpc() -> None:
    """A 100 m position glitch at t = 2 s (no measurement guard in front): the run completes
    and tracks as without it."""
    ref = Circle()
    x0 = np.zeros(12)
    x0[POS] = ref.sample(0.0).position

    def outlier(t: float, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if abs(t - 2.0) < 1e-9:
            x = x.copy()
            x[X] += 100.0
        return x

    clean = simulate(Plant(PRM), OffsetFreeMPC(DecoupledMPC(PRM, DT)), ref, x0, 6.0)
    ctrl = OffsetFreeMPC(DecoupledMPC(PRM, DT))
    hit = simulate(Plant(PRM), ctrl, ref, x0, 6.0, world=World(measurement=outlier))
    assert hit.exit_reason.value == "completed"
    assert ctrl.bias is not None and ctrl.bias.counts["gated"] >= 1
    assert np.max(np.abs(hit.x - clean.x)) < 1e-6  # one position sample fewer (measured 1.3e-9 m)
    # what the gate prevents: the same filter without it follows the glitch (measured 2.7 m)
    ungated = OffsetFreeMPC(DecoupledMPC(PRM, DT),
                            tuning=dataclasses.replace(vehicle_tuning(PRM, DT), max_rejected=0))
    thrown = simulate(Plant(PRM), ungated, ref, x0, 6.0, world=World(measurement=outlier))
    assert np.abs(thrown.x[:, POS] - thrown.ref_position).max() > 1.0


def test_bias_observer_removes_the_offset_and_reports_physical_units() -> None:
    """Hover in wind (0.9 N, 0.3 N), 20 % heavier, a weak rotor at 80 %: zero offset, and the
    force estimate is the missing acceleration in m/s²."""
    world = Perturbation(wind=Wind((3.0, 1.0, 0.0)), mismatch=ModelMismatch(1.2),
                         weak_motor=WeakMotor(1, 0.8))
    ctrl = OffsetFreeMPC(DecoupledMPC(PRM, DT))
    ref = Hover((0.0, 0.0, -1.0))
    res = simulate(perturbed_plant(world, PRM), ctrl, ref, np.zeros(12), 15.0, DT,
                   world=perturbed_world(world))
    e = np.linalg.norm(res.x[:, POS] - res.ref_position, axis=1)
    assert res.exit_reason.value == "completed"
    assert np.mean(e[res.t >= 12.0]) < 1e-3
    m_p = 1.2 * PRM.m
    f = ctrl.force_estimate
    assert f[0] == pytest.approx(0.9 / m_p, rel=0.05)
    assert f[1] == pytest.approx(0.3 / m_p, rel=0.05)
    assert np.abs(ctrl.torque_estimate[:2]).max() > 1.0  # the weak rotor's roll/pitch torque


def test_constructor_rejects_mixed_settings() -> None:
    with pytest.raises(ValueError, match="observer"):
        OffsetFreeMPC(DecoupledMPC(PRM, DT), observer="kalman")
    with pytest.raises(TypeError, match="state_std"):
        OffsetFreeMPC(DecoupledMPC(PRM, DT), state_std=1e-2)
    with pytest.raises(ValueError, match=r"legacy.*removed"):
        OffsetFreeMPC(DecoupledMPC(PRM, DT), observer="legacy",
                      tuning=vehicle_tuning(PRM, DT))
    with pytest.raises(ValueError, match="not both"):
        OffsetFreeMPC(DecoupledMPC(PRM, DT), measurement_std=0.01,
                      tuning=vehicle_tuning(PRM, DT))


def _preset_flight(name: str, reference: object, t_final: float, dt: float) -> object:
    p = vehicles.get(name)
    ctrl = OffsetFreeMPC(DecoupledMPC(p, dt))
    x0 = np.zeros(12)
    x0[POS] = reference.sample(0.0).position  # type: ignore[attr-defined]
    return simulate(Plant(p, Actuators(motor_tau=p.motor_tau)), ctrl, reference, x0, t_final)


@pytest.mark.parametrize("name", ["crazyflie2", "hummingbird"])
def test_presets_fly_the_helix_with_the_defaults(name: str) -> None:
    res = _preset_flight(name, Helix(), 20.0, 0.05)
    assert res.exit_reason.value == "completed"  # type: ignore[attr-defined]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "ref"), [("crazyflie2", "helix"), ("hummingbird", "circle")])
def test_presets_fly_60_s_with_the_defaults_and_motor_lag(name: str, ref: str) -> None:
    """60 s at Ts = 0.02 s with the plant's motor lag (a setting that looks fine at 20 s can
    diverge later); the helix leaves the Table I position box after 50 s, so the error is
    judged before that."""
    res = _preset_flight(name, Circle() if ref == "circle" else Helix(), 60.0, 0.02)
    assert res.exit_reason.value == "completed"  # type: ignore[attr-defined]
    t = res.t  # type: ignore[attr-defined]
    e = np.linalg.norm(res.x[:, POS] - res.ref_position, axis=1)  # type: ignore[attr-defined]
    window = (t >= 10.0) & (t <= 45.0)
    assert np.all(np.isfinite(e)) and float(np.sqrt(np.mean(e[window] ** 2))) < 0.05


def test_lagged_input_model_closed_forms() -> None:
    from quadmpc.control.mpc.observer_model import lagged_input_model

    sysd = full_discrete(PRM, DT)
    A, B_act, B_cmd, a = lagged_input_model(PRM, DT, 1e-6)  # a negligible lag: plain ZOH
    np.testing.assert_allclose(A, sysd.A, atol=1e-12)
    np.testing.assert_allclose(B_act + B_cmd, sysd.B, rtol=1e-5, atol=1e-9)
    assert a == pytest.approx(0.0, abs=1e-12)
    _, B_act, B_cmd, a = lagged_input_model(PRM, DT, 0.072)
    assert a == pytest.approx(math.exp(-DT / 0.072))
    # steady input: act = cmd, and the lagged model's one-step effect equals the plain one
    np.testing.assert_allclose(B_act + B_cmd, sysd.B, rtol=1e-9, atol=1e-12)


def test_motor_lag_is_not_read_as_a_torque_bias() -> None:
    """Crazyflie (72 ms motor lag), no disturbance, a helix: the torque estimate stays a
    small fraction of its scale (the prediction follows the lag)."""
    p = vehicles.get("crazyflie2")
    res = _preset_flight("crazyflie2", Helix(), 6.0, 0.05)
    assert res.exit_reason.value == "completed"  # type: ignore[attr-defined]
    ctrl = OffsetFreeMPC(DecoupledMPC(p, 0.05))
    assert ctrl.bias is not None and ctrl.bias.lag is not None
    _, al_s = disturbance_scales(p)
    x0 = np.zeros(12)
    x0[POS] = Helix().sample(0.0).position
    simulate(Plant(p, Actuators(motor_tau=p.motor_tau)), ctrl, Helix(), x0, 6.0)
    assert np.all(np.abs(ctrl.torque_estimate) < 0.1 * al_s)


def test_factory_reads_the_observer_keys() -> None:
    from quadmpc.config.reader import Section
    from quadmpc.experiments.factory import build_controller

    ctrl = build_controller("mpc", Section({"offset_free": True}, "controller.mpc"), PRM, DT)
    assert isinstance(ctrl, OffsetFreeMPC) and ctrl.observer_kind == "bias"
    with pytest.raises(ValueError, match=r"controller.mpc.observer_kind = 'legacy'.*removed"):
        build_controller("mpc", Section({"offset_free": True, "observer_kind": "legacy"},
                                        "controller.mpc"), PRM, DT)
    with pytest.raises(ValueError, match="observer_kind"):
        build_controller("mpc", Section({"offset_free": True, "observer_kind": "ekf"},
                                        "controller.mpc"), PRM, DT)


def test_observer_settings_round_trip() -> None:
    from quadmpc.config import MPCSettings, ObserverSettings

    s = MPCSettings.from_dict({"offset_free": True, "observer_measurement_std": 0.02})
    assert s.observer == ObserverSettings("bias", measurement_std=0.02)
    assert MPCSettings.from_dict(s.to_dict()) == s
    with pytest.raises(ValueError, match="state_std tuned the removed legacy observer"):
        ObserverSettings(state_std=0.5)
    with pytest.raises(ValueError, match="removed"):
        ObserverSettings("legacy")
    assert ObserverSettings().constructor_kwargs() == {"observer": "bias"}
