"""``quadmpc bench``: per-step timing against CVXPY/CasADi, the bare solver and LQR, plus
closed-loop throughput; writes ``bench.json`` and ``bench.md`` and prints the tables."""

from __future__ import annotations

import argparse
import sys

from quadmpc.commands._common import (
    add_progress_argument,
    open_output,
    progress_enabled,
    write_json,
)
from quadmpc.errors import ConfigError

NAME = "bench"
HELP = "benchmark the MPC step against CVXPY, CasADi, the bare solver and LQR"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the flags of ``bench``."""
    p.add_argument("--quick", action="store_true",
                   help="a few steps of everything (smoke test; numbers not meaningful)")
    p.add_argument("--out", required=True, help="output folder (bench.json, bench.md)")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    p.add_argument("--steps", type=int, help="control steps per recorded run (default 400)")
    p.add_argument("--repeats", type=int, help="timed replays of each run (default 5)")
    p.add_argument("--scenario", help="workload scenario (default circle)")
    p.add_argument("--mc-runs", type=int, help="Monte-Carlo runs per pool size (default 100)")
    p.add_argument("--no-peers", action="store_true",
                   help="skip every peer tool (ours, bare solver and LQR only)")
    p.add_argument("--peers", help="comma-separated subset of the peers (default: all), e.g. "
                   "cvxpy_clarabel,casadi_ipopt,osqp_direct,proxsuite_dense")
    add_progress_argument(p)
    p.add_argument("--quiet", dest="progress", action="store_const", const="off",
                   help=argparse.SUPPRESS)  # older spelling of --progress off


def run(args: argparse.Namespace) -> int:
    """Execute ``quadmpc bench``."""
    from quadmpc.benchmarking import BenchConfig, markdown, run_benchmark

    changes: dict[str, object] = {}
    for flag, hi in (("steps", 100_000), ("repeats", 1000), ("mc_runs", 100_000)):
        v = getattr(args, flag)
        if v is not None:
            name = "--" + flag.replace("_", "-")
            if v < 1:
                raise ConfigError(f"{name} must be >= 1, got {v}")
            if v > hi:
                raise ConfigError(f"{name} must be <= {hi}, got {v}")
            changes[flag] = v
    if args.scenario:
        changes["scenario"] = args.scenario
    if args.no_peers:
        changes["peers"] = ()
    elif args.peers:
        changes["peers"] = tuple(n.strip() for n in args.peers.split(",") if n.strip())
    try:
        cfg = (BenchConfig.quick_config(**changes) if args.quick
               else BenchConfig(**changes))  # type: ignore[arg-type]
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc

    show = progress_enabled(args)

    def say(msg: str) -> None:
        if show:
            print(f"[bench] {msg}", file=sys.stderr, flush=True)

    with open_output(args, NAME) as out:
        targets = out.files("bench.json", "bench.md")
        res = run_benchmark(cfg, say)
        write_json(targets["bench.json"], res)
        text = markdown(res)
        out.write_text("bench.md", text)
    print(text)
    print(f"-> {out.root}", file=sys.stderr)
    if not res["agreement_ok"]:
        print("quadmpc bench: some contenders disagree with our first move beyond the "
              "tolerance (see the agreement table)", file=sys.stderr)
        return 1
    return 0
