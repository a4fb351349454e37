"""The stability certificate (quadmpc.analysis.stability) and ``quadmpc stability``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quadmpc.analysis.assumptions import (
    LQRIngredients,
    check_assumption_223a,
    check_assumption_223b,
    controllability,
    lqr_ingredients,
)
from quadmpc.analysis.closed_loop import closed_loop_check
from quadmpc.analysis.region import feasible_states
from quadmpc.analysis.stability import certify, subsystem_boxes
from quadmpc.cli import main
from quadmpc.linear import subsystems
from quadmpc.sets import (
    backward_reachable_sets,
    chebyshev_ball,
    horizon_polytope,
    polygon_vertices,
    project_2d,
    slice_polytope,
    terminal_set,
    vertices,
)
from quadmpc.vehicles.params import QuadrotorParams


@pytest.fixture(scope="module")
def quick_certificate():
    return certify(quick=True, seed=3)


def _setup(name, N=20):
    sub = subsystems(None, 0.05)[name]
    A, B = sub.system.A, sub.system.B
    n = A.shape[0]
    X, U = subsystem_boxes(sub)
    ing = lqr_ingredients(A, B, np.eye(n), np.eye(1))
    Xf = terminal_set(A, B, ing.K, X, U).polyhedron
    return sub, A, B, X, U, ing, Xf, horizon_polytope(A, B, X, U, Xf, N)


# ------------------------------------------------------------------ ingredients


def test_controllability_rank_and_pbh():
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    c = controllability(A, np.array([[0.0], [1.0]]))
    assert c["rank"] == 2 and c["controllable"] and c["pbh_controllable"]
    # unstabilizable: unstable mode 1.2 not actuated
    c = controllability(np.diag([1.2, 0.5]), np.array([[0.0], [1.0]]))
    assert c["rank"] == 1 and not c["controllable"] and not c["stabilizable"]
    # uncontrollable but stabilizable: the stable mode is not actuated
    c = controllability(np.diag([1.2, 0.5]), np.array([[1.0], [0.0]]))
    assert not c["controllable"] and c["stabilizable"]


def test_lqr_ingredients_lyapunov_identity_and_unstabilizable_error():
    ing = lqr_ingredients(np.array([[1.0, 1.0], [0.0, 1.0]]), np.array([[0.5], [1.0]]),
                          np.eye(2), np.eye(1))
    assert ing.lyapunov_residual < 1e-10
    assert ing.spectral_radius < 1
    with pytest.raises(ValueError, match="stabilizable"):
        lqr_ingredients(np.diag([1.2, 0.5]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1))


def test_assumption_223a_detects_a_wrong_terminal_weight():
    _, _A, _B, _, U, ing, Xf, _ = _setup("yaw")
    Q, R = np.eye(2), np.eye(1)
    V = vertices(Xf)
    good = check_assumption_223a(ing, Q, R, Xf, U, np.zeros((0, 2)), V)
    assert good["passed"] and good["matrix_inequality_max_eig"] < 1e-8
    bad = LQRIngredients(ing.K, np.eye(2), ing.A_K, ing.spectral_radius, 0.0)  # P = I
    res = check_assumption_223a(bad, Q, R, Xf, U, np.zeros((0, 2)), V)
    assert not res["passed"] and res["matrix_inequality_max_eig"] > 0
    # 2.23(b) fails for a singular Q
    assert not check_assumption_223b(np.diag([1.0, 0.0]), ing.P, ing.K, R, V)["passed"]


def test_closed_loop_check_counts_failures():
    A, B = np.array([[0.5]]), np.array([[1.0]])
    Q, R = np.eye(1), np.eye(1)

    calls = []

    def solve(x):  # a "solver" whose cost grows every call: must be flagged
        calls.append(1)
        return True, float(len(calls)), 0.0

    res = closed_loop_check(A, B, Q, R, np.array([[1.0]]), solve, steps=3)
    assert not res["passed"] and res["cost_decrease_violations"] == 3
    res = closed_loop_check(A, B, Q, R, np.array([[1.0]]), lambda x: (False, 0.0, 0.0), 3)
    assert not res["passed"] and res["infeasible_steps"] == 1


# ------------------------------------------------------------------ certificate


def test_certify_quick_all_checks_computed_and_passing(quick_certificate):
    res = quick_certificate
    json.dumps(res, allow_nan=False)  # JSON-serializable
    assert res["all_passed"] is True
    assert res["full_model"]["discrete"]["rank"] == 12
    assert res["full_model"]["continuous"]["rank"] == 12
    assert set(res["subsystems"]) == {"x", "y", "z", "yaw"}
    for name, s in res["subsystems"].items():
        n = 4 if name in ("x", "y") else 2
        assert s["controllability"]["rank"] == n
        ts = s["terminal_set"]
        assert np.asarray(ts["A"]).shape == (ts["facets"], n)
        assert len(ts["b"]) == ts["facets"]
        assert ts["converged"] and ts["chebyshev_radius"] > 0
        for key in ("2.2", "2.3", "2.23a", "2.23b"):
            assert s["assumptions"][key]["passed"] is True, (name, key)
        assert s["assumptions"]["2.3"]["Xf_in_X_margin"] >= -1e-9
        assert s["assumptions"]["2.23b"]["lambda_min_Q"] == pytest.approx(1.0)
        cl = s["closed_loop"]
        assert cl["ran"] and cl["passed"] and cl["steps_checked"] > 0
    # yaw: every state of the Table I box reaches X_f within N = 20 steps (X_N = X)
    ra_yaw = res["subsystems"]["yaw"]["region_of_attraction"]
    assert ra_yaw["area"] == pytest.approx(ra_yaw["area_X"], rel=1e-9)
    ra = res["subsystems"]["x"]["region_of_attraction"]
    lo, hi = ra["fraction_ci95"]
    assert 0 < lo <= ra["fraction_of_bounding_box"] <= hi < 1


def test_certify_rejects_bad_settings():
    with pytest.raises(ValueError, match="horizon"):
        certify(horizon=0, quick=True)
    with pytest.raises(ValueError, match="constraints"):
        certify(constraints="nope", quick=True)
    with pytest.raises(ValueError, match="q_scale"):
        certify(q_scale=-1.0, quick=True)


def test_terminal_set_matches_the_mpc_contract():
    _, A, B, X, U, ing, _Xf, _ = _setup("z")
    res = terminal_set(A, B, ing.K, X, U)
    assert res.polyhedron.F.shape[1] == 2
    _c, r = chebyshev_ball(res.polyhedron)
    assert r == pytest.approx(1.0, rel=1e-6)  # limited by |vz| <= 1


# ------------------------------------------------------------------ X_N


def test_z_region_of_attraction_exact_and_consistent_with_lp_feasibility():
    _, A, B, X, U, _, Xf, H = _setup("z")
    ks = backward_reachable_sets(A, B, X, U, Xf, 20)
    xn = ks[-1]
    direct = project_2d(H, (0, 1))
    V = polygon_vertices(xn)
    assert np.all(direct.contains(V, tol=1e-7))
    assert np.all(xn.contains(polygon_vertices(direct), tol=1e-7))
    # vertices feasible (slightly shrunk toward the centre), slightly outside infeasible
    c, _ = chebyshev_ball(xn)
    assert np.all(feasible_states(H, 2, c + (V - c) * 0.999))
    assert not np.any(feasible_states(H, 2, c + (V - c) * 1.001))


def test_x_slice_is_exact():
    _, _, _, _, _, _, _, H = _setup("x")
    Hs, _ = slice_polytope(H, {0: 0.0, 1: 0.0})  # theta = q = 0
    sl = project_2d(Hs, (0, 1))
    V = polygon_vertices(sl)
    c, _ = chebyshev_ball(sl)
    full = lambda p: np.column_stack([np.zeros((len(p), 2)), p])  # noqa: E731
    assert np.all(feasible_states(H, 4, full(c + (V - c) * 0.999)))
    assert not np.any(feasible_states(H, 4, full(c + (V - c) * 1.001)))


# ------------------------------------------------------------------ MPC cross-checks


def _mpc(sub, X, U, Xf, N=20):
    from quadmpc.control.mpc import SubsystemMPC

    n = sub.system.n
    return SubsystemMPC(sub, N, np.eye(n), np.eye(1), X, U, terminal="set", terminal_set=Xf)


@pytest.mark.parametrize("name", ["x", "z"])
def test_mpc_recursively_feasible_from_sampled_xn_states(name):
    sub, A, B, X, U, _, Xf, H = _setup(name)
    mpc = _mpc(sub, X, U, Xf)
    rng = np.random.default_rng(7)
    n = A.shape[0]
    lo, hi = X.lower, X.upper
    cand = rng.uniform(lo, hi, size=(400, n))
    starts = cand[feasible_states(H, n, cand)][:6]
    assert len(starts) >= 4
    for x in starts:
        mpc.reset()
        for _ in range(25):
            sol = mpc.solve(x, np.zeros(n), np.zeros(1))
            assert sol.fallback == "none"
            assert sol.slack <= 1e-7
            assert np.all(Xf.contains(sol.x_plan[-1], tol=1e-6))
            x = A @ x + B @ np.atleast_1d(sol.command)
            assert np.all(X.contains(x, tol=1e-6))


def test_lp_feasibility_agrees_with_mpc_qp_feasibility():
    sub, _A, _B, X, U, _, Xf, H = _setup("x")
    mpc = _mpc(sub, X, U, Xf)
    rng = np.random.default_rng(11)
    cand = rng.uniform(X.lower, X.upper, size=(150, 4))
    robust_in = feasible_states(H, 4, cand, margin=1e-4)
    robust_out = ~feasible_states(H, 4, cand, margin=-1e-4)
    assert robust_in.sum() >= 10 and robust_out.sum() >= 10
    for x, inside, outside in zip(cand, robust_in, robust_out, strict=True):
        if not (inside or outside):
            continue
        mpc.reset()
        sol = mpc.solve(x, np.zeros(4), np.zeros(1))
        qp_feasible = sol.fallback == "none" and sol.slack <= 1e-7
        assert qp_feasible == bool(inside), x


# ------------------------------------------------------------------ CLI


def test_stages_are_reported_in_order():
    from quadmpc.analysis.stability import STAGES, certify_subsystem, subsystem_boxes

    sub = subsystems(QuadrotorParams(), 0.05)["yaw"]
    X, U = subsystem_boxes(sub)
    seen: list[str] = []
    certify_subsystem(sub, 3, np.eye(2), np.eye(1), X, U, quick=True, stage=seen.append)
    assert tuple(seen) == STAGES


def test_cli_writes_the_files(tmp_path, capsys):
    out = tmp_path / "stab"
    assert main(["stability", "--quick", "--out", str(out)]) == 0
    md = (out / "stability.md").read_text()
    assert md.startswith("# Stability certificate") and "| subsystem | rank |" in md
    assert "Scope:" in md and "## Subsystem z: states vz, z" in md
    title = json.loads((out / "stability_x.axes.json").read_text())["suptitle"]
    assert "N = 20" in title and "Q = 1·I" in title and "R = 1·I" in title
    for f in ("stability.json", "stability.md", "stability_x.png", "stability_y.png",
              "stability_z.png", "stability_yaw.png"):
        assert (out / f).stat().st_size > 0, f
    data = json.loads((out / "stability.json").read_text())
    assert data["all_passed"] is True
    assert data["subsystems"]["z"]["terminal_set"]["iterations"] >= 1
    md = (out / "stability.md").read_text()
    assert "2.23a" in md and "FAIL" not in md
    # refuses to overwrite without --force
    assert main(["stability", "--quick", "--out", str(out)]) == 2
    assert "already exists" in capsys.readouterr().err


def test_cli_config_keys_and_bad_values(tmp_path, capsys):
    cfg = tmp_path / "s.toml"
    cfg.write_text('dt = 0.05\n[controller]\nkind = "mpc"\n[controller.mpc]\nhorizon = 8\n'
                   'q_scale = 2.0\nconstraints = "rotor"\n')
    out = tmp_path / "o"
    assert main(["stability", "--quick", "--no-plot", "--config", str(cfg), "--progress", "on",
                 "--out", str(out)]) == 0
    err = capsys.readouterr().err  # the bar names each subsystem and stage as it runs
    for sub in ("x", "y", "z", "yaw"):
        assert f"stability {sub}: terminal set X_f" in err, sub
    assert "region of attraction X_N" in err and "20/20" in err
    st = json.loads((out / "stability.json").read_text())["settings"]
    assert (st["horizon"], st["q_scale"], st["constraints"]) == (8, 2.0, "rotor")
    cfg.write_text('[controller]\nkind = "mpc"\n[controller.mpc]\nhorizon = 0\n')
    assert main(["stability", "--config", str(cfg), "--out", str(tmp_path / "p")]) == 2
    assert "controller.mpc.horizon" in capsys.readouterr().err


def test_stability_config_is_read_by_the_same_settings_as_run(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text('dt = 0.05\n[controller]\nkind = "mpc"\n[controller.mpc]\nq_scale = 1e-9\n')
    for argv in (["stability", "--quick", "--no-plot"], ["run", "--no-plot"]):
        assert main([*argv, "--config", str(cfg), "--out", str(tmp_path / argv[0])]) == 2
