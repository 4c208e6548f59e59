"""A result that is not what was asked says so: DesignResult.warnings, the JSON ``warnings``,
stderr and the report (DESIGN §8 "Warnings")."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace

import pytest

from templatedesign.cli import main
from templatedesign.design.result_warnings import (
    LIMIT_ON_TEMPLATE_ONLY,
    OUTPUT_SHORT_OF_BOUND,
    SPELLING_CONFLICT,
    ResultWarning,
    bound_warnings,
    warnings_from_dicts,
)
from templatedesign.model.family import MetricBound, OutputBounds
from templatedesign.verify.verification import Verification

LIFT = MetricBound("lift", "mean_lift_mg", "min", 180.0, "mg", "constraints.min_lift_mg")


def _verification(simulated: float, *, converged: bool = True) -> Verification:
    return Verification(
        ok=True,
        converged=converged,
        tolerance=0.05,
        relative_errors={},
        predicted={},
        simulated={},
        residual=0.0,
        message="",
        simulated_metrics={"mean_lift_mg": simulated},
    )


def test_a_simulated_output_short_of_its_bound_beyond_the_tolerance_is_a_warning():
    # 150.3 mg against 180 mg: 16.5 % short, more than 5 %
    (w,) = bound_warnings([LIFT], {"mean_lift_mg": 180.0}, _verification(150.3), success=True,
                          tolerance=0.05)  # fmt: skip
    assert w.code == OUTPUT_SHORT_OF_BOUND
    assert "at least 180 mg" in w.message and "150.3 mg" in w.message
    assert "16.5%" in w.message and "5.0%" in w.message and "constraints.min_lift_mg" in w.message
    # within the tolerance (171.1 mg = 4.9 % short) there is nothing to say; above it neither
    for sim in (171.1, 180.0, 250.0):
        assert bound_warnings([LIFT], {"mean_lift_mg": 180.0}, _verification(sim),
                              success=True, tolerance=0.05) == ()  # fmt: skip
    # a simulation that found no orbit has no simulated lift to compare
    assert bound_warnings([LIFT], {"mean_lift_mg": 180.0}, _verification(1.0, converged=False),
                          success=True, tolerance=0.05) == ()  # fmt: skip


def test_a_limit_met_by_the_solver_but_not_on_the_predicted_cycle_is_a_warning():
    """The issue's case: the linear lift form holds, the predicted and simulated lift 98.9 mg."""
    found = bound_warnings([LIFT], {"mean_lift_mg": 98.9}, _verification(98.9), success=True,
                           tolerance=0.05)  # fmt: skip
    assert [w.code for w in found] == [LIMIT_ON_TEMPLATE_ONLY, OUTPUT_SHORT_OF_BOUND]
    assert all("98.9 mg" in w.message and "180 mg" in w.message for w in found)
    assert f"{(180 - 98.9) / 180:.1%}" in found[0].message
    # a failed solve says so itself: no warnings on top
    assert bound_warnings([LIFT], {"mean_lift_mg": 98.9}, _verification(98.9), success=False,
                          tolerance=0.05) == ()  # fmt: skip
    # an upper bound the other way round, and without a verification (prediction only)
    cap = MetricBound("thrust", "peak_thrust", "max", 2.0, "mN", "outputs.thrust.max_peak")
    assert cap.shortfall(2.5) == pytest.approx(0.5) and cap.shortfall(1.0) < 0
    (w,) = bound_warnings([cap], {"peak_thrust": 2.5}, None, success=True, tolerance=0.05)
    assert w.code == LIMIT_ON_TEMPLATE_ONLY and "at most 2 mN" in w.message


def test_warnings_read_back_from_their_json_entries():
    found = (ResultWarning("spelling_conflict", "a"), ResultWarning("output_short_of_bound", "b"))
    assert warnings_from_dicts([w.to_dict() for w in found]) == found
    assert warnings_from_dicts(json.loads(json.dumps([w.to_dict() for w in found]))) == found
    assert warnings_from_dicts(None) == ()


def test_the_wing_spells_its_lift_floor_in_mg_and_says_which_spelling_wins(sdab):
    fam = sdab.family
    requested = {"min_lift_mg": 180.0, "outputs": {"lift": {"min_mean": 1.8, "max_peak": 9.0}}}
    bounds = fam.metric_bounds(sdab, requested)
    assert bounds[0] == LIFT  # the floor once, in mg, as the user spelt it
    assert [(b.key, b.kind, b.value) for b in bounds[1:]] == [("peak_lift", "max", 9.0)]
    both = fam.spelling_conflicts(
        sdab, {"min_lift_mg": 180.0}, {"lift": OutputBounds(min_mean=2.0)}, {}
    )
    (msg,) = both
    assert "outputs.lift.min_mean wins" in msg and "180 mg" in msg and "2 mN" in msg
    (linear,) = fam.spelling_conflicts(
        sdab, {"min_lift_mg": 180.0}, {"lift": OutputBounds(min_mean=2.0)}, {"lift": "linear"}
    )
    assert "both hold" in linear
    assert fam.spelling_conflicts(sdab, {"min_lift_mg": 180.0}, {}, {}) == []
    assert fam.spelling_conflicts(sdab, {}, {"lift": OutputBounds(min_mean=2.0)}, {}) == []


def test_a_peak_to_peak_angle_that_looks_like_radians_warns(sdab):
    from templatedesign.errors import SuspiciousUnitWarning

    with pytest.warns(SuspiciousUnitWarning, match="looks like radians") as caught:
        sdab.family._peak_to_peak(sdab, {"stroke_pp_deg": 1.57})
    assert "template.stroke_pp_deg" in str(caught[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sdab.family._peak_to_peak(sdab, {"stroke_pp_deg": 90.0, "hinge_pp_deg": 140.0})


def _run(capsys, argv):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        warnings.filterwarnings("always", category=UserWarning)
        code = main(argv)
    out = capsys.readouterr()
    return code, json.loads(out.out), out.err


def test_two_spellings_of_the_lift_floor_are_a_warning_in_json_stderr_and_result(capsys, tmp_path):
    argv = ["optimize", "--preset", "sdab", "--set", "outputs.lift.min_mean=1.7", "--json",
            "--no-plots", "--out", str(tmp_path)]  # fmt: skip
    code, doc, err = _run(capsys, argv)
    assert code == 0
    (w,) = [w for w in doc["warnings"] if w["code"] == SPELLING_CONFLICT]
    assert "outputs.lift.min_mean wins" in w["message"]
    assert w["message"] in err and "warning:" in err
    # the floor that holds is the output's: 1.7 mN = 173.3 mg, below the preset's 180 mg
    assert doc["metrics"]["mean_lift_mg"] == pytest.approx(1.7 * 1000 / 9.81, rel=1e-6)
    assert doc["warnings"].count(w) == 1


def test_an_unsolved_design_never_reads_verified(resonator_result, capsys):
    """A failed solve is said before the verification, and a verification that agrees is not
    printed as ``verification: OK``."""
    from templatedesign.cli.optimize import _print_human

    r = resonator_result
    assert r.verification.ok
    failed = replace(r, success=False, status="Infeasible_Problem_Detected", message="no design")
    _print_human(r.model, failed, {}, [])
    out, err = capsys.readouterr()
    assert "verification: OK" not in out and "SOLVE FAILED: no design" in err
    assert "verification of the unsolved design" in out
    _print_human(r.model, r, {}, [])
    out, err = capsys.readouterr()
    assert "verification: OK" in out and "SOLVE FAILED" not in err and "warning" not in err


@pytest.fixture(scope="module")
def resonator_result():
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    return build(validate({"preset": "resonator"})).solve()


def test_a_result_carries_its_warnings_to_json_repr_report_and_sweep_row(resonator_result):
    from templatedesign.present.report import design_report
    from templatedesign.sweep.summary import summarise
    from templatedesign.sweep.worker import result_row

    r = resonator_result
    assert r.warnings == () and r.to_dict()["warnings"] == []
    w = ResultWarning(OUTPUT_SHORT_OF_BOUND, "x: outputs.x.min_mean asks for at least 2 mm")
    rw = replace(r, warnings=(w,))
    assert rw.to_dict()["warnings"] == [w.to_dict()] and rw != r
    assert "1 WARNING" in repr(rw) and "1 WARNING" not in repr(r)
    assert "outputs.x.min_mean" in rw._repr_html_()
    text = design_report(rw.to_dict(), model=r.model)
    assert 'id="warnings"' in text and OUTPUT_SHORT_OF_BOUND in text
    assert 'id="warnings"' not in design_report(r.to_dict(), model=r.model)
    case = {"case_id": "c0", "index": 0, "inputs": {}, "raw": {}}
    rows = [result_row(case, rw, {}), result_row(case, r, {})]
    assert warnings_from_dicts(json.loads(rows[0]["warnings"])) == (w,)
    assert rows[1]["warnings"] == "[]"
    import pandas as pd

    assert summarise(pd.DataFrame(rows))["with_warnings"] == 1


def test_a_multipoint_result_names_the_point_of_each_warning(resonator_result):
    from templatedesign.design.operating_points import MultiPointResult

    r = resonator_result
    w = ResultWarning(OUTPUT_SHORT_OF_BOUND, "short")
    res = MultiPointResult(
        True, "Solve_Succeeded", "", dict(r.params),
        [("hover", 1.0, replace(r, warnings=(w,))), ("climb", 1.0, r)],
        scenarios=[({"model.k": 90.0}, [("hover", replace(r, warnings=(w,)))])],
    )  # fmt: skip
    assert [x.message for x in res.warnings] == [
        "operating point hover: short",
        "scenario model.k = 90, operating point hover: short",
    ]
    doc = res.to_dict()
    assert doc["warnings"] == [x.to_dict() for x in res.warnings]
    assert doc["operating_points"][0]["warnings"] == [w.to_dict()]
    assert doc["operating_points"][1]["warnings"] == []
    assert doc["scenarios"][0]["points"][0]["warnings"] == [w.to_dict()]
    assert math.isfinite(doc["params"]["k"])


@pytest.mark.slow
def test_the_paper_formulation_says_its_lift_falls_short(capsys, tmp_path):
    """``--formulation paper`` on the SDAB preset: the simulated lift is below the 180 mg asked."""
    argv = ["optimize", "--preset", "sdab", "--formulation", "paper", "--json", "--no-plots",
            "--out", str(tmp_path)]  # fmt: skip
    code, doc, err = _run(capsys, argv)
    assert code == (0 if doc["success"] and doc["verification"]["ok"] else 1)  # unchanged rule
    simulated = doc["verification"]["simulated"]["mean_lift_mg"]
    assert simulated < 0.95 * 180.0
    (w,) = [w for w in doc["warnings"] if w["code"] == OUTPUT_SHORT_OF_BOUND]
    assert "at least 180 mg" in w["message"] and f"{simulated:.4g} mg" in w["message"]
    assert w["message"] in err
