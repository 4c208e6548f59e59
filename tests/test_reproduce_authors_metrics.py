"""Fig. 3 and Fig. 4C on the authors' metrics (FD∞, the peak aerodynamic part of the actuator
force) and Fig. 4C on their grid: each summary number recomputed from the written table."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from templatedesign.reproduce import reproduce
from templatedesign.reproduce.fig4c import (
    AUTHORS_DELTA_WEIGHTS,
    DELTA_PULL_TARGET_MS,
    authors_cases,
    authors_grid,
    delta_pull_weight,
)

REF = 75.0 * 0.3  # the SDAB actuator: 75 mN x 0.3 mm


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("authors_metrics")


def _demeaned_slope(df: pd.DataFrame, y: pd.Series) -> float:
    """The pooled exponent a second way: log y and log arc demeaned within each requested lift."""
    g = df.groupby("input.constraints.min_lift_mg")
    ly = np.log(y) - np.log(y).groupby(df["input.constraints.min_lift_mg"]).transform("mean")
    lx = np.log(df["arc_mm"]) - g["arc_mm"].transform(lambda v: np.log(v).mean())
    return float((lx * ly).sum() / (lx * lx).sum())


def _fig3_checks(s: dict, df: pd.DataFrame) -> None:
    df = df[df["ok"]]
    fd = df["metric.peak_aero_actuator_force_mN"]
    # FD∞ is a part of the actuator force (at resonance inertia and stiffness may cancel part of
    # it, so it can exceed the peak of the whole force)
    assert np.all(fd > 0)
    mact = fd * df["metric.peak_actuator_displacement_mm"] / REF
    assert np.allclose(df["m_act_authors"], mact)
    k = _demeaned_slope(df, df["metric.mean_lift_mg"] / mact)
    assert s["exponent_authors_metric"] == pytest.approx(k, rel=1e-8)
    lo, hi = s["exponent_authors_metric_ci"]
    assert lo < s["exponent_authors_metric"] < hi
    assert s["designs_authors_metric"] == len(df)
    # the current keys still hold our metric (the whole peak force)
    k_ours = _demeaned_slope(df, df["lift_per_mact"])
    assert s["mact_vs_arc_exponent"] == pytest.approx(k_ours, rel=1e-8)
    assert "ours" in s["exponent_metric"] and "FD" in s["exponent_authors_metric_meaning"]


def test_fig3_reports_the_exponent_on_the_authors_metric(out):
    res = reproduce("fig3", out / "fig3", quick=True, workers=2)
    s = res.summary
    _fig3_checks(s, pd.read_csv(out / "fig3" / "fig3.csv"))
    # at quick scale (3 strokes x 3 lifts) the authors' metric already falls with the arc
    assert s["exponent_authors_metric"] < 0 < s["mact_vs_arc_exponent"]


@pytest.mark.slow
def test_fig3_authors_metric_exponent_near_minus_one_on_the_default_grid(out):
    """The scaling prediction (27), k = -1, on the default grid (196 designs, about a minute on
    two workers) under the authors' metric; ours stays positive."""
    res = reproduce("fig3", out / "fig3_full", quick=False, workers=2)
    s = res.summary
    _fig3_checks(s, pd.read_csv(out / "fig3_full" / "fig3.csv"))
    assert abs(s["exponent_authors_metric"] + 1.0) < 0.15
    lo, hi = s["exponent_authors_metric_ci"]
    assert lo < -1.0 < hi
    assert s["mact_vs_arc_exponent"] > 0


def test_delta_pull_stands_for_the_authors_delta_squared_term():
    """w (delta / delta_t - 1)^2 against 1/2 Q_dt delta^2 / (0.75 x 75 mN): their term over
    their peak term, at the knot times of 50-300 Hz."""
    for q_dt in AUTHORS_DELTA_WEIGHTS:
        w = delta_pull_weight(q_dt, force_ref_mN=75.0)
        for f in (50.0, 160.0, 300.0):
            delta = 1000.0 / (80 * f)
            ours = w * (delta / DELTA_PULL_TARGET_MS - 1.0) ** 2
            theirs = 0.5 * q_dt * delta**2 / (0.75 * 75.0)
            assert ours == pytest.approx(theirs, rel=2.1e-3)
    full = authors_cases(False, force_ref_mN=75.0)
    assert len(full) == 2 * 10
    lows = sorted({c["constraints.tau2_min_ratio"] for c in full})
    assert np.allclose(lows, np.linspace(0, 3, 10))
    assert all(
        c["constraints.tau2_max_ratio"] == pytest.approx(c["constraints.tau2_min_ratio"] + 0.1)
        for c in full
    )
    g = authors_grid(False)
    assert np.allclose(g["model.k_phi"], np.linspace(20, 70, 8))
    assert g["template.stroke_pp_deg"] == [90.0, 120.0]
    assert g["constraints.density_min"] == [0.01, 0.013]


def test_fig4c_authors_grid_and_metric(out):
    res = reproduce("fig4c", out / "fig4c", quick=True, workers=2)
    s = res.summary
    a = s["authors_grid"]
    assert "FD" in a["metric"] and "ours" in s["specific_lift_metric"]
    assert a["designs"] == 16 and a["verified"] >= 14
    assert a["grid"]["authors_delta_weights"] == list(AUTHORS_DELTA_WEIGHTS)
    df = pd.read_csv(out / "fig4c" / "fig4c_authors_grid.csv")
    ok = df[df["ok"]]
    # each design in its bin: r tau1 <= tau2 <= (r + 0.1) tau1
    t1, t2, r = ok["param.tau1"], ok["param.tau2"], ok["ratio_bin"]
    assert np.all(t2 >= r * t1 - 1e-6) and np.all(t2 <= (r + 0.1) * t1 + 1e-6)
    # the template's stroke is the requested one (peak to peak)
    assert set(ok["input.template.stroke_pp_deg"]) == {90.0, 120.0}
    # the authors' specific lift, from its definition
    sl = ok["metric.mean_lift_mg"] / ok["metric.peak_aero_actuator_force_mN"]
    assert np.allclose(ok["specific_lift_authors"], sl)
    assert a["specific_lift_fd_range"] == pytest.approx([sl.min(), sl.max()])
    # the gain, a second way: best over the bins against bin 0, per group
    keys = [
        "input.constraints.min_lift_mg",
        "input.model.k_phi",
        "input.template.stroke_pp_deg",
        "input.weights.pull.delta.weight",
        "input.constraints.density_min",
    ]
    gains = []
    for _, g in ok.assign(sl=sl).groupby(keys):
        lin = g[g["input.constraints.tau2_min_ratio"] == 0.0]
        if len(lin):
            gains.append(g["sl"].max() / lin["sl"].iloc[0] - 1)
    assert a["groups"] == len(gains)
    assert a["max_gain_specific_lift_fd"] == pytest.approx(max(gains), rel=1e-9)
    # a stronger pull to short knot times gives a higher frequency, all else equal
    lin = ok[ok["ratio_bin"] == 0.0]
    for _, g in lin.groupby(["input.model.k_phi", "input.template.stroke_pp_deg"]):
        g = g.sort_values("authors_delta_weight")
        if len(g) == 2:
            assert g["metric.frequency_hz"].iloc[1] > g["metric.frequency_hz"].iloc[0]
    # the FD∞ range on our grid
    ours = pd.read_csv(out / "fig4c" / "fig4c.csv")
    ours = ours[ours["ok"]]
    s_ours = ours["metric.mean_lift_mg"] / ours["metric.peak_aero_actuator_force_mN"]
    assert s["specific_lift_fd_range"] == pytest.approx([s_ours.min(), s_ours.max()])
