"""The paper's figures and tables at --quick scale: files, summaries, and checks that can fail."""

import json

import numpy as np
import pandas as pd
import pytest

from templatedesign.reproduce import reproduce


def _files_ok(res, name):
    suffixes = {p.suffix for p in res.files}
    assert {".csv"} <= suffixes
    if name != "table1":
        assert {".png", ".svg"} <= suffixes
    for p in res.files:
        assert p.exists() and p.stat().st_size > 0


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("reproduce")


def test_fig4d_nonlinear_problem_is_never_worse_in_its_objective(out):
    res = reproduce("fig4d", out / "fig4d", quick=True, workers=1)
    _files_ok(res, "fig4d")
    s = res.summary
    assert s["all_succeeded"] and s["all_verified"]
    assert len(s["gains"]) == len(s["weights"]) == len(s["objective_gains"])
    # The linear design is feasible for the nonlinear problem: no objective may be worse.
    assert min(s["objective_gains"]) >= -1e-6
    # With the weight on peak force, the lift being fixed, specific lift cannot drop either.
    assert s["gains"][0] >= -0.005
    df = pd.read_csv(out / "fig4d" / "fig4d.csv")
    # The gains recomputed from the written designs: lift / peak force, nonlinear over linear.
    for t in ("linear", "nonlinear"):
        d = df[df.transmission == t]
        sl = d["metric.mean_lift_mg"] / d["metric.peak_actuator_force_mN"]
        assert np.allclose(sl, d["metric.specific_lift"], rtol=1e-9)
    by = df.pivot(index="weight_ratio", columns="transmission", values="metric.specific_lift")
    gains = (by["nonlinear"] / by["linear"] - 1).to_numpy()
    assert np.allclose(gains, s["gains"], rtol=0, atol=1e-12)
    assert s["weights"] == pytest.approx(by.index.to_list())
    lin = df[df.transmission == "linear"]
    assert np.allclose(lin["param.tau2"], 0.0, atol=1e-8)
    nl = df[df.transmission == "nonlinear"]
    assert np.all(nl["param.tau2"] <= 2 * nl["param.tau1"] + 1e-6)


def test_fig3_exponent_and_interval(out):
    res = reproduce("fig3", out / "fig3", quick=True, workers=2)
    _files_ok(res, "fig3")
    s = res.summary
    assert s["designs"] == 9 and s["verified"] >= 8
    lo, hi = s["exponent_ci"]
    assert lo < s["mact_vs_arc_exponent"] < hi
    # Second way: demean log(lift/m_act) and log(arc) within each requested lift, then one slope.
    df = pd.read_csv(out / "fig3" / "fig3.csv")
    df = df[df["ok"]]
    g = df.groupby("input.constraints.min_lift_mg")
    y = np.log(df["lift_per_mact"]) - g["lift_per_mact"].transform(lambda v: np.log(v).mean())
    x = np.log(df["arc_mm"]) - g["arc_mm"].transform(lambda v: np.log(v).mean())
    assert float((x * y).sum() / (x * x).sum()) == pytest.approx(
        s["mact_vs_arc_exponent"], rel=1e-8
    )
    # m_act from its definition: peak force x peak displacement / (75 mN x 0.3 mm).
    m = df["metric.peak_actuator_force_mN"] * df["metric.peak_actuator_displacement_mm"] / 22.5
    assert np.allclose(df["m_act"], m)
    # More lift costs more power (eq. 28).
    assert s["lift_vs_power_exponent"] > 0
    # The exponent by requested lift: an ordinary fit of each group on its own.
    for lift, grp in df.groupby("input.constraints.min_lift_mg"):
        if len(grp) >= 2 and np.ptp(np.log(grp["arc_mm"])) > 1e-6:
            k = np.polyfit(np.log(grp["arc_mm"]), np.log(grp["lift_per_mact"]), 1)[0]
            assert s["exponent_by_lift"][f"{lift:g}"] == pytest.approx(k, rel=1e-6, abs=1e-9)


def test_power_fit_recovers_a_known_exponent():
    """y = c_g x^k with one intercept per group and lognormal noise: k within its interval."""
    from templatedesign.reproduce.common import power_fit

    rng = np.random.default_rng(0)
    x = np.exp(rng.uniform(0, 1, 300))
    g = rng.integers(0, 4, 300)
    y = np.exp(0.3 * g) * x**-1.0 * np.exp(0.01 * rng.normal(size=300))
    fit = power_fit(y, x, g)
    assert fit["exponent"] == pytest.approx(-1.0, abs=0.01)
    assert fit["ci"][0] < -1.0 < fit["ci"][1] and fit["r2"] > 0.99
    exact = power_fit(2.0 * x**1.5, x)
    assert exact["exponent"] == pytest.approx(1.5, rel=1e-12) and exact["stderr"] < 1e-10


def test_fig4c_designs_and_stiffness_ratio(out):
    res = reproduce("fig4c", out / "fig4c", quick=True, workers=2)
    _files_ok(res, "fig4c")
    s = res.summary
    assert s["designs"] == 18 and s["succeeded"] >= 17
    df = pd.read_csv(out / "fig4c" / "fig4c.csv")
    ok = df[df["ok"]]
    k = ok["input.model.k_phi"]
    assert np.allclose(ok["k_tilde"], k / (k + 240.0 / ok["param.tau1"] ** 2))
    assert np.all(
        ok["param.tau2"] <= ok["input.constraints.tau2_max_ratio"] * ok["param.tau1"] + 1e-6
    )
    assert np.all(ok["metric.mean_lift_mg"] >= ok["input.constraints.min_lift_mg"] * (1 - 1e-6))
    # Stiffer strokes resonate higher: at equal lift, frequency rises with k_phi for linear designs.
    # Equal lift: the lift floor is active (at 180 mg and k_phi = 160 the optimum lifts more than
    # the floor asks, at 190 Hz against 201 Hz at k_phi = 90; IPOPT stops there at its iteration
    # limit, the reduced path of the default backend solves it)
    lift_held = ok["active_constraints"].fillna("").str.contains("output:lift:min_mean")
    lin = ok[(ok["input.constraints.tau2_max_ratio"] == 0.0) & lift_held]
    assert len(lin) >= 4
    for _, grp in lin.groupby("input.constraints.min_lift_mg"):
        f = grp.sort_values("input.model.k_phi")["metric.frequency_hz"].to_numpy()
        assert np.all(np.diff(f) > 0)


def test_fig2_optimum_is_lowest_feasible_point_of_its_slices(out):
    res = reproduce("fig2", out / "fig2", quick=True)
    _files_ok(res, "fig2")
    s = res.summary
    assert {"actuator_displacement", "output:lift:min_mean"} <= set(s["active_constraints"])
    assert s["linearised_displacement_is_conservative"]
    assert s["evaluated"] >= 0.8 * s["grid_points"]
    df = pd.read_csv(out / "fig2" / "fig2.csv")
    margins = [
        c for c in df.columns if c.startswith("margin.") and "exact" not in c and "series" not in c
    ]
    feasible = df[(df[margins].fillna(-1) >= -1e-7).all(axis=1)]
    assert len(feasible) > 5
    assert feasible["objective"].min() >= s["objective"] * (1 - 1e-4)


def test_table1_original_columns_are_the_papers(out):
    res = reproduce("table1", out / "table1", quick=True)
    _files_ok(res, "table1")
    sd, bb = res.summary["sdab"], res.summary["bigbee"]
    # The original rows flap at their templates' drive frequencies (SDAB 160 Hz, BigBee 80 Hz).
    assert sd["original_frequency_hz"] == pytest.approx(160.0, rel=1e-12)
    assert bb["original_frequency_hz"] == pytest.approx(80.0, rel=1e-12)
    assert sd["original"]["L_w_mm"] == pytest.approx(17.0, rel=1e-3)
    assert sd["original"]["A_w_mm2"] == pytest.approx(54.4)
    assert sd["original"]["tau1"] == pytest.approx(2.666, rel=1e-3)
    assert bb["original"]["L_w_mm"] == pytest.approx(25.5, rel=1e-3)
    assert bb["original"]["A_w_mm2"] == pytest.approx(179.0)
    assert sd["lift_mg"][1] == pytest.approx(180.0, rel=5e-3)
    assert bb["lift_mg"][1] == pytest.approx(250.0, rel=5e-3)
    assert sd["verified"] and bb["verified"]
    md = (out / "table1" / "table1.md").read_text()
    assert md.count("\n") == 6 and "| sdab | optimised |" in md


def test_pareto_front_is_monotone_and_dominates_the_original(out):
    res = reproduce("pareto", out / "pareto", quick=True)
    _files_ok(res, "pareto")
    s = res.summary
    lift, power = np.array(s["front_lift_mg"]), np.array(s["front_power_mW"])
    assert len(lift) >= 3
    assert np.all(np.diff(lift) > 0) and np.all(np.diff(power) > 0)
    o = s["original"]
    assert o["power_mW"] >= np.interp(o["lift_mg"], lift, power) * (1 - 1e-6)
    df = pd.read_csv(out / "pareto" / "pareto.csv")
    ok = df[df["success"]]
    assert np.all(ok["metric.peak_actuator_force_mN"] <= s["max_force_mN"] * (1 + 1e-6))


def test_reproduce_cli_json(tmp_path, capsys):
    from templatedesign.cli import main

    assert main(["reproduce", "table1", "--quick", "--json", "--out", str(tmp_path)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["figure"] == "table1" and doc["formulation"] == "ours"
    assert set(doc["summary"]) == {"formulation", "sdab", "bigbee"}
    assert main(["reproduce", "fig4d", "--workers", "0", "--out", str(tmp_path)]) == 2


def test_packaged_measured_data_is_the_shared_data(tmp_path):
    from pathlib import Path

    from templatedesign.reproduce.measured import PACKAGED, robobee_data_dir

    tests_data = Path(__file__).parent / "data"
    copies = [p for p in tests_data.glob("*.csv")]
    assert copies
    for p in copies:  # the test copies and the packaged copy are the same measurements
        match = list(PACKAGED.glob(f"*/{p.name}"))
        assert len(match) == 1 and match[0].read_bytes() == p.read_bytes()
    assert robobee_data_dir(PACKAGED) == PACKAGED
    assert (PACKAGED / "normstroke").is_dir() and (PACKAGED / "kinematics").is_dir()


def test_reproduce_all_records_a_failing_figure_and_goes_on(tmp_path, monkeypatch, capsys):
    import templatedesign.reproduce as rep
    from templatedesign.cli import main

    monkeypatch.setattr(rep, "FIGURES", {"fig5": "fig5", "table1": "table1"})
    empty = tmp_path / "empty"
    empty.mkdir()
    code = main(
        [
            "reproduce",
            "all",
            "--quick",
            "--json",
            "--out",
            str(tmp_path / "o"),
            "--data-dir",
            str(empty),
        ]
    )
    assert code == 1
    doc = json.loads(capsys.readouterr().out)
    assert "error" in doc["summary"]["fig5"]
    assert set(doc["summary"]["table1"]) == {"formulation", "sdab", "bigbee"}
    assert (
        main(
            ["reproduce", "fig5", "--quick", "--out", str(tmp_path / "o"), "--data-dir", str(empty)]
        )
        == 2
    )
    assert (
        main(["reproduce", "fig5", "--out", str(tmp_path), "--data-dir", str(tmp_path / "nope")])
        == 2
    )


def test_fig4c_gain_at_requested_lift_recomputed_and_worker_independent(tmp_path):
    """max_gain_at_requested_lift from fig4c.parquet by a second computation; 1 and 2 workers."""
    one = reproduce("fig4c", tmp_path / "w1", quick=True, workers=1)
    two = reproduce("fig4c", tmp_path / "w2", quick=True, workers=2)
    a = pd.read_parquet(tmp_path / "w1" / "fig4c.parquet").sort_values("case_id")
    b = pd.read_parquet(tmp_path / "w2" / "fig4c.parquet").sort_values("case_id")
    assert list(a["case_id"]) == list(b["case_id"]) and len(a) == 18
    cols = [c for c in a.columns if c.startswith(("param.", "metric."))]
    np.testing.assert_array_equal(a[cols].to_numpy(), b[cols].to_numpy())
    for key in ("max_gain_at_requested_lift", "max_nonlinear_gain", "max_lift_overshoot"):
        assert one.summary[key] == two.summary[key]
    # Second computation: plain loops over the verified designs of the results file.
    groups: dict = {}
    for _, r in a[a["ok"].astype(bool)].iterrows():
        want = r["input.constraints.min_lift_mg"]
        if abs(r["metric.mean_lift_mg"] - want) > 0.01 * want:
            continue  # not at the requested lift
        key = (want, r["input.model.k_phi"], r["input.constraints.density_min"])
        sl = r["metric.mean_lift_mg"] / r["metric.peak_actuator_force_mN"]
        groups.setdefault(key, {})[r["input.constraints.tau2_max_ratio"]] = sl
    gains = [max(g.values()) / g[0.0] - 1 for g in groups.values() if 0.0 in g]
    assert gains and one.summary["groups_at_requested_lift"] == len(gains)
    assert one.summary["max_gain_at_requested_lift"] == pytest.approx(max(gains), abs=1e-12)
    # Overshooting designs exist and are the only source of the larger gains.
    lift = a["metric.mean_lift_mg"] / a["input.constraints.min_lift_mg"] - 1
    assert one.summary["max_lift_overshoot"] == pytest.approx(lift[a["ok"]].max(), rel=1e-12)
    assert one.summary["max_nonlinear_gain"] >= one.summary["max_gain_at_requested_lift"]


def test_reproduce_under_the_paper_formulation(tmp_path, capsys):
    from templatedesign.cli import main

    code = main(["reproduce", "table1", "--formulation", "paper", "--json", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["formulation"] == "authors" == doc["summary"]["formulation"]
    sd = doc["summary"]["sdab"]["optimised"]
    # the paper's nonlinear optimum (to IPOPT's tolerance of the authors' code, 1e-3)
    assert sd["tau2"] == pytest.approx(2 * sd["tau1"], rel=1e-3)
    code = main(["reproduce", "table1", "--set", "constraints.nope=1", "--out", str(tmp_path)])
    assert code == 2
