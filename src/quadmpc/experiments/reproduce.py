"""``quadmpc reproduce``: the paper's §V in one command — tables, figures, a report.

:func:`reproduce` plans every run of every study (:mod:`.studies`), runs them together with
:func:`~quadmpc.experiments.parallel.map_tasks` (a local process pool, sequentially, or on a Dask
cluster), computes the stability certificate alongside, and writes into the output folder::

    report.md  report.html  summary.json
    tables/horizon.csv  tables/q_study.csv  tables/r_study.csv  tables/scenarios.csv
    tables/mpc_vs_pid.csv  figures/*.png  runs/*.json  (one per run, written as it finishes)

Nothing is lost on failure: each run's metrics are saved the moment it finishes; a run that
fails is recorded with its reason and its table cells show "—"; an interrupted reproduction
still writes its report from what finished, marked as incomplete.
"""

from __future__ import annotations

import datetime as _dt
import json
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from quadmpc.defaults import HORIZON
from quadmpc.errors import ConfigError
from quadmpc.experiments.flight_check import FlightMonitor
from quadmpc.experiments.paper_report import build_outputs
from quadmpc.experiments.parallel import TaskFailure, map_tasks
from quadmpc.experiments.studies import Job, StudySettings, plan_jobs, run_job
from quadmpc.runtime.io import RunRecord, to_jsonable
from quadmpc.runtime.outputs import GuardedOutputDir

__all__ = ["CertificateJob", "ReproduceOutcome", "provenance", "reproduce", "run_task"]

OUTPUT_FILES = ("report.md", "report.html", "summary.json", "tables/horizon.csv",
                "tables/q_study.csv", "tables/r_study.csv", "tables/scenarios.csv",
                "tables/mpc_vs_pid.csv")
"""Files every reproduction writes (figures come in addition)."""


@dataclass(frozen=True)
class CertificateJob:
    """The stability certificate (paper §IV) of the final design, run as one task."""

    horizon: int = HORIZON
    quick: bool = False
    seed: int = 0
    key: str = "certificate"


def run_task(item: Job | CertificateJob) -> Any:
    """Top-level task of the reproduction: a closed-loop run, or the certificate.

    Every run flies its controller inside a :class:`~.flight_check.FlightMonitor`; for an
    MPC its feasibility and cost-decrease margins land in ``metrics["flight_check"]``.
    """
    if isinstance(item, CertificateJob):
        return _certificate(item)
    monitors: list[FlightMonitor] = []

    def wrap(ctrl: Any) -> FlightMonitor:
        monitors.append(FlightMonitor(ctrl))
        return monitors[-1]

    rec = run_job(item, wrap=wrap)
    if monitors and monitors[0].monitored and rec.error is None:
        rec.metrics["flight_check"] = monitors[0].summary()
    return rec


def _certificate(job: CertificateJob) -> dict[str, Any]:
    """Run :func:`quadmpc.analysis.stability.certify`; never raises."""
    t0 = time.perf_counter()
    try:
        from quadmpc.analysis import stability
    except ImportError as exc:
        return {"available": False, "reason": f"quadmpc.analysis.stability not available ({exc})"}
    certify = getattr(stability, "certify", None)
    if certify is None:
        return {"available": False, "reason": "quadmpc.analysis.stability has no certify()"}
    try:
        cert = certify(horizon=job.horizon, quick=job.quick, seed=job.seed)
    except Exception as exc:
        return {"available": True, "error": f"{type(exc).__name__}: {exc}",
                "wall_s": time.perf_counter() - t0}
    out: dict[str, Any] = {"available": True, "error": None,
                           "wall_s": time.perf_counter() - t0}
    if isinstance(cert, Mapping):
        out["result"] = to_jsonable({k: v for k, v in cert.items() if not str(k).startswith("_")})
    else:
        out["result"] = {"value": repr(cert)}
    return out


@dataclass
class ReproduceOutcome:
    """What :func:`reproduce` wrote and found.

    Attributes
    ----------
    out : Path
        The output folder.
    summary : dict
        The content of ``summary.json``.
    failures : list of str
        One line per run or figure that failed.
    complete : bool
        False if interrupted before every run finished.
    wall_s : float
        Total wall time [s].
    """

    out: Path
    summary: dict[str, Any]
    failures: list[str] = field(default_factory=list)
    complete: bool = True
    wall_s: float = 0.0


# --------------------------------------------------------------------------- provenance
def _git_revision() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=False)
        if rev.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=5, check=False)
        return rev.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def provenance(seed: int, argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Versions of Python and the libraries, platform, git revision (if the package runs from
    a git checkout), seed, command line and UTC time."""
    from importlib import metadata

    versions: dict[str, str | None] = {"python": platform.python_version()}
    for pkg in ("quadmpc", "numpy", "scipy", "matplotlib", "daqp", "tqdm", "plotly", "dask",
                "distributed"):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    return {"versions": versions, "platform": platform.platform(), "git_revision":
            _git_revision(), "seed": seed,
            "command": " ".join(["quadmpc", *(argv if argv is not None else sys.argv[1:])]),
            "utc": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")}


# --------------------------------------------------------------------------- outputs
def _safe_name(key: str) -> str:
    return "".join(c if c.isalnum() or c in "-._" else "_" for c in key.replace("/", "__"))


def _record_json(rec: RunRecord) -> dict[str, Any]:
    return {"key": rec.key, "scenario": rec.source, "label": rec.label,
            "overrides": rec.overrides, "status": rec.status_text(), "error": rec.error,
            "exit_reason": rec.exit_reason, "metrics": rec.metrics, "wall_s": rec.wall_s}


def _check_outputs(out: GuardedOutputDir, force: bool) -> None:
    """Refuse, before anything runs, a folder holding an earlier reproduction (without force:
    a file in ``runs/``, ``figures/`` or ``tables/``, or any of :data:`OUTPUT_FILES` and
    ``certificate.json``), and any of those names that leads out of the folder (through a
    symbolic link), with or without force."""
    root = out.root
    if not force:
        for sub in ("runs", "figures", "tables"):
            d = root / sub
            if d.is_dir() and not d.is_symlink() and any(d.iterdir()):
                first = sorted(d.iterdir())[0]
                raise ConfigError(f"{first} already exists; pass --force to overwrite "
                                  "(or choose another --out)")
    out.files(*OUTPUT_FILES, "certificate.json")
    out.folder("runs")


def reproduce(
    out: str | Path,
    quick: bool = False,
    workers: int | None = None,
    scheduler: Any = None,
    force: bool = False,
    progress: bool = True,
    settings: StudySettings | None = None,
    argv: Sequence[str] | None = None,
    log: Callable[[str], None] | None = None,
) -> ReproduceOutcome:
    """Reproduce the paper's §V into ``out``.

    Parameters
    ----------
    out : str or Path
        Output folder (created).
    quick : bool
        Short runs and fewer points (under 30 s; what the tests use).
    workers, scheduler
        Where the runs go (see :func:`~quadmpc.experiments.parallel.map_tasks`).
    force : bool
        Overwrite an earlier reproduction in ``out``.
    progress : bool
        Progress bar on stderr.
    settings : StudySettings, optional
        Override the study plan (default ``StudySettings.make(quick)``).
    argv : sequence of str, optional
        Command line recorded in the report.
    log : callable, optional
        Receives one-line progress messages (default: print to stderr).

    Returns
    -------
    ReproduceOutcome
    """
    say = log or (lambda m: print(m, file=sys.stderr))
    t0 = time.perf_counter()
    guard = GuardedOutputDir(out, force, command="quadmpc reproduce")
    with guard:  # locked; the partial marker stays if anything raises (an interrupt too)
        _check_outputs(guard, force)
        outcome = _reproduce(guard, t0, quick, workers, scheduler, progress, settings, argv,
                             say)
        if not outcome.complete:
            guard.abandon("the task runner failed before every run finished")
    return outcome


def _reproduce(out: GuardedOutputDir, t0: float, quick: bool, workers: int | None,
               scheduler: Any, progress: bool, settings: StudySettings | None,
               argv: Sequence[str] | None, say: Callable[[str], None]) -> ReproduceOutcome:
    """The body of :func:`reproduce`, inside the locked output folder."""
    root = out.root
    s = settings or StudySettings.make(quick)
    jobs = plan_jobs(s)
    tasks: list[Job | CertificateJob] = [*jobs]
    if s.certificate:
        tasks.insert(0, CertificateJob(s.final_horizon, s.quick, s.seed))
    done: dict[int, Any] = {}

    def on_result(i: int, res: Any) -> None:
        done[i] = res
        if isinstance(res, RunRecord):
            out.write_text(f"runs/{_safe_name(res.key)}.json",
                           json.dumps(to_jsonable(_record_json(res)), indent=1,
                                      allow_nan=False))
            if res.error is not None:
                say(f"  run {res.key} failed: {res.error}")

    where = (f"on the Dask scheduler {scheduler}" if scheduler is not None else
             "sequentially" if workers == 1 else
             f"on {workers or 'all available'} local workers")
    say(f"quadmpc reproduce{' --quick' if s.quick else ''}: {len(jobs)} runs"
        f"{' + the stability certificate' if s.certificate else ''} {where} -> {root}")
    complete = True
    interrupted: KeyboardInterrupt | None = None
    aborted: str | None = None
    try:
        map_tasks(run_task, tasks, workers=workers, scheduler=scheduler, progress=progress,
                  desc="reproduce", return_exceptions=True, on_result=on_result)
    except KeyboardInterrupt as exc:  # SIGINT, or SIGTERM as interrupts.Terminated
        complete, interrupted = False, exc
        say("interrupted: writing the report from the runs that finished")
    except ConfigError:
        raise
    except Exception as exc:  # e.g. a worker process killed: keep what finished
        complete = False
        aborted = f"{type(exc).__name__}: {exc}"
        say(f"the task runner failed ({aborted}); writing the report from what finished")
    results: list[Any] = [done.get(i) for i in range(len(tasks))]
    records: dict[str, RunRecord] = {}
    cert = results.pop(0) if s.certificate else {
        "available": False, "reason": "not requested (StudySettings.certificate = False)"}
    for job, res in zip(jobs, results, strict=True):
        if isinstance(res, RunRecord):
            records[job.key] = res
        else:
            why = (res.error if isinstance(res, TaskFailure) else
                   "not run (interrupted)" if interrupted else
                   f"not run ({aborted})" if aborted else "not run")
            records[job.key] = RunRecord(job.key, job.source, dict(job.overrides), job.label,
                                         error=why)
    if isinstance(cert, TaskFailure):
        cert = {"available": True, "error": cert.error}
    elif cert is None:
        cert = {"available": False, "reason": "not run (interrupted)" if interrupted else
                f"not run ({aborted})" if aborted else "not run"}
    summary, failures = build_outputs(out, s, records, cert, provenance(s.seed, argv),
                                      complete=complete, wall_runs_s=time.perf_counter() - t0,
                                      where=where, say=say)
    outcome = ReproduceOutcome(root, summary, failures, complete)
    outcome.wall_s = time.perf_counter() - t0
    outcome.summary["runtime_s"] = outcome.wall_s
    out.write_text("summary.json",
                   json.dumps(to_jsonable(outcome.summary), indent=2, allow_nan=False) + "\n")
    if interrupted is not None:
        raise interrupted  # the folder keeps its partial marker
    return outcome
