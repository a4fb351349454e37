"""A plug-in controller's failures are reported as the plug-in's: named ``module:attribute``,
exit status 1, never 0 (``SystemExit``) nor 130 (a ``KeyboardInterrupt`` it raised itself);
a real Ctrl-C during its step is still an interrupt (130)."""

from __future__ import annotations

import pickle
from pathlib import Path

import pytest

from quadmpc.cli import main
from quadmpc.config.plugins import PluginController, call_plugin
from quadmpc.errors import PluginError, QuadmpcError
from quadmpc.experiments.scenario import load_scenario

pytestmark = pytest.mark.usefixtures("plugin_path")

RUN = ["run", "hover", "--duration", "1", "--no-plot", "--progress", "off"]


def _run(target: str, out: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    rc = main([*RUN, "--controller", target, "--out", str(out)])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.mark.parametrize(("target", "what"), [
    ("example_plugins:exits_at_build", "called sys.exit(0) while building its controller"),
    ("example_plugins:interrupts_at_build",
     "raised KeyboardInterrupt while building its controller, with no interrupt signal"),
    ("os:system", "failed while building its controller: TypeError: system()"),
])
def test_a_plugin_that_fails_to_build_is_named_and_nothing_is_written(
        target: str, what: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = _run(target, tmp_path / "r", capsys)
    assert rc == 1, err
    assert out == ""
    assert err.splitlines() == [
        f"quadmpc run: error: the plug-in {target!r} {what}"
        + err.split(what, 1)[1].rstrip("\n")], err
    assert "the error is in the plug-in's code, not in quadmpc" in err
    assert "internal error" not in err and "please report" not in err
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(("target", "what"), [
    ("example_plugins:step_raises", "failed in step(): RuntimeError: this step cannot go on"),
    ("example_plugins:step_exits", "called sys.exit(0) in step()"),
    ("example_plugins:step_interrupts",
     "raised KeyboardInterrupt in step(), with no interrupt signal received"),
])
def test_a_plugin_whose_step_fails_is_named_exit_status_1(
        target: str, what: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, out, err = _run(target, tmp_path / "r", capsys)
    assert rc == 1, err
    assert err == (f"quadmpc run: error: the plug-in {target!r} {what}; the error is in the "
                   "plug-in's code, not in quadmpc\n")
    assert out == ""
    assert not (tmp_path / "r" / "metrics.json").exists()
    assert (tmp_path / "r" / "PARTIAL.json").exists()  # the run started, and did not finish


def test_a_real_ctrl_c_during_a_plugin_step_is_an_interrupt(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, _, err = _run("example_plugins:step_signalled", tmp_path / "r", capsys)
    assert rc == 130
    assert err == "quadmpc run: interrupted (SIGINT)\n"


def test_a_plugin_that_exits_in_a_campaign_fails_its_chunks_not_the_program(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["montecarlo", "--runs", "2", "--duration", "1", "--settle-time", "0.5",
               "--controllers", "pid,example_plugins:step_exits", "--workers", "1",
               "--no-plot", "--progress", "off", "--out", str(tmp_path / "m")])
    out = capsys.readouterr().out
    assert rc == 1
    assert ("1 task(s) failed: example_plugins:step_exits draws 0-1: DrawFailed: draw 0: "
            "PluginError: the plug-in 'example_plugins:step_exits' called sys.exit(0) in "
            "step()") in out
    rows = (tmp_path / "m" / "runs.csv").read_text().splitlines()
    assert len(rows) == 3 and all(r.startswith("pid,") for r in rows[1:])


def test_a_plugin_interrupt_in_a_worker_is_a_failed_chunk(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["montecarlo", "--runs", "2", "--duration", "1", "--settle-time", "0.5",
               "--controllers", "pid,example_plugins:step_interrupts", "--workers", "2",
               "--no-plot", "--progress", "off", "--out", str(tmp_path / "m")])
    cap = capsys.readouterr()
    assert rc == 1, cap.err
    assert "interrupted" not in cap.out + cap.err
    assert "the plug-in 'example_plugins:step_interrupts' raised KeyboardInterrupt" in cap.out


def test_the_plugin_error_keeps_the_cause_and_pickles() -> None:
    ctrl = load_scenario("hover", {"controller": "example_plugins:step_raises"}).build_controller()
    assert isinstance(ctrl, PluginController)
    with pytest.raises(PluginError) as ei:
        ctrl.step(0.0, None, None)
    assert isinstance(ei.value, QuadmpcError) and isinstance(ei.value, RuntimeError)
    assert isinstance(ei.value.__cause__, RuntimeError)
    assert ei.value.target == "example_plugins:step_raises"
    back = pickle.loads(pickle.dumps(ei.value))
    assert str(back) == str(ei.value) and back.target == ei.value.target
    # everything else is the plug-in's own: its sample time, its model, its methods
    assert ctrl.dt == ctrl.controller.dt and ctrl.params is ctrl.controller.params
    assert call_plugin("x:y", "here", lambda a: a + 1, 1) == 2


def test_a_plugin_that_flies_gives_the_numbers_of_the_plain_controller() -> None:
    from quadmpc.experiments.scenario import run_scenario

    plug = run_scenario(load_scenario("hover", {"controller": "example_plugins:make_lqr",
                                                "duration": 1.0}))
    lqr = run_scenario(load_scenario("hover", {"controller": "lqr", "duration": 1.0}))
    assert plug.metrics["rmse"] == lqr.metrics["rmse"]
    assert (plug.x == lqr.x).all()
