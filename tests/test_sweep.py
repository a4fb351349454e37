"""Sweep engine: grids, order, failures, and identical numbers sequentially, on a local process
pool and on a real Dask LocalCluster on loopback."""

from __future__ import annotations

import json
import math
import sys

import pytest

from quadmpc.cli import main
from quadmpc.errors import ConfigError
from quadmpc.experiments.parallel import TaskFailure, map_tasks
from quadmpc.experiments.sweep import expand_grid, flatten_metrics, parse_param, run_sweep

# Short LQR runs: the engine is what is tested here, not the controller.
GRID = {"controller.lqr.q_scale": [0.1, 1.0], "reference.radius": [0.5, 1.0]}
BASE = {"controller.kind": "lqr", "duration": 2.0}


def _square(x: int) -> int:
    return x * x


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("three is bad")
    return x


def test_expand_grid_is_cartesian_first_parameter_slowest() -> None:
    pts = expand_grid({"a": [1, 2], "b": ["u", "v", "w"]})
    assert len(pts) == 6
    assert pts[0] == {"a": 1, "b": "u"} and pts[1] == {"a": 1, "b": "v"}
    assert pts[-1] == {"a": 2, "b": "w"}
    with pytest.raises(ConfigError, match="non-empty list"):
        expand_grid({"a": []})
    with pytest.raises(ConfigError, match="non-empty list"):
        expand_grid({"a": "abc"})


def test_parse_param_reads_toml_scalars() -> None:
    assert parse_param("horizon=3,5,10") == ("horizon", [3, 5, 10])
    assert parse_param("q_scale=0.1, 1e1") == ("q_scale", [0.1, 10.0])
    assert parse_param("mode=paper,preview") == ("mode", ["paper", "preview"])
    assert parse_param("coupled=true,false") == ("coupled", [True, False])
    for bad in ("horizon", "=1,2", "horizon="):
        with pytest.raises(ConfigError):
            parse_param(bad)


def test_flatten_metrics_dotted_scalars_only() -> None:
    flat = flatten_metrics({"rmse": {"x": 1.0, "y": 2.0}, "steps": 3, "series": [1, 2]})
    assert flat == {"rmse.x": 1.0, "rmse.y": 2.0, "steps": 3}


@pytest.mark.parametrize("workers", [1, 2])
def test_map_tasks_keeps_input_order(workers: int) -> None:
    items = list(range(7))
    assert map_tasks(_square, items, workers=workers, progress=False) == [i * i for i in items]
    assert map_tasks(_square, [], workers=workers, progress=False) == []


def test_map_tasks_failures_raise_or_are_returned() -> None:
    with pytest.raises(ValueError, match="three is bad"):
        map_tasks(_fail_on_three, range(5), workers=1, progress=False)
    out = map_tasks(_fail_on_three, range(5), workers=2, progress=False, return_exceptions=True)
    assert out[:3] == [0, 1, 2] and out[4] == 4
    assert isinstance(out[3], TaskFailure) and out[3].index == 3
    assert "ValueError: three is bad" in out[3].error
    with pytest.raises(ConfigError, match="workers"):
        map_tasks(_square, [1], workers=0, progress=False)


def test_missing_dask_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(ConfigError, match=r"pip install quadmpc\[dask\]"):
        map_tasks(_square, [1, 2], scheduler="tcp://127.0.0.1:8786", progress=False)


def test_sweep_identical_sequential_pool_and_dask_localcluster() -> None:
    distributed = pytest.importorskip("distributed")
    seq = run_sweep("circle", GRID, BASE, workers=1, progress=False)
    assert [p for p in seq.points] == expand_grid(GRID)
    assert all(e is None for e in seq.errors)
    rows = seq.numbers()
    assert len(rows) == 4
    for r in rows:
        assert r["exit_reason"] == "completed"
        assert all(math.isfinite(r[f"rmse.{a}"]) for a in "xyz")
    # the grid really changes the runs (a larger circle at the same gains tracks worse)
    assert rows[0]["rmse.xyz"] != rows[1]["rmse.xyz"]
    pool = run_sweep("circle", GRID, BASE, workers=2, progress=False)
    assert pool.numbers() == rows
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        on_dask = run_sweep("circle", GRID, BASE, scheduler=cluster.scheduler_address,
                            progress=False)
    assert on_dask.numbers() == rows


def test_sweep_validates_every_point_before_running_any(monkeypatch) -> None:
    import quadmpc.experiments.sweep as sweep_mod

    def no_run(*args: object, **kw: object) -> None:
        raise AssertionError("a point ran before every point was validated")

    monkeypatch.setattr(sweep_mod, "map_tasks", no_run)
    with pytest.raises(ConfigError, match=r"1 of 2 points are invalid: .*q_scale"):
        run_sweep("circle", {"controller.lqr.q_scale": [1.0, -1.0]}, BASE, workers=1,
                  progress=False)


def test_sweep_cli_bad_point_exits_2_before_running(tmp_path, capsys) -> None:
    rc = main(["sweep", "circle", "--param", "horizon=3,0", "--workers", "1",
               "--out", str(tmp_path / "o")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "1 of 2 points are invalid" in err and "horizon must be an integer in [1, 200]" in err
    assert not (tmp_path / "o" / "sweep.csv").exists()


def test_sweep_records_a_point_that_fails_while_running(plugin_path) -> None:
    res = run_sweep("hover", {"controller": ["lqr", "example_plugins:broken"]},
                    {"duration": 1.0}, workers=1, progress=False)
    assert res.errors[0] is None and res.metrics[0]["exit_reason"] == "completed"
    assert res.errors[1] is not None and "cannot be built" in res.errors[1]
    assert res.metrics[1] == {}


def test_sweep_rejects_bad_base_scenario_before_running() -> None:
    with pytest.raises(ConfigError, match="duration"):
        run_sweep("circle", GRID, {**BASE, "duration": -1.0}, workers=1, progress=False)
    with pytest.raises(ConfigError, match="at least one parameter"):
        run_sweep("circle", {}, BASE, workers=1, progress=False)


def test_sweep_cli_writes_csv_and_json(tmp_path, capsys) -> None:
    out = tmp_path / "sw"
    rc = main(["sweep", "circle", "--controller", "lqr", "--set", "duration=1",
               "--param", "controller.lqr.q_scale=0.1,10", "--param", "reference.radius=1,2",
               "--workers", "1", "--no-progress", "--out", str(out)])
    assert rc == 0
    lines = (out / "sweep.csv").read_text().splitlines()
    assert lines[0].startswith("controller.lqr.q_scale,reference.radius,rmse.x")
    assert len(lines) == 5
    data = json.loads((out / "sweep.json").read_text())
    assert data["grid"] == {"controller.lqr.q_scale": [0.1, 10], "reference.radius": [1, 2]}
    assert len(data["points"]) == 4 and data["points"][3]["params"]["reference.radius"] == 2
    # refuses to overwrite; bad input is one line and status 2
    assert main(["sweep", "circle", "--param", "horizon=3", "--out", str(out)]) == 2
    assert main(["sweep", "circle", "--out", str(tmp_path / "x")]) == 2
    assert main(["sweep", "circle", "--param", "horizon", "--out", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and "--param" in err and "Traceback" not in err


def _x_rmse_and_steps(result: object) -> dict[str, float]:
    m = result.metrics  # type: ignore[attr-defined]
    return {"rmse_x": m["rmse"]["x"], "steps": m["steps"]}


def test_both_metric_forms_run_through_the_shared_runner_with_the_scenario_seed() -> None:
    """A metric function and a metric list give the same numbers; each point flies the noise
    seed of its own ``[disturbance]`` table (both forms run as a RunSpec in run_spec)."""
    from quadmpc.experiments.scenario import load_scenario, run_scenario

    base = {**BASE, "disturbance.noise_position": 0.01}
    grid = {"disturbance.seed": [5, 6]}
    fn = run_sweep("circle", grid, base, workers=1, progress=False, metrics=_x_rmse_and_steps)
    keys = run_sweep("circle", grid, base, workers=1, progress=False,
                     metrics=["rmse.x", "steps"])
    assert [m["rmse_x"] for m in fn.metrics] == [m["rmse.x"] for m in keys.metrics]
    assert fn.metrics[0]["rmse_x"] != fn.metrics[1]["rmse_x"]  # the seed reaches the noise
    direct = run_scenario(load_scenario("circle", {**base, "disturbance.seed": 6}))
    assert fn.metrics[1]["rmse_x"] == direct.metrics["rmse"]["x"]
    assert fn.errors == [None, None]
