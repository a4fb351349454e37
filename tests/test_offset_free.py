"""Offset-free MPC: the removed legacy observer fails loudly, and zero steady-state error
under constant wind and a 20 % mass error, against the plain MPC (paper and preview) and the PID."""

from __future__ import annotations

import io
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from quadmpc import Hover, QuadrotorParams, simulate
from quadmpc.cli import main
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, OffsetFreeMPC
from quadmpc.errors import ConfigError
from quadmpc.experiments.factory import available_controllers, build_controller
from quadmpc.experiments.scenario import load_scenario
from quadmpc.vehicles.model import POS
from quadmpc.world.disturbances import ModelMismatch, Perturbation
from quadmpc.world.environment import perturbed_plant, perturbed_world
from quadmpc.world.forces import Wind

PRM = QuadrotorParams()
DT = 0.05
REF = Hover((0.0, 0.0, -1.0))
# constant wind (0.9 N north, 0.3 N east with c = 0.3 N s/m) and a 20 % heavier vehicle
WORLD = Perturbation(wind=Wind((3.0, 1.0, 0.0)), mismatch=ModelMismatch(1.2))
T_FINAL = 15.0
T_STEADY = 12.0  # steady-state window: the last 3 s


def steady_error(ctrl: object) -> float:
    """Mean 3-D position error [m] over the last 3 s of a run in WORLD."""
    res = simulate(perturbed_plant(WORLD, PRM), ctrl, REF, np.zeros(12), T_FINAL, DT,  # type: ignore[arg-type]
                   world=perturbed_world(WORLD))
    assert res.exit_reason.value == "completed"
    e = np.linalg.norm(res.x[:, POS] - res.ref_position, axis=1)
    return float(np.mean(e[res.t >= T_STEADY]))


# ----------------------------------------------------------------------------- observer
def test_the_removed_legacy_observer_fails_naming_its_replacement() -> None:
    """``observer="legacy"``, its tuning keywords and its class fail loudly, each message
    naming what replaces it."""
    with pytest.raises(ValueError, match=r"removed.*observer='bias'"):
        OffsetFreeMPC(DecoupledMPC(PRM, DT), observer="legacy")
    for key in ("state_std", "disturbance_std"):
        with pytest.raises(TypeError, match=f"{key}.*tuning=ObserverTuning"):
            OffsetFreeMPC(DecoupledMPC(PRM, DT), **{key: 1e-2})
    with pytest.raises(ValueError, match="observer must be one of"):
        OffsetFreeMPC(DecoupledMPC(PRM, DT), observer="kalman")
    with pytest.raises(ImportError, match="BiasObserver"):
        from quadmpc.control.mpc import DisturbanceObserver  # noqa: F401
    import quadmpc.control.mpc as mpc_pkg
    assert "DisturbanceObserver" not in mpc_pkg.__all__
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = mpc_pkg.nothing  # type: ignore[attr-defined]


# ----------------------------------------------------------------------------- closed loop
def test_offset_free_mpc_removes_the_steady_state_error() -> None:
    """Constant wind + 20 % mass error: the plain MPC keeps an offset (paper and preview
    mode alike), the offset-free MPC drives it to ~0."""
    e_paper = steady_error(DecoupledMPC(PRM, DT, mode="paper"))
    e_preview = steady_error(DecoupledMPC(PRM, DT, mode="preview"))
    e_of = steady_error(OffsetFreeMPC(DecoupledMPC(PRM, DT, mode="preview")))
    e_of_paper = steady_error(OffsetFreeMPC(DecoupledMPC(PRM, DT, mode="paper")))
    assert e_paper > 0.5 and e_preview > 0.5  # ~2 m: mostly the sag from the extra weight
    assert e_of < 1e-3 and e_of_paper < 1e-3
    assert e_paper / e_of > 1000


def test_coupled_offset_free_mpc_removes_the_steady_state_error() -> None:
    e_plain = steady_error(CoupledMPC(PRM, DT))
    e_of = steady_error(OffsetFreeMPC(CoupledMPC(PRM, DT)))
    assert e_plain > 0.5
    assert e_of < 1e-3


NO_PID = pytest.mark.skipif("pid" not in available_controllers(),
                            reason="no PID in this installation")


@NO_PID
def test_pid_integrator_removes_the_mass_error_offset() -> None:
    """The PID's integrators remove the sag of a 20 % heavier vehicle (no wind)."""
    world = Perturbation(mismatch=ModelMismatch(1.2))
    pid = build_controller("pid", {"preset": "table3"}, PRM, DT)
    res = simulate(perturbed_plant(world, PRM), pid, REF, np.zeros(12), T_FINAL, DT,
                   world=perturbed_world(world))
    e = np.linalg.norm(res.x[:, POS] - res.ref_position, axis=1)
    e_pid = float(np.mean(e[res.t >= T_STEADY]))
    res = simulate(perturbed_plant(world, PRM), DecoupledMPC(PRM, DT, mode="paper"), REF,
                   np.zeros(12), T_FINAL, DT, world=perturbed_world(world))
    e = np.linalg.norm(res.x[:, POS] - res.ref_position, axis=1)
    e_paper = float(np.mean(e[res.t >= T_STEADY]))
    assert e_pid < 0.05
    assert e_paper / e_pid > 10


@NO_PID
def test_tuned_pid_integrator_removes_the_wind_and_mass_offset() -> None:
    """The PID's integrators remove a constant wind force plus a 20 % mass error.

    With the paper's Table III position gains the x/y cascade is unstable in our reading
    (docs/pid.md: spectral radius 1.026 at Ts = 0.05 s), so the wind test uses the stable
    ``tuned`` preset — the honest PID baseline; its slow integrator (KI = 0.5) needs ~30 s.
    """
    world, t_final = WORLD, 30.0
    res = simulate(perturbed_plant(world, PRM),
                   build_controller("pid", {"preset": "tuned"}, PRM, DT), REF,
                   np.zeros(12), t_final, DT, world=perturbed_world(world))
    e = np.linalg.norm(res.x[:, POS] - res.ref_position, axis=1)
    e_pid = float(np.mean(e[res.t >= t_final - 3.0]))
    e_paper = steady_error(DecoupledMPC(PRM, DT, mode="paper"))
    assert res.exit_reason.value == "completed"
    assert e_pid < 0.01
    assert e_paper / e_pid > 100


def test_estimate_matches_the_physical_disturbance() -> None:
    """At steady state d̂_z is the per-step effect of the missing thrust: the vehicle is 20 %
    heavier, so the nominal model under-predicts the z acceleration by g (1 − 1/1.2) plus the
    thrust deviation's gain error."""
    ctrl = OffsetFreeMPC(DecoupledMPC(PRM, DT))
    simulate(perturbed_plant(WORLD, PRM), ctrl, REF, np.zeros(12), T_FINAL, DT,
             world=perturbed_world(WORLD))
    d = ctrl.disturbance_estimate
    m_p = 1.2 * PRM.m
    # hover on the plant needs ft = m_p g: the model's deviation u = (m_p − m) g gives an
    # acceleration u / m; the plant gets g − m_p g / m_p = 0 → model error per step:
    a_err = -(m_p - PRM.m) * PRM.g / PRM.m  # true accel (0) − model accel (u/m·(−1)), NED
    assert d["z"][0] == pytest.approx(-a_err * DT, rel=0.02)
    # horizontal: wind force / plant mass = model error in the vx, vy rows
    assert d["x"][2] == pytest.approx(0.9 / m_p * DT, rel=0.02)
    assert d["y"][2] == pytest.approx(0.3 / m_p * DT, rel=0.02)
    ctrl.reset()
    assert all(np.all(v == 0) for v in ctrl.disturbance_estimate.values())


# ----------------------------------------------------------------------------- config and CLI
def test_offset_free_from_config_and_observer_keys() -> None:
    ctrl = load_scenario("hover", {"controller.mpc.offset_free": True,
                                   "controller.mpc.observer_measurement_std": 0.02}
                         ).build_controller()
    assert isinstance(ctrl, OffsetFreeMPC) and ctrl.observer_kind == "bias"
    assert ctrl.bias.tuning.measurement_std[9] == 0.02
    # the removed legacy observer and its keys: refused, naming the key and the replacement
    with pytest.raises(ConfigError, match=r"observer_kind = 'legacy'.*removed.*'bias'"):
        load_scenario("hover", {"controller.mpc.offset_free": True,
                                "controller.mpc.observer_kind": "legacy"}).build_controller()
    for key in ("observer_state_std", "observer_disturbance_std"):
        with pytest.raises(ConfigError, match=f"{key}.*observer_measurement_std"):
            load_scenario("hover", {"controller.mpc.offset_free": True,
                                    f"controller.mpc.{key}": 5e-3}).build_controller()
    assert isinstance(load_scenario("hover", {"controller.mpc.offset_free": True,
                                              "coupled": True}).build_controller().mpc,
                      CoupledMPC)
    with pytest.raises(ConfigError, match="observer_measurement_std"):
        load_scenario("hover", {"controller.mpc.offset_free": True,
                                "controller.mpc.observer_measurement_std": -1.0}
                      ).build_controller()
    with pytest.raises(ConfigError, match="observer_measurement_std"):  # only with offset_free
        load_scenario("hover", {"controller.mpc.observer_measurement_std": 0.02}
                      ).build_controller()


def test_cli_offset_free_flag(tmp_path: Path) -> None:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = main(["run", "hover", "--offset-free", "--duration", "1.0", "--no-plot",
                   "--out", str(tmp_path / "o")])
    assert rc == 0, err.getvalue()
    assert (tmp_path / "o" / "metrics.json").exists()


def test_info_records_the_estimate() -> None:
    ctrl = OffsetFreeMPC(DecoupledMPC(PRM, DT))
    ctrl.reset()
    x = np.zeros(12)
    ctrl.step(0.0, x, REF)
    ctrl.step(DT, x, REF)
    info = ctrl.info
    assert set(info.disturbance) == {"x", "y", "z", "yaw"}
    assert info.fallback == "none"
