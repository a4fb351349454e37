"""Guarded output folders: confined, not overwritten by accident, locked, marked while partial.

A command that writes results opens its ``--out`` folder as a :class:`GuardedOutputDir` and
writes every file through it:

* **Confined.** :meth:`GuardedOutputDir.file` refuses names that leave the folder: absolute
  names, ``..`` components, and symbolic links (a linked sub-folder or file, dangling or not)
  whose target lies outside the folder. The ``write_*`` helpers also open the final path with
  ``O_NOFOLLOW``, so a link planted after the check is refused rather than followed.
* **No overwrite without force.** An existing file is refused unless ``force=True``
  (``--force``); ``allow_existing=True`` lets a command reopen files it owns (a resumed
  campaign's ``runs.csv``).
* **One writer.** While the folder is open (``with GuardedOutputDir(...)``), an exclusive
  ``flock`` is held on the file :data:`LOCK_NAME` in it. A second writer gets
  :class:`OutputLockedError` (a :class:`~quadmpc.errors.ConfigError`, so the CLI exits with
  status 2 and one line). The lock belongs to the open file description, so the operating
  system releases it when the holder exits, however it exits: a crashed run never blocks the
  next one (the lock file itself may stay behind; it carries no meaning once unlocked).
* **Partial outputs are marked.** Entering writes the marker file :data:`PARTIAL_MARKER`
  (JSON: command, process id, start time); a clean exit removes it; an exception (including
  an interrupt) leaves it in place with the reason added. A folder holding the marker is
  incomplete. An exception raised before any file or folder passed the checks (a refused
  overwrite, say) leaves the marker as it was found: nothing was written.

The lock needs POSIX ``fcntl.flock`` (Linux, macOS). :func:`completed_ids` and
:func:`missing_ids` (from :mod:`quadmpc.runtime.resume`, re-exported here) read back which draws a
(possibly interrupted) runs CSV already holds, for resumable campaigns.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import time
from pathlib import Path
from types import TracebackType

from quadmpc.errors import ConfigError

__all__ = [
    "LOCK_NAME",
    "PARTIAL_MARKER",
    "GuardedOutputDir",
    "OutputLockedError",
]

LOCK_NAME = ".quadmpc.lock"
"""Name of the lock file inside a guarded output folder."""

PARTIAL_MARKER = "PARTIAL.json"
"""Name of the marker file present while (or because) the outputs are incomplete."""

_RESERVED = (LOCK_NAME, PARTIAL_MARKER)


class OutputLockedError(ConfigError):
    """Another process is writing to the same output folder."""


class GuardedOutputDir:
    """An output folder that files are confined to, locked while a command writes it.

    Parameters
    ----------
    path : str or os.PathLike
        The folder (created, with its parents, if missing). An empty string is refused.
    force : bool
        Allow overwriting files that already exist in the folder.
    command : str
        What writes the folder (recorded in the partial marker and lock file), e.g.
        ``"quadmpc montecarlo"``.
    option : str
        How the folder was given, used in messages (default ``"--out"``).

    Raises
    ------
    ConfigError
        ``path`` is empty, exists but is not a folder, or cannot be created.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp, GuardedOutputDir(tmp + "/o") as out:
    ...     _ = out.write_text("summary.json", "{}")
    ...     out.is_partial
    True
    """

    def __init__(self, path: str | os.PathLike[str], force: bool = False, *,
                 command: str = "quadmpc", option: str = "--out") -> None:
        text = os.fspath(path)
        if not isinstance(text, str) or not text.strip():
            raise ConfigError(f"{option} must name a folder, got {text!r}")
        if "\x00" in text:
            raise ConfigError(f"{option} contains a NUL character")
        self.option = option
        self.command = command
        self.force = bool(force)
        root = Path(text).expanduser()
        try:
            if root.exists() and not root.is_dir():
                raise ConfigError(f"{option} {_shown(text)} exists and is not a folder")
            root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(f"cannot create {option} folder {_shown(text)}: "
                              f"{exc.strerror}") from exc
        self.root = root.resolve()
        self._lock_fd: int | None = None
        self._abandoned = False
        self._touched = False  # a file or folder passed the checks since acquire()
        self._prior: bytes | None = None  # the marker found at acquire(), if any

    # ------------------------------------------------------------------ paths
    def file(self, name: str, *, allow_existing: bool = False) -> Path:
        """Checked path of ``name`` (relative, ``/``-separated) inside the folder.

        Parent folders are created inside the folder.

        Parameters
        ----------
        name : str
            Relative file name, e.g. ``"runs/circle.json"``.
        allow_existing : bool
            Accept an existing file even without ``force`` (for files the command itself
            reopens, such as a resumed campaign's table).

        Raises
        ------
        ConfigError
            The name is empty, absolute, has a ``..`` component, is reserved, resolves
            outside the folder (through a symbolic link), names a folder, or the file exists
            and neither ``force`` nor ``allow_existing`` is set.
        """
        p = self._inside(name)
        if p.is_dir():
            raise ConfigError(f"output path {name!r} is a folder in {self.root}")
        if p.exists() and not (self.force or allow_existing):
            raise ConfigError(f"{p} already exists; pass --force to overwrite")
        p.parent.mkdir(parents=True, exist_ok=True)
        self._inside(name)  # the parents just created must not have changed the answer
        self._touched = True
        return p

    def files(self, *names: str, allow_existing: bool = False) -> dict[str, Path]:
        """:meth:`file` of every name, all checked before any parent folder is created (a
        refusal leaves the folder untouched). Returns name → path."""
        for n in names:
            p = self._inside(n)
            if p.is_dir() or (p.exists() and not (self.force or allow_existing)):
                self.file(n, allow_existing=allow_existing)  # raises the precise error
        return {n: self.file(n, allow_existing=allow_existing) for n in names}

    def folder(self, name: str) -> Path:
        """Checked sub-folder ``name`` inside the folder (created if missing).

        Raises
        ------
        ConfigError
            As :meth:`file`, or the path exists and is not a folder.
        """
        p = self._inside(name)
        if p.exists() and not p.is_dir():
            raise ConfigError(f"output path {name!r} exists in {self.root} and is not a folder")
        p.mkdir(parents=True, exist_ok=True)
        self._inside(name)
        self._touched = True
        return p

    def write_text(self, name: str, text: str, *, allow_existing: bool = False) -> Path:
        """Write ``text`` (UTF-8) to ``name`` through :meth:`file`; returns the path."""
        return self.write_bytes(name, text.encode("utf-8"), allow_existing=allow_existing)

    def write_bytes(self, name: str, data: bytes, *, allow_existing: bool = False) -> Path:
        """Write ``data`` to ``name`` through :meth:`file`, never following a final link.

        Raises
        ------
        ConfigError
            As :meth:`file`, or the final path became a symbolic link after the check.
        quadmpc.runtime.io.WriteError
            The file could not be written (a full disk, say): the message names it.
        """
        from quadmpc.runtime.io import writing  # (numpy: not loaded for --help)

        p = self.file(name, allow_existing=allow_existing)
        flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW
        with writing(self.root / name):
            try:
                fd = os.open(self.root / name, flags, 0o644)  # as named: a final link fails
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise ConfigError(f"output path {name!r} is a symbolic link; refusing to "
                                      "follow it") from exc
                raise
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
        return p

    def _inside(self, name: str) -> Path:
        if not isinstance(name, str) or not name or "\x00" in name:
            raise ConfigError(f"output file name must be a non-empty string, got {name!r}")
        rel = Path(name)
        if rel.is_absolute() or ".." in rel.parts:
            raise ConfigError(f"output path {name!r} must be relative to {self.option} "
                              "without '..'")
        if rel.parts and rel.parts[0] in _RESERVED:
            raise ConfigError(f"output path {name!r} is reserved by quadmpc")
        p = (self.root / rel).resolve()  # follows every link, dangling ones included
        if p == self.root:
            raise ConfigError(f"output path {name!r} names the output folder itself")
        if self.root not in p.parents:
            raise ConfigError(f"output path {name!r} escapes the output folder {self.root} "
                              f"(it resolves to {p})")
        return p

    # ------------------------------------------------------------- lock, marker
    @property
    def locked(self) -> bool:
        """True while this object holds the folder's lock."""
        return self._lock_fd is not None

    @property
    def is_partial(self) -> bool:
        """True if the folder holds the partial marker."""
        return (self.root / PARTIAL_MARKER).exists()

    def acquire(self) -> None:
        """Take the folder's exclusive lock and write the partial marker.

        Raises
        ------
        OutputLockedError
            Another process holds the lock.
        ConfigError
            The lock file is a symbolic link or cannot be opened.
        """
        if self._lock_fd is not None:
            return
        lock = self.root / LOCK_NAME
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise ConfigError(f"cannot open the lock file {lock}: {exc.strerror}") from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = _read_small(fd)
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                who = f" ({holder})" if holder else ""
                raise OutputLockedError(
                    f"{self.option} {self.root} is being written by another command{who}; "
                    f"wait for it to finish or choose another {self.option}") from exc
            raise ConfigError(f"cannot lock {lock}: {exc.strerror}") from exc
        os.ftruncate(fd, 0)
        os.write(fd, f"{self.command}, pid {os.getpid()}".encode())
        self._lock_fd = fd
        self._abandoned = self._touched = False
        try:
            self._prior = (self.root / PARTIAL_MARKER).read_bytes()[:100_000]
        except OSError:
            self._prior = None
        self._write_marker({"command": self.command, "pid": os.getpid(),
                            "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                            "state": "running"})

    def complete(self) -> None:
        """Remove the partial marker (the outputs are complete) and release the lock."""
        with contextlib.suppress(FileNotFoundError):
            (self.root / PARTIAL_MARKER).unlink()
        self.release()

    def abandon(self, reason: str) -> None:
        """Leave the partial marker with ``reason`` recorded, and release the lock.

        Inside a ``with`` block this is final: leaving the block normally afterwards keeps
        the marker (the command knows its outputs are incomplete without raising)."""
        self._abandoned = True
        data = _read_marker(self.root / PARTIAL_MARKER)
        data.update({"state": "incomplete", "reason": reason})
        with contextlib.suppress(OSError):
            self._write_marker(data)
        self.release()

    def release(self) -> None:
        """Release the lock (idempotent); the marker is left as it is."""
        fd, self._lock_fd = self._lock_fd, None
        if fd is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def _write_marker(self, data: dict[str, object]) -> None:
        p = self.root / PARTIAL_MARKER
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=1)
            fh.write("\n")

    def __enter__(self) -> GuardedOutputDir:
        self.acquire()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            if not self._abandoned:
                self.complete()
        elif not self._touched:  # refused before writing anything: leave the folder as found
            with contextlib.suppress(OSError):
                if self._prior is None:
                    (self.root / PARTIAL_MARKER).unlink()
                else:
                    fd = os.open(self.root / PARTIAL_MARKER,
                                 os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o644)
                    with os.fdopen(fd, "wb") as fh:
                        fh.write(self._prior)
            self.release()
        else:
            name = exc_type.__name__
            self.abandon(f"{name}: {exc}"[:500] if str(exc) else name)

    def __del__(self) -> None:  # the OS would release it at exit anyway
        with contextlib.suppress(Exception):
            self.release()


def _shown(path: str) -> str:
    """``path`` as a message shows it (:func:`~quadmpc.runtime.safeio.shown_path`)."""
    from quadmpc.runtime.safeio import shown_path  # (numpy: not loaded for --help)

    return shown_path(path)


def _read_small(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        return os.read(fd, 200).decode("utf-8", "replace").strip()
    except OSError:
        return ""


def _read_marker(p: Path) -> dict[str, object]:
    try:
        data = json.loads(p.read_text()[:100_000])
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}
