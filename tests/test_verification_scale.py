"""Verification of an output whose cycle mean is zero: errors relative to the output's scale.

The model: an actuated coordinate x [mm] (spring k to ground, damper c) carries a passive y [mm]
through a hardening spring ky (y - x)^2 / 2 + k3 (y - x)^4 / 4; the output ``tip_y = y`` is a
lateral position that oscillates symmetrically about zero. Its predicted mean is round-off
(~1e-18 mm) and the simulated one integration error (~1e-12 mm): compared with the mean, the
error is 100 % or more; compared with the output's amplitude, it is nothing.

Known answer for a wrong prediction: adding a constant u0 [mN] to the optimal actuator force
(linear transmission x = tau1 x_act, so a force u0 / tau1 on x) shifts the whole orbit by
s = u0 / (tau1 k) (both x and y: the coupling sees only y - x), so the simulated mean of tip_y is
s while the prediction says 0, and the amplitudes do not change.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from templatedesign import (
    Actuator,
    CubicTransmission,
    DesignProblem,
    DesignSpec,
    ModelBuilder,
    ModelError,
    Structure,
    sinusoid_template,
)
from templatedesign.verify.verification import verify_design

N = 40
TAU1 = 0.5
TOL = 0.05  # the default relative tolerance


def lateral(**output_options):
    d0 = 1000.0 / (200.0 * N)
    b = ModelBuilder("lateral_tip")
    x = b.coordinate("x", unit="mm", actuated=True)
    y = b.coordinate("y", unit="mm")
    k = b.parameter("k", initial=50.0, lower=1.0, upper=1e4, unit="mN/mm", scale=50.0)
    ky = b.parameter("ky", initial=20.0, lower=1.0, upper=1e3, unit="mN/mm", scale=20.0)
    b.parameter("delta", initial=d0, lower=d0, upper=d0, unit="ms", scale=d0)
    m = b.constant("m", 10.0, unit="mg", positive=True)
    my = b.constant("my", 3.0, unit="mg", positive=True)
    k3 = b.constant("k3", 40.0, unit="mN/mm^3", lower=0.0)
    c = b.constant("c", 2.0, unit="mN ms/mm", lower=0.0)
    cy = b.constant("cy", 0.5, unit="mN ms/mm", lower=0.0)
    b.kinetic_energy(m * x.dq**2 / 2 + my * y.dq**2 / 2)
    b.potential_energy(k * x.q**2 / 2 + ky * (y.q - x.q) ** 2 / 2 + k3 * (y.q - x.q) ** 4 / 4)
    b.dissipation(c * x.dq**2 / 2 + cy * y.dq**2 / 2)
    b.output("tip_y", y.q, unit="mm", **output_options)
    tr = CubicTransmission(TAU1, 0.0)
    b.actuator("x", Actuator(max_displacement=30.0, force_scale=1.0, transmission=tr))
    b.time_scale("delta")
    return b.build()


@pytest.fixture(scope="module")
def solved():
    model = lateral()
    template = sinusoid_template(("x", "y"), [0.8, 1.0], [0.0, -0.3], knots=N)
    res = DesignProblem(model, Structure(knots=N)).solve(
        DesignSpec(template=template), evaluate_initial=False
    )
    assert res.success
    return model, res


def _offset(res, u0: float):
    traj = dict(res.trajectory)
    traj["u"] = np.asarray(traj["u"]) + u0
    return dataclasses.replace(res, trajectory=traj, verification=None)


def _shift(res, u0: float) -> float:
    """Closed-form shift of the orbit under a constant extra force u0 [mm]."""
    return u0 / (TAU1 * res.params["k"])


def test_zero_mean_output_verifies_against_its_amplitude(solved):
    model, res = solved
    v = res.verification
    assert v.ok, v.message
    tip = np.asarray(res.trajectory["outputs"]["tip_y"])
    assert abs(np.mean(tip)) < 1e-12 * np.ptp(tip)  # the mean really is zero
    assert v.scales["mean_tip_y"] == pytest.approx(np.ptp(tip) / 2, rel=1e-12)
    assert v.tolerances["mean_tip_y"] == pytest.approx(TOL * np.ptp(tip) / 2, rel=1e-12)
    assert v.relative_errors["mean_tip_y"] < 1e-6
    # the amplitudes keep their meaning: relative to the predicted amplitude
    amp = v.predicted["amplitude_y"]
    assert v.scales["amplitude_y"] == amp
    assert v.relative_errors["amplitude_y"] == pytest.approx(
        abs(v.simulated["amplitude_y"] - amp) / amp, rel=1e-12
    )
    assert "scales" in v.to_dict() and "tolerances" in v.to_dict()


def test_a_wrong_prediction_of_a_zero_mean_output_fails(solved):
    model, res = solved
    scale = res.verification.scales["mean_tip_y"]
    u_fail = 2.0 * TOL * scale * TAU1 * res.params["k"]  # shifts the orbit by 2 tolerances
    v = verify_design(model, _offset(res, u_fail))
    assert v.simulated["mean_tip_y"] == pytest.approx(_shift(res, u_fail), rel=1e-3)
    assert v.simulated["amplitude_y"] == pytest.approx(v.predicted["amplitude_y"], rel=0.02)
    assert not v.ok
    assert "mean_tip_y off by" in v.message and "of its scale" in v.message
    assert v.relative_errors["mean_tip_y"] == pytest.approx(2 * TOL, rel=2e-3)
    # half a tolerance of shift passes: the error is measured against the output's size
    v_ok = verify_design(model, _offset(res, u_fail / 4))
    assert v_ok.ok, v_ok.message


def test_declared_scale_sets_the_comparison(solved):
    _model, res = solved
    scale = res.verification.scales["mean_tip_y"]
    u0 = 2.0 * TOL * scale * TAU1 * res.params["k"]
    v = verify_design(lateral(scale=10 * scale), _offset(res, u0))  # a 10x larger declared size
    assert v.scales["mean_tip_y"] == pytest.approx(10 * scale)
    assert v.ok, v.message


def test_output_left_out_or_with_an_absolute_tolerance(solved):
    _model, res = solved
    u0 = 1.0  # [mN]
    s = _shift(res, u0)
    v = verify_design(lateral(verify=False), _offset(res, u0))
    assert "mean_tip_y" not in v.relative_errors and v.ok, v.message
    strict = verify_design(lateral(verify_atol=0.5 * s), _offset(res, u0))
    assert not strict.ok and "absolute tolerance" in strict.message
    assert strict.tolerances["mean_tip_y"] == 0.5 * s
    loose = verify_design(lateral(verify_atol=2.0 * s), _offset(res, u0))
    assert loose.ok, loose.message


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_verify_atol_must_be_positive(bad):
    with pytest.raises(ModelError, match="verify_atol"):
        lateral(verify_atol=bad)
