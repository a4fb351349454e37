"""The whole benchmark: per-step timing of every contender on every MPC configuration,
first-move agreement, ratios, closed-loop throughput and the performance targets.

:func:`run_benchmark` returns one JSON-ready dictionary (the content of ``bench.json``);
:func:`~quadmpc.benchmarking.report.markdown` renders it as tables.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadmpc.benchmarking import peers_casadi, peers_cvxpy, peers_dompc, peers_qp
from quadmpc.benchmarking.campaign import campaign_wall, flight_cpu, startup_times
from quadmpc.benchmarking.contenders import BareDAQP, ControllerReplay, LQRLaw, QPPeer
from quadmpc.benchmarking.problems import (
    MPCController,
    capture_plans,
    capture_qp_inputs,
    qp_specs,
    record_run,
)
from quadmpc.benchmarking.targets import evaluate_targets
from quadmpc.benchmarking.throughput import (
    closed_loop_wall,
    monte_carlo_throughput,
    profile_breakdown,
)
from quadmpc.benchmarking.timing import Contender, interleave, summarize
from quadmpc.control.lqr import LQRController
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC
from quadmpc.defaults import HORIZON
from quadmpc.experiments.scenario import load_scenario

__all__ = ["CONFIGS", "PEERS", "BenchConfig", "run_benchmark"]

CONFIGS: dict[str, tuple[type, str]] = {
    "decoupled_paper": (DecoupledMPC, "paper"),
    "decoupled_preview": (DecoupledMPC, "preview"),
    "coupled_paper": (CoupledMPC, "paper"),
    "coupled_preview": (CoupledMPC, "preview"),
}
"""Benchmarked MPC configurations: name → (controller class, target mode)."""

PEERS: dict[str, tuple[str, str]] = {
    "cvxpy_osqp": ("cvxpy", "OSQP"),
    "cvxpy_clarabel": ("cvxpy", "CLARABEL"),
    "casadi_ipopt": ("casadi", "ipopt"),
    "casadi_qpoases": ("casadi", "qpoases"),
    "osqp_direct": ("qp", "osqp"),
    "proxsuite_dense": ("qp", "proxsuite"),
    "dompc_ipopt": ("dompc", "ipopt"),
}
"""Peer contenders: name → (tool, solver)."""

PEER_TOL: dict[str, float] = {"osqp_direct": 1e-4}
"""Agreement tolerance of first-order (ADMM) peers [N, N·m]: OSQP's ``eps = 1e-8`` bounds
its KKT residuals, not the move, which it meets to ~1e-5 (the other contenders to 1e-8)."""

OURS = "quadmpc"
BARE = "daqp_bare"


@dataclass(frozen=True)
class BenchConfig:
    """What to run.

    Attributes
    ----------
    steps : int
        Control steps per recorded closed-loop run (the issue asks for ≥ 400).
    repeats : int
        Timed replays of the run for our controller, the bare solver and the LQR law.
    peer_repeats : int
        Timed replays for the (slow) peer tools.
    scenario : str
        Workload scenario (built-in name or TOML path); nonlinear plant.
    horizon : int
        MPC horizon ``N``.
    configs : tuple of str
        Keys of :data:`CONFIGS`.
    peers : tuple of str
        Keys of :data:`PEERS`.
    slow_peer_steps : int
        Steps of the recorded run replayed by the slowest peer (``dompc_ipopt``, some 20 ms
        a step): its first ``slow_peer_steps`` (all when the run is shorter).
    agreement_tol : float
        Required agreement of every QP contender's first move with ours [N, N·m].
    closed_loop_repeats : int
        Timed 20 s closed-loop runs per controller.
    mc_runs : int
        Runs per Monte-Carlo batch.
    mc_workers : tuple of int
        Process-pool sizes.
    mc_duration : float or None
        Duration of each Monte-Carlo run [s] (default: the scenario's).
    profile : bool
        Include the cProfile breakdown.
    throughput : bool
        Include the closed-loop / Monte-Carlo part at all.
    campaign : bool
        Include the ``quadmpc montecarlo`` campaign's flight CPU times, its wall time at
        two sizes with the 1000-draw projection, and the start-up times
        (:mod:`~quadmpc.benchmarking.campaign`).
    campaign_sizes : (int, int)
        Draws of the two timed campaigns.
    flight_draws, flight_batches : int
        Draws per batch and batches of the flight CPU times.
    quick : bool
        Marks a reduced run (tests, smoke checks).
    """

    steps: int = 400
    repeats: int = 5
    peer_repeats: int = 1
    scenario: str = "circle"
    horizon: int = HORIZON
    configs: tuple[str, ...] = tuple(CONFIGS)
    peers: tuple[str, ...] = tuple(PEERS)
    slow_peer_steps: int = 100
    agreement_tol: float = 1e-5
    closed_loop_repeats: int = 3
    mc_runs: int = 100
    mc_workers: tuple[int, ...] = (1, 2)
    mc_duration: float | None = None
    profile: bool = True
    throughput: bool = True
    campaign: bool = True
    campaign_sizes: tuple[int, int] = (20, 100)
    flight_draws: int = 8
    flight_batches: int = 3
    quick: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def quick_config(cls, **changes: Any) -> BenchConfig:
        """A few steps of everything (a smoke test; the numbers mean little)."""
        base = cls(steps=8, repeats=2, peer_repeats=1, closed_loop_repeats=1, mc_runs=4,
                   mc_duration=1.0, campaign_sizes=(1, 2), flight_draws=1,
                   flight_batches=1, quick=True)
        return dataclasses.replace(base, **changes)

    def __post_init__(self) -> None:
        for name in ("steps", "repeats", "peer_repeats", "horizon", "closed_loop_repeats",
                     "mc_runs", "slow_peer_steps", "flight_draws", "flight_batches"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"BenchConfig.{name} must be an integer >= 1, got {v!r}")
        bad = [c for c in self.configs if c not in CONFIGS]
        if bad:
            raise ValueError(f"unknown configuration(s) {bad}; expected some of {list(CONFIGS)}")
        bad = [p for p in self.peers if p not in PEERS]
        if bad:
            raise ValueError(f"unknown peer(s) {bad}; expected some of {list(PEERS)}")
        a, b = self.campaign_sizes
        if not (isinstance(a, int) and isinstance(b, int) and 0 < a < b):
            raise ValueError(f"campaign_sizes must be two draw counts 0 < a < b, got "
                             f"{self.campaign_sizes!r}")
        if not self.agreement_tol > 0:
            raise ValueError(f"agreement_tol must be > 0, got {self.agreement_tol!r}")


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def machine_info() -> dict[str, Any]:
    """Interpreter, CPU and library versions, and the load average (a noisy machine shows)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        cpus = os.cpu_count() or 1
    load = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    return {"python": platform.python_version(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(), "cpus": cpus,
            "load_average": load,
            "versions": {d: _version(d) for d in ("quadmpc", "numpy", "scipy", "daqp", "cvxpy",
                                                  "osqp", "clarabel", "casadi", "proxsuite",
                                                  "do-mpc")}}


def _peer_missing(name: str) -> str | None:
    tool, solver = PEERS[name]
    if tool == "qp":
        return peers_qp.missing(solver)
    if tool == "dompc":
        return peers_dompc.missing(solver)
    return (peers_cvxpy.missing(solver) if tool == "cvxpy" else peers_casadi.missing(solver))


def _build_peer(name: str, ctrl: MPCController, plans: list[Any], inputs: list[Any],
                u_bar: Any) -> Any:
    tool, solver = PEERS[name]
    if tool == "qp":
        return peers_qp.PreparedQPPeer(name, solver, ctrl, plans, inputs, u_bar)
    specs = qp_specs(ctrl)
    qps: list[Any] = ([peers_cvxpy.CvxpyMPC(s, solver) for s in specs] if tool == "cvxpy"
                      else [peers_dompc.DoMPC(s, ctrl.dt) for s in specs] if tool == "dompc"
                      else [peers_casadi.CasadiMPC(s, solver) for s in specs])

    def reset() -> None:
        for q in qps:
            q.reset()

    peer = QPPeer(name, [q.solve for q in qps], inputs, u_bar, reset=reset)
    peer.qps = qps  # type: ignore[attr-defined]  # failure counts for the report
    return peer


def _agreement(moves: dict[str, Any], name: str, tol: float) -> dict[str, Any]:
    u = moves[name]
    ref = moves[OURS][:len(u)]  # a slow peer replays the run's first steps only
    diff = np.abs(u - ref)
    finite = np.isfinite(diff).all(axis=1)
    worst = float(np.max(diff[finite])) if finite.any() else float("nan")
    over = int(np.sum(~finite | (np.max(np.where(np.isfinite(diff), diff, np.inf), axis=1)
                                 > tol)))
    return {"max_abs_diff": worst, "steps_over_tol": over, "failed_steps": int(np.sum(~finite)),
            "tol": tol, "ok": bool(over == 0)}


def _bench_config(cfg: BenchConfig, key: str, progress: Callable[[str], None]) -> dict[str, Any]:
    cls, mode = CONFIGS[key]
    scenario = load_scenario(cfg.scenario, {"controller.kind": "mpc"})
    prm, dt = scenario.params, scenario.dt
    ctrl: MPCController = cls(prm, dt, cfg.horizon, mode=mode)
    progress(f"{key}: recording {cfg.steps} closed-loop steps on {scenario.name}")
    run = record_run(scenario, ctrl, cfg.steps)
    plans = capture_plans(ctrl, run)
    inputs = capture_qp_inputs(ctrl, run, plans)
    u_bar = np.array([prm.hover_thrust, 0.0, 0.0, 0.0])
    lqr = LQRController(prm, dt, structure="decoupled" if cls is DecoupledMPC else "full",
                        input_box=None)
    fast: list[Contender] = [ControllerReplay(OURS, ctrl, run),
                             BareDAQP(BARE, ctrl, plans, inputs, u_bar),
                             BareDAQP("daqp_cold", ctrl, plans, inputs, u_bar, cold=True),
                             LQRLaw("lqr_law", lqr.K, run, u_bar, prm.g)]
    peers: list[Contender] = []
    skipped: dict[str, str] = {}
    build_s: dict[str, float] = {}
    for name in cfg.peers:
        why = _peer_missing(name)
        if why is not None:
            skipped[name] = why
            continue
        t0 = time.perf_counter()
        try:
            peers.append(_build_peer(name, ctrl, plans, inputs, u_bar))
        except Exception as exc:  # a peer tool failing to build is reported, not fatal
            skipped[name] = f"could not build the problem: {type(exc).__name__}: {exc}"
            continue
        build_s[name] = time.perf_counter() - t0
    slow = [p for p in peers if PEERS[p.name][0] == "dompc"]
    peers = [p for p in peers if p not in slow]
    progress(f"{key}: timing {len(fast) + len(peers) + len(slow)} contenders")
    times, cpus, moves = interleave(fast + peers, run.steps,
                                    min(cfg.repeats, cfg.peer_repeats), progress)

    def more(group: list[Contender], n: int) -> None:
        if n > 0 and group:
            t2, c2, m2 = interleave(group, run.steps, n, progress)
            for k in t2:
                times[k] = np.concatenate([times[k], t2[k]])
                cpus[k] = np.concatenate([cpus[k], c2[k]])
            moves.update(m2)

    more(fast, cfg.repeats - min(cfg.repeats, cfg.peer_repeats))
    more(peers, cfg.peer_repeats - min(cfg.repeats, cfg.peer_repeats))
    if slow:  # with ours alongside, on the same first steps
        t2, c2, m2 = interleave([fast[0], *slow], min(cfg.slow_peer_steps, run.steps),
                                cfg.peer_repeats, progress)
        for c in slow:
            times[c.name], cpus[c.name], moves[c.name] = t2[c.name], c2[c.name], m2[c.name]
    contenders: dict[str, Any] = {}
    for c in fast + peers + slow:
        st = summarize(times[c.name]).to_dict()
        entry: dict[str, Any] = {"step_us": st,
                                 "step_cpu_us": summarize(cpus[c.name]).to_dict()}
        if c.name == "lqr_law":
            entry["agreement"] = {"applicable": False,
                                  "note": "unconstrained law, a different controller"}
        elif c.name != OURS:
            entry["agreement"] = _agreement(moves, c.name,
                                            max(cfg.agreement_tol, PEER_TOL.get(c.name, 0.0)))
        if c.name in build_s:
            entry["build_s"] = build_s[c.name]
            qps = c.qps  # type: ignore[attr-defined]
            entry["solver_failures"] = int(sum(q.failures for q in qps))
            entry["inaccurate_solves"] = int(sum(getattr(q, "inaccurate", 0) for q in qps))
        if isinstance(c, BareDAQP):
            entry["soft_solves"] = c.soft_solves
        contenders[c.name] = entry
    med = {n: v["step_us"]["median"] for n, v in contenders.items()}
    ours = med[OURS]

    def speed(prefix: str) -> dict[str, float]:
        return {n.split("_", 1)[1]: med[n] / ours for n in med if n.startswith(prefix)}

    return {"controller": cls.__name__, "mode": mode, "horizon": cfg.horizon, "dt": dt,
            "qps_per_step": len(inputs[0]), "recorded_run": run.describe(),
            "step_us": {"median": ours, "p99": contenders[OURS]["step_us"]["p99"]},
            "step_cpu_us": {k: contenders[OURS]["step_cpu_us"][k] for k in ("median", "p99")},
            "speedup_vs_cvxpy": speed("cvxpy_"), "speedup_vs_casadi": speed("casadi_"),
            "speedup_vs_dompc": speed("dompc_"),
            "ratio_to_bare_solver": ours / med[BARE],
            "ratio_to_lqr_law": ours / med["lqr_law"],
            "contenders": contenders, "skipped": skipped}


def _throughput(cfg: BenchConfig, progress: Callable[[str], None]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    sc_mpc = load_scenario(cfg.scenario, {"controller.kind": "mpc"})
    sc_lqr = load_scenario(cfg.scenario, {"controller.kind": "lqr"})
    progress("throughput: closed-loop runs")
    runs = {}
    for label, sc, make in (
            ("lqr", sc_lqr, sc_lqr.build_controller),
            ("decoupled_preview", sc_mpc, lambda: DecoupledMPC(sc_mpc.params, sc_mpc.dt,
                                                                cfg.horizon, mode="preview")),
            ("coupled_preview", sc_mpc, lambda: CoupledMPC(sc_mpc.params, sc_mpc.dt,
                                                            cfg.horizon, mode="preview"))):
        runs[label] = closed_loop_wall(sc, make, cfg.closed_loop_repeats)
    out["closed_loop"] = runs
    ov: dict[str, Any] = {"controller.kind": "mpc"}
    if cfg.mc_duration is not None:
        ov["duration"] = cfg.mc_duration
    progress(f"throughput: Monte-Carlo, {cfg.mc_runs} runs on {list(cfg.mc_workers)} workers")
    out["monte_carlo"] = monte_carlo_throughput(cfg.scenario, ov, cfg.mc_runs, cfg.mc_workers)
    if cfg.profile:
        progress("throughput: profile")
        out["profile"] = {
            "decoupled_preview": profile_breakdown(sc_mpc, DecoupledMPC(
                sc_mpc.params, sc_mpc.dt, cfg.horizon, mode="preview")),
            "lqr": profile_breakdown(sc_lqr, sc_lqr.build_controller())}
    if cfg.campaign:
        progress("throughput: campaign flights, campaigns, start-up")
        out["campaign"] = {
            "flights": flight_cpu(draws=cfg.flight_draws, batches=cfg.flight_batches),
            "campaign": campaign_wall(cfg.campaign_sizes, workers=max(cfg.mc_workers)),
            "startup": startup_times()}
    return out


def run_benchmark(cfg: BenchConfig | None = None,
                  progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the benchmark and return the ``bench.json`` content.

    Parameters
    ----------
    cfg : BenchConfig, optional
        Default: the full benchmark.
    progress : callable, optional
        ``progress(message)`` as it goes.

    Returns
    -------
    dict
        ``schema``, ``config``, ``machine``, ``controllers`` (per configuration: ``step_us``,
        ``speedup_vs_cvxpy``, ``speedup_vs_casadi``, ``ratio_to_bare_solver``, every
        contender's timing and agreement, skipped peers), the same ratios gathered at the
        top level, ``agreement_ok``, ``throughput`` and ``targets``.
    """
    cfg = cfg or BenchConfig()
    say = progress or (lambda _msg: None)
    t_start = time.perf_counter()
    res: dict[str, Any] = {"schema": "quadmpc.bench/1", "quick": cfg.quick,
                           "config": {k: v for k, v in dataclasses.asdict(cfg).items()
                                      if k != "extra"},
                           "machine": machine_info()}
    res["controllers"] = {key: _bench_config(cfg, key, say) for key in cfg.configs}
    ctl = res["controllers"]
    for k in ("step_us", "step_cpu_us", "speedup_vs_cvxpy", "speedup_vs_casadi",
              "speedup_vs_dompc", "ratio_to_bare_solver"):
        res[k] = {key: c[k] for key, c in ctl.items()}
    agree = [c["contenders"][n]["agreement"] for c in ctl.values() for n in c["contenders"]
             if n != OURS and c["contenders"][n]["agreement"].get("applicable", True)]
    res["agreement_ok"] = all(a["ok"] for a in agree)
    res["skipped"] = sorted({f"{n}: {why}" for c in ctl.values()
                             for n, why in c["skipped"].items()})
    res["throughput"] = _throughput(cfg, say) if cfg.throughput else {}
    res["targets"] = [] if cfg.quick else evaluate_targets(res)  # a quick run proves nothing
    res["machine"]["load_average_end"] = (list(os.getloadavg())
                                          if hasattr(os, "getloadavg") else None)
    res["wall_s"] = time.perf_counter() - t_start
    return res
