"""The reports' print and phone rules (in the HTML text; test_report_browser.py measures them in
a browser) and the heat map of a 2-D sweep grid."""

import re

import numpy as np
import pandas as pd
import pytest

from templatedesign.present.html import page
from templatedesign.present.report import design_report, sweep_report
from templatedesign.present.sweep_plots import grid_keys, plot_grid


def _css(text):
    return re.search(r"<style>(.*?)</style>", text, re.S).group(1)


def _block(css, head):
    """The body of the at-rule ``head`` (braces balanced)."""
    i = css.index(head)
    j = css.index("{", i) + 1
    depth = 1
    k = j
    while depth:
        depth += {"{": 1, "}": -1}.get(css[k], 0)
        k += 1
    return css[j : k - 1]


def _rules(block):
    """selector -> declarations of the plain rules of a CSS block."""
    block = re.sub(r"/\*.*?\*/", "", block, flags=re.S)
    return {
        sel.strip(): body for sels, body in re.findall(r"([^{}]+)\{([^{}]*)\}", block)
        for sel in sels.split(",")
    }  # fmt: skip


def test_print_rules_keep_headings_with_their_content_and_figures_whole():
    printed = _rules(_block(_css(page("t", "")), "@media print"))
    for h in ("h1", "h2", "h3"):
        assert "break-after: avoid" in printed[h]
    for el in ("figure", "table", "figcaption"):
        assert "break-inside: avoid" in printed[el]
    assert "size: A4" in _block(_css(page("t", "")), "@page")


def test_phone_rules_stack_the_design_table():
    css = _css(page("t", ""))
    phone = _rules(_block(css, "@media (max-width: 600px)"))
    assert "display: grid" in phone["#design-table tr"]
    # the three value columns share the first line; unit and meaning go below
    for cls in ("orig", "opt", "change"):
        assert "grid-row: 1" in phone[f"#design-table .{cls}"]
    for cls in ("unit", "desc"):
        assert "grid-row: 2" in phone[f"#design-table .{cls}"]
    assert "display: none" in phone["#design-table thead .desc"]


def test_design_table_cells_carry_the_phone_layout_classes():
    doc = {
        "model": "m",
        "success": True,
        "params": {"a": 2.0, "b": 3.0},
        "initial_params": {"a": 1.0, "b": 3.0},
        "metrics": {},
    }
    text = design_report(doc)
    table = re.search(r'<table id="design-table">.*?</table>', text, re.S).group(0)
    for row in re.findall(r"<tr[^>]*>(.*?)</tr>", table, re.S):
        classes = re.findall(r'class="([^"]*)"', row.replace("'", '"'))
        assert [c.split()[-1] for c in classes] == ["key", "unit", "desc", "orig", "opt", "change"]
    assert '<td class="num orig" data-value="1.0">1</td>' in table


def _grid_table():
    """A 2 x 3 grid (weights.power x constraints.min_lift_mg); one case failed."""
    rows = []
    for w in (1.0, 0.5):
        for lift in (180.0, 250.0, 320.0):
            i = len(rows)
            ok = not (w == 0.5 and lift == 320.0)
            rows.append(
                {
                    "case_id": f"{i:016x}",
                    "case_index": i,
                    "input.weights.power": w,
                    "input.constraints.min_lift_mg": lift,
                    "ok": ok,
                    "status": "Solve_Succeeded" if ok else "Infeasible_Problem_Detected",
                    "message": "",
                    "objective": 10 * w + lift / 100 if ok else np.nan,
                    "metric.mean_lift_mg": lift + 0.5 if ok else np.nan,
                }
            )
    return pd.DataFrame(rows)


def test_heat_map_of_a_2x3_grid():
    df = _grid_table()
    assert grid_keys(df) == ("input.constraints.min_lift_mg", "input.weights.power")
    fig = plot_grid(df, units={"input.constraints.min_lift_mg": "mg", "input.weights.power": "-"})
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 2
    objective = np.ma.filled(panels[0].images[0].get_array(), np.nan)
    lift = np.ma.filled(panels[1].images[0].get_array(), np.nan)
    assert objective.shape == lift.shape == (2, 3)  # weights up, lifts across
    # row i: weights.power sorted (0.5, 1.0); column j: min_lift_mg (180, 250, 320)
    for i, w in enumerate((0.5, 1.0)):
        for j, m in enumerate((180.0, 250.0, 320.0)):
            if w == 0.5 and m == 320.0:
                assert np.isnan(objective[i, j]) and np.isnan(lift[i, j])
            else:
                assert objective[i, j] == pytest.approx(10 * w + m / 100)
                assert lift[i, j] == m + 0.5
    crosses = [ln for ln in panels[0].lines if ln.get_marker() == "x"]
    assert len(crosses) == 1 and list(crosses[0].get_xydata()[0]) == [2.0, 0.0]
    assert panels[0].get_xlabel() == "constraints.min_lift_mg [mg]"
    assert panels[1].get_title() == "mean lift [mg]"
    texts = {t.get_text() for t in panels[0].texts}
    assert "11.8" in texts and "6.8" in texts  # each cell's value written in it


def test_heat_map_needs_the_other_inputs_fixed():
    df = _grid_table()
    three = pd.concat([df, df.assign(**{"input.model.k_phi": 30.0})], ignore_index=True)
    three["input.model.k_phi"] = three["input.model.k_phi"].fillna(20.0)
    assert grid_keys(three) is None
    with pytest.raises(ValueError, match="give x and y"):
        plot_grid(three)
    with pytest.raises(ValueError, match="model.k_phi"):
        plot_grid(three, "constraints.min_lift_mg", "weights.power")
    fig = plot_grid(three, where={"model.k_phi": 30.0}, metric="mean_lift_mg")
    assert sum(1 for ax in fig.axes if ax.images) == 2


def test_sweep_report_has_the_heat_map_and_a_table_per_weight():
    df = _grid_table()
    from templatedesign.sweep import best_designs

    best = best_designs(df, 2)
    doc = {
        "path": "g.parquet",
        "cases": 6,
        "by_status": {},
        "best": best.to_dict(orient="records"),
        "units": {"input.constraints.min_lift_mg": "mg", "objective": "-"},
    }
    text = sweep_report(doc, df)
    assert '<figure id="fig-grid">' in text
    assert 'id="best-table"' in text and 'id="best-table-2"' not in text
    groups = re.findall(r'<tr class="group"><th colspan="\d+">(.*?)</th>', text)
    assert groups == ["weights.power=1", "weights.power=0.5"]
    assert "not comparable" in text
    assert "<th>constraints.min_lift_mg [mg]</th>" in text and "<th>objective [-]</th>" in text
    assert 'class="wide"' in text


def test_sweep_result_plot_grid():
    from templatedesign.sweep import SweepResult

    res = SweepResult(_grid_table(), ran=6, skipped=0, failed=1, wall_s=1.0, workers=1)
    fig = res.plot_grid(metric="mean_lift_mg")
    panels = [ax for ax in fig.axes if ax.images]
    assert len(panels) == 2
    assert panels[0].get_xlabel() == "constraints.min_lift_mg [mg]"  # the unit from the name
    assert panels[0].get_ylabel() == "weights.power [-]"


def test_best_designs_of_many_columns_continue_in_a_second_table():
    cols = {f"metric.m{i}_mg": float(i) for i in range(12)}
    best = [{"case_id": "a" * 16, "objective": 1.0, **cols}]
    text = sweep_report({"path": "p", "cases": 1, "by_status": {}, "best": best}, None)
    first = re.search(r'<table id="best-table".*?</table>', text, re.S).group(0)
    second = re.search(r'<table id="best-table-2".*?</table>', text, re.S).group(0)
    assert first.count("<th>") == 9 and second.count("<th>") == 6  # case + 8, case + 5
    assert "<th>case</th>" in second and "m11_mg" in second and "m11_mg" not in first
