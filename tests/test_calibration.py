"""Calibration: exact orbit derivatives, continuation, recovery of known constants, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from templatedesign.errors import ConfigError, DataFormatError
from templatedesign.models import flapping_wing
from templatedesign.verify.sensitivity import DRIVE_SCALE, orbit_sensitivities
from templatedesign.verify.simulate import PeriodicDrive, periodic_steady_state

FITTED = ("k_phi", "k_psi_per_width", "rho_air")


@pytest.fixture(scope="module")
def runtime_sdab():
    return flapping_wing("sdab").with_runtime_constants(FITTED)


def _orbit(model, params, drive, x0):
    ss = periodic_steady_state(model, params, drive, x0=x0, tol=1e-12)
    assert ss.converged
    return np.concatenate([ss.q, ss.dq], axis=1)


def test_runtime_constants_change_no_numbers(sdab, runtime_sdab):
    assert runtime_sdab.runtime_constant_names != sdab.runtime_constant_names
    assert runtime_sdab.content_hash != sdab.content_hash
    assert sdab.with_runtime_constants(["k_phi"]) is sdab  # already runtime
    p = sdab.initial_params()
    dr = PeriodicDrive.sinusoid(75.0, 150.0)
    a, b = periodic_steady_state(sdab, p, dr), periodic_steady_state(runtime_sdab, p, dr)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-10)
    with pytest.raises(Exception, match="not a constant"):
        sdab.with_runtime_constants(["nonsense"])


def test_orbit_derivatives_match_finite_differences(runtime_sdab):
    """dx(t_k)/dtheta by the implicit function through the periodic solve against central
    differences of re-solved orbits (the test uses FD; the method does not)."""
    m = runtime_sdab
    p = m.initial_params()
    dr = PeriodicDrive.sinusoid(75.0, 150.0)
    wrt = [*FITTED, DRIVE_SCALE, "tau1"]
    s = orbit_sensitivities(m, p, dr, wrt)
    values = {**m.constant_values(), **p}
    for j, name in enumerate(wrt):
        eps = 1e-6
        if name == DRIVE_SCALE:
            plus = _orbit(m, p, PeriodicDrive.sinusoid(75.0 * (1 + eps), 150.0), s.x[0])
            minus = _orbit(m, p, PeriodicDrive.sinusoid(75.0 * (1 - eps), 150.0), s.x[0])
            fd = (plus - minus) / (2 * eps)
        else:
            h = eps * values[name]
            plus = _orbit(m, {**p, name: values[name] + h}, dr, s.x[0])
            minus = _orbit(m, {**p, name: values[name] - h}, dr, s.x[0])
            fd = (plus - minus) / (2 * h)
        err = np.abs(fd - s.dx[:, :, j]).max() / np.abs(s.dx[:, :, j]).max()
        assert err < 1e-6, (name, err)
    np.testing.assert_allclose(s.dx[0], s.dx0)


def test_baked_constant_is_refused(sdab):
    with pytest.raises(Exception, match="baked"):
        orbit_sensitivities(sdab, sdab.initial_params(), PeriodicDrive.sinusoid(75, 150), ["r_cp"])


def test_duffing_sweep_has_hysteresis():
    """A hardening Duffing oscillator (x'' + c x' + k x + g x^3 = F sin w t) has two stable
    orbits past its linear resonance: the sweep up stays on the large one, the sweep down on
    the small one, so the branches differ there and agree far from it."""
    import sympy as sp

    from templatedesign.model.builder import ModelBuilder
    from templatedesign.model.declarations import Actuator
    from templatedesign.verify.continuation import frequency_sweep

    b = ModelBuilder("duffing")
    x = b.coordinate("x", unit="mm", actuated=True)
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10.0)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1.0, scale=0.1)
    b.parameter("delta", initial=0.01, lower=1e-3, upper=1.0, unit="ms")
    b.kinetic_energy(sp.Rational(1, 2) * x.dq**2)
    b.potential_energy(x.q**2 / 2 + 0.5 * x.q**4 / 4)  # k = 1, g = 0.5 [ms^-2]
    b.dissipation(0.05 * x.dq**2 / 2)
    b.actuator("x", Actuator(max_displacement=10.0, force_scale=1.0))
    b.time_scale("delta")
    m = b.build()
    f_lin = 1000.0 / (2 * np.pi)  # linear resonance [Hz] (omega = 1 rad/ms)
    freqs = f_lin * np.linspace(0.8, 1.6, 33)
    sw = frequency_sweep(m, {}, freqs, lambda f: PeriodicDrive.sinusoid(0.1, f))
    up, down = sw.peak_to_peak(0, "up"), sw.peak_to_peak(0, "down")
    assert np.isfinite(down).all() and np.isfinite(up).sum() >= len(freqs) - 1
    band = sw.hysteresis(0)
    assert len(band) > 0 and band.min() > f_lin  # past the linear resonance (hardening)
    far = (freqs < 0.95 * f_lin) | (freqs > 1.55 * f_lin)
    np.testing.assert_allclose(up[far], down[far], rtol=1e-6)
    assert np.nanmax(up) > 2 * down[np.isin(freqs, band)].min()


def _synthetic_table(path, k_phi, fpv, noise, seed=0):
    """A stroke-vs-frequency table simulated from known constants (plus seeded noise)."""
    m = flapping_wing("sdab", k_phi=k_phi)
    p = m.initial_params()
    rng = np.random.default_rng(seed)
    rows = ["Voltage,Frequency,Angle,spar1,spar2"]
    for v in (150.0, 180.0):
        x0 = None
        for f in (110.0, 130.0, 145.0, 155.0, 165.0, 180.0):
            ss = periodic_steady_state(m, p, PeriodicDrive.sinusoid(fpv * v, f), x0=x0)
            x0 = np.concatenate([ss.q[0], ss.dq[0]])
            stroke = np.degrees(np.ptp(ss.q[:, 0])) + noise * rng.standard_normal()
            rows.append(f"{v:g},{f:g},{stroke:.4f},0,0")
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    return _synthetic_table(tmp_path_factory.mktemp("cal") / "synthetic.csv", 42.0, 0.5, 0.3)


def test_synthetic_recovery_within_intervals(synthetic):
    from templatedesign import calibrate

    res = calibrate(
        [synthetic], preset="sdab", fit=["k_phi", "force_per_volt"], branch="up", scan_starts=False
    )
    truth = {"k_phi": 42.0, "force_per_volt": 0.5}
    for name, value in truth.items():
        lo, hi = res.fit.ci95[name]
        assert lo < value < hi, (name, lo, value, hi)
        assert res.fit.identifiable[name]
        assert res.values[name] == pytest.approx(value, rel=0.05)
    after = res.residuals["synthetic"]["rms_after_deg"]
    assert after < 0.6 < res.residuals["synthetic"]["rms_before_deg"]  # noise 0.3 deg
    # the model's resonance after calibration is the one of the true constants
    assert res.fit.correlation.shape == (2, 2)
    assert res.resonance_hz["model_after"] != res.resonance_hz["model_before"]


def test_unidentifiable_constant_is_flagged(synthetic):
    """r2 and rho_air enter the aerodynamic force only as rho r2^2: the data cannot tell them
    apart, and the Fisher information says so."""
    from templatedesign import calibrate

    res = calibrate(
        [synthetic], preset="sdab", fit=["k_phi", "rho_air", "r2"], max_iterations=4,
        branch="up", scan_starts=False,
    )  # fmt: skip
    assert not res.fit.identifiable["rho_air"] and not res.fit.identifiable["r2"]
    assert "r2" in res.fit.why["rho_air"]
    assert res.fit.fisher_eigenvalues[0] < 1e-8 * res.fit.fisher_eigenvalues[-1]


def _cli(capsys, *argv):
    from templatedesign.cli import main

    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_json_contract_and_calibration_round_trip(synthetic, tmp_path, capsys):
    out = tmp_path / "cal.toml"
    code, stdout, _ = _cli(
        capsys, "calibrate", str(synthetic), "--preset", "sdab", "--fit", "k_phi,force_per_volt",
        "--out", str(out), "--json", "--branch", "up", "--no-scan",
    )  # fmt: skip
    assert code == 0
    doc = json.loads(stdout)
    assert {"estimates", "identifiable", "correlation", "residuals", "resonance_hz",
            "peak_normalised_stroke_deg_per_V"} <= set(doc)  # fmt: skip
    for e in doc["estimates"].values():
        assert {"value", "unit", "ci95"} <= set(e) and len(e["ci95"]) == 2
    assert set(doc["resonance_hz"]) >= {"measured", "model_before", "model_after"}
    assert set(doc["peak_normalised_stroke_deg_per_V"]) >= {"measured", "model_before",
                                                            "model_after"}  # fmt: skip
    assert doc["estimates"]["force_per_volt"]["unit"] == "mN/V"

    # --calibration FILE: the calibrated constants are the built model's
    from templatedesign.cli import build_parser
    from templatedesign.cli.common import config_from_args

    args = build_parser().parse_args(["optimize", "--preset", "sdab", "--calibration", str(out)])
    built = config_from_args(args)
    k_phi = doc["estimates"]["k_phi"]["value"]
    assert built.spec.constants["k_phi"] == pytest.approx(k_phi, rel=1e-12)
    fpv = doc["estimates"]["force_per_volt"]["value"]
    assert built.model.template_defaults["force_amplitude_mN"] == pytest.approx(180 * fpv)
    plain = config_from_args(build_parser().parse_args(["optimize", "--preset", "sdab"]))
    assert "k_phi" not in plain.spec.constants
    assert plain.model.template_defaults["force_amplitude_mN"] == 75.0
    # the same constant from --set with another value: refused, with both sources named
    args = build_parser().parse_args(
        ["optimize", "--preset", "sdab", "--calibration", str(out), "--set", "model.k_phi=31"]
    )
    with pytest.raises(ConfigError, match="both by the calibration file"):
        config_from_args(args)


def test_cli_bad_input_exits_2(synthetic, tmp_path, capsys):
    code, _, err = _cli(capsys, "calibrate", str(synthetic), "--fit", "k_phi,stiffness")
    assert code == 2 and "'stiffness'" in err and "k_psi_per_width" in err
    bad = tmp_path / "bad.csv"
    bad.write_text("Voltage,Frequency,Angle\n180,100,56\n180,12x,57\n")
    code, _, err = _cli(capsys, "calibrate", str(bad))
    assert code == 2 and f"{bad}:3" in err
    code, _, err = _cli(capsys, "calibrate", str(tmp_path / "missing.csv"))
    assert code == 2 and "not found" in err
    code, _, err = _cli(capsys, "calibrate", str(synthetic), "--set", "solver.backend=ipopt")
    assert code == 2 and "model.*" in err


def test_unknown_fit_name_lists_fittable(synthetic):
    from templatedesign import calibrate

    with pytest.raises(ConfigError, match="force_per_volt"):
        calibrate([synthetic], fit=["nonsense"])
    with pytest.raises(DataFormatError):
        calibrate([synthetic.parent / "absent.csv"])


SDAB1 = "templatedesign/models/robobee/datasets/robobee/normstroke/Param opt manuf 2 - sdab1.csv"


@pytest.mark.slow
def test_sdab1_calibration_meets_the_bench():
    """The default calibration of sdab1 (k_phi, force per volt, hinge stiffness per width):
    resonance within 5 % and peak normalised stroke within 10 % of the measured, like for like,
    with finite 95 % intervals; the model has the jump (its sweeps up and down differ)."""
    from pathlib import Path

    from templatedesign import calibrate

    path = Path(__file__).resolve().parents[1] / SDAB1
    res = calibrate([path])
    rz, pk = res.resonance_hz, res.peak_normalised_stroke_deg_per_V
    assert rz["model_after"] == pytest.approx(rz["measured"], rel=0.05)
    assert pk["model_after"] == pytest.approx(pk["measured"], rel=0.10)
    assert abs(pk["model_before"] / pk["measured"] - 1) > 0.10  # it was off before
    for lo, hi in res.fit.ci95.values():
        assert np.isfinite(lo) and np.isfinite(hi) and lo < hi
    assert res.residuals["sdab1"]["rms_after_deg"] < 0.5 * res.residuals["sdab1"]["rms_before_deg"]
    assert res.hysteresis_hz["sdab1"]["after"]


def test_fig5_model_sweep_has_both_branches():
    """fig5's model sweep goes up and down; the default SDAB has one orbit per frequency there,
    so the branches agree (and the sweep up is the sweep of before: each from its neighbour)."""
    from templatedesign.reproduce.fig5 import model_sweep

    df = model_sweep("sdab", [180.0], [130.0, 140.0, 150.0])
    assert set(df["branch"]) == {"up", "down"} and df["converged"].all()
    up = df[df["branch"] == "up"].set_index("frequency_hz")["stroke_pp_deg"]
    down = df[df["branch"] == "down"].set_index("frequency_hz")["stroke_pp_deg"]
    np.testing.assert_allclose(up.to_numpy(), down.loc[up.index].to_numpy(), rtol=1e-6)
    m = flapping_wing("sdab")
    x0 = None
    for f in (130.0, 140.0, 150.0):
        ss = periodic_steady_state(m, m.initial_params(), PeriodicDrive.sinusoid(75.0, f), x0=x0)
        x0 = np.concatenate([ss.q[0], ss.dq[0]])
        assert up[f] == pytest.approx(np.degrees(2 * ss.amplitude(0)), rel=1e-12)


def test_calibration_sets_refuse_a_conflicting_set(tmp_path):
    from templatedesign.config.calibration_file import calibration_sets, load_calibration

    f = tmp_path / "c.toml"
    f.write_text("[model]\nk_phi = 40.0\nforce_amplitude = 80.0\n")
    assert load_calibration(f) == {"k_phi": 40.0, "force_amplitude": 80.0}
    assert calibration_sets(f, ["model.k_phi=40"]) == [
        "model.k_phi=40.0",
        "model.force_amplitude=80.0",
    ]
    with pytest.raises(ConfigError, match="both by the calibration file"):
        calibration_sets(f, ["model.k_phi=31"])
    f.write_text("[calibration]\npreset = 'sdab'\n")
    with pytest.raises(ConfigError, match="no \\[model\\] table"):
        load_calibration(f)
