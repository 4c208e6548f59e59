"""Tests of the transmission linkage: kinematics, Taylor coefficients, synthesis, plots, CLI."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from templatedesign.errors import ConfigError, ModelError, UserInputError
from templatedesign.models.robobee.mechanism.linkage import (
    PAPER_LINKAGE,
    Linkage,
    linkage_dtau_dx,
    linkage_ema,
    linkage_pose,
    linkage_tau,
    taylor_coefficients,
)
from templatedesign.models.robobee.mechanism.synthesis import (
    analyse_linkage,
    fit_cubic,
    synthesize_linkage,
)

X = np.linspace(-0.3, 0.3, 61)
SOME_LINKS = [
    PAPER_LINKAGE,
    Linkage(0.7, 1.2, 0.6),
    Linkage(0.55, 2.0, 0.55),
    Linkage(1.5, 0.9, 1.0),
]


@pytest.mark.parametrize("links", SOME_LINKS)
def test_loop_closes_and_zero_at_mid_stroke(links):
    pose = linkage_pose(links, X)
    np.testing.assert_allclose(np.linalg.norm(pose.crank_tip, axis=1), links.l3, rtol=1e-12)
    coupler = np.linalg.norm(pose.actuator_tip - pose.crank_tip, axis=1)
    np.testing.assert_allclose(coupler, links.l2, rtol=1e-12)
    np.testing.assert_allclose(pose.actuator_tip[:, 1], links.l1)
    np.testing.assert_allclose(pose.actuator_tip[:, 0] - links.s0, X, atol=1e-14)
    assert abs(linkage_tau(links, 0.0)) < 1e-14
    # the crank is perpendicular to the actuator's line at x = 0
    np.testing.assert_allclose(linkage_pose(links, 0.0).crank_tip[0], [0.0, links.l3], atol=1e-14)


@pytest.mark.parametrize("links", SOME_LINKS)
def test_closed_form_slope_matches_finite_differences(links):
    h = 1e-6
    fd = (linkage_tau(links, X + h) - linkage_tau(links, X - h)) / (2 * h)
    np.testing.assert_allclose(linkage_dtau_dx(links, X), fd, rtol=1e-8)
    np.testing.assert_allclose(linkage_ema(links, X), 1 / linkage_dtau_dx(links, X))


@pytest.mark.parametrize("links", SOME_LINKS)
def test_taylor_coefficients_two_ways(links):
    t = taylor_coefficients(links)
    # way 1: polynomial fit of the exact tau on a small interval
    xs = np.linspace(-0.02, 0.02, 81)
    p = np.polynomial.polynomial.polyfit(xs, linkage_tau(links, xs), 7)
    np.testing.assert_allclose(
        [p[1], p[2], 3 * p[3], p[4]], [t.tau1, t.c2, t.tau2, t.c4], rtol=2e-3, atol=1e-6
    )
    # way 2: differences of the closed-form slope at 0, dtau = tau1 + 2 c2 x + tau2 x^2 + 4 c4 x^3
    h = 1e-3
    s_m, s_0, s_p = linkage_dtau_dx(links, [-h, 0.0, h])
    np.testing.assert_allclose(s_0, t.tau1, rtol=1e-12)
    np.testing.assert_allclose((s_p - s_m) / (2 * h) - 4 * t.c4 * h**2, 2 * t.c2, atol=1e-8)
    np.testing.assert_allclose((s_p - 2 * s_0 + s_m) / h**2, 2 * t.tau2, rtol=1e-4)


def test_symmetric_linkage_is_the_pure_crank_to_third_order():
    # l1 = l3: coupler along the actuator's line at mid-stroke; tau ~ asin(x / l3)
    r = 0.6
    t = taylor_coefficients(Linkage(r, 1.3, r))
    assert t.tau1 == pytest.approx(1 / r, rel=1e-14)
    assert t.tau2 == pytest.approx(1 / (2 * r**3), rel=1e-14)
    assert t.c2 == 0.0
    assert t.c4 != 0.0  # never exactly odd: the coupler's tilt enters at fourth order
    np.testing.assert_allclose(
        linkage_tau(Linkage(r, 5000.0, r), X), np.arcsin(X / r), atol=5e-6
    )  # O(1/l2)


def test_paper_links_documented_numbers():
    r = analyse_linkage(PAPER_LINKAGE, tau1=1.8, tau2=3.6)
    assert r.taylor.tau1 == pytest.approx(1 / 0.55)
    assert r.taylor.tau2 == pytest.approx(3.0406, abs=1e-4)
    assert r.taylor.c2 == pytest.approx(-0.1035, abs=1e-4)
    assert r.fit.tau1 == pytest.approx(1.811, abs=1e-3)
    assert r.fit.tau2 == pytest.approx(3.756, abs=1e-3)
    assert r.max_rel_ema_error == pytest.approx(0.0507, abs=1e-4)
    assert r.success and r.method == "analysis"
    print(
        f"\npaper links: Taylor tau1={r.taylor.tau1:.4f} tau2={r.taylor.tau2:.4f}; "
        f"fit tau1={r.fit.tau1:.4f} tau2={r.fit.tau2:.4f}; EMA err {r.max_rel_ema_error:.4f}"
    )


def test_synthesis_meets_paper_target():
    r = synthesize_linkage(1.8, 3.6, qact_max_mm=0.3)
    assert r.success and r.status == "converged"
    assert r.max_rel_ema_error <= 0.05
    assert all(0.2 - 1e-12 <= v <= 2.0 + 1e-12 for v in r.links.as_tuple())
    assert r.fit.tau1 == pytest.approx(1.8, rel=0.02)
    assert r.fit.tau2 == pytest.approx(3.6, rel=0.05)
    # it does at least as well as the paper's links
    assert (
        r.max_rel_ema_error < analyse_linkage(PAPER_LINKAGE, tau1=1.8, tau2=3.6).max_rel_ema_error
    )
    print(f"\nsynthesised {r.links} EMA err {r.max_rel_ema_error:.4f}")
    # with the coupler limited to 0.8 mm the optimum is the paper's design
    short = synthesize_linkage(1.8, 3.6, bounds_mm=(0.2, 0.8))
    np.testing.assert_allclose(short.links.as_tuple(), PAPER_LINKAGE.as_tuple(), atol=0.006)
    assert short.max_rel_ema_error <= 0.05


@pytest.mark.parametrize("links", [Linkage(0.7, 1.2, 0.6), Linkage(0.45, 1.0, 0.5)])
def test_resynthesis_from_own_coefficients(links):
    fit = fit_cubic(links, qact_max_mm=0.3)
    own = analyse_linkage(links, qact_max_mm=0.3)
    r = synthesize_linkage(fit.tau1, fit.tau2, qact_max_mm=0.3)
    assert r.success
    # the original links are feasible, so the optimum is at least as good ...
    assert r.max_rel_ema_error <= own.max_rel_ema_error + 1e-6
    # ... and both are close to the same cubic: the kinematics match
    slope_err = np.max(np.abs(r.dtau_dx / own.dtau_dx - 1))
    assert slope_err <= 2 * own.max_rel_ema_error + 1e-3
    tau_own = linkage_tau(links, X)
    tol = (2 * own.max_rel_ema_error + 1e-3) * np.max(np.abs(tau_own))
    np.testing.assert_allclose(linkage_tau(r.links, X), tau_own, atol=tol)
    print(
        f"\n{links} -> {r.links}: own EMA err {own.max_rel_ema_error:.4f}, "
        f"slope err {slope_err:.4f}"
    )


def test_bad_inputs():
    with pytest.raises(ValueError, match="cannot reach"):
        Linkage(0.2, 0.2, 1.0)
    with pytest.raises(ValueError, match="positive"):
        Linkage(-1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="assemble"):
        linkage_tau(Linkage(0.2, 1.0, 0.2), [0.3])
    with pytest.raises(ValueError, match="assembles"):
        synthesize_linkage(4.0, 0.0, bounds_mm=(0.2, 0.25))
    with pytest.raises(ValueError, match="positive"):
        synthesize_linkage(-1.0, 0.0)
    with pytest.raises(ValueError, match="both"):
        analyse_linkage(PAPER_LINKAGE, tau1=1.8)


def test_unreachable_target_warns_and_reports_failure():
    with pytest.warns(RuntimeWarning, match="no linkage"):
        r = synthesize_linkage(1.8, 3.6, ema_tolerance=1e-4, n_starts=2)
    assert not r.success and r.status == "tolerance_not_met"
    assert "try" in r.message


def test_plots_return_artists(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from templatedesign.models.robobee.plots import plot_linkage_poses, plot_transmission_ratio

    r = analyse_linkage(PAPER_LINKAGE, tau1=1.8, tau2=3.6)
    fig, (a, b) = plt.subplots(1, 2)
    poses = plot_linkage_poses(r, ax=a)
    assert len(poses) == 3 * 5 + 1  # crank, coupler, wing per pose at -0.3..0.3 step 0.15
    lines = plot_transmission_ratio(r, ax=b)
    assert len(lines) == 3
    np.testing.assert_allclose(lines[0].get_ydata(), r.dtau_dx)
    plt.close(fig)


def _cli(*argv):
    from templatedesign.cli import mechanism as cli

    parser = argparse.ArgumentParser(prog="templatedesign")
    cli.register(parser.add_subparsers())
    args = parser.parse_args(["mechanism", *argv])
    return args.func(args)


def test_cli_json_synthesis(capsys, tmp_path):
    assert _cli("--tau1", "1.8", "--tau2", "3.6", "--json", "--out", str(tmp_path)) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["max_rel_ema_error"] <= 0.05 and set(doc["links_mm"]) == {"l1", "l2", "l3"}
    assert (tmp_path / "mechanism.png").stat().st_size > 0


def test_cli_links_and_errors(capsys):
    assert _cli("--links", "0.5,0.8,0.55", "--tau1", "1.8", "--tau2", "3.6") == 0
    assert "l3 = 0.5500" in capsys.readouterr().out
    with pytest.raises(ConfigError, match="--links"):
        _cli("--links", "0.5,x,0.55")
    with pytest.raises(ModelError):
        _cli("--links", "0.2,1.0,0.2")
    with pytest.raises(UserInputError):
        _cli("--tau1", "1.8")
