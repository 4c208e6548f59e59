"""Fig. 4D: the benefit of the nonlinear transmission across objective weights.

For each weighting of power against peak actuator force, the SDAB 180 mg design is solved twice
on the same template: with tau2 <= 2 tau1 (nonlinear) and with tau2 = 0 (linear). The feasible set
of the nonlinear problem contains the linear optimum, so the nonlinear problem is also started
from it and the better local optimum is kept. Gains are specific lift (lift / peak actuator force)
nonlinear / linear - 1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..present.plots import save_figure
from .base import FigureOutput, write_table
from .common import SDAB_180, solve_config, weights_for_ratio

__all__ = ["run", "RATIOS", "RATIOS_QUICK"]

#: Power / peak-force weight ratios (horizontal axis).
RATIOS = tuple(float(r) for r in np.logspace(-2, 2, 9))
RATIOS_QUICK = (0.01, 0.1, 1.0, 10.0, 100.0)


def _config(ratio: float, tau2_ratio: float) -> dict:
    raw = {k: (dict(v) if isinstance(v, dict) else v) for k, v in SDAB_180.items()}
    raw["constraints"] = {**raw["constraints"], "tau2_max_ratio": tau2_ratio}
    raw["weights"] = weights_for_ratio(ratio)
    return raw


def run(out_dir, *, quick: bool = False, workers: int | None = None) -> FigureOutput:
    """Compute, plot and summarise Fig. 4D (see the module docstring)."""
    out_dir = Path(out_dir)
    ratios = RATIOS_QUICK if quick else RATIOS
    problems: dict = {}
    cache: dict = {}
    rows = []
    for r in ratios:
        _, lin = solve_config(_config(r, 0.0), problems=problems, cache=cache)
        _, nl = solve_config(_config(r, 2.0), problems=problems, cache=cache)
        _, nl2 = solve_config(_config(r, 2.0), problems=problems, cache=cache, initial=lin.params)
        cands = [c for c in (nl, nl2) if c.success] or [nl]
        best = min(cands, key=lambda c: c.solver["objective"])
        for kind, res in (("linear", lin), ("nonlinear", best)):
            rows.append(
                {
                    "weight_ratio": r,
                    "transmission": kind,
                    "success": res.success,
                    "verified": bool(res.verification and res.verification.ok),
                    "objective": res.solver["objective"],
                    **{f"param.{k}": v for k, v in res.params.items()},
                    **{f"metric.{k}": v for k, v in res.metrics.items() if "." not in k},
                }
            )
    df = pd.DataFrame(rows)
    lin = df[df.transmission == "linear"].set_index("weight_ratio")
    nl = df[df.transmission == "nonlinear"].set_index("weight_ratio")
    gains = nl["metric.specific_lift"] / lin["metric.specific_lift"] - 1.0
    power = nl["metric.mean_mech_power_mW"] / lin["metric.mean_mech_power_mW"] - 1.0
    # The nonlinear problem contains the linear optimum, so its objective can only be lower.
    objective_gain = lin["objective"] / nl["objective"] - 1.0
    files = [write_table(df, out_dir, "fig4d")]
    files += save_figure(_plot(lin, nl, gains), out_dir, "fig4d")
    summary = {
        "weights": [float(r) for r in ratios],
        "weights_meaning": "power weight / peak-force weight (weights sum to 1)",
        "gains": [float(g) for g in gains],
        "max_gain": float(gains.max()),
        "min_gain": float(gains.min()),
        "power_change": [float(p) for p in power],
        "objective_gains": [float(g) for g in objective_gain],
        "tau2_over_tau1": [float(v) for v in nl["param.tau2"] / nl["param.tau1"]],
        "all_succeeded": bool(df["success"].all()),
        "all_verified": bool(df["verified"].all()),
    }
    notes = [
        "paper: specific lift always greater with tau2 > 0, gains over 10 % in some cases; "
        f"here {summary['min_gain']:+.1%} to {summary['max_gain']:+.1%}",
        "objective gains (linear / nonlinear - 1) are >= 0 up to solver tolerance by construction; "
        "where the weights favour power, this model trades specific lift for less power",
    ]
    return FigureOutput("fig4d", summary, files, notes)


def _plot(lin: pd.DataFrame, nl: pd.DataFrame, gains: pd.Series):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), constrained_layout=True)
    r = lin.index.to_numpy()
    for ax, key, label in (
        (axes[0], "metric.specific_lift", "specific lift [mg/mN]"),
        (axes[1], "metric.mean_mech_power_mW", "mean mech. power [mW]"),
    ):
        ax.semilogx(r, nl[key], "o-", label=r"$\tau_2 \leq 2\tau_1$")
        ax.semilogx(r, lin[key], "s--", label=r"$\tau_2 = 0$")
        ax.set_xlabel("weight ratio power / peak force")
        ax.set_ylabel(label)
        ax.legend()
    axes[2].semilogx(r, 100 * gains.to_numpy(), "o-", color="C2")
    axes[2].axhline(0.0, color="k", lw=0.8)
    axes[2].set_xlabel("weight ratio power / peak force")
    axes[2].set_ylabel("specific lift gain [%]")
    fig.suptitle("Fig. 4D: nonlinear vs linear transmission (SDAB, 180 mg)")
    return fig
