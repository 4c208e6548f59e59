"""One hardware design for several operating points (templatedesign.multipoint).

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

from templatedesign import ConfigError
from templatedesign.config import build, load_config, validate
from templatedesign.multipoint import MultiPointProblem, OperatingPoint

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
    built = build(validate({"preset": "sdab"}))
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
        timeout=600,
        cwd=Path(__file__).resolve().parents[1],
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert "delta" not in doc["params"] and "Aw" in doc["params"]
    assert all(p["verification"]["ok"] for p in doc["operating_points"])
