"""The lift-power Pareto front of the SDAB actuator (epsilon-constraint on minimum lift).

For each requested lift epsilon the design minimises mean mechanical power (power weight 1, no
peak-force weight) subject to every constraint of the SDAB problem and a peak actuator force no
larger than the original design needs on the template (the SDAB actuator as used today). The front
is the set of (lift, power) of these optima; requests beyond the actuator's reach are recorded as
infeasible. The original design is marked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..present.plots import save_figure
from .base import FigureOutput, write_table
from .common import original_design, solve_config

__all__ = ["run"]


def run(out_dir, *, quick: bool = False, workers: int | None = None) -> FigureOutput:
    """Compute, plot and summarise the Pareto front (see the module docstring)."""
    out_dir = Path(out_dir)
    problems: dict = {}
    cache: dict = {}
    _, ref = solve_config(
        {"preset": "sdab"}, problems=problems, cache=cache, evaluate_initial=True, verify=False,
        initial=original_design("sdab"),
    )  # fmt: skip
    f_max = float(ref.initial_metrics["peak_actuator_force_mN"])
    lifts = np.linspace(80, 320, 5) if quick else np.linspace(80, 400, 17)
    rows = []
    for eps in lifts:
        raw = {
            "preset": "sdab",
            "constraints": {"min_lift_mg": float(eps), "max_force_mN": f_max},
            "weights": {"power": 1.0, "peak": 0.0},
        }
        try:
            _, res = solve_config(raw, problems=problems, cache=cache, warm=True)
        except Exception as exc:  # an infeasible request is a point off the front
            rows.append({"min_lift_mg": float(eps), "success": False, "message": str(exc)})
            continue
        rows.append(
            {
                "min_lift_mg": float(eps),
                "success": bool(res.success),
                "verified": bool(res.verification and res.verification.ok),
                "message": res.message,
                **{f"param.{k}": v for k, v in res.params.items()},
                **{f"metric.{k}": v for k, v in res.metrics.items() if "." not in k},
            }
        )
    df = pd.DataFrame(rows)
    good = df[df["success"] & df.get("verified", False)] if len(df) else df
    front = _nondominated(good)
    files = [write_table(df, out_dir, "pareto")]
    files += save_figure(_plot(good, front, ref), out_dir, "pareto")
    summary = {
        "points": int(len(df)),
        "on_front": int(len(front)),
        "max_force_mN": f_max,
        "max_lift_mg": float(good["metric.mean_lift_mg"].max()) if len(good) else None,
        "front_lift_mg": [float(v) for v in front["metric.mean_lift_mg"]],
        "front_power_mW": [float(v) for v in front["metric.mean_mech_power_mW"]],
        "original": {
            "lift_mg": float(ref.initial_metrics["mean_lift_mg"]),
            "power_mW": float(ref.initial_metrics["mean_mech_power_mW"]),
        },
        "infeasible_requests": [float(v) for v in df.loc[~df["success"], "min_lift_mg"]],
    }
    return FigureOutput("pareto", summary, files, [])


def _nondominated(df: pd.DataFrame) -> pd.DataFrame:
    if df.empty:
        return df
    d = df.sort_values("metric.mean_lift_mg")
    keep, best_power = [], np.inf
    for idx, row in d[::-1].iterrows():  # from the highest lift down: power must fall
        if row["metric.mean_mech_power_mW"] < best_power - 1e-9:
            keep.append(idx)
            best_power = row["metric.mean_mech_power_mW"]
    return d.loc[sorted(keep, key=lambda i: d.loc[i, "metric.mean_lift_mg"])]


def _plot(good, front, ref):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.2), constrained_layout=True)
    ax.plot(
        good["metric.mean_mech_power_mW"],
        good["metric.mean_lift_mg"],
        "o",
        color="0.6",
        label="optimal designs",
    )
    ax.plot(
        front["metric.mean_mech_power_mW"],
        front["metric.mean_lift_mg"],
        "-",
        color="C0",
        label="Pareto front",
    )
    ax.plot(
        ref.initial_metrics["mean_mech_power_mW"],
        ref.initial_metrics["mean_lift_mg"],
        "*",
        ms=14,
        color="C3",
        label="original SDAB",
    )
    ax.set_xlabel("mean mech. power [mW]")
    ax.set_ylabel("mean lift [mg]")
    ax.set_title("lift-power Pareto front, SDAB actuator")
    ax.legend()
    return fig
