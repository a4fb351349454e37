"""The MPC step pinned to stored first moves.

``tests/data/mpc_first_moves.json`` holds the absolute inputs that the controllers returned
for a fixed sequence of states on the circle, helix and hover scenarios (decoupled and
coupled; paper and preview modes; terminal none/cost/set; heading frame on and off; the
offset-free wrapper with its observer). Any change to the step must reproduce them
to ``pins.MOVE_RTOL`` relative plus 1e-10 absolute [N, N·m].

Regenerate (only when a change is *meant* to alter results, and say so):
``python tests/test_mpc_pinned.py``.
"""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pins import MOVE_RTOL
from quadmpc.control.mpc import CoupledMPC, DecoupledMPC, OffsetFreeMPC
from quadmpc.experiments.scenario import load_scenario
from quadmpc.vehicles.model import NX, PSI

# one worker: the terminal sets (the costly part, about half of this file's time) are
# computed once per process
pytestmark = pytest.mark.xdist_group("mpc_pinned")

DATA = Path(__file__).parent / "data" / "mpc_first_moves.json"
SCENARIOS = ("circle", "helix", "hover")
TOL = 1e-10


def _configs() -> list[str]:
    out = []
    for cls in ("decoupled", "coupled"):
        for mode in ("paper", "preview"):
            for term in ("none", "cost", "set"):
                for hf in (True, False):
                    out.append(f"{cls}-{mode}-{term}-{'heading' if hf else 'body'}")
    out += ["offset_free-decoupled-preview", "offset_free-coupled-paper"]
    return out


def _states(name: str) -> list[tuple[float, list[float]]]:
    """Deterministic (t, x) pairs near the scenario's reference: small and large offsets,
    yaw near ±π (wrap and heading rotation), a fast state (constraints active)."""
    sc = load_scenario(name)
    rng = np.random.default_rng({"circle": 1, "helix": 2, "hover": 3}[name])
    out = []
    times = (0.0, 1.3, 4.7, 9.25, 12.0, 12.05)
    yaws = (0.0, 0.4, 2.9, -3.05, 1.2, 1.25)
    scales = (0.1, 0.3, 0.5, 0.2, 2.0, 2.0)
    for t, yaw, sc_ in zip(times, yaws, scales, strict=True):
        s = sc.reference.sample(t)
        x = np.zeros(NX)
        x[9:12] = np.asarray(s.position) + sc_ * rng.normal(size=3)
        x[6:9] = np.asarray(s.velocity) + sc_ * rng.normal(size=3)
        x[0:2] = 0.1 * sc_ * rng.normal(size=2)
        x[3:6] = 0.2 * sc_ * rng.normal(size=3)
        x[PSI] = yaw
        out.append((t, x.tolist()))
    return out


@cache
def _terminal_sets() -> tuple[dict[str, Any], Any]:
    """Terminal sets computed once (as the controllers would compute them)."""
    dec = DecoupledMPC(terminal="set", heading_frame=False)
    cpl = CoupledMPC(terminal="set", heading_frame=False)
    return ({n: m.terminal_set for n, m in dec.mpcs.items()}, cpl.mpc.terminal_set)


def _build(key: str, sc_name: str) -> Any:
    sc = load_scenario(sc_name)
    return _build_for(key, sc.params, sc.dt)


def _build_for(key: str, prm: Any, dt: float) -> Any:
    parts = key.split("-")
    if parts[0] == "offset_free":
        cls = DecoupledMPC if parts[1] == "decoupled" else CoupledMPC
        return OffsetFreeMPC(cls(prm, dt, 20, mode=parts[2]))
    cls_name, mode, term, hf = parts
    kw: dict[str, Any] = {"mode": mode, "terminal": term, "heading_frame": hf == "heading"}
    if cls_name == "decoupled":
        if term == "set":
            kw["terminal_sets"] = _terminal_sets()[0]
        return DecoupledMPC(prm, dt, 20, **kw)
    if term == "set":
        kw["terminal_set"] = _terminal_sets()[1]
    return CoupledMPC(prm, dt, 20, **kw)


@cache
def _built(key: str, params: Any, dt: float) -> Any:
    return _build_for(key, params, dt)


def _run(key: str, sc_name: str, fresh: bool = False) -> list[list[float]]:
    sc = load_scenario(sc_name)
    ctrl = _build(key, sc_name) if fresh else _built(key, sc.params, sc.dt)
    ref = sc.reference
    ctrl.reset()  # a reused controller must behave as a fresh one
    return [np.asarray(ctrl.step(t, np.array(x), ref), float).tolist()
            for t, x in _states(sc_name)]


def generate() -> dict[str, Any]:
    """The pinned numbers from the current code."""
    return {"tol": TOL, "states": {n: _states(n) for n in SCENARIOS},
            "moves": {f"{k}/{n}": _run(k, n, fresh=True) for k in _configs()
                      for n in SCENARIOS}}


@cache
def _stored() -> dict[str, Any]:
    return json.loads(DATA.read_text())


def test_states_are_the_stored_ones() -> None:
    st = _stored()["states"]
    for n in SCENARIOS:
        np.testing.assert_allclose(np.array([x for _, x in _states(n)]),
                                   np.array([x for _, x in st[n]]), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("key", _configs())
def test_first_moves_match_the_pinned_step(key: str) -> None:
    moves = _stored()["moves"]
    for n in SCENARIOS:
        got = np.array(_run(key, n))
        want = np.array(moves[f"{key}/{n}"])
        assert np.all(np.isfinite(got))
        err = float((np.abs(got - want) / (TOL + MOVE_RTOL * np.abs(want))).max())
        assert err <= 1.0, f"{key} on {n}: max |Δu| / (1e-10 + {MOVE_RTOL} |u|) = {err:.3g}"
        assert not math.isnan(err)


if __name__ == "__main__":  # regenerate the stored numbers
    DATA.write_text(json.dumps(generate(), indent=None, separators=(",", ":")) + "\n")
    print(f"wrote {DATA}")
