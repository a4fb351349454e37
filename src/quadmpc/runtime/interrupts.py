"""Clean interrupts: SIGINT and SIGTERM stop a command, its workers with it, in one line.

A long command (a sweep, a Monte-Carlo campaign, the paper reproduction) must stop cleanly
when the user presses Ctrl-C (SIGINT) or a job scheduler sends SIGTERM:

* :func:`signals_as_interrupts` turns SIGTERM into :class:`Terminated`, a subclass of
  :class:`KeyboardInterrupt`, so every ``except KeyboardInterrupt`` / ``finally`` path that
  saves partial results and stops workers runs for both signals; SIGINT raises
  :class:`SignalInterrupt`, which :func:`from_signal` tells apart from a ``raise
  KeyboardInterrupt`` in some code (a plug-in's, say).
* :func:`process_pool` makes a :class:`~concurrent.futures.ProcessPoolExecutor` whose workers
  ignore SIGINT: Ctrl-C reaches the whole terminal process group, and only the parent should
  react (the workers would otherwise each print a ``KeyboardInterrupt`` traceback).
* :func:`shutdown_executor` / :func:`shutdown_pool` stop a pool *now*: pending tasks are
  cancelled, workers are terminated (killed if they do not stop within ``timeout``) and
  reaped. With no worker left holding it open, multiprocessing's resource-tracker process
  exits with the parent. :func:`interruptible_pool` wraps both in a ``with`` block.
* a parent killed outright (SIGKILL) runs none of that: each worker of :func:`process_pool`
  watches its parent (:mod:`quadmpc.runtime.parent_watch`) and exits within half a second
  of it; the resource tracker follows once no worker holds its pipe.
* :func:`exit_status` and :func:`report_interrupt` give the shell convention (128 + signal
  number: **130** for SIGINT, **143** for SIGTERM) and print exactly one line, no traceback.

Signal handlers can only be installed from the main thread; elsewhere
:func:`signals_as_interrupts` does nothing.
"""

from __future__ import annotations

import concurrent.futures.process
import contextlib
import functools
import io
import multiprocessing
import multiprocessing.pool
import multiprocessing.util
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from multiprocessing.context import BaseContext
from types import FrameType
from typing import Any, TextIO

from quadmpc.runtime.parent_watch import watch_parent

__all__ = [
    "EXIT_SIGINT",
    "EXIT_SIGTERM",
    "SignalInterrupt",
    "Terminated",
    "exit_after_interrupt",
    "exit_status",
    "from_signal",
    "ignore_sigint",
    "interrupt_message",
    "interruptible_pool",
    "process_pool",
    "report_interrupt",
    "run_interruptible",
    "shutdown_executor",
    "shutdown_pool",
    "signals_as_interrupts",
    "signals_deferred",
]

EXIT_SIGINT = 128 + int(signal.SIGINT)
"""Exit status after SIGINT (Ctrl-C): 130."""

EXIT_SIGTERM = 128 + int(signal.SIGTERM)
"""Exit status after SIGTERM: 143."""


class SignalInterrupt(KeyboardInterrupt):
    """A :class:`KeyboardInterrupt` known to come from a signal (raised in the main thread by
    the handlers of :func:`signals_as_interrupts`), not from a ``raise`` in some code.

    Parameters
    ----------
    signum : int
        The signal received (e.g. ``signal.SIGINT``).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


class Terminated(SignalInterrupt):
    """Raised in the main thread when a signal other than SIGINT asks the program to stop.

    Parameters
    ----------
    signum : int
        The signal received (e.g. ``signal.SIGTERM``).
    """


def from_signal(exc: BaseException) -> bool:
    """Whether the interrupt ``exc`` may come from a signal (True) or was certainly raised by
    code (False: a :class:`KeyboardInterrupt` that is no :class:`SignalInterrupt` while this
    thread's SIGINT is ignored or handled by :func:`signals_as_interrupts`).

    Lets a caller tell a real Ctrl-C from a ``raise KeyboardInterrupt`` in a plug-in. Any
    other exception gives False.
    """
    if isinstance(exc, SignalInterrupt):
        return True
    if not isinstance(exc, KeyboardInterrupt):
        return False
    if threading.current_thread() is not threading.main_thread():
        return False  # signals are handled in the main thread only
    return signal.getsignal(signal.SIGINT) not in (signal.SIG_IGN, _raise_sigint,
                                                  _raise_terminated)


def exit_status(exc: BaseException) -> int:
    """Shell exit status for an interrupt: ``128 + signal number``.

    :class:`Terminated` gives ``128 + exc.signum`` (143 for SIGTERM); any other
    :class:`KeyboardInterrupt` is SIGINT (130). Other exceptions give 1.
    """
    if isinstance(exc, SignalInterrupt):
        return 128 + exc.signum
    if isinstance(exc, KeyboardInterrupt):
        return EXIT_SIGINT
    return 1


def interrupt_message(exc: BaseException, prog: str = "quadmpc") -> str:
    """The one line to print for an interrupt, e.g. ``"quadmpc: interrupted (SIGTERM)"``."""
    name = (signal.Signals(exc.signum).name if isinstance(exc, SignalInterrupt) else "SIGINT")
    return f"{prog}: interrupted ({name})"


def report_interrupt(exc: BaseException, prog: str = "quadmpc",
                     stream: TextIO | None = None) -> int:
    """Print :func:`interrupt_message` as one line (default: standard error) and return
    :func:`exit_status`."""
    out = sys.stderr if stream is None else stream
    with contextlib.suppress(OSError, ValueError):  # a closed pipe must not raise again
        print(interrupt_message(exc, prog), file=out, flush=True)
    return exit_status(exc)


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    raise Terminated(signum)


def _raise_sigint(signum: int, frame: FrameType | None) -> None:
    raise SignalInterrupt(signum)


@contextlib.contextmanager
def signals_as_interrupts(
        signals: Iterable[int] = (signal.SIGTERM,)) -> Iterator[None]:
    """Within the block, the given signals raise :class:`Terminated` in the main thread, and
    SIGINT (where Python's default handler has it) raises :class:`SignalInterrupt`, a
    :class:`KeyboardInterrupt` that :func:`from_signal` recognises.

    The previous handlers are restored on exit. Outside the main thread this does nothing.

    Parameters
    ----------
    signals : iterable of int
        Signals to convert (default SIGTERM; SIGHUP is a common addition). SIGINT already
        raises :class:`KeyboardInterrupt` and need not be listed.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous: dict[int, Any] = {}
    try:
        for s in signals:
            previous[int(s)] = signal.signal(s, _raise_terminated)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            previous.setdefault(int(signal.SIGINT), signal.signal(signal.SIGINT, _raise_sigint))
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def run_interruptible(main: Callable[[], int], prog: str = "quadmpc",
                      signals: Iterable[int] = (signal.SIGTERM,)) -> int:
    """Call ``main()`` with :func:`signals_as_interrupts`; an interrupt prints one line and
    returns 130 (SIGINT) or 128 + signal (e.g. 143) instead of raising.

    Returns
    -------
    int
        ``main()``'s status, or the interrupt's exit status.
    """
    try:
        with signals_as_interrupts(signals):
            return main()
    except KeyboardInterrupt as exc:
        return exit_after_interrupt(report_interrupt(exc, prog))


def exit_after_interrupt(status: int, timeout: float = 5.0,
                         threads: Iterable[threading.Thread] | None = None) -> int:
    """``status``; or, if a pool stopped by :func:`shutdown_executor` left its management
    thread running and it is still alive ``timeout`` seconds later, exit the process at once
    with ``status`` (``os._exit``, after flushing stdout and stderr).

    An interrupt can arrive while a pool's management thread is mid-operation; after its
    workers are stopped such a thread may never end, and the interpreter would wait for it
    at exit. Everything this package writes is finished (or left as a partial record) before
    the interrupt is reported, so nothing is lost by not waiting.

    Parameters
    ----------
    status : int
        The exit status (e.g. from :func:`report_interrupt`).
    timeout : float
        Seconds to wait for each such thread [s].
    threads : iterable of threading.Thread, optional
        The threads to wait for instead of the recorded management threads.
    """
    stuck = [t for t in (_STUCK if threads is None else threads) if t.is_alive()]
    if threads is None:
        _STUCK.clear()
    for t in stuck:
        t.join(timeout)
    if any(t.is_alive() for t in stuck):
        _release_semaphores()
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(status)
    return status


def _release_semaphores() -> None:
    """Run the first stage of ``multiprocessing``'s exit (its finalizers of priority ≥ 0),
    which ``os._exit`` skips: it unlinks the named semaphores of the stopped pool's queues.
    Left behind, the resource tracker unlinks them itself and reports them as leaked
    (a ``UserWarning`` on stderr). Anything a finalizer prints is dropped."""
    run = getattr(multiprocessing.util, "_run_finalizers", None)
    if run is None:
        return
    with contextlib.suppress(Exception), contextlib.redirect_stderr(io.StringIO()):
        run(0)


def ignore_sigint() -> None:
    """Worker initializer: ignore SIGINT (the parent handles Ctrl-C and stops the worker)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


_SPAWN_BLOCKED = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back (not lost) within the block: start worker processes here.

    A signal that arrives meanwhile takes effect when the block ends, so an interrupt never
    cuts a worker's start-up in half (a child whose parent stopped before sending it its
    start-up data prints an ``EOFError`` traceback). Two things hold it back:

    * the signals are blocked in this thread (``pthread_sigmask``), and a child inherits
      that through ``fork`` and ``exec``, so a Ctrl-C that reaches the whole process group
      while a worker is starting cannot print a traceback from it either (the workers of
      :func:`process_pool` unblock SIGTERM and ignore SIGINT in their initializer);
    * in the main thread their Python handlers only record them: the kernel delivers a
      signal sent to the process to any thread that does not block it (numpy's BLAS
      threads, for instance), and Python then runs the handler in the main thread even
      though the main thread blocks it. A recorded signal is raised again when the block
      ends, with the handlers of before.

    Does nothing where :func:`signal.pthread_sigmask` is missing.
    """
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is None:  # pragma: no cover - non-POSIX
        yield
        return
    recorded: list[int] = []
    saved: dict[int, Any] = {}
    if threading.current_thread() is threading.main_thread():
        for s in _SPAWN_BLOCKED:
            saved[s] = signal.signal(s, lambda signum, _frame: recorded.append(signum))
    old = mask(signal.SIG_BLOCK, _SPAWN_BLOCKED)
    try:
        yield
    finally:
        for sig, h in saved.items():
            signal.signal(sig, signal.SIG_DFL if h is None else h)
        mask(signal.SIG_SETMASK, old)  # a blocked one is delivered here, to its handler
        for num in dict.fromkeys(recorded):
            signal.raise_signal(num)


def _init_worker(initializer: Callable[..., object] | None, initargs: tuple[Any, ...],
                 parent: int | None = None) -> None:
    ignore_sigint()
    mask = getattr(signal, "pthread_sigmask", None)
    if mask is not None:  # started inside signals_deferred(): let terminate() work again
        mask(signal.SIG_UNBLOCK, _SPAWN_BLOCKED)
    if parent is not None:
        watch_parent(parent)
    if initializer is not None:
        initializer(*initargs)


def process_pool(max_workers: int, *, mp_context: BaseContext | None = None,
                 initializer: Callable[..., object] | None = None,
                 initargs: tuple[Any, ...] = ()) -> ProcessPoolExecutor:
    """A :class:`~concurrent.futures.ProcessPoolExecutor` whose workers ignore SIGINT and
    end by themselves when this process is gone (within
    :data:`~quadmpc.runtime.parent_watch.PARENT_POLL_S` seconds,
    :func:`~quadmpc.runtime.parent_watch.watch_parent`): a parent killed with SIGKILL leaves
    no idle workers behind.

    Parameters
    ----------
    max_workers : int
        Number of worker processes (≥ 1).
    mp_context : multiprocessing context, optional
        Default: ``"spawn"`` (fresh interpreters, safe whatever threads the parent runs).
    initializer, initargs
        Run in each worker after SIGINT is ignored.

    Raises
    ------
    ValueError
        ``max_workers`` is not a positive integer.
    """
    if isinstance(max_workers, bool) or not isinstance(max_workers, int) or max_workers < 1:
        raise ValueError(f"max_workers must be a positive integer, got {max_workers!r}")
    ctx = mp_context if mp_context is not None else multiprocessing.get_context("spawn")
    return ProcessPoolExecutor(max_workers=max_workers, mp_context=ctx,
                               initializer=functools.partial(_init_worker, initializer,
                                                             tuple(initargs), os.getpid()))


@contextlib.contextmanager
def _signals_ignored() -> Iterator[None]:
    """SIGINT/SIGTERM ignored within the block (main thread only): a second Ctrl-C must not
    interrupt the cleanup of the first."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    saved = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in saved.items():
            signal.signal(s, h)


_STUCK: list[threading.Thread] = []
"""Management threads of stopped pools that had not ended (see :func:`exit_after_interrupt`)."""


def _stop(procs: list[Any], timeout: float) -> None:
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout)
            if p.is_alive():
                p.kill()
                p.join(timeout)


def shutdown_executor(pool: ProcessPoolExecutor, *, timeout: float = 5.0) -> None:
    """Stop a process pool now: cancel pending tasks, terminate and reap every worker.

    Workers that do not exit within ``timeout`` seconds of SIGTERM are killed (SIGKILL).
    SIGINT and SIGTERM are ignored while this runs (main thread), so repeated Ctrl-C cannot
    leave it half done. The worker table is CPython's ``ProcessPoolExecutor._processes``; if
    an implementation lacks it, every live :func:`multiprocessing.active_children` process is
    stopped instead.

    Parameters
    ----------
    pool : ProcessPoolExecutor
    timeout : float
        Seconds to wait for each worker after terminating it, and again after killing it.
    """
    with _signals_ignored():
        table = getattr(pool, "_processes", None)
        procs = (list(table.values()) if isinstance(table, dict)
                 else multiprocessing.active_children())
        # taken before shutdown(), which drops the executor's reference to it
        manager = getattr(pool, "_executor_manager_thread", None)
        pool.shutdown(wait=False, cancel_futures=True)
        _stop(procs, timeout)
        # the executor's management thread sees its workers gone and ends; joined with a
        # bound (an interrupt can leave it waiting: see exit_after_interrupt). Left running,
        # it would close its wake-up pipe while the interpreter's exit hook writes to it
        # (an ``OSError: [Errno 9]`` traceback at exit)
        if manager is None:
            pool.shutdown(wait=True)
        else:
            manager.join(timeout)
            if manager.is_alive():
                _STUCK.append(manager)
            else:  # ended: the interpreter's exit hook must not wake it through its pipe
                _forget_wakeup(manager)


def _forget_wakeup(manager: threading.Thread) -> None:
    """Drop an ended management thread from ``concurrent.futures``' exit hook table.

    At interpreter exit CPython 3.11 writes to every recorded thread's wake-up pipe; after an
    interrupt that pipe's descriptor can already be gone (an ``OSError: [Errno 9]``
    traceback at exit). The thread has ended, so there is nothing to wake."""
    table = getattr(concurrent.futures.process, "_threads_wakeups", None)
    if table is not None:
        with contextlib.suppress(Exception):
            table.pop(manager, None)


def shutdown_pool(pool: multiprocessing.pool.Pool, *, timeout: float = 5.0) -> None:
    """Stop a :class:`multiprocessing.pool.Pool` now: terminate and reap its workers.

    Parameters
    ----------
    pool : multiprocessing.pool.Pool
    timeout : float
        Seconds to wait for each worker that survives ``Pool.terminate``.
    """
    with _signals_ignored():
        procs = list(getattr(pool, "_pool", []) or [])
        pool.terminate()
        pool.join()
        _stop([p for p in procs if p.is_alive()], timeout)


@contextlib.contextmanager
def interruptible_pool(max_workers: int, *, mp_context: BaseContext | None = None,
                       initializer: Callable[..., object] | None = None,
                       initargs: tuple[Any, ...] = (),
                       timeout: float = 5.0) -> Iterator[ProcessPoolExecutor]:
    """:func:`process_pool` in a ``with`` block: a normal exit waits for the workers; any
    exception, an interrupt included, stops them with :func:`shutdown_executor`."""
    pool = process_pool(max_workers, mp_context=mp_context, initializer=initializer,
                        initargs=initargs)
    try:
        yield pool
    except BaseException:
        shutdown_executor(pool, timeout=timeout)
        raise
    pool.shutdown(wait=True)
