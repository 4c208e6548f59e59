"""The aerodynamic models as a choice: Dickinson's curves at published angles, the angle
convention (lift upward in both half-strokes), the registry, and the config key ``model.aero``."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from templatedesign.errors import ConfigError, ModelError
from templatedesign.models import flapping_wing
from templatedesign.models.robobee.aero import (
    DEFAULT_AERO,
    Dickinson1999Coefficients,
    SinusoidalCoefficients,
    _fitted_forces,
    quasi_steady_forces,
)
from templatedesign.models.robobee.aero_choice import AERO_MODELS, aero_model
from templatedesign.models.robobee.blade_element import BladeElement

RHO, R2 = 1.225e-3, 0.551
GEO = dict(wing_area=54.4, wing_length=17.0, air_density=RHO, r2=R2)


def dickinson_by_hand(alpha_deg):
    """The published fit (Dickinson, Lehmann & Sane 1999), alpha in degrees, written out."""
    cl = 0.225 + 1.58 * math.sin(math.radians(2.13 * alpha_deg - 7.20))
    cd = 1.92 - 1.55 * math.cos(math.radians(2.04 * alpha_deg - 9.82))
    return cl, cd


@pytest.mark.parametrize(
    "alpha_deg, cl, cd",
    [
        # by hand: 0.225 + 1.58 sin(-7.2 deg), 1.92 - 1.55 cos(-9.82 deg)
        (0.0, 0.225 - 1.58 * 0.12533323356430426, 1.92 - 1.55 * 0.9853484241266427),
        # 0.225 + 1.58 sin(88.65 deg), 1.92 - 1.55 cos(81.98 deg)
        (45.0, 0.225 + 1.58 * 0.9997224302180006, 1.92 - 1.55 * 0.1395187612396739),
        # 0.225 + 1.58 sin(184.5 deg), 1.92 - 1.55 cos(173.78 deg)
        (90.0, 0.225 - 1.58 * 0.07845909572784482, 1.92 + 1.55 * 0.9941132045189992),
    ],
)
def test_dickinson_curves_at_published_angles(alpha_deg, cl, cd):
    got_cl, got_cd = Dickinson1999Coefficients().evaluate(math.radians(alpha_deg))
    assert float(got_cl) == pytest.approx(cl, abs=1e-12)
    assert float(got_cd) == pytest.approx(cd, abs=1e-12)
    assert (cl, cd) == pytest.approx(dickinson_by_hand(alpha_deg), abs=1e-12)


def test_dickinson_peak_lift_near_45_degrees():
    a = np.radians(np.linspace(0, 90, 90001))
    cl, cd = Dickinson1999Coefficients().evaluate(a)
    peak = math.degrees(a[np.argmax(cl)])
    assert peak == pytest.approx((90 + 7.20) / 2.13, abs=1e-3)  # sin argument at 90 deg
    assert cl.max() == pytest.approx(0.225 + 1.58, abs=1e-9)
    # least drag where 2.04 alpha = 9.82 deg, the most beyond 90 deg (2.04 alpha = 189.82 deg)
    assert math.degrees(a[np.argmin(cd)]) == pytest.approx(9.82 / 2.04, abs=1e-3)
    assert cd.min() == pytest.approx(1.92 - 1.55, abs=1e-9)
    assert np.all(np.diff(cd[a > math.radians(9.82 / 2.04) + 1e-4]) > 0)


def test_sinusoidal_curves_are_the_papers():
    a = np.linspace(0, np.pi, 7)
    cl, cd = SinusoidalCoefficients().evaluate(a)
    np.testing.assert_allclose(cl, 1.8 * np.sin(2 * a), atol=1e-15)
    np.testing.assert_allclose(cd, 1.9 - 1.5 * np.cos(2 * a), atol=1e-15)


def test_general_convention_equals_the_papers_for_a_plate_symmetric_curve():
    """alpha = pi/2 + sign(dphi) psi and the paper's alpha = pi/2 - psi with sign(-dphi) give the
    same forces for a curve with the flat plate's symmetry (C_L odd, C_D even about pi/2)."""
    rng = np.random.default_rng(3)
    dphi, psi = rng.normal(0, 2, 200), rng.uniform(-1.4, 1.4, 200)
    paper = quasi_steady_forces(dphi, psi, aero=DEFAULT_AERO, **GEO)
    general = _fitted_forces(dphi, psi, 54.4, 17.0, RHO, R2, DEFAULT_AERO, False)
    np.testing.assert_allclose(general, paper, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("dphi", [2.0, -2.0])
def test_dickinson_lift_is_upward_in_both_half_strokes(dphi):
    """The membrane trails the spar (psi of the opposite sign to dphi): alpha = pi/2 - |psi|
    and the lift is + q C_L(alpha) in either half-stroke, the drag q C_D(alpha)."""
    psi = -np.sign(dphi) * np.radians(np.array([10.0, 45.0, 70.0]))
    lift, drag = quasi_steady_forces(np.full(3, dphi), psi, aero=Dickinson1999Coefficients(), **GEO)
    q = 0.5 * RHO * dphi**2 * 54.4 * 17.0**2 * R2**2
    by_hand = np.array([dickinson_by_hand(90.0 - a) for a in (10.0, 45.0, 70.0)])
    assert np.all(lift > 0)
    np.testing.assert_allclose(lift, q * by_hand[:, 0], rtol=1e-12)
    np.testing.assert_allclose(drag, q * by_hand[:, 1], rtol=1e-12)


def test_dickinson_symbolic_and_numeric_forces_agree():
    """The symbolic form (even and odd parts in psi, sign(dphi) outside the sines) is the
    numeric one (the curve at alpha = pi/2 + sign(dphi) psi)."""
    d, s = sp.symbols("d s", real=True)
    aero = Dickinson1999Coefficients()
    sym = quasi_steady_forces(d, s, aero=aero, **GEO)
    f = sp.lambdify((d, s), sym, "numpy")
    rng = np.random.default_rng(5)
    dphi, psi = rng.normal(0, 2, 100), rng.uniform(-1.5, 1.5, 100)
    np.testing.assert_allclose(f(dphi, psi), quasi_steady_forces(dphi, psi, aero=aero, **GEO),
                               rtol=1e-12, atol=1e-15)  # fmt: skip
    # continuous in psi through 0: across 2e-9 rad the lift moves by its slope times 2e-9, where
    # mirroring the curve onto [0, 90 deg] would jump by 2 C_L(90 deg) q (0.2 q)
    lo, hi = (float(f(1.5, x)[0]) for x in (-1e-9, 1e-9))
    q = 0.5 * RHO * 1.5**2 * 54.4 * 17.0**2 * R2**2
    assert abs(hi - lo) < 1e-6 * q


def test_registry_names_and_instances():
    assert list(AERO_MODELS) == ["sinusoidal", "dickinson1999", "blade-element"]
    assert aero_model() is DEFAULT_AERO and aero_model("sinusoidal") is DEFAULT_AERO
    assert aero_model("dickinson1999") == Dickinson1999Coefficients()
    be = aero_model("blade-element", aero_strips=8.0, aero_rotational=0.0)
    assert be == BladeElement(strips=8, rotational=False)
    mine = SinusoidalCoefficients(CLmax=2.0)
    assert aero_model(mine) is mine
    with pytest.raises(ModelError, match="unknown aerodynamic model"):
        aero_model("dickinson")
    with pytest.raises(ModelError, match="belong to the blade-element model"):
        aero_model("dickinson1999", aero_strips=4.0)
    with pytest.raises(ModelError, match="neither 0 nor 1"):
        aero_model("blade-element", aero_added_mass=0.5)


def test_flapping_wing_by_name_and_by_instance():
    by_name = flapping_wing("sdab", aero="dickinson1999")
    by_instance = flapping_wing("sdab", aero=Dickinson1999Coefficients())
    assert by_name.content_hash == by_instance.content_hash
    assert by_name.family.aero == Dickinson1999Coefficients()
    assert by_name.content_hash != flapping_wing("sdab").content_hash
    # the default spelled out is the default
    assert flapping_wing("sdab", aero="sinusoidal").content_hash == flapping_wing().content_hash
    be = flapping_wing("sdab", aero="blade-element", aero_strips=12.0)
    assert be.family.aero.strips == 12


def test_config_takes_the_name_and_refuses_a_wrong_one():
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    cfg = validate({"preset": "sdab", "model": {"aero": "dickinson1999"}}, source="test")
    assert cfg.model["aero"] == "dickinson1999"
    with pytest.raises(ConfigError, match="sinusoidal.*dickinson1999.*blade-element"):
        build(validate({"model": {"aero": "thin-airfoil"}}, source="test"), source="test")
    with pytest.raises(ConfigError, match="number") as err:
        build(validate({"model": {"k_act": "stiff"}}, source="test"), source="test")
    assert "model.k_act" in err.value.where
    bad = validate({"model": {"aero": "dickinson1999", "aero_strips": 8}}, source="test")
    with pytest.raises(ConfigError, match="blade-element"):
        build(bad, source="test")


def test_cli_bad_name_exits_2(capsys):
    from templatedesign.cli import main

    assert main(["optimize", "--preset", "sdab", "--set", "model.aero=vortex", "--json"]) == 2
    err = capsys.readouterr().err
    assert "model.aero" in err and "blade-element" in err
