"""The guarded output folder: confinement, no overwrite, one writer, partial markers, resume."""

from __future__ import annotations

import json
import multiprocessing
import os
import signal
from pathlib import Path

import pytest

from quadmpc.errors import ConfigError
from quadmpc.runtime.outputs import LOCK_NAME, PARTIAL_MARKER, GuardedOutputDir, OutputLockedError
from quadmpc.runtime.resume import completed_ids, missing_ids


# ------------------------------------------------------------------------------ confinement
def test_plain_files_and_folders_inside(tmp_path: Path) -> None:
    out = GuardedOutputDir(tmp_path / "a" / "b")
    p = out.write_text("runs/x.json", "{}")
    assert p == (tmp_path / "a" / "b" / "runs" / "x.json").resolve()
    assert p.read_text() == "{}"
    assert out.folder("figs").is_dir()


@pytest.mark.parametrize("bad", ["", "   "])
def test_empty_out_refused(bad: str) -> None:
    with pytest.raises(ConfigError, match="--out must name a folder"):
        GuardedOutputDir(bad)


def test_out_that_is_a_file_refused(tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_text("x")
    with pytest.raises(ConfigError, match="not a folder"):
        GuardedOutputDir(f)


@pytest.mark.parametrize("name", ["/etc/passwd", "../x", "runs/../../x", "", "a\x00b",
                                  LOCK_NAME, PARTIAL_MARKER])
def test_bad_names_refused(tmp_path: Path, name: str) -> None:
    out = GuardedOutputDir(tmp_path / "o")
    with pytest.raises(ConfigError):
        out.file(name)


def test_symlinked_subfolder_escape_refused(tmp_path: Path) -> None:
    outside = tmp_path / "outside"
    outside.mkdir()
    root = tmp_path / "o"
    root.mkdir()
    (root / "runs").symlink_to(outside, target_is_directory=True)
    out = GuardedOutputDir(root)
    with pytest.raises(ConfigError, match="escapes the output folder"):
        out.file("runs/a.json")
    with pytest.raises(ConfigError, match="escapes the output folder"):
        out.write_text("runs/a.json", "x")
    with pytest.raises(ConfigError, match="escapes the output folder"):
        out.folder("runs")
    assert list(outside.iterdir()) == []


@pytest.mark.parametrize("dangling", [False, True])
def test_symlinked_file_escape_refused(tmp_path: Path, dangling: bool) -> None:
    target = tmp_path / "victim.md"
    if not dangling:
        target.write_text("precious")
    root = tmp_path / "o"
    root.mkdir()
    (root / "report.md").symlink_to(target)
    out = GuardedOutputDir(root, force=True)  # even --force does not follow it out
    with pytest.raises(ConfigError, match="escapes the output folder"):
        out.write_text("report.md", "overwritten")
    if dangling:
        assert not target.exists()
    else:
        assert target.read_text() == "precious"


def test_link_planted_after_the_check_is_not_followed(tmp_path: Path) -> None:
    out = GuardedOutputDir(tmp_path / "o", force=True)
    p = out.file("late.txt")
    victim = tmp_path / "victim"
    victim.write_text("precious")
    p.symlink_to(victim)  # an attacker wins the race between check and open ...
    # ... the check itself now refuses (the link resolves outside)
    with pytest.raises(ConfigError):
        out.write_text("late.txt", "x")
    assert victim.read_text() == "precious"


def test_link_inside_the_folder_is_followed_but_stays_inside(tmp_path: Path) -> None:
    root = tmp_path / "o"
    (root / "real").mkdir(parents=True)
    (root / "alias").symlink_to(root / "real", target_is_directory=True)
    out = GuardedOutputDir(root)
    assert out.file("alias/x.txt") == (root / "real" / "x.txt").resolve()


def test_no_overwrite_without_force(tmp_path: Path) -> None:
    out = GuardedOutputDir(tmp_path)
    out.write_text("certificate.json", "1")
    with pytest.raises(ConfigError, match="already exists; pass --force"):
        out.write_text("certificate.json", "2")
    assert (tmp_path / "certificate.json").read_text() == "1"
    out.write_text("certificate.json", "3", allow_existing=True)
    assert (tmp_path / "certificate.json").read_text() == "3"
    GuardedOutputDir(tmp_path, force=True).write_text("certificate.json", "4")
    assert (tmp_path / "certificate.json").read_text() == "4"
    out.folder("sub")
    with pytest.raises(ConfigError, match="is a folder"):
        out.file("sub")
    with pytest.raises(ConfigError, match="output folder itself"):
        out.file(".")


# ---------------------------------------------------------------------- lock and marker
def _hold_lock(root: str, ready: multiprocessing.synchronize.Event,
               release: multiprocessing.synchronize.Event) -> None:
    out = GuardedOutputDir(root, command="holder")
    out.acquire()
    ready.set()
    release.wait(60)
    out.complete()


def _spawn(root: Path) -> tuple[multiprocessing.process.BaseProcess, object, object]:
    ctx = multiprocessing.get_context("spawn")
    ready, release = ctx.Event(), ctx.Event()
    proc = ctx.Process(target=_hold_lock, args=(str(root), ready, release))
    proc.start()
    assert ready.wait(60), "the lock holder did not start"
    return proc, ready, release


def test_second_writer_refused_while_first_holds_the_lock(tmp_path: Path) -> None:
    proc, _, release = _spawn(tmp_path)
    try:
        second = GuardedOutputDir(tmp_path, command="second")
        with pytest.raises(OutputLockedError, match="being written by another command") as ei:
            second.acquire()
        assert f"pid {proc.pid}" in str(ei.value)
        assert isinstance(ei.value, ConfigError)  # -> exit status 2 in the CLI
        assert not second.locked
    finally:
        release.set()  # type: ignore[attr-defined]
        proc.join(60)
    assert proc.exitcode == 0
    with GuardedOutputDir(tmp_path) as again:  # released: the next writer gets it
        assert again.locked


def test_lock_of_a_crashed_writer_does_not_block(tmp_path: Path) -> None:
    proc, _, _ = _spawn(tmp_path)
    assert proc.pid is not None
    os.kill(proc.pid, signal.SIGKILL)  # no cleanup at all: the lock file stays behind
    proc.join(60)
    assert (tmp_path / LOCK_NAME).exists()
    assert (tmp_path / PARTIAL_MARKER).exists()  # the crashed run is marked partial
    with GuardedOutputDir(tmp_path) as out:
        assert out.locked


def test_same_process_second_handle_is_refused(tmp_path: Path) -> None:
    with GuardedOutputDir(tmp_path):
        with pytest.raises(OutputLockedError):
            GuardedOutputDir(tmp_path).acquire()


def test_partial_marker_removed_on_success(tmp_path: Path) -> None:
    with GuardedOutputDir(tmp_path, command="quadmpc run") as out:
        marker = json.loads((tmp_path / PARTIAL_MARKER).read_text())
        assert marker["command"] == "quadmpc run" and marker["pid"] == os.getpid()
        assert out.is_partial
        out.write_text("result.json", "{}")
    assert not (tmp_path / PARTIAL_MARKER).exists()
    assert not out.locked


@pytest.mark.parametrize("exc", [RuntimeError("solver blew up"), KeyboardInterrupt()])
def test_partial_marker_kept_on_exception(tmp_path: Path, exc: BaseException) -> None:
    with pytest.raises(type(exc)), GuardedOutputDir(tmp_path) as out:
        out.write_text("runs.csv", "draw\n")
        raise exc
    marker = json.loads((tmp_path / PARTIAL_MARKER).read_text())
    assert marker["state"] == "incomplete"
    assert marker["reason"].startswith(type(exc).__name__)
    assert not out.locked
    with GuardedOutputDir(tmp_path, force=True):  # a rerun can take the folder over
        pass
    assert not (tmp_path / PARTIAL_MARKER).exists()


def test_symlinked_lock_file_refused(tmp_path: Path) -> None:
    (tmp_path / LOCK_NAME).symlink_to(tmp_path / "elsewhere")
    with pytest.raises(ConfigError, match="lock file"):
        GuardedOutputDir(tmp_path).acquire()
    assert not (tmp_path / "elsewhere").exists()


# ---------------------------------------------------------------------------- resume helper
def test_completed_ids_reads_an_interrupted_table(tmp_path: Path) -> None:
    p = tmp_path / "runs.csv"
    assert completed_ids(p) == {}
    p.write_text("draw,controller,exit_reason,rmse\n"
                 "0,mpc,completed,0.1\n"
                 "1,mpc,,\n"           # no exit reason yet: not done
                 "0,pid,completed,0.2\n"
                 "x,pid,completed,0.2\n"  # garbage id
                 "2,pid\n"             # short row
                 "3,mpc,completed,0.")  # cut off mid-write (no newline)
    assert completed_ids(p, required=["exit_reason"]) == {"mpc": {0}, "pid": {0}}
    assert completed_ids(p) == {"mpc": {0, 1}, "pid": {0}}
    assert completed_ids(p, group_column=None) == {"": {0, 1}}
    with pytest.raises(ConfigError, match="no column 'seed'"):
        completed_ids(p, id_column="seed")
    assert missing_ids(5, {0, 3}) == [1, 2, 4]
    assert missing_ids(0, []) == []
    with pytest.raises(ValueError, match="total"):
        missing_ids(-1, [])


def test_write_never_follows_a_final_link_even_inside(tmp_path: Path) -> None:
    out = GuardedOutputDir(tmp_path, force=True)
    out.write_text("real.txt", "a")
    (tmp_path / "link.txt").symlink_to(tmp_path / "real.txt")
    with pytest.raises(ConfigError, match="symbolic link"):
        out.write_text("link.txt", "b")
    assert (tmp_path / "real.txt").read_text() == "a"


def test_hostile_names_stay_inside_or_are_refused(tmp_path: Path) -> None:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    root = tmp_path / "o"
    outside_before = sorted(p.name for p in tmp_path.iterdir())
    out = GuardedOutputDir(root)
    (root / "up").symlink_to(tmp_path, target_is_directory=True)
    parts = st.sampled_from(["..", ".", "a", "up", "runs", "/", "//", "\x00", "~", "b.json",
                             "\\", " ", "é", LOCK_NAME, PARTIAL_MARKER])
    tried = 0

    @settings(max_examples=200, derandomize=True, database=None, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(st.lists(parts, min_size=0, max_size=8).map("".join))
    def prop(name: str) -> None:
        nonlocal tried
        tried += 1
        try:
            p = out.write_text(name, "x", allow_existing=True)
        except ConfigError:
            return
        except OSError:  # e.g. a name that is too long: refused by the OS, nothing written
            return
        assert root.resolve() in p.parents

    prop()
    assert tried == 200
    after = sorted(p.name for p in tmp_path.iterdir())
    assert after == sorted([*outside_before, "o"]) or after == outside_before
