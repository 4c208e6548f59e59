"""The blade-element model: strip integrals against closed forms, the added mass against Whitney &
Wood's explicit force, the energy balance of every aerodynamic model in simulation, and the
Fig. 6 prediction through the same strip sum."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from templatedesign.cycle.energy import loss_power
from templatedesign.models import flapping_wing
from templatedesign.models.robobee.aero import Dickinson1999Coefficients
from templatedesign.models.robobee.blade_element import (
    DEFAULT_STRIPS,
    BladeElement,
    beta_chord_strips,
    strip_moment,
)
from templatedesign.models.robobee.family import MG_PER_MN
from templatedesign.models.robobee.kinematics import predict_lift_power
from templatedesign.verify.simulate import PeriodicDrive, periodic_steady_state

OFF = dict(rotational=False, added_mass=False, rotational_damping=False, moving_cop=False)


def uniform(n):
    return tuple(((i + 0.5) / n, 1.0, 1.0 / n) for i in range(n))


@pytest.mark.parametrize(
    "b, exact, slopes", [(0, 1.0, 0), (1, 1 / 2, 0), (2, 1 / 3, 2), (3, 1 / 4, 3)]
)
def test_uniform_chord_moments_converge_at_second_order(b, exact, slopes):
    """sum r^b dr over midpoint strips -> int_0^1 r^b dr = 1/(b+1); the error falls 4x per
    halving of the strips (exactly -(f'(1) - f'(0)) h^2 / 24)."""
    errs = [strip_moment(uniform(n), 1, b) - exact for n in (10, 20, 40)]
    assert errs[-1] == pytest.approx(-slopes / 24 / 40**2, abs=1e-15)  # f'(1) - f'(0) = slopes
    if b >= 2:
        assert errs[0] / errs[1] == pytest.approx(4.0, rel=1e-9)
        assert errs[1] / errs[2] == pytest.approx(4.0, rel=1e-9)


def test_beta_chord_has_the_moments_it_is_built_for():
    """Mean chord cbar (sum c dr = 1), first moment r1 and second moment r2^2 as N grows."""
    r1, r2 = 0.49, 0.551
    errs = []
    for n in (100, 400, 1600):
        s = beta_chord_strips(n, r1, r2)
        assert strip_moment(s, 1, 0) == pytest.approx(1.0, abs=1e-14)
        errs.append((abs(strip_moment(s, 1, 1) - r1), abs(strip_moment(s, 1, 2) - r2**2)))
    assert errs[-1][0] < 1e-4 and errs[-1][1] < 1e-4
    assert errs[0][1] > 2 * errs[1][1] > 4 * errs[2][1]  # converging (order > 1)


def state(model):
    p = model.initial_params()
    cbar = math.sqrt(p["cbar2"])
    return p, cbar, p["Aw"] / cbar


def test_translational_and_rotational_lift_of_a_uniform_chord():
    """Uniform chord c = cbar, N strips: lift = (1/2) rho dphi^2 C_L cbar L^3 / 3 (translational,
    int r^2 c dr) and - pi 3/4 rho |dphi| dpsi cbar^2 L^2 / 2 sin psi (rotational, int r c^2 dr),
    to the midpoint rule's 1/(4 N^2)."""
    rho = 1.225e-3
    q = np.array([[0.3, 0.6]])
    dq = np.array([[-2.5, 4.0]])
    for n, tol in ((50, 1.1e-4), (400, 1.6e-6)):
        be = BladeElement(chord_strips=uniform(n), **OFF)
        m = flapping_wing("sdab", aero=be)
        p, cbar, L = state(m)
        cl = 0.225 + 1.58 * math.sin(math.radians(2.13 * (90 - math.degrees(0.6)) - 7.2))
        want = 0.5 * rho * 2.5**2 * cl * cbar * L**3 / 3
        got = float(m.output("lift", q, dq, p)[0])
        assert got == pytest.approx(want, rel=tol)
        rot = flapping_wing(
            "sdab", aero=BladeElement(chord_strips=uniform(n), **{**OFF, "rotational": True})
        )
        extra = float(rot.output("lift", q, dq, p)[0]) - got
        want_rot = -math.pi * 0.75 * rho * 2.5 * 4.0 * cbar**2 * L**2 / 2 * math.sin(0.6)
        assert extra == pytest.approx(want_rot, rel=1e-12)  # int r c^2 dr: exact for midpoint


def whitney_wood_added_mass(strips, cbar, L, rho, q, dq, ddq):
    """Generalised forces (stroke, hinge) of the added mass strip by strip, written out.

    Whitney & Wood's normal force on a strip, - (pi/4) rho c^2 times the normal acceleration of
    the mid-chord, ``(pi/4) rho c^2 [r (ddphi sin psi_W + dphi dpsi_W cos psi_W) + c/2 ddpsi]``
    with their pitch angle from the stroke plane psi_W = pi/2 - psi, acting at the mid-chord along
    the chord normal n = (cos psi, -sin psi); the pitch moment of the fluid's inertia about the
    mid-chord, - (pi/128) rho c^4 ddpsi; and what Kirchhoff's equations add to these and Whitney
    & Wood leave out: the chordwise force m_a dpsi w and the Munk moment m_a v_n v_c (w = -v_n the
    mid-chord's normal speed, v_c = r dphi sin psi the chordwise one).
    """
    phi, psi = q
    dphi, dpsi = dq
    ddphi, ddpsi = ddq
    psi_w, dpsi_w = math.pi / 2 - psi, -dpsi
    Q = np.zeros(2)
    for r_hat, c_hat, dr_hat in strips:
        r, c, dr = r_hat * L, c_hat * cbar, dr_hat * L
        m = math.pi / 4 * rho * c**2 * dr
        inertia = math.pi / 128 * rho * c**4 * dr
        d = c / 2
        f_n = m * (r * (ddphi * math.sin(psi_w) + dphi * dpsi_w * math.cos(psi_w)) + d * ddpsi)
        w = r * dphi * math.cos(psi) + d * dpsi
        v_c = r * dphi * math.sin(psi)
        f_c = m * dpsi * w
        moment = -inertia * ddpsi + m * (-w) * v_c
        # virtual velocities of the mid-chord along n and along the chord, per dphi and dpsi
        Q += f_n * np.array([-r * math.cos(psi), -d]) + f_c * np.array([r * math.sin(psi), 0.0])
        Q += np.array([0.0, moment])
    return Q


def test_added_mass_is_whitney_and_woods_force_plus_kirchhoffs_terms():
    strips = beta_chord_strips(12, 0.49, 0.551)
    with_am = flapping_wing(
        "sdab", aero=BladeElement(chord_strips=strips, **{**OFF, "added_mass": True})
    )
    without = flapping_wing("sdab", aero=BladeElement(chord_strips=strips, **OFF))
    p, cbar, L = state(with_am)
    rng = np.random.default_rng(11)
    for _ in range(4):
        q, dq, ddq = rng.uniform(-1, 1, 2), rng.normal(0, 3, 2), rng.normal(0, 30, 2)
        diff = with_am.actuator_effort(q, dq, ddq, p) - without.actuator_effort(q, dq, ddq, p)
        # effort = M ddq + ... - Q: the added mass adds -Q_a (the stroke row through the linear
        # transmission, tau2 = 0: the actuator force is tau1 times the stroke torque)
        got = np.array([diff[0] / p["tau1"], diff[1]])
        want = -whitney_wood_added_mass(strips, cbar, L, 1.225e-3, q, dq, ddq)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * np.abs(want).max())


MODELS = {
    "sinusoidal": {},
    "dickinson1999": {"aero": "dickinson1999"},
    "blade-element": {"aero": "blade-element"},
    "blade-element, fixed centre of pressure": {"aero": "blade-element", "aero_moving_cop": 0.0},
}


@pytest.mark.parametrize("name", list(MODELS))
def test_energy_balance_in_simulation(name):
    """Periodic steady state of the SDAB's initial design at 160 Hz: the mean actuator power is
    the mean aerodynamic power lost plus the hinge damping's, to 1e-6."""
    model = flapping_wing("sdab", **MODELS[name])
    p = model.initial_params()
    ss = periodic_steady_state(
        model, p, PeriodicDrive.sinusoid(75.0, 160.0), min_steps=1280, tol=1e-12
    )
    assert ss.converged
    args = model.q_symbols + model.dq_symbols + model.p_symbols + model.c_symbols
    vel = sp.lambdify(args, model.bake(model.actuator_velocity[model.actuated_indices[0]]))
    cols = [ss.q[:, j] for j in range(model.n)] + [ss.dq[:, j] for j in range(model.n)]
    pv, cv = model.param_vector(p), model.constant_vector(p)
    actuator = float(np.mean(ss.u[:, 0] * np.broadcast_to(vel(*cols, *pv, *cv), ss.t.shape)))
    lost = float(np.mean(loss_power(model)(*cols, *pv, *cv)))
    b_psi = model.constant_values()["b_psi_per_width"] * p["w_hinge"]
    hinge = float(np.mean(b_psi * ss.dq[:, 1] ** 2))
    assert 0 < hinge < lost  # the aerodynamics take the rest, lost - hinge > 0
    assert actuator == pytest.approx(lost, rel=1e-6)


def test_default_strip_count_is_within_a_tenth_of_a_percent():
    from templatedesign.models.robobee.aero_convergence import strip_convergence

    rows = strip_convergence("sdab", strips=(DEFAULT_STRIPS, 2560), samples=80)
    assert abs(rows[0]["lift_error"]) < 1e-3 and abs(rows[0]["force_error"]) < 1e-3


def test_fig6_prediction_is_the_models_lift():
    """predict_lift_power with the blade-element model evaluates the model's lift output's strip
    sum: on a simulated cycle its mean is the mean of the output, with the hinge rate given or
    taken spectrally from the sampled hinge angle."""
    model = flapping_wing("sdab", aero="blade-element")
    p = model.initial_params()
    ss = periodic_steady_state(model, p, PeriodicDrive.sinusoid(75.0, 160.0), min_steps=640)
    c = model.constant_values()
    cbar = math.sqrt(p["cbar2"])
    kw = dict(frequency_hz=1000.0 / ss.period, wing_area_mm2=p["Aw"],
              wing_length_mm=p["Aw"] / cbar, tau1=p["tau1"], air_density_mg_mm3=c["rho_air"],
              r2=c["r2"], aero=model.family.aero)  # fmt: skip
    want = float(np.mean(model.output("lift", ss.q, ss.dq, p))) * MG_PER_MN
    given = predict_lift_power(ss.q[:, 0], ss.dq[:, 0], ss.q[:, 1], dpsi_dt=ss.dq[:, 1], **kw)
    assert given.predicted_lift_mg == pytest.approx(want, rel=1e-12)
    spectral = predict_lift_power(ss.q[:, 0], ss.dq[:, 0], ss.q[:, 1], **kw)
    assert spectral.predicted_lift_mg == pytest.approx(want, rel=1e-3)
    # and not the translational lift alone: the rotational lift is in it
    trans = flapping_wing("sdab", aero=BladeElement(rotational=False))
    assert abs(float(np.mean(trans.output("lift", ss.q, ss.dq, p))) * MG_PER_MN - want) > 1.0


def test_blade_element_refuses_frozen_arms():
    from templatedesign.errors import ModelError

    with pytest.raises(ModelError, match="frozen_aero_arms"):
        flapping_wing("sdab", aero="blade-element", frozen_aero_arms=1.0)


def test_rotational_damping_coefficient_defaults_to_broadside_drag():
    be = BladeElement()
    assert be._crd() == pytest.approx(1.92 - 1.55 * math.cos(math.radians(2.04 * 90 - 9.82)))
    assert be.translational == Dickinson1999Coefficients()


@pytest.mark.slow
@pytest.mark.parametrize("aero", ["dickinson1999", "blade-element"])
def test_sdab_optimum_solves_and_verifies(aero):
    """optimize --preset sdab --set model.aero=NAME: solved, and the simulation of the same
    model agrees with the prediction."""
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem

    built = build(validate({"preset": "sdab", "model": {"aero": aero}}, source="t"), source="t")
    res = DesignProblem(built.model, built.structure).solve(built.spec, verify=True)
    assert res.success, res.message
    assert res.verification is not None and res.verification.ok, res.verification
    assert res.metrics["mean_lift_mg"] == pytest.approx(180.0, rel=1e-4)


def test_moving_centre_of_pressure_and_rotational_damping_hinge_torques():
    """Uniform chord: the hinge torque of the translational force moves with
    x_cp = 0.82 (pi/2 - |psi|)/pi + 0.05 chords (from r_cp = 1/4 when fixed) by
    (x_cp - 1/4) cbar (L sin psi - s D cos psi), with no term from the motion of the point itself;
    the rotational damping adds -(1/2) rho C_rd dpsi |dpsi| cbar^4 L / 4."""
    rho, strips = 1.225e-3, uniform(20)
    s12 = sum(r**2 * dr for r, _, dr in strips)
    fixed = flapping_wing("sdab", aero=BladeElement(chord_strips=strips, **OFF))
    moving = flapping_wing(
        "sdab", aero=BladeElement(chord_strips=strips, **{**OFF, "moving_cop": True})
    )
    damped = flapping_wing(
        "sdab", aero=BladeElement(chord_strips=strips, **{**OFF, "rotational_damping": True})
    )
    p, cbar, L = state(fixed)
    crd = 1.92 - 1.55 * math.cos(math.radians(2.04 * 90 - 9.82))
    for q, dq in (((0.2, 0.7), (-2.0, 3.0)), ((-0.4, -0.5), (1.5, -6.0)), ((0.1, 0.3), (2.5, 1.0))):
        psi, dphi, dpsi = q[1], dq[0], dq[1]
        s = math.copysign(1.0, dphi)
        alpha = math.degrees(math.pi / 2 + s * psi)
        cl, cd = (0.225 + 1.58 * math.sin(math.radians(2.13 * alpha - 7.2)),
                  1.92 - 1.55 * math.cos(math.radians(2.04 * alpha - 9.82)))  # fmt: skip
        k = 0.5 * rho * dphi**2 * cbar * L**3 * s12
        lift, drag = k * cl, k * cd
        x_cp = 0.82 * (math.pi / 2 - abs(psi)) / math.pi + 0.05
        base = fixed.actuator_effort(np.array(q), np.array(dq), np.zeros(2), p)
        got = moving.actuator_effort(np.array(q), np.array(dq), np.zeros(2), p)[1] - base[1]
        # effort = ... - Q: the hinge row changes by -(Q_moving - Q_fixed)
        want = -(x_cp - 0.25) * cbar * (lift * math.sin(psi) - s * drag * math.cos(psi))
        assert got == pytest.approx(want, rel=1e-10)
        got_d = damped.actuator_effort(np.array(q), np.array(dq), np.zeros(2), p)[1] - base[1]
        assert got_d == pytest.approx(
            0.5 * rho * crd * dpsi * abs(dpsi) * cbar**4 * L / 4, rel=1e-10
        )
