"""A design result written as JSON reads back as the same result (DesignResult.from_json).

Known answer: the result that was written, compared field by field (numbers exactly: JSON keeps
a float64 to the bit), for a single-point and a multi-point design, from a string and a path;
and what ``optimize --json`` prints is ``to_json()`` of the result it reads back as.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from helpers import HANG_GUARD_S

from templatedesign import DataFormatError, DesignResult
from templatedesign.config.files import build, load_config
from templatedesign.config.schema import validate
from templatedesign.design.operating_points import MultiPointResult

ROOT = Path(__file__).resolve().parents[1]


def same(a, b, where="") -> None:
    """``a`` equals ``b``: mappings by key, arrays element-wise, NaN equal to NaN."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (where, set(a) ^ set(b))
        for k in a:
            same(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        np.testing.assert_array_equal(np.asarray(a, dtype=float), np.asarray(b), err_msg=where)
        assert np.shape(a) == np.shape(b), where
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), where
    elif isinstance(a, (list, tuple)) and not isinstance(b, (list, tuple)):
        raise AssertionError(f"{where}: {a!r} != {b!r}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{where}[{i}]")
    else:
        assert a == b, (where, a, b)


def same_result(r: DesignResult, back: DesignResult) -> None:
    for name in ("success", "status", "message", "params", "metrics", "initial_params",
                 "initial_metrics", "active_constraints", "constraints", "trajectory",
                 "initial_trajectory", "x", "warnings"):  # fmt: skip
        same(getattr(r, name), getattr(back, name), name)
    same(r.solver.to_dict(), back.solver.to_dict(), "solver")
    if r.verification is None:
        assert back.verification is None
    else:
        for f in fields(r.verification):
            same(getattr(r.verification, f.name), getattr(back.verification, f.name), f.name)
    for k, v in r.record.items():
        same(v, back.record[k], f"record.{k}")
    assert back.model is None and back.warm_start is None


@pytest.fixture(scope="module")
def single():
    built = build(validate({"preset": "sdab"}))
    r = built.solve(built.problem())
    from templatedesign.config.files import formulation_record

    return r.__class__(
        **{f.name: getattr(r, f.name) for f in fields(r) if f.name != "record"},
        record={"formulation": formulation_record(built), "figures": []},
    )


def test_a_single_point_result_reads_back_from_a_string_and_a_path(single, tmp_path):
    r = single
    assert r.verification is not None and r.trajectory and r.verification.trajectory
    text = r.to_json()
    back = DesignResult.from_json(text)
    same_result(r, back)
    assert back.record["model"] == r.model.name
    assert back.record["coordinates"] == list(r.model.coordinate_names)
    assert back.record["formulation"] == r.record["formulation"]  # the formulation record
    path = tmp_path / "design.json"
    path.write_text(text)
    same_result(r, DesignResult.from_json(path))
    same_result(r, DesignResult.from_json(str(path)))
    assert json.loads(back.to_json()) == json.loads(text)  # written again, the same document


def test_a_result_read_back_plots_and_names_what_it_cannot_do(single):
    import matplotlib.pyplot as plt

    back = DesignResult.from_json(single.to_json())
    ax = back.plot()
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert any(lb.startswith(single.model.coordinate_names[0]) for lb in labels)
    q = np.asarray(single.trajectory["q"])
    drawn = [ln for ln in ax.get_lines() if ln.get_label().endswith("optimised")]
    assert drawn and np.ptp(drawn[0].get_ydata()) > 0
    assert len(drawn) == q.shape[1]
    plt.close("all")
    assert "DesignResult" in back._repr_html_()
    with pytest.raises(ValueError, match="JSON"):
        back.animate()


def test_bad_documents_are_refused_with_where(tmp_path):
    with pytest.raises(DataFormatError, match="cannot read") as info:
        DesignResult.from_json(tmp_path / "nosuch.json")
    assert "nosuch.json" in str(info.value)
    with pytest.raises(DataFormatError, match="not a JSON document"):
        DesignResult.from_json("{not json")
    with pytest.raises(DataFormatError, match="design result"):
        DesignResult.from_json('{"a": 1}')
    with pytest.raises(DataFormatError, match="multi-point"):
        DesignResult.from_json('{"params": {}, "operating_points": []}')
    with pytest.raises(DataFormatError, match="single-point"):
        MultiPointResult.from_json('{"params": {}}')


def test_optimize_json_is_to_json_of_the_result_it_reads_back_as():
    out = subprocess.run(
        [sys.executable, "-m", "templatedesign", "optimize", "--preset", "sdab", "--json",
         "--no-plots", "--trajectory"],
        capture_output=True, text=True, timeout=HANG_GUARD_S, cwd=ROOT,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    back = DesignResult.from_json(out.stdout)
    assert json.loads(back.to_json()) == doc  # one writer: the printed document is to_json()
    assert back.params == doc["params"] and back.record["model"] == doc["model"]
    np.testing.assert_array_equal(back.trajectory["q"][:, 0], doc["trajectory"]["q"]["phi"])


HOVER_CLIMB = """
preset = "sdab"
[[operating_points]]
name = "hover"
"constraints.min_lift_mg" = 180
[[operating_points]]
name = "climb"
"template.stroke_pp_deg" = 110
"constraints.min_lift_mg" = 240
"""


@pytest.mark.slow
def test_a_multi_point_result_reads_back(tmp_path):
    f = tmp_path / "envelope.toml"
    f.write_text(HOVER_CLIMB)
    res = build(validate(load_config(f))).solve_points()
    text = res.to_json()
    path = tmp_path / "points.json"
    path.write_text(text)
    for back in (MultiPointResult.from_json(text), MultiPointResult.from_json(path)):
        assert (back.success, back.status, back.message) == (res.success, res.status, res.message)
        same(res.params, back.params, "params")
        same(res.solver, back.solver, "solver")
        same(res.x, back.x, "x")
        assert [(n, w) for n, w, _r in back.points] == [(n, w) for n, w, _r in res.points]
        for (_n, _w, r), (_m, _v, b) in zip(res.points, back.points, strict=True):
            same_result(r, b)
        assert back.warnings == res.warnings and back.ok == res.ok
        assert json.loads(back.to_json()) == json.loads(text)
    # the §5 part alone (no cycle block) still reads: each point's params and metrics
    doc = json.loads(text)
    del doc["cycle"]
    short = MultiPointResult.from_json(doc)
    for (_n, _w, r), (_m, _v, b) in zip(res.points, short.points, strict=True):
        same(r.params, b.params, "params")
        same(r.metrics, b.metrics, "metrics")
        same(r.constraints, b.constraints, "constraints")
