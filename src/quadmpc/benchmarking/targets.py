"""The benchmark's performance targets and their verdicts on a ``bench.json`` dictionary."""

from __future__ import annotations

from typing import Any

from quadmpc.benchmarking.throughput import project_runs

__all__ = ["TARGETS", "evaluate_targets"]

TARGETS = (
    ("decoupled step median, preview", "decoupled_preview", "step_median", 35.0, "us"),
    ("decoupled step median, paper", "decoupled_paper", "step_median", 35.0, "us"),
    ("coupled step median, preview", "coupled_preview", "step_median", 35.0, "us"),
    ("coupled step median, paper", "coupled_paper", "step_median", 35.0, "us"),
    ("decoupled step p99, CPU time, preview", "decoupled_preview", "cpu_p99", 100.0, "us"),
    ("decoupled step p99, CPU time, paper", "decoupled_paper", "cpu_p99", 100.0, "us"),
    ("coupled step p99, CPU time, preview", "coupled_preview", "cpu_p99", 100.0, "us"),
    ("coupled step p99, CPU time, paper", "coupled_paper", "cpu_p99", 100.0, "us"),
    ("ratio to the bare solve of the same QP (worst config)", None, "bare", 2.0, "x"),
    ("speedup vs CVXPY (slowest config, fastest solver)", None, "cvxpy", 100.0, "x"),
    ("speedup vs CasADi (slowest config, fastest solver)", None, "casadi", 100.0, "x"),
    ("speedup vs CasADi/IPOPT (slowest config)", None, "casadi_ipopt", 100.0, "x"),
    ("20 s closed loop, nonlinear plant, DecoupledMPC", None, "closed_loop", 0.1, "s"),
    ("1000 Monte-Carlo runs of 20 s on 2 workers", None, "mc", 60.0, "s"),
    ("12 s perturbed campaign flight, offset-free MPC, CPU", "mpc_offset_free", "flight",
     0.04, "s"),
    ("quadmpc montecarlo, 1000 draws x all controllers, 2 workers (projected)", None,
     "campaign", 130.0, "s"),
    ("import quadmpc", None, "import", 0.3, "s"),
    ("quadmpc --help", None, "help", 0.5, "s"),
)
"""The targets: (label, configuration, measure, limit, unit)."""


def evaluate_targets(res: dict[str, Any]) -> list[dict[str, Any]]:
    """Each target of :data:`TARGETS` with its measured value, whether it is met, and by
    how much it is missed (``value / limit``, or ``limit / value`` for a lower bound)."""
    ctl = res["controllers"]
    out = []
    for label, key, what, limit, unit in TARGETS:
        value: float | None = None
        upper = True  # the value must not exceed the limit
        if what == "step_median" and key in ctl:
            value = ctl[key]["step_us"]["median"]
        elif what == "cpu_p99" and key in ctl:
            value = ctl[key]["step_cpu_us"]["p99"]
        elif what in ("cvxpy", "casadi"):
            vals = [min(c[f"speedup_vs_{what}"].values()) for c in ctl.values()
                    if c[f"speedup_vs_{what}"]]
            value, upper = (min(vals) if vals else None), False
        elif what == "casadi_ipopt":
            vals = [c["speedup_vs_casadi"]["ipopt"] for c in ctl.values()
                    if "ipopt" in c["speedup_vs_casadi"]]
            value, upper = (min(vals) if vals else None), False
        elif what == "bare":
            vals = [c["ratio_to_bare_solver"] for c in ctl.values()]
            value = max(vals) if vals else None
        elif what == "closed_loop":
            cl = res.get("throughput", {}).get("closed_loop", {}).get("decoupled_preview")
            dur = cl["duration_s"] if cl else 0.0
            value = cl["wall_s"] * 20.0 / dur if cl and dur > 0 else None
        elif what == "mc":
            mc = res.get("throughput", {}).get("monte_carlo", {})
            entry = mc.get("by_workers", {}).get("2")
            dur = mc.get("duration_s", 0.0)
            value = (project_runs(entry, 2, 1000, 20.0 / dur)
                     if entry is not None and dur > 0 else None)
        elif what in ("flight", "campaign", "import", "help"):
            value = _campaign_value(res, what, key)
        met = None if value is None else (value <= limit if upper else value >= limit)
        out.append({"target": label, "value": value, "limit": limit, "unit": unit,
                    "direction": "<=" if upper else ">=", "met": met,
                    "by": None if value is None or met else
                    (value / limit if upper else limit / value)})
    return out


def _campaign_value(res: dict[str, Any], what: str, key: str | None) -> float | None:
    camp = res.get("throughput", {}).get("campaign")
    if not camp:
        return None
    if what == "flight":
        got = camp["flights"]["by_controller"].get(key)
        return None if got is None else float(got["cpu_s"])
    if what == "campaign":
        return float(camp["campaign"]["projected_wall_s"])
    st = camp["startup"]
    v = st["import_s"] if what == "import" else st["help_wall_s"]
    return None if v is None else float(v)
