"""Figs. 5 and 6 from the measured data (test copies), quick settings."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from templatedesign.cli.common import jsonable
from templatedesign.errors import DataFormatError
from templatedesign.reproduce.measured import (
    dataset_info,
    force_per_volt,
    kinematics_files,
    robobee_data_dir,
    stroke_frequency_files,
)

DATA = Path(__file__).parent / "data"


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


def test_data_files_found():
    names = {p.stem for p in stroke_frequency_files(DATA)}
    assert names == {"bigbee_orig", "halfbee1_a1", "mod1_a1_redo"}
    (kin,) = kinematics_files(DATA)
    assert kin[0].stem == "mod1_static_155hz_180v" and kin[1:] == (155.0, 180.0)
    assert robobee_data_dir(DATA) == DATA
    with pytest.raises(DataFormatError, match="no measured data folder"):
        robobee_data_dir(DATA / "missing")


def test_dataset_pairing():
    assert dataset_info("halfbee1_a1").variant == "sdab"
    assert dataset_info("mod1_a1_redo").variant == "sdab-nonlinear"
    assert dataset_info("mod4_b_h2").variant == "sdab-nonlinear-highar"
    assert dataset_info("bigbee_orig").variant == "bigbee"
    assert dataset_info("bigbee_b1").variant is None
    assert force_per_volt("sdab") == pytest.approx(75.0 / 180.0)


def test_fig5_files_and_summary(fig5):
    assert fig5.figure == "fig5"
    names = {p.name for p in fig5.files}
    assert {"fig5.png", "fig5.svg", "fig5_measured.csv", "fig5_model.csv"} <= names
    assert all(p.exists() and p.stat().st_size > 0 for p in fig5.files)
    s = fig5.summary
    json.dumps(jsonable(dict(s)))
    assert s["n_datasets"] == 3 and s["n_with_model"] == 3
    assert fig5.notes and "Assumption" in fig5.notes[0]


def test_fig5_measured_resonance_matches_raw_table(fig5):
    for name, d in fig5.summary["datasets"].items():
        v, f, peak = raw_resonance(DATA / f"{name}.csv")
        assert d["best_voltage_V"] == v
        assert d["measured_resonance_hz"] == f
        assert d["measured_peak_deg_per_V"] == pytest.approx(peak, rel=1e-12)
    assert fig5.summary["datasets"]["mod1_a1_redo"]["measured_resonance_hz"] == 185.0


def test_fig5_model_sensible(fig5):
    models = fig5.summary["models"]
    assert set(models) == {"sdab", "sdab-nonlinear", "bigbee"}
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
        assert d["max_lift_mg"] == pytest.approx(d["model_lift_mg"], rel=0.05)
