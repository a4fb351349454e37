"""The ``quadmpc run`` front door: files written, and one clear line on bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from patience import patience
from quadmpc.cli import main


@pytest.mark.parametrize("scenario", ["hover", "circle", "helix"])
def test_each_scenario_runs_with_lqr(scenario: str, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / scenario
    rc = main(["run", scenario, "--controller", "lqr", "--duration", "2", "--out", str(out)])
    assert rc == 0
    assert f"{scenario} / lqr: exit=completed" in capsys.readouterr().out
    m = json.loads((out / "metrics.json").read_text())
    assert {"x", "y", "z"} <= set(m["rmse"]) and m["exit_reason"] == "completed"
    assert all(np.isfinite(m["rmse"][a]) for a in "xyz")
    assert m["controller"] == "lqr" and m["scenario"] == scenario
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header.startswith("t,phi,theta,psi")
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert rows.shape[0] == 41 and rows[-1, 0] == pytest.approx(2.0)
    assert (out / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_config_file_and_set_overrides(tmp_path: Path) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text('name = "s"\nduration = 1.0\n[reference]\nkind = "hover"\n'
                   'position = [0.5, 0.0, -1.0]\n[controller]\nkind = "lqr"\n')
    rc = main(["run", "--config", str(cfg), "--set", "reference.position=[1.0, 0.0, -1.0]",
               "--out", str(tmp_path / "o"), "--no-plot"])
    assert rc == 0
    res = json.loads((tmp_path / "o" / "result.json").read_text())
    assert res["metadata"]["scenario"] == "s"
    assert not (tmp_path / "o" / "run.png").exists()


@pytest.mark.parametrize(
    ("argv", "msg"),
    [
        (["run", "hover", "--controller", "lqr", "--set", "duration=-2"],
         "duration must be a finite number in (0.0, 3600.0], got -2"),
        (["run", "hover", "--controller", "lqr", "--set", "params.m=nan"], "params.m must be"),
        (["run", "hover", "--controller", "lqr", "--set", "reference.kind=spiral"],
         "reference.kind must be one of"),
        (["run", "hover", "--controller", "lqr", "--set", "novalue"], "--set expects KEY=VALUE"),
        (["run", "--config", "/nonexistent/s.toml", "--controller", "lqr"], "no such file"),
        (["run", "hover", "--controller", "lqr", "--horizon", "5"], "apply to --controller mpc"),
        (["run", "--controller", "lqr"], "name a scenario"),
        (["run", "--config", "circle"], "'circle' is the name of a built-in scenario"),
        (["run", "circle.toml"], "looks like a file: use --config"),
        (["run", "nosuch"], "no built-in scenario named 'nosuch'"),
        (["run", "hover", "--controller", "fuzzy"], "error: --controller must be one of"),
        (["run", "hover", "--controller", "nosuchmodule:make"], "cannot import module"),
        (["run", "hover", "--set", "controller.mpc.horizn=3"], "controller.mpc.horizn"),
        (["run", "hover", "--horizon", "0"],
         "error: --horizon must be an integer in [1, 200], got 0"),
        (["run", "hover", "--set", "horizon=0"],
         "error: controller.mpc.horizon must be an integer in [1, 200]"),
        (["sweep", "hover", "--param", "horizon"], "--param expects NAME=V1,V2,..."),
        (["sweep", "hover", "--param", "horizon=1,2", "--set", "x"], "--set expects KEY=VALUE"),
    ],
)
def test_bad_input_gives_one_line_and_exit_2(argv: list[str], msg: str, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    rc = main([*argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2
    assert msg in err and err.count("\n") == 1 and "Traceback" not in err


def test_refuses_to_overwrite_without_force(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "hover", "--controller", "lqr", "--duration", "0.5", "--no-plot",
            "--out", str(tmp_path)]
    assert main(args) == 0
    assert main(args) == 2
    assert "already exists; pass --force" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "hover", "--controller", "lqr", "--bogus-flag", "--out", "x"],
        ["run", "hover", "--controller", "lqr", "--duration", "abc", "--out", "x"],
        ["run", "hover", "--controller", "lqr", "--set", "dt=0", "--out", "x"],
    ],
)
def test_console_errors_have_no_traceback(argv: list[str], tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "quadmpc.cli", *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=patience(120))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.strip().count("\n") == 0
    assert "error" in proc.stderr
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())


def test_progress_bar_on_request(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["run", "hover", "--controller", "lqr", "--duration", "0.5", "--no-plot",
               "--progress", "on", "--out", str(tmp_path)])
    assert rc == 0
    assert "hover/lqr" in capsys.readouterr().err


def test_a_subcommand_missing_an_optional_dependency_does_not_break_the_others(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    import importlib

    import quadmpc.cli as cli

    real = importlib.import_module

    def fake(name: str, package: str | None = None):  # type: ignore[no-untyped-def]
        if name == "quadmpc.commands.sweep":
            raise ModuleNotFoundError("No module named 'dask'", name="dask")
        return real(name, package)

    monkeypatch.setattr(cli.importlib, "import_module", fake)
    assert cli.main(["run", "hover", "--controller", "lqr", "--duration", "0.5", "--no-plot",
                     "--out", str(tmp_path)]) == 0
    assert cli.main(["sweep", "--anything"]) == 2
    assert "needs the optional package 'dask'" in capsys.readouterr().err


def test_config_means_a_file_even_when_a_builtin_has_that_name(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "circle").write_text('name = "mine"\nduration = 0.5\n'
                                     '[controller]\nkind = "lqr"\n')
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--config", "circle", "--no-plot", "--out", str(tmp_path / "o")]) == 0
    meta = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert meta["scenario"] == "mine"


def test_debug_is_accepted_after_the_subcommand(tmp_path: Path) -> None:
    argv = ["run", "hover", "--controller", "lqr", "--set", "dt=0", "--out", "x"]
    for extra in (["--debug", *argv], [*argv, "--debug"]):
        proc = subprocess.run([sys.executable, "-m", "quadmpc", *extra], cwd=tmp_path,
                              capture_output=True, text=True, timeout=patience(120))
        assert proc.returncode == 1 and "Traceback" in proc.stderr, extra
        assert "dt must be" in proc.stderr


def test_python_dash_m_quadmpc(tmp_path: Path) -> None:
    from quadmpc import __version__

    proc = subprocess.run([sys.executable, "-m", "quadmpc", "--version"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=patience(120))
    assert proc.returncode == 0 and proc.stdout.strip() == f"quadmpc {__version__}"


@pytest.mark.parametrize("command", ["run", "sweep", "montecarlo", "reproduce", "bench",
                                     "rotorpy-study", "stability"])
def test_one_progress_switch(command: str) -> None:
    from quadmpc.cli import build_parser

    parser = build_parser()
    extra = {"run": ["hover"], "sweep": ["hover", "--param", "horizon=3"],
             "montecarlo": ["--runs", "1"]}.get(command, [])
    for mode in ("auto", "on", "off"):
        args = parser.parse_args([command, *extra, "--progress", mode, "--out", "x"])
        assert args.progress == mode
    with pytest.raises(SystemExit):
        parser.parse_args([command, *extra, "--progress", "sometimes", "--out", "x"])


@pytest.mark.parametrize(("argv", "older"), [(["reproduce", "--out", "x"], "--no-progress"),
                                              (["bench", "--out", "x"], "--quiet")])
def test_older_progress_spellings_still_mean_off(argv: list[str], older: str) -> None:
    from quadmpc.cli import build_parser

    assert build_parser().parse_args([*argv, older]).progress == "off"
