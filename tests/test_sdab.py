"""The SDAB design problem: solve, verification, nonlinearity limit, Hessian options."""

import numpy as np
import pytest

from templatedesign.design.results import DesignSpec
from templatedesign.design.settings import Structure
from templatedesign.design.solve import DesignProblem

PAPER_CONSTRAINTS = {
    "wing_density_min",
    "wing_density_max",
    "output:lift:min_mean",  # the exact form of the paper's minimum lift
    "transmission_nonlinearity",
    "actuator_displacement",
}


def test_default_solve_succeeds_and_verifies(sdab_result):
    r = sdab_result
    assert r.success, r.message
    assert r.verification.ok, r.verification.message
    assert all(e <= 0.05 for e in r.verification.relative_errors.values())
    assert 50 <= r.metrics["frequency_hz"] <= 300
    assert PAPER_CONSTRAINTS & set(r.active_constraints)
    # requested lift is met (exact lift constraint) and the displacement limit holds exactly
    assert r.metrics["mean_lift_mg"] >= 180.0 * (1 - 1e-6)
    assert r.metrics["peak_actuator_displacement_mm"] <= 0.3 * (1 + 1e-6)
    # the constraint data of the paper hold at the optimum
    p = r.params
    assert 0.009 * p["Aw"] * (1 - 1e-6) <= p["mw"] <= 0.02 * p["Aw"] * (1 + 1e-6)
    assert 4 * (1 - 1e-6) <= p["Aw"] / p["cbar2"] <= 6 * (1 + 1e-6)
    assert 0 <= p["tau2"] <= 2 * p["tau1"] + 1e-9


def test_optimum_beats_the_original_design(sdab_result):
    r = sdab_result
    assert r.initial_metrics["peak_actuator_force_mN"] > r.metrics["peak_actuator_force_mN"]


def test_linear_transmission_is_no_better(sdab_problem, sdab_template, sdab_result):
    lin = sdab_problem.solve(
        DesignSpec(template=sdab_template, data={"tau2_max_ratio": 0.0}), evaluate_initial=False
    )
    assert lin.success
    # zero to the bounds' relaxation (1e-8, IPOPT's bound_relax_factor, on both paths)
    assert abs(lin.params["tau2"]) <= 1e-8
    assert lin.metrics["specific_lift"] <= sdab_result.metrics["specific_lift"] * (1 + 1e-6)
    assert lin.solver["objective"] >= sdab_result.solver["objective"] * (1 - 1e-7)


def test_exact_and_limited_memory_hessians_agree(sdab, sdab_template, sdab_result):
    lbfgs = DesignProblem(sdab, Structure(hessian="limited-memory")).solve(
        DesignSpec(template=sdab_template), verify=False, evaluate_initial=False
    )
    assert lbfgs.success
    np.testing.assert_allclose(
        lbfgs.solver["objective"], sdab_result.solver["objective"], rtol=1e-6
    )
    for name in sdab.param_names:
        np.testing.assert_allclose(
            lbfgs.params[name], sdab_result.params[name], rtol=2e-3, atol=1e-6
        )


def test_multistart_keeps_the_best(sdab_problem, sdab_template, sdab_result):
    r = sdab_problem.solve(
        DesignSpec(template=sdab_template), starts=3, verify=False, evaluate_initial=False
    )
    assert r.solver["starts"] == 3
    assert r.solver["objective"] <= sdab_result.solver["objective"] * (1 + 1e-7)


def test_sweep_quantities_change_without_rebuild(sdab, sdab_template):
    problem = DesignProblem(sdab, Structure())  # its own: it warm-starts
    specs = [
        DesignSpec(template=sdab_template, data={"min_lift_mg": lift}, constants={"k_phi": 40.0})
        for lift in (160.0, 200.0)
    ]
    nlp = problem.prepare(specs[0]).nlp
    solver = nlp.solver
    lifts = []
    for spec in specs:
        r = problem.solve(spec, verify=False, evaluate_initial=False, warm=True)
        assert r.success
        assert problem.prepare(spec).nlp is nlp  # one compiled NLP for the sweep
        lifts.append(r.metrics["mean_lift_mg"])
    assert nlp.solver is solver
    assert lifts[0] == pytest.approx(160.0, rel=1e-5) or lifts[0] > 160.0
    assert lifts[1] == pytest.approx(200.0, rel=1e-5)


def test_epigraph_and_logsumexp_peaks_are_close(sdab, sdab_template, sdab_result):
    lse = DesignProblem(sdab, Structure(peak="logsumexp")).solve(
        DesignSpec(template=sdab_template), verify=False, evaluate_initial=False
    )
    assert lse.success
    # log-sum-exp over-estimates the max by at most log(2N)/beta u_ref
    np.testing.assert_allclose(
        lse.metrics["peak_actuator_force_mN"],
        sdab_result.metrics["peak_actuator_force_mN"],
        rtol=0.05,
    )


def test_bigbee_solves_and_verifies():
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    built = build(validate({"preset": "bigbee"}))
    r = DesignProblem(built.model, built.structure).solve(built.spec, evaluate_initial=False)
    assert r.success and r.verification.ok, r.verification.message
    assert r.metrics["mean_lift_mg"] >= 250.0 * (1 - 1e-6)
