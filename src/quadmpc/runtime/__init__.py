"""Run-time plumbing of the command line: clean interrupts, guarded output folders, bounded inputs,
run records and resumable tables.

Most of it serves the CLI; a program that writes results the way the CLI does needs
:class:`RunRecord` (one closed-loop run reduced to plain, picklable data) and
:class:`GuardedOutputDir` (an output folder locked while a command writes it,
:class:`OutputLockedError` when another holds it).
"""

from quadmpc.runtime.io import RunRecord
from quadmpc.runtime.outputs import GuardedOutputDir, OutputLockedError

__all__ = ["GuardedOutputDir", "OutputLockedError", "RunRecord"]
