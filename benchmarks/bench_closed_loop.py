"""Closed-loop throughput: 20 s runs, Monte-Carlo runs/s versus workers, profile.

Usage: python benchmarks/bench_closed_loop.py [--mc-runs 100] [--workers 1,2] [--scenario circle]
"""

from __future__ import annotations

import argparse
import json
import sys

from quadmpc.benchmarking.throughput import (
    closed_loop_wall,
    monte_carlo_throughput,
    profile_breakdown,
)
from quadmpc.control.mpc import DecoupledMPC
from quadmpc.experiments.scenario import load_scenario


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scenario", default="circle")
    p.add_argument("--mc-runs", type=int, default=100)
    p.add_argument("--workers", default="1,2")
    a = p.parse_args()
    sc = load_scenario(a.scenario, {"controller.kind": "mpc"})
    lqr = load_scenario(a.scenario, {"controller.kind": "lqr"})
    out = {
        "closed_loop": {
            "lqr": closed_loop_wall(lqr, lqr.build_controller),
            "decoupled_preview": closed_loop_wall(
                sc, lambda: DecoupledMPC(sc.params, sc.dt, 20, mode="preview")),
        },
        "monte_carlo": monte_carlo_throughput(
            a.scenario, {"controller.kind": "mpc"}, a.mc_runs,
            tuple(int(w) for w in a.workers.split(","))),
        "profile": profile_breakdown(sc, DecoupledMPC(sc.params, sc.dt, 20, mode="preview")),
    }
    print(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
