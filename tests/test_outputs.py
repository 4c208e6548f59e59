"""Outputs as constraints and objectives, model-declared constraints, the family extension point.

Known answers: on a fully actuated resonator whose output is its spring energy k x^2 / 2, a bound
on the output's mean or peak over the template is a bound on the design parameter k (the mean of
sin^2 over the cycle is 1/2, its peak 1), so the solve with the output bound must equal the solve
with the equivalent parameter bound. The fish-tail example checks the user's view: a thrust floor
from a config met exactly, verified, reported active; an unreachable one named.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from helpers import HANG_GUARD_S, drive_through_cubic

from templatedesign import (
    Actuator,
    ConfigError,
    CubicTransmission,
    DesignProblem,
    DesignSpec,
    ModelBuilder,
    Structure,
    Weights,
    sinusoid_template,
)
from templatedesign.model.family import OutputBounds

ROOT = Path(__file__).resolve().parents[1]
X = 0.8  # template amplitude [mm]


def _resonator(with_constraint: bool = False):
    b = ModelBuilder("energy_resonator")
    x = b.coordinate("x", unit="mm", actuated=True)
    b.parameter("tau1", initial=1.0, lower=0.05, upper=20.0, unit="-")
    b.parameter("tau2", initial=0.0, lower=0.0, upper=5.0, unit="1/mm^2", scale=1.0)
    k = b.parameter("k", initial=100.0, lower=1.0, upper=1e4, unit="mN/mm", scale=100.0)
    d0 = 1000.0 / (300.0 * 40)
    b.parameter("delta", initial=d0, lower=d0, upper=d0, unit="ms", scale=d0)
    m = b.constant("m", 10.0, unit="mg", positive=True)
    c = b.constant("c", 2.0, unit="mN ms/mm", lower=0.0)
    b.constant("m_act", 2.0, unit="mg", lower=0.0)
    b.constant("k_act", 50.0, unit="mN/mm", lower=0.0)
    b.kinetic_energy(m * x.dq**2 / 2)
    b.potential_energy(k * x.q**2 / 2)
    b.dissipation(c * x.dq**2 / 2)
    b.output("spring_energy", k * x.q**2 / 2, unit="mN mm")
    if with_constraint:
        kmin = b.constraint_data("k_floor", 1.0, unit="mN/mm", lower=0.0)
        b.constraint("stiffness_floor", k - kmin, lower=0.0, description="k >= k_floor")
    drive_through_cubic(b)
    return b.build()


def _template():
    return sinusoid_template(("x",), [X], [0.0], knots=40)


def _solve(problem, **spec):
    return problem.solve(DesignSpec(template=_template(), **spec), evaluate_initial=False)


@pytest.fixture(scope="module")
def problem():
    return DesignProblem(_resonator(), Structure(knots=40))


def test_min_mean_equals_the_equivalent_parameter_bound(problem):
    free = _solve(problem)
    k_free = free.params["k"]
    k_need = 2.5 * k_free  # a floor that binds
    floor = k_need * X**2 / 4  # mean of k x^2 / 2 over the cycle
    got = _solve(problem, outputs={"spring_energy": OutputBounds(min_mean=floor)})
    ref = _solve(problem, bounds={"k": (k_need, 1e4)})
    assert got.success and ref.success and got.verification.ok
    # an interior-point solution sits within about mu / multiplier of an inequality bound (the
    # floor's multiplier is small here: k is cheap), on the feasible side to IPOPT's tolerance
    assert got.metrics["mean_spring_energy"] >= floor * (1 - 1e-7)
    np.testing.assert_allclose(got.metrics["mean_spring_energy"], floor, rtol=1e-6)
    for name in ("tau1", "k"):
        np.testing.assert_allclose(got.params[name], ref.params[name], rtol=2e-5)
    np.testing.assert_allclose(got.solver["objective"], ref.solver["objective"], rtol=1e-6)
    assert "output:spring_energy:min_mean" in got.active_constraints
    entry = got.constraints["output:spring_energy:min_mean"]
    assert entry["unit"] == "mN mm" and entry["bound"] == floor
    spec = DesignSpec(template=_template(), outputs={"spring_energy": OutputBounds(min_mean=floor)})
    assert problem.prepare(spec).nlp.g_rows["output:spring_energy:mean"].size == 1


def test_max_peak_with_a_maximising_weight_equals_the_parameter_bound(problem):
    peak = 4.8  # max of k x^2 / 2 is k X^2 / 2 (the template has a knot at the crest)
    k_cap = 2 * peak / X**2
    w = {"spring_energy": -20.0}  # negative weight: maximise the mean spring energy
    got = _solve(
        problem, weights=Weights(outputs=w), outputs={"spring_energy": OutputBounds(max_peak=peak)}
    )
    ref = _solve(problem, weights=Weights(outputs=w), bounds={"k": (1.0, k_cap)})
    assert got.success and ref.success
    assert _solve(problem, weights=Weights(outputs=w)).params["k"] > 1.5 * k_cap  # it binds
    np.testing.assert_allclose(got.params["k"], k_cap, rtol=1e-6)
    np.testing.assert_allclose(got.params["tau1"], ref.params["tau1"], rtol=2e-5)
    np.testing.assert_allclose(got.metrics["peak_spring_energy"], peak, rtol=1e-6)
    assert "output:spring_energy:max_peak" in got.active_constraints
    # the weight enters the objective as w mean / scale, scale = |mean at the initial design|
    scale = got.solver["output_scales"]["spring_energy"]
    assert scale > 0
    without = _solve(problem, bounds={"k": (got.params["k"],) * 2})
    # same design, the objectives differ by the output term (the perturbation is absent)
    want = without.solver["objective"] - 20.0 * got.metrics["mean_spring_energy"] / scale
    np.testing.assert_allclose(got.solver["objective"], want, rtol=1e-6)
    np.testing.assert_allclose(scale, 100.0 * X**2 / 4, rtol=1e-12)


def test_max_mean_and_a_contradicting_floor(problem):
    cap = 5.0
    got = _solve(problem, outputs={"spring_energy": OutputBounds(max_mean=cap)})
    assert got.success and got.metrics["mean_spring_energy"] <= cap * (1 + 1e-7)
    with pytest.raises(ConfigError, match="above max_mean"):
        OutputBounds(min_mean=3.0, max_mean=2.0)


def test_unknown_output_is_named(problem):
    with pytest.raises(ConfigError, match="no output 'thrust'"):
        _solve(problem, outputs={"thrust": OutputBounds(min_mean=1.0)})
    with pytest.raises(ConfigError, match="weight on unknown output"):
        _solve(problem, weights=Weights(outputs={"thrust": 1.0}))


def test_model_declared_constraint_with_its_data():
    model = _resonator(with_constraint=True)
    problem = DesignProblem(model, Structure(knots=40))
    free = _solve(problem)
    floor = 3.0 * free.params["k"]
    got = _solve(problem, data={"k_floor": floor})
    np.testing.assert_allclose(got.params["k"], floor, rtol=1e-5)
    assert "stiffness_floor" in got.active_constraints
    with pytest.raises(ConfigError, match="k_floor"):
        _solve(problem, data={"k_floor": -1.0})
    # the declared constraint and its data are part of the model's identity (cache keys)
    assert model.content_hash != _resonator().content_hash


def test_declared_constraint_on_the_state_is_refused():
    b = ModelBuilder("bad")
    x = b.coordinate("x", unit="mm", actuated=True)
    k = b.parameter("k", initial=1.0, lower=0.1, upper=10.0)
    b.parameter("delta", initial=0.01, lower=1e-3, upper=1.0, unit="ms")
    b.kinetic_energy(x.dq**2 / 2)
    b.potential_energy(k * x.q**2 / 2)
    b.constraint("state", k * x.q, upper=1.0)
    b.actuator(
        "x",
        Actuator(max_displacement=1.0, force_scale=1.0, transmission=CubicTransmission(1.0, 0.0)),
    )
    b.time_scale("delta")
    from templatedesign import ModelError

    with pytest.raises(ModelError, match="uses the state"):
        b.build()


def test_wing_declares_its_constraints_through_the_public_mechanisms():
    from templatedesign.models import flapping_wing

    m = flapping_wing("sdab")
    names = {c.name for c in m.design_constraints}
    assert names == {"wing_density_min", "wing_density_max", "aspect_ratio_min", "aspect_ratio_max"}
    assert {d.name for d in m.constraint_data} == {"density_min", "density_max", "ar_min", "ar_max"}
    assert m.family.name == "flapping_wing"
    # the family option changes which rows are built, and is part of the structure's identity
    lin = Structure(options=(("lift", "linear"),))
    assert lin != Structure() and hash(lin) != hash(Structure())


# ------------------------------------------------------------------ the user's view: a fish tail
FISH = ROOT / "examples" / "fishtail.toml"


def _cli(*args):
    out = subprocess.run(
        [sys.executable, "-m", "templatedesign.cli", "optimize", "--config", str(FISH), "--json",
         "--no-plots", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=HANG_GUARD_S,
    )  # fmt: skip
    return out.returncode, json.loads(out.stdout), out.stderr


def test_thrust_floor_from_a_config_is_met_exactly_and_verified():
    rc, free, _ = _cli()
    assert rc == 0
    floor = math.ceil(3 * free["metrics"]["mean_thrust"])
    rc, doc, err = _cli("--set", f"outputs.thrust.min_mean={floor}")
    assert rc == 0, err
    assert doc["success"] and doc["verification"]["ok"]
    np.testing.assert_allclose(doc["metrics"]["mean_thrust"], floor, rtol=1e-6)
    assert "output:thrust:min_mean" in doc["active_constraints"]
    assert doc["requested"]["outputs"]["thrust"] == {"min_mean": floor}
    assert set(doc["verification"]["phase_errors_deg"]) == {"theta", "alpha"}
    # the simulated thrust agrees with the prediction (an output the verification compares)
    assert doc["verification"]["relative_errors"]["mean_thrust"] < 0.01


def test_unreachable_thrust_floor_is_reported_with_the_constraint_named():
    rc, doc, _ = _cli("--set", "outputs.thrust.min_mean=500")
    assert rc == 1 and not doc["success"]
    assert "output:thrust:min_mean" in doc["message"]


def test_wing_only_keys_are_refused_for_other_models(capsys):
    from templatedesign.cli import main

    for key in ("constraints.min_lift_mg=100", "template.stroke_pp_deg=90", "solver.lift=linear"):
        assert main(["optimize", "--config", str(FISH), "--no-plots", "--set", key]) == 2
        err = capsys.readouterr().err
        assert key.split("=")[0].split(".")[-1] in err, err


def test_symbolic_factor_times_a_parameter_is_factorised():
    """pi m next to m in one model (two design factors that are multiples of one another)."""
    b = ModelBuilder("pi_m")
    x = b.coordinate("x", unit="mm", actuated=True)
    mm = b.parameter("mass", initial=1.0, lower=0.1, upper=10.0, unit="mg")
    b.parameter("delta", initial=0.01, lower=1e-3, upper=1.0, unit="ms")
    b.kinetic_energy(mm * x.dq**2 / 2 + sp.pi * mm * x.dq**2 / 2)
    b.potential_energy(sp.pi * mm * x.q**2 + mm * x.q**2)
    b.actuator(
        "x",
        Actuator(max_displacement=1.0, force_scale=1.0, transmission=CubicTransmission(1.0, 0.0)),
    )
    b.time_scale("delta")
    model = b.build()
    from templatedesign.lumped.form import lumped_form

    L = lumped_form(model, use_cache=False)
    rng = np.random.default_rng(1)
    q, dq, ddq = rng.normal(size=(3, 5, 1))
    p = {"mass": 2.3, "delta": 0.02}
    direct = model.actuator_effort(q, dq, ddq, p)[:, 0]
    d = p["delta"]
    H = np.array(
        [
            np.array(L["H_effort"](qi, dqi * d, ddqi * d**2)).ravel()
            for qi, dqi, ddqi in zip(q, dq, ddq, strict=True)
        ]
    )
    f = np.array(L["f_effort"](model.param_vector(p), model.constant_vector())).ravel()
    np.testing.assert_allclose(H @ f, direct, rtol=1e-12)


def test_a_loose_peak_bound_does_not_loosen_the_mean_floor(problem):
    """Mean and peak rows of one output have their own scales."""
    floor = 0.32
    alone = _solve(problem, outputs={"spring_energy": OutputBounds(min_mean=floor)})
    both = _solve(problem, outputs={"spring_energy": OutputBounds(min_mean=floor, max_peak=1e4)})
    for r in (alone, both):
        assert r.metrics["mean_spring_energy"] >= floor * (1 - 1e-7)
    np.testing.assert_allclose(both.params["k"], alone.params["k"], rtol=1e-6)


def test_crossed_limits_are_refused_before_any_work(tmp_path):
    from templatedesign.config.files import check
    from templatedesign.config.schema import validate

    for key, lo, hi in (("tau2_{}_ratio", 3.0, 1.0), ("frequency_{}_hz", 200.0, 100.0)):
        raw = {"preset": "sdab", "constraints": {key.format("min"): lo, key.format("max"): hi}}
        with pytest.raises(ConfigError, match="is above"):
            check(validate(raw))


def test_two_bounded_outputs_in_one_solve():
    """The wing's lift floor and a cap on its mean drag: both rows, both reported active."""
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    built = build(validate({"preset": "sdab", "outputs": {"drag": {"max_mean": 1.5}}}))
    r = built.solve(evaluate_initial=False)
    assert r.ok, r.message
    assert r.metrics["mean_drag"] <= 1.5 * (1 + 1e-7)
    assert {"output:drag:max_mean", "output:lift:min_mean"} <= set(r.active_constraints)
    for name in ("output:drag:max_mean", "output:lift:min_mean"):
        assert r.constraints[name]["multiplier"] > 0  # each side's own multiplier
    assert r.metrics["mean_lift_mg"] >= 180.0 * (1 - 1e-6)
