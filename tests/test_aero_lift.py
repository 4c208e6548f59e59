"""One quasi-steady lift: the wing model's ``lift`` output and the Fig. 6 estimate share it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from templatedesign.models import PRESETS, flapping_wing
from templatedesign.models.robobee.aero import (
    DEFAULT_AERO,
    AeroModel,
    SinusoidalCoefficients,
    quasi_steady_forces,
)
from templatedesign.models.robobee.kinematics.lift_power import _inverse_cubic, predict_lift_power
from templatedesign.models.robobee.kinematics.presets import WING_PRESETS
from templatedesign.models.robobee.variants import VARIANTS

DATA = Path(__file__).parent / "data"
RHO, R2 = 1.225e-3, 0.551  # DESIGN.md 3


class Flat(AeroModel):
    """C_L = c sin(alpha) cos(alpha) (not a dataclass: unhashable-safe path), constant C_D."""

    def __init__(self, c):
        self.c = c

    __hash__ = None  # type: ignore[assignment]

    def coefficients(self, alpha):
        return self.c * sp.sin(alpha) * sp.cos(alpha), sp.Integer(2)


def cycle(n=400, a=0.6, p=0.9, f=150.0):
    """Ideal stroke and a hinge that leads by a quarter cycle plus a little (non-trivial lift)."""
    w = 2 * np.pi * f / 1000
    th = 2 * np.pi * np.arange(n) / n
    return a * np.sin(th), a * w * np.cos(th), -p * np.cos(th + 0.3), f


def hand_lift(dphi, psi, area, length, cl_max):
    """The blade-element lift written out (DESIGN.md 3), independently of the package."""
    alpha = np.pi / 2 - psi
    return (
        0.5 * RHO * area * length**2 * R2**2 * dphi**2 * cl_max * np.sin(2 * alpha) * np.sign(-dphi)
    )


def test_symbolic_and_numeric_forces_agree():
    d, s = sp.symbols("d s", real=True)
    geo = dict(wing_area=54.4, wing_length=17.0, air_density=RHO, r2=R2, aero=DEFAULT_AERO)
    lift_s, drag_s = quasi_steady_forces(d, s, **geo)
    phi, dphi, psi, _ = cycle()
    lift_n, drag_n = quasi_steady_forces(dphi, psi, **geo)
    f = sp.lambdify((d, s), (lift_s, drag_s), "numpy")
    np.testing.assert_allclose(f(dphi, psi), (lift_n, drag_n), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(lift_n, hand_lift(dphi, psi, 54.4, 17.0, 1.8), rtol=1e-13)
    cd = 1.9 - 1.5 * np.cos(2 * (np.pi / 2 - psi))
    np.testing.assert_allclose(drag_n, 0.5 * RHO * 54.4 * 17.0**2 * R2**2 * dphi**2 * cd)


@pytest.mark.parametrize("aero, factor", [(SinusoidalCoefficients(CLmax=2.7), 1.5),
                                          (Flat(1.8 * 0.5), 0.25)])  # fmt: skip
def test_other_aero_scales_the_prediction(aero, factor):
    phi, dphi, psi, f = cycle()
    geo = dict(frequency_hz=f, wing_area_mm2=54.4, wing_length_mm=17.0, tau1=2.0,
               actuator_force_amplitude_mN=75.0)  # fmt: skip
    base = predict_lift_power(phi, dphi, psi, **geo)
    other = predict_lift_power(phi, dphi, psi, aero=aero, **geo)
    # Flat: 0.9 sin a cos a = 0.45 sin 2a = 1/4 of 1.8 sin 2a
    assert other.predicted_lift_mN == pytest.approx(factor * base.predicted_lift_mN, rel=1e-12)
    assert other.predicted_power_mW == base.predicted_power_mW
    assert base.predicted_lift_mN == pytest.approx(
        np.mean(hand_lift(dphi, psi, 54.4, 17.0, 1.8)), rel=1e-12
    )
    assert predict_lift_power(phi, dphi, psi, cl_max=2.7, **geo) == predict_lift_power(
        phi, dphi, psi, aero=SinusoidalCoefficients(CLmax=2.7), **geo
    )
    with pytest.raises(ValueError, match="not both"):
        predict_lift_power(phi, dphi, psi, cl_max=2.7, aero=aero, **geo)


def test_fig6_points_follow_the_aero_model():
    from templatedesign.reproduce import fig6
    from templatedesign.reproduce.manifest import load_manifest

    found = load_manifest().find(DATA)
    base, _ = fig6.measured_rows(found)
    scaled, _ = fig6.measured_rows(found, aero=SinusoidalCoefficients(CLmax=1.8 * 1.25))
    assert len(base) == len(scaled) > 10
    for a, b in zip(base, scaled, strict=True):
        assert b["lift_mg"] == pytest.approx(1.25 * a["lift_mg"], rel=1e-12)
        assert b["power_mW"] == a["power_mW"]


@pytest.mark.parametrize("aero", [None, SinusoidalCoefficients(CLmax=1.2), Flat(3.0)])
def test_model_lift_output_equals_fig6_prediction(aero):
    """At the same kinematics the model's ``lift`` output and the estimate agree."""
    model = flapping_wing("sdab", aero=aero)
    assert model.family.aero is (aero or DEFAULT_AERO)
    p = model.initial_params()
    phi, dphi, psi, f = cycle()
    q = np.stack([phi, psi], axis=1)
    dq = np.stack([dphi, np.gradient(psi)], axis=1)  # the lift does not depend on dpsi
    model_lift = float(np.mean(model.output("lift", q, dq, p)))
    area, length = p["Aw"], p["Aw"] / np.sqrt(p["cbar2"])
    est = predict_lift_power(
        phi, dphi, psi, frequency_hz=f, wing_area_mm2=area, wing_length_mm=length,
        tau1=p["tau1"], aero=model.family.aero,
    )  # fmt: skip
    assert est.predicted_lift_mN == pytest.approx(model_lift, rel=1e-12)
    if aero is None:
        assert model_lift == pytest.approx(np.mean(hand_lift(dphi, psi, area, length, 1.8)))


def test_fig6_design_rows_use_the_models_aero():
    from templatedesign.reproduce import fig6
    from templatedesign.verify.simulate import simulate

    lifts = []
    for aero in (None, SinusoidalCoefficients(CLmax=3.6)):
        model = flapping_wing("sdab", aero=aero)
        p0 = model.initial_params()
        ss, _ = simulate(model, p0, frequency_hz=160.0, amplitude=75.0)
        model_lift = float(np.mean(ss.outputs["lift"]))
        row = fig6._design_row("initial", "sdab", model, p0, ss.q, ss.dq, ss.u,
                                            ss.period, 0.417, model_lift=model_lift)  # fmt: skip
        assert row["lift_mg"] == pytest.approx(row["model_lift_mg"], rel=1e-10)
        lifts.append(row["lift_mg"])
    # the aerodynamic model changes the model's motion and lift, and the prediction with them
    assert lifts[1] != pytest.approx(lifts[0], rel=1e-3)


def test_inverse_cubic_is_the_exact_root():
    for tau1, tau2, q in [(2.0, 0.0, 0.5), (1.8, 3.6, 0.6), (1.8, 3.6, 1e-6), (3.0, -1.0, 1.5)]:
        x = _inverse_cubic(q, tau1, tau2)
        roots = np.roots([tau2 / 3, 0.0, tau1, -q]) if tau2 else np.array([q / tau1])
        real = roots[np.abs(roots.imag) < 1e-9].real
        assert x == pytest.approx(real[real >= 0].min(), rel=1e-12)
    with pytest.raises(ValueError, match="no actuator displacement"):
        _inverse_cubic(3.5, 3.0, -1.0)  # the largest stroke is tau(sqrt 3) = 2 sqrt 3 = 3.46


def test_wing_presets_are_the_model_presets():
    for name in ("sdab", "sdab-nonlinear", "bigbee"):
        w, v = WING_PRESETS[name], VARIANTS[name]
        init = v.params()
        assert w.wing_area_mm2 == init["Aw"]
        assert w.wing_length_mm == pytest.approx(init["Aw"] / np.sqrt(init["cbar2"]), rel=1e-15)
        assert (w.tau1, w.tau2) == (init["tau1"], init["tau2"])
        assert w.actuator_force_amplitude_mN == PRESETS[v.preset]["force_amplitude"]
    # paper Table I
    assert WING_PRESETS["sdab"].wing_length_mm == pytest.approx(17.0)
    assert WING_PRESETS["bigbee"].wing_length_mm == pytest.approx(25.5)
    assert (WING_PRESETS["sdab-nonlinear"].tau1, WING_PRESETS["sdab-nonlinear"].tau2) == (1.8, 3.6)
