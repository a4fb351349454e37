"""Run-time plumbing of the command line: clean interrupts, guarded output folders, bounded inputs,
run records and resumable tables.

Most of it serves the CLI; a program that writes its results the way the CLI does needs
:class:`GuardedOutputDir` (an output folder locked while a command writes it,
:class:`OutputLockedError` when another holds it). Run records are in
:mod:`quadmpc.runtime.io`. This face imports neither numpy nor the scientific stack: the
command line's ``--help`` stays fast.
"""

from quadmpc.runtime.outputs import GuardedOutputDir, OutputLockedError

__all__ = ["GuardedOutputDir", "OutputLockedError"]
