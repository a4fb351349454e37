"""SIGINT and SIGTERM on real command-line runs: workers stopped, nothing left behind, one line,
exit 130/143, the partial marker in the output folder."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from patience import patience

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _session_members(sid: int) -> list[int]:
    """Processes of session ``sid`` (the command started its own session)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid and fields[0] != "Z":  # fields[3]: session id
            out.append(int(d))
    return out


def _start(argv: list[str], tmp: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.Popen([sys.executable, "-m", "quadmpc", *argv], cwd=tmp, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for(cond: object, timeout: float) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if cond():  # type: ignore[operator]
            return True
        time.sleep(0.1)
    return False


def _interrupt(proc: subprocess.Popen[str], sig: int, ready: object,
               timeout: float = 120) -> tuple[int, str, str]:
    assert _wait_for(ready, patience(timeout)), "the command never got going"
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)  # Ctrl-C reaches the whole foreground process group
    else:
        os.kill(proc.pid, sig)  # a job scheduler signals the main process
    try:
        out, err = proc.communicate(timeout=patience(60))
    finally:
        if proc.poll() is None:  # pragma: no cover - only if the test fails
            os.killpg(proc.pid, signal.SIGKILL)
    return proc.returncode, out, err


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_stops_a_montecarlo_campaign_and_its_workers(tmp_path: Path, sig: int,
                                                           status: int) -> None:
    out = tmp_path / "mc"
    # long enough not to finish before the signal (two PID controllers fly 40 draws in ~2 s)
    proc = _start(["montecarlo", "--runs", "2000", "--workers", "2", "--controllers",
                   "pid,pid_tuned", "--out", str(out), "--no-plot", "--progress", "off"],
                  tmp_path)
    # going: the folder is locked and both workers (plus the resource tracker) are alive
    rc, stdout, err = _interrupt(
        proc, sig, lambda: (out / "PARTIAL.json").exists()
        and len(_session_members(proc.pid)) >= 4)
    assert rc == status, err
    assert "Traceback" not in err and "Traceback" not in stdout, err
    assert err.strip().splitlines() == [
        f"quadmpc montecarlo: interrupted ({signal.Signals(sig).name})"], err
    assert "continue with --resume" in stdout, stdout
    assert _wait_for(lambda: not _session_members(proc.pid), patience(30)), \
        f"left behind: {_session_members(proc.pid)}"
    marker = json.loads((out / "PARTIAL.json").read_text())
    assert marker["state"] == "incomplete" and marker["command"] == "quadmpc montecarlo"
    assert (out / "runs.csv").read_text().startswith("controller,draw,")


def test_sigterm_stops_reproduce_quick(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    proc = _start(["reproduce", "--quick", "--workers", "2", "--out", str(out),
                   "--no-progress"], tmp_path)
    rc, stdout, err = _interrupt(
        proc, signal.SIGTERM, lambda: (out / "PARTIAL.json").exists()
        and len(_session_members(proc.pid)) >= 4)
    assert rc == 143, err
    assert "Traceback" not in err and "Traceback" not in stdout, err
    assert err.strip().splitlines()[-1] == "quadmpc reproduce: interrupted (SIGTERM)", err
    assert sum("Error" in line for line in err.splitlines()) == 0, err
    assert _wait_for(lambda: not _session_members(proc.pid), patience(30)), \
        f"left behind: {_session_members(proc.pid)}"
    assert json.loads((out / "PARTIAL.json").read_text())["state"] == "incomplete"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False  # the report says so too


def test_workers_end_with_a_killed_campaign_and_resume_completes_it(tmp_path: Path) -> None:
    """``kill -9`` of the main process runs no cleanup at all: the workers notice that their
    parent is gone and exit (the resource tracker with them), and ``--resume`` then gives
    the table of an uninterrupted campaign, byte for byte."""
    from quadmpc.cli import main

    flags = ["montecarlo", "--runs", "200", "--controllers", "pid,pid_tuned", "--duration", "2",
             "--settle-time", "1", "--no-plot", "--progress", "off"]
    cut = tmp_path / "cut"
    proc = _start([*flags, "--workers", "2", "--out", str(cut)], tmp_path)
    try:
        # going: some rows written and both workers (plus the resource tracker) alive
        assert _wait_for(lambda: len(_session_members(proc.pid)) >= 4
                         and (cut / "runs.csv").is_file()
                         and len((cut / "runs.csv").read_text().splitlines()) > 1, 120), \
            "the campaign never got going"
        assert proc.poll() is None, "the campaign ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)  # (not communicate: orphaned workers would hold its pipes)
        # not a wall-clock bound on the watch itself: only "gone, eventually"
        assert _wait_for(lambda: not _session_members(proc.pid), 30), \
            f"left behind: {_session_members(proc.pid)}"
    finally:
        if _session_members(proc.pid):  # pragma: no cover - only if the test fails
            os.killpg(proc.pid, signal.SIGKILL)
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()
    assert len((cut / "runs.csv").read_text().splitlines()) < 401  # it was cut short
    assert main([*flags, "--workers", "1", "--out", str(cut), "--resume"]) == 0
    full = tmp_path / "full"
    assert main([*flags, "--workers", "1", "--out", str(full)]) == 0
    assert (cut / "runs.csv").read_bytes() == (full / "runs.csv").read_bytes()
