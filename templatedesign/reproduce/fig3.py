"""Fig. 3: optimal designs against the simplified scaling predictions (paper IV-A.2).

Optimal SDAB designs over stroke amplitude (template) x minimum lift x frequency weight. Scaling
(27) says F_L ~ m_act / l: at a fixed lift, the actuator "mass" m_act (peak force x peak
displacement, relative to the SDAB actuator's 75 mN x 0.3 mm) grows in proportion to the swept arc
l = L_w x stroke amplitude. We fit log(F_L / m_act) = c_lift + k log(l) (one intercept per
requested lift) and report k, which (27) predicts to be -1; equivalently m_act ~ l^(-k) at fixed
lift. The right panel is lift against mean mechanical power, eq. (28).

**The authors' metric.** Their code (avikde/robobee3d, ``flapopt/w2d_scaling1.jl``,
``scaling1disp(...; useFDasFact=true)``) takes m_act = FD∞ x delta_act: FD∞ is the peak over the
cycle of the aerodynamic part of the actuator force (``getComponents``, the stroke row's
aerodynamic term in actuator coordinates; here ``metric.peak_aero_actuator_force_mN``), not the
peak of the whole actuator force, relative to the same 75 mN x 0.3 mm. Their figure shows contours
of that m_act over (l, F_L) with the line m_act = const, i.e. F_L ~ 1 / l. The same fit on their
metric is ``exponent_authors_metric`` (second panel); the current keys (``mact_vs_arc_exponent``,
``exponent_ci``, ...) hold our metric, the whole peak force.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..present.plots import save_figure
from .base import FigureOutput, write_table
from .common import add_scaling_columns, power_fit, sweep_table

__all__ = ["run", "grid"]

FREQUENCY_TARGET_HZ = 160.0  # the SDAB drive frequency


def grid(quick: bool) -> dict[str, list[float]]:
    """Stroke amplitude (peak to peak) [deg] x minimum lift [mg] x frequency weight."""
    if quick:
        return {
            "template.stroke_pp_deg": [70.0, 90.0, 110.0],
            "constraints.min_lift_mg": [180.0, 250.0, 320.0],
            "weights.frequency_weight": [1.0],
        }
    return {
        "template.stroke_pp_deg": [float(v) for v in np.linspace(60, 120, 7)],
        "constraints.min_lift_mg": [float(v) for v in np.linspace(160, 420, 7)],
        "weights.frequency_weight": [0.01, 0.1, 1.0, 10.0],
    }


def run(out_dir, *, quick: bool = False, workers: int | None = None) -> FigureOutput:
    """Compute, plot and summarise Fig. 3 (see the module docstring)."""
    from ..models.robobee.wing import PRESETS

    out_dir = Path(out_dir)
    base = {"preset": "sdab", "weights": {"frequency_target_hz": FREQUENCY_TARGET_HZ}}
    df = sweep_table("fig3", out_dir, base, grid(quick), workers=workers)
    sd = PRESETS["sdab"]
    df = add_scaling_columns(
        df,
        force_ref_mN=sd["force_amplitude"],
        qact_max_mm=sd["qact_max"],
        k_act=sd["constants"]["k_act"],
        k_phi=sd["constants"]["k_phi"],
    )
    ok = df[df["ok"].astype(bool)]
    fit = power_fit(ok["lift_per_mact"], ok["arc_mm"], ok["input.constraints.min_lift_mg"])
    per_lift = _by_lift(ok, "lift_per_mact")
    authors = ok[np.isfinite(ok["lift_per_mact_authors"])]
    fit_a = _authors_fit(authors)
    # the authors plot their optima without simulating them: the same fit over every design the
    # solver found, verified or not (under ``authors`` no design verifies)
    solved = df[df["success"].astype(bool) & np.isfinite(df["lift_per_mact_authors"])]
    fit_s = _authors_fit(solved)
    pfit = power_fit(ok["metric.mean_lift_mg"], ok["metric.mean_mech_power_mW"])
    files = [write_table(df, out_dir, "fig3")]
    files += save_figure(_plot(ok, fit, fit_a), out_dir, "fig3")
    summary = {
        "designs": int(len(df)),
        "succeeded": int(df["success"].astype(bool).sum()),
        "verified": int(len(ok)),
        "mact_vs_arc_exponent": fit["exponent"],
        "exponent_ci": fit["ci"],
        "exponent_predicted": -1.0,
        "exponent_meaning": "k in F_L / m_act ~ l^k at fixed requested lift (eq. 27: -1)",
        "mact_at_fixed_lift_exponent": -fit["exponent"],
        "exponent_by_lift": per_lift,
        "fit_r2": fit["r2"],
        "lift_vs_power_exponent": pfit["exponent"],
        "nonlinear_designs": int((ok["nonlinearity"] > 1e-3).sum()),
        "exponent_metric": "m_act = peak actuator force x peak actuator displacement (ours)",
        "exponent_authors_metric": fit_a["exponent"] if fit_a else None,
        "exponent_authors_metric_ci": fit_a["ci"] if fit_a else None,
        "exponent_authors_metric_meaning": "k in F_L / m_act ~ l^k at fixed requested lift, "
        "m_act = FD∞ x peak actuator displacement, FD∞ the peak aerodynamic part of the actuator "
        "force (the authors' useFDasFact; eq. 27: -1)",
        "exponent_by_lift_authors_metric": _by_lift(authors, "lift_per_mact_authors"),
        "fit_r2_authors_metric": fit_a["r2"] if fit_a else None,
        "designs_authors_metric": int(len(authors)),
        "exponent_authors_metric_solved": fit_s["exponent"] if fit_s else None,
        "exponent_authors_metric_solved_ci": fit_s["ci"] if fit_s else None,
        "designs_authors_metric_solved": int(len(solved)),
    }
    inside = fit["ci"][0] <= -1.0 <= fit["ci"][1]
    notes = [
        f"fitted k = {fit['exponent']:.3f} (95 % CI {fit['ci'][0]:.3f} .. {fit['ci'][1]:.3f}); "
        f"the scaling prediction -1 is {'inside' if inside else 'outside'} the interval",
    ]
    if fit_a:
        inside_a = fit_a["ci"][0] <= -1.0 <= fit_a["ci"][1]
        notes.append(
            f"on the authors' metric (m_act = FD∞ x delta_act): k = {fit_a['exponent']:.3f} "
            f"(95 % CI {fit_a['ci'][0]:.3f} .. {fit_a['ci'][1]:.3f}); -1 is "
            f"{'inside' if inside_a else 'outside'} the interval"
        )
    else:
        notes.append("the authors' metric needs FD∞ (metric.peak_aero_actuator_force_mN): none")
    return FigureOutput("fig3", summary, files, notes)


def _authors_fit(rows):
    """The power fit of the authors' metric over ``rows`` (None for fewer than 3)."""
    if len(rows) < 3:
        return None
    return power_fit(
        rows["lift_per_mact_authors"], rows["arc_mm"], rows["input.constraints.min_lift_mg"]
    )


def _by_lift(ok, column: str) -> dict[str, float]:
    """The exponent fitted within each requested lift (groups of at least 3 designs)."""
    out = {}
    for lift, g in ok.groupby("input.constraints.min_lift_mg"):
        if len(g) >= 3:
            out[f"{lift:g}"] = power_fit(g[column], g["arc_mm"])["exponent"]
    return out


def _plot(ok, fit, fit_a):
    import matplotlib.pyplot as plt

    fig, (a, a2, b) = plt.subplots(1, 3, figsize=(16, 4.2), constrained_layout=True)
    _mact_panel(fig, a, ok, "m_act", "lift_per_mact", fit, r"$m_{act}$ = peak force x disp.")
    if fit_a is not None:
        sel = ok[np.isfinite(ok["m_act_authors"])]
        _mact_panel(
            fig, a2, sel, "m_act_authors", "lift_per_mact_authors", fit_a,
            r"authors' $m_{act}$ = FD$_\infty$ x disp.",
        )  # fmt: skip
    else:
        a2.text(0.5, 0.5, "no FD∞ in the table", ha="center", transform=a2.transAxes)
    y = ok["metric.mean_lift_mg"]
    sc2 = b.scatter(ok["metric.mean_mech_power_mW"], y, c=ok["lift_per_mact"], cmap="plasma", s=18)
    fig.colorbar(sc2, ax=b, label=r"$F_L / m_{act}$ [mg]")
    b.set_xlabel("mean mech. power [mW]")
    b.set_ylabel("mean lift [mg]")
    b.set_title("lift against power (28)")
    fig.suptitle("Fig. 3: optimal designs against simplified scaling (ours | the authors' metric)")
    return fig


def _mact_panel(fig, a, ok, col: str, per: str, fit, label: str) -> None:
    x, y, m = ok["arc_mm"], ok["metric.mean_lift_mg"], ok[col]
    if len(ok) >= 6 and x.nunique() > 2 and y.nunique() > 2:
        try:
            cs = a.tricontour(x, y, m, levels=8, cmap="viridis")
            a.clabel(cs, fmt="%.2f", fontsize=7)
        except (ValueError, RuntimeError):
            pass  # degenerate triangulation: the scatter still shows the data
    sc = a.scatter(x, y, c=m, cmap="viridis", s=18, edgecolor="k", linewidth=0.3)
    fig.colorbar(sc, ax=a, label=label + " (relative to SDAB)")
    # Scaling prediction through m_act = 1: F_L = C / l, C from the data's m_act-specific lift.
    C = float(np.exp(np.median(np.log(ok[per] * x))))
    ls = np.linspace(x.min(), x.max(), 50)
    a.plot(ls, C / ls, "k--", label=r"scaling (27): $F_L \propto m_{act}\,\ell^{-1}$, $m_{act}=1$")
    a.set_xlabel(r"swept arc $\ell = L_w \Phi$ [mm]")
    a.set_ylabel("mean lift [mg]")
    a.set_title(f"{label}: k = {fit['exponent']:.2f} (predicted -1)", fontsize=10)
    a.legend(fontsize=8, loc="upper right")
