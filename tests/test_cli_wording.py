"""Command-line wording: unknown flags name their subcommand and the closest flag; unknown
sweep parameters suggest the closest accepted name."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from quadmpc.cli import build_parser, main


def _error_of(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    return err.strip()


def test_unknown_flag_names_the_subcommand_and_the_closest_flag(
        capsys: pytest.CaptureFixture[str]) -> None:
    err = _error_of(["run", "hover", "--contoller", "pid", "--out", "x"], capsys)
    assert err == ("quadmpc run: error: unrecognized arguments: --contoller pid; "
                   "did you mean --controller?")


@pytest.mark.parametrize("command", sorted(build_parser().subcommands))  # type: ignore[attr-defined]
def test_every_subcommand_suggests_its_own_flag(command: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    sub = build_parser().subcommands[command]  # type: ignore[attr-defined]
    flag = next(o for a in sub._actions for o in a.option_strings
                if o.startswith("--") and len(o) > 6 and o != "--help")
    typo = flag[:3] + flag[4:]  # one letter dropped
    required = [o for a in sub._actions if a.required for o in a.option_strings[:1]]
    argv = [command, typo]
    for r in required:
        argv += [r, "1"]
    err = _error_of(argv, capsys)
    assert err.startswith(f"quadmpc {command}: error: unrecognized arguments: {typo}")
    assert err.endswith(f"did you mean {flag}?")


def test_several_unknown_flags_each_get_their_suggestion(
        capsys: pytest.CaptureFixture[str]) -> None:
    err = _error_of(["run", "hover", "--out", "x", "--contoller=pid", "--foce", "zzz"], capsys)
    assert err.endswith("did you mean --controller (for --contoller), --force (for --foce)?")


def test_no_suggestion_when_nothing_is_close(capsys: pytest.CaptureFixture[str]) -> None:
    err = _error_of(["run", "hover", "--out", "x", "--zzzzzzzz"], capsys)
    assert err == "quadmpc run: error: unrecognized arguments: --zzzzzzzz"


def test_console_unknown_flag_message(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "quadmpc", "run", "hover", "--contoller",
                           "pid", "--out", "o"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("quadmpc run: error: unrecognized arguments: --contoller "
                                   "pid; did you mean --controller?")


@pytest.mark.parametrize(("typo", "meant"), [
    ("hrizon", "horizon"),  # a short name
    ("q_scal", "q_scale"),
    ("duraton", "duration"),
    ("controller.mpc.hrizon", "controller.mpc.horizon"),
    ("controler.mpc.horizon", "controller.mpc.horizon"),  # a typo higher up the path
    ("reference.radus", "reference.radius"),
])
def test_sweep_typo_suggests_the_closest_accepted_name(
        typo: str, meant: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["sweep", "circle", "--param", f"{typo}=3,5", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1
    assert err.startswith(f"quadmpc sweep: error: --param: unknown parameter {typo}; "
                          f"did you mean {meant}? (")
    assert not (tmp_path / "o").exists()


def test_sweep_unknown_name_lists_the_short_names(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from quadmpc.config import ALIASES

    assert main(["sweep", "hover", "--param", "zzzz=1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "unknown parameter zzzz (accepted: the short names " in err
    assert "did you mean" not in err
    assert all(a in err for a in ALIASES)


def test_sweep_check_keeps_valid_names_and_leaves_bad_values_to_validation() -> None:
    from quadmpc.config import FieldError
    from quadmpc.experiments.sweep import check_param_names

    check_param_names("circle", {"horizon": [3], "reference.radius": [2.0]})
    check_param_names("circle", {"horizon": [0]})  # a bad value, not a bad name
    with pytest.raises(FieldError, match="did you mean horizon") as exc:
        check_param_names("circle", {"hrizon": [3]})
    assert exc.value.field == "grid"
