"""``quadmpc reproduce``: the paper's §V tables and figures, a report, in one command."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from quadmpc.commands._common import add_progress_argument, check_workers, progress_enabled

NAME = "reproduce"
HELP = ("reproduce the paper's results (Tables II and IV, Figs 3-12) into --out: report.md, "
        "a self-contained report.html, tables/*.csv, figures/*.png, summary.json")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the flags of ``reproduce``."""
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--quick", action="store_true",
                   help="short runs and fewer points (under 30 s; not the full study)")
    p.add_argument("--workers", type=int,
                   help="local process-pool size (default: all CPUs; 1 = sequential)")
    p.add_argument("--dask-scheduler", metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://127.0.0.1:8786 "
                        "(needs: pip install quadmpc[dask])")
    p.add_argument("--force", action="store_true", help="overwrite an earlier report in --out")
    add_progress_argument(p)


def check_lines(summary: dict[str, Any]) -> list[str]:
    """One terminal line per headline check; every "NO" carries its one-line reason."""
    out = []
    for name, c in summary.get("checks", {}).items():
        holds = bool(c.get("holds"))
        out.append(f"  {name}: {'yes' if holds else 'NO'}"
                   + ("" if holds else f" ({c.get('reason', 'no reason recorded')})"))
    return out


def timing_line(summary: dict[str, Any], wall_s: float) -> str:
    """The wall times of a reproduction, each named: the simulations (the runs and the
    certificate, the figure the report states) and the whole command (``wall_s`` [s])."""
    runs = summary.get("timings_s", {}).get("runs_s")
    whole = f"whole command {wall_s:.1f} s"
    return f"simulations {runs:.1f} s; {whole}" if isinstance(runs, (int, float)) else whole


def run(args: argparse.Namespace) -> int:
    """Execute ``quadmpc reproduce``; exit status 0 if every run completed, 1 otherwise."""
    from quadmpc.experiments.parallel import check_scheduler
    from quadmpc.experiments.reproduce import reproduce

    check_workers(args.workers)
    check_scheduler(args.dask_scheduler, connect=True)
    argv = sys.argv[1:] if sys.argv and sys.argv[0].endswith("quadmpc") else None
    if argv is None:
        argv = ["reproduce", "--out", str(args.out)] + (["--quick"] if args.quick else [])
    res = reproduce(args.out, quick=args.quick, workers=args.workers,
                    scheduler=args.dask_scheduler, force=args.force,
                    progress=progress_enabled(args), argv=argv)
    print(f"report: {res.out / 'report.html'} (and report.md, summary.json, tables/, figures/)")
    for line in check_lines(res.summary):
        print(line)
    print(f"{len(res.failures)} failure(s); {timing_line(res.summary, res.wall_s)}")
    for f in res.failures[:20]:
        print(f"  {f}")
    return 0 if not res.failures else 1
