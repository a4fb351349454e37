"""The paper's §V studies as lists of independent runs, and the tables built from their results.

Each study is a set of :class:`Job` (a scenario and overrides); :func:`run_job` runs one in
closed loop on the nonlinear plant and reduces it to a picklable :class:`RunRecord` (metrics
and the series the figures need), so the jobs of every study can run together on one
process pool or Dask cluster (:func:`~quadmpc.experiments.parallel.map_tasks`). Table builders
turn records into rows that carry the paper's number next to ours.

Studies (all in both MPC target modes, ``"paper"`` = the constant target of eqs 28–33,
``"preview"`` = a time-varying target per stage):

* ``horizon`` — Table II: RMSE per axis for N ∈ {3, 5, 10, 20} × {hover, circle, helix}.
* ``q`` / ``r`` — Figs 3–5: Q = s·I with R = I, and R = s·I with Q = I, s ∈ {0.001 … 10},
  on the hover scenario (a set-point response: settling time and overshoot).
* ``scenario`` — Figs 6–10: the final design (N = 20, Q = R = I) on hover, circle, helix
  (these are the N = 20 runs of the horizon study, not run twice).
* ``compare`` — Table IV, Figs 11–12: MPC (both modes) vs the cascaded PID of Table III on the
  circle, plus two extra baselines: the PID with its ``tuned`` preset and the saturated LQR.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadmpc.defaults import HORIZON
from quadmpc.experiments.paper_data import (
    PAPER_HORIZONS,
    PAPER_TABLE_II,
    PAPER_TABLE_IV,
    PAPER_WEIGHTS,
)
from quadmpc.experiments.tasks import RunSpec, run_spec
from quadmpc.runtime.io import RunRecord

__all__ = [
    "MODES",
    "SCENARIOS",
    "Job",
    "StudySettings",
    "compare_table",
    "horizon_table",
    "plan_jobs",
    "run_job",
    "scenario_table",
    "weight_table",
]

Array = NDArray[np.float64]
MODES: tuple[str, ...] = ("paper", "preview")
"""MPC target modes: the paper's constant target, and reference preview."""
SCENARIOS: tuple[str, ...] = ("hover", "circle", "helix")
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class StudySettings:
    """What the reproduction runs.

    Attributes
    ----------
    quick : bool
        Short runs and fewer points (for tests and a first look).
    duration : float or None
        Run length [s]; ``None`` keeps each scenario file's (20 s).
    horizons : tuple of int
        Table II horizons.
    weights : tuple of float
        Q and R scales of Figs 3–5.
    final_horizon : int
        N of the final design (Figs 6–12, Table IV); the paper's choice is 20.
    seed : int
        Passed to every run (the default runs draw no random numbers; recorded for
        provenance and for user scenarios with noise).
    no_terminal_horizons : bool
        Also run the horizon study in paper mode *without* the DARE terminal cost
        (``terminal = "none"``): with it, an MPC whose constraints are inactive equals the
        LQR for every N, so only this variant shows an N-dependence like the paper's.
    certificate : bool
        Also compute the stability certificate (§IV) of the final design.
    mpc_kind : str
        Controller kind that provides the MPC (``"mpc"``).
    pid_kind : str
        Controller kind of the baseline (``"pid"``).
    """

    quick: bool = False
    duration: float | None = None
    horizons: tuple[int, ...] = PAPER_HORIZONS
    weights: tuple[float, ...] = PAPER_WEIGHTS
    final_horizon: int = HORIZON
    seed: int = 0
    no_terminal_horizons: bool = True
    certificate: bool = True
    mpc_kind: str = "mpc"
    pid_kind: str = "pid"

    @classmethod
    def make(cls, quick: bool = False, **kw: Any) -> StudySettings:
        """Defaults, or the ``quick`` set: 8 s runs, N ∈ {3, 20}, scales {0.001, 1, 10}, no
        terminal-cost-free variant."""
        if quick:
            base: dict[str, Any] = {"quick": True, "duration": 8.0, "horizons": (3, 20),
                                    "weights": (0.001, 1.0, 10.0),
                                    "no_terminal_horizons": False}
            base.update(kw)
            return cls(**base)
        return cls(**kw)

    def horizon_variants(self) -> list[tuple[str, str]]:
        """(mode, terminal) pairs of the horizon study."""
        v = [(m, "cost") for m in MODES]
        return [*v, ("paper", "none")] if self.no_terminal_horizons else v


@dataclass(frozen=True)
class Job:
    """One closed-loop run: a built-in scenario (or file) and dotted-path overrides."""

    key: str
    source: str
    overrides: dict[str, Any]
    seed: int = 0
    label: str = ""


def run_job(job: Job, wrap: Callable[[Any], Any] | None = None) -> RunRecord:
    """Run one job in closed loop; any failure is recorded in the record, never raised.

    ``wrap``, if given, receives the scenario's controller and returns the controller to fly
    (e.g. a monitor that records every step).
    """
    return run_spec(RunSpec(job.source, dict(job.overrides), None, job.seed, job.key,
                            job.label), wrap=wrap)


# ------------------------------------------------------------------------------ planning
def mpc_overrides(s: StudySettings, mode: str, horizon: int, q_scale: float = 1.0,
                  r_scale: float = 1.0, terminal: str = "cost") -> dict[str, Any]:
    """Overrides selecting the MPC with the given mode, horizon, weights and terminal."""
    ov: dict[str, Any] = {"controller.kind": s.mpc_kind,
                          f"controller.{s.mpc_kind}.mode": mode,
                          f"controller.{s.mpc_kind}.horizon": int(horizon),
                          f"controller.{s.mpc_kind}.q_scale": float(q_scale),
                          f"controller.{s.mpc_kind}.r_scale": float(r_scale),
                          f"controller.{s.mpc_kind}.terminal": terminal}
    if s.duration is not None:
        ov["duration"] = float(s.duration)
    return ov


def _dur(s: StudySettings) -> dict[str, Any]:
    return {} if s.duration is None else {"duration": float(s.duration)}


def plan_jobs(s: StudySettings) -> list[Job]:
    """Every run of every study, each once (the final-design runs are shared)."""
    jobs: list[Job] = []
    seen: set[str] = set()

    def add(job: Job) -> None:
        if job.key not in seen:
            seen.add(job.key)
            jobs.append(job)

    horizons = sorted(set(s.horizons) | {s.final_horizon})
    for sc in SCENARIOS:
        for mode, term in s.horizon_variants():
            for n in horizons:
                add(Job(horizon_key(sc, mode, n, term), sc,
                        mpc_overrides(s, mode, n, terminal=term), s.seed,
                        f"MPC {mode} N={n}" + ("" if term == "cost" else f" terminal={term}")))
    for mode in MODES:
        for w in s.weights:
            add(Job(_wkey("hover", mode, s.final_horizon, w, 1.0), "hover",
                    mpc_overrides(s, mode, s.final_horizon, w, 1.0), s.seed, f"Q={w:g}·I"))
            add(Job(_wkey("hover", mode, s.final_horizon, 1.0, w), "hover",
                    mpc_overrides(s, mode, s.final_horizon, 1.0, w), s.seed, f"R={w:g}·I"))
    add(Job("pid/circle", "circle", {"controller.kind": s.pid_kind,
                                     f"controller.{s.pid_kind}.preset": "table3",
                                     **_dur(s)}, s.seed,
            "PID (Table III gains)"))
    add(Job("pid-tuned/circle", "circle", {"controller.kind": s.pid_kind,
                                            f"controller.{s.pid_kind}.preset": "tuned",
                                            **_dur(s)}, s.seed, "PID (tuned preset)"))
    add(Job("lqr/circle", "circle", {"controller.kind": "lqr", **_dur(s)}, s.seed,
            "LQR (saturated, Q = R = I)"))
    return jobs


def _wkey(sc: str, mode: str, n: int, q: float, r: float, terminal: str = "cost") -> str:
    return f"mpc/{sc}/{mode}/N{n}/q{q:g}/r{r:g}" + ("" if terminal == "cost" else f"/{terminal}")


def horizon_key(sc: str, mode: str, n: int, terminal: str = "cost") -> str:
    """Key of a horizon-study run (Q = R = I)."""
    return _wkey(sc, mode, n, 1.0, 1.0, terminal)


def final_key(sc: str, mode: str, s: StudySettings) -> str:
    """Key of the final-design run (N = final_horizon, Q = R = I)."""
    return _wkey(sc, mode, s.final_horizon, 1.0, 1.0)


def weight_key(which: str, mode: str, w: float, s: StudySettings) -> str:
    """Key of a Q-study (``which="q"``) or R-study run with scale ``w``."""
    q, r = (w, 1.0) if which == "q" else (1.0, w)
    return _wkey("hover", mode, s.final_horizon, q, r)


# ------------------------------------------------------------------------------ tables
def _num(v: Any) -> float:
    return float(v) if isinstance(v, (int, float)) and v is not None else math.nan


def horizon_table(recs: Mapping[str, RunRecord], s: StudySettings) -> list[dict[str, Any]]:
    """Table II rows: scenario, mode, terminal, N, our RMSE per axis, the paper's, status.

    The paper's value is given where the paper has that N (its numbers are for its own,
    constant-target, MPC; they are repeated on the preview rows for comparison).
    """
    rows = []
    for sc in SCENARIOS:
        for mode, term in s.horizon_variants():
            for n in s.horizons:
                r = recs[horizon_key(sc, mode, n, term)]
                row: dict[str, Any] = {"scenario": sc, "mode": mode, "terminal": term,
                                       "horizon": n}
                for a in AXES:
                    row[f"rmse_{a}"] = r.rmse(a)
                row["rmse_xyz"] = r.rmse("xyz")
                for a in AXES:
                    row[f"paper_{a}"] = (PAPER_TABLE_II[sc][a][PAPER_HORIZONS.index(n)]
                                         if n in PAPER_HORIZONS else math.nan)
                row["status"] = r.status_text()
                rows.append(row)
    return rows


def weight_table(recs: Mapping[str, RunRecord], s: StudySettings,
                 which: str) -> list[dict[str, Any]]:
    """Figs 3–5 rows (hover): scale, mode, RMSE, z settling time/overshoot, y peak error,
    control effort, and rotor-1 speed range [rad/s]."""
    rows = []
    for mode in MODES:
        for w in s.weights:
            r = recs[weight_key(which, mode, w, s)]
            st = r.metrics.get("settling_time", {}) if r.error is None else {}
            ov = r.metrics.get("overshoot", {}) if r.error is None else {}
            row: dict[str, Any] = {"weight": "Q" if which == "q" else "R", "scale": w,
                                   "mode": mode}
            for a in AXES:
                row[f"rmse_{a}"] = r.rmse(a)
            row["settling_z_s"] = _num(st.get("z"))
            row["overshoot_z_pct"] = 100 * _num(ov.get("z"))
            row["max_abs_y_m"] = (float(np.max(np.abs(r.x[:, 10]))) if r.x.size else math.nan)
            row["effort"] = _num(r.metrics.get("control_effort")) if r.error is None else math.nan
            w1 = r.rotor_speeds[:, 0] if r.rotor_speeds.size else np.array([math.nan])
            row["omega1_min"] = float(np.min(w1))
            row["omega1_max"] = float(np.max(w1))
            row["status"] = r.status_text()
            rows.append(row)
    return rows


def scenario_table(recs: Mapping[str, RunRecord], s: StudySettings) -> list[dict[str, Any]]:
    """Final-design rows (Figs 6–10): scenario, mode, RMSE and max error per axis, effort,
    median solver time [µs] (wall clock; not a reproducible number)."""
    rows = []
    for sc in SCENARIOS:
        for mode in MODES:
            r = recs[final_key(sc, mode, s)]
            row: dict[str, Any] = {"scenario": sc, "mode": mode}
            for a in (*AXES, "xyz"):
                row[f"rmse_{a}"] = r.rmse(a)
            me = r.metrics.get("max_error", {}) if r.error is None else {}
            for a in AXES:
                row[f"max_error_{a}"] = _num(me.get(a))
            row["effort"] = _num(r.metrics.get("control_effort")) if r.error is None else math.nan
            row["solve_median_us"] = _num(r.metrics.get("solve_time_us", {}).get("median"))
            row["status"] = r.status_text()
            rows.append(row)
    return rows


def compare_table(recs: Mapping[str, RunRecord], s: StudySettings) -> list[dict[str, Any]]:
    """Table IV rows on the circle: our MPC (both modes), the PID with Table III's gains (the
    paper's row) and with the softer ``tuned`` preset, and the LQR; the paper's values."""
    entries = [("MPC", "paper", final_key("circle", "paper", s), "MPC"),
               ("MPC", "preview", final_key("circle", "preview", s), "MPC"),
               ("PID", "", "pid/circle", "PID"),
               ("PID", "tuned", "pid-tuned/circle", ""),
               ("LQR", "", "lqr/circle", "")]
    rows = []
    for ctrl, mode, key, paper_row in entries:
        r = recs[key]
        row: dict[str, Any] = {"controller": ctrl, "mode": mode}
        for a in (*AXES, "xyz"):
            row[f"rmse_{a}"] = r.rmse(a)
        for a in AXES:
            row[f"paper_{a}"] = PAPER_TABLE_IV[paper_row][a] if paper_row else math.nan
        row["solve_median_us"] = _num(r.metrics.get("solve_time_us", {}).get("median"))
        row["status"] = r.status_text()
        rows.append(row)
    return rows


def finite_rows(rows: Sequence[Mapping[str, Any]], cols: Sequence[str]) -> bool:
    """True if every row has finite values in ``cols``."""
    return all(math.isfinite(float(r[c])) for r in rows for c in cols)
