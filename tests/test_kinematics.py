"""Tests of wing kinematics from markers and of the lift/power estimate."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from templatedesign.errors import ConfigError, DataFormatError
from templatedesign.models.robobee.data import load_markers
from templatedesign.models.robobee.kinematics.lift_power import predict_lift_power
from templatedesign.models.robobee.kinematics.markers import (
    load_wing_kinematics,
    wing_kinematics_from_markers,
)
from templatedesign.models.robobee.kinematics.presets import WING_PRESETS

DATA = Path(__file__).parent / "data"
F_HZ = 160.0
CENTRE = np.array([3.0, -2.0])


def truth(theta):
    """Band-limited SDAB-like kinematics: stroke 60 deg pp, hinge about 100 deg pp, trailing."""
    phi = 0.5 * np.sin(theta) + 0.03 * np.sin(3 * theta)
    psi = -(0.8 * np.cos(theta + 0.2) + 0.1 * np.cos(3 * theta + 0.2))
    dphi = 0.5 * np.cos(theta) + 0.09 * np.cos(3 * theta)
    return phi, psi, dphi * 2 * np.pi * F_HZ / 1000.0


def synthetic_csv(tmp_path, *, layout="shared", order=(0, 1, 2, 3), mirror=False, blanks=True):
    """Markers from the model's top view R(phi) (-d sin psi, y), then placed in the image."""
    rng = np.random.default_rng(1)
    m = 61
    theta = 2 * np.pi * np.arange(m) / (m - 1)  # the file spans exactly one period
    phi, psi, _ = truth(theta)
    points = [(1.0, 0.0), (8.0, 0.0), (10.0, 5.345), (13.0, 4.047)]  # (span y, chord d)
    rot = np.array([[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]])
    xy = np.empty((m, 4, 2))
    for i, (y, d) in enumerate(points):
        local = np.stack([-d * np.sin(psi), np.full(m, y)], axis=1)
        c, s = np.cos(phi), np.sin(phi)
        world = np.stack([c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1]], 1)
        xy[:, i] = CENTRE + world @ rot.T + rng.normal(0, 0.005, (m, 2))
    if mirror:
        xy[..., 0] *= -1
    xy = xy[:, list(order)]
    t = np.linspace(0.0, 1.2, m)  # slowed-down video time [s]
    names = ["mass_A", "B", "C", "D"]
    if layout == "shared":
        head = [names[0], "", ""] + sum(([n, ""] for n in names[1:]), [])
        rows = [["t"] + ["x", "y"] * 4]
        rows += [[f"{t[k]:.6g}"] + [f"{v:.5f}" for v in xy[k].ravel()] for k in range(m)]
    else:
        head = sum(([n, "", ""] for n in names), [])
        rows = [["t", "x", "y"] * 4]
        rows += [
            sum(([f"{t[k]:.6g}", f"{a:.5f}", f"{b:.5f}"] for a, b in xy[k]), []) for k in range(m)
        ]  # noqa: E501
    if blanks:  # lose a membrane point in two frames and a spar point in one
        xcol = (lambda i: 1 + 2 * i) if layout == "shared" else (lambda i: 3 * i + 1)
        for k, i in [(10, 3), (11, 3), (40, 1)]:
            rows[1 + k][xcol(i)] = rows[1 + k][xcol(i) + 1] = ""
    path = tmp_path / f"synthetic_{layout}.csv"
    path.write_text("\n".join(",".join(r) for r in [head, *rows]) + "\n")
    return path, theta


@pytest.mark.parametrize("layout", ["shared", "per-point"])
def test_round_trip_recovers_known_angles(tmp_path, layout):
    path, theta = synthetic_csv(tmp_path, layout=layout)
    k = load_wing_kinematics(path, frequency_hz=F_HZ)
    assert k.spar_points == (0, 1) and k.membrane_points == (2, 3)
    np.testing.assert_allclose(k.centre_mm, CENTRE, atol=0.02)
    phi, psi, dphi = truth(theta)
    np.testing.assert_allclose(k.phi, phi, atol=np.radians(0.3))
    np.testing.assert_allclose(k.psi, psi, atol=np.radians(0.6))
    np.testing.assert_allclose(k.dphi_dt, dphi, atol=0.02 * np.max(np.abs(dphi)))
    np.testing.assert_allclose(k.t_ms[[0, -1]], [0.0, 1000.0 / F_HZ])
    dense = np.linspace(0, 2 * np.pi, 4001)
    phi_d, psi_d, _ = truth(dense)
    assert k.stroke_pp_deg == pytest.approx(np.degrees(np.ptp(phi_d)), abs=0.5)
    assert k.hinge_pp_deg == pytest.approx(np.degrees(np.ptp(psi_d)), abs=1.0)
    assert np.isnan(k.psi_measured[[10, 11]]).sum() == 0  # one membrane point was enough
    assert np.isnan(k.phi_measured[40])
    assert any("left out of the fits" in r for r in k.report)
    assert k.n_clipped == 0


def test_mirror_image_flips_both_angles_and_keeps_lift(tmp_path):
    path, theta = synthetic_csv(tmp_path, mirror=True, blanks=False)
    k = load_wing_kinematics(path, frequency_hz=F_HZ)
    phi, psi, dphi = truth(theta)
    np.testing.assert_allclose(k.phi, -phi, atol=np.radians(0.3))
    np.testing.assert_allclose(k.psi, -psi, atol=np.radians(0.6))
    geo = dict(frequency_hz=F_HZ, wing_area_mm2=54.4, wing_length_mm=17.0, tau1=2.6666)
    lift_true = predict_lift_power(phi, dphi, psi, **geo).predicted_lift_mg
    lift = predict_lift_power(k.phi, k.dphi_dt, k.psi, **geo).predicted_lift_mg
    assert lift == pytest.approx(lift_true, rel=0.03) and lift > 0


def test_roles_found_when_points_are_out_of_order(tmp_path):
    # file order: spar root, membrane (d=5.345), spar tip, membrane (d=4.047)
    path, theta = synthetic_csv(tmp_path, order=(0, 2, 1, 3), blanks=False)
    k = load_wing_kinematics(path, frequency_hz=F_HZ)
    assert k.spar_points == (0, 2) and k.membrane_points == (1, 3)
    assert k.spar_distances_mm == (5.345, 4.047)
    assert any("do not behave as the spar" in r for r in k.report)
    np.testing.assert_allclose(k.psi, truth(theta)[1], atol=np.radians(0.6))
    # explicit roles are taken as given
    track = load_markers(path)
    same = wing_kinematics_from_markers(
        track, frequency_hz=F_HZ, spar_points=(0, 2), membrane_points=(1, 3)
    )
    np.testing.assert_allclose(same.psi, k.psi)


def test_resample_periodic_knots(tmp_path):
    path, _ = synthetic_csv(tmp_path, blanks=False)
    k = load_wing_kinematics(path, frequency_hz=F_HZ)
    knots = k.resample(80)
    assert knots.q.shape == (80, 2) and knots.period_ms == pytest.approx(6.25)
    dt = knots.period_ms / 80
    central = (np.roll(knots.q, -1, axis=0) - np.roll(knots.q, 1, axis=0)) / (2 * dt)
    np.testing.assert_allclose(central, knots.dq_dt, atol=0.02 * np.abs(knots.dq_dt).max())
    np.testing.assert_allclose(k.evaluate(k.t_ms)[0], k.phi)


def test_real_file_amplitudes_and_lift():
    k = load_wing_kinematics(DATA / "mod1_static_155hz_180v.csv", frequency_hz=155)
    knots = k.resample(400)
    sdab = WING_PRESETS["sdab-nonlinear"]
    est = predict_lift_power(
        knots.q[:, 0], knots.dq_dt[:, 0], knots.q[:, 1], frequency_hz=155,
        wing_area_mm2=sdab.wing_area_mm2, wing_length_mm=sdab.wing_length_mm, tau1=sdab.tau1,
        tau2=sdab.tau2, actuator_force_amplitude_mN=sdab.actuator_force_amplitude_mN,
    )  # fmt: skip
    print(
        f"\nmod1 155 Hz 180 V: stroke {k.stroke_pp_deg:.1f} deg pp, hinge {k.hinge_pp_deg:.1f} "
        f"deg pp, lift {est.predicted_lift_mg:.1f} mg, power {est.predicted_power_mW:.2f} mW, "
        f"actuator {est.actuator_amplitude_mm:.3f} mm; roles {k.spar_points} {k.membrane_points}"
    )
    assert 40 < k.stroke_pp_deg < 100  # normstroke: about 50-60 deg pp at 180 V near 155 Hz
    assert 50 < k.hinge_pp_deg < 150
    assert 30 < est.predicted_lift_mg < 150  # the paper's model: about 70 % of 135 mg
    assert 0.15 < est.actuator_amplitude_mm < 0.35
    assert k.centre_rms_mm < 0.05 and max(k.fit_rms_deg) < 5


def test_lift_known_answer_and_power():
    # phi = A sin(w t); psi = -psi0 sign(dphi): C_L sign(-dphi) = cl_max sin(2 psi0) throughout
    n, a, psi0, f = 400, 0.6, 0.7, 150.0
    w = 2 * np.pi * f / 1000
    t = np.arange(n) / n * 1000 / f
    phi, dphi = a * np.sin(w * t), a * w * np.cos(w * t)
    psi = -psi0 * np.sign(dphi)
    est = predict_lift_power(
        phi, dphi, psi, frequency_hz=f, wing_area_mm2=54.4, wing_length_mm=17.0, tau1=2.0,
        actuator_force_amplitude_mN=75.0,
    )  # fmt: skip
    k = 0.5 * 1.225e-3 * 54.4 * 17.0**2 * 0.551**2
    expected = k * 1.8 * np.sin(2 * psi0) * (a * w) ** 2 / 2
    assert est.predicted_lift_mN == pytest.approx(expected, rel=1e-12)
    assert est.predicted_lift_mg == pytest.approx(expected * 1000 / 9.81, rel=1e-12)
    assert est.actuator_amplitude_mm == pytest.approx(a / 2.0)
    assert est.predicted_power_mW == pytest.approx(75.0 * (a / 2.0) * f / 1000)
    assert est.peak_power_sinusoid_mW == pytest.approx(2 * np.pi * est.predicted_power_mW)
    cubic = predict_lift_power(
        phi, dphi, psi, frequency_hz=f, wing_area_mm2=54.4, wing_length_mm=17.0, tau1=1.8,
        tau2=3.6,
    )  # fmt: skip
    q = cubic.actuator_amplitude_mm
    assert 1.8 * q + 3.6 * q**3 / 3 == pytest.approx(a) and cubic.predicted_power_mW is None


def test_bad_kinematics_inputs(tmp_path):
    path, _ = synthetic_csv(tmp_path, blanks=False)
    with pytest.raises(ValueError, match="frequency"):
        load_wing_kinematics(path, frequency_hz=0)
    still = tmp_path / "still.csv"
    rows = path.read_text().splitlines()
    still.write_text(
        "\n".join(rows[:2] + [rows[2].replace("0,", f"{k * 0.01:g},", 1) for k in range(30)])
    )
    with pytest.raises(DataFormatError, match="hardly rotates"):
        load_wing_kinematics(still, frequency_hz=F_HZ)


def _cli(*argv):
    from templatedesign.cli import kinematics as cli

    parser = argparse.ArgumentParser(prog="templatedesign")
    cli.register(parser.add_subparsers())
    args = parser.parse_args(["kinematics", *argv])
    return args.func(args)


def test_cli_json_and_outputs(capsys, tmp_path):
    f = str(DATA / "mod1_static_155hz_180v.csv")
    assert _cli(f, "--frequency-hz", "155", "--json", "--out", str(tmp_path)) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("stroke_pp_deg", "hinge_pp_deg", "predicted_lift_mg", "predicted_power_mW"):
        assert np.isfinite(doc[key])
    assert (tmp_path / "kinematics.png").stat().st_size > 0
    knots = np.loadtxt(tmp_path / "kinematics_knots.csv", delimiter=",", skiprows=1)
    assert knots.shape == (80, 5)
    assert _cli(f, "--frequency-hz", "155", "--preset", "bigbee", "--spar-distances-mm", "6,5") == 0
    assert "(bigbee)" in capsys.readouterr().out


def test_cli_bad_input(tmp_path):
    f = str(DATA / "mod1_static_155hz_180v.csv")
    with pytest.raises(ConfigError, match="--spar-distances-mm"):
        _cli(f, "--frequency-hz", "155", "--spar-distances-mm", "5,x")
    with pytest.raises(ConfigError, match="no membrane-point distances"):
        _cli(f, "--frequency-hz", "155", "--preset", "bigbee")
    with pytest.raises(ConfigError, match="positive"):
        _cli(f, "--frequency-hz", "-1")
    with pytest.raises(DataFormatError, match="not found"):
        _cli(str(tmp_path / "none.csv"), "--frequency-hz", "155")
    bad = tmp_path / "bad.csv"
    bad.write_text("a,,,b,,c,,d,\nt,x,y,x,y,x,y,x,y\n0,1,2,3,4,5,6,7,8\n0.1,1,2,3,4,5,oops,7,8\n")
    with pytest.raises(DataFormatError) as info:
        _cli(str(bad), "--frequency-hz", "155")
    assert info.value.where.endswith("bad.csv:4:7")


def test_a_file_that_is_not_one_cycle_is_refused(tmp_path):
    path, _ = synthetic_csv(tmp_path, blanks=False)
    lines = path.read_text().splitlines()
    quarter = tmp_path / "quarter.csv"
    quarter.write_text("\n".join(lines[: 2 + 16]) + "\n")  # header rows + a quarter of the cycle
    with pytest.raises(DataFormatError, match="do not describe one flapping cycle") as err:
        load_wing_kinematics(quarter, frequency_hz=F_HZ)
    assert "quarter.csv" in str(err.value)


def test_155hz_video_two_readings_the_spar_is_b_to_d():
    """B->C turns with half the wing's rotation (a linkage point); B->D is a rigid radial line."""
    from templatedesign.models.robobee.data import load_markers

    B, C, D, _ = (load_markers(DATA / "mod1_static_155hz_180v.csv").point(i) for i in range(4))

    def ang(P, Q):
        return np.unwrap(np.arctan2((Q - P)[:, 1], (Q - P)[:, 0]))

    n = np.stack([-(D - B)[:, 1], (D - B)[:, 0]], 1)
    n /= np.linalg.norm(n, axis=1)[:, None]
    c, *_ = np.linalg.lstsq(n, (n * B).sum(1), rcond=None)
    assert np.sqrt(np.mean((n @ c - (n * B).sum(1)) ** 2)) < 0.03  # one centre for all B->D lines
    assert np.polyfit(ang(B, D), ang(B, C), 1)[0] == pytest.approx(0.5, abs=0.03)
    bc, bd = (np.degrees(np.ptp(ang(B, Q))) for Q in (C, D))
    assert bd / bc == pytest.approx(1.83, abs=0.05)
    k = load_wing_kinematics(DATA / "mod1_static_155hz_180v.csv", frequency_hz=155)
    assert k.stroke_pp_deg == pytest.approx(bd, rel=0.02)  # the loader reads B->D
    # the table of the same vehicle and wing at 180 V brackets 155 Hz by 43.8 and 59.6 deg
    assert abs(k.stroke_pp_deg / 55.6 - 1) < 0.2 < abs(bc / 55.6 - 1)
