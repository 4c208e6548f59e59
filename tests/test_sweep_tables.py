"""Summaries of a sweep for people: comparable objectives, columns with units that fit the
terminal, units in the Parquet schema."""

import json
import re

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from templatedesign.cli import main
from templatedesign.sweep import ResultStore, best_designs
from templatedesign.sweep.summary import objective_groups
from templatedesign.sweep.units import column_unit, read_units

#: metrics with long names and long values (the sdab sweep's are like these)
_METRICS = {
    "frequency_hz": 123.456789,
    "mean_lift_mg": 181.23456,
    "peak_actuator_force_mN": 0.000123456,
    "mean_mech_power_mW": -12345.678,
    "specific_lift": 1.1234567,
    "mean_lift": 1.7654321,
    "mean_drag": 0.00098765,
    "peak_actuator_displacement_mm": 0.3,
}


def _rows():
    """Six verified cases: two weights x three lifts; one failed case."""
    rows = []
    rng = np.random.default_rng(3)
    objectives = {  # the best of weight 0.1 beats every case of weight 1.0
        1.0: [0.9, 0.7, 0.8],
        0.1: [0.05, 0.2, 0.1],
    }
    for w, objs in objectives.items():
        for lift, obj in zip([180.0, 250.0, 320.0], objs, strict=True):
            i = len(rows)
            row = {
                "case_id": f"{i:016x}",
                "case_index": i,
                "formulation": "ours",
                "input.weights.power": w,
                "input.constraints.min_lift_mg": lift,
                "status": "Solve_Succeeded",
                "success": True,
                "ok": True,
                "message": "ok",
                "objective": obj,
                "time.solve_s": 1.5,
            }
            for k, v in _METRICS.items():
                row[f"metric.{k}"] = v * (1 + 0.1 * rng.standard_normal())
            row["metric.mean_lift_mg"] = lift + 1.0 + i  # rank by lift: case 5 first
            rows.append(row)
    rows.append(
        {
            "case_id": "f" * 16,
            "case_index": 6,
            "formulation": "ours",
            "input.weights.power": 1.0,
            "input.constraints.min_lift_mg": 5000.0,
            "status": "Infeasible_Problem_Detected",
            "success": False,
            "ok": False,
            "message": "infeasible",
            "objective": 0.0,
        }
    )
    return rows


@pytest.fixture
def results(tmp_path):
    path = tmp_path / "r.parquet"
    with ResultStore(path) as store:
        store.add(_rows())
    return path


def test_objectives_are_ranked_within_groups_of_equal_weights(results):
    df = pd.read_parquet(results)
    groups = objective_groups(df)
    assert set(groups[df["ok"]]) == {"weights.power=1", "weights.power=0.1"}
    best = best_designs(df, 2)
    assert list(best["objective_group"]) == ["weights.power=1"] * 2 + ["weights.power=0.1"] * 2
    np.testing.assert_array_equal(best["objective"], [0.7, 0.8, 0.05, 0.1])
    # one group (equal weights): no group column, the plain ranking
    one = best_designs(df[df["input.weights.power"] == 1.0], 5)
    assert "objective_group" not in one.columns
    np.testing.assert_array_equal(one["objective"], [0.7, 0.8, 0.9])


def test_ranking_by_a_metric_takes_all_cases(results):
    df = pd.read_parquet(results)
    best = best_designs(df, 3, by="mean_lift_mg", descending=True)
    assert "objective_group" not in best.columns
    np.testing.assert_array_equal(best["metric.mean_lift_mg"], [326.0, 323.0, 255.0])
    assert list(best.columns[:3]) == [
        "case_id",
        "input.weights.power",
        "input.constraints.min_lift_mg",
    ]


def test_parquet_schema_holds_each_columns_unit(results):
    schema = pq.read_schema(results)
    unit = {name: schema.field(name).metadata[b"unit"].decode() for name in schema.names}
    assert unit["metric.mean_lift_mg"] == "mg"
    assert unit["metric.frequency_hz"] == "Hz"
    assert unit["metric.peak_actuator_force_mN"] == "mN"
    assert unit["metric.mean_mech_power_mW"] == "mW"
    assert unit["metric.specific_lift"] == "mg/mN"
    assert unit["input.constraints.min_lift_mg"] == "mg"
    assert unit["input.weights.power"] == "-" and unit["objective"] == "-"
    assert unit["time.solve_s"] == "s"
    assert unit["status"] == "" and unit["ok"] == ""  # not a quantity
    assert read_units(results) == unit
    # a model output's mean: its unit comes from the model, not from the name
    assert unit["metric.mean_lift"] == "?"


def test_a_sweeps_units_come_from_its_models(tmp_path):
    """Parameters and model constants get the units their model declares."""
    from templatedesign.models import resonator
    from templatedesign.sweep import run_sweep

    out = tmp_path / "res.parquet"
    run_sweep(
        {"preset": "resonator"},
        grid={"weights.power": [1.0, 0.5], "constraints.max_force_mN": [6.0, 9.0]},
        out=out,
        workers=1,
    )
    units = read_units(out)
    model = resonator()
    for p in model.parameters:
        assert units[f"param.{p.name}"] == (p.unit or "-")
    assert units["input.constraints.max_force_mN"] == "mN"
    assert units["metric.amplitude_x"] == model.coordinates[0].unit
    df = pd.read_parquet(out)
    assert set(units) == set(df.columns)
    assert "?" not in {units[c] for c in df.columns if df[c].dtype.kind == "f"}


_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]\d+)?")


def _summary(capsys, monkeypatch, path, *extra, width=80):
    monkeypatch.setenv("COLUMNS", str(width))
    assert main(["sweep", "--summary", str(path), *extra]) == 0
    return capsys.readouterr().out  # the summary is on stdout, like optimize's table


def test_summary_fits_80_columns_and_never_cuts_a_number(results, capsys, monkeypatch):
    err = _summary(capsys, monkeypatch, results)
    lines = err.splitlines()
    assert max(len(line) for line in lines) <= 80
    assert "…" not in err
    assert "not comparable" in err and "weights.power=0.1" in err
    df = pd.read_parquet(results)
    best = best_designs(df, 5)
    shown = set(_NUMBER.findall(err))
    # every value of the columns shown appears whole (4 significant digits)
    for col in ("objective", "metric.frequency_hz", "input.constraints.min_lift_mg"):
        for v in best[col]:
            assert f"{v:.4g}" in shown, (col, v)
    # the columns left out are named, with the option that shows them
    m = re.search(r"not shown \((\d+) columns.*?\): (.*?); choose with --columns", err, re.S)
    assert m and int(m.group(1)) >= 1
    assert "[mg]" in err and "[Hz]" in err and "[-]" in err  # units on the columns


def test_summary_columns_option(results, capsys, monkeypatch):
    err = _summary(capsys, monkeypatch, results, "--columns", "all")
    assert max(len(line) for line in err.splitlines()) <= 80
    assert "(continued)" in err and "not shown" not in err
    df = pd.read_parquet(results)
    best = best_designs(df, 5)
    shown = set(_NUMBER.findall(err))
    for v in best["metric.mean_drag"]:
        assert f"{v:.4g}" in shown
    err = _summary(capsys, monkeypatch, results, "--columns", "mean_drag,objective")
    assert "mean_drag" in err and "F_peak" not in err
    monkeypatch.setenv("COLUMNS", "80")
    assert main(["sweep", "--summary", str(results), "--columns", "nosuch"]) == 2
    assert "nosuch" in capsys.readouterr().err


def test_summary_by_a_metric(results, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "120")
    args = ["sweep", "--summary", str(results), "--by", "metric.mean_lift_mg", "--descending"]
    assert main([*args, "--top", "2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["metric.mean_lift_mg"] for r in doc["best"]] == [326.0, 323.0]
    assert doc["units"]["metric.mean_lift_mg"] == "mg"
    err = _summary(capsys, monkeypatch, results, "--by", "mean_lift_mg", width=120)
    assert "not comparable" not in err and "best designs by mean_lift_mg" in err


def test_unit_of_a_column_from_its_name():
    assert column_unit("point.hover.metric.mean_lift_mg") == "mg"
    assert column_unit("scenario.1.point.hover.metric.frequency_hz") == "Hz"
    assert column_unit("input.template.stroke_pp_deg") == "deg"
    assert column_unit("verify.lift_error") == "-"
    assert column_unit("param.tau1") is None
    assert column_unit("param.tau1", {"param.tau1": "rad/mm"}) == "rad/mm"
