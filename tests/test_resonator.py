"""The resonator's optimal transmission against its closed form (see models/resonator.py)."""

import numpy as np
import pytest

from templatedesign.cycle.template import sinusoid_template
from templatedesign.design.settings import Structure, Weights
from templatedesign.design.solve import optimize_design
from templatedesign.models import resonator, resonator_optimum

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


def _two_resonators():
    """Two uncoupled resonators, each driven by its own actuator and transmission."""
    from templatedesign.model.builder import ModelBuilder
    from templatedesign.model.declarations import Actuator, CubicTransmission

    d0 = 1000.0 / (F_HZ * N)
    bld = ModelBuilder("two_resonators")
    xs = [bld.coordinate(n, unit="mm", actuated=True) for n in ("x1", "x2")]
    for n in ("a", "b"):
        bld.parameter(f"tau1{n}", initial=1.0, lower=0.02, upper=50.0, unit="-", scale=1.0)
        bld.parameter(f"tau2{n}", initial=0.0, lower=0.0, upper=10.0, unit="1/mm^2", scale=1.0)
    bld.parameter("delta", initial=d0, lower=d0, upper=d0, unit="ms", scale=d0)
    bld.constant("m_act", MA, unit="mg")
    bld.constant("k_act", KA, unit="mN/mm")
    bld.kinetic_energy(sum(m * x.dq**2 / 2 for m, x in zip(TWO_M, xs, strict=True)))
    bld.potential_energy(sum(k * x.q**2 / 2 for k, x in zip(TWO_K, xs, strict=True)))
    bld.dissipation(sum(b * x.dq**2 / 2 for b, x in zip(TWO_B, xs, strict=True)))
    for x, n in zip(("x1", "x2"), ("a", "b"), strict=True):
        bld.actuator(
            x,
            Actuator(
                mass="m_act",
                stiffness="k_act",
                max_displacement=100.0,
                force_scale=KA,
                transmission=CubicTransmission(f"tau1{n}", f"tau2{n}"),
            ),
        )
    bld.time_scale("delta")
    return bld.build()


TWO_M, TWO_B, TWO_K, TWO_X = (10.0, 4.0), (2.0, 1.0), (100.0, 60.0), (1.0, 0.5)


def test_two_actuators_each_match_their_closed_form():
    """Uncoupled loads: each actuator's optimal transmission is its own resonator's."""
    model = _two_resonators()
    tpl = sinusoid_template(["x1", "x2"], list(TWO_X), knots=N)
    r = optimize_design(
        model,
        tpl,
        structure=Structure(knots=N),
        weights=Weights(power=0, peak=0, rms=1, dy=0),
        fixed={"tau2a": 0.0, "tau2b": 0.0},
    )
    assert r.success and r.verification.ok
    w = 2 * np.pi * F_HZ / 1000
    for j, n in enumerate("ab"):
        opt = resonator_optimum(
            m=TWO_M[j],
            b=TWO_B[j],
            k=TWO_K[j],
            m_act=MA,
            k_act=KA,
            amplitude=TWO_X[j],
            omega=w,
            knots=N,
        )
        np.testing.assert_allclose(r.params[f"tau1{n}"], opt["tau1"], rtol=1e-6)

    from templatedesign.present.plots import plot_cycle

    labels = [ax.get_ylabel() for ax in plot_cycle(model, r).axes]
    assert labels == [
        "x1 [mm]",
        "x2 [mm]",
        "actuator force, x1 [mN]",
        "actuator force, x2 [mN]",
        "actuator power, x1 [mW]",
        "actuator power, x2 [mW]",
    ]
