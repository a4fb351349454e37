"""The first steps after a reset: the ones that decide the step's 99th percentile.

Usage: ``python benchmarks/bench_first_steps.py [--coupled] [--mode paper|preview]
[--repeats R] [--flush]``.

On the circle the first steps after ``reset()`` start far from the reference and solve the
QP (the rest take the unconstrained optimum). This replays a recorded closed-loop run's
first 8 steps ``R`` times, each time after ``reset()`` and a garbage collection (``--flush``:
and after writing 64 MB, which evicts the caches as the benchmark's other contenders do),
and prints the median CPU time of the stepping thread (``time.thread_time_ns``) per step
index [µs], with whether the step reached the solver.
"""

from __future__ import annotations

import argparse
import gc
import time

import numpy as np

from quadmpc.benchmarking.problems import record_run
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC
from quadmpc.experiments.scenario import load_scenario

STEPS = 8


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--coupled", action="store_true")
    p.add_argument("--mode", default="preview", choices=["paper", "preview"])
    p.add_argument("--repeats", type=int, default=30)
    p.add_argument("--flush", action="store_true")
    a = p.parse_args()
    sc = load_scenario("circle", {"controller.kind": "mpc"})
    cls = CoupledMPC if a.coupled else DecoupledMPC
    ctrl = cls(sc.params, sc.dt, 20, mode=a.mode)
    run = record_run(sc, ctrl, STEPS)
    ts = [float(t) for t in run.t]
    xs = [np.array(x) for x in run.x]
    junk = np.ones(8_000_000) if a.flush else None
    cpu = np.zeros((a.repeats, STEPS))
    qp = [False] * STEPS
    for r in range(a.repeats):
        ctrl.reset()
        gc.collect()
        if junk is not None:
            junk += 1.0
        for k in range(STEPS):
            c0 = time.thread_time_ns()
            ctrl.step(ts[k], xs[k], run.reference)
            cpu[r, k] = (time.thread_time_ns() - c0) * 1e-3
            qp[k] = not ctrl.info.unconstrained
    med = np.median(cpu, axis=0)
    print(f"{cls.__name__} {a.mode}, {a.repeats} replays{' with flush' if a.flush else ''}: "
          "median CPU time per step after reset() [µs]")
    for k in range(STEPS):
        print(f"  step {k}: {med[k]:7.1f}  {'QP' if qp[k] else 'unconstrained'}")


if __name__ == "__main__":
    main()
