"""Every command's output folder guarded: confined, locked, no overwrite, partial marker;
bounded inputs at the command line; duplicate controllers; the fast ``--help``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from patience import patience
from quadmpc.cli import main
from quadmpc.experiments.reproduce import reproduce
from quadmpc.experiments.studies import StudySettings
from quadmpc.runtime.outputs import PARTIAL_MARKER, GuardedOutputDir

SRC = str(Path(__file__).resolve().parents[1] / "src")
TINY = StudySettings.make(quick=True, duration=0.5, horizons=(3,), weights=(1.0,),
                          certificate=False)
"""The smallest reproduction plan (a few seconds)."""

# the cheapest argument list of every command that writes --out (the folder comes last)
COMMANDS = {
    "run": ["run", "hover", "--controller", "lqr", "--duration", "0.2", "--no-plot"],
    "sweep": ["sweep", "hover", "--controller", "lqr", "--set", "duration=0.2",
              "--param", "duration=0.2", "--workers", "1"],
    "montecarlo": ["montecarlo", "--runs", "1", "--duration", "0.5", "--settle-time", "0.2",
                   "--controllers", "pid", "--workers", "1", "--no-plot"],
    "stability": ["stability", "--quick", "--no-plot"],
    "bench": ["bench", "--quick", "--no-peers", "--quiet"],
    "reproduce": ["reproduce", "--quick", "--workers", "1", "--no-progress"],
}


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("quadmpc ")]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_empty_out_is_refused(command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    assert main([*COMMANDS[command], "--out", ""]) == 2
    assert "--out must name a folder" in _one_error_line(capsys)
    assert list(tmp_path.iterdir()) == []  # nothing written into the working folder


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_second_writer_gets_exit_2(command: str, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    with GuardedOutputDir(out, command="another quadmpc"):  # a first writer holds the folder
        before = sorted(p.name for p in out.iterdir())
        assert main([*COMMANDS[command], "--out", str(out), "--force"]) == 2
        line = _one_error_line(capsys)
        assert "is being written by another command (another quadmpc" in line
        assert sorted(p.name for p in out.iterdir()) == before  # nothing added or removed


def test_partial_marker_removed_after_a_clean_run_and_refusal_leaves_folder_alone(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "o"
    assert main([*COMMANDS["run"], "--out", str(out)]) == 0
    assert not (out / PARTIAL_MARKER).exists()
    capsys.readouterr()
    assert main([*COMMANDS["run"], "--out", str(out)]) == 2  # no overwrite without --force
    assert "--force" in _one_error_line(capsys)
    assert not (out / PARTIAL_MARKER).exists()  # a refusal does not mark a complete folder


def test_failed_run_is_marked_partial(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    import quadmpc.experiments.scenario as sc

    def boom(*a: object, **k: object) -> None:
        raise RuntimeError("the solver blew up")

    monkeypatch.setattr(sc, "run_scenario", boom)
    out = tmp_path / "o"
    assert main([*COMMANDS["run"], "--out", str(out)]) == 1
    assert "internal error" in capsys.readouterr().err
    marker = json.loads((out / PARTIAL_MARKER).read_text())
    assert marker["state"] == "incomplete" and "the solver blew up" in marker["reason"]


# ------------------------------------------------------------------ reproduce: A1
def test_reproduce_refuses_a_runs_folder_linked_outside(tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "o"
    out.mkdir()
    (out / "runs").symlink_to(elsewhere)
    with pytest.raises(ValueError, match="escapes the output folder"):
        reproduce(out, settings=TINY, workers=1, progress=False, log=lambda m: None)
    assert list(elsewhere.iterdir()) == []


def test_reproduce_refuses_a_linked_report(tmp_path: Path) -> None:
    target = tmp_path / "victim.md"
    target.write_text("keep me")
    out = tmp_path / "o"
    out.mkdir()
    (out / "report.md").symlink_to(target)
    with pytest.raises(ValueError, match="escapes the output folder"):  # before any run
        reproduce(out, settings=TINY, workers=1, progress=False, log=lambda m: None, force=True)
    assert target.read_text() == "keep me"
    assert len(list(tmp_path.iterdir())) == 2  # nothing landed outside --out


@pytest.mark.parametrize("earlier", ["certificate.json", "runs/mpc.json",
                                     "figures/fig3.png", "tables/horizon.csv"])
def test_reproduce_does_not_overwrite_without_force(earlier: str, tmp_path: Path) -> None:
    out = tmp_path / "o"
    (out / earlier).parent.mkdir(parents=True)
    (out / earlier).write_text("earlier")
    with pytest.raises(ValueError, match="pass --force"):
        reproduce(out, settings=TINY, workers=1, progress=False, log=lambda m: None)
    assert (out / earlier).read_text() == "earlier"
    assert not (out / PARTIAL_MARKER).exists()


# ------------------------------------------------------------------ bounded inputs
def _deep_tables(n: int) -> str:
    return "".join(f"[{'.'.join(['a'] * k)}]\n" for k in range(1, n + 1))


@pytest.mark.parametrize("text", [
    "[" * 5000 + "]" * 5000,                         # nested arrays
    "x = " + "[" * 5000 + "]" * 5000 + "\n",           # nested array value
    ".".join(["a"] * 5000) + " = 1\n",               # 5000-part dotted key
    "[" + ".".join(["t"] * 5000) + "]\n",            # 5000-part table header
    "x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n",  # nested inline tables
])
def test_deeply_nested_toml_is_refused_quickly(text: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "deep.toml"
    cfg.write_text(text)
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    line = _one_error_line(capsys)
    assert "levels deep" in line and len(line) < 400
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom", "/dev/null"])
def test_device_files_are_refused(device: str, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--config", device, "--out", str(tmp_path / "o")]) == 2
    assert "character device; expected a regular file" in _one_error_line(capsys)


def test_fifo_is_refused_without_hanging(tmp_path: Path) -> None:
    fifo = tmp_path / "cfg.toml"
    os.mkfifo(fifo)
    env = {**os.environ, "PYTHONPATH": SRC}
    r = subprocess.run([sys.executable, "-m", "quadmpc", "run", "--config", str(fifo), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, timeout=patience(60),
                       env=env)
    assert r.returncode == 2
    assert "FIFO" in r.stderr and "Traceback" not in r.stderr


def test_huge_config_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "big.toml"
    cfg.write_text("# " + "x" * (2 << 20) + "\n")
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    assert "the limit is" in _one_error_line(capsys)


@pytest.mark.parametrize(("argv", "msg"), [
    (["run", "hover", "--horizon", "201"], "--horizon must be an integer in [1, 200]"),
    (["run", "hover", "--set", "controller.mpc.horizon=100000"],
     "controller.mpc.horizon must be an integer in [1, 200], got 100000"),
    (["run", "hover", "--duration", "1e300"],
     "--duration must be a finite number in (0.0, 3600.0]"),
    (["stability", "--horizon", "100000"], "--horizon must be an integer in [1, 200], got 100000"),
    (["montecarlo", "--runs", "1000000000000"], "--runs must be an integer in [1, 1000000]"),
    (["montecarlo", "--runs", "2", "--duration", "1e300"],
     "--duration must be a finite number in (0.0, 3600.0]"),
    (["montecarlo", "--runs", "2", "--noise", "1e300"],
     "--noise must be a finite number in [0.0, 100.0]"),
    (["montecarlo", "--runs", "2", "--motor-tau", "1e9"],
     "--motor-tau must be a finite number in (0.0, 10.0]"),
    (["montecarlo", "--runs", "2", "--workers", "100000"], "--workers must be in [1, 1024]"),
    (["montecarlo", "--runs", "3", "--controllers", "pid_tuned,pid_tuned"],
     "names ['pid_tuned'] more than once"),
    (["montecarlo", "--runs", "2", "--dask-scheduler", "notanaddress"],
     "--dask-scheduler must be an address like tcp://127.0.0.1:8786"),
    (["montecarlo", "--runs", "2", "--dask-scheduler", "tcp://127.0.0.1:1"],
     "cannot connect to the Dask scheduler at 'tcp://127.0.0.1:1'"),
    (["sweep", "hover", "--param", "duration=1", "--dask-scheduler", "tcp://host:99999"],
     "--dask-scheduler must be an address"),
    (["reproduce", "--quick", "--dask-scheduler", "a b"], "--dask-scheduler must be"),
    (["run", "hover", "--set", "x=" + "[" * 100 + "]" * 100], "nests more than"),
    (["run", "hover", "--set", ".".join(["a"] * 5000) + "=1"], "at most 16 are accepted"),
    (["run", "hover", "--set", "name=" + "y" * 3_000_000, "--set", "duration=-1"],
     "duration must be a finite number in (0.0, 3600.0], got -1"),
    (["bench", "--steps", "100000000"], "--steps must be <= 100000"),
])
def test_bounds_give_one_line_and_exit_2(argv: list[str], msg: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*argv, "--out", str(tmp_path / "o")]) == 2
    line = _one_error_line(capsys)
    assert msg in line and len(line) < 2200
    assert not (tmp_path / "o").exists()  # refused before the output folder was touched


def test_echoed_values_are_truncated(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    huge = "z" * 2_000_000
    assert main(["run", "hover", "--set", f"controller.kind={huge}", "--out",
                 str(tmp_path / "o")]) == 2
    line = _one_error_line(capsys)
    assert "controller.kind must be one of" in line and len(line) < 600


def test_scenario_name_is_sanitized_when_printed(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text('name = "evil\\u001b[31mRED\\nsecond line"\nduration = 0.2\n'
                   '[controller]\nkind = "lqr"\n')
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "o"), "--no-plot"]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and out.count("\n") == 1
    assert out.startswith("evilRED second line / lqr: exit=completed")


# ------------------------------------------------------------------ fast --help
def test_help_imports_no_heavy_module() -> None:
    code = ("import sys; from quadmpc.cli import build_parser; build_parser(); "
            "heavy = [m for m in sys.modules if m.split('.')[0] in ('numpy', 'scipy', "
            "'matplotlib', 'distributed') or m.startswith(('quadmpc.experiments', "
            "'quadmpc.analysis', 'quadmpc.control', 'quadmpc.config'))]; print(heavy)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": SRC}, timeout=patience(60), check=True)
    assert r.stdout.strip() == "[]"


def test_montecarlo_help_lists_the_campaign_controllers() -> None:
    from quadmpc.commands.montecarlo import CAMPAIGN_CONTROLLERS
    from quadmpc.experiments.montecarlo_config import CONTROLLER_SPECS

    assert CAMPAIGN_CONTROLLERS == tuple(CONTROLLER_SPECS)


# ------------------------------------------------------------------ montecarlo --resume
MC = ["montecarlo", "--runs", "3", "--duration", "1", "--settle-time", "0.5", "--controllers",
      "pid,pid_tuned", "--workers", "1", "--no-plot", "--progress", "off"]


def test_runs_csv_holds_the_draw_parameters(tmp_path: Path) -> None:
    import csv

    from quadmpc.experiments.montecarlo_config import MonteCarloConfig, draw
    from quadmpc.experiments.montecarlo_rows import ROW_FIELDS

    assert main([*MC, "--out", str(tmp_path / "a")]) == 0
    with open(tmp_path / "a" / "runs.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(ROW_FIELDS) and len(rows) == 6
    cfg = MonteCarloConfig(runs=3, duration=1.0, settle_time=0.5,
                           controllers=("pid", "pid_tuned"))
    for r in rows:
        d = draw(cfg, int(r["draw"]))
        assert float(r["x0_psi"]) == d.x0[2] and float(r["mass_scale"]) == d.mass_scale
        assert int(r["weak_rotor"]) == d.weak_rotor and int(r["wind_seed"]) == d.wind_seed
    campaign = json.loads((tmp_path / "a" / "campaign.json").read_text())
    assert campaign["runs"] == 3 and campaign["controllers"] == ["pid", "pid_tuned"]


def test_resume_flies_only_the_missing_draws(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    import quadmpc.experiments.montecarlo as mc

    full = tmp_path / "full"
    assert main([*MC, "--out", str(full)]) == 0
    table = (full / "runs.csv").read_text()
    lines = table.splitlines(keepends=True)
    cut = tmp_path / "cut"
    cut.mkdir()
    # an interrupted campaign: two rows done, the third cut off mid-write, marker present
    (cut / "runs.csv").write_text("".join(lines[:3]) + lines[3][:25])
    (cut / "campaign.json").write_text((full / "campaign.json").read_text())
    (cut / PARTIAL_MARKER).write_text('{"state": "incomplete"}')
    flown: list[tuple[str, list[int]]] = []
    real = mc.run_chunk

    def counting(task: Any) -> Any:
        flown.append((task[1], list(task[2])))
        return real(task)

    monkeypatch.setattr(mc, "run_chunk", counting)
    capsys.readouterr()
    assert main([*MC, "--out", str(cut), "--resume"]) == 0
    assert "resuming: 2 of 6 runs already done" in capsys.readouterr().out
    done = {(lines[k].split(",")[0], int(lines[k].split(",")[1])) for k in (1, 2)}
    assert sum(len(ix) for _, ix in flown) == 4
    assert not any((name, i) in done for name, ix in flown for i in ix)
    assert (cut / "runs.csv").read_text() == table  # the same rows as the uninterrupted run
    assert not (cut / PARTIAL_MARKER).exists()
    a = json.loads((full / "montecarlo.json").read_text())["controllers"]
    b = json.loads((cut / "montecarlo.json").read_text())["controllers"]
    assert a == b


@pytest.mark.parametrize(("extra", "msg"), [
    (["--seed", "5"], "the settings differ from the campaign"),
    (["--force"], "not both"),
])
def test_resume_refuses_other_settings(extra: list[str], msg: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*MC, "--out", str(tmp_path / "a")]) == 0
    capsys.readouterr()
    assert main([*MC, "--out", str(tmp_path / "a"), "--resume", *extra]) == 2
    assert msg in _one_error_line(capsys)


def test_resume_needs_a_campaign(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*MC, "--out", str(tmp_path / "empty"), "--resume"]) == 2
    assert "nothing to resume" in _one_error_line(capsys)


def test_vehicle_names_in_the_help_are_the_presets() -> None:
    from quadmpc import vehicles
    from quadmpc.commands._common import VEHICLE_NAMES

    assert list(VEHICLE_NAMES) == vehicles.names()
