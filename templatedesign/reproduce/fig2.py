"""Fig. 2: two slices of the parameter space around the SDAB 180 mg optimum.

At every point of a grid in (A_w, m_w) and in (tau1, tau2), with the other design parameters held
at the optimum, the passive perturbation (Delta y) and the peak-force slack are re-optimised, so
the objective shown is that of the best trajectory the design can follow; the constraint
functions are evaluated there. Objective contours are shaded (lighter is lower), constraint
boundaries are bold and labelled on their feasible side, and the optimum is marked. In the
(tau1, tau2) slice the actuator-displacement limit is drawn three ways: the linearised constraint
(25) used by the solver, the exact inverse of the cubic, and the truncated series (11).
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
    qmax = model.actuator_of(model.actuated_indices[0]).max_displacement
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
                    J, g, Q = got
                    row["objective"] = J
                    row.update({f"margin.{k}": v for k, v in _margins(slicer, g).items()})
                    qa = Q[:, model.actuated_indices[0]]
                    t1, t2 = p[names.index("tau1")], p[names.index("tau2")]
                    row["margin.displacement_exact"] = qmax - float(
                        np.abs(actuator_displacement(qa, t1, t2)).max()
                    )
                    row["margin.displacement_series"] = qmax - float(
                        np.abs(actuator_displacement_series(qa, t1, t2)).max()
                    )
                frames.append(row)
    df = pd.DataFrame(frames)
    files = [write_table(df, out_dir, "fig2")]
    opt = {k: float(v) for k, v in res.params.items()}
    files += save_figure(_plot(df, opt), out_dir, "fig2")
    tb = df[df["slice"] == "tau1-tau2"]
    lin_ok = tb["margin.actuator_displacement"] >= 0
    conservative = bool((tb.loc[lin_ok, "margin.displacement_exact"] >= -1e-9).all())
    summary = {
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
    notes = [f"active constraints at the optimum: {', '.join(res.active_constraints)}"]
    return FigureOutput("fig2", summary, files, notes)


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
                fig.colorbar(cf, ax=ax, label="objective (lighter is lower)")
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
    fig.suptitle("Fig. 2: slices of the parameter space around the SDAB 180 mg optimum")
    return fig
