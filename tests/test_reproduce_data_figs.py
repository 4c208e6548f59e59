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
        '[tables.base.voltage_codes]\n181 = { voltage_V = 180.0, side = "right" }\n'
        '[tables.mine]\nfiles = ["new.csv"]\nmodel = "sdab-nonlinear-highar"\n'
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
    # the paper: about 30-35 % more lift and voltage-normalised lift
    assert 0.25 < s["lift_gain"] < 0.40 and 0.2 < s["normalised_lift_gain"] < 0.40
