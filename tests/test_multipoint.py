"""One hardware design for several operating points (templatedesign.design.multipoint).

Known answers: a single point gives exactly the plain optimum; a second point whose constraints
the first point's optimum already meets, with a negligible weight, leaves the hardware at the
first point's own optimum. The SDAB hover + climb case of the issue: one hardware, both lift
floors met, both points verified, each at its own frequency.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import HANG_GUARD_S

from templatedesign import ConfigError
from templatedesign.config.files import build, load_config
from templatedesign.config.schema import validate
from templatedesign.design.multipoint import MultiPointProblem, OperatingPoint

HOVER_CLIMB = """
preset = "sdab"
[[operating_points]]
name = "hover"
"constraints.min_lift_mg" = 180
[[operating_points]]
name = "climb"
"template.stroke_pp_deg" = 110
"constraints.min_lift_mg" = 240
"""


@pytest.fixture(scope="module")
def sdab():
    # IPOPT on the single point too: the one-point multi-point NLP (IPOPT) must equal it step
    # by step (under the default "auto" the single point would run on the reduced path)
    built = build(validate({"preset": "sdab", "solver": {"backend": "ipopt"}}))
    problem = built.problem()
    single = built.solve(problem, evaluate_initial=False)
    return built, problem, single


def test_one_point_is_the_plain_optimum(sdab):
    built, problem, single = sdab
    res = MultiPointProblem(problem).solve(
        [OperatingPoint("only", built.spec)], evaluate_initial=False
    )
    r = res.point("only")
    assert res.success and r.verification.ok
    for name, v in single.params.items():
        np.testing.assert_allclose(r.params[name], v, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(res.solver["objective"], single.solver["objective"], rtol=1e-8)
    assert res.solver["iterations"] == single.solver["iterations"]
    assert set(res.params) == set(single.params) - {"delta"}  # delta is operational


def test_a_dominated_point_leaves_the_hardware_at_the_other_points_optimum(sdab):
    built, problem, single = sdab
    from dataclasses import replace

    easy = replace(built.spec, data={**built.spec.data, "min_lift_mg": 150.0})
    res = MultiPointProblem(problem).solve(
        [OperatingPoint("main", built.spec), OperatingPoint("easy", easy, weight=1e-9)],
        evaluate_initial=False,
    )
    assert res.success
    for name, v in res.params.items():
        np.testing.assert_allclose(v, single.params[name], rtol=1e-5, atol=1e-9)
    assert res.point("easy").metrics["mean_lift_mg"] >= 150.0 * (1 - 1e-6)


def test_hover_and_climb_share_one_hardware(tmp_path):
    f = tmp_path / "envelope.toml"
    f.write_text(HOVER_CLIMB)
    built = build(validate(load_config(f)))
    res = built.solve_points()
    assert res.ok, res.message
    hover, climb = res.point("hover"), res.point("climb")
    assert hover.metrics["mean_lift_mg"] >= 180 * (1 - 1e-6)
    assert climb.metrics["mean_lift_mg"] >= 240 * (1 - 1e-6)
    np.testing.assert_allclose(climb.metrics["stroke_amplitude_deg"], 55.0, rtol=1e-3)
    for name, v in res.params.items():  # one hardware
        assert hover.params[name] == climb.params[name] == v
    assert hover.params["delta"] != climb.params["delta"]  # each point its own frequency
    assert hover.verification.ok and climb.verification.ok
    doc = res.to_dict()
    assert [p["name"] for p in doc["operating_points"]] == ["hover", "climb"]
    assert set(doc["operating_points"][0]) >= {
        "name",
        "params_operational",
        "metrics",
        "active_constraints",
        "verification",
    }
    assert set(doc["operating_points"][1]["params_operational"]) == {"delta"}


@pytest.mark.parametrize(
    ("points", "expect"),
    [
        ([], "operating_points is empty"),
        ([{"name": "a"}, {"name": "a"}], "used by two operating points"),
        (
            [{"name": "a", "solver.hessian": "limited-memory"}],
            "cannot differ between operating points",
        ),
        ([{"name": "a", "constraints.min_lift": 3}], "unknown key"),
        ([{"name": "a", "weight": -1}], "need a number >= 0"),
        ([{"weight": 1}], "needs a name"),
    ],
)
def test_bad_operating_points_are_named(points, expect):
    with pytest.raises(ConfigError, match=expect) as err:
        build(validate({"preset": "sdab", "operating_points": points}))
    if points and "name" in points[0]:
        assert "operating_points.a" in str(err.value)


def test_cli_json_of_operating_points(tmp_path):
    f = tmp_path / "envelope.toml"
    f.write_text(HOVER_CLIMB)
    out = subprocess.run(
        [sys.executable, "-m", "templatedesign.cli", "optimize", "--config", str(f), "--json",
         "--no-plots"],
        capture_output=True,
        text=True,
        timeout=HANG_GUARD_S,
        cwd=Path(__file__).resolve().parents[1],
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert "delta" not in doc["params"] and "Aw" in doc["params"]
    assert all(p["verification"]["ok"] for p in doc["operating_points"])


# ------------------------------------------------------------------ robust design
def test_robust_k_phi_scenarios_each_verified_and_meeting_the_floor(tmp_path):
    f = tmp_path / "robust.toml"
    f.write_text('preset = "sdab"\n[robust]\n"model.k_phi" = [27.0, 33.0]\nobjective = "mean"\n')
    built = build(validate(load_config(f)))
    res = built.solve_points(evaluate_initial=False)
    assert res.ok, res.message
    assert res.solver["scenarios"] == 3
    nominal = res.point("nominal")
    lifts = [nominal.metrics["mean_lift_mg"]] + [
        r.metrics["mean_lift_mg"] for _v, pr in res.scenarios for _n, r in pr
    ]
    assert len(lifts) == 3 and min(lifts) >= 180.0 * (1 - 1e-6)
    assert [v for v, _pr in res.scenarios] == [{"model.k_phi": 27.0}, {"model.k_phi": 33.0}]
    # one hardware for all scenarios, each its own drive frequency
    freqs = {round(r.metrics["frequency_hz"], 6) for _v, pr in res.scenarios for _n, r in pr}
    assert len(freqs) == 2
    doc = res.to_dict()
    assert [s["values"] for s in doc["scenarios"]] == [{"model.k_phi": 27.0}, {"model.k_phi": 33.0}]
    assert all(p["verification"]["ok"] for s in doc["scenarios"] for p in s["points"])


def test_a_scenario_equal_to_the_nominal_model_changes_nothing(sdab):
    built, problem, single = sdab
    from templatedesign.design.multipoint import Scenario

    same = Scenario({"model.k_phi": 30.0}, constants={"k_phi": 30.0})
    res = MultiPointProblem(problem).solve(
        [OperatingPoint("p", built.spec)],
        scenarios=[same],
        objective="mean",
        evaluate_initial=False,
    )
    for name, v in res.params.items():
        np.testing.assert_allclose(v, single.params[name], rtol=1e-6, atol=1e-10)
    np.testing.assert_allclose(res.solver["objective"], single.solver["objective"], rtol=1e-7)


@pytest.mark.parametrize("worst", [False, True])
def test_composed_derivatives_equal_automatic_differentiation(sdab, worst):
    """The scattered single-point derivatives against CasADi's AD of the composed NLP."""
    import casadi as ca

    built, problem, _ = sdab
    mp = MultiPointProblem(problem)
    prep = problem.prepare(built.spec)
    nlp = prep.nlp
    idx, n_X = mp._layout(nlp, 4)
    n_X += int(worst)
    mp._functions([nlp] * 4, idx, n_X, [0.7, 0.3, 0.7, 0.3], [0, 0, 1, 1], worst)
    nlp_mp, fns = mp.composed
    X, TH, f, g = nlp_mp["x"], nlp_mp["p"], nlp_mp["f"], nlp_mp["g"]
    lam, sig = ca.MX.sym("l", g.numel()), ca.MX.sym("s")
    ref = {
        "grad": ca.Function("rf", [X, TH], [ca.gradient(f, X)]),
        "jac": ca.Function("rg", [X, TH], [ca.jacobian(g, X)]),
        "hess": ca.Function(
            "rh", [X, TH, sig, lam], [ca.triu(ca.hessian(sig * f + ca.dot(lam, g), X)[0])]
        ),
    }
    rng = np.random.default_rng(3)
    th = np.concatenate([prep.theta] * 4)
    x = rng.uniform(0.5, 1.5, n_X)
    lv, s = rng.normal(size=g.numel()), 0.8
    dense = lambda v: np.array(ca.densify(v))  # noqa: E731
    np.testing.assert_allclose(
        dense(fns["grad_f"](x, th)[1]), dense(ref["grad"](x, th)), atol=1e-10
    )
    np.testing.assert_allclose(dense(fns["jac_g"](x, th)[1]), dense(ref["jac"](x, th)), atol=1e-10)
    H1, H2 = dense(fns["hess_lag"](x, th, s, lv)), dense(ref["hess"](x, th, s, lv))
    np.testing.assert_allclose(H1, H2, atol=1e-9 * max(1.0, np.abs(H2).max()))


@pytest.mark.parametrize(
    ("robust", "expect"),
    [
        ({"constraints.min_lift_mg": [100.0]}, "model constants only"),
        ({"model.k_phi": []}, "non-empty list"),
        ({"model.k_phi": [27.0], "objective": "median"}, "not one of"),
        ({}, "lists no model values"),
    ],
)
def test_bad_robust_tables_are_named(robust, expect):
    with pytest.raises(ConfigError, match=expect):
        build(validate({"preset": "sdab", "robust": robust}))


def test_worst_case_objective(sdab):
    """Epigraph form: with one scenario it is the plain optimum; with k_phi +-10 % it lowers the
    worst scenario's objective below the mean design's, the worst scenarios tied."""
    from templatedesign.design.multipoint import Scenario

    built, problem, single = sdab
    mp = MultiPointProblem(problem)
    one = mp.solve([OperatingPoint("p", built.spec)], objective="worst", evaluate_initial=False)
    np.testing.assert_allclose(one.solver["objective"], single.solver["objective"], rtol=1e-7)
    for name, v in one.params.items():
        np.testing.assert_allclose(v, single.params[name], rtol=1e-5, atol=1e-10)
    sc = [Scenario({"model.k_phi": k}, constants={"k_phi": k}) for k in (27.0, 33.0)]

    def scenario_objectives(res):
        rs = [res.points[0][2]] + [pr[0][1] for _v, pr in res.scenarios]
        return np.array([r.solver["objective"] for r in rs])

    kw = {"scenarios": sc, "evaluate_initial": False}
    mean = mp.solve([OperatingPoint("p", built.spec)], objective="mean", **kw)
    worst = mp.solve([OperatingPoint("p", built.spec)], objective="worst", **kw)
    assert mean.ok and worst.ok
    f_mean, f_worst = scenario_objectives(mean), scenario_objectives(worst)
    assert f_worst.max() < f_mean.max() * (1 - 1e-3)
    np.testing.assert_allclose(worst.solver["objective"], f_worst.max(), rtol=1e-6)
    assert np.sum(np.isclose(f_worst, f_worst.max(), rtol=1e-5)) >= 2  # a minimax tie


def test_a_sweep_of_operating_points_has_one_row_per_case_with_point_columns(tmp_path):
    from templatedesign import run_sweep

    base = validate(load_config_text(HOVER_CLIMB, tmp_path)).model_dump(exclude_unset=True)
    res = run_sweep(base, grid={"model.k_phi": [25.0, 35.0]}, workers=1, out=tmp_path / "r.parquet")
    df = res.table
    assert len(df) == 2 and df["ok"].all()
    assert {"point.hover.metric.mean_lift_mg", "point.climb.param.delta"} <= set(df.columns)
    assert (df["point.climb.metric.mean_lift_mg"] >= 240 * (1 - 1e-6)).all()
    assert df["param.Aw"].nunique() == 2  # each case its own hardware


def load_config_text(text: str, tmp_path: Path) -> dict:
    f = tmp_path / "c.toml"
    f.write_text(text)
    return load_config(f)


def test_robobee_envelope_showcase_quick(tmp_path):
    """The hover-only wing cannot climb (its transmission cannot reach the stroke); the envelope
    and robust wings serve both points; their prices are reported."""
    from templatedesign.reproduce import reproduce

    out = reproduce("robobee-envelope", tmp_path, quick=True)
    s = out.summary
    assert s["cases"] == 2  # quick: the nominal scenario only
    assert s["cases_met"] == {"hover": 1, "envelope": 2, "robust": 2}
    (fail,) = s["failures"]
    assert fail["design"] == "hover" and fail["point"] == "climb"
    assert (
        fail["max_stroke_pp_deg"] < 110.0
    )  # tau(x_max) of the hover wing is below the climb stroke
    assert s["price_of_envelope_peak_force"] > 0
    assert all(d["ok"] for d in s["designs"].values())
    assert (tmp_path / "envelope.png").exists() and (tmp_path / "envelope.csv").exists()


def test_an_infeasible_point_is_reported_with_its_scenario_and_constraint(tmp_path):
    text = HOVER_CLIMB.replace("= 240", "= 5000") + '[robust]\n"model.k_phi" = [27.0, 33.0]\n'
    built = build(validate(load_config_text(text, tmp_path)))
    res = built.solve_points(evaluate_initial=False, verify=False)
    assert not res.success and not res.ok
    assert "climb {'model.k_phi': 27.0}" in res.message
    assert "output:lift:min_mean" in res.message


def test_the_composed_solver_is_built_once_per_set_of_points(sdab, monkeypatch):
    """``problem.multipoint()`` keeps its composed IPOPT solvers: solving the same points again
    (a sweep's next case, other lift floors) builds none and gives the same result bit for bit
    as a fresh build; other points build their own; at most ``KEPT_SOLVERS`` are kept."""
    import templatedesign.design.multipoint as mp_mod

    built, problem, _single = sdab
    built_names = []
    real = mp_mod.ipopt_solver

    def counting(name, *args, **kw):
        built_names.append(name)
        return real(name, *args, **kw)

    monkeypatch.setattr(mp_mod, "ipopt_solver", counting)
    from dataclasses import replace

    def points(lift):
        high = replace(built.spec, data={**built.spec.data, "min_lift_mg": lift})
        return [OperatingPoint("a", built.spec), OperatingPoint("b", high)]

    kept = problem.multipoint()
    assert problem.multipoint() is kept
    first = kept.solve(points(220.0), verify=False, evaluate_initial=False)
    again = kept.solve(points(240.0), verify=False, evaluate_initial=False)
    assert len(built_names) == 1 and first.success and again.success
    fresh = MultiPointProblem(problem).solve(points(240.0), verify=False, evaluate_initial=False)
    assert len(built_names) == 2
    np.testing.assert_array_equal(again.x, fresh.x)
    assert again.solver["iterations"] == fresh.solver["iterations"]
    weighted = [OperatingPoint("a", built.spec), OperatingPoint("b", built.spec, weight=0.5)]
    kept.solve(weighted, verify=False, evaluate_initial=False)
    assert len(built_names) == 3  # other weights: another composed objective
    monkeypatch.setattr(mp_mod, "KEPT_SOLVERS", 2)
    kept.solve(points(230.0)[:1], verify=False, evaluate_initial=False)  # one point: new
    assert len(kept._solvers) == 2
    kept.solve(points(230.0), verify=False, evaluate_initial=False)  # dropped: built again
    assert len(built_names) == 5
