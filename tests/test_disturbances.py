"""Disturbance, mismatch and sensor-noise models: closed forms first, then through simulate()."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from quadmpc import Actuators, Hover, Plant, Quadrotor, QuadrotorParams, World, simulate
from quadmpc.config.perturbation import perturbation_from_dict
from quadmpc.control.base import StepInfo
from quadmpc.errors import ConfigError
from quadmpc.vehicles.model import PSI, VX, VY, VZ, X, Y, Z
from quadmpc.world.disturbances import ModelMismatch, Perturbation, SensorNoise, WeakMotor
from quadmpc.world.environment import perturbed_plant, perturbed_world
from quadmpc.world.forces import ConstantDisturbance, DisturbanceSum, Wind


class Hold:
    """Open-loop controller: always the same absolute command."""

    def __init__(self, u: np.ndarray, dt: float = 0.05) -> None:
        self.u = np.asarray(u, float)
        self.dt = dt
        self.seen: list[np.ndarray] = []

    def reset(self) -> None:
        self.seen = []

    @property
    def info(self) -> StepInfo:
        return StepInfo()

    def step(self, t: float, x: np.ndarray, reference: object) -> np.ndarray:
        self.seen.append(np.array(x))
        return self.u.copy()


NOMINAL = QuadrotorParams()


# ----------------------------------------------------------------------------- wind
def test_wind_statistics_match_mean_and_gust_std() -> None:
    w = Wind(velocity=(3.0, -1.0, 0.0), gust_std=(1.0, 0.5, 0.2), gust_timescale=2.0, seed=4)
    t = np.arange(0.0, 4000.0, 0.05)
    v = w.wind_velocity(t)
    assert v.shape == (t.size, 3)
    np.testing.assert_allclose(v.mean(axis=0), [3.0, -1.0, 0.0], atol=0.05)
    np.testing.assert_allclose(v.std(axis=0), [1.0, 0.5, 0.2], rtol=0.05)
    # gusts are correlated over the timescale: lag-1-sample autocorrelation close to 1
    g = v[:, 0] - v[:, 0].mean()
    assert np.corrcoef(g[:-1], g[1:])[0, 1] > 0.95


def test_wind_is_seeded_and_deterministic() -> None:
    a = Wind((2.0, 0.0, 0.0), 1.0, seed=1)
    b = Wind((2.0, 0.0, 0.0), 1.0, seed=1)
    c = Wind((2.0, 0.0, 0.0), 1.0, seed=2)
    t = np.linspace(0, 20, 101)
    np.testing.assert_array_equal(a.wind_velocity(t), b.wind_velocity(t))
    assert np.max(np.abs(a.wind_velocity(t) - c.wind_velocity(t))) > 0.1
    # scalar and vector evaluation agree
    np.testing.assert_allclose(a.wind_velocity(3.3), a.wind_velocity(np.array([3.3]))[0])


def test_steady_wind_force_is_coefficient_times_velocity() -> None:
    w = Wind((4.0, -2.0, 1.0), gust_std=0.0, drag_coefficient=(0.3, 0.2, 0.1))
    F, T = w(7.0, np.zeros(12))
    np.testing.assert_allclose(F, [1.2, -0.4, 0.1])
    np.testing.assert_array_equal(T, 0.0)


def test_air_relative_drag_uses_wind_minus_velocity() -> None:
    w = Wind((4.0, 0.0, 0.0), drag_coefficient=0.5, air_relative=True)
    x = np.zeros(12)
    x[[VX, VY, VZ]] = [1.0, 2.0, -1.0]
    F, _ = w(0.0, x)
    np.testing.assert_allclose(F, 0.5 * np.array([3.0, -2.0, 1.0]))


def test_disturbance_sum_adds_forces_and_torques() -> None:
    a = ConstantDisturbance((1.0, 0.0, 0.0), (0.0, 0.1, 0.0))
    b = Wind((0.0, 2.0, 0.0), drag_coefficient=0.5)
    F, T = DisturbanceSum((a, b))(0.0, np.zeros(12))
    np.testing.assert_allclose(F, [1.0, 1.0, 0.0])
    np.testing.assert_allclose(T, [0.0, 0.1, 0.0])


@pytest.mark.parametrize("kwargs", [
    {"velocity": (1.0, math.nan, 0.0)},
    {"velocity": (1.0, 2.0)},
    {"gust_std": -1.0},
    {"gust_timescale": 0.0},
    {"drag_coefficient": math.inf},
    {"n_components": 0},
])
def test_wind_rejects_bad_values(kwargs: dict) -> None:
    with pytest.raises(ValueError, match="Wind"):
        Wind(**kwargs)


# ----------------------------------------------------------------------------- plant changes
def test_model_mismatch_scales_mass_and_inertia() -> None:
    p = ModelMismatch(1.2, (0.8, 1.1, 1.0)).apply(NOMINAL)
    assert p.m == pytest.approx(1.2 * NOMINAL.m)
    assert (p.Ix, p.Iy, p.Iz) == pytest.approx((0.8 * NOMINAL.Ix, 1.1 * NOMINAL.Iy, NOMINAL.Iz))
    assert p.b == NOMINAL.b and p.L == NOMINAL.L
    assert ModelMismatch().is_identity
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(ValueError, match="mass_scale"):
            ModelMismatch(bad)


def test_weak_motor_vector_and_validation() -> None:
    np.testing.assert_array_equal(WeakMotor(2, 0.7).vector(), [1.0, 1.0, 0.7, 1.0])
    for rotor, eff in ((4, 0.8), (-1, 0.8), (0, 0.0), (0, 1.2), (0, math.nan)):
        with pytest.raises(ValueError, match="WeakMotor"):
            WeakMotor(rotor, eff)


def test_constant_force_and_mass_mismatch_closed_form() -> None:
    """Nominal hover thrust on a heavier plant with a constant force: exact parabolas.

    a = F / m_p + (g − m_model g / m_p) along z (NED); RK4 integrates quadratics exactly.
    """
    pert = Perturbation(force=ConstantDisturbance((0.3, -0.2, 0.5)),
                        mismatch=ModelMismatch(1.25))
    plant = perturbed_plant(pert, NOMINAL, rotor_saturation=False)
    ctrl = Hold(Quadrotor(NOMINAL).hover_input())
    res = simulate(plant, ctrl, Hover(), np.zeros(12), 2.0, 0.05, world=perturbed_world(pert))
    m_p, g = 1.25 * NOMINAL.m, NOMINAL.g
    acc = np.array([0.3 / m_p, -0.2 / m_p, g - NOMINAL.m * g / m_p + 0.5 / m_p])
    t = res.t
    np.testing.assert_allclose(res.x[:, [X, Y, Z]], 0.5 * np.outer(t**2, acc), atol=1e-9)
    np.testing.assert_allclose(res.x[:, [VX, VY, VZ]], np.outer(t, acc), atol=1e-9)


def test_air_relative_drag_relaxes_velocity_to_wind() -> None:
    """With thrust = weight and drag c (w − v), v(t) = w (1 − exp(−c t / m))."""
    w = Wind((2.0, -1.0, 0.0), drag_coefficient=0.4, air_relative=True)
    pert = Perturbation(wind=w)
    ctrl = Hold(Quadrotor(NOMINAL).hover_input())
    res = simulate(perturbed_plant(pert, NOMINAL, rotor_saturation=False), ctrl, Hover(),
                   np.zeros(12), 5.0, 0.05, world=perturbed_world(pert))
    expect = np.outer(1 - np.exp(-0.4 * res.t / NOMINAL.m), [2.0, -1.0, 0.0])
    np.testing.assert_allclose(res.x[:, [VX, VY, VZ]], expect, atol=1e-7)


# ----------------------------------------------------------------------------- sensing
def test_sensor_noise_statistics_and_yaw_wrap() -> None:
    noise = SensorNoise(angle_std=0.01, rate_std=0.02, velocity_std=0.05, position_std=0.1)
    rng = np.random.default_rng(0)
    x = np.zeros(12)
    x[PSI] = math.pi - 1e-4  # noise pushes it across ±π: must come back wrapped
    samples = np.array([noise(0.0, x, rng) for _ in range(4000)])
    assert np.all(np.abs(samples[:, PSI]) <= math.pi)
    assert np.any(samples[:, PSI] < 0)  # some wrapped to the other side
    dev = samples - x
    dev[:, PSI] = np.angle(np.exp(1j * (samples[:, PSI] - x[PSI])))
    np.testing.assert_allclose(dev.std(axis=0), noise.std, rtol=0.06)
    np.testing.assert_allclose(dev.mean(axis=0), 0.0, atol=0.01)
    assert SensorNoise().is_zero
    with pytest.raises(ValueError, match="position_std"):
        SensorNoise(position_std=-1.0)


def test_sensor_noise_through_simulate_is_seeded() -> None:
    pert = Perturbation(noise=SensorNoise(position_std=0.05), seed=11)
    runs = []
    for seed in (11, 11, 12):
        ctrl = Hold(Quadrotor(NOMINAL).hover_input())
        world = replace(perturbed_world(pert), seed=seed)
        simulate(Quadrotor(NOMINAL), ctrl, Hover(), np.zeros(12), 0.5, 0.05, world=world)
        runs.append(np.array(ctrl.seen))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
    # the controller sees noise; the true state (zero, hovering) is unaffected
    assert np.std(runs[0][:, X]) > 0.01


# ----------------------------------------------------------------------------- config
def test_from_config_builds_every_part() -> None:
    pert = perturbation_from_dict(
        {"wind": [3.0, 0.0, 0.0], "gust_std": 0.5, "drag_coefficient": [0.3, 0.3, 0.1],
         "weak_motor": 2, "motor_effectiveness": 0.7, "noise_position": 0.01,
         "noise_angle_deg": 0.5, "seed": 9, "force": [0.0, 0.0, 0.2]},
        {"mass_scale": 1.2, "inertia_scale": [1.1, 0.9, 1.0]})
    assert pert.wind is not None and pert.wind.seed == 9
    np.testing.assert_allclose(pert.wind.drag_coefficient, [0.3, 0.3, 0.1])
    assert pert.weak_motor is not None and pert.weak_motor.rotor == 1
    assert pert.noise is not None
    assert pert.noise.angle_std == pytest.approx(math.radians(0.5))
    assert pert.mismatch.mass_scale == 1.2
    world, plant = perturbed_world(pert), perturbed_plant(pert, NOMINAL)
    assert world.disturbance is not None and world.measurement is not None
    assert world.seed == 9 and plant.motor_tau is None
    assert plant.actuators.effectiveness == (1.0, 0.7, 1.0, 1.0)
    assert plant.params.m == pytest.approx(1.2 * NOMINAL.m)
    assert perturbation_from_dict({}, {}).is_nominal


@pytest.mark.parametrize(("table", "key", "value"), [
    ("disturbance", "wind", [1.0, math.nan, 0.0]),
    ("disturbance", "wind", [1.0, 0.0]),
    ("disturbance", "gust_std", -0.1),
    ("disturbance", "gust_timescale", 0.0),
    ("disturbance", "weak_motor", 5),
    ("disturbance", "weak_motor", 1.5),
    ("disturbance", "motor_effectiveness", 1.5),
    ("disturbance", "motor_effectiveness", 0.0),
    ("disturbance", "seed", -1),
    ("disturbance", "air_relative", "yes"),
    ("disturbance", "windd", 1.0),
    ("mismatch", "mass_scale", 0.0),
    ("mismatch", "mass_scale", math.inf),
    ("mismatch", "inertia_scale", [1.0, -1.0, 1.0]),
    ("mismatch", "payload", 1.0),
])
def test_from_config_rejects_with_field_name(table: str, key: str, value: object) -> None:
    tables: dict[str, dict] = {"disturbance": {}, "mismatch": {}}
    tables[table][key] = value
    with pytest.raises(ConfigError, match=f"{table}.{key}"):
        perturbation_from_dict(tables["disturbance"], tables["mismatch"])


# ----------------------------------------------------------------------------- weak motor
def test_weak_motor_scales_the_delivered_thrust_of_one_rotor() -> None:
    """Applied input = M diag(e) clip(M⁻¹ u): the allocation does not know the weak rotor."""
    quad = Quadrotor(NOMINAL)
    u = quad.hover_input() + np.array([0.5, 0.01, -0.02, 0.003])
    weak = WeakMotor(1, 0.7)
    ctrl = Hold(u)
    res = simulate(Plant(quad, Actuators(effectiveness=weak.vector())), ctrl, Hover(),  # type: ignore[arg-type]
                   np.zeros(12), 0.2, 0.05)
    w = np.clip(quad.mixing_inverse @ u, 0.0, NOMINAL.omega_max**2)
    expect = quad.mixing @ (weak.vector() * w)
    np.testing.assert_allclose(res.u_applied, np.tile(expect, (res.u_applied.shape[0], 1)),
                               rtol=1e-12)
    assert res.u_applied[0, 0] < u[0]  # less thrust than commanded
    # the same with motor lag: the rotors converge to the same delivered input
    lagged = Plant(quad, Actuators(effectiveness=weak.vector(), motor_tau=0.02))  # type: ignore[arg-type]
    res = simulate(lagged, Hold(u), Hover(), np.zeros(12), 1.0, 0.05)
    np.testing.assert_allclose(res.u_applied[-1], expect, rtol=1e-6)
    with pytest.raises(ValueError, match="rotor_effectiveness"):
        Actuators(effectiveness=(1.0, 1.2, 1.0, 1.0))


def test_perturbation_drives_simulate_end_to_end() -> None:
    """Every part of a Perturbation reaches the simulator through its plant and world."""
    pert = Perturbation(wind=Wind((2.0, 0.0, 0.0), gust_std=0.5, seed=2),
                        mismatch=ModelMismatch(1.1), weak_motor=WeakMotor(0, 0.8),
                        motor_tau=0.03, noise=SensorNoise(position_std=0.01), seed=5)
    assert perturbed_plant(pert, NOMINAL).motor_tau == 0.03 and perturbed_world(pert).seed == 5
    runs = [simulate(perturbed_plant(pert, NOMINAL), Hold(Quadrotor(NOMINAL).hover_input()),
                     Hover(), np.zeros(12), 1.0, 0.05, world=perturbed_world(pert))
            for _ in range(2)]
    np.testing.assert_array_equal(runs[0].x, runs[1].x)  # seeded: exactly repeatable
    assert runs[0].rotor_speeds is not None
    assert runs[0].x[-1, X] > 0.0  # pushed north by the wind
    d = pert.describe()
    assert d["mass_scale"] == 1.1 and d["weak_motor"]["effectiveness"] == 0.8


@pytest.mark.parametrize("motor_tau", [None, 0.03])
def test_perturbed_plant_and_world_fly_like_their_parts(motor_tau: float | None) -> None:
    """``perturbed_plant``/``perturbed_world`` equal the Plant and World built by hand from
    ``pert.plant()``, the weak motor, the lag and the sensing."""
    from quadmpc.control.lqr import LQRController

    pert = Perturbation(
        wind=Wind((2.0, 1.0, 0.0), (0.4, 0.4, 0.2), 2.0, 0.3, True, 3),
        force=ConstantDisturbance((0.1, 0.0, 0.0), (0.0, 0.0, 1e-4)),
        mismatch=ModelMismatch(1.1, (0.9, 1.1, 1.0)), weak_motor=WeakMotor(1, 0.85),
        motor_tau=motor_tau, noise=SensorNoise(0.002, 0.01, 0.02, 0.01), seed=12)
    x0 = np.zeros(12)
    x0[Z] = -1.0
    quad = pert.plant(NOMINAL)
    tau = motor_tau if motor_tau is not None else quad.params.motor_tau
    by_hand = Plant(quad, Actuators(True, (1.0, 0.85, 1.0, 1.0), tau))
    world = World(pert.disturbance(), pert.measurement(), 12)
    old = simulate(by_hand, LQRController(NOMINAL), Hover((0.0, 0.0, -1.0)), x0, 3.0,
                   world=world)
    new = simulate(perturbed_plant(pert, NOMINAL), LQRController(NOMINAL),
                   Hover((0.0, 0.0, -1.0)), x0, 3.0, world=perturbed_world(pert))
    assert old.exit_reason.value == "completed" and old.t.size == 61
    assert np.array_equal(old.x, new.x) and np.array_equal(old.u_cmd, new.u_cmd)


def test_wind_tables_are_reused_only_for_the_same_wind_and_times() -> None:
    from quadmpc.world import environment as w

    w.clear_wind_tables()
    a = w.World(Wind((1.0, 2.0, 0.0), 0.5, 2.0, 0.3, True, 4)).forcing(30, 0.05, 5)
    b = w.World(Wind((1.0, 2.0, 0.0), 0.5, 2.0, 0.3, True, 4)).forcing(30, 0.05, 5)
    assert a is not None and b is not None and len(a.tables) == len(b.tables) == 1
    assert a.tables[0] is b.tables[0] and len(w._TABLES) == 1
    fresh = Wind((1.0, 2.0, 0.0), 0.5, 2.0, 0.3, True, 4)
    times = w.stage_times(30, 0.05, 5)
    assert a.tables[0].table == dict(zip(times.tolist(), fresh.wind_velocity(times).tolist(),
                                         strict=True))
    for other in (Wind((1.0, 2.0, 0.0), 0.5, 2.0, 0.3, True, 5),
                  Wind((1.0, 2.0, 0.0), 0.6, 2.0, 0.3, True, 4),
                  Wind((1.0, 2.0, 0.1), 0.5, 2.0, 0.3, True, 4),
                  Wind((1.0, 2.0, 0.0), 0.5, 2.5, 0.3, True, 4),
                  Wind((1.0, 2.0, 0.0), 0.5, 2.0, 0.3, True, 4, 12)):
        c = w.World(other).forcing(30, 0.05, 5)
        assert c is not None and c.tables
        assert c.tables[0].table != a.tables[0].table
    d = w.World(fresh).forcing(31, 0.05, 5)
    assert d is not None and d.tables
    assert len(d.tables[0].table) > len(a.tables[0].table)
    assert len(w._TABLES) == 7
    for seed in range(w.TABLE_CACHE_SIZE + 3):
        w.World(Wind((1.0, 0.0, 0.0), 0.2, 2.0, 0.3, True, 100 + seed)).forcing(5, 0.05, 5)
    assert len(w._TABLES) == w.TABLE_CACHE_SIZE
    w.clear_wind_tables()
    assert not w._TABLES


def test_sensor_noise_is_x_plus_sigma_n_with_yaw_wrapped_bit_for_bit() -> None:
    """The noise model on floats gives ``x + σ ⊙ n`` with ``wrap_angle`` on ψ exactly (random
    states, yaw on and around ±π and far outside), the same stream for the same seed."""
    from quadmpc.vehicles.model import PSI, wrap_angle

    noise = SensorNoise(angle_std=0.02, rate_std=0.05, velocity_std=0.1, position_std=0.2)
    rng_a, rng_b, draw = np.random.default_rng(4), np.random.default_rng(4), \
        np.random.default_rng(5)
    yaws = [math.pi, -math.pi, 0.0, -0.0, 3 * math.pi, -7.5, 40.0, math.nextafter(math.pi, 4)]
    for k in range(400):
        x = draw.normal(0, 2, 12)
        x[PSI] = yaws[k] if k < len(yaws) else draw.uniform(-20, 20)
        got = noise(0.0, x, rng_a)
        want = x + noise.std * rng_b.standard_normal(12)
        want[PSI] = float(wrap_angle(want[PSI]))
        assert got.tobytes() == want.tobytes(), k


def test_sim_kwargs_is_removed_naming_the_plant_and_world() -> None:
    with pytest.raises(TypeError, match=r"perturbed_plant\(perturbation, params\).*"
                                        r"perturbed_world\(perturbation\)"):
        Perturbation(seed=3).sim_kwargs()
