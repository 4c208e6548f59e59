"""Tables with units for people: ``simulate`` and ``reproduce`` summaries."""

import json
import re

import pytest

from templatedesign.cli import main


def _rows(text):
    """Rows of a rich table: the cells between the vertical bars."""
    return [
        [c.strip() for c in line.strip("│ ").split("│")]
        for line in text.splitlines()
        if "│" in line
    ]


def test_simulate_prints_a_table_with_units(capsys, monkeypatch):
    from templatedesign.models import resonator

    monkeypatch.setenv("COLUMNS", "100")
    args = ["simulate", "--preset", "resonator", "--frequency-hz", "400", "--amplitude", "2"]
    assert main([*args, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert main(args) == 0
    out = capsys.readouterr().out
    rows = {r[0]: r[1:] for r in _rows(out)}
    model = resonator()
    for p in model.parameters:  # each parameter with its unit and value
        unit, value = rows[p.name]
        assert unit == (p.unit or "-")
        assert float(value) == pytest.approx(doc["params"][p.name], rel=1e-3)
    unit, value = rows["frequency"]
    assert unit == "Hz" and float(value) == 400
    unit, value = rows["peak actuator force"]
    assert unit == "mN" and float(value) == pytest.approx(2.0, rel=1e-3)
    assert rows["mean mech. power"][0] == "mW"
    x = model.coordinate_names[0]
    amplitude = next(k for k in rows if k.startswith(("amplitude", x)) and "amplitude" in k)
    assert rows[amplitude][0] == model.coordinates[0].unit
    assert float(rows[amplitude][1]) == pytest.approx(doc["metrics"][f"amplitude_{x}"], rel=1e-3)
    assert all(r[0] for r in rows.values())  # a unit on every row
    assert "periodic steady state: converged" in out


def test_reproduce_summary_is_a_table(tmp_path, capsys, monkeypatch):
    import templatedesign.reproduce as rep
    from templatedesign.reproduce.base import FigureOutput

    summary = {
        "formulation": "ours",
        "sdab": {
            "original": {"L_w_mm": 17.000000000000004, "tau1": 2.6666666666666665},
            "lift_mg": [97.93712345678901, 181.23456789012345],
            "verified": True,
        },
    }

    def fake(name, out_dir, **kw):
        return FigureOutput(name, summary, [], ["a note"])

    monkeypatch.setattr(rep, "reproduce", fake)
    monkeypatch.setenv("COLUMNS", "100")
    assert main(["reproduce", "table1", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "{" not in err and "2.6666666" not in err  # no dicts, no 16 digits
    lines = {line.split()[0]: line.split()[1:] for line in err.splitlines() if line.strip()}
    assert lines["sdab.original.L_w_mm"] == ["mm", "17"]
    assert lines["sdab.original.tau1"] == ["2.667"]
    assert lines["sdab.lift_mg"] == ["mg", "97.94,", "181.2"]
    assert lines["sdab.verified"] == ["yes"]
    assert re.search(r"quantity\s+unit\s+value", err)
    # --json is the document as before, full precision
    assert main(["reproduce", "table1", "--out", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"]["sdab"]["original"]["tau1"] == 2.6666666666666665
