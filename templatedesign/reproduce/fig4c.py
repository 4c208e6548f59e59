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

**The authors' grid and metric** (``summary["authors_grid"]``, ``fig4c_authors_grid.csv``, the
lower row of the figure). Their code (avikde/robobee3d, ``flapopt/w2d_nlbenefit.jl``,
``nonlinBenefit`` and ``plotNonlinBenefit``, run as ``nonlinBenefit(..., range(0, 3, length=10),
range(180, 360, length=6); τ2eq=true)``) plots the specific lift mean lift / FD∞ [mg/mN], FD∞
the peak aerodynamic part of the actuator force (``metric.peak_aero_actuator_force_mN``), over
k_phi 20-70 mN mm/rad (8 values) x stroke 90 and 120 deg (peak to peak) x two weights
Q_dt = 5e3, 1e4 of their objective's pull 1/2 Q_dt delta^2 of the knot time towards 0 x minimum
density 0.01, 0.013 x requested lift 180-360 mg (6) x tau2 / tau1 in the bins [r, r + 0.1],
r = 0 ... 3 (10; ``τ2eq``: tau2 >= r tau1 and tau2 <= (r + 0.1) tau1). The pull is the
objective's parameter pull ``weights.pull.delta`` towards a knot time 1000x below any admissible
one (:data:`DELTA_PULL_TARGET_MS`), which is delta^2 up to 0.2 %, with the weight that keeps their
ratio of this term to the peak-force term (their 0.75 u_inf [mN], ours ``weights.peak`` u_inf /
u_ref): :func:`delta_pull_weight`. The benefit is the best lift / FD∞ over the bins against the
r = 0 bin at the same (lift, k_phi, stroke, weight, density).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..present.plots import save_figure
from .base import FigureOutput, write_table
from .common import add_scaling_columns, sweep_table

__all__ = ["run", "grid", "authors_grid", "authors_cases", "delta_pull_weight"]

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


#: The authors' Fig. 4C weights Q_dt of their pull 1/2 Q_dt delta^2 [1/ms^2 in their units].
AUTHORS_DELTA_WEIGHTS = (5e3, 1e4)

#: The target of the pull that stands for their delta -> 0 [ms] (1000x below delta at 300 Hz).
DELTA_PULL_TARGET_MS = 1000.0 / (80 * 300.0) / 1000

#: The authors' peak-force weight on raw u_inf [mN] (0.75 LSE(u)).
AUTHORS_PEAK_WEIGHT = 0.75


def authors_grid(quick: bool) -> dict[str, list[float]]:
    """The authors' Fig. 4C axes: requested lift [mg] x k_phi [mN mm/rad] x stroke [deg] x
    minimum density [mg/mm^2] (x :func:`authors_cases`: ratio bins and delta-pull weights)."""
    if quick:
        return {
            "constraints.min_lift_mg": [180.0],
            "model.k_phi": [20.0, 70.0],
            "template.stroke_pp_deg": [90.0, 120.0],
            "constraints.density_min": [0.01],
        }
    return {
        "constraints.min_lift_mg": [float(v) for v in np.linspace(180, 360, 6)],
        "model.k_phi": [float(v) for v in np.linspace(20, 70, 8)],
        "template.stroke_pp_deg": [90.0, 120.0],
        "constraints.density_min": [0.01, 0.013],
    }


def authors_ratio_bins(quick: bool) -> list[float]:
    """Lower ends r of the authors' tau2 / tau1 bins [r, r + 0.1]."""
    return [0.0, 2.0] if quick else [float(v) for v in np.linspace(0, 3, 10)]


def delta_pull_weight(q_dt: float, *, force_ref_mN: float, peak_weight: float = 1.0) -> float:
    """Weight of the pull w (delta / delta_t - 1)^2, delta_t = :data:`DELTA_PULL_TARGET_MS`, that
    stands for the authors' 1/2 q_dt delta^2 beside their peak term 0.75 u_inf [mN].

    Their ratio of the two terms is kept: our peak term is ``peak_weight`` u_inf / ``force_ref_mN``,
    so w delta^2 / delta_t^2 = 1/2 q_dt delta^2 peak_weight / (0.75 force_ref_mN).
    """
    return 0.5 * q_dt * DELTA_PULL_TARGET_MS**2 * peak_weight / (AUTHORS_PEAK_WEIGHT * force_ref_mN)


def authors_cases(quick: bool, *, force_ref_mN: float) -> list[dict[str, float]]:
    """Ratio bins x the two delta-pull weights of the authors' grid."""
    from ..design.settings import Weights

    peak = Weights().peak
    return [
        {
            "constraints.tau2_min_ratio": r,
            "constraints.tau2_max_ratio": r + 0.1,
            "weights.pull.delta.target": DELTA_PULL_TARGET_MS,
            "weights.pull.delta.weight": delta_pull_weight(
                q, force_ref_mN=force_ref_mN, peak_weight=peak
            ),
        }
        for q in AUTHORS_DELTA_WEIGHTS
        for r in authors_ratio_bins(quick)
    ]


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
    adf = sweep_table(
        "fig4c_authors_grid",
        out_dir,
        {"preset": "sdab"},
        authors_grid(quick),
        cases=authors_cases(quick, force_ref_mN=sd["force_amplitude"]),
        workers=workers,
    )
    adf = add_scaling_columns(
        adf,
        force_ref_mN=sd["force_amplitude"],
        qact_max_mm=sd["qact_max"],
        k_act=sd["constants"]["k_act"],
    )
    adf = _authors_columns(adf, sd["force_amplitude"])
    aok = adf[adf["ok"].astype(bool) & np.isfinite(adf["specific_lift_authors"])]
    again = _authors_gains(aok)
    files.append(write_table(adf, out_dir, "fig4c_authors_grid"))
    files.append(write_table(again, out_dir, "fig4c_authors_grid_gains"))
    files += save_figure(_plot(ok, gains, aok), out_dir, "fig4c")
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
        "specific_lift_metric": "mean lift / peak actuator force [mg/mN] (ours)",
        "specific_lift_fd_range": _range(ok["specific_lift_authors"]),
        "authors_grid": _authors_summary(adf, aok, again),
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
        _authors_note(summary["authors_grid"]),
    ]
    return FigureOutput("fig4c", summary, files, notes)


_AUTHORS_GROUP = [
    "input.constraints.min_lift_mg",
    "input.model.k_phi",
    "input.template.stroke_pp_deg",
    "authors_delta_weight",
    "input.constraints.density_min",
]


def _range(v: pd.Series) -> list[float]:
    v = v[np.isfinite(v)]
    return [float(v.min()), float(v.max())] if len(v) else []


def _authors_columns(adf: pd.DataFrame, force_ref_mN: float) -> pd.DataFrame:
    """The authors' Q_dt of each row (from its pull weight), its bin and its lift overshoot."""
    from ..design.settings import Weights

    out = adf.copy()
    w = out["input.weights.pull.delta.weight"].to_numpy(float)
    q = np.full(len(out), np.nan)
    for q_dt in AUTHORS_DELTA_WEIGHTS:
        wq = delta_pull_weight(q_dt, force_ref_mN=force_ref_mN, peak_weight=Weights().peak)
        q[np.isclose(w, wq, rtol=1e-9, atol=0.0)] = q_dt
    out["authors_delta_weight"] = q
    out["ratio_bin"] = out["input.constraints.tau2_min_ratio"]
    out["lift_overshoot"] = out["metric.mean_lift_mg"] / out["input.constraints.min_lift_mg"] - 1.0
    return out


def _authors_gains(aok: pd.DataFrame) -> pd.DataFrame:
    """Per group of the authors' grid: the best lift / FD∞ over the bins against the r = 0 bin,
    over all designs and over the designs within :data:`AT_LIFT` of the requested lift."""
    rows = []
    for key, g in aok.groupby(_AUTHORS_GROUP):
        lin = g[g["ratio_bin"] == 0.0]
        if lin.empty:
            continue
        lin = lin.iloc[0]
        best = g.loc[g["specific_lift_authors"].idxmax()]
        best_ours = g.loc[g["metric.specific_lift"].idxmax()]
        at = g[g["lift_overshoot"].abs() <= AT_LIFT]
        lin_at = abs(lin["lift_overshoot"]) <= AT_LIFT
        rows.append(
            {
                **dict(zip(_AUTHORS_GROUP, key, strict=True)),
                "specific_lift_fd_linear": float(lin["specific_lift_authors"]),
                "specific_lift_fd_best": float(best["specific_lift_authors"]),
                "best_ratio_bin": float(best["ratio_bin"]),
                "best_nonlinearity": float(best["nonlinearity"]),
                "best_lift_overshoot": float(best["lift_overshoot"]),
                "k_tilde_linear": float(lin["k_tilde"]),
                "gain_specific_lift_fd": float(
                    best["specific_lift_authors"] / lin["specific_lift_authors"] - 1
                ),
                "gain_specific_lift_fd_at_requested_lift": float(
                    at["specific_lift_authors"].max() / lin["specific_lift_authors"] - 1
                )
                if lin_at and len(at)
                else np.nan,
                "gain_specific_lift_peak_force": float(
                    best_ours["metric.specific_lift"] / lin["metric.specific_lift"] - 1
                ),
            }
        )
    return pd.DataFrame(rows)


def _authors_summary(adf: pd.DataFrame, aok: pd.DataFrame, gains: pd.DataFrame) -> dict:
    def top(col: str, g: pd.DataFrame = gains) -> float | None:
        v = g[col].dropna() if len(g) else pd.Series(dtype=float)
        return float(v.max()) if len(v) else None

    terciles: dict[str, dict] = {}
    if len(gains) >= 3:
        cuts = pd.qcut(gains["k_tilde_linear"], 3, labels=["low", "mid", "high"], duplicates="drop")
        for label, g in gains.groupby(cuts, observed=True):
            terciles[str(label)] = {
                "k_tilde": [float(g["k_tilde_linear"].min()), float(g["k_tilde_linear"].max())],
                "median": float(g["gain_specific_lift_fd"].median()),
                "max": float(g["gain_specific_lift_fd"].max()),
            }
    by_stroke = {}
    if len(gains):
        for stroke, g in gains.groupby("input.template.stroke_pp_deg"):
            by_stroke[f"{stroke:g}"] = {
                "median": float(g["gain_specific_lift_fd"].median()),
                "max": float(g["gain_specific_lift_fd"].max()),
                "max_at_requested_lift": top("gain_specific_lift_fd_at_requested_lift", g),
            }
    axes = {k: sorted({float(v) for v in adf[f"input.{k}"]}) for k in _AUTHORS_AXES}
    return {
        "metric": "specific lift = mean lift / FD∞ [mg/mN], FD∞ the peak aerodynamic part of the "
        "actuator force (the authors' Fig. 4C)",
        "grid": {
            **axes,
            "tau2_ratio_bins": [[r, r + 0.1] for r in sorted(set(adf["ratio_bin"]))],
            "authors_delta_weights": sorted({float(v) for v in adf["authors_delta_weight"]}),
        },
        "designs": int(len(adf)),
        "verified": int(len(aok)),
        "failed": int(len(adf) - len(aok)),
        "groups": int(len(gains)),
        "specific_lift_fd_range": _range(aok["specific_lift_authors"]) if len(aok) else [],
        "max_gain_specific_lift_fd": top("gain_specific_lift_fd"),
        "max_gain_specific_lift_fd_at_requested_lift": top(
            "gain_specific_lift_fd_at_requested_lift"
        ),
        "groups_at_requested_lift": int(
            gains["gain_specific_lift_fd_at_requested_lift"].notna().sum()
        )
        if len(gains)
        else 0,
        "groups_best_nonlinear": int((gains["best_ratio_bin"] > 0).sum()) if len(gains) else 0,
        "gain_specific_lift_fd_by_k_tilde": terciles,
        "gain_specific_lift_fd_by_stroke": by_stroke,
        "max_gain_specific_lift_peak_force": top("gain_specific_lift_peak_force"),
        "designs_over_requested_lift": int((aok["lift_overshoot"] > AT_LIFT).sum()),
    }


_AUTHORS_AXES = (
    "constraints.min_lift_mg",
    "model.k_phi",
    "template.stroke_pp_deg",
    "constraints.density_min",
)


def _authors_note(a: dict) -> str:
    g, ga = a["max_gain_specific_lift_fd"], a["max_gain_specific_lift_fd_at_requested_lift"]
    return (
        f"authors' grid and metric (lift / FD∞, {a['verified']} of {a['designs']} designs): "
        + (f"largest gain of the nonlinearity {g:.1%}" if g is not None else "no gain computed")
        + (
            f", {ga:.1%} among designs within {AT_LIFT:.0%} of the requested lift"
            if ga is not None
            else ", none at the requested lift"
        )
        + "; by k~ third (low, mid, high) up to "
        + ", ".join(f"{v['max']:.1%}" for v in a["gain_specific_lift_fd_by_k_tilde"].values())
    )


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


def _plot(ok: pd.DataFrame, gains: pd.DataFrame, aok: pd.DataFrame):
    import matplotlib.pyplot as plt

    fig, grid = plt.subplots(2, 3, figsize=(14, 8.4), constrained_layout=True)
    axes = grid[0]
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
    _plot_authors(fig, grid[1], aok)
    fig.suptitle(
        "Fig. 4C: specific lift, transmission nonlinearity and stiffness ratio "
        "(top: ours, lift / peak force; bottom: the authors' grid, lift / FD∞)"
    )
    return fig


def _plot_authors(fig, axes, aok: pd.DataFrame) -> None:
    """The authors' panels: lift / FD∞ over (attained tau2 / tau1, k~_phi), all designs, and
    contours at the lowest lift, first weight and lowest density for each stroke."""
    x, y, c = aok["nonlinearity"], aok["k_tilde"], aok["specific_lift_authors"]
    order = np.argsort(c.to_numpy())
    sc = axes[0].scatter(
        x.to_numpy()[order], y.to_numpy()[order], c=c.to_numpy()[order], cmap="viridis", s=10
    )
    fig.colorbar(sc, ax=axes[0], label=r"lift / FD$_\infty$ [mg/mN]")
    axes[0].set_title("authors' grid, all designs", fontsize=10)
    strokes = sorted(set(aok["input.template.stroke_pp_deg"])) if len(aok) else []
    for ax, stroke in zip(axes[1:], strokes[:2], strict=False):
        lay = aok[aok["input.template.stroke_pp_deg"] == stroke]
        lift0 = lay["input.constraints.min_lift_mg"].min()
        w0 = lay["authors_delta_weight"].min()
        d0 = lay["input.constraints.density_min"].min()
        lay = lay[
            (lay["input.constraints.min_lift_mg"] == lift0)
            & (lay["authors_delta_weight"] == w0)
            & (lay["input.constraints.density_min"] == d0)
        ]
        lx, ly, lc = lay["nonlinearity"], lay["k_tilde"], lay["specific_lift_authors"]
        drawn = False
        if len(lay) >= 6 and lx.nunique() > 1 and ly.nunique() > 2:
            try:
                cs = ax.tricontourf(lx, ly, lc, levels=12, cmap="viridis")
                fig.colorbar(cs, ax=ax, label=r"lift / FD$_\infty$ [mg/mN]")
                drawn = True
            except (ValueError, RuntimeError):
                pass
        if not drawn and len(lay):
            s2 = ax.scatter(lx, ly, c=lc, cmap="viridis", s=30)
            fig.colorbar(s2, ax=ax, label=r"lift / FD$_\infty$ [mg/mN]")
        ax.plot(lx, ly, ".", color="k", ms=2)
        ax.set_title(
            f"stroke {stroke:g} deg, {lift0:g} mg, Q_dt {w0:g}, density >= {d0:g}", fontsize=10
        )
    for ax in axes:
        ax.set_xlabel(r"attained $\tau_2/\tau_1$")
        ax.set_ylabel(r"$\tilde k_\phi$ (29)")
