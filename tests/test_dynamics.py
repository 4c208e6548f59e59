"""Forward and inverse dynamics, and the transmission series."""

import numpy as np
import pytest
from helpers import random_designs

from templatedesign.lumped import forward_dynamics
from templatedesign.model import transmission as tr
from templatedesign.models import flapping_wing, resonator


@pytest.mark.parametrize("make", [lambda: flapping_wing("sdab"), resonator])
def test_forward_inverts_inverse_dynamics(make):
    model = make()
    rng = np.random.default_rng(4)
    for d in random_designs(model, rng, 25):
        q = rng.uniform(-1, 1, model.n)
        dq = rng.normal(0, 2, model.n)
        u = rng.normal(0, 50, len(model.actuated_indices))
        ddq = forward_dynamics(model, q, dq, u, d)
        e = model.actuator_effort(q, dq, ddq, d)
        expect = np.zeros(model.n)
        expect[list(model.actuated_indices)] = u
        np.testing.assert_allclose(e, expect, atol=1e-8 * (1 + np.abs(u).max()))


def test_series_expansions_against_exact_inverse():
    tau1, tau2 = 2.0, 3.0
    for qa in (0.05, 0.1, 0.2):
        x = tr.actuator_displacement(qa, tau1, tau2)
        np.testing.assert_allclose(tr.tau(x, tau1, tau2), qa, rtol=1e-13)
        # series of eq. (11) (corrected, DESIGN §2.2) are first order in tau2
        assert (
            abs(tr.actuator_displacement_series(qa, tau1, tau2) - x) < 3 * tau2**2 * qa**5 / tau1**7
        )
        dtau_exact = tr.tau_slope(x, tau1, tau2)
        dtau_series = tau1 + tau2 * qa**2 / tau1**2
        assert abs(dtau_series - dtau_exact) < 2 * tau2**2 * qa**4 / tau1**5
        assert (
            abs((1 / tau1 - tau2 * qa**2 / tau1**4) - 1 / dtau_exact)
            < 3 * tau2**2 * qa**4 / tau1**7
        )


def test_paper_linearised_displacement_is_exact_cubic_limit():
    xm, qa_max = 0.3, np.radians(45)
    tau10 = qa_max / xm
    for tau1 in (1.8, 2.2, 2.6):
        tau2_line = 3 * (tau10 - tau1) / xm**2  # eq. (25), the boundary
        if tau2_line < 0:
            continue
        np.testing.assert_allclose(
            tr.actuator_displacement(qa_max, tau1, tau2_line), xm, rtol=1e-12
        )


def test_linear_resonator_steady_state_matches_frequency_response():
    from templatedesign.verify.simulate import simulate

    m, b, k, ma, ka = 10.0, 2.0, 100.0, 2.0, 50.0
    model = resonator(m=m, b=b, k=k, m_act=ma, k_act=ka)
    tau1 = 1.7
    for f_hz in (300.0, 500.0, 700.0):
        w = 2 * np.pi * f_hz / 1000
        U = 10.0
        Z = (tau1 * k + ka / tau1) - (tau1 * m + ma / tau1) * w**2 + 1j * tau1 * b * w
        ss, met = simulate(model, {"tau1": tau1, "tau2": 0.0}, frequency_hz=f_hz, amplitude=U)
        assert ss.converged
        # amplitude read off 320+ samples per period: sampling error below (pi/320)^2 / 2
        np.testing.assert_allclose(met["amplitude_x"], U / abs(Z), rtol=1e-4)
