"""``montecarlo --resume`` checks every row it reads back: a row that cannot be one of the
campaign's (a NaN RMSE, ``tracked`` against the threshold, another controller, a draw out of
range or with other parameters) is refused with its file and line, and no summary is built
from it."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import pytest

from quadmpc.cli import main
from quadmpc.errors import ConfigError
from quadmpc.experiments.montecarlo import MonteCarloConfig, run_campaign
from quadmpc.experiments.montecarlo_rows import read_rows, row_problem

FLAGS = ["montecarlo", "--runs", "4", "--controllers", "pid,pid_tuned", "--duration", "2",
         "--settle-time", "1", "--workers", "1", "--no-plot", "--progress", "off"]
CFG = MonteCarloConfig(runs=4, duration=2.0, settle_time=1.0, controllers=("pid", "pid_tuned"))


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    full = tmp_path_factory.mktemp("mc") / "full"
    assert main([*FLAGS, "--out", str(full)]) == 0
    return full


def _table(full: Path) -> tuple[list[str], list[list[str]]]:
    rows = list(csv.reader(io.StringIO((full / "runs.csv").read_text())))
    return rows[0], rows[1:]


def _write(path: Path, header: list[str], rows: list[list[str]]) -> None:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows([header, *rows])
    path.write_text(buf.getvalue())


def _cut_campaign(tmp: Path, full: Path, rows: list[list[str]]) -> Path:
    """An interrupted campaign's folder holding ``rows`` (same settings as ``full``)."""
    cut = tmp / "cut"
    cut.mkdir()
    header, _ = _table(full)
    _write(cut / "runs.csv", header, rows)
    (cut / "campaign.json").write_text((full / "campaign.json").read_text())
    return cut


def _completed(header: list[str], rows: list[list[str]]) -> int:
    ix = header.index("exit_reason")
    return next(k for k, r in enumerate(rows) if r[ix] == "completed")


CORRUPTIONS = [
    ("rmse_after_settle", "nan", "the run completed but its rmse_after_settle is nan"),
    ("rmse_after_settle", "", "the run completed but its rmse_after_settle is None"),
    ("tracked", "flipped", "tracked is "),
    ("max_error_after_settle", "1e-9", "max_error_after_settle 1e-09 is not a finite error at "
                                       "least the RMSE"),
    ("draw", "99", "draw 99 is outside 0 ... 3"),
    ("controller", "lqr", "controller 'lqr' is not one of this campaign's (pid, pid_tuned)"),
    ("exit_reason", "flew_away", "exit_reason 'flew_away' is not an exit reason"),
    ("input_violations", "-1", "input_violations -1 is not a count"),
    ("x0_phi", "0.25", "its draw parameters are not those of draw"),
    ("tracked", "yes", "a malformed value (tracked must be True or False, got 'yes')"),
]


@pytest.mark.parametrize(("column", "value", "message"), CORRUPTIONS,
                         ids=[f"{c}={v}" for c, v, _ in CORRUPTIONS])
def test_resume_refuses_a_row_that_cannot_be_the_campaigns(
        column: str, value: str, message: str, campaign: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    header, rows = _table(campaign)
    k = _completed(header, rows)
    bad = [list(r) for r in rows[:k + 2]]
    if value == "flipped":
        value = {"True": "False", "False": "True"}[bad[k][header.index(column)]]
    bad[k][header.index(column)] = value
    cut = _cut_campaign(tmp_path, campaign, bad)
    before = (cut / "runs.csv").read_bytes()
    capsys.readouterr()
    assert main([*FLAGS, "--out", str(cut), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"quadmpc montecarlo: error: --resume: {cut / 'runs.csv'}:{k + 2}: "
                          f"{message}"), err
    assert "start afresh with --force" in err
    assert (cut / "runs.csv").read_bytes() == before  # the table is left as it was
    assert not (cut / "montecarlo.json").exists()  # and nothing is summarised from it


def test_resume_accepts_a_second_copy_of_a_row_and_refuses_a_different_one(
        campaign: Path, tmp_path: Path) -> None:
    header, rows = _table(campaign)
    p = tmp_path / "runs.csv"
    _write(p, header, [rows[0], rows[1], rows[0]])
    assert len(read_rows(p, CFG.controllers, CFG.runs, campaign=CFG)) == 2
    other = list(rows[0])
    other[header.index("steps")] = str(int(other[header.index("steps")]) + 1)
    _write(p, header, [rows[0], rows[1], other])
    with pytest.raises(ConfigError, match=rf"runs\.csv:4: a second, different row of "
                                          rf"{rows[0][0]} draw {rows[0][1]}"):
        read_rows(p, CFG.controllers, CFG.runs, campaign=CFG)


def test_every_row_of_a_real_campaign_passes_and_a_cut_last_line_is_dropped(
        campaign: Path, tmp_path: Path) -> None:
    rows = read_rows(campaign / "runs.csv", CFG.controllers, CFG.runs, campaign=CFG)
    assert len(rows) == 8 and all(row_problem(r, CFG) is None for r in rows)
    text = (campaign / "runs.csv").read_text()
    p = tmp_path / "runs.csv"
    p.write_text(text[:-30])  # the last row cut off mid-write: flown again, not refused
    assert len(read_rows(p, CFG.controllers, CFG.runs, campaign=CFG)) == 7


def test_run_campaign_refuses_inconsistent_done_rows(campaign: Path) -> None:
    rows = read_rows(campaign / "runs.csv", CFG.controllers, CFG.runs, campaign=CFG)
    done: list[dict[str, Any]] = [dict(r) for r in rows[:2]]
    k = next(j for j, r in enumerate(done) if r["exit_reason"] == "completed")
    done[k]["tracked"] = not done[k]["tracked"]
    with pytest.raises(ConfigError, match=rf"done\[{k}\]: tracked is"):
        run_campaign(CFG, workers=1, progress=False, done=done)
