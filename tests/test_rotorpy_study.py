"""The RotorPy study runner: scenarios in RotorPy, SE3 on the same case, the study's outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rotorpy")

from quadmpc.experiments.rotorpy_study import (
    baseline_entry,
    main,
    run_scenario_rotorpy,
    run_scenario_se3,
    run_study,
)
from quadmpc.experiments.scenario import load_scenario, run_scenario


def test_scenario_in_rotorpy_has_the_native_metrics_and_more() -> None:
    sc = load_scenario("circle", {"duration": 1.0})
    native = run_scenario(sc)
    flown = run_scenario_rotorpy(sc, vehicle="hummingbird", initial="trimmed")
    assert set(native.metrics) <= set(flown.metrics)
    assert flown.metrics["exit_reason"] == "completed" and flown.t.shape == native.t.shape
    assert flown.metadata["vehicle"] == "hummingbird" and flown.metadata["plant"] == "rotorpy"
    assert flown.metadata["controller"] == "mpc"
    # trimmed: it starts on the circle at its speed; the scenario's own start is at rest
    np.testing.assert_allclose(flown.x[0, 6:9], sc.reference.sample(0.0).velocity)
    se3 = run_scenario_se3(sc, vehicle="hummingbird")
    np.testing.assert_allclose(se3.x[0], sc.x0)
    assert se3.metrics["exit_reason"] == "completed" and se3.t.size == 101  # 100 Hz
    assert se3.metrics["rmse_steady"]["xyz"] is None  # a 1 s run has no t >= 5 s window
    entry = baseline_entry(se3)
    assert entry["rmse"]["xyz"] == se3.metrics["rmse"]["xyz"]
    assert entry["plant"]["vehicle"] == "hummingbird" and entry["controller"] == "se3"
    json.dumps(entry)  # plain data for metrics.json


def test_scenario_with_a_setpoint_gets_settling_metrics(tmp_path: Path) -> None:
    sc = load_scenario("hover", {"duration": 1.0, "initial.attitude_deg": [10.0, 0.0, 0.0],
                                 "controller.kind": "lqr"})
    res = run_scenario_rotorpy(sc, vehicle="crazyflie2")
    assert "settling_time" in res.metrics and res.metrics["exit_reason"] == "completed"
    assert abs(res.x[0, 0] - np.radians(10.0)) < 1e-12
    res.save(tmp_path)  # the same files as the package's own plant writes
    assert {"trajectory.csv", "result.json"} <= {p.name for p in tmp_path.iterdir()}


def test_study_writes_table_json_and_figure(tmp_path: Path) -> None:
    res = run_study(tmp_path, vehicles=("crazyflie2",), cases=("step",), winds=("calm",),
                    controllers=("mpc_preview", "se3"), duration=1.0)
    data = json.loads((tmp_path / "rotorpy_study.json").read_text())
    assert len(data["runs"]) == 2 and data["config"]["duration_s"] == 1.0
    mpc, se3 = res["runs"]
    assert mpc["controller"] == "mpc_preview" and se3["controller"] == "se3"
    ratio = mpc["rmse_xyz"] / se3["rmse_xyz"]
    table = (tmp_path / "rotorpy_study.md").read_text()
    assert f"({ratio:.2f}×)" in table and "| crazyflie2 | step | calm |" in table
    assert (tmp_path / "rotorpy_study.png").stat().st_size > 1000


def test_a_study_without_se3_lists_no_losses(tmp_path: Path) -> None:
    from quadmpc.experiments.rotorpy_report import losses

    res = run_study(tmp_path, vehicles=("crazyflie2",), cases=("step",), winds=("calm",),
                    controllers=("mpc_preview",), duration=0.5)
    assert losses(res) == []  # compared with nothing, not lost
    assert "SE3 was not flown in this study" in (tmp_path / "study.html").read_text()
    with_se3 = {**res, "runs": [*res["runs"], {**res["runs"][0], "controller": "se3",
                                               "rmse_xyz": res["runs"][0]["rmse_xyz"] / 2}]}
    assert [x["ratio"] for x in losses(with_se3)] == [pytest.approx(2.0)]


def test_study_rejects_unknown_names() -> None:
    with pytest.raises(ValueError, match="unknown case"):
        run_study(cases=("loop",))
    with pytest.raises(ValueError, match="vehicle must be one of"):
        run_study(vehicles=("zeppelin",))
    with pytest.raises(SystemExit):
        main(["--out", "unused", "--duration", "-1"])


def test_the_docs_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The Python blocks of docs/rotorpy.md, in order, with short durations."""
    import re

    doc = (Path(__file__).resolve().parents[1] / "docs" / "rotorpy.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", doc, flags=re.S)
    assert len(blocks) >= 3
    monkeypatch.chdir(tmp_path)
    ns: dict[str, object] = {}
    for code in blocks:
        code = (code.replace("duration=20.0", "duration=0.5").replace("t_final=20.0", "t_final=0.3")
                .replace('load_scenario("circle")', 'load_scenario("circle", {"duration": 0.5})'))
        exec(compile(code, "docs/rotorpy.md", "exec"), ns)
    assert (tmp_path / "out" / "rotorpy-circle" / "result.json").exists()
