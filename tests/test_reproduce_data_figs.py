"""Figs. 5 and 6 from the measured data (test copies), quick settings."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from templatedesign.cli.common import jsonable
from templatedesign.errors import ConfigError, DataFormatError
from templatedesign.reproduce.manifest import load_manifest
from templatedesign.reproduce.measured import force_per_volt, robobee_data_dir

DATA = Path(__file__).parent / "data"
SDAB1 = "Param opt manuf 2 - sdab1.csv"  # the authors' file name
TABLES = {"bigbee_orig", "halfbee1_a1", "mod1_a1_redo", "sdab1", "mod4_b_h2"}


def raw_rows(path):
    """(voltage, frequency, angle, spar1, spar2) rows read with the csv module."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))[1:]
    return [tuple(float(c) if c else 0.0 for c in r[:5]) for r in rows if r and all(r[:3])]


def raw_resonance(path):
    """Voltage with the largest Angle/Voltage, its frequency and the value."""
    best = None
    for v, f, a, *_ in raw_rows(path):
        if best is None or a / v > best[2]:
            best = (v, f, a / v)
    return best


@pytest.fixture(scope="module")
def fig5(tmp_path_factory):
    from templatedesign.reproduce import fig5

    return fig5.run(tmp_path_factory.mktemp("fig5"), quick=True, data_dir=DATA)


@pytest.fixture(scope="module")
def fig6(tmp_path_factory):
    from templatedesign.reproduce import fig6

    return fig6.run(tmp_path_factory.mktemp("fig6"), quick=True, data_dir=DATA)


def test_data_files_found_by_the_manifest():
    found = load_manifest().find(DATA)
    assert {e.id for e, _ in found.tables} == TABLES and found.unlisted == []
    paths = {e.id: p.name for e, p in found.tables}
    assert paths["sdab1"] == SDAB1 and paths["mod4_b_h2"] == "mod4_b_h2.csv"
    ((kin, path),) = found.kinematics
    assert path.stem == "mod1_static_155hz_180v" and (kin.frequency_hz, kin.voltage_V) == (155, 180)
    assert robobee_data_dir(DATA) == DATA
    with pytest.raises(DataFormatError, match="no measured data folder"):
        robobee_data_dir(DATA / "missing")


def test_manifest_pairing_and_authors_names():
    man = load_manifest()
    t = man.tables
    assert (t["sdab1"].model, t["mod1_a1_redo"].model) == ("sdab", "sdab-nonlinear")
    assert t["mod4_b_h2"].model == "sdab-nonlinear-highar" and t["bigbee_b1"].model is None
    assert t["bbx_1alx2"].files == ("bbx_1alx2.csv", "Param opt manuf 2 - bbc 1alx2.csv")
    assert [(p.original, p.modified) for p in man.pairs_for("fig6")] == [("sdab1", "mod4_b_h2")]
    assert t["sdab1"].voltage_codes[181.0] == (180.0, "right")
    assert force_per_volt("sdab") == pytest.approx(75.0 / 180.0)
    # every file of the shared measurement folder, under the names it has there, is listed
    shared = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "robobee"
    if shared.is_dir():
        found = man.find(shared)
        assert found.unlisted == [] and len(found.tables) == len(man.tables)


def test_181_volts_is_the_right_wing_at_180(tmp_path):
    from templatedesign.models.robobee.data import load_stroke_frequency

    raw = raw_rows(DATA / SDAB1)
    n181 = sum(1 for r in raw if r[0] == 181)
    assert n181 > 0
    codes = load_manifest().tables["sdab1"].voltage_codes
    t = load_stroke_frequency(DATA / SDAB1, voltage_codes=codes)
    assert set(t.voltage_V) == {180.0}
    assert list(t.sides).count("right") == n181 and list(t.sides).count("left") == len(raw) - n181
    assert any("181 read as 180 V, right wing" in r for r in t.report)


def test_user_manifest_replaces_the_shipped_one(tmp_path):
    from templatedesign.reproduce import fig6

    (tmp_path / "my run 3.csv").write_bytes((DATA / SDAB1).read_bytes())
    (tmp_path / "new.csv").write_bytes((DATA / "mod4_b_h2.csv").read_bytes())
    man = tmp_path / "m.toml"
    man.write_text(
        '[tables.base]\nfiles = ["my run 3.csv"]\nmodel = "sdab"\n'
        "spar_rest_angles_deg = [45.45, 45.8]\n"
        '[tables.base.voltage_codes]\n181 = { voltage_V = 180.0, side = "right" }\n'
        '[tables.mine]\nfiles = ["new.csv"]\nmodel = "sdab-nonlinear-highar"\n'
        "spar_rest_angles_deg = [45.0, 46.0]\n"
        '[pairs.p]\noriginal = "base"\nmodified = "mine"\nfigure = "fig6"\n'
    )
    out = fig6.run(tmp_path / "o", data_dir=tmp_path, manifest=man)
    s = out.summary
    assert (s["original_dataset"], s["modified_dataset"]) == ("base", "mine")
    ref = fig6.run(tmp_path / "r", data_dir=DATA)
    assert s["lift_gain"] == pytest.approx(ref.summary["lift_gain"], rel=1e-12)
    for text, match in (
        ('[tables.a]\nfiles = ["x.csv"]\ncolour = "red"\n', "tables.a.colour"),
        ('[tables.a]\nfiles = ["x.csv"]\nmodel = "sdab-2"\n', "tables.a.model"),
        ('[tables.a]\nfiles = ["x.csv"]\n[pairs.q]\noriginal = "a"\nmodified = "b"\n',
         "pairs.q.modified"),
    ):  # fmt: skip
        man.write_text(text)
        with pytest.raises(ConfigError, match=match):
            load_manifest(man)


def test_fig5_files_and_summary(fig5):
    assert fig5.figure == "fig5"
    names = {p.name for p in fig5.files}
    assert {"fig5.png", "fig5.svg", "fig5_measured.csv", "fig5_model.csv"} <= names
    assert all(p.exists() and p.stat().st_size > 0 for p in fig5.files)
    s = fig5.summary
    json.dumps(jsonable(dict(s)))
    assert s["n_datasets"] == 5 and s["n_with_model"] == 5
    w = s["pairs"]["wing_1a1"]
    assert (w["original_dataset"], w["modified_dataset"]) == ("sdab1", "mod1_a1_redo")
    assert fig5.notes and "Assumption" in fig5.notes[0]


def test_fig5_measured_resonance_matches_raw_table(fig5):
    for name, d in fig5.summary["datasets"].items():
        v, f, peak = raw_resonance(DATA / d["file"])
        if name == "sdab1" and v == 181:  # the right wing at 180 V
            v, peak = 180.0, peak * 181 / 180
        assert d["best_voltage_V"] == v
        assert d["measured_resonance_hz"] == f
        assert d["measured_peak_deg_per_V"] == pytest.approx(peak, rel=1e-12)
    assert fig5.summary["datasets"]["mod1_a1_redo"]["measured_resonance_hz"] == 185.0


def test_fig5_model_sensible(fig5):
    models = fig5.summary["models"]
    assert set(models) == {"sdab", "sdab-nonlinear", "sdab-nonlinear-highar", "bigbee"}
    for m in models.values():
        assert m["n_converged"] == m["n_simulations"] > 0
        for r in m["by_voltage"].values():
            assert 20.0 <= r["resonance_hz"] <= 280.0
            assert 0.05 < r["peak_deg_per_V"] < 2.0
    # a smaller tau1 reflects a stiffer actuator onto the wing: the modified SDAB resonates higher
    res = {k: models[k]["by_voltage"][180.0]["resonance_hz"] for k in ("sdab", "sdab-nonlinear")}
    assert res["sdab-nonlinear"] > res["sdab"]
    # the BigBee (4x larger wing) resonates well below the SDAB
    assert models["bigbee"]["by_voltage"][180.0]["resonance_hz"] < res["sdab"]


def test_fig6_files_and_points(fig6):
    names = {p.name for p in fig6.files}
    assert {"fig6.png", "fig6.svg", "fig6_points.csv"} <= names
    files = fig6.summary["files"]
    json.dumps(jsonable(dict(fig6.summary)))
    for name in ("halfbee1_a1", "mod1_a1_redo", "bigbee_orig"):
        n_pitch = sum(1 for r in raw_rows(DATA / f"{name}.csv") if r[3] != 0 or r[4] != 0)
        assert files[name]["n_points"] == n_pitch > 0
        assert all(lift > 0 for lift in files[name]["lift_mg"])
        assert all(p > 0 for p in files[name]["power_mW"])


def test_fig6_tracked_lift_in_paper_range(fig6):
    d = fig6.summary["files"]["mod1_static_155hz_180v"]
    assert d["source"] == "tracked" and d["voltages_V"] == [180.0]
    # the paper's model predicts about 95 mg for the SDAB wing (135 mg measured, -30 %)
    assert 40.0 < d["max_lift_mg"] < 135.0
    assert 0.5 < d["power_at_max_lift_mW"] < 20.0


def test_fig6_power_is_eq28_for_a_table_row(fig6):
    """power = k V q_act f with q_act solving tau1 x + tau2 x^3 / 3 = stroke amplitude."""
    rows = [r for r in raw_rows(DATA / "mod1_a1_redo.csv") if r[3] != 0]
    v, f, a, *_ = rows[0]
    amp = np.radians(a) / 2
    roots = np.roots([3.6 / 3, 0.0, 1.8, -amp])
    q_act = min(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0)
    expected = 75.0 / 180.0 * v * q_act * f / 1000.0
    assert fig6.summary["files"]["mod1_a1_redo"]["power_mW"][0] == pytest.approx(expected)


def test_fig6_designs_agree_with_model_lift(fig6):
    files = fig6.summary["files"]
    designs = [d for d in files.values() if d["source"] in ("initial design, open loop",
                                                             "optimised design")]  # fmt: skip
    assert designs
    for d in designs:
        # the method of footnote 12 on a design's own cycle is the model's mean lift
        assert d["max_lift_mg"] == pytest.approx(d["model_lift_mg"], rel=1e-9)


def test_fig6_paper_pairing_and_lift_gain(fig6):
    """Original SDAB = sdab1, modified = mod4_b_h2; the gains recomputed from fig6_points.csv."""
    import pandas as pd

    s = fig6.summary
    assert (s["original_dataset"], s["modified_dataset"]) == ("sdab1", "mod4_b_h2")
    pts = pd.read_csv(next(p for p in fig6.files if p.name == "fig6_points.csv"))
    o, m = pts[pts["name"] == "sdab1"], pts[pts["name"] == "mod4_b_h2"]
    n_pitch = sum(1 for r in raw_rows(DATA / SDAB1) if r[3] != 0)
    assert len(o) == n_pitch and set(o["voltage_V"]) == {180.0}  # 181 = right wing at 180 V
    assert s["lift_gain"] == pytest.approx(m["lift_mg"].max() / o["lift_mg"].max() - 1, rel=1e-9)
    v2 = (m["lift_mg"] / m["voltage_V"] ** 2).mean() / (o["lift_mg"] / o["voltage_V"] ** 2).mean()
    assert s["normalised_lift_gain"] == pytest.approx(v2 - 1, rel=1e-9)
    # the points and lift_gain are under the default pitch reading, the authors'
    assert s["pitch_reading"] == "authors" and set(o["pitch_reading"]) == {"authors"}
    assert s["lift_gain"] == s["lift_gain_authors_pitch"]
    assert s["normalised_lift_gain"] == s["normalised_lift_gain_authors_pitch"]
    # the paper: about 30-35 % more lift and voltage-normalised lift; the authors' reading gives
    # about +20 % largest lift, the projected one about +33 %
    assert 0.12 < s["lift_gain"] < 0.28 and 0.2 < s["normalised_lift_gain"] < 0.40
    assert 0.25 < s["lift_gain_projected_pitch"] < 0.40


#: The authors' spar rest angles [deg] and wing lengths [mm] of the Fig. 6 pair's wings (their
#: wing table: membrane length + hinge offset + 3.28 mm root offset).
AUTHORS_WINGS = {"sdab1": ((45.45, 45.8), 12.42 + 2.3 + 3.28),
                 "mod4_b_h2": ((45.0, 46.0), 13.8 + 2.3 + 3.28)}  # fmt: skip


def _authors_pitch(spars, rest):
    """Mean over the recorded columns of acos(1 - tan a / tan a0) [deg] (written out here)."""
    vals = [np.degrees(np.arccos(1 - np.tan(np.radians(a)) / np.tan(np.radians(a0))))
            for a, a0 in zip(spars, rest) if a != 0]  # fmt: skip
    return float(np.mean(vals))


def _ideal_lift_mg(stroke_pp_deg, pitch_deg, f_hz, wing_area, wing_length, n=4000):
    """Mean of (1/2) rho dphi^2 A_w L_w^2 r2^2 1.8 sin(2 alpha) sign(-dphi), alpha = 90 - psi,
    over phi = (S/2) sin wt, psi = -P cos wt (an independent quadrature of the Fig. 6 lift)."""
    th = 2 * np.pi * np.arange(n) / n
    w = 2 * np.pi * f_hz / 1000.0
    dphi = np.radians(stroke_pp_deg) / 2 * w * np.cos(th)
    alpha = np.pi / 2 + np.radians(pitch_deg) * np.cos(th)
    lift = 0.5 * 1.225e-3 * dphi**2 * wing_area * wing_length**2 * 0.551**2
    lift = lift * 1.8 * np.sin(2 * alpha) * np.sign(-dphi)
    return float(np.mean(lift)) * 1000.0 / 9.81


def test_fig6_pitch_readings_and_footnote12(fig6):
    """Both readings of the pitch columns: gains, footnote-12 lift, one-change variants."""
    import pandas as pd

    from templatedesign.reproduce.measured import VARIANTS

    s = fig6.summary
    pts = pd.read_csv(next(p for p in fig6.files if p.name == "fig6_points.csv"))
    # the pitch column of the points is the authors' conversion of the raw table columns
    for name, (rest, _) in AUTHORS_WINGS.items():
        raw = [r for r in raw_rows(DATA / (SDAB1 if name == "sdab1" else f"{name}.csv"))
               if r[3] != 0]  # fmt: skip
        got = pts[pts["name"] == name].sort_values("line")
        want = [_authors_pitch(r[3:5], rest) for r in raw]
        np.testing.assert_allclose(got["pitch_deg"], want, rtol=1e-12)
        # lift of every point by an independent quadrature of the quasi-steady lift
        var = VARIANTS[got["variant"].iloc[0]]
        lift = [_ideal_lift_mg(r[2], p, r[1], var.wing_area_mm2, var.wing_length_mm)
                for r, p in zip(raw, want)]  # fmt: skip
        np.testing.assert_allclose(got["lift_mg"], lift, rtol=1e-6)
    # the two readings: both gains positive, different by more than 5 points
    ga, gp = s["lift_gain_authors_pitch"], s["lift_gain_projected_pitch"]
    assert ga > 0 and gp > 0 and gp - ga > 0.05
    # footnote 12: the paper's model under-predicts the 135 mg measured per SDAB wing; the
    # authors' reading does (by some 10-30 %), the projected reading over-predicts
    assert s["footnote12_measured_lift_mg"] == 135.0 and s["footnote12_dataset"] == "sdab1"
    assert 0.7 * 135 < s["predicted_lift_mg_authors_pitch"] < 0.9 * 135
    assert s["predicted_lift_mg_projected_pitch"] > 135
    assert s["predicted_lift_mg_authors_pitch"] == pytest.approx(s["original_max_lift_mg"])
    # the authors' wing lengths: every lift scales by (L_w / L_w,variant)^2
    lo, lm = (
        AUTHORS_WINGS[n][1] / VARIANTS[m].wing_length_mm
        for n, m in (("sdab1", "sdab"), ("mod4_b_h2", "sdab-nonlinear-highar"))
    )
    assert s["predicted_lift_mg_authors_pitch_authors_wing_length"] == pytest.approx(
        s["predicted_lift_mg_authors_pitch"] * lo**2, rel=1e-9
    )
    assert 1 + s["lift_gain_authors_pitch_authors_wing_length"] == pytest.approx(
        (1 + ga) * (lm / lo) ** 2, rel=1e-9
    )
    # the authors' tau changes the power (q_act = tau^-1(stroke)), not the lift
    assert s["lift_gain_authors_pitch_authors_tau"] == pytest.approx(ga, rel=1e-12)
    assert s["power_at_max_lift_ratio_authors_pitch_authors_tau"] != pytest.approx(
        s["power_at_max_lift_ratio_authors_pitch"], rel=1e-3
    )
    assert any("Pitch readings" in n for n in fig6.notes)


def test_fig6_unknown_pitch_reading():
    from templatedesign.reproduce import fig6

    with pytest.raises(ValueError, match="unknown pitch reading"):
        fig6.measured_rows(load_manifest().find(DATA), pitch_reading="mean")
