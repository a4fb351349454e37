"""How long a test waits for another process: a bound that follows the machine's load.

The waits in the tests (a subprocess's ``timeout=``, a poll loop's deadline) only stop a hung
process from holding the suite; none is a speed claim. A fixed number of seconds that is
generous on an idle machine is not on one whose cores are shared with other jobs, so each
wait is the idle figure stretched by the load at the time of the call.
"""

from __future__ import annotations

import os


def patience(seconds: float) -> float:
    """``seconds`` (a generous bound on an idle machine) times twice the 1-minute load
    average per core, at least 1: 120 s stays 120 s at load 1 on 2 cores and becomes 1560 s
    at load 13 (twice, for load that rises while the test waits)."""
    try:
        load = os.getloadavg()[0]
    except OSError:  # pragma: no cover - no load average on this platform
        load = 0.0
    return seconds * max(1.0, 2.0 * load / (os.cpu_count() or 1))
