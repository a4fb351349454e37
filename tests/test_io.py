"""Plain-data conversion, the CSV writer and the run record."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from quadmpc.config import MPCSettings
from quadmpc.runtime.io import RunRecord, csv_value, from_dict, to_dict, to_jsonable, write_csv


@dataclass(frozen=True)
class _Inner:
    a: int = 1


@dataclass(frozen=True)
class _Outer:
    name: str = "x"
    inner: _Inner = field(default_factory=_Inner)


def test_csv_writer_union_of_columns_exact_floats_and_blanks(tmp_path: Path) -> None:
    rows = [{"a": 0.1, "b": np.float64(1 / 3), "error": ""},
            {"a": math.nan, "c": None, "b": 2, "error": "boom"}]
    p = write_csv(tmp_path / "r.csv", rows, last=("error",))
    text = p.read_text()
    assert "\r" not in text
    back = list(csv.DictReader(text.splitlines()))
    assert list(back[0]) == ["a", "b", "c", "error"]
    assert float(back[0]["b"]) == 1 / 3 and float(back[0]["a"]) == 0.1
    assert back[1]["a"] == "" and back[1]["c"] == "" and back[1]["error"] == "boom"
    assert csv_value(np.int64(3)) == 3 and csv_value(math.inf) == ""


def test_write_csv_with_fixed_columns_ignores_extras(tmp_path: Path) -> None:
    p = write_csv(tmp_path / "r.csv", [{"a": 1, "zzz": 2}], ["a", "b"])
    assert p.read_text().splitlines() == ["a,b", "1,"]


def test_name_based_dict_conversion() -> None:
    o = _Outer("y", _Inner(5))
    assert to_dict(o) == {"name": "y", "inner": {"a": 5}}
    assert from_dict(_Inner, {"a": 7}) == _Inner(7)
    assert from_dict(MPCSettings, {"horizon": 4, "mode": "paper"}) == MPCSettings(4, "paper")
    with pytest.raises(TypeError, match="no field"):
        from_dict(_Inner, {"b": 1})
    with pytest.raises(TypeError, match="dataclass"):
        to_dict(3)


def test_run_record_status_and_summary() -> None:
    ok = RunRecord("k", "hover", {"duration": 1.0}, exit_reason="completed",
                   metrics={"rmse": {"x": 0.5}}, seed=3)
    assert ok.ok and ok.rmse("x") == 0.5 and math.isnan(ok.rmse("y"))
    assert ok.status_text() == "ok"
    s = to_jsonable(ok.summary())
    assert s["seed"] == 3 and s["metrics"] == {"rmse": {"x": 0.5}} and "x" not in s
    bad = RunRecord("k", "hover", {}, error="ConfigError: nope")
    assert not bad.ok and bad.status_text() == "failed: ConfigError: nope"
    assert math.isnan(bad.rmse("x"))
    early = RunRecord("k", "hover", {}, exit_reason="diverged", metrics={"t_end": 1.5})
    assert early.status_text() == "stopped early: diverged at t=1.50 s"
