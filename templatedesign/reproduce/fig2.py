"""Fig. 2: two slices of the parameter space around the SDAB 180 mg optimum.

At every point of a grid in (A_w, m_w) and in (tau1, tau2), with the other design parameters held
at the optimum, the passive perturbation (Delta y) and the peak-force slack are re-optimised, so
the objective shown is that of the best trajectory the design can follow; the constraint
functions are evaluated there. Objective contours are shaded (lighter is lower), constraint
boundaries are bold and labelled on their feasible side, and the optimum is marked. In the
(tau1, tau2) slice the actuator-displacement limit is drawn three ways: the linearised constraint
(25) used by the solver, the exact inverse of the cubic, and the truncated series (11).

Beside it, the authors' landscape (their ``plotParams``: the objective at the optimum's decision
vector with two parameters replaced): at every grid point the objective with the optimum's
perturbation Delta y held, no re-optimisation, the peak slack set to the design's peak force
(dashed contours at the same levels; CSV columns and summary keys ``..._dy_fixed``). Held, the
perturbation no longer satisfies the passive dynamics away from the optimum
(``underactuation_residual_dy_fixed``); where it still satisfies every row the re-optimisation
keeps, re-optimising can only lower the objective.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pandas as pd

from ..design.constraints import (
    ACTUATOR_DISPLACEMENT,
    DY_STEP,
    MAX_FORCE,
    PEAK_FORCE,
    TRANSMISSION_NONLINEARITY,
    UNDERACTUATION,
)
from ..model.transmission import actuator_displacement, actuator_displacement_series
from ..present.plots import save_figure
from ..solvers.ipopt import ipopt_solver
from .base import FigureOutput, write_table
from .common import SDAB_180, solve_config

__all__ = ["run", "SLICES"]

#: The two slices: (x parameter, y parameter, x range, y range) relative to the optimum.
SLICES = (("Aw", "mw"), ("tau1", "tau2"))

_INNER_ROWS = (UNDERACTUATION, PEAK_FORCE, DY_STEP, MAX_FORCE)
#: Iteration cap of a slice point: a point whose trajectory problem does not converge in this many
#: iterations is left blank (converging points take tens of iterations, warm-started).
_MAX_ITER = 200
_LABELS = {
    ACTUATOR_DISPLACEMENT: "actuator displacement (25)",
    TRANSMISSION_NONLINEARITY: "tau2 <= 2 tau1",
    "wing_density_min": "min density",
    "wing_density_max": "max density",
    "aspect_ratio_min": "min AR",
    "aspect_ratio_max": "max AR",
    "min_lift": "min lift",  # the paper's linear form (solver.lift = "linear")
    "output:lift:mean": "min lift",  # the exact form: a bound on the mean of the lift output
}


class _Slicer:
    """Re-optimise the trajectory variables of a fixed design; evaluate every constraint."""

    def __init__(self, problem, spec):
        prep = problem.prepare(spec)
        nlp = prep.nlp
        self.nlp, self.problem = nlp, problem
        self.theta = prep.theta
        self.lbg_all, self.ubg_all = prep.lbg, prep.ubg
        n_p = nlp.n_p
        n_i = nlp.n_x - n_p
        pp, xi, th = ca.SX.sym("p", n_p), ca.SX.sym("xi", n_i), ca.SX.sym("th", nlp.n_theta)
        out = nlp.evaluate(ca.vertcat(pp, xi), th)
        J, g, Q = out[5], out[6], out[1]
        rows = [i for i, n in enumerate(nlp.g_names) if n in _INNER_ROWS]
        self.rows = rows
        self.solver = ipopt_solver(
            "slice",
            {"x": xi, "p": ca.vertcat(pp, th), "f": J, "g": g[rows]},
            {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.tol": 1e-8,
                "ipopt.max_iter": _MAX_ITER,
            },  # fmt: skip
        )
        self.g_all = ca.Function("g_all", [pp, xi, th], [J, g, Q])
        lbx, ubx = nlp.bounds(np.full(n_p, -np.inf), np.full(n_p, np.inf))
        self.lbx, self.ubx = lbx[n_p:], ubx[n_p:]
        self.lbg, self.ubg = prep.lbg[rows], prep.ubg[rows]
        self.x0 = np.concatenate([np.zeros(nlp.n_dy), np.ones(nlp.n_s)])

    def at(self, params: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
        nlp = self.nlp
        pp = np.asarray(params, float) / nlp.p_scale
        sol = self.solver(
            x0=self.x0,
            p=np.concatenate([pp, self.theta]),
            lbx=self.lbx,
            ubx=self.ubx,
            lbg=self.lbg,
            ubg=self.ubg,
        )
        if not self.solver.stats()["success"]:
            return None
        xi = np.asarray(sol["x"]).ravel()
        self.x0 = xi  # warm start of the next (neighbouring) grid point
        J, g, Q = self.g_all(pp, xi, self.theta)
        return float(J), np.asarray(g).ravel(), np.asarray(Q)

    def fixed(self, params: np.ndarray, xi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Evaluate the design ``params`` [unit] with the trajectory variables ``xi`` (scaled
        perturbation and peak slacks, e.g. the optimum's) held: no re-optimisation. Each peak
        slack is set to its actuator's peak |force| / force scale at this design (the smallest
        feasible value, the peak term of the objective), the perturbation is kept.

        Returns
        -------
        (J, g, Q)
            Objective [-], constraint rows, coordinates over the cycle.
        """
        nlp = self.nlp
        pp = np.asarray(params, float) / nlp.p_scale
        xi = np.array(xi, float)
        if nlp.n_s:
            U = np.asarray(nlp.evaluate(np.concatenate([pp, xi]), self.theta)[2])
            xi[-nlp.n_s :] = np.abs(U / nlp.u_ref[:, None]).max(axis=1)
        J, g, Q = self.g_all(pp, xi, self.theta)
        return float(J), np.asarray(g).ravel(), np.asarray(Q)

    def inner_violation(self, g: np.ndarray) -> float:
        """Largest violation of the rows the re-optimisation satisfies (underactuation, peak
        force, perturbation step, force limit), in the rows' own scaled units; 0 if none."""
        r = g[self.rows]
        return float(max(0.0, np.max(self.lbg - r, initial=0.0), np.max(r - self.ubg, initial=0.0)))


def _margins(slicer, g: np.ndarray) -> dict[str, float]:
    """Smallest distance to its bounds of each named constraint (positive: satisfied)."""
    out: dict[str, float] = {}
    lbg, ubg = slicer.lbg_all, slicer.ubg_all
    for name in _LABELS:
        rows = slicer.nlp.g_rows.get(name, ())
        if not len(rows):
            continue
        m = np.inf
        for i in rows:
            if np.isfinite(lbg[i]):
                m = min(m, g[i] - lbg[i])
            if np.isfinite(ubg[i]):
                m = min(m, ubg[i] - g[i])
        out[name] = float(m)
    return out


def _point(slicer, model, p, names, got) -> dict[str, float]:
    """Objective and constraint margins of one evaluated slice point (``got`` = (J, g, Q))."""
    J, g, Q = got
    qmax = model.actuator_of(model.actuated_indices[0]).max_displacement
    row = {"objective": J, **{f"margin.{k}": v for k, v in _margins(slicer, g).items()}}
    qa = Q[:, model.actuated_indices[0]]
    t1, t2 = p[names.index("tau1")], p[names.index("tau2")]
    row["margin.displacement_exact"] = qmax - float(np.abs(actuator_displacement(qa, t1, t2)).max())
    row["margin.displacement_series"] = qmax - float(
        np.abs(actuator_displacement_series(qa, t1, t2)).max()
    )
    return row


def _dy_fixed(slicer, model, p, names, xi_opt) -> dict[str, float]:
    """The slice point with the optimum's perturbation held (the authors' landscape): its
    objective, margins and the violation of the rows re-optimising would satisfy."""
    got = slicer.fixed(p, xi_opt)
    row = _point(slicer, model, p, names, got)
    out = {"objective_dy_fixed": row.pop("objective")}
    out.update({f"margin_dy_fixed.{k.removeprefix('margin.')}": v for k, v in row.items()})
    out["inner_violation_dy_fixed"] = slicer.inner_violation(got[1])
    under = slicer.nlp.g_rows.get(UNDERACTUATION, ())
    out["underactuation_residual_dy_fixed"] = (
        float(np.abs(got[1][under]).max()) if len(under) else 0.0
    )
    return out


def run(out_dir, *, quick: bool = False, workers: int | None = None) -> FigureOutput:
    """Compute, plot and summarise Fig. 2 (see the module docstring)."""
    out_dir = Path(out_dir)
    problems: dict = {}
    built, res = solve_config(SDAB_180, problems=problems)
    problem = next(iter(problems.values()))
    model = built.model
    slicer = _Slicer(problem, built.spec)
    names = list(model.param_names)
    p_opt = np.array([res.params[n] for n in names])
    # the optimum's trajectory variables, held in the Delta-y-fixed slices (the authors' choice)
    xi_opt = np.asarray(res.x, float)[slicer.nlp.n_p :]
    n = 9 if quick else 31
    ranges = {
        "Aw": (0.6, 1.4),
        "mw": (0.5, 1.5),
        "tau1": (0.75, 1.25),
    }
    frames = []
    for xname, yname in SLICES:
        xs = p_opt[names.index(xname)] * np.linspace(*ranges[xname], n)
        if yname == "tau2":
            ys = np.linspace(0.0, 3.0 * p_opt[names.index("tau1")], n)
        else:
            ys = p_opt[names.index(yname)] * np.linspace(*ranges[yname], n)
        for a, y in enumerate(ys):
            order = xs if a % 2 == 0 else xs[::-1]  # snake: neighbours warm-start each other
            for x in order:
                p = p_opt.copy()
                p[names.index(xname)], p[names.index(yname)] = x, y
                got = slicer.at(p)
                row = {"slice": f"{xname}-{yname}", "x": x, "y": y, "objective": np.nan}
                if got is not None:
                    row.update(_point(slicer, model, p, names, got))
                row.update(_dy_fixed(slicer, model, p, names, xi_opt))
                frames.append(row)
    df = pd.DataFrame(frames)
    at_opt = slicer.at(p_opt)  # after the grid: its warm starts are those of the grid alone
    at_opt_fixed = slicer.fixed(p_opt, xi_opt)
    files = [write_table(df, out_dir, "fig2")]
    opt = {k: float(v) for k, v in res.params.items()}
    files += save_figure(_plot(df, opt), out_dir, "fig2")
    summary = {
        **_summary(res, df),
        "objective_at_optimum_reoptimised": None if at_opt is None else at_opt[0],
        "objective_at_optimum_dy_fixed": at_opt_fixed[0],
        **_dy_fixed_summary(df, float(res.solver["objective"])),
    }
    notes = [f"active constraints at the optimum: {', '.join(res.active_constraints)}"]
    return FigureOutput("fig2", summary, files, notes)


def _feasible(df: pd.DataFrame, prefix: str) -> pd.Series:
    """Rows whose named constraints (not the exact and series displacement forms) all hold."""
    cols = [
        c
        for c in df.columns
        if c.startswith(prefix) and not c.endswith(("displacement_exact", "displacement_series"))
    ]
    return (df[cols].fillna(-1) >= -1e-7).all(axis=1)


def _dy_fixed_summary(df: pd.DataFrame, objective: float) -> dict:
    """Summary numbers of the Delta-y-fixed slices beside the re-optimised ones.

    ``inner_feasible_dy_fixed``: points whose held trajectory satisfies the rows re-optimising
    satisfies (to 1e-6); there re-optimising can only lower the objective, so
    ``objective_excess_dy_fixed`` (min, max of (J fixed - J re-optimised) / J optimum) over
    those points is >= 0. ``lowest_feasible_objective_dy_fixed``: the lowest Delta-y-fixed
    objective where the named constraints hold (ignoring the passive dynamics, as the authors'
    plot does), against the optimum's ``objective``.
    """
    both = df["objective"].notna() & df["objective_dy_fixed"].notna()
    inner = both & (df["inner_violation_dy_fixed"] <= 1e-6)
    excess = (df["objective_dy_fixed"] - df["objective"]) / abs(objective)
    feas = _feasible(df, "margin_dy_fixed.") & df["objective_dy_fixed"].notna()
    low = df.loc[feas, "objective_dy_fixed"]
    return {
        "evaluated_dy_fixed": int(df["objective_dy_fixed"].notna().sum()),
        "inner_feasible_dy_fixed": int(inner.sum()),
        "objective_excess_dy_fixed": [float(excess[both].min()), float(excess[both].max())]
        if both.any()
        else None,
        "objective_excess_dy_fixed_inner_feasible": [
            float(excess[inner].min()),
            float(excess[inner].max()),
        ]
        if inner.any()
        else None,
        "max_underactuation_residual_dy_fixed": float(df["underactuation_residual_dy_fixed"].max()),
        "feasible_points_dy_fixed": int(feas.sum()),
        "lowest_feasible_objective_dy_fixed": float(low.min()) if len(low) else None,
    }


def _summary(res, df: pd.DataFrame) -> dict:
    tb = df[df["slice"] == "tau1-tau2"]
    lin_ok = tb["margin.actuator_displacement"] >= 0
    conservative = bool((tb.loc[lin_ok, "margin.displacement_exact"] >= -1e-9).all())
    opt = {k: float(v) for k, v in res.params.items()}
    return {
        "active_constraints": list(res.active_constraints),
        "optimum": opt,
        "objective": float(res.solver["objective"]),
        "grid_points": int(len(df)),
        "evaluated": int(df["objective"].notna().sum()),
        "linearised_displacement_is_conservative": conservative,
        "paper_active_constraints": [
            "wing density",
            "minimum lift",
            "transmission nonlinearity",
            "actuator displacement",
        ],
    }


def _label_feasible_side(ax, cs, X, Y, M, text, color, where: float = 0.5):
    """Put ``text`` next to the zero contour, on the side where the margin M is positive."""
    segs = [s for s in cs.allsegs[0] if len(s) > 1]
    if not segs:
        return
    seg = max(segs, key=len)
    px, py = seg[int(where * (len(seg) - 1))]
    xr, yr = np.ptp(X), np.ptp(Y)
    i = np.clip(np.searchsorted(Y[:, 0], py), 1, Y.shape[0] - 2)
    j = np.clip(np.searchsorted(X[0, :], px), 1, X.shape[1] - 2)
    gx = (M[i, j + 1] - M[i, j - 1]) / (X[i, j + 1] - X[i, j - 1]) * xr
    gy = (M[i + 1, j] - M[i - 1, j]) / (Y[i + 1, j] - Y[i - 1, j]) * yr
    norm = np.hypot(gx, gy)
    if not np.isfinite(norm) or norm == 0:
        gx, gy, norm = 0.0, 1.0, 1.0
    ax.text(
        px + 0.05 * xr * gx / norm,
        py + 0.05 * yr * gy / norm,
        text,
        color=color,
        fontsize=7,
        ha="center",
        va="center",
        bbox={"fc": "white", "ec": "none", "alpha": 0.6, "pad": 0.5},
    )


def _plot(df: pd.DataFrame, opt: dict[str, float]):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    for ax, (xname, yname) in zip(axes, SLICES, strict=True):
        d = df[df["slice"] == f"{xname}-{yname}"].sort_values(["y", "x"])
        xs, ys = np.unique(d["x"]), np.unique(d["y"])
        X, Y = np.meshgrid(xs, ys)
        grid = d.pivot_table(index="y", columns="x", values="objective", dropna=False).to_numpy()
        finite = grid[np.isfinite(grid)]
        if finite.size:
            levels = np.quantile(finite, np.linspace(0, 1, 15))
            levels = np.unique(levels)
            if levels.size > 1:
                cf = ax.contourf(X, Y, grid, levels=levels, cmap="Greys")
                fig.colorbar(cf, ax=ax, label="objective, re-optimised (lighter is lower)")
                # the same levels with the optimum's Delta y held (the authors' landscape)
                F = d.pivot_table(
                    index="y", columns="x", values="objective_dy_fixed", dropna=False
                ).to_numpy()
                if np.isfinite(F).any():
                    ax.contour(X, Y, F, levels=levels, colors="C0", linewidths=0.8,
                               linestyles="--")  # fmt: skip
                    ax.plot([], [], "--", color="C0", lw=0.8, label="objective, Δy fixed")
        margins = [c for c in d.columns if c.startswith("margin.")]
        extra = {
            "margin.displacement_exact": ("exact cubic inverse", "--"),
            "margin.displacement_series": ("truncated series (11)", ":"),
        }
        for k, col in enumerate(margins):
            if col in extra and yname != "tau2":
                continue
            M = d.pivot_table(index="y", columns="x", values=col, dropna=False).to_numpy()
            if not np.isfinite(M).any() or np.nanmin(M) > 0 or np.nanmax(M) < 0:
                continue  # this constraint does not cross the slice
            color = f"C{k % 10}"
            style = extra.get(col, (None, "-"))[1]
            cs = ax.contour(
                X,
                Y,
                M,
                levels=[0.0],
                colors=[color],
                linewidths=2.2 if style == "-" else 1.6,
                linestyles=style,
            )
            label = extra[col][0] if col in extra else _LABELS.get(col.removeprefix("margin."), col)
            _label_feasible_side(ax, cs, X, Y, M, label, color, where=0.15 + (0.23 * k) % 0.7)
        ax.plot(opt[xname], opt[yname], "o", color="C3", ms=8, mec="k", label="optimum")
        ax.set_xlabel(xname)
        ax.set_ylabel(yname)
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(
        "Fig. 2: slices around the SDAB 180 mg optimum "
        "(shaded: Δy re-optimised; dashed: Δy fixed at the optimum's)"
    )
    return fig
