"""Templates: periodic differences, resampling, scaling, measured cycles."""

import numpy as np

from templatedesign.cycle.template import (
    central_difference,
    measured_template,
    periodic_resample,
    second_difference,
    sinusoid_template,
)


def test_differences_of_a_sinusoid_are_exact_discrete_derivatives():
    N = 80
    h = 2 * np.pi / N
    t = sinusoid_template(["a"], [2.0], knots=N)
    k = np.arange(N)
    np.testing.assert_allclose(t.qp[:, 0], 2 * np.sin(h) * np.cos(h * k), atol=1e-12)
    np.testing.assert_allclose(t.qpp[:, 0], -2 * 4 * np.sin(h / 2) ** 2 * np.sin(h * k), atol=1e-12)
    assert np.allclose(central_difference(np.ones((N, 1))), 0)
    assert np.allclose(second_difference(np.arange(N)[:, None] * 0 + 3.0), 0)


def test_resampling_preserves_a_band_limited_cycle():
    M, N = 137, 80
    th = 2 * np.pi * np.arange(M) / M
    x = np.sin(th) + 0.3 * np.cos(3 * th + 0.4)
    y = periodic_resample(x[:, None], N)[:, 0]
    thn = 2 * np.pi * np.arange(N) / N
    np.testing.assert_allclose(y, np.sin(thn) + 0.3 * np.cos(3 * thn + 0.4), atol=1e-12)


def test_scaling_sets_peak_to_peak():
    t = sinusoid_template(["phi", "psi"], [0.5, 0.9], [0.0, 1.0], knots=40)
    s = t.scaled({"phi": np.radians(90)})
    np.testing.assert_allclose(s.peak_to_peak()[0], np.radians(90), rtol=1e-12)
    np.testing.assert_allclose(s.q[:, 1], t.q[:, 1])


def test_measured_template_recovers_the_cycle():
    T = 6.0
    t = np.linspace(0, T, 200, endpoint=False) + 0.1
    q = np.stack([np.sin(2 * np.pi * t / T), np.cos(2 * np.pi * t / T)], axis=1)
    tpl = measured_template(t, q, ["a", "b"], knots=50, period=T)
    assert tpl.knots == 50 and np.isclose(tpl.delta, T / 50)
    th = 2 * np.pi * (0.1 + np.arange(50) * T / 50) / T
    np.testing.assert_allclose(tpl.q[:, 0], np.sin(th), atol=2e-3)
