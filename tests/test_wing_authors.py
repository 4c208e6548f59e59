"""The flapping wing's options for the authors' formulation: frozen aerodynamic moment arms and the
calibration of the linear lift form's alpha."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from templatedesign.errors import ModelError
from templatedesign.models import flapping_wing
from templatedesign.models.robobee.aero import DEFAULT_AERO, quasi_steady_forces
from templatedesign.models.robobee.family import MG_PER_MN
from templatedesign.models.robobee.wing import WING_CONSTANTS

R1, R_CP, R2, RHO = (WING_CONSTANTS[k] for k in ("r1", "r_cp", "r2", "rho_air"))


def _forces(model):
    """The model's generalised aerodynamic forces Q(q, dq, p) as a NumPy function."""
    args = [*model.q_symbols, *model.dq_symbols, *model.p_symbols]
    f = sp.lambdify(args, model.generalised_force_vector, "numpy")
    return lambda state, p: np.array(f(*state, *model.param_vector(p)), dtype=float)


STATES = [(0.3, 0.5, -2.0, 1.0), (-0.6, -1.1, 1.4, -3.0), (0.1, 0.9, 0.7, 0.2)]


@pytest.mark.parametrize("preset", ["sdab", "bigbee"])
def test_frozen_arms_give_the_same_forces_at_the_initial_design(preset):
    free, frozen = flapping_wing(preset), flapping_wing(preset, frozen_aero_arms=1)
    p0 = free.initial_params()
    qf, qz = _forces(free), _forces(frozen)
    for s in STATES:
        np.testing.assert_allclose(qz(s, p0), qf(s, p0), rtol=1e-12, atol=0)


def test_frozen_arms_scale_the_torques_by_the_initial_arms():
    """Away from the initial design the stroke torque of the frozen model is the design's times
    L_w0 / L_w (spanwise arm r1 L_w), the hinge torque times cbar0 / cbar (chordwise arm r_cp cbar);
    and both equal the blade-element force of the design at the initial arms, written out."""
    free, frozen = flapping_wing("sdab"), flapping_wing("sdab", frozen_aero_arms=1)
    p0 = free.initial_params()
    cbar0 = math.sqrt(p0["cbar2"])
    L0 = p0["Aw"] / cbar0
    qf, qz = _forces(free), _forces(frozen)
    for cbar2, aw in ((2.0 * p0["cbar2"], 1.5 * p0["Aw"]), (0.6 * p0["cbar2"], 0.9 * p0["Aw"])):
        p = {**p0, "cbar2": cbar2, "Aw": aw, "tau1": 2.0, "mw": 1.0}
        cbar, L = math.sqrt(cbar2), aw / math.sqrt(cbar2)
        for s in STATES:
            phi, psi, dphi, _ = s
            ratio = qz(s, p) / qf(s, p)
            np.testing.assert_allclose(ratio, [L0 / L, cbar0 / cbar], rtol=1e-12)
            lift, drag = quasi_steady_forces(
                dphi, psi, wing_area=aw, wing_length=L, air_density=RHO, r2=R2, aero=DEFAULT_AERO
            )
            hand = [
                -R1 * L0 * drag * np.sign(dphi),
                R_CP * cbar0 * (np.sin(psi) * lift - np.cos(psi) * drag * np.sign(dphi)),
            ]
            np.testing.assert_allclose(qz(s, p), hand, rtol=1e-12)


def test_frozen_arms_default_off_and_checked():
    assert flapping_wing("sdab", frozen_aero_arms=0).content_hash == flapping_wing().content_hash
    assert flapping_wing("sdab", frozen_aero_arms=1).content_hash != flapping_wing().content_hash
    with pytest.raises(ModelError, match="frozen_aero_arms"):
        flapping_wing("sdab", frozen_aero_arms=0.5)


def _mean_lift(model, template, p, delta):
    """Mean lift [mN] of the template played with knot time ``delta`` [ms] (model output)."""
    dq = template.qp / delta
    return float(model.output("lift", template.q, dq, {**p, "delta": delta}).mean())


def test_alpha_calibration_takes_the_lift_at_the_given_knot_time():
    """alpha = (A_w0 / delta0) sqrt(min_lift / lift_L * AR0 / AR_min) with lift_L the template's
    lift at knot time delta_L (default delta0); checked against the lift output itself."""
    model = flapping_wing("sdab")
    fam = model.family
    template = fam.template(model, {}, knots=80)
    p0 = model.initial_params()
    d0, d_l = p0["delta"], 1000.0 / (80 * 160.0)
    lift0 = _mean_lift(model, template, p0, d0)
    data = {"min_lift_mg": 180.0, "ar_min": 4.0}
    opts = {"lift": "linear"}

    def alpha(extra):
        out = fam.prepare(
            model,
            {**data, **extra},
            initial=p0,
            initial_output_means=lambda: {"lift": lift0},
            options=opts,
        )
        return out["min_lift_alpha"]

    ar0 = p0["Aw"] / p0["cbar2"]
    ours = p0["Aw"] / d0 * math.sqrt(180.0 / (lift0 * MG_PER_MN) * ar0 / 4.0)
    assert alpha({}) == pytest.approx(ours, rel=1e-14)
    assert alpha({"min_lift_calibration_delta": 0.0}) == alpha({})
    lift_l = _mean_lift(model, template, p0, d_l)  # the 160 Hz lift, from the output directly
    authors = p0["Aw"] / d0 * math.sqrt(180.0 / (lift_l * MG_PER_MN) * ar0 / 4.0)
    assert alpha({"min_lift_calibration_delta": d_l}) == pytest.approx(authors, rel=1e-12)
    assert authors / ours == pytest.approx(d_l / d0, rel=1e-12)  # 1.031 for the SDAB
