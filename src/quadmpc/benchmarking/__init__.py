"""Benchmarks: quadmpc's MPC step against the tools users would pick instead (CVXPY with
OSQP/CLARABEL, CasADi Opti with IPOPT/qpOASES, do-mpc with IPOPT, OSQP and ProxSuite called
directly), the bare QP solver and the LQR law, on the same QPs along recorded closed-loop
runs; closed-loop and Monte-Carlo throughput.

Run it with ``quadmpc bench --out DIR`` (``--quick`` for a smoke test). The peer tools are
optional (``pip install quadmpc[bench]``); missing ones are reported as skipped.
"""

from quadmpc.benchmarking.report import markdown
from quadmpc.benchmarking.suite import CONFIGS, PEERS, BenchConfig, run_benchmark

__all__ = ["CONFIGS", "PEERS", "BenchConfig", "markdown", "run_benchmark"]
