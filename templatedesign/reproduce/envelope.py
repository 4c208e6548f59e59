"""Beyond the paper: one SDAB wing for hover and climb, robust to manufacturing variance.

Three hardware designs of the SDAB wing:

- ``hover``: the paper's single operating point (180 mg at the nominal template);
- ``envelope``: hover plus a climb point (more lift, 240 mg, at a larger stroke, 110 deg peak to
  peak), one hardware for both, each point at its own drive frequency;
- ``robust``: the envelope with every constraint holding for the stroke stiffness k_phi and the
  actuator stiffness k_act each 10 % off (the four corners and the nominal model),
  the drive retuned per scenario as it would be on a real vehicle; the objective is the worst
  scenario's (epigraph form).

Each hardware is then evaluated at every point of every scenario with its hardware held fixed
(only the drive frequency and the motion's perturbation free): whether it meets the point's lift
floor, and at what peak actuator force and power. A hardware that cannot serve a point is reported
with the reason and the stroke its transmission reaches at the actuator's displacement limit. The
price of the envelope and of robustness is the peak force and power the nominal hover costs on
each hardware; what robustness buys is the lower worst objective over the scenarios.
"""

from __future__ import annotations

import itertools
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..present.plots import save_figure
from .base import FigureOutput, write_table
from .common import solve_config

__all__ = ["run", "POINTS", "SPREAD"]

#: The operating points: name -> overrides of the SDAB config.
POINTS: dict[str, dict[str, Any]] = {
    "hover": {"constraints": {"min_lift_mg": 180.0}},
    "climb": {"constraints": {"min_lift_mg": 240.0}, "template": {"stroke_pp_deg": 110.0}},
}
#: Relative spread of the model constants of the robust design.
SPREAD = 0.10
NOMINAL = {"k_phi": 30.0, "k_act": 240.0}
_FAILURE_KEYS = (
    "design",
    "point",
    "scenario.k_phi",
    "scenario.k_act",
    "max_stroke_pp_deg",
    "reason",
)


def _point_config(name: str, extra: dict | None = None) -> dict[str, Any]:
    raw: dict[str, Any] = {"preset": "sdab"}
    for key, table in POINTS[name].items():
        raw[key] = dict(table)
    for key, value in (extra or {}).items():
        raw.setdefault(key, {}).update(value)
    return raw


def _design_configs() -> dict[str, dict[str, Any]]:
    points = [
        {"name": n, **{f"{k}.{kk}": vv for k, t in POINTS[n].items() for kk, vv in t.items()}}
        for n in POINTS
    ]
    robust = {f"model.{k}": [v * (1 - SPREAD), v * (1 + SPREAD)] for k, v in NOMINAL.items()}
    return {
        "hover": {"preset": "sdab", "constraints": {"min_lift_mg": 180.0}},
        "envelope": {"preset": "sdab", "operating_points": points},
        "robust": {
            "preset": "sdab",
            "operating_points": points,
            "robust": {**robust, "objective": "worst"},
        },
    }


def _scenarios() -> list[dict[str, float]]:
    corners = itertools.product(*[(v * (1 - SPREAD), v * (1 + SPREAD)) for v in NOMINAL.values()])
    return [dict(NOMINAL)] + [dict(zip(NOMINAL, c, strict=True)) for c in corners]


def _hardware(name: str, raw: dict) -> tuple[dict[str, float], dict[str, Any]]:
    from ..config.files import build
    from ..config.schema import validate

    built = build(validate(raw, source=f"envelope {name}"), source=f"envelope {name}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        if built.points or built.scenarios:
            res = built.solve_points(evaluate_initial=False)
            hover = res.point("hover")
            return dict(res.params), {"success": res.success, "ok": res.ok,
                                      "iterations": res.solver["iterations"],
                                      "hover_frequency_hz": hover.metrics["frequency_hz"]}  # fmt: skip
        r = built.solve(evaluate_initial=False)
    hw = {k: v for k, v in r.params.items() if k != built.model.time_scale}
    info = {"success": r.success, "ok": r.ok, "iterations": r.solver["iterations"],
            "hover_frequency_hz": r.metrics["frequency_hz"]}  # fmt: skip
    return hw, info


def _evaluate(hw, point, scenario, problems, cache) -> dict[str, Any]:
    """The point in the scenario with the hardware fixed: the drive (delta) and motion free."""
    raw = _point_config(point, {"model": dict(scenario)})
    raw["fixed"] = dict(hw)
    row: dict[str, Any] = {"point": point, **{f"scenario.{k}": v for k, v in scenario.items()}}
    want = POINTS[point]["constraints"]["min_lift_mg"]
    try:
        _, r = solve_config(raw, problems=problems, cache=cache)
        met = bool(r.success and r.metrics["mean_lift_mg"] >= want * (1 - 1e-4))
    except Exception as exc:  # an infeasible fixed design is a failed point, not a crash
        r, met = None, False
        row["message"] = str(exc)
    row["meets_floor"] = met
    row["verified"] = bool(r is not None and r.verification is not None and r.verification.ok)
    if met:
        row.update(
            lift_mg=r.metrics["mean_lift_mg"],
            peak_force_mN=r.metrics["peak_actuator_force_mN"],
            power_mW=r.metrics["mean_mech_power_mW"],
            frequency_hz=r.metrics["frequency_hz"],
            objective=r.solver["objective"],
        )
    return row


def run(out_dir, *, quick: bool = False, workers: int | None = None) -> FigureOutput:
    """Compute, plot and summarise the envelope designs (see the module docstring)."""
    out_dir = Path(out_dir)
    problems: dict = {}
    cache: dict = {}
    designs = {}
    for name, raw in _design_configs().items():
        designs[name] = _hardware(name, raw)
    scenarios = _scenarios()[:1] if quick else _scenarios()
    rows = []
    for name, (hw, _info) in designs.items():
        for point in POINTS:
            for sc in scenarios:
                rows.append({"design": name, **_evaluate(hw, point, sc, problems, cache)})
    df = pd.DataFrame(rows)
    # what a hardware that misses a point can do there: the stroke its transmission reaches
    # at the actuator's displacement limit, tau(x_max) = tau1 x_max + tau2 x_max^3 / 3
    qmax = 0.3  # SDAB actuator displacement limit [mm]
    for i, r in df[~df["meets_floor"]].iterrows():
        hw = designs[r["design"]][0]
        reach = hw["tau1"] * qmax + hw["tau2"] * qmax**3 / 3
        df.loc[i, "max_stroke_pp_deg"] = 2 * np.degrees(reach)
        df.loc[i, "reason"] = str(r.get("message", "")).split("\n")[0][:200]
    hw_df = pd.DataFrame([{"design": n, **hw, **info} for n, (hw, info) in designs.items()])
    files = [write_table(df, out_dir, "envelope"), write_table(hw_df, out_dir, "envelope_designs")]
    files += save_figure(_plot(df), out_dir, "envelope")
    nominal = df[
        (df["scenario.k_phi"] == NOMINAL["k_phi"]) & (df["scenario.k_act"] == NOMINAL["k_act"])
    ]
    hov = nominal[nominal["point"] == "hover"].set_index("design")

    def price(a: str, b: str, key: str) -> float:
        return float(hov.loc[b, key] / hov.loc[a, key] - 1) if key in hov else float("nan")

    summary = {
        "designs": {n: {"params": hw, **info} for n, (hw, info) in designs.items()},
        "cases_met": {n: int(g["meets_floor"].sum()) for n, g in df.groupby("design")},
        "cases": int(len(df) // len(designs)),
        "failures": [
            {k: r.get(k) for k in _FAILURE_KEYS} for _, r in df[~df["meets_floor"]].iterrows()
        ],
        # the largest over the scenarios of the points' summed objective (the robust design's
        # objective), per design that serves every point
        "worst_objective": {
            d: float(g.groupby(["scenario.k_phi", "scenario.k_act"])["objective"].sum().max())
            for d, g in df.groupby("design")
            if g["meets_floor"].all()
        },
        "price_of_envelope_peak_force": price("hover", "envelope", "peak_force_mN"),
        "price_of_envelope_power": price("hover", "envelope", "power_mW"),
        "price_of_robustness_peak_force": price("envelope", "robust", "peak_force_mN"),
        "price_of_robustness_power": price("envelope", "robust", "power_mW"),
    }
    notes = [
        f"{n}: meets the lift floor in {summary['cases_met'][n]} of {summary['cases']} cases"
        for n in designs
    ]
    return FigureOutput("envelope", summary, files, notes)


def _plot(df: pd.DataFrame):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    labels = [
        f"{r['point']}\nk_phi {r['scenario.k_phi']:g}\nk_act {r['scenario.k_act']:g}"
        for _, r in df[df["design"] == df["design"].iloc[0]].iterrows()
    ]
    x = np.arange(len(labels))
    for i, (name, g) in enumerate(df.groupby("design", sort=False)):
        want = g["point"].map(lambda p: POINTS[p]["constraints"]["min_lift_mg"]).to_numpy()
        rel = g["lift_mg"].to_numpy() / want
        axes[0].bar(x + (i - 1) * 0.27, rel, 0.27, label=name)
        for xi in np.flatnonzero(~g["meets_floor"].to_numpy()):  # the hardware cannot serve it
            axes[0].text(x[xi] + (i - 1) * 0.27, 0.03, "x", ha="center", color=f"C{i}", fontsize=9)
        force = g["peak_force_mN"].to_numpy() if "peak_force_mN" in g else np.full(len(g), np.nan)
        axes[1].bar(x + (i - 1) * 0.27, force, 0.27, label=name)
    axes[0].axhline(1.0, color="k", lw=0.8)
    axes[0].set_ylabel("attained / requested lift [-]\n(x: the point cannot be served)")
    axes[1].set_ylabel("peak actuator force [mN]\n(cases that meet the floor)")
    for ax in axes:
        ax.set_xticks(x, labels, fontsize=6)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
