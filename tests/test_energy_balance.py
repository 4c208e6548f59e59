"""Energy from nowhere is never a success; the transmission's default limit is dimensionless.

The model built to tempt it: the linear resonator behind a cubic transmission with a long actuator
stroke (8 mm), weighted on mean actuator power only. The truncated series of the transmission
multiplies the power of the damping force by 1 - (tau2 q^2 / tau1^3)^2, so a strongly stiffening
cubic makes the predicted power negative; a dimensional limit tau2 <= 2 tau1 [1/mm^2] allows that
at an 8 mm stroke.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from templatedesign import DesignProblem, DesignSpec, SolveStatus, Structure, Weights
from templatedesign.cycle.energy import ENERGY_TOLERANCE, energy_balance
from templatedesign.cycle.template import sinusoid_template
from templatedesign.design.spec_inputs import TAU2_EPSILON_DEFAULT
from templatedesign.models import resonator

AMPLITUDE = 5.0  # [mm]
STROKE = 8.0  # actuator displacement limit [mm]


@pytest.fixture(scope="module")
def tempting():
    model = resonator(qact_max=STROKE)
    return model, DesignProblem(model, Structure(knots=80))


def _solve(problem, weights=None, **data):
    """Power only by default: the objective the series error tempts most (the damping's power is
    all there is to reduce, and the truncated series scales it by 1 - stiffening^2)."""
    tpl = sinusoid_template(["x"], [AMPLITUDE], knots=80)
    weights = weights or Weights(power=1.0, peak=0.0)
    return problem.solve(DesignSpec(template=tpl, data=data, weights=weights), verify=False)


def test_energy_from_nowhere_is_a_named_failure(tempting):
    _, problem = tempting
    with pytest.warns(Warning) as caught:
        r = _solve(problem, tau2_max_ratio=2.0)  # the old dimensional default: 128 at 8 mm
    texts = [str(w.message) for w in caught]
    assert any("strongly stiffening" in t for t in texts)  # said before the solve
    assert any("energy from nowhere" in t for t in texts)  # and after it
    assert r.solver.return_status == "Solve_Succeeded"  # IPOPT itself was satisfied ...
    assert not r.success  # ... the energy balance is not
    assert r.status == "Energy_Balance_Violated"
    assert SolveStatus.from_ipopt(r.status) is SolveStatus.ENERGY
    bal = r.solver.extra["energy_balance"]
    assert bal["actuator_mW"] < 0 < bal["lost_mW"] and not bal["ok"]
    assert "energy from nowhere" in r.message and "tau2_max_epsilon" in r.message
    assert "series" in r.message  # the cause: the stroke by the series is far from the exact one


def _stiffening(r):
    """tau2 x^2 / tau1 at the stroke the template asks of the actuator, x = A / tau1."""
    t1, t2 = r.params["tau1"], r.params["tau2"]
    return t2 * (AMPLITUDE / t1) ** 2 / t1


def test_default_limit_is_dimensionless_and_balances(tempting):
    model, problem = tempting
    r = _solve(problem, Weights())  # power and peak force, the default
    assert r.success, r.message
    assert _stiffening(r) <= TAU2_EPSILON_DEFAULT * (1 + 1e-5)
    bal = r.solver.extra["energy_balance"]
    assert bal["ok"] and bal["relative_error"] < ENERGY_TOLERANCE
    assert bal["actuator_mW"] > 0
    # the stroke by the truncated series stays within 2 % of the exact one
    exact = r.metrics["peak_actuator_displacement_mm"]
    assert r.metrics["peak_actuator_displacement_series_mm"] == pytest.approx(exact, rel=0.02)


def test_epsilon_spelled_explicitly(tempting):
    _, problem = tempting
    r = _solve(problem, Weights(), tau2_max_epsilon=0.05)
    assert r.success, r.message
    assert "transmission_nonlinearity" in r.active_constraints
    assert _stiffening(r) == pytest.approx(0.05, rel=1e-4)


def test_both_spellings_are_refused(tempting):
    from templatedesign import ConfigError

    _, problem = tempting
    with pytest.raises(ConfigError, match="two spellings of one limit"):
        _solve(problem, tau2_max_epsilon=0.05, tau2_max_ratio=1.0)


def test_lost_power_of_the_resonator_is_the_damping_power(tempting):
    """Known answer: on the discrete template the velocity amplitude is A w sin(h)/h, so the
    damper takes b (A w sin(h)/h)^2 / 2 on average."""
    model, problem = tempting
    r = _solve(problem, Weights())
    delta = r.params["delta"]
    N = 80
    h = 2 * math.pi / N
    w = h / delta  # [rad/ms]
    b = model.constant_values()["b"]
    expected = b * (AMPLITUDE * w * math.sin(h) / h) ** 2 / 2
    traj = r.trajectory
    params = {**r.params, **r.solver.constants}
    bal = energy_balance(model, params, traj["q"], traj["dq"], np.zeros(N))
    assert bal.lost_mW == pytest.approx(expected, rel=1e-9)
    assert r.solver.extra["energy_balance"]["lost_mW"] == pytest.approx(expected, rel=1e-9)


def test_the_wing_balances(sdab_result):
    bal = sdab_result.solver.extra["energy_balance"]
    assert bal["ok"], bal
    assert bal["relative_error"] < 0.01
    assert bal["actuator_mW"] == pytest.approx(sdab_result.metrics["net_mech_power_mW"], rel=1e-9)


def test_failed_verification_names_the_cause(tempting):
    _, problem = tempting
    tpl = sinusoid_template(["x"], [AMPLITUDE], knots=80)
    spec = DesignSpec(
        template=tpl, data={"tau2_max_ratio": 2.0}, weights=Weights(power=1.0, peak=0.0)
    )
    with pytest.warns(Warning):
        r = problem.solve(spec, verify=True)
    v = r.verification
    assert v is not None and not v.ok
    assert "energy balance" in v.message and "tau2_max_epsilon" in v.message
