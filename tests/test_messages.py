"""Error messages that name what was actually wrong: the time and value of a bad
FunctionReference sample, the reference-range error of every controller, the file a full
disk refused, and long file names cut as every echoed value is."""

from __future__ import annotations

import errno
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from quadmpc.cli import main
from quadmpc.control.lqr import LQRController
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, OffsetFreeMPC
from quadmpc.control.pid import CascadedPID
from quadmpc.experiments.montecarlo_rows import RowLog
from quadmpc.references import FunctionReference, Hover
from quadmpc.runtime.io import WriteError, write_json
from quadmpc.runtime.safeio import shown_path
from quadmpc.sim import simulate
from quadmpc.vehicles.model import Quadrotor
from quadmpc.vehicles.params import QuadrotorParams

PRM = QuadrotorParams()


# ------------------------------------------------------------------ FunctionReference
@pytest.mark.parametrize("vectorised", [False, True])
def test_a_nan_function_reference_names_the_time_and_value_that_were_bad(
        vectorised: bool) -> None:
    if vectorised:
        def position(t: Any) -> Any:
            t = np.asarray(t, float)
            return np.stack([np.where(t > 2.2, np.nan, 0.0 * t), 0.0 * t, -1.0 + 0.0 * t], -1)
    else:
        def position(t: Any) -> Any:
            return (math.nan if t > 2.2 else 0.0, 0.0, -1.0)
    ref = FunctionReference(position)
    ref.sample(np.array([2.0, 2.1]))  # fine before 2.2 s
    with pytest.raises(ValueError) as ei:
        ref.sample(np.array([2.0, 2.1, 2.5, 3.0]))
    assert str(ei.value) == "reference position(2.5) must return 3 finite numbers, got " \
                            "[nan, 0.0, -1.0]"


def test_a_bad_yaw_and_a_wrong_shape_are_named_with_their_time() -> None:
    ref = FunctionReference(lambda t: (0.0, 0.0, -1.0),
                            yaw=lambda t: math.inf if t >= 1.5 else 0.0)
    with pytest.raises(ValueError, match=r"^reference yaw\(1\.5\) must return a finite "
                                         r"number, got inf$"):
        ref.sample(np.array([0.5, 1.0, 1.5]))
    short = FunctionReference(lambda t: (0.0, 0.0) if t > 1 else (0.0, 0.0, -1.0))
    with pytest.raises(ValueError, match=r"^reference position\(2\.0\) must return 3 finite "
                                         r"numbers, got \[0\.0, 0\.0\]$"):
        short.sample(np.array([0.0, 2.0]))


# ------------------------------------------------------------- the reference range
RANGE = (r"^reference at t=0\.0 has an entry of magnitude 1e\+308; at most 1e\+06 "
         r"\(m, m/s, m/s²\) is accepted$")

CONTROLLERS = {
    "lqr": lambda: LQRController(PRM, 0.05),
    "pid": lambda: CascadedPID(PRM, 0.05),
    "mpc": lambda: DecoupledMPC(PRM, 0.05),
    "mpc-paper": lambda: DecoupledMPC(PRM, 0.05, mode="paper"),
    "mpc-coupled": lambda: CoupledMPC(PRM, 0.05),
    "mpc-offset-free": lambda: OffsetFreeMPC(DecoupledMPC(PRM, 0.05)),
}


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the overflow being reported
@pytest.mark.filterwarnings("ignore::quadmpc.control.mpc.clipping.ReferenceClippedWarning")
@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_every_controller_refuses_a_huge_reference_with_one_message(name: str) -> None:
    ctrl = CONTROLLERS[name]()
    ctrl.reset()
    with pytest.raises(ValueError, match=RANGE):
        ctrl.step(0.0, np.zeros(12), Hover((1e308, 0.0, -1.0)))
    with pytest.raises(ValueError, match=RANGE):  # the same through the simulator
        simulate(Quadrotor(PRM), CONTROLLERS[name](), Hover((1e308, 0.0, -1.0)), np.zeros(12),
                 1.0, 0.05)
    ctrl.reset()
    u = ctrl.step(0.0, np.zeros(12), Hover((1e5, 0.0, -1.0)))  # large, but accepted
    assert np.all(np.isfinite(u))


# ------------------------------------------------------------------------ full disk
def _to_dev_full(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every ``Path.write_text`` lands on ``/dev/full``: the kernel's ENOSPC, as on a full
    disk (an ``OSError`` that names no file)."""
    def full(self: Path, data: str, *args: Any, **kwargs: Any) -> int:
        with open("/dev/full", "w") as fh:
            return fh.write(data)

    monkeypatch.setattr(Path, "write_text", full)


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_disk_names_the_file_it_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    _to_dev_full(monkeypatch)
    with pytest.raises(WriteError) as ei:
        write_json(tmp_path / "a.json", {"x": 1})
    assert ei.value.errno == errno.ENOSPC and isinstance(ei.value, OSError)
    assert ei.value.filename == str(tmp_path / "a.json")
    assert str(ei.value) == f"cannot write {tmp_path / 'a.json'}: No space left on device"
    capsys.readouterr()
    assert main(["run", "hover", "--duration", "0.5", "--no-plot", "--progress", "off",
                 "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err == (f"quadmpc run: error: cannot write {tmp_path / 'r' / 'result.json'}: "
                   "No space left on device\n")


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_the_runs_table_on_a_full_disk_names_itself() -> None:
    with pytest.raises(WriteError, match=r"^cannot write /dev/full: No space left on device$"):
        with RowLog(Path("/dev/full")) as log:
            log.add([{"controller": "pid", "draw": 0}])


# ------------------------------------------------------------------- long file names
def test_an_over_long_file_name_is_cut_in_its_middle(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    name = "a" * 300
    for argv, what in ((["run", "hover", "--out", str(tmp_path / name / "o")],
                        "cannot create --out folder"),
                       (["run", "--config", str(tmp_path / f"{name}.toml"), "--out",
                         str(tmp_path / "o")], "cannot read scenario file")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        line = err.rstrip("\n")
        assert line.startswith(f"quadmpc run: error: {what} {str(tmp_path)[:40]}"), line
        assert line.endswith(": File name too long"), line
        shown = line.split(f"{what} ", 1)[1].rsplit(": File name too long", 1)[0]
        assert len(shown) == 120 and "…" in shown  # as every echoed value: 120 characters


def test_shown_path_keeps_both_ends() -> None:
    p = "/data/" + "x" * 500 + "/metrics.json"
    s = shown_path(p)
    assert len(s) == 120 and s.startswith("/data/xxx") and s.endswith("x/metrics.json")
    assert shown_path("/tmp/o/run.json") == "/tmp/o/run.json"
    assert shown_path("/tmp/\x1b[31mred\n.json") == "/tmp/red .json"
