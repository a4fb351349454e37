"""Run-time plumbing of the command line: clean interrupts, guarded output folders, bounded inputs,
run records and resumable tables."""


__all__ = [
]
