"""Per-step timing of the MPC step against CVXPY, CasADi, the bare solver and LQR.

Usage: python benchmarks/bench_step.py [--steps 400] [--repeats 5] [--configs a,b] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from quadmpc.benchmarking import CONFIGS, BenchConfig, markdown, run_benchmark


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=400)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--scenario", default="circle")
    p.add_argument("--configs", default=",".join(CONFIGS))
    p.add_argument("--no-peers", action="store_true")
    p.add_argument("--out", type=Path, help="write step.json and step.md here")
    a = p.parse_args()
    cfg = BenchConfig(steps=a.steps, repeats=a.repeats, scenario=a.scenario,
                      configs=tuple(c for c in a.configs.split(",") if c),
                      peers=() if a.no_peers else BenchConfig().peers, throughput=False)
    res = run_benchmark(cfg, lambda m: print(m, file=sys.stderr))
    text = markdown(res)
    print(text)
    if a.out:
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "step.json").write_text(json.dumps(res, indent=2, default=str))
        (a.out / "step.md").write_text(text)
    return 0 if res["agreement_ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
