"""``solver.backend = "auto"``: which path each kind of problem runs on, the start of the reduced
path where Newton finds no periodic passive motion at the reference design, and the projected
Hessian against the projection of the full one."""

from __future__ import annotations

import importlib.util
import json
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from templatedesign.config.files import build
from templatedesign.config.schema import validate
from templatedesign.design.results import DesignSpec
from templatedesign.design.settings import Structure
from templatedesign.design.solve import DesignProblem
from templatedesign.solvers.backends import AutoBackend, make_backend, reduced_serves

ROOT = Path(__file__).resolve().parents[1]


def _swimmer_model():
    spec = importlib.util.spec_from_file_location("swimmer", ROOT / "examples" / "swimmer.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.swimmer()


# ------------------------------------------------------------------ the choice per kind
@pytest.mark.parametrize(
    "kw, reason",
    [
        ({}, ""),
        ({"knots": 40}, ""),
        ({"peak": "logsumexp"}, ""),
        ({"perturb": "all"}, "perturb = 'all'"),
        ({"perturb": "state"}, "perturb = 'state'"),
        ({"hessian": "limited-memory"}, "hessian = 'limited-memory'"),
        ({"underactuation_tol": 1.0}, "underactuation_tol = 1"),
        ({"ipopt": (("tol", 1e-3),)}, "solver.ipopt options given"),
    ],
)
def test_auto_chooses_by_structure(sdab, kw, reason):
    nlp = SimpleNamespace(structure=Structure(backend="auto", **kw), model=sdab)
    assert reduced_serves(nlp) == reason
    assert AutoBackend().choice(nlp) == ("reduced" if not reason else f"ipopt: {reason}")


def test_auto_chooses_ipopt_by_model():
    from templatedesign.models import resonator

    st = Structure(backend="auto")
    assert reduced_serves(SimpleNamespace(structure=st, model=resonator())) == (
        "no passive coordinates"
    )
    swimmer = _swimmer_model()
    assert len(swimmer.passive_indices) == 2
    assert reduced_serves(SimpleNamespace(structure=st, model=swimmer)) == ("2 passive coordinates")


def test_auto_accepts_what_reduced_refuses():
    # the combinations that backend = "reduced" refuses are IPOPT's under "auto"
    for kw in ({"perturb": "all"}, {"hessian": "limited-memory"}, {"underactuation_tol": 1.0}):
        assert Structure(backend="auto", **kw).backend == "auto"
    assert make_backend("auto").name == "auto"


# ------------------------------------------------------------------ what ran, in the JSON
def test_auto_single_point_runs_reduced_with_ipopts_optimum(sdab, sdab_problem, sdab_template):
    auto = DesignProblem(sdab, replace(sdab_problem.structure, backend="auto"))
    r = auto.solve(DesignSpec(template=sdab_template), verify=False)
    ipopt = DesignProblem(sdab, replace(sdab_problem.structure, backend="ipopt"))
    sdab_result = ipopt.solve(DesignSpec(template=sdab_template), verify=False)
    assert sdab_result.solver["backend"] == "ipopt"
    assert r.success
    assert r.solver["backend"] == "reduced" and r.solver["fallback"] == ""
    assert r.solver["backend_requested"] == "auto"
    assert r.solver["backend_choice"] == "reduced"
    # the same optimum as IPOPT on the full NLP (the reduced path relaxes its bounds as IPOPT)
    assert r.solver["objective"] == pytest.approx(sdab_result.solver["objective"], rel=1e-8)
    for k, v in sdab_result.params.items():
        scale = sdab.parameter(k).scale
        assert r.params[k] == pytest.approx(v, rel=1e-5, abs=1e-5 * scale), k


def test_cli_auto_names_what_ran(capsys):
    from templatedesign.cli import main

    for extra, ran, choice in (
        ([], "reduced", "reduced"),
        (["--set", "solver.perturb=all"], "ipopt", "ipopt: perturb = 'all'"),
        (["--hessian", "limited-memory"], "ipopt", "ipopt: hessian = 'limited-memory'"),
    ):
        code = main(
            ["optimize", "--preset", "sdab", "--backend", "auto", "--json", "--no-plots"] + extra
        )
        doc = json.loads(capsys.readouterr().out)
        assert code == 0 and doc["success"]
        s = doc["solver"]
        assert (s["backend"], s["backend_requested"], s["backend_choice"]) == (ran, "auto", choice)
        assert s["fallback"] == ""


def test_auto_multipoint_and_robust_run_ipopt(tmp_path):
    """Operating points and robust scenarios: one joint NLP, IPOPT, under "auto" (which
    "reduced" refuses)."""
    mp = {
        "preset": "sdab",
        "solver": {"backend": "auto"},
        "operating_points": [
            {"name": "hover"},
            {"name": "climb", "constraints.min_lift_mg": 200.0},
        ],
    }
    built = build(validate(mp))
    res = built.solve_points(verify=False)
    assert res.success and res.solver["backend"] == "ipopt"
    from templatedesign.sweep.worker import multipoint_row

    row = multipoint_row({"case_id": "c", "index": 0, "inputs": {}}, res, {})
    assert (row["backend"], row["fallback"]) == ("ipopt", "")  # as a single point's row names it
    for _name, _w, r in res.points:
        assert r.solver["backend"] == "ipopt" and r.solver["backend_requested"] == "auto"
    rob = {"preset": "sdab", "solver": {"backend": "auto"}, "robust": {"model.k_phi": [27.0, 33.0]}}
    res = build(validate(rob)).solve_points(verify=False)
    assert res.success
    assert all(r.solver["backend"] == "ipopt" for _n, _w, r in res.points)


# ------------------------------------------------------------------ the start at N = 40
@pytest.fixture(scope="module")
def sdab40():
    built = build(validate({"preset": "sdab", "template": {"knots": 40}}))
    problem = DesignProblem(built.model, replace(built.structure, backend="reduced"))
    return built, problem


def test_newton_finds_no_periodic_motion_at_the_reference_design_with_40_knots(sdab40):
    built, problem = sdab40
    prep = problem.prepare(built.spec)
    space = problem.backend.space(prep.nlp)
    space.start(prep.x0, prep.theta)
    x = prep.x0.copy()
    assert not space._newton(x) and space.failure == "unsolved"
    # the start that works: a design nearby at which the passive rows solve
    x = prep.x0.copy()
    space.start(x, prep.theta)
    assert space.passive_start(x, prep.lbx, prep.ubx)
    res, _ = space._ua(x, prep.theta)
    assert np.abs(res).max() <= space.newton_tol
    n_p = prep.nlp.n_p
    assert np.all(x[:n_p] >= prep.lbx[:n_p]) and np.all(x[:n_p] <= prep.ubx[:n_p])
    assert not np.allclose(x[:n_p], prep.x0[:n_p])  # the design moved


def test_40_knots_solve_on_the_reduced_path_without_fallback(sdab40):
    built, problem = sdab40
    r = problem.solve(built.spec, verify=False)
    assert r.success and r.solver["backend"] == "reduced" and r.solver["fallback"] == ""
    ipopt = DesignProblem(built.model, replace(built.structure, backend="ipopt"))
    a = ipopt.solve(built.spec, verify=False)
    assert r.solver["objective"] == pytest.approx(a.solver["objective"], rel=1e-8)
    prep = problem.prepare(built.spec)
    run = problem.backend.solve(prep, prep.x0)
    assert run.details["passive_start"] is True


# ------------------------------------------------------------------ the projected Hessian
def test_projected_hessian_equals_the_projection_of_the_full_one(sdab_problem, sdab_template):
    """Forward-over-reverse products along [I; Z] (H never formed) against today's
    [I; Z]' H [I; Z] with the full knotwise Hessian of the Lagrangian, at a few points."""
    from templatedesign.solvers.reduced import ReducedSpace

    start = sdab_problem.default_start(DesignSpec(template=sdab_template))
    nlp = start["nlp"]
    space = ReducedSpace(nlp)
    space.start(start["x0"], start["theta"])
    F = nlp.knotwise.projected_hessian(space.n_r)
    rng = np.random.default_rng(7)
    r0 = start["x0"][space.i_r]
    for i in range(3):
        assert space.point(r0 * (1 + 0.03 * i * np.sin(np.arange(space.n_r) + i)))
        lam = rng.normal(size=space.n_c) * 0.1
        H = space.hessian(lam)  # sets space.lam_ua, the adjoint multipliers of the passive rows
        lam_g = np.zeros(len(nlp.g_names))
        lam_g[space.rest], lam_g[space.ua] = lam[: space.rest.size], space.lam_ua
        V = np.zeros((nlp.n_x, space.n_r))
        V[space.i_r, np.arange(space.n_r)] = 1.0
        V[space.i_dy] = space._Z
        R = np.array(F(space.x, space.theta, 1.0, lam_g, V))
        np.testing.assert_allclose(R, H, rtol=1e-10, atol=1e-11 * np.abs(H).max())
        # and against a dense projection of the assembled Hessian, computed independently
        Hu = np.array(ca.DM(nlp.derivatives["hess_lag"](space.x, space.theta, 1.0, lam_g)))
        Hf = Hu + Hu.T - np.diag(np.diag(Hu))
        np.testing.assert_allclose(R, V.T @ Hf @ V, rtol=1e-10, atol=1e-11 * np.abs(H).max())
