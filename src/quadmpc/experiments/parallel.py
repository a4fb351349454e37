"""Run many independent tasks sequentially, on a local process pool, or on a Dask distributed
cluster, with the same results wherever they ran.

:func:`map_tasks` is a generic, order-preserving parallel ``map`` of a picklable top-level
function over a list of items (sequential, :class:`concurrent.futures.ProcessPoolExecutor`,
or ``dask.distributed``), with a tqdm progress bar. Sweeps, the Monte-Carlo campaign and the
reproduction studies are built on it.
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import traceback
import uuid
from collections.abc import Callable, Iterable
from concurrent.futures import as_completed
from dataclasses import dataclass
from typing import Any, TypeVar

from quadmpc.argcheck import truncate
from quadmpc.errors import ConfigError
from quadmpc.runtime.interrupts import process_pool, shutdown_executor, signals_deferred

__all__ = ["DASK_HINT", "TaskFailure", "check_scheduler", "map_tasks"]

T = TypeVar("T")
R = TypeVar("R")

DASK_HINT = "pip install quadmpc[dask]"
"""What to install for running on a Dask scheduler."""

@dataclass(frozen=True)
class TaskFailure:
    """A task that raised, returned in its place by ``map_tasks(..., return_exceptions=True)``.

    Attributes
    ----------
    index : int
        Position of the item in the input.
    error : str
        ``"ExceptionType: message"``.
    traceback : str
        The formatted traceback (from the worker).
    """

    index: int
    error: str
    traceback: str = ""


class _Guarded:
    """Picklable wrapper of ``func`` over ``(index, item)``; with ``catch`` an exception
    becomes a :class:`TaskFailure`, otherwise it propagates unchanged."""

    def __init__(self, func: Callable[[Any], Any], catch: bool) -> None:
        self.func = func
        self.catch = catch

    def __call__(self, indexed: tuple[int, Any]) -> Any:
        i, item = indexed
        if not self.catch:
            return self.func(item)
        try:
            return self.func(item)
        except Exception as exc:
            return TaskFailure(i, f"{type(exc).__name__}: {exc}", traceback.format_exc())


def _progress_bar(total: int, desc: str, enabled: bool) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc or "tasks", disable=not enabled, file=sys.stderr,
                dynamic_ncols=True, leave=False)


def _default_workers(n_items: int) -> int:
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - non-Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, n_items))


_ADDRESS = re.compile(r"^(?:(tcp|tls|ws|wss|ucx)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+)"
                      r"(?::([0-9]{1,5}))?$")

CONNECT_TIMEOUT_S = 10.0
"""How long :func:`map_tasks` waits for a Dask scheduler to answer [s]."""


def check_scheduler(address: object, *, connect: bool = False) -> None:
    """Check a Dask scheduler address before any work starts.

    Accepted forms: ``[scheme://]host[:port]`` with scheme ``tcp``, ``tls``, ``ws``,
    ``wss`` or ``ucx``, a host name or IP address (IPv6 in brackets), and a port in 1–65535
    (a port is required without a scheme); or ``inproc://…``. ``None`` (no scheduler)
    passes; so does a ``distributed.Client`` object.

    Parameters
    ----------
    address : str, Client or None
    connect : bool
        Also connect and ask the scheduler for its identity (a few milliseconds when it
        answers; at most :data:`CONNECT_TIMEOUT_S` when nothing does).

    Raises
    ------
    ConfigError
        A malformed address (echoed in short), a missing Dask installation, or, with
        ``connect``, an address that refuses, does not answer, or is not a Dask scheduler.
    """
    if address is None or type(address).__name__ == "Client":
        return
    form = "an address like tcp://127.0.0.1:8786"
    if not isinstance(address, str):
        raise ConfigError(f"--dask-scheduler must be {form}, got {truncate(address)}")
    if address.startswith("inproc://") and len(address) > 9 and not re.search(r"\s", address):
        if connect:
            _probe_scheduler(address)
        return
    m = _ADDRESS.match(address.strip())
    port = m.group(3) if m else None
    if m is None or (m.group(1) is None and port is None) or (
            port is not None and not 1 <= int(port) <= 65535):
        raise ConfigError(f"--dask-scheduler must be {form}, got {truncate(address)}")
    if connect:
        host = m.group(2).strip("[]")
        if m.group(1) in (None, "tcp", "tls") and port is not None:
            import socket

            try:  # a refused or unroutable address fails here at once, without Dask's retries
                socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S).close()
            except OSError as exc:
                raise ConfigError(f"cannot connect to the Dask scheduler at "
                                  f"{truncate(address)}: {exc.strerror or exc}") from None
        _probe_scheduler(address.strip())


def _dask_client(scheduler: Any) -> tuple[Any, bool]:
    """A ``distributed.Client`` for ``scheduler`` (address string or an existing Client);
    the flag says whether we created it (and must close it)."""
    check_scheduler(scheduler)
    try:
        from distributed import Client
    except ImportError as exc:
        raise ConfigError(
            f"a Dask scheduler needs Dask distributed, which is not installed: {DASK_HINT}"
        ) from exc
    if isinstance(scheduler, Client):
        return scheduler, False
    address = scheduler.strip()
    check_scheduler(address, connect=True)
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False), True
    except Exception as exc:  # refused, timed out, or something else answered on that port
        raise ConfigError(f"cannot connect to the Dask scheduler at {truncate(address)}: "
                          f"{type(exc).__name__}: {truncate(str(exc), 200)}") from None


def _probe_scheduler(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Ask ``address`` who it is before a ``distributed.Client`` is made: a refused or
    unreachable address, or something that is not a Dask scheduler, becomes a
    :class:`ConfigError` here (a failed ``Client`` would print a traceback when collected)."""
    import asyncio

    try:
        from distributed.comm import connect
    except ImportError as exc:
        raise ConfigError(
            f"a Dask scheduler needs Dask distributed, which is not installed: {DASK_HINT}"
        ) from exc

    async def identity() -> Any:
        comm = await connect(address, timeout=timeout)
        try:
            await comm.write({"op": "identity", "reply": True})
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    try:
        who = asyncio.run(identity())
    except MemoryError:  # a length header of garbage on the wire
        raise ConfigError(f"{truncate(address)} answered, but not in the Dask protocol: it is "
                          "not a Dask scheduler") from None
    except Exception as exc:  # refused, timed out, or the connection broke
        raise ConfigError(f"cannot connect to the Dask scheduler at {truncate(address)}: "
                          f"{type(exc).__name__}: {truncate(str(exc), 200)}") from None
    if not (isinstance(who, dict) and who.get("type") == "Scheduler"):
        raise ConfigError(f"{truncate(address)} answered, but not as a Dask scheduler "
                          f"(identity: {truncate(who)})")


def map_tasks(
    func: Callable[[T], R],
    items: Iterable[T],
    workers: int | None = None,
    scheduler: Any = None,
    progress: bool = True,
    desc: str = "",
    *,
    return_exceptions: bool = False,
    on_result: Callable[[int, Any], None] | None = None,
) -> list[Any]:
    """Apply ``func`` to every item, in parallel, and return the results in input order.

    Parameters
    ----------
    func : callable
        ``func(item) -> result``. Must be a picklable top-level function (or a picklable
        callable object) unless it runs sequentially; items and results must be picklable.
    items : iterable
        The task inputs.
    workers : int, optional
        Local process-pool size; default: the CPUs available (at most one per item).
        ``1`` runs sequentially in this process (no pickling). Ignored with ``scheduler``.
    scheduler : str or distributed.Client, optional
        Address of a Dask distributed scheduler (``"tcp://127.0.0.1:8786"``) or an existing
        ``Client``: the tasks run on that cluster. Needs ``pip install quadmpc[dask]``.
    progress : bool
        Show a tqdm progress bar on stderr.
    desc : str
        Progress-bar label.
    return_exceptions : bool
        If true, a task that raises yields a :class:`TaskFailure` in its place and the others
        still run; otherwise the first failure is re-raised with its own type (after
        cancelling the tasks not yet started).
    on_result : callable, optional
        ``on_result(index, result)``, called in this process as each task finishes (in
        completion order), e.g. to save partial results as they arrive.

    Returns
    -------
    list
        ``[func(item) for item in items]``, the same whichever backend ran them.

    Raises
    ------
    ConfigError
        Bad ``workers``, a missing Dask installation, or an unreachable scheduler.
    """
    seq = list(items)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ConfigError(f"workers must be a positive integer, got {workers!r}")
    guarded = _Guarded(func, return_exceptions)
    indexed = list(enumerate(seq))
    out: list[Any] = [None] * len(seq)
    client, owned = _dask_client(scheduler) if scheduler is not None else (None, False)
    bar = _progress_bar(len(seq), desc, progress)
    try:
        if client is not None:
            _run_dask(guarded, indexed, client, out, bar, on_result)
        else:
            n_workers = _default_workers(len(seq)) if workers is None else workers
            if n_workers == 1 or len(seq) <= 1:
                for i, item in indexed:
                    out[i] = guarded((i, item))
                    _done(i, out, bar, on_result)
            else:
                _run_pool(guarded, indexed, min(n_workers, len(seq)), out, bar, on_result)
    finally:
        bar.close()
        if owned and client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=CONNECT_TIMEOUT_S)
    return out


def _done(i: int, out: list[Any], bar: Any, on_result: Callable[[int, Any], None] | None) -> None:
    bar.update(1)
    if on_result is not None:
        on_result(i, out[i])


def _run_pool(guarded: _Guarded, indexed: list[tuple[int, Any]], n: int, out: list[Any],
              bar: Any, on_result: Callable[[int, Any], None] | None) -> None:
    # "spawn" workers that ignore SIGINT (the parent handles Ctrl-C); any exception, an
    # interrupt included, terminates and reaps them (interrupts.shutdown_executor).
    pool = process_pool(n)
    try:
        with signals_deferred():  # the workers start here (on submit), never cut in half
            futures = {pool.submit(guarded, it): it[0] for it in indexed}
        for fut in as_completed(futures):
            i = futures[fut]
            out[i] = fut.result()
            _done(i, out, bar, on_result)
    except BaseException:
        shutdown_executor(pool)
        raise
    pool.shutdown(wait=True)


def _run_dask(guarded: _Guarded, indexed: list[tuple[int, Any]], client: Any,
              out: list[Any], bar: Any, on_result: Callable[[int, Any], None] | None) -> None:
    from distributed import as_completed as dask_as_completed

    run_id = uuid.uuid4().hex[:12]
    keys = [f"quadmpc-task-{run_id}-{i}" for i, _ in indexed]
    futures = client.map(guarded, indexed, key=keys, pure=False)
    pos = {f.key: i for f, (i, _) in zip(futures, indexed, strict=True)}
    try:
        for fut in dask_as_completed(futures, loop=client.loop):
            i = pos[fut.key]
            out[i] = fut.result()
            _done(i, out, bar, on_result)
    except BaseException:
        client.cancel(futures)
        raise
