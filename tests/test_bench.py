"""Benchmark harness: timing statistics, interleaving, contenders, the simulator's fast path,
and one `quadmpc bench --quick` run checked for completeness and first-move agreement.

Nothing here asserts a timing: speed is what the benchmark reports, not what tests check.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from patience import patience
from quadmpc import Circle, Hover, LQRController, Quadrotor, QuadrotorParams, World, simulate
from quadmpc.benchmarking import (
    CONFIGS,
    PEERS,
    BenchConfig,
    peers_casadi,
    peers_cvxpy,
    peers_dompc,
    suite,
)
from quadmpc.benchmarking.contenders import BareDAQP, ControllerReplay, LQRLaw
from quadmpc.benchmarking.peers_qp import PreparedQPPeer
from quadmpc.benchmarking.problems import (
    RecordedRun,
    body_input,
    capture_plans,
    capture_qp_inputs,
    qp_specs,
    record_run,
)
from quadmpc.benchmarking.targets import evaluate_targets
from quadmpc.benchmarking.throughput import profile_breakdown, project_runs
from quadmpc.benchmarking.timing import interleave, summarize, time_calls
from quadmpc.cli import main
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC
from quadmpc.experiments.scenario import load_scenario
from quadmpc.vehicles.model import PHI, PSI, TAUX, TAUY, THETA, P, Q

HAVE_PEERS = all(importlib.util.find_spec(m) is not None for m in ("cvxpy", "casadi",
                                                                     "do_mpc"))
HAVE_QP = all(importlib.util.find_spec(m) is not None for m in ("osqp", "proxsuite"))


# ------------------------------------------------------------------ timing statistics
def test_summarize_gives_median_and_p99_in_microseconds() -> None:
    s = summarize(np.arange(1, 101) * 1e-6)  # 1 … 100 µs
    assert s.median_us == pytest.approx(50.5)
    assert s.p99_us == pytest.approx(99.01)
    assert (s.min_us, s.max_us, s.n) == (pytest.approx(1.0), pytest.approx(100.0), 100)
    assert s.to_dict()["median"] == s.median_us


@pytest.mark.parametrize("bad", [[], [1e-6, float("nan")]])
def test_summarize_rejects_empty_or_non_finite_samples(bad: list[float]) -> None:
    with pytest.raises(ValueError, match=r"summarize|finite"):
        summarize(bad)


class _Counter:
    def __init__(self, name: str, log: list[str]) -> None:
        self.name = name
        self.log = log
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1
        self.log.append(self.name)

    def step(self, k: int) -> np.ndarray:
        return np.full(4, float(k))


def test_interleave_rotates_the_order_and_times_every_call() -> None:
    log: list[str] = []
    cs = [_Counter("a", log), _Counter("b", log), _Counter("c", log)]
    times, cpu, moves = interleave(cs, 5, 3)
    assert log == ["a", "b", "c", "b", "c", "a", "c", "a", "b"]
    assert all(times[c.name].shape == (15,) and cpu[c.name].shape == (15,) for c in cs)
    assert all(np.all(times[c.name] >= 0) for c in cs)
    np.testing.assert_array_equal(moves["b"][:, 0], np.arange(5.0))
    with pytest.raises(ValueError, match="distinct"):
        interleave([cs[0], cs[0]], 2, 1)
    with pytest.raises(ValueError, match="n must be"):
        time_calls(lambda k: k, 0)


# ------------------------------------------------------------------ the simulator's fast path
class _NumpyPlant(Quadrotor):
    """Overrides f (with the same function), which turns the scalar fast path off."""

    def f(self, x: Any, u: Any) -> np.ndarray:
        return super().f(x, u)


def _wind(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([0.3 * math.sin(t), -0.2, 0.1]),
            np.array([1e-3, -2e-3, 5e-4 * x[PSI]]))


@pytest.mark.parametrize("disturbance", [None, _wind])
def test_fast_integrator_is_bit_identical_to_the_numpy_path(disturbance: Any) -> None:
    x0 = Quadrotor().hover_state()
    x0[PHI] = math.radians(25.0)
    x0[PSI] = 0.4
    fast = simulate(Quadrotor(), LQRController(), Circle(), x0, 4.0, world=World(disturbance))
    slow = simulate(_NumpyPlant(), LQRController(), Circle(), x0, 4.0, world=World(disturbance))
    np.testing.assert_array_equal(fast.x, slow.x)
    np.testing.assert_array_equal(fast.u_applied, slow.u_applied)


def test_fast_integrator_with_motor_lag_agrees_to_rounding() -> None:
    prm = QuadrotorParams(motor_tau=0.03)
    x0 = Quadrotor(prm).hover_state()
    x0[PHI] = math.radians(20.0)
    a = simulate(Quadrotor(prm), LQRController(prm), Hover((0, 0, -1)), x0, 3.0)
    b = simulate(_NumpyPlant(prm), LQRController(prm), Hover((0, 0, -1)), x0, 3.0)
    assert a.rotor_speeds is not None and b.rotor_speeds is not None
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-11)
    np.testing.assert_allclose(a.rotor_speeds, b.rotor_speeds, rtol=1e-12)


def test_fast_integrator_turns_an_overflowing_state_into_a_clean_stop() -> None:
    def blow_up(t: float, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (np.full(3, np.inf) if t > 0.2 else np.zeros(3)), np.zeros(3)

    q = Quadrotor()
    res = simulate(q, LQRController(), Hover(), q.hover_state(), 2.0, world=World(blow_up))
    assert res.exit_reason.value == "non_finite_state"
    assert np.all(np.isfinite(res.x))


# ------------------------------------------------------------------ contenders
@pytest.fixture(scope="module")
def circle_run() -> Any:
    sc = load_scenario("circle")
    ctrl = DecoupledMPC(sc.params, sc.dt, 20, mode="preview")
    return sc, ctrl, record_run(sc, ctrl, 12)


def test_replay_and_bare_solver_reproduce_the_closed_loop_commands(circle_run: Any) -> None:
    sc, ctrl, run = circle_run
    assert run.steps == 12 and run.x.shape == (12, 12)
    plans = capture_plans(ctrl, run)
    inputs = capture_qp_inputs(ctrl, run, plans)
    assert [len(s) for s in inputs] == [4] * 12
    assert [i.name for i in inputs[0]] == [s.name for s in qp_specs(ctrl)]
    u_bar = np.array([sc.params.hover_thrust, 0, 0, 0])
    bare = BareDAQP("bare", ctrl, plans, inputs, u_bar)
    # the bare floor times the QP the step solves: the one stacked QP (80 variables)
    assert len(bare.primary) == 1 and ctrl.stack is not None
    assert bare.primary[0][0] is ctrl.stack.mpc
    assert bare.data[0][0][0][0].shape == (80, 80) and len(bare.backup) == 4
    contenders = [ControllerReplay("quadmpc", ctrl, run), bare,
                  BareDAQP("cold", ctrl, plans, inputs, u_bar, cold=True)]
    if HAVE_QP:
        contenders += [PreparedQPPeer("osqp", "osqp", ctrl, plans, inputs, u_bar),
                       PreparedQPPeer("prox", "proxsuite", ctrl, plans, inputs, u_bar)]
    _, _, moves = interleave(contenders, run.steps, 1)
    # the replay is the closed loop itself: same states, same commands
    sim = simulate(Quadrotor(sc.params), ctrl, sc.reference, sc.x0, 12 * sc.dt)
    np.testing.assert_allclose(moves["quadmpc"], sim.u_cmd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(moves["bare"], moves["quadmpc"], atol=1e-9)
    np.testing.assert_allclose(moves["cold"], moves["quadmpc"], atol=1e-9)
    if HAVE_QP:
        np.testing.assert_allclose(moves["osqp"], moves["quadmpc"], atol=1e-4)
        np.testing.assert_allclose(moves["prox"], moves["quadmpc"], atol=1e-6)


def test_plan_is_what_the_step_solves(circle_run: Any) -> None:
    _, ctrl, run = circle_run
    for k in (0, 5, 11):
        p = ctrl.plan(float(run.t[k]), run.x[k], run.reference)
        assert p.x0.shape == (12,) and p.x_ref.shape == (21, 12) and p.u_ref.shape == (20, 4)
        u = ctrl.step(float(run.t[k]), run.x[k], run.reference)
        U = ctrl.stack.mpc.solve(p.x0, p.x_ref, p.u_ref).command  # type: ignore[union-attr]
        np.testing.assert_allclose(u, ctrl.frame.command_to_body(ctrl._ubar + U), atol=1e-12)


def test_monte_carlo_projection_counts_fixed_costs_once() -> None:
    entry = {"fixed_s": 4.0, "run_wall_s_mean": 0.01}
    assert project_runs(entry, 2, 1000) == pytest.approx(4.0 + 1000 * 0.01 / 2)
    assert project_runs(entry, 1, 1000, 20.0) == pytest.approx(4.0 + 1000 * 0.2)

def test_lqr_law_is_the_unsaturated_lqr_controller_at_zero_heading() -> None:
    prm = QuadrotorParams()
    rng = np.random.default_rng(3)
    x = rng.normal(scale=0.2, size=(5, 12))
    x[:, PSI] = 0.0  # at zero heading the controller's heading-frame rotation is the identity
    ref = Circle()
    run = RecordedRun(np.arange(5) * 0.05, x, ref, "custom", "completed", 0.0, 0, 0)
    lqr = LQRController(prm, 0.05, input_box=None)
    law = LQRLaw("lqr", lqr.K, run, np.array([prm.hover_thrust, 0, 0, 0]), prm.g)
    for k in range(5):
        np.testing.assert_allclose(law.step(k), lqr.step(run.t[k], run.x[k], ref), atol=1e-12)


def test_missing_peers_are_named_with_the_install_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None)
    for msg in (peers_cvxpy.missing("OSQP"), peers_casadi.missing("ipopt"),
                peers_dompc.missing("ipopt")):
        assert msg is not None and "pip install quadmpc[bench]" in msg


def test_benchmark_reports_missing_peers_as_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(suite, "_peer_missing",
                        lambda name: "cvxpy is not installed (pip install quadmpc[bench])")
    res = suite._bench_config(BenchConfig.quick_config(steps=3, repeats=1),
                              "coupled_paper", lambda _m: None)
    assert set(res["skipped"]) == set(PEERS)
    assert all("pip install quadmpc[bench]" in v for v in res["skipped"].values())
    assert set(res["contenders"]) == {"quadmpc", "daqp_bare", "daqp_cold", "lqr_law"}
    assert res["speedup_vs_cvxpy"] == {} and res["ratio_to_bare_solver"] > 0


def test_bench_config_validates_its_fields() -> None:
    with pytest.raises(ValueError, match="steps"):
        BenchConfig(steps=0)
    with pytest.raises(ValueError, match="unknown configuration"):
        BenchConfig(configs=("nope",))
    with pytest.raises(ValueError, match="unknown peer"):
        BenchConfig(peers=("matlab",))


def test_targets_compare_in_the_right_direction() -> None:
    def ctl(median: float, cvx: float) -> dict[str, Any]:
        return {"step_us": {"median": median, "p99": 2 * median},
                "step_cpu_us": {"median": median, "p99": median},
                "speedup_vs_cvxpy": {"osqp": cvx, "clarabel": 2 * cvx},
                "speedup_vs_casadi": {"ipopt": 300.0}, "ratio_to_bare_solver": 2.0}

    res = {"controllers": {"decoupled_preview": ctl(40.0, 150.0),
                           "coupled_preview": ctl(120.0, 80.0)}}
    res["controllers"]["decoupled_preview"] = ctl(30.0, 150.0)
    t = {x["target"]: x for x in evaluate_targets(res)}
    assert t["decoupled step median, preview"]["met"] is True
    assert t["coupled step median, preview"]["met"] is False
    assert t["coupled step median, preview"]["by"] == pytest.approx(120.0 / 35.0)
    assert t["decoupled step median, paper"]["met"] is None  # not measured
    cvx = t["speedup vs CVXPY (slowest config, fastest solver)"]
    assert cvx["value"] == 80.0 and cvx["met"] is False and cvx["by"] == pytest.approx(1.25)
    assert t["ratio to the bare solve of the same QP (worst config)"]["met"] is True
    assert t["20 s closed loop, nonlinear plant, DecoupledMPC"]["met"] is None


def test_profile_breakdown_accounts_for_the_whole_run() -> None:
    sc = load_scenario("hover", {"controller.kind": "lqr", "duration": 1.0})
    p = profile_breakdown(sc, sc.build_controller())
    assert sum(p["fraction"].values()) == pytest.approx(1.0, abs=1e-6)
    assert p["fraction"]["integrator"] > 0 and p["fraction"]["controller"] > 0
    assert p["fraction"]["bookkeeping"] >= 0 and p["seconds"]["metrics"] > 0


# ------------------------------------------------------------------ the command, end to end
@pytest.fixture(scope="module")
def quick_bench(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("bench")
    code = main(["bench", "--quick", "--quiet", "--out", str(out)])
    return code, out


@pytest.mark.xdist_group("quick_bench")  # one worker: the module fixture runs once
def test_quick_bench_writes_a_complete_bench_json(quick_bench: tuple[int, Path]) -> None:
    code, out = quick_bench
    assert code == 0
    res = json.loads((out / "bench.json").read_text())
    assert res["schema"] == "quadmpc.bench/1" and res["quick"] is True
    assert set(res["controllers"]) == set(CONFIGS)
    for key, c in res["controllers"].items():
        assert c["qps_per_step"] == (4 if key.startswith("decoupled") else 1)
        for k in ("median", "p99"):
            assert c["step_us"][k] > 0 and res["step_us"][key][k] == c["step_us"][k]
        assert c["ratio_to_bare_solver"] > 0
        assert c["recorded_run"]["steps"] == res["config"]["steps"]
        expected = {"quadmpc", "daqp_bare", "daqp_cold", "lqr_law"}
        expected |= set(PEERS) - set(c["skipped"])
        assert set(c["contenders"]) == expected
        if HAVE_PEERS:
            assert set(c["speedup_vs_dompc"]) == {"ipopt"}
            assert set(c["speedup_vs_cvxpy"]) == {"osqp", "clarabel"}
            assert set(c["speedup_vs_casadi"]) == {"ipopt", "qpoases"}
    tp = res["throughput"]
    assert set(tp["closed_loop"]) == {"lqr", "decoupled_preview", "coupled_preview"}
    assert all(r["exit_reason"] == "completed" for r in tp["closed_loop"].values())
    mc = tp["monte_carlo"]
    assert set(mc["by_workers"]) == {"1", "2"} and mc["identical_results"] is True
    assert all(v["completed"] == mc["runs"] for v in mc["by_workers"].values())
    camp = tp["campaign"]
    assert set(camp["flights"]["by_controller"]) == {"mpc_paper", "mpc_preview",
                                                     "mpc_offset_free", "pid", "pid_tuned"}
    assert all(v["cpu_s"] > 0 for v in camp["flights"]["by_controller"].values())
    cw = camp["campaign"]
    assert cw["runs"] == [1, 2] and cw["workers"] == 2
    assert cw["projected_wall_s"] == pytest.approx(cw["fixed_s"] + 1000 * cw["per_draw_s"])
    assert camp["startup"]["import_s"] > 0 and camp["startup"]["help_wall_s"] > 0
    assert res["targets"] == []  # a quick run gives no verdicts
    md = (out / "bench.md").read_text()
    assert md.startswith("# quadmpc benchmark") and "Campaign (`quadmpc montecarlo`)" in md


@pytest.mark.xdist_group("quick_bench")  # one worker: the module fixture runs once
def test_quick_bench_first_moves_agree_with_ours(quick_bench: tuple[int, Path]) -> None:
    res = json.loads((quick_bench[1] / "bench.json").read_text())
    assert res["agreement_ok"] is True
    for c in res["controllers"].values():
        for name, e in c["contenders"].items():
            if name in ("quadmpc", "lqr_law"):
                continue
            a = e["agreement"]
            assert a["ok"] and a["failed_steps"] == 0 and a["max_abs_diff"] <= a["tol"], name
            assert a["tol"] == (1e-4 if name == "osqp_direct" else 1e-5)
            if "solver_failures" in e:
                assert e["solver_failures"] == 0, name


@pytest.mark.xdist_group("quick_bench")  # one worker: the module fixture runs once
def test_bench_refuses_to_overwrite_and_rejects_bad_flags(quick_bench: tuple[int, Path],
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    out = quick_bench[1]
    assert main(["bench", "--quick", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["bench", "--quick", "--steps", "0", "--out", str(out / "x")]) == 2
    assert "--steps must be >= 1" in capsys.readouterr().err
    assert main(["bench", "--quick", "--peers", "matlab", "--out", str(out / "y")]) == 2
    assert "unknown peer" in capsys.readouterr().err


@pytest.mark.skipif(not HAVE_PEERS, reason="peers not installed (pip install quadmpc[bench])")
def test_peers_solve_the_same_coupled_qp_as_ours() -> None:
    sc = load_scenario("hover")
    ctrl = CoupledMPC(sc.params, sc.dt, 10, mode="paper")
    run = record_run(sc, ctrl, 3)
    inputs = capture_qp_inputs(ctrl, run)
    spec = qp_specs(ctrl)[0]
    ctrl.reset()
    ours = [ctrl.step(run.t[k], run.x[k], run.reference) - ctrl._ubar for k in range(3)]
    assert ctrl.info.slack > 0.1  # the exact penalty is active on these steps
    # slack active (hover start from 40° roll): CLARABEL needs tight tolerances for 1e-5
    tight = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}
    cv = peers_cvxpy.CvxpyMPC(spec, "CLARABEL", tight)
    for k in range(3):
        np.testing.assert_allclose(cv.solve(inputs[k][0]), ours[k], atol=1e-5)
    ca = peers_casadi.CasadiMPC(spec, "ipopt")
    for k in range(3):
        np.testing.assert_allclose(ca.solve(inputs[k][0]), ours[k], atol=1e-5)
    # do-mpc with the slack as an extra input: the soft QP itself, exact penalty included
    dm = peers_dompc.DoMPC(spec, sc.dt)
    for k in range(3):
        np.testing.assert_allclose(dm.solve(inputs[k][0]), ours[k], atol=1e-5)
    assert dm.failures == 0


@pytest.mark.skipif(not HAVE_PEERS, reason="peers not installed (pip install quadmpc[bench])")
def test_peers_get_each_steps_heading_frame_boxes_at_nonzero_yaw() -> None:
    sc = load_scenario("circle")
    ctrl = DecoupledMPC(sc.params, sc.dt, 10, mode="preview")
    x = np.tile(sc.x0, (2, 1))
    x[:, PSI] = [0.6, -2.0]  # two headings: the tilt/rate and torque boxes shrink by κ < 1
    run = RecordedRun(np.arange(2) * sc.dt, x, sc.reference, "custom", "completed", 0.0, 0, 0)
    inputs = capture_qp_inputs(ctrl, run)
    specs = qp_specs(ctrl)
    rho = max(sc.params.Ix / sc.params.Iy, sc.params.Iy / sc.params.Ix)
    u_bar = np.array([sc.params.hover_thrust, 0, 0, 0])
    ctrl.reset()
    for k in range(2):
        c, s = abs(np.cos(x[k, PSI])), abs(np.sin(x[k, PSI]))
        kx, ku = 1.0 / (c + s), 1.0 / (c + rho * s)
        assert kx < 0.9 and ku < 0.9
        ours = ctrl.step(run.t[k], run.x[k], run.reference)
        u = u_bar.copy()
        for spec, inp, sub in zip(specs, inputs[k], [m.sub for m in ctrl.mpcs.values()],
                                  strict=True):
            rot = np.isin(sub.state_indices, [PHI, THETA, P, Q])
            want = (spec.x_lo * np.where(rot, kx, 1.0), spec.x_hi * np.where(rot, kx, 1.0))
            su = ku if sub.input_index in (TAUX, TAUY) else 1.0
            got = inp.boxes(spec)
            np.testing.assert_allclose(got[0], want[0], rtol=1e-15)
            np.testing.assert_allclose(got[1], want[1], rtol=1e-15)
            np.testing.assert_allclose(got[2], spec.u_lo * su, rtol=1e-15)
            np.testing.assert_allclose(got[3], spec.u_hi * su, rtol=1e-15)
            cv = peers_cvxpy.CvxpyMPC(spec, "CLARABEL")
            ca = peers_casadi.CasadiMPC(spec, "ipopt")
            dm = peers_dompc.DoMPC(spec, sc.dt)
            u0 = cv.solve(inp)
            np.testing.assert_allclose(ca.solve(inp), u0, atol=1e-6)
            np.testing.assert_allclose(dm.solve(inp), u0, atol=1e-6)  # do-mpc's tvp boxes
            # the peers' box parameters hold this step's boxes, not the nominal ones
            hi = np.isfinite(spec.x_hi)
            np.testing.assert_array_equal(cv.x_hi.value, got[1][hi])
            np.testing.assert_array_equal(cv.u_hi.value, got[3])
            np.testing.assert_array_equal(np.ravel(ca.opti.value(ca.x_lo)),
                                          got[0][np.isfinite(spec.x_lo)])
            np.testing.assert_array_equal(np.ravel(ca.opti.value(ca.u_lo)), got[2])
            u[inp.input_index] += u0
        np.testing.assert_allclose(body_input(u, inputs[k]), ours, atol=1e-6)


@pytest.mark.skipif(not HAVE_PEERS, reason="peers not installed (pip install quadmpc[bench])")
def test_the_slow_peer_replays_the_runs_first_steps_and_agrees() -> None:
    cfg = BenchConfig.quick_config(steps=6, repeats=1, slow_peer_steps=3,
                                   peers=("dompc_ipopt",))
    res = suite._bench_config(cfg, "coupled_preview", lambda _m: None)
    e = res["contenders"]["dompc_ipopt"]
    assert e["step_us"]["n"] == 3 and res["contenders"]["quadmpc"]["step_us"]["n"] == 6
    assert e["agreement"]["ok"] and e["agreement"]["failed_steps"] == 0
    assert res["speedup_vs_dompc"]["ipopt"] > 1


def test_the_do_mpc_peer_refuses_what_it_does_not_write() -> None:
    ctrl = CoupledMPC(QuadrotorParams(), 0.05, 5, mode="paper", terminal="set")
    with pytest.raises(ValueError, match="terminal sets"):
        peers_dompc.DoMPC(qp_specs(ctrl)[0])
    assert "IPOPT only" in (peers_dompc.missing("osqp") or "")
    with pytest.raises(ValueError, match="slow_peer_steps"):
        BenchConfig(slow_peer_steps=0)


def test_campaign_targets_read_the_campaign_figures() -> None:
    camp = {"flights": {"by_controller": {"mpc_offset_free": {"cpu_s": 0.05}}},
            "campaign": {"projected_wall_s": 104.0},
            "startup": {"import_s": 0.004, "help_wall_s": 0.07}}
    t = {x["target"]: x for x in evaluate_targets({"controllers": {},
                                                   "throughput": {"campaign": camp}})}
    fl = t["12 s perturbed campaign flight, offset-free MPC, CPU"]
    assert fl["value"] == 0.05 and fl["met"] is False and fl["by"] == pytest.approx(1.25)
    assert t["quadmpc montecarlo, 1000 draws x all controllers, 2 workers (projected)"][
        "met"] is True
    assert t["import quadmpc"]["met"] is True and t["quadmpc --help"]["met"] is True
    none = {x["target"]: x for x in evaluate_targets({"controllers": {}})}
    assert none["import quadmpc"]["met"] is None  # not measured


def test_campaign_measures_validate_their_arguments() -> None:
    from quadmpc.benchmarking import campaign

    with pytest.raises(ValueError, match="draws and batches"):
        campaign.flight_cpu(["pid"], draws=0)
    with pytest.raises(ValueError, match="sizes"):
        campaign.campaign_wall((5, 5))
    with pytest.raises(ValueError, match="campaign_sizes"):
        BenchConfig(campaign_sizes=(3, 2))
    got = campaign.flight_cpu(["pid"], draws=1, batches=2)
    assert got["duration_s"] == 12.0 and len(got["by_controller"]["pid"]["cpu_s_batches"]) == 2
    assert got["by_controller"]["pid"]["cpu_s"] == min(
        got["by_controller"]["pid"]["cpu_s_batches"])


def test_the_first_steps_script_reports_the_qp_steps() -> None:
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_first_steps.py"
    done = subprocess.run([sys.executable, str(script), "--repeats", "2"], capture_output=True,
                          text=True, timeout=patience(300), check=True)
    lines = done.stdout.splitlines()
    assert lines[0].startswith("DecoupledMPC preview, 2 replays")
    steps = [ln.split() for ln in lines[1:]]
    assert [s[1] for s in steps] == [f"{k}:" for k in range(8)]
    assert steps[0][3] == "QP" and steps[-1][3] == "unconstrained"  # the circle's start
    assert all(float(s[2]) > 0 for s in steps)
