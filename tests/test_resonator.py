"""The resonator's optimal transmission against its closed form (see models/resonator.py)."""

import numpy as np
import pytest

from templatedesign.models import resonator, resonator_optimum
from templatedesign.problem import Structure, Weights
from templatedesign.solve import optimize_design
from templatedesign.template import sinusoid_template

M, B, K, MA, KA = 10.0, 2.0, 100.0, 2.0, 50.0
N = 80
F_HZ = 500.0


def _solve(weights, fixed, peak="epigraph"):
    model = resonator(m=M, b=B, k=K, m_act=MA, k_act=KA, frequency_hz=F_HZ, knots=N)
    tpl = sinusoid_template(["x"], [1.0], knots=N)
    d0 = 1000.0 / (F_HZ * N)
    return optimize_design(
        model,
        tpl,
        structure=Structure(knots=N, peak=peak),
        weights=weights,
        fixed={"delta": d0, "tau2": 0.0, **fixed},
    )


def test_rms_optimal_ratio_matches_closed_form_exactly():
    r = _solve(Weights(power=0, peak=0, rms=1, dy=0), {"k": K})
    assert r.success
    w = 2 * np.pi * F_HZ / 1000
    opt = resonator_optimum(m=M, b=B, k=K, m_act=MA, k_act=KA, amplitude=1.0, omega=w, knots=N)
    np.testing.assert_allclose(r.params["tau1"], opt["tau1"], rtol=1e-6)
    np.testing.assert_allclose(r.metrics["peak_actuator_force_mN"], opt["peak_force"], rtol=2e-3)
    assert r.verification.ok


@pytest.mark.parametrize("peak", ["epigraph", "logsumexp"])
def test_peak_optimal_ratio_matches_closed_form(peak):
    r = _solve(Weights(power=0, peak=1, dy=0), {"k": K}, peak=peak)
    assert r.success
    w = 2 * np.pi * F_HZ / 1000
    opt = resonator_optimum(m=M, b=B, k=K, m_act=MA, k_act=KA, amplitude=1.0, omega=w, knots=N)
    # the peak over 80 knots of a sinusoid is within cos(pi/80) of its amplitude
    tol = 3e-2 if peak == "epigraph" else 5e-2
    np.testing.assert_allclose(r.params["tau1"], opt["tau1"], rtol=tol)


def test_free_spring_tunes_the_system_to_resonance():
    tau1 = 1.3
    r = _solve(Weights(power=0, peak=0, rms=1, dy=0), {"tau1": tau1})
    assert r.success
    w = 2 * np.pi * F_HZ / 1000
    opt = resonator_optimum(
        m=M, b=B, k=K, m_act=MA, k_act=KA, amplitude=1.0, omega=w, knots=N, tau1_fixed=tau1
    )
    np.testing.assert_allclose(r.params["k"], opt["k_resonant"], rtol=1e-6)
    np.testing.assert_allclose(
        r.metrics["peak_actuator_force_mN"], opt["peak_force_resonant"], rtol=2e-3
    )
