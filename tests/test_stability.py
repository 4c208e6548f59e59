"""Floquet multipliers of simulated orbits, and verification refusing orbits that do not attract."""

import math

import pytest

from templatedesign.cycle.template import sinusoid_template
from templatedesign.design.results import DesignSpec
from templatedesign.design.settings import Structure
from templatedesign.design.solve import DesignProblem
from templatedesign.models import resonator
from templatedesign.verify.simulate import simulate


@pytest.mark.parametrize("b", [0.5, 2.0, 8.0])
def test_floquet_multiplier_of_the_damped_resonator_is_analytic(b):
    model = resonator(b=b)
    p = model.initial_params()
    p.update(tau2=0.0)
    f_hz = 300.0
    ss, _ = simulate(model, p, frequency_hz=f_hz, amplitude=5.0)
    # Linear transmission: M x'' + b x' + K x = F, M = m + m_act / tau1^2; both multipliers of
    # the underdamped free motion have modulus exp(-b T / (2 M)).
    c = model.constant_values()
    M = c["m"] + c["m_act"] / p["tau1"] ** 2
    T = 1000.0 / f_hz
    assert ss.floquet_multiplier == pytest.approx(math.exp(-b * T / (2 * M)), rel=1e-4)
    assert ss.stable


def test_verification_refuses_an_orbit_that_does_not_attract():
    model = resonator(b=1e-7)  # practically undamped: the forced orbit exists but is not attracting
    template = sinusoid_template(["x"], [1.0], [0.0], knots=80)
    # Off resonance (spring and transmission fixed), so the force is not zero.
    spec = DesignSpec(template=template, fixed={"k": 1000.0, "tau1": 1.0, "tau2": 0.0})
    res = DesignProblem(model, Structure()).solve(spec, verify=False)
    assert res.success
    from templatedesign.verify.verification import verify_design

    v = verify_design(model, res)
    assert v.converged and max(v.relative_errors.values()) < 0.05  # the prediction is matched
    assert v.floquet_multiplier > 0.999
    assert not v.ok and "does not attract" in v.message
    damped = resonator()
    res = DesignProblem(damped, Structure()).solve(DesignSpec(template=template), verify=True)
    assert res.verification.ok and res.verification.floquet_multiplier < 0.95


def test_undamped_arm_is_refused_damped_arm_passes():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "arm2link.py"
    spec = importlib.util.spec_from_file_location("arm2link_stability", path)
    arm = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(arm)
    template = arm.swing_template(elbow_lag=0.0)  # in phase: possible without damping
    with pytest.warns(RuntimeWarning, match="does not attract"):
        free = arm.design(arm.arm_model(b1=0.0, b2=0.0), template)
    assert free.success and not free.verification.ok
    assert max(free.verification.relative_errors.values()) < 0.05
    assert free.verification.floquet_multiplier > 0.999
    assert "does not attract" in free.verification.message
    damped = arm.design(arm.arm_model(), template)
    assert damped.verification.ok and damped.verification.floquet_multiplier < 0.99
