"""Bad input never gets through: mutated scenario configs, overrides, CLI calls and output paths.

Property-based (hypothesis): every mutated config is either accepted or rejected with a
:class:`~quadmpc.errors.ConfigError` whose message names the field; no other exception ever
escapes, and the CLI never prints a traceback (exit status 0 or 2, one line on stderr).
"""

from __future__ import annotations

import copy
import io
import math
import re
import tomllib
from contextlib import redirect_stderr, redirect_stdout
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadmpc.cli import main
from quadmpc.errors import ConfigError
from quadmpc.experiments.factory import available_controllers
from quadmpc.experiments.scenario import Scenario, load_scenario
from quadmpc.runtime.outputs import GuardedOutputDir as OutputDir

BUILTIN = ("hover", "circle", "helix")


def _builtin(name: str) -> dict[str, Any]:
    text = resources.files("quadmpc").joinpath("scenarios", f"{name}.toml").read_text()
    return tomllib.loads(text)


KINDS = [k for k in ("lqr", "mpc", "pid") if k in available_controllers()]
BASES = {n: _builtin(n) for n in BUILTIN}
# a disturbed world, so that mutations also hit the [disturbance] and [mismatch] tables
BASES["hover_disturbed"] = {**copy.deepcopy(BASES["hover"]),
                            "disturbance": {"wind": [2.0, 1.0, 0.0], "gust_std": 0.3,
                                            "weak_motor": 2, "motor_effectiveness": 0.8,
                                            "noise_position": 0.01, "seed": 4},
                            "mismatch": {"mass_scale": 1.1, "inertia_scale": [1.0, 0.9, 1.1]}}
for _b in BASES.values():  # while a controller is missing from this installation
    if _b["controller"]["kind"] not in KINDS:
        _b["controller"]["kind"] = KINDS[0]


# ----------------------------------------------------------------------------- a tiny TOML writer
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(e) for e in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f'"{k}" = {_toml_value(e)}' for k, e in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")


def to_toml(d: dict[str, Any], prefix: str = "") -> str:
    """Serialize nested dicts of TOML-representable values (None is dropped: TOML has none)."""
    lines = []
    tables = []
    for k, v in d.items():
        if v is None:
            continue
        if isinstance(v, dict) and v and all(not isinstance(e, dict) or e for e in v.values()):
            tables.append((k, v))
        else:
            lines.append(f'"{k}" = {_toml_value(v)}')
    out = "\n".join(lines) + "\n"
    for k, v in tables:
        name = f'{prefix}."{k}"' if prefix else f'"{k}"'
        out += f"\n[{name}]\n" + to_toml(v, name)
    return out


def test_toml_writer_round_trips() -> None:
    for base in BASES.values():
        assert tomllib.loads(to_toml(base)) == base


# ----------------------------------------------------------------------------- mutations
BAD_VALUES: list[Any] = [
    math.nan, math.inf, -math.inf, 0, 0.0, -1, -1.0, -1e-9, 1e-300, 1e300, 1e9, 2**62,
    "x", "", "nan", True, False, [], [1.0], [math.nan, 0.0, 0.0], [1.0, 2.0, 3.0, 4.0],
    ["a", "b", "c"], {}, {"k": 1.0}, None, 3, 0.5,
]


def _paths(d: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every key path (tables and leaves) in ``d``."""
    out = []
    for k, v in d.items():
        out.append((*prefix, k))
        if isinstance(v, dict):
            out.extend(_paths(v, (*prefix, k)))
    return out


def _tables(d: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = [prefix]
    for k, v in d.items():
        if isinstance(v, dict):
            out.extend(_tables(v, (*prefix, k)))
    return out


def _node(d: dict[str, Any], path: tuple[str, ...]) -> dict[str, Any]:
    for p in path:
        d = d[p]
    return d


@st.composite
def mutated_config(draw: st.DrawFn) -> tuple[dict[str, Any], list[tuple[str, ...]]]:
    """A built-in scenario with 1–3 mutations; returns (config, mutated key paths)."""
    base = copy.deepcopy(BASES[draw(st.sampled_from(sorted(BASES)))])
    if KINDS:
        base["controller"]["kind"] = draw(st.sampled_from(KINDS))
    touched: list[tuple[str, ...]] = []
    for _ in range(draw(st.integers(1, 3))):
        action = draw(st.sampled_from(["value", "value", "value", "element", "unknown",
                                       "delete"]))
        if action == "unknown":
            table = draw(st.sampled_from(_tables(base)))
            key = draw(st.sampled_from(["bogus", "mass", "Horizon", "x0", "q", "typo_key"]))
            _node(base, table)[key] = draw(st.sampled_from([*BAD_VALUES[:6], 1.0, "a"]))
            touched.append((*table, key))
            continue
        paths = _paths(base)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _node(base, path[:-1])
        if action == "delete":
            del parent[path[-1]]
        elif action == "element" and isinstance(parent[path[-1]], list) and parent[path[-1]]:
            lst = parent[path[-1]]
            i = draw(st.integers(0, len(lst) - 1))
            lst[i] = copy.deepcopy(draw(st.sampled_from(BAD_VALUES)))
        else:
            # a copy: a later mutation may write into it (a shared {"k": 1.0} would grow
            # across examples)
            parent[path[-1]] = copy.deepcopy(draw(st.sampled_from(BAD_VALUES)))
        touched.append(path)
    return base, touched


def _names(path: tuple[str, ...]) -> list[str]:
    """Ways a message may name ``path``: its dotted path or any dotted suffix of it."""
    return [".".join(path[i:]) for i in range(len(path))]


def _all_keys(d: Any, prefix: tuple[str, ...] = ()) -> set[str]:
    out: set[str] = set()
    if isinstance(d, dict):
        for k, v in d.items():
            out.add(str(k))
            out |= _all_keys(v, (*prefix, k))
    return out


def _check_rejection(exc: ConfigError, cfg: dict[str, Any],
                     touched: list[tuple[str, ...]]) -> None:
    msg = str(exc)
    assert msg and "\n" not in msg.strip(), f"message should be one line: {msg!r}"
    named_mutation = any(n in msg for p in touched for n in _names(p))
    # a deletion (or a changed `kind`) can make *another* key invalid (e.g. `radius` for a
    # hover reference): then the message must name that key, which is present in the config
    named_other = any(re.search(rf"\b{re.escape(k)}\b", msg) for k in _all_keys(cfg))
    assert named_mutation or named_other, f"message names no field: {msg!r} ({touched})"


def validate(cfg: dict[str, Any]) -> Scenario:
    """The full validation a run goes through: the scenario and its controller."""
    sc = Scenario.from_dict(cfg)
    sc.build_controller()
    return sc


# ----------------------------------------------------------------------------- properties
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_config())
def test_mutated_configs_are_accepted_or_rejected_by_name(
        case: tuple[dict[str, Any], list[tuple[str, ...]]]) -> None:
    cfg, touched = case
    snapshot = copy.deepcopy(cfg)
    try:
        validate(cfg)
    except ConfigError as exc:
        _check_rejection(exc, snapshot, touched)


@st.composite
def override_case(draw: st.DrawFn) -> tuple[str, dict[str, Any]]:
    name = draw(st.sampled_from(BUILTIN))
    keys = ["duration", "dt", "substeps", "params.m", "params.Ix", "params.omega_max",
            "initial.attitude_deg", "initial.position", "reference.kind", "reference.radius",
            "reference.position", "plant.model", "plant.motor_tau", "controller.kind",
            "horizon", "mode", "q_scale", "r_scale", "terminal", "coupled",
            "controller.lqr.structure", "controller.lqr.q_scale", "controller.mpc.horizon",
            "params", "params.m.x", "nonexistent.table.key", "initial.position.0"]
    ov = {}
    for _ in range(draw(st.integers(1, 3))):
        ov[draw(st.sampled_from(keys))] = draw(st.sampled_from(BAD_VALUES))
    return name, ov


@settings(max_examples=300, deadline=None)
@given(override_case())
def test_overrides_never_escape_as_other_errors(case: tuple[str, dict[str, Any]]) -> None:
    name, ov = case
    try:
        sc = load_scenario(name, ov)
        sc.build_controller()
    except ConfigError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg.strip()
        keys = {k.split(".")[-1] for k in ov} | {k for k in ov} | _all_keys(BASES[name])
        assert any(k in msg for k in keys) or "mpc" in msg, msg


def _cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse
            rc = int(exc.code or 0)
    return rc, out.getvalue(), err.getvalue()


def _check_cli(rc: int, err: str) -> None:
    assert "Traceback" not in err
    assert rc in (0, 2), f"exit {rc}: {err}"
    if rc == 2:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert lines, "a rejection must say why"
        assert "internal error" not in err


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(mutated_config())
def test_cli_on_mutated_config_files(tmp_path: Path,
                                     case: tuple[dict[str, Any], list[tuple[str, ...]]]) -> None:
    cfg, _ = case
    cfg_file = tmp_path / "scenario.toml"
    try:
        cfg_file.write_text(to_toml(cfg))
    except TypeError:
        return
    out = tmp_path / "out"
    rc, _, err = _cli(["run", "--config", str(cfg_file), "--out", str(out), "--force",
                       "--no-plot", "--duration", "0.1"])
    _check_cli(rc, err)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.binary(max_size=300), st.integers(0, 2000))
def test_cli_on_garbage_and_truncated_files(tmp_path: Path, blob: bytes, cut: int) -> None:
    f = tmp_path / "bad.toml"
    text = to_toml(BASES["hover"]).encode()
    f.write_bytes(text[:cut] + blob if blob else text[:cut])
    rc, _, err = _cli(["run", "--config", str(f), "--out", str(tmp_path / "o"), "--force",
                       "--no-plot", "--duration", "0.1"])
    _check_cli(rc, err)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.sampled_from(["run", "hover", "circle", "--config", "--out", "--set",
                                 "--horizon", "-1", "0", "nan", "x=1", "duration=nan",
                                 "params.m=-1", "=", "--controller", "pid", "lqr", "mpc",
                                 "--duration", "1e9", "--mode", "bogus", "--force",
                                 "--offset-free", "--coupled", "--terminal", "set", "a.toml",
                                 "dt=2", "--no-plot"]), max_size=8))
def test_cli_on_random_argument_lists(tmp_path: Path, argv: list[str]) -> None:
    # never let a random list run a long simulation: force a short run into tmp_path
    argv = [a if a != "--out" else "--out" for a in argv]
    full = [*argv, "--out", str(tmp_path / "o"), "--duration", "0.1", "--no-plot", "--force"]
    if not argv or argv[0] != "run":
        full = ["run", *full]
    rc, _, err = _cli(full)
    _check_cli(rc, err)


# ----------------------------------------------------------------------------- targeted values
@pytest.mark.parametrize(("path", "value", "field"), [
    (("params", "m"), 0.0, "params.m"),
    (("params", "m"), -1.0, "params.m"),
    (("params", "Ix"), math.nan, "params.Ix"),
    (("params", "omega_max"), math.inf, "params.omega_max"),
    (("duration",), -5.0, "duration"),
    (("dt",), 0.0, "dt"),
    (("substeps",), 0, "substeps"),
    (("substeps",), 2.5, "substeps"),
    (("initial", "attitude_deg"), [0.0, 90.0, 0.0], "initial.attitude_deg"),
    (("initial", "position"), [0.0, 0.0], "initial.position"),
    (("initial", "position"), [0.0, "a", 0.0], "initial.position[1]"),
    (("reference", "kind"), "spiral", "reference.kind"),
    (("reference", "unknown"), 1.0, "reference.unknown"),
    (("plant", "model"), "quantum", "plant.model"),
    (("plant", "motor_tau"), -0.1, "plant.motor_tau"),
    (("controller", "kind"), "fuzzy", "controller"),
    (("params", "omega_max"), 150.0, "params.omega_max"),  # below the hover rotor speed
    (("controller", "mpc", "horizon"), 0, "controller.mpc.horizon"),  # N < 1
    (("controller", "mpc", "horizon"), 2.5, "controller.mpc.horizon"),
    (("controller", "mpc", "q_scale"), -1.0, "controller.mpc.q_scale"),  # Q not PSD
    (("controller", "mpc", "r_scale"), 0.0, "controller.mpc.r_scale"),  # R not PD
    (("controller", "mpc", "mode"), "future", "controller.mpc.mode"),
    (("reference", "position"), [0.0, 0.0, -10.0], "reference"),  # outside the box
    (("reference", "yaw_deg"), 120.0, "reference"),  # yaw outside ±45°
    (("disturbance", "wind"), [1.0, math.inf, 0.0], "disturbance.wind[1]"),
    (("disturbance", "weak_motor"), 7, "disturbance.weak_motor"),
    (("disturbance", "motor_effectiveness"), 1.5, "disturbance.motor_effectiveness"),
    (("mismatch", "mass_scale"), 0.0, "mismatch.mass_scale"),
    (("mismatch", "typo"), 1.0, "mismatch.typo"),
])
def test_targeted_bad_values_name_their_field(path: tuple[str, ...], value: Any,
                                              field: str) -> None:
    cfg = copy.deepcopy(BASES["hover"])
    if path[0] == "controller" and len(path) > 2:
        if path[1] not in KINDS:
            pytest.skip(f"no {path[1]} controller in this installation")
        cfg["controller"]["kind"] = path[1]
    if path[0] == "reference" and "mpc" not in KINDS:
        pytest.skip("the box check applies to the MPC")
    if path[0] == "reference":
        cfg["controller"]["kind"] = "mpc"
    node = cfg
    for p in path[:-1]:
        node = node.setdefault(p, {})
    node[path[-1]] = value
    with pytest.raises(ConfigError, match=re.escape(field)):
        validate(cfg)


def test_builtin_scenarios_validate() -> None:
    for name in BASES:
        validate(copy.deepcopy(BASES[name]))


def test_helix_running_out_of_the_box_is_rejected_for_the_mpc() -> None:
    if "mpc" not in KINDS:
        pytest.skip("no MPC")
    # the helix climbs 0.1 m/s: after 50 s it leaves the ±5 m position box
    with pytest.raises(ConfigError, match=r"reference leaves .* t = 50\.05 s"):
        load_scenario("helix", {"duration": 80.0, "controller.kind": "mpc"})
    load_scenario("helix", {"duration": 80.0, "controller.kind": "lqr"})  # no state box


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"Q": -1.0}, "Q must be positive semidefinite"),
    ({"Q": {"x": np.diag([1.0, 1.0, -1.0, 1.0]), "y": 1.0, "z": 1.0, "yaw": 1.0}},
     "Q must be positive semidefinite"),
    ({"Q": {"x": np.triu(np.ones((4, 4))), "y": 1.0, "z": 1.0, "yaw": 1.0}},
     "Q must be symmetric"),
    ({"R": 0.0}, "R must be positive definite"),
    ({"R": -2.0}, "R must be positive definite"),
    ({"horizon": 0}, "horizon"),
    ({"state_box": "empty"}, "empty box"),
    ({"state_box": "no_hover"}, "state_box"),
])
def test_mpc_construction_validates_weights_and_sets(kwargs: dict[str, Any], field: str) -> None:
    """The Python API checks the same things as the config (Q, R, N, constraint sets)."""
    if "mpc" not in KINDS:
        pytest.skip("no MPC")
    from quadmpc import Box, QuadrotorParams
    from quadmpc.control.mpc import DecoupledMPC

    with pytest.raises(ValueError, match=field):
        if kwargs.get("state_box") == "empty":
            kwargs = {"state_box": Box(np.ones(12), -np.ones(12))}
        elif kwargs.get("state_box") == "no_hover":
            kwargs = {"state_box": Box(np.full(12, 0.1), np.ones(12))}
        DecoupledMPC(QuadrotorParams(), 0.05, **kwargs)


# ----------------------------------------------------------------------------- output paths
@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.sampled_from(["..", ".", "a", "b", "", "/", "..a", "metrics.json",
                                 "/tmp", "~"]), min_size=1, max_size=6))
def test_output_paths_stay_inside_out(tmp_path: Path, parts: list[str]) -> None:
    root = tmp_path / "out"
    od = OutputDir(root, force=True)
    name = "/".join(parts)
    try:
        p = od.file(name)
    except ConfigError as exc:
        assert any(w in str(exc) for w in ("escapes", "exists", "relative", "itself",
                                           "is a folder", "non-empty")), str(exc)
        return
    resolved_root = root.resolve()
    assert resolved_root in p.parents


def test_output_dir_refuses_symlink_escape_and_overwrite(tmp_path: Path) -> None:
    outside = tmp_path / "outside"
    outside.mkdir()
    root = tmp_path / "out"
    od = OutputDir(root)
    (od.root / "link").symlink_to(outside, target_is_directory=True)
    with pytest.raises(ConfigError, match="escapes"):
        od.file("link/x.json")
    with pytest.raises(ConfigError, match=r"without '\.\.'"):
        od.file("../outside/x.json")
    with pytest.raises(ConfigError, match="must be relative"):
        od.file(str(outside / "x.json"))
    f = od.file("metrics.json")
    f.write_text("{}")
    with pytest.raises(ConfigError, match="--force"):
        od.file("metrics.json")
    assert OutputDir(root, force=True).file("metrics.json") == f
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ConfigError, match="exists and is not a folder"):
        OutputDir(tmp_path / "afile")


def test_cli_run_refuses_overwrite_without_force(tmp_path: Path) -> None:
    kind = "lqr"
    out = tmp_path / "o"
    argv = ["run", "hover", "--controller", kind, "--duration", "0.2", "--no-plot",
            "--out", str(out)]
    rc, _, err = _cli(argv)
    assert rc == 0, err
    before = {p: p.read_bytes() for p in out.iterdir()}
    rc, _, err = _cli(argv)
    assert rc == 2 and "--force" in err and "Traceback" not in err
    assert {p: p.read_bytes() for p in out.iterdir()} == before  # nothing touched
    rc, _, err = _cli([*argv, "--force"])
    assert rc == 0, err
    # nothing was written next to the output folder
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


# ------------------------------------------------------------------ typed settings round trip
_VALUE = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                   st.lists(st.floats(-10, 10), max_size=4))


def _settings_classes() -> dict[str, Any]:
    from quadmpc.config import (
        LQRSettings,
        MonteCarloSettings,
        MPCSettings,
        PlantSettings,
        VehicleSettings,
    )

    return {"mpc": MPCSettings, "lqr": LQRSettings, "plant": PlantSettings,
            "params": VehicleSettings, "montecarlo": MonteCarloSettings}


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(["mpc", "lqr", "plant", "params", "montecarlo"]),
       st.dictionaries(st.sampled_from(["horizon", "mode", "q_scale", "r_scale", "runs",
                                        "model", "motor_tau", "m", "preset", "seed",
                                        "offset_free", "observer_state_std", "structure",
                                        "settle_time", "duration", "controllers", "bogus"]),
                       _VALUE,
                       max_size=4))
def test_settings_accept_round_trip_or_reject_by_field(which: str,
                                                       table: dict[str, Any]) -> None:
    from quadmpc.config import FieldError

    cls = _settings_classes()[which]
    try:
        s = cls.from_dict(table, which)
    except FieldError as exc:
        assert exc.field.startswith(which) and exc.field in str(exc)
        return
    assert cls.from_dict(s.to_dict(), which) == s
