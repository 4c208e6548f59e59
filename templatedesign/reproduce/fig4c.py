"""Fig. 4C: specific lift of optimal designs against transmission nonlinearity and stiffness ratio.

Optimal SDAB designs over requested lift (180-400 mg) x transmission nonlinearity tau2/tau1 x
stroke stiffness k_phi x minimum wing density (1600 designs at full scale). Each point is an
optimal, verified design; horizontal axis: its tau2 / tau1; vertical axis:
k~_phi = k_phi / (k_phi + k_act / tau1^2) (paper eq. 29); colour: specific lift (mean lift / peak
actuator force [mg/mN]).

The nonlinearity is prescribed (tau2 = r tau1 exactly: ``tau2_min_ratio = tau2_max_ratio = r``)
rather than only limited: with the paper's objective weights and an upper limit alone, this model
picks tau2 = 0 at every point of the grid, which would put every design on one vertical line.
The optimum under a limit r_max is, up to local optima, the best of the prescribed designs with
r <= r_max in the objective; the benefit shown is the best specific lift over r against r = 0 at
the same lift, k_phi and density. k_phi spans 20-160 mN mm/rad, k~_phi about 0.35-0.8.

**Equal attained lift.** The minimum-lift constraint is a lower bound: a design may lift more
than requested (``lift_overshoot`` = attained / requested mean lift - 1). A design above the
requested lift at the same peak force has a higher specific lift without doing the task any
better: its extra lift is unused. So the gain that answers the paper's question is
``max_gain_at_requested_lift``: the best specific lift against r = 0 over the designs (the r = 0
one included) whose attained mean lift is within 1 % of the requested one (:data:`AT_LIFT`);
``max_nonlinear_gain`` keeps every design.

Every design starts cold (:func:`~.common.sweep_table`): the numbers do not depend on the number
of workers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..present.plots import save_figure
from .base import FigureOutput, write_table
from .common import add_scaling_columns, sweep_table

__all__ = ["run", "grid"]

_GROUP = ["input.constraints.min_lift_mg", "input.model.k_phi", "input.constraints.density_min"]

#: Designs within this relative distance of the requested mean lift are "at the requested lift".
AT_LIFT = 0.01


def grid(quick: bool) -> dict[str, list[float]]:
    """Requested lift [mg] x k_phi [mN mm/rad] x minimum density [mg/mm^2] (x :func:`ratios`)."""
    if quick:
        return {
            "constraints.min_lift_mg": [180.0, 300.0],
            "model.k_phi": [20.0, 90.0, 160.0],
            "constraints.density_min": [0.01],
        }
    return {
        "constraints.min_lift_mg": [float(v) for v in np.linspace(180, 400, 8)],
        "model.k_phi": [float(v) for v in np.linspace(20, 160, 10)],
        "constraints.density_min": [0.01, 0.013],
    }


def ratios(quick: bool) -> list[float]:
    """Prescribed tau2 / tau1."""
    return [0.0, 1.5, 3.0] if quick else [float(v) for v in np.linspace(0, 3, 10)]


def _cases(quick: bool) -> list[dict[str, float]]:
    return [
        {"constraints.tau2_min_ratio": r, "constraints.tau2_max_ratio": r} for r in ratios(quick)
    ]


def run(out_dir, *, quick: bool = False, workers: int | None = None) -> FigureOutput:
    """Compute, plot and summarise Fig. 4C (see the module docstring)."""
    import time

    from ..models.robobee.wing import PRESETS

    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    df = sweep_table(
        "fig4c", out_dir, {"preset": "sdab"}, grid(quick), cases=_cases(quick), workers=workers
    )
    wall = time.perf_counter() - t0
    sd = PRESETS["sdab"]
    df = add_scaling_columns(
        df,
        force_ref_mN=sd["force_amplitude"],
        qact_max_mm=sd["qact_max"],
        k_act=sd["constants"]["k_act"],
    )
    df["lift_overshoot"] = df["metric.mean_lift_mg"] / df["input.constraints.min_lift_mg"] - 1.0
    ok = df[df["ok"].astype(bool)]
    gains = _gains(ok)
    at_lift = ok[ok["lift_overshoot"].abs() <= AT_LIFT]
    gains_at = _gains(at_lift)
    files = [write_table(df, out_dir, "fig4c"), write_table(gains, out_dir, "fig4c_gains")]
    files.append(write_table(gains_at, out_dir, "fig4c_gains_at_requested_lift"))
    files += save_figure(_plot(ok, gains), out_dir, "fig4c")
    terciles = {}
    if len(gains) >= 3:
        cuts = pd.qcut(gains["k_tilde_linear"], 3, labels=["low", "mid", "high"], duplicates="drop")
        for label, g in gains.groupby(cuts, observed=True):
            terciles[str(label)] = {
                "k_tilde": [float(g["k_tilde_linear"].min()), float(g["k_tilde_linear"].max())],
                "median": float(g["gain"].median()),
                "max": float(g["gain"].max()),
                "share_over_1pct": float((g["gain"] > 0.01).mean()),
            }
    summary = {
        "designs": int(len(df)),
        "succeeded": int(df["success"].astype(bool).sum()),
        "verified": int(len(ok)),
        "failed": int(len(df) - len(ok)),
        "wall_s": wall,
        "specific_lift_range": [
            float(ok["metric.specific_lift"].min()),
            float(ok["metric.specific_lift"].max()),
        ]
        if len(ok)
        else [],
        "nonlinear_designs": int((ok["nonlinearity"] > 1e-3).sum()),
        "max_nonlinear_gain": float(gains["gain"].max()) if len(gains) else None,
        "max_gain_at_requested_lift": float(gains_at["gain"].max()) if len(gains_at) else None,
        "groups_at_requested_lift": int(len(gains_at)),
        "designs_at_requested_lift": int(len(at_lift)),
        "designs_over_requested_lift": int((ok["lift_overshoot"] > AT_LIFT).sum()),
        "max_lift_overshoot": float(ok["lift_overshoot"].max()) if len(ok) else None,
        "overshoot_of_best_in_groups_gaining_over_1pct": _overshoot_of_gainers(gains),
        "surface_r2": _surface_r2(ok),
        "gain_by_k_tilde": terciles,
    }
    notes = [
        "paper: >1500 designs on a 2-D submanifold; large benefit of the nonlinearity at high "
        "k~_phi, modest at low; here, by k~ tercile (low, mid, high), the largest gains are "
        + ", ".join(f"{v['max']:.1%}" for v in terciles.values()),
        "tau2/tau1 is prescribed per design (see the module docstring)",
        f"at the requested lift (within {AT_LIFT:.0%}): largest gain "
        + (f"{summary['max_gain_at_requested_lift']:.1%}" if len(gains_at) else "none")
        + f" over {len(gains_at)} groups; the larger gains of all designs are designs above the "
        "requested lift (unused lift at the same peak force)",
    ]
    return FigureOutput("fig4c", summary, files, notes)


def _surface_r2(ok: pd.DataFrame) -> float | None:
    """R^2 of specific lift as a quadratic in (tau2/tau1, k~_phi) over all lifts and densities.

    Close to 1: the designs lie on a 2-D surface in (nonlinearity, k~, specific lift), the
    paper's first observation about Fig. 4C.
    """
    if len(ok) < 10:
        return None
    x, y, z = (
        ok["nonlinearity"].to_numpy(),
        ok["k_tilde"].to_numpy(),
        ok["metric.specific_lift"].to_numpy(),
    )
    A = np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])
    coef, *_ = np.linalg.lstsq(A, z, rcond=None)
    ss = float(((z - z.mean()) ** 2).sum())
    return 1.0 - float(((z - A @ coef) ** 2).sum()) / ss if ss > 0 else None


def _overshoot_of_gainers(gains: pd.DataFrame) -> list[float] | None:
    """[min, max] lift overshoot of the best design in the groups that gain more than 1 %."""
    g = gains[gains["gain"] > 0.01] if len(gains) else gains
    if not len(g):
        return None
    return [float(g["best_lift_overshoot"].min()), float(g["best_lift_overshoot"].max())]


def _gains(ok: pd.DataFrame) -> pd.DataFrame:
    """Best specific lift over the tau2 limits against tau2 = 0, per (lift, k_phi, density)."""
    rows = []
    for key, g in ok.groupby(_GROUP):
        lin = g[g["input.constraints.tau2_max_ratio"] == 0.0]
        if lin.empty:
            continue
        best = g.loc[g["metric.specific_lift"].idxmax()]
        rows.append(
            {
                **dict(zip(_GROUP, key, strict=True)),
                "specific_lift_linear": float(lin["metric.specific_lift"].iloc[0]),
                "specific_lift_best": float(best["metric.specific_lift"]),
                "best_nonlinearity": float(best["nonlinearity"]),
                "best_lift_overshoot": float(best["lift_overshoot"]),
                "linear_lift_overshoot": float(lin["lift_overshoot"].iloc[0]),
                "k_tilde_linear": float(lin["k_tilde"].iloc[0]),
                "gain": float(
                    best["metric.specific_lift"] / lin["metric.specific_lift"].iloc[0] - 1
                ),
            }
        )
    return pd.DataFrame(rows)


def _plot(ok: pd.DataFrame, gains: pd.DataFrame):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    x, y, c = ok["nonlinearity"], ok["k_tilde"], ok["metric.specific_lift"]
    order = np.argsort(c.to_numpy())  # best designs drawn last, on top
    sc = axes[0].scatter(
        x.to_numpy()[order], y.to_numpy()[order], c=c.to_numpy()[order], cmap="viridis", s=10
    )
    fig.colorbar(sc, ax=axes[0], label="specific lift [mg/mN]")
    axes[0].set_xlabel(r"attained $\tau_2/\tau_1$")
    axes[0].set_ylabel(r"$\tilde k_\phi$ (29)")
    axes[0].set_title("optimal designs (all lifts and densities)")
    # Contours on one (lift, density) layer: layers overlap in (tau2/tau1, k~).
    layer = ok
    if len(ok):
        lift0 = ok["input.constraints.min_lift_mg"].min()
        dens0 = ok["input.constraints.density_min"].min()
        layer = ok[
            (ok["input.constraints.min_lift_mg"] == lift0)
            & (ok["input.constraints.density_min"] == dens0)
        ]
        axes[1].set_title(f"contours at {lift0:g} mg, density >= {dens0:g} mg/mm$^2$")
    lx, ly, lc = layer["nonlinearity"], layer["k_tilde"], layer["metric.specific_lift"]
    if len(layer) >= 6 and lx.nunique() > 1 and ly.nunique() > 2:
        try:
            cs = axes[1].tricontourf(lx, ly, lc, levels=12, cmap="viridis")
            fig.colorbar(cs, ax=axes[1], label="specific lift [mg/mN]")
            axes[1].plot(lx, ly, ".", color="k", ms=2)
        except (ValueError, RuntimeError):
            axes[1].text(
                0.5, 0.5, "too few distinct points", ha="center", transform=axes[1].transAxes
            )
    axes[1].set_xlabel(r"attained $\tau_2/\tau_1$")
    axes[1].set_ylabel(r"$\tilde k_\phi$")
    if len(gains):
        sc3 = axes[2].scatter(
            gains["k_tilde_linear"],
            100 * gains["gain"],
            c=gains["input.constraints.min_lift_mg"],
            cmap="plasma",
            s=14,
        )
        fig.colorbar(sc3, ax=axes[2], label="requested lift [mg]")
    axes[2].axhline(0, color="k", lw=0.8)
    axes[2].set_xlabel(r"$\tilde k_\phi$ of the linear design")
    axes[2].set_ylabel("specific lift gain of the nonlinearity [%]")
    axes[2].set_title("benefit of the nonlinearity")
    fig.suptitle("Fig. 4C: specific lift, transmission nonlinearity and stiffness ratio")
    return fig
