"""The aerodynamic part of the actuator force (the authors' FD∞), by two independent routes.

1. The blade-element formula in NumPy: the drag magnitude at the centre of pressure acts along the
   stroke direction at the spanwise distance y_cp = r1 L_w, so it loads the stroke by
   -drag sign(dphi) y_cp, which the transmission carries to the actuator times D tau.
2. The model's full inverse dynamics (``Model.actuator_effort``), which are affine in the air
   density: the actuator force at the real density minus the force at a tenth of it, over 0.9.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from templatedesign.models import flapping_wing
from templatedesign.models.robobee.aero import DEFAULT_AERO, quasi_steady_forces
from templatedesign.models.robobee.family import aero_actuator_force
from templatedesign.models.robobee.wing import WING_CONSTANTS


def _motion(n=64, seed=3):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    q = np.column_stack([0.7 * np.sin(t) + 0.05 * rng.standard_normal(n), 1.1 * np.cos(t)])
    dq = np.column_stack([0.9 * np.cos(t), -1.3 * np.sin(t) + 0.1 * rng.standard_normal(n)])
    ddq = np.column_stack([-0.9 * np.sin(t), -1.3 * np.cos(t)])
    return q, dq, ddq


def _by_formula(params, q, dq):
    cbar = math.sqrt(params["cbar2"])
    Lw = params["Aw"] / cbar
    _, drag = quasi_steady_forces(
        dq[:, 0],
        q[:, 1],
        wing_area=params["Aw"],
        wing_length=Lw,
        air_density=WING_CONSTANTS["rho_air"],
        r2=WING_CONSTANTS["r2"],
        aero=DEFAULT_AERO,
    )
    t1, t2 = params["tau1"], params["tau2"]
    dtau = t1 + t2 * q[:, 0] ** 2 / t1**2
    return dtau * drag * np.sign(dq[:, 0]) * WING_CONSTANTS["r1"] * Lw


@pytest.mark.parametrize("tau2", [0.0, 4.0])
def test_aero_actuator_force_is_the_blade_element_drag_through_the_transmission(tau2):
    model = flapping_wing("sdab")
    params = {**model.initial_params(), "tau2": tau2, "tau1": 2.2, "Aw": 70.0}
    q, dq, _ = _motion()
    fd = aero_actuator_force(model, params, q, dq)
    assert fd.shape == (len(q), 1)
    np.testing.assert_allclose(fd[:, 0], _by_formula(params, q, dq), rtol=1e-10, atol=1e-12)
    # it opposes nothing but drag: positive while the stroke moves forward
    moving = np.abs(dq[:, 0]) > 1e-3
    assert np.all(np.sign(fd[moving, 0]) == np.sign(dq[moving, 0]))


@pytest.mark.parametrize("tau2", [0.0, 3.0])
def test_aero_actuator_force_is_the_density_part_of_the_inverse_dynamics(tau2):
    """(u(rho) - u(rho / 10)) / 0.9 of the model's own inverse dynamics: the actuator force is
    affine in the air density, and the density enters only through the aerodynamic forces."""
    model = flapping_wing("sdab")
    thin = flapping_wing("sdab", rho_air=WING_CONSTANTS["rho_air"] / 10)
    params = {**model.initial_params(), "tau2": tau2}
    q, dq, ddq = _motion(seed=5)
    u = model.actuator_effort(q, dq, ddq, params)[:, 0]
    u0 = thin.actuator_effort(q, dq, ddq, params)[:, 0]
    fd = aero_actuator_force(model, params, q, dq)[:, 0]
    np.testing.assert_allclose((u - u0) / 0.9, fd, rtol=1e-9, atol=1e-10 * np.abs(u).max())
    assert np.abs(fd).max() > 0.05 * np.abs(u).max()  # not a vanishing part


def test_design_result_reports_the_peak_at_its_knots(sdab_result):
    r = sdab_result
    assert r.success
    traj = r.trajectory
    params = {**r.params, "k_phi": r.model.constant_values()["k_phi"]}
    want = np.abs(_by_formula(params, traj["q"], traj["dq"])).max()
    got = r.metrics["peak_aero_actuator_force_mN"]
    assert got == pytest.approx(want, rel=1e-9)
    # a large part of the actuator force at this design, near its resonance
    assert 0.3 * r.metrics["peak_actuator_force_mN"] < got
    # energy: the aerodynamic force's mean power at the actuator (tau2 = 0: D tau (D tau)^-1 = 1)
    # is the stroke's mean aerodynamic power, drag x y_cp x |dphi|, positive
    # tau2 on its lower bound 0 to the solver's tolerance (the reduced path, the default, ends
    # 7e-8 inside the bound, IPOPT on it): the identity below then holds to about that much
    assert r.params["tau2"] == pytest.approx(0.0, abs=1e-6)
    fd = aero_actuator_force(r.model, params, traj["q"], traj["dq"])[:, 0]
    p_act = float(np.mean(fd * traj["v"][:, 0]))
    fd_mag = np.abs(_by_formula(params, traj["q"], traj["dq"]))
    p_aero = float(np.mean(fd_mag / params["tau1"] * np.abs(traj["dq"][:, 0])))
    assert p_act == pytest.approx(p_aero, rel=1e-6)
    assert p_act > 0
