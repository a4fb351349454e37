"""Clean interrupts, tested by signalling a real child process that runs a small pool job.

The child (a tiny script using :mod:`quadmpc.runtime.interrupts`) starts two worker processes that
sleep; once both run, the test signals it (SIGTERM to the parent alone, or SIGINT to the whole
process group as Ctrl-C in a terminal does) and checks the exit status (143 / 130), that
standard error holds exactly one line and no traceback, and that no process of the run (workers,
multiprocessing's resource tracker) survives: every process the run started carries a unique
token in its environment, looked for in ``/proc``.
"""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import uuid
from pathlib import Path

import pytest

import quadmpc
from patience import patience
from quadmpc.runtime.interrupts import (
    EXIT_SIGINT,
    EXIT_SIGTERM,
    Terminated,
    exit_status,
    interrupt_message,
    process_pool,
    report_interrupt,
    run_interruptible,
    shutdown_executor,
    signals_as_interrupts,
    signals_deferred,
)

SRC = str(Path(quadmpc.__file__).resolve().parents[1])

SCRIPT = textwrap.dedent("""
    import os, sys, time
    from multiprocessing import get_context
    from pathlib import Path
    from quadmpc.runtime.interrupts import (ignore_sigint, interruptible_pool, run_interruptible,
                                    shutdown_pool)

    def job(i):
        (Path(os.environ["PIDDIR"]) / str(os.getpid())).write_text(str(i))
        time.sleep(120)
        return i

    def with_executor():
        with interruptible_pool(2) as pool:
            for f in [pool.submit(job, i) for i in range(4)]:
                f.result()
        return 0

    def with_pool():
        pool = get_context("spawn").Pool(2, initializer=ignore_sigint)
        try:
            pool.map(job, range(4))
        except BaseException:
            shutdown_pool(pool)
            raise
        return 0

    def bare():  # what the helpers replace: a plain pool and the default SIGTERM action
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
            for f in [pool.submit(job, i) for i in range(4)]:
                f.result()
        return 0

    if __name__ == "__main__":
        if sys.argv[1] == "bare":
            sys.exit(bare())
        main = {"executor": with_executor, "pool": with_pool}[sys.argv[1]]
        sys.exit(run_interruptible(main, prog="toy"))
""")


def _tagged(token: str) -> list[int]:
    """Live processes whose environment carries ``token``."""
    found = []
    needle = f"QUADMPC_TEST_TOKEN={token}".encode()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            if needle in (d / "environ").read_bytes():
                found.append(int(d.name))
        except OSError:
            continue
    return found


def _signal_run(tmp_path: Path, mode: str, sig: int,
                group: bool, grace: float = 10.0) -> tuple[int, str, list[int], list[int]]:
    script = tmp_path / "toy.py"
    script.write_text(SCRIPT)
    piddir = tmp_path / "pids"
    piddir.mkdir()
    token = uuid.uuid4().hex
    env = {**os.environ, "PIDDIR": str(piddir), "QUADMPC_TEST_TOKEN": token,
           "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, str(script), mode], env=env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + patience(90)
        while len(list(piddir.iterdir())) < 2:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the workers did not start"
            time.sleep(0.05)
        workers = [int(p.name) for p in piddir.iterdir()]
        if group:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        proc.wait(timeout=patience(60))
        left = _tagged(token)
        deadline = time.monotonic() + patience(grace)
        while left and time.monotonic() < deadline:  # the tracker exits on EOF, a moment later
            time.sleep(0.1)
            left = _tagged(token)
        for pid in left:  # leftovers hold the pipes open: stop them before reading
            os.kill(pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=patience(60))
        return proc.returncode, err.decode(), sorted(left), sorted(workers)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in _tagged(token):  # only processes this test started carry the token
            os.kill(pid, signal.SIGKILL)


@pytest.mark.parametrize(("mode", "sig", "group", "status", "name"), [
    ("executor", signal.SIGTERM, False, EXIT_SIGTERM, "SIGTERM"),
    ("executor", signal.SIGINT, True, EXIT_SIGINT, "SIGINT"),
    ("pool", signal.SIGTERM, False, EXIT_SIGTERM, "SIGTERM"),
])
def test_signalled_run_stops_cleanly(tmp_path: Path, mode: str, sig: int, group: bool,
                                     status: int, name: str) -> None:
    rc, err, left, _ = _signal_run(tmp_path, mode, sig, group)
    assert rc == status, err
    assert "Traceback" not in err
    assert err.splitlines() == [f"toy: interrupted ({name})"], err
    assert left == [], f"processes left behind: {left}"


def test_the_leak_check_sees_what_a_bare_pool_leaves_behind(tmp_path: Path) -> None:
    # the baseline the helpers fix: SIGTERM kills the parent, its workers stay behind
    rc, _, left, workers = _signal_run(tmp_path, "bare", signal.SIGTERM, False, grace=0.5)
    assert rc == -signal.SIGTERM
    assert set(workers) <= set(left)


# ------------------------------------------------------------------------ in-process units
def test_exit_status_and_message() -> None:
    assert (EXIT_SIGINT, EXIT_SIGTERM) == (130, 143)
    assert exit_status(KeyboardInterrupt()) == 130
    assert exit_status(Terminated(signal.SIGTERM)) == 143
    assert exit_status(Terminated(signal.SIGHUP)) == 129
    assert exit_status(RuntimeError()) == 1
    assert interrupt_message(Terminated(signal.SIGTERM), "quadmpc") == \
        "quadmpc: interrupted (SIGTERM)"
    buf = io.StringIO()
    assert report_interrupt(KeyboardInterrupt(), "q", buf) == 130
    assert buf.getvalue() == "q: interrupted (SIGINT)\n"
    assert isinstance(Terminated(signal.SIGTERM), KeyboardInterrupt)


def test_sigterm_raises_inside_and_handler_is_restored() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated) as ei, signals_as_interrupts():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises at the next bytecode
    assert ei.value.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is before


def test_run_interruptible_returns_the_status(capsys: pytest.CaptureFixture[str]) -> None:
    def main() -> int:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)
        return 0

    assert run_interruptible(main, prog="x") == 143
    assert capsys.readouterr().err == "x: interrupted (SIGTERM)\n"
    assert run_interruptible(lambda: 7) == 7


def test_process_pool_checks_its_argument() -> None:
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="max_workers"):
            process_pool(bad)  # type: ignore[arg-type]


def _exit_past_a_stuck_thread(tmp_path: Path, setup: str = "") -> subprocess.CompletedProcess[str]:
    """Run a script that starts a thread that never ends (after ``setup``), reports, and
    exits through ``exit_after_interrupt(130, 0.1, [thread])``."""
    script = tmp_path / "stuck.py"
    script.write_text(textwrap.dedent("""
        import multiprocessing, sys, threading
        from quadmpc.runtime.interrupts import exit_after_interrupt
        {setup}
        t = threading.Thread(target=threading.Event().wait)  # never ends, not a daemon
        t.start()
        print("reported", flush=True)
        sys.exit(exit_after_interrupt(130, 0.1, [t]))
    """).format(setup=setup))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([SRC, os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, str(script)], env=env, capture_output=True,
                          text=True, timeout=patience(60))


def test_a_thread_left_running_does_not_hold_the_exit(tmp_path: Path) -> None:
    proc = _exit_past_a_stuck_thread(tmp_path)
    assert proc.returncode == 130 and proc.stdout == "reported\n"


def test_an_exit_past_a_stuck_thread_leaves_no_semaphore_behind(tmp_path: Path) -> None:
    """The process exits at once past a thread left running (``os._exit``), yet the named
    semaphores of its queues are unlinked first: the resource tracker has none to report as
    leaked (a ``UserWarning`` on stderr otherwise, seen after a signalled campaign)."""
    proc = _exit_past_a_stuck_thread(  # a queue: semaphores the resource tracker knows of
        tmp_path, 'q = multiprocessing.get_context("spawn").Queue()')
    assert proc.returncode == 130 and proc.stdout == "reported\n"
    assert proc.stderr == "", proc.stderr


def test_exit_after_interrupt_returns_the_status_when_nothing_is_left() -> None:
    from quadmpc.runtime.interrupts import exit_after_interrupt

    assert exit_after_interrupt(143) == 143


@pytest.mark.parametrize(("sig", "exc"), [(signal.SIGTERM, Terminated),
                                          (signal.SIGINT, KeyboardInterrupt)])
def test_a_signal_inside_signals_deferred_takes_effect_when_the_block_ends(
        sig: int, exc: type[BaseException]) -> None:
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    reached = []
    with pytest.raises(exc), signals_as_interrupts(), signals_deferred():
        # sent from a thread that does not block it: the kernel may deliver it there, and
        # Python would run the handler in the main thread, inside the block, all the same
        t = threading.Thread(target=os.kill, args=(os.getpid(), sig))
        t.start()
        t.join()
        time.sleep(0.3)  # the handler would run at the next bytecode
        os.kill(os.getpid(), sig)  # and one blocked in this thread
        time.sleep(0.1)
        reached.append(True)  # the block ran to its end
    assert reached == [True]
    assert {s: signal.getsignal(s) for s in before} == before


def test_shutdown_executor_ends_the_pool_manager_before_it_returns() -> None:
    """The executor's management thread has ended and left ``concurrent.futures``' exit-hook
    table when ``shutdown_executor`` returns: left running, it closes its wake-up pipe while
    the interpreter's exit hook writes to it (an ``OSError: [Errno 9]`` traceback at exit
    after an interrupt). ``ProcessPoolExecutor.shutdown(wait=False)`` drops the executor's
    reference to that thread, so it must be taken before."""
    import concurrent.futures.process as cfp
    from concurrent.futures import ProcessPoolExecutor

    for _ in range(3):
        pool = ProcessPoolExecutor(2)
        futures = [pool.submit(time.sleep, 30.0) for _ in range(4)]
        while not any(f.running() for f in futures):
            time.sleep(0.01)
        manager = pool._executor_manager_thread
        assert manager is not None and manager.is_alive()
        shutdown_executor(pool, timeout=patience(5.0))
        assert not manager.is_alive()
        assert manager not in cfp._threads_wakeups
