"""Workers that end with their parent: a process pool's workers outlive a parent killed with
SIGKILL (no cleanup runs), so each one watches its parent and exits once it is gone.

Linux's ``PR_SET_PDEATHSIG`` would tie a worker to the *thread* that started it, which is
not always the main thread; polling the parent process id works wherever ``os.getppid``
does and costs one system call per :data:`PARENT_POLL_S` seconds.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time

__all__ = ["ORPHAN_EXIT_STATUS", "PARENT_POLL_S", "watch_parent"]

ORPHAN_EXIT_STATUS = 128 + int(signal.SIGHUP)
"""Exit status of a worker that ended because its parent was gone: 129 (as if hung up)."""

PARENT_POLL_S = 0.5
"""How often a worker of :func:`~quadmpc.runtime.interrupts.process_pool` checks that its
parent is alive [s]."""


def _exit_when_orphaned(parent: int, interval: float) -> None:
    """Loop of a worker's watch thread: end the worker's process once its parent is gone.

    A killed parent (``kill -9``, the out-of-memory killer) runs no cleanup; its workers,
    re-parented to another process, would otherwise wait on their task queue for good (each
    holds both ends of the queue's pipe, so none sees it close)."""
    while os.getppid() == parent:
        time.sleep(interval)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(ORPHAN_EXIT_STATUS)


def watch_parent(parent: int, interval: float = PARENT_POLL_S) -> threading.Thread:
    """Start a daemon thread that ends this process within ``interval`` seconds of its
    parent process ``parent`` ending (its parent pid changes once it is re-parented).

    Parameters
    ----------
    parent : int
        The process id of the parent, as the parent saw itself (``os.getpid()`` there).
    interval : float
        Polling period [s].

    Returns
    -------
    threading.Thread
        The watch thread (a daemon: it never keeps the process alive).
    """
    t = threading.Thread(target=_exit_when_orphaned, args=(int(parent), float(interval)),
                         name="quadmpc-parent-watch", daemon=True)
    t.start()
    return t
