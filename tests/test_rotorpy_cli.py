"""``quadmpc run --plant rotorpy`` and ``quadmpc rotorpy-study``, end to end."""

from __future__ import annotations

import csv
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rotorpy")

from patience import patience
from quadmpc import vehicles
from quadmpc.cli import main
from quadmpc.experiments.rotorpy_study import scenario_vehicle
from quadmpc.experiments.scenario import load_scenario
from quadmpc.integrations.rotorpy import rotorpy_vehicle

ROOT = Path(__file__).resolve().parents[1]


def _header(path: Path) -> list[str]:
    with path.open() as fh:
        return next(csv.reader(fh))


def test_run_in_rotorpy_with_the_se3_baseline(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rp"
    args = ["run", "circle", "--vehicle", "crazyflie2", "--controller", "mpc",
            "--duration", "2", "--no-plot"]
    assert main([*args, "--plant", "rotorpy", "--baseline", "se3", "--out", str(out)]) == 0
    assert "SE3 baseline" in capsys.readouterr().out
    m = json.loads((out / "metrics.json").read_text())
    assert m["exit_reason"] == "completed" and m["plant"]["plant"] == "rotorpy"
    assert m["plant"]["vehicle"] == "crazyflie2" and m["plant"]["wind_ned"] is None
    assert m["baseline"]["controller"] == "se3"
    assert m["baseline"]["rmse"]["xyz"] > 0 and "rmse_steady" in m["baseline"]
    assert m["settings"]["params"]["preset"] == "crazyflie2"
    # the same files and trajectory columns as the package's own plant
    native = tmp_path / "native"
    assert main([*args, "--out", str(native)]) == 0
    assert {p.name for p in out.iterdir()} == {p.name for p in native.iterdir()}
    assert _header(out / "trajectory.csv") == _header(native / "trajectory.csv")
    res = json.loads((out / "result.json").read_text())
    assert res["metadata"]["vehicle"] == "crazyflie2"


def test_wind_reaches_both_flights(tmp_path: Path) -> None:
    base = ["run", "hover", "--vehicle", "hummingbird", "--controller", "lqr", "--duration",
            "1", "--plant", "rotorpy", "--baseline", "se3", "--no-plot"]
    assert main([*base, "--out", str(tmp_path / "calm")]) == 0
    assert main([*base, "--wind", "2", "--out", str(tmp_path / "wind")]) == 0
    calm = json.loads((tmp_path / "calm" / "metrics.json").read_text())
    wind = json.loads((tmp_path / "wind" / "metrics.json").read_text())
    assert wind["plant"]["wind_ned"] == [2.0, 0.0, 0.0]
    assert wind["rmse"]["x"] > 2 * calm["rmse"]["x"]
    assert wind["baseline"]["rmse"]["x"] > 2 * calm["baseline"]["rmse"]["x"]


@pytest.mark.parametrize(("extra", "message"), [
    (["--wind", "1"], "need --plant rotorpy"),
    (["--baseline", "se3"], "need --plant rotorpy"),
    (["--plant", "rotorpy", "--wind", "nan"], "--wind must be"),
    (["--plant", "rotorpy", "--set", "disturbance.wind=[1, 0, 0]"], "[disturbance]"),
])
def test_bad_flag_combinations_are_one_line_errors(tmp_path: Path, extra: list[str],
                                                   message: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "hover", "--out", str(tmp_path / "x"), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("argv", [["run", "circle", "--plant", "rotorpy"],
                                  ["rotorpy-study", "--quick"]], ids=["run", "study"])
def test_without_rotorpy_the_commands_name_the_extra(tmp_path: Path, argv: list[str]) -> None:
    code = ("import sys; sys.modules['rotorpy'] = None\n"
            "from quadmpc.cli import main\n"
            f"sys.exit(main({[*argv, '--out', str(tmp_path / 'o')]!r}))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"PYTHONPATH": str(ROOT / "src"), "PATH": ""}, timeout=patience(120))
    assert proc.returncode == 2, proc.stderr
    assert 'pip install "quadmpc[rotorpy]"' in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "o").exists()


def test_rotorpy_study_quick(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "study"
    assert main(["rotorpy-study", "--quick", "--controllers", "mpc_offset_free", "se3",
                 "--out", str(out), "--progress", "off"]) == 0
    printed = capsys.readouterr().out
    assert "| crazyflie2 | circle | calm |" in printed and "study.html" in printed
    data = json.loads((out / "rotorpy_study.json").read_text())
    assert len(data["runs"]) == 8 and data["config"]["duration_s"] == 2.0
    assert data["config"]["cases"].keys() == {"circle", "step"}
    assert all(r.get("exit_reason") == "completed" for r in data["runs"])
    page = (out / "study.html").read_text()
    assert page.count("<tr>") == 1 + 4 and "data:image/png;base64," in page
    assert "Cases lost to SE3" in page
    # a second run refuses to overwrite before flying anything
    assert main(["rotorpy-study", "--quick", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["rotorpy-study", "--out", str(out), "--duration", "-1"]) == 2


def test_scenario_vehicle_flies_rotorpy_own_preset_else_the_scenario_params() -> None:
    sc = load_scenario("hover", {"duration": 1.0})
    name, qp = scenario_vehicle(sc)
    assert name == "bresciani" and qp["mass"] == 1.0 and qp["k_h"] == 0.0
    hb = dataclasses.replace(sc, params=vehicles.get("hummingbird"))
    name, qp = scenario_vehicle(hb)
    assert name == "hummingbird"
    assert qp["k_h"] == rotorpy_vehicle("hummingbird")["k_h"] > 0  # RotorPy's full aero
    np.testing.assert_allclose(qp["c_Dx"], 0.5e-2)
    with pytest.raises(ValueError, match="gravity"):
        scenario_vehicle(dataclasses.replace(sc, params=sc.params.with_(g=9.8)))
