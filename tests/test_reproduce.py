"""`quadmpc reproduce`: every file, tables with the expected rows and finite numbers, the
HTML in headless Chromium, the paper's claims, and graceful failure.

One ``--quick`` reproduction (sequential, shared by the tests through a module fixture) keeps
the CPU cost to a few seconds of simulation.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from patience import patience
from quadmpc.cli import main
from quadmpc.experiments.paper_data import PAPER_TABLE_II, PAPER_TABLE_IV
from quadmpc.experiments.report import Figure, Heading, Para, Table, fmt_num, to_html, to_markdown
from quadmpc.experiments.reproduce import OUTPUT_FILES, reproduce
from quadmpc.experiments.studies import (
    MODES,
    SCENARIOS,
    Job,
    StudySettings,
    final_key,
    plan_jobs,
    run_job,
)

# keep the module on one xdist worker under `--dist loadgroup`, so the shared quick run is made once
pytestmark = pytest.mark.xdist_group("reproduce")

QUICK = StudySettings.make(quick=True)
FIGURES = ("horizon", "fig03_q_study", "fig04_r_study", "fig05_r_rotor", "fig06_hover_states",
           "fig07_circle_states", "fig08_circle_3d", "fig09_helix_states", "fig10_helix_3d",
           "fig11_mpc_vs_pid", "fig12_mpc_vs_pid_path")
CHROMIUM = "/usr/bin/chromium"


@pytest.fixture(scope="module")
def quick_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reproduce") / "results"
    rc = main(["reproduce", "--quick", "--workers", "1", "--no-progress", "--out", str(out)])
    assert rc in (0, 1)  # 1 = some run failed; the files must exist either way
    return out


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _summary(out: Path) -> dict[str, Any]:
    return json.loads((out / "summary.json").read_text())


# ----------------------------------------------------------------------------- files and tables
def test_quick_writes_every_file(quick_out: Path) -> None:
    for name in OUTPUT_FILES:
        assert (quick_out / name).is_file(), name
        assert (quick_out / name).stat().st_size > 0, name
    for name in FIGURES:
        png = quick_out / "figures" / f"{name}.png"
        assert png.is_file(), name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (quick_out / "certificate.json").is_file()
    jobs = plan_jobs(QUICK)
    assert len(list((quick_out / "runs").glob("*.json"))) == len(jobs)


def test_every_run_completed(quick_out: Path) -> None:
    s = _summary(quick_out)
    assert s["quick"] is True and s["complete"] is True
    assert s["failures"] == []
    assert all(r["status"] == "ok" for r in s["runs"].values())


def test_horizon_table_rows_and_paper_numbers(quick_out: Path) -> None:
    rows = _csv(quick_out / "tables" / "horizon.csv")
    expect = {(sc, m, str(n)) for sc in SCENARIOS for m in MODES for n in QUICK.horizons}
    assert {(r["scenario"], r["mode"], r["horizon"]) for r in rows} == expect
    assert len(rows) == len(expect)
    for r in rows:
        for a in "xyz":
            assert math.isfinite(float(r[f"rmse_{a}"])) and float(r[f"rmse_{a}"]) >= 0
            # the paper's number sits next to ours, typed in from Table II
            paper = PAPER_TABLE_II[r["scenario"]][a][(3, 5, 10, 20).index(int(r["horizon"]))]
            assert float(r[f"paper_{a}"]) == paper
        assert r["status"] == "ok"
    assert float(next(r for r in rows if r["scenario"] == "circle" and r["horizon"] == "20")
                 ["paper_x"]) == 0.2583


def test_mpc_vs_pid_table(quick_out: Path) -> None:
    rows = _csv(quick_out / "tables" / "mpc_vs_pid.csv")
    assert [(r["controller"], r["mode"]) for r in rows] == [
        ("MPC", "paper"), ("MPC", "preview"), ("PID", ""), ("PID", "tuned"), ("LQR", "")]
    for r in rows:
        assert all(math.isfinite(float(r[f"rmse_{a}"])) for a in ("x", "y", "z", "xyz"))
    assert float(rows[2]["paper_x"]) == PAPER_TABLE_IV["PID"]["x"]
    assert float(rows[0]["paper_z"]) == PAPER_TABLE_IV["MPC"]["z"]


def test_weight_tables(quick_out: Path) -> None:
    for name, which in (("q_study", "Q"), ("r_study", "R")):
        rows = _csv(quick_out / "tables" / f"{name}.csv")
        assert {(r["mode"], float(r["scale"])) for r in rows} == {
            (m, w) for m in MODES for w in QUICK.weights}
        assert all(r["weight"] == which for r in rows)
        for r in rows:
            assert math.isfinite(float(r["rmse_z"])) and float(r["omega1_max"]) > 0
    # a constant reference: the two MPC modes must give the same hover response
    q = _csv(quick_out / "tables" / "q_study.csv")
    for w in QUICK.weights:
        a, b = (next(float(r["rmse_z"]) for r in q if r["mode"] == m and float(r["scale"]) == w)
                for m in MODES)
        assert a == pytest.approx(b, rel=1e-6)


def test_summary_has_every_table_and_provenance(quick_out: Path) -> None:
    s = _summary(quick_out)
    assert set(s["tables"]) == {"horizon", "q_study", "r_study", "scenarios", "mpc_vs_pid"}
    for name, rows in s["tables"].items():
        assert rows == json.loads(json.dumps(rows)) and rows, name
    assert len(s["tables"]["horizon"]) == len(_csv(quick_out / "tables" / "horizon.csv"))
    prov = s["provenance"]
    assert prov["seed"] == 0 and prov["versions"]["numpy"] == np.__version__
    assert "git_revision" in prov and "quadmpc reproduce" in prov["command"]
    assert s["paper"]["table_iv"]["MPC"]["x"] == 0.2465
    assert s["certificate"]["status"] in ("passed", "not all checks passed", "unavailable",
                                          "failed")
    assert set(s["figures"]) == set(FIGURES)


def test_report_contents(quick_out: Path) -> None:
    md = (quick_out / "report.md").read_text()
    for heading in ("Table II", "Figs 3–5", "Figs 6–10", "Table IV", "Why our numbers differ",
                    "Stability certificate", "Errata applied", "Provenance"):
        assert heading in md, heading
    assert "0.2583" in md and "0.7089" in md  # the paper's numbers, side by side
    assert "z points down" in md and "quick mode" in md
    for name in FIGURES:
        assert f"figures/{name}.png" in md
    html = (quick_out / "report.html").read_text()
    embedded = re.findall(r'<figure><img alt="[^"]*" src="data:image/png;base64,[A-Za-z0-9+/=]+"',
                          html)
    assert len(embedded) == len(FIGURES)
    assert "src=\"http" not in html and "src='http" not in html  # self-contained
    assert "<table>" in html and "Errata applied" in html


# ----------------------------------------------------------------------------- the paper's claims
def _check(out: Path, name: str) -> dict[str, Any]:
    c: dict[str, Any] = _summary(out)["checks"][name]
    return c


@pytest.mark.parametrize("scenario", ["circle", "helix"])
def test_preview_beats_paper_mode(quick_out: Path, scenario: str) -> None:
    c = _check(quick_out, f"preview_beats_paper_{scenario}")
    assert c["preview_rmse_xyz"] < c["paper_mode_rmse_xyz"]
    assert c["holds"] is True
    rows = [r for r in _csv(quick_out / "tables" / "horizon.csv") if r["scenario"] == scenario]
    for n in QUICK.horizons:
        p, v = (next(float(r["rmse_xyz"]) for r in rows
                     if r["mode"] == m and int(r["horizon"]) == n) for m in MODES)
        assert v < p, f"N={n}"


@pytest.fixture(scope="module")
def full_circle() -> dict[str, Any]:
    """The default reproduction's (full-length, 20 s) circle runs for Table IV."""
    s = StudySettings.make()
    jobs = {j.key: j for j in plan_jobs(s)}
    out = {m: run_job(jobs[final_key("circle", m, s)]) for m in MODES}
    out["pid"] = run_job(jobs["pid/circle"])
    return out


@pytest.mark.parametrize("mode", MODES)
def test_mpc_beats_pid_on_the_circle(full_circle: dict[str, Any], mode: str) -> None:
    """Table IV's claim, on the default (20 s) circle runs that the full report uses."""
    mpc, pid = full_circle[mode], full_circle["pid"]
    assert mpc.ok and pid.ok, (mpc.status_text(), pid.status_text())
    assert mpc.rmse("xyz") < pid.rmse("xyz")
    for axis in ("x", "y"):
        assert mpc.rmse(axis) < pid.rmse(axis), axis


# ----------------------------------------------------------------------------- the browser
def test_html_opens_in_headless_chromium(quick_out: Path, tmp_path: Path) -> None:
    if not (os.path.exists(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        pytest.skip(f"Chromium not installed at {CHROMIUM} (CI installs it: "
                    "apt-get install -y chromium)")
    flags = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
             "--virtual-time-budget=8000", "--window-size=1200,2400"]
    url = (quick_out / "report.html").as_uri()
    shot = tmp_path / "report.png"
    r = subprocess.run([*flags, f"--screenshot={shot}", url], capture_output=True, text=True,
                       timeout=patience(120), check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    assert shot.is_file() and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert shot.stat().st_size > 20_000  # a rendered page, not a blank one
    dom = subprocess.run([*flags, "--dump-dom", url], capture_output=True, text=True,
                         timeout=patience(120), check=False)
    assert dom.returncode == 0, dom.stderr[-2000:]
    root_tag = re.search(r"<html[^>]*>", dom.stdout)
    assert root_tag is not None, dom.stdout[:500]
    tag = root_tag.group(0)
    assert "data-js-errors" not in tag, f"JavaScript errors in report.html: {tag}"
    assert f'data-report-ready="{len(FIGURES)} images' in tag, tag
    try:
        import plotly  # noqa: F401
    except ImportError:
        return
    assert "2 interactive" in tag, tag  # the plotly 3-D views rendered
    saved = Path(os.environ.get("QUADMPC_SCREENSHOT_DIR", ""))
    if saved.name:
        saved.mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, saved / "report.png")


# ----------------------------------------------------------------------------- failure handling
def test_failed_runs_are_recorded_not_fatal(tmp_path: Path) -> None:
    """A controller that cannot be built: every MPC run fails, the report is still written."""
    # the LQR has no 'mode'/'horizon' keys: every "MPC" run is a ConfigError
    s = StudySettings.make(quick=True, duration=0.5, horizons=(3,), weights=(1.0,),
                           certificate=False, mpc_kind="lqr")
    res = reproduce(tmp_path / "r", settings=s, workers=1, progress=False, log=lambda m: None)
    for name in OUTPUT_FILES:
        assert (tmp_path / "r" / name).is_file(), name
    summ = _summary(tmp_path / "r")
    assert res.failures and summ["failures"] == res.failures
    assert any("controller.lqr" in f for f in res.failures)
    assert summ["runs"]["pid/circle"]["status"] == "ok"
    assert summ["checks"]["mpc_paper_beats_pid_circle"]["holds"] is False
    rows = _csv(tmp_path / "r" / "tables" / "horizon.csv")
    assert all(r["rmse_x"] == "" and r["status"].startswith("failed") for r in rows)
    assert "Runs that failed" in (tmp_path / "r" / "report.md").read_text()


def test_interrupted_reproduction_keeps_what_finished(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C after two runs: their runs/*.json and a report marked incomplete are written."""
    import quadmpc.experiments.reproduce as rep

    def fake_map(func: Any, items: Any, **kw: Any) -> list[Any]:
        items = list(items)
        for i in (0, 1):
            kw["on_result"](i, func(items[i]))
        raise KeyboardInterrupt

    monkeypatch.setattr(rep, "map_tasks", fake_map)
    s = StudySettings.make(quick=True, duration=0.5, horizons=(3,), weights=(1.0,),
                           certificate=False)
    with pytest.raises(KeyboardInterrupt):
        reproduce(tmp_path / "r", settings=s, workers=1, progress=False, log=lambda m: None)
    summ = _summary(tmp_path / "r")
    assert summ["complete"] is False
    assert len(list((tmp_path / "r" / "runs").glob("*.json"))) == 2
    statuses = [r["status"] for r in summ["runs"].values()]
    assert statuses.count("ok") == 2
    assert all(st == "ok" or "interrupted" in st for st in statuses)
    assert "Incomplete" in (tmp_path / "r" / "report.md").read_text()


def test_refuses_to_overwrite_without_force(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                            ) -> None:
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "report.md").write_text("earlier")
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--force" in err and "Traceback" not in err
    assert (tmp_path / "o" / "report.md").read_text() == "earlier"
    assert main(["reproduce", "--quick", "--workers", "0", "--out", str(tmp_path / "p")]) == 2


def test_run_job_records_a_bad_scenario() -> None:
    rec = run_job(Job("bad", "no-such-scenario", {}))
    assert rec.error is not None and "no scenario named" in rec.error
    assert not rec.ok and math.isnan(rec.rmse("x"))


# ----------------------------------------------------------------------------- report rendering
def test_report_without_plotly(monkeypatch: pytest.MonkeyPatch) -> None:
    from quadmpc.plots.paper import Trace, plotly_3d

    monkeypatch.setitem(sys.modules, "plotly.graph_objects", None)
    assert plotly_3d([Trace("none", None)], "t") is None


def test_markdown_and_html_rendering(tmp_path: Path) -> None:
    blocks = [Heading("A <b>"), Para("**bold** and `code` and *em*"),
              Table(["a", "b|c"], [["1", "2"]], "cap"), Figure("missing.png", "fig")]
    md = to_markdown(blocks)
    assert "## A <b>" in md and "b\\|c" in md and "![fig](missing.png)" in md
    html = to_html(blocks, "T", tmp_path)
    assert "A &lt;b&gt;" in html and "<strong>bold</strong>" in html
    assert "<code>code</code>" in html and "<em>em</em>" in html
    assert "figure missing.png missing" in html
    assert fmt_num(float("nan")) == "—" and fmt_num(1.64e-07) == "1.640e-07"
    assert fmt_num(0.2583) == "0.2583" and fmt_num(3) == "3"
