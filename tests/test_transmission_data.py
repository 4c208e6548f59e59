"""Tests of the measured transmission function from poke data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from templatedesign.models.robobee.data import load_poke
from templatedesign.models.robobee.transmission_data import (
    load_transmission_measurement,
    poke_curve,
    transmission_from_poke,
)

DATA = Path(__file__).parent / "data"
POKES = [DATA / f"poke{k}.csv" for k in (1, 2, 3)]


def write_poke(path, x, angle, *, noise=0.0, seed=0, digits=6):
    """A poke file: tip at (4.6 + x, -1.5); spar vector of 0.85 mm pointing along -x, rotated."""
    rng = np.random.default_rng(seed)
    tip = np.stack([4.6 + x, np.full_like(x, -1.5)], axis=1)
    p2 = np.tile([2.0, -2.0], (x.size, 1))
    p3 = p2 + 0.85 * np.stack([np.cos(np.pi + angle), np.sin(np.pi + angle)], axis=1)
    xy = np.concatenate([tip, p2, p3], axis=1) + rng.normal(0, noise, (x.size, 6))
    lines = ["mass_A,,,,,,", "t,x,y,x,y,x,y"]
    lines += [
        ",".join([f"{0.02 * k:.2f}"] + [f"{v:.{digits}f}" for v in xy[k]]) for k in range(x.size)
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def sweeps():
    """Three quasi-static sweeps starting at x = 0: out and back, negative, negative and back."""
    a = np.concatenate([np.linspace(0, 0.22, 30), np.linspace(0.22, 0.02, 15)])
    b = np.concatenate([np.linspace(0, -0.15, 20), np.linspace(-0.15, -0.02, 10)])
    c = np.concatenate([np.linspace(0, -0.23, 60), np.linspace(-0.23, 0.0, 40)])
    return [a, b, c]


def cubic(x, tau1, tau2):
    return tau1 * x + tau2 * x**3 / 3


def test_round_trip_exact(tmp_path):
    tau1, tau2 = 1.7, 25.0
    paths = [
        write_poke(tmp_path / f"p{i}.csv", x, -cubic(x, tau1, tau2) + 0.1 * i, digits=12)
        for i, x in enumerate(sweeps())
    ]  # the measured angle decreases with x, with a different camera tilt per file
    m = load_transmission_measurement(paths, x0_tolerance_mm=1e-9)  # zero from the x = 0 frames
    assert m.sign == -1.0 and any("negated" in r for r in m.report)
    assert m.tau1 == pytest.approx(tau1, rel=1e-8) and m.tau2 == pytest.approx(tau2, rel=1e-7)
    assert abs(m.offset_rad) < 1e-9 and m.residual_rms_rad < 1e-9
    assert np.all(np.abs(m.x_mm) < 0.2)
    np.testing.assert_allclose(m.fit_slope_rad_per_mm, tau1 + tau2 * m.fit_x_mm**2)
    as_measured = load_transmission_measurement(
        paths, orientation="as-measured", x0_tolerance_mm=1e-9
    )
    assert as_measured.tau1 == pytest.approx(-tau1, rel=1e-8) and as_measured.sign == 1.0


def test_round_trip_with_noise_within_standard_errors(tmp_path):
    tau1, tau2 = 1.4, 35.0
    paths = [
        write_poke(tmp_path / f"p{i}.csv", x, cubic(x, tau1, tau2), noise=0.002, seed=i)
        for i, x in enumerate(sweeps())
    ]
    # each file's zero (tip position, angle) carries tracking noise: with one common offset
    # the estimate is biased by more than its iid standard error; per-file offsets remove that
    m = load_transmission_measurement(paths, offsets="per-file")
    assert abs(m.tau1 - tau1) < 4 * m.tau1_se and abs(m.tau2 - tau2) < 4 * m.tau2_se
    assert 0 < m.tau1_se < 0.1 and 0 < m.tau2_se < 10 and m.offset_rad == 0.0
    assert any("per-file offsets" in r for r in m.report)
    common = load_transmission_measurement(paths)
    assert common.tau1 == pytest.approx(tau1, rel=0.1) and common.tau2 == pytest.approx(
        tau2, rel=0.3
    )
    # binned slope by finite differences follows the cubic's slope
    inner = np.abs(m.bin_x_mm) < 0.15
    np.testing.assert_allclose(
        m.slope_rad_per_mm[inner], tau1 + tau2 * m.bin_x_mm[inner] ** 2, atol=0.6
    )


def test_binned_slope_is_exact_for_a_linear_transmission(tmp_path):
    x = np.linspace(-0.19, 0.19, 77)
    x = np.concatenate([[0.0], x])
    m = load_transmission_measurement([write_poke(tmp_path / "p.csv", x, 2.0 * x, digits=12)])
    np.testing.assert_allclose(m.slope_rad_per_mm, 2.0, rtol=1e-6)
    np.testing.assert_allclose(m.bin_mean_rad, m.offset_rad + 2.0 * m.bin_x_mm, atol=1e-9)
    assert abs(m.offset_rad) < 1e-9  # the local straight-line fit finds the zero exactly
    assert m.bin_count.sum() == m.n_points == x.size
    assert m.tau2 == pytest.approx(0.0, abs=1e-5)


def test_real_poke_files():
    m = load_transmission_measurement(POKES)
    print(
        f"\npoke fit: tau1 = {m.tau1:.3f} ± {m.tau1_se:.3f} rad/mm, tau2 = {m.tau2:.1f} ± "
        f"{m.tau2_se:.1f} rad/mm^3, offset {m.offset_rad:.4f} rad, rms {m.residual_rms_rad:.4f} "
        f"rad, {m.n_points} frames"
    )
    assert m.n_points == 213 and m.sign == -1.0
    assert 1.0 < m.tau1 < 2.0 and 0 < m.tau1_se < 0.1
    assert m.tau2 > 0 and np.isfinite(m.tau2_se)
    assert m.residual_rms_rad < 0.05
    per_file = load_transmission_measurement(POKES, offsets="per-file")
    print(
        f"per-file offsets: tau1 = {per_file.tau1:.3f} ± {per_file.tau1_se:.3f}, "
        f"tau2 = {per_file.tau2:.1f} ± {per_file.tau2_se:.1f}"
    )
    assert 1.0 < per_file.tau1 < 2.0 and per_file.tau2 > 0
    # the spar vector points along -x, so its raw angle is near ±pi: no wrapping in the curve
    x, angle = poke_curve(load_poke(POKES[1]))
    assert np.max(np.abs(angle)) < 0.5 and x[0] == 0.0


def test_bad_inputs(tmp_path):
    with pytest.raises(ValueError, match="no poke"):
        transmission_from_poke([])
    with pytest.raises(ValueError, match="bin_width"):
        load_transmission_measurement(POKES, bin_width_mm=0.5)
    far = write_poke(tmp_path / "far.csv", np.array([0.0, 0.3, 0.4, 0.5, 0.6]), np.zeros(5))
    with pytest.raises(ValueError, match="cannot fit"):
        load_transmission_measurement([far])


def test_plot_returns_artists():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from templatedesign.models.robobee.plots import plot_transmission_measurement

    m = load_transmission_measurement(POKES)
    fig, axes = plt.subplots(1, 2)
    artists = plot_transmission_measurement(m, axes=axes)
    assert len(artists["tau"]) == 3 and len(artists["slope"]) == 2
    np.testing.assert_allclose(artists["slope"][0].get_ydata(), m.slope_rad_per_mm)
    plt.close(fig)
