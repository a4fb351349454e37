"""Where one MPC step spends its time, phase by phase (medians over a replayed circle run).

Usage: ``python benchmarks/bench_phases.py [--coupled] [--mode paper|preview] [--steps N]``.
Times each phase of the step on its own (argument checks, full and the step's fast path; the
reference's ``sample`` and in-place ``sample_into`` over the horizon, the latter being what
the step uses where a reference has no linear horizon; ``plan``; the stacked or coupled
solve, i.e. the unconstrained check or the QP; the linear term, which only a QP step
computes), median over 3 replays of a recorded closed-loop run [µs].
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from collections.abc import Callable

import numpy as np

from quadmpc.benchmarking.problems import record_run
from quadmpc.control.base import check_step_args
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC
from quadmpc.control.mpc.controller import step_args
from quadmpc.experiments.scenario import load_scenario
from quadmpc.references import horizon_sampler


def _median_us(f: Callable[[int], object], n: int, reps: int = 3) -> float:
    ts = []
    for _ in range(reps):
        for k in range(n):
            t0 = time.perf_counter()
            f(k)
            ts.append(time.perf_counter() - t0)
    return float(np.median(ts) * 1e6)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--coupled", action="store_true")
    p.add_argument("--mode", default="preview", choices=("paper", "preview"))
    p.add_argument("--steps", type=int, default=200)
    a = p.parse_args()
    sc = load_scenario("circle", {"controller.kind": "mpc"})
    cls = CoupledMPC if a.coupled else DecoupledMPC
    c = cls(sc.params, sc.dt, 20, mode=a.mode)
    run = record_run(sc, c, a.steps)
    T, X, ref, n = [float(v) for v in run.t], run.x, run.reference, run.steps
    c.reset()
    status: Counter[str] = Counter()
    for k in range(n):
        c.step(T[k], X[k], ref)
        status[next(iter(c.info.qps.values())).status] += 1
    plans = [c.plan(T[k], X[k], ref) for k in range(n)]
    mpc = c.mpc if isinstance(c, CoupledMPC) else c.stack.mpc  # type: ignore[union-attr]
    fill = horizon_sampler(ref)
    buf = np.zeros((c.planner.offsets.size, 11))
    rows = {
        "step": lambda k: c.step(T[k], X[k], ref),
        "argument checks (full)": lambda k: check_step_args(T[k], X[k]),
        "argument checks (the step's fast path)": lambda k: step_args(T[k], X[k]),
        "reference.sample (horizon)": lambda k: ref.sample(T[k] + c.planner.offsets),
        "reference.sample_into (horizon, in place)": lambda k: (
            fill(T[k] + c.planner.offsets, buf) if fill is not None else None),
        "plan": lambda k: c.plan(T[k], X[k], ref),
        "solve (unconstrained check, else QP)": lambda k: mpc.hard_solve(
            plans[k].x0, plans[k].x_ref, plans[k].u_ref, None, plans[k].packed),
        "linear term f (computed on QP steps only)": lambda k: mpc.linear_term(
            plans[k].x0, plans[k].x_ref, plans[k].u_ref, None),
    }
    print(f"{cls.__name__} {a.mode}, {n} steps; QP status: {dict(status)}")
    for name, f in rows.items():
        print(f"{name:44s} {_median_us(f, n):8.1f} µs")


if __name__ == "__main__":
    main()
