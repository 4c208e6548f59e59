"""One hardware design for several operating points (beyond the paper's single operating point).

A robot must often do more than one thing with the same hardware: a flapping-wing vehicle hovers
and must also climb with more lift at a larger stroke. Each operating point is a complete design
specification (template, constraint data, output bounds, weights); the hardware parameters are
shared, while the operational ones (the time scale, i.e. the drive frequency, and any parameter
declared ``operational=True``), the perturbation of the passive coordinates and the peak-force
slack are the point's own. The objective is the weighted sum of the points' objectives.

The NLP is the single-point NLP written P times on one decision vector::

    X = [hardware | point 1: operational, Delta_1, s_1 | ... | point P: ...]

Its derivatives are the compiled single-point ones (derived once per structure), evaluated at each
point's slice of X and scattered by constant selection matrices: nothing is derived again per
point. A row that depends on the hardware only and is the same for every point (an areal density
limit, say) is kept once; rows that differ (a displacement limit linearised at each point's
template) are kept for every point.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from .errors import ConfigError
from .results import PHASE_TOLERANCE_DEG, VERIFY_TOLERANCE, DesignResult, DesignSpec
from .verification import verify_design

__all__ = ["MultiPointProblem", "MultiPointResult", "OperatingPoint"]


@dataclass(frozen=True)
class OperatingPoint:
    """One operating point of a multi-point design.

    Parameters
    ----------
    name : str
        Name in results and tables.
    spec : DesignSpec
        What the point asks for (template, constraint data, output bounds, weights).
    weight : float
        Weight of the point's objective in the sum (>= 0).
    """

    name: str
    spec: DesignSpec
    weight: float = 1.0


@dataclass(frozen=True)
class MultiPointResult:
    """Outcome of a multi-point design.

    Attributes
    ----------
    success : bool
        IPOPT converged.
    status : str
        IPOPT's return status.
    message : str
        What happened.
    params : dict
        The shared hardware, name -> value [unit].
    points : list of (str, float, DesignResult)
        Per point its name, weight and result (operational parameters, metrics, active
        constraints and verification of that point).
    solver : dict
        ``iterations``, ``time_s``, ``objective`` (weighted sum), ``points``.
    """

    success: bool
    status: str
    message: str
    params: dict[str, float]
    points: list[tuple[str, float, DesignResult]]
    solver: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Solved, and every point verified (when verified)."""
        return self.success and all(r.ok for _n, _w, r in self.points)

    def point(self, name: str) -> DesignResult:
        """The result of the point called ``name``.

        Parameters
        ----------
        name : str
        """
        for n, _w, r in self.points:
            if n == name:
                return r
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """JSON document: top-level hardware ``params`` and ``operating_points``."""
        pts = []
        for name, w, r in self.points:
            ops = {k: v for k, v in r.params.items() if k not in self.params}
            pts.append(
                {
                    "name": name,
                    "weight": w,
                    "params_operational": ops,
                    "metrics": r.metrics,
                    "active_constraints": r.active_constraints,
                    "constraints": r.constraints,
                    "verification": None if r.verification is None else r.verification.to_dict(),
                }
            )
        return {
            "status": self.status,
            "success": self.success,
            "message": self.message,
            "params": self.params,
            "operating_points": pts,
            "solver": self.solver,
        }


class MultiPointProblem:
    """Several operating points of one compiled :class:`~templatedesign.solve.DesignProblem`.

    Parameters
    ----------
    problem : DesignProblem
        The compiled single-point problem of the model and structure.
    """

    def __init__(self, problem) -> None:
        self.problem = problem
        self.model = problem.model
        m = self.model
        self.operational = [
            j for j, p in enumerate(m.parameters) if p.operational or p.name == m.time_scale
        ]
        self.hardware = [j for j in range(len(m.parameters)) if j not in self.operational]
        self._solvers: dict[tuple, Any] = {}

    # ------------------------------------------------------------------ layout
    def _layout(self, nlp, P: int) -> tuple[list[np.ndarray], int]:
        """Index of each point's local decision vector in the global one, and its size."""
        n_h, n_o = len(self.hardware), len(self.operational)
        per = nlp.n_x - nlp.n_p + n_o
        idx = []
        for j in range(P):
            off = n_h + j * per
            local = np.empty(nlp.n_x, dtype=np.int64)
            for a in range(nlp.n_p):
                local[a] = (
                    self.hardware.index(a)
                    if a in self.hardware
                    else off + self.operational.index(a)
                )
            local[nlp.n_p :] = off + n_o + np.arange(nlp.n_x - nlp.n_p)
            idx.append(local)
        return idx, n_h + P * per

    def _functions(self, nlp, idx: list[np.ndarray], n_X: int, weights: Sequence[float]):
        """The multi-point NLP and its derivative functions, composed of the single-point ones."""
        key = (id(nlp), len(idx), tuple(weights))
        if key in self._solvers:
            return self._solvers[key]
        P, n_th, n_g = len(idx), nlp.n_theta, len(nlp.g_names)
        d = nlp.derivatives
        X, TH = ca.MX.sym("x", n_X), ca.MX.sym("theta", P * n_th)
        sigma, LAM = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", P * n_g)
        F, GRAD, G, JAC, HESS = 0, ca.MX(n_X, 1), [], [], ca.MX(n_X, n_X)
        # f and g of one point as a differentiable graph (IPOPT's interface derives its own
        # gradient function from them); the derivatives IPOPT calls are the compiled ones
        sx = nlp.nlp_sx
        fg = ca.Function("point_fg", [sx["x"], sx["p"]], [sx["f"], sx["g"]])
        Fs, Gs = 0, []
        for j, ix in enumerate(idx):
            S = ca.DM(ca.Sparsity.triplet(nlp.n_x, n_X, list(range(nlp.n_x)), ix.tolist()), 1.0)
            xj, thj = X[ix.tolist()], TH[j * n_th : (j + 1) * n_th]
            fs, gs = fg(xj, thj)
            Fs += weights[j] * fs
            Gs.append(gs)
            fj, gj = d["grad_f"](xj, thj)
            F += weights[j] * fj
            GRAD += weights[j] * ca.mtimes(S.T, gj)
            gv, Jj = d["jac_g"](xj, thj)
            G.append(gv)
            JAC.append(ca.mtimes(Jj, S))
            if "hess_lag" in d:
                Hj = d["hess_lag"](xj, thj, weights[j] * sigma, LAM[j * n_g : (j + 1) * n_g])
                Hs = Hj + Hj.T - ca.diag(ca.diag(Hj))  # the full symmetric block, then mapped
                HESS += ca.mtimes([S.T, Hs, S])
        G, JAC = ca.vertcat(*G), ca.vertcat(*JAC)
        fns = {
            "grad_f": ca.Function("mp_grad_f", [X, TH], [F, GRAD], ["x", "p"], ["f", "grad_f_x"]),
            "jac_g": ca.Function("mp_jac_g", [X, TH], [G, JAC], ["x", "p"], ["g", "jac_g_x"]),
        }
        if "hess_lag" in d:
            fns["hess_lag"] = ca.Function(
                "mp_hess_lag",
                [X, TH, sigma, LAM],
                [ca.triu(HESS)],
                ["x", "p", "lam_f", "lam_g"],
                ["triu_hess_gamma_x_x"],
            )
        opts = {k: v for k, v in nlp.solver_options.items() if k not in nlp.derivatives}
        opts.update(fns)
        nlp_mp = {"x": X, "p": TH, "f": Fs, "g": ca.vertcat(*Gs)}
        solver = ca.nlpsol("multipoint", "ipopt", nlp_mp, opts)
        self._solvers[key] = solver
        return solver

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        points: Sequence[OperatingPoint],
        *,
        verify: bool = True,
        evaluate_initial: bool = True,
        verify_tolerance: float = VERIFY_TOLERANCE,
        phase_tolerance_deg: float = PHASE_TOLERANCE_DEG,
    ) -> MultiPointResult:
        """Find the hardware that serves every point with the least weighted effort.

        Parameters
        ----------
        points : sequence of OperatingPoint
            At least one; names must be distinct.
        verify : bool
            Verify every point by simulation.
        evaluate_initial : bool
            Also evaluate the reference design at every point (for tables).
        verify_tolerance : float
            Largest relative error of a verified point.
        phase_tolerance_deg : float
            Largest phase error of a verified point [deg].

        Returns
        -------
        MultiPointResult
        """
        pb, m = self.problem, self.model
        points = list(points)
        self._check(points)
        # one NLP for all points: the union of the output rows their bounds need
        rows: set = set()
        for pt in points:
            for name, b in pb.prepare(pt.spec, with_theta=False).outputs.items():
                rows |= {(name, k) for k in b.rows}
        preps = [pb.prepare(pt.spec, rows=frozenset(rows)) for pt in points]
        nlp = preps[0].nlp
        pb.nlp = nlp
        idx, n_X = self._layout(nlp, len(points))
        weights = [float(pt.weight) for pt in points]
        lbx, ubx = np.full(n_X, -np.inf), np.full(n_X, np.inf)
        X0 = np.zeros(n_X)
        local_bounds = []
        for j, prep in enumerate(preps):
            lo, hi = pb._bounds(prep.spec, prep.data)
            lb, ub = nlp.bounds(lo, hi)
            local_bounds.append((lb, ub))
            x0 = pb._start(np.clip(pb._initial(prep.spec), lo, hi), prep.theta)
            ix = idx[j]
            own = np.ones(nlp.n_x, bool)
            own[self.hardware] = False
            if j == 0:
                X0[ix] = x0
                lbx[ix], ubx[ix] = lb, ub
            else:  # hardware: the intersection of the points' bounds; the rest the point's own
                X0[ix[own]] = x0[own]
                lbx[ix[own]], ubx[ix[own]] = lb[own], ub[own]
                h = ix[~own]
                lbx[h], ubx[h] = np.maximum(lbx[h], lb[~own]), np.minimum(ubx[h], ub[~own])
        bad = [m.param_names[j] for j, i in enumerate(idx[0][: nlp.n_p]) if lbx[i] > ubx[i]]
        if bad:
            raise ConfigError(
                f"the operating points' bounds on the shared hardware {bad} do not overlap",
                where="operating_points",
                fix="give the points compatible bounds on hardware parameters",
            )
        lbg, ubg = self._row_bounds(nlp, preps, idx)
        solver = self._functions(nlp, idx, n_X, weights)
        TH = np.concatenate([p.theta for p in preps])
        t0 = time.perf_counter()
        sol = solver(x0=X0, p=TH, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        dt = time.perf_counter() - t0
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
        X = np.array(sol["x"]).ravel()
        lam_g, lam_x = np.array(sol["lam_g"]).ravel(), np.array(sol["lam_x"]).ravel()
        n_g = len(nlp.g_names)
        results = []
        for j, (pt, prep) in enumerate(zip(points, preps, strict=True)):
            ix = idx[j]
            best = {
                "x": X[ix],
                "lam_g": lam_g[j * n_g : (j + 1) * n_g],
                "lam_x": lam_x[ix],
                "objective": float("nan"),
                "status": status,
                "success": success,
                "iterations": int(stats.get("iter_count", -1)),
                "time_s": dt,
            }
            lb, ub = local_bounds[j]
            prep_j = replace(
                prep, lbg=lbg[j * n_g : (j + 1) * n_g], ubg=ubg[j * n_g : (j + 1) * n_g]
            )
            r = pb._result(prep_j, best, [best], dt, lb, ub, evaluate_initial)
            if verify:
                v = verify_design(
                    m, r, tolerance=verify_tolerance, phase_tolerance_deg=phase_tolerance_deg
                )
                r = replace(r, verification=v)
                if not v.ok:
                    warnings.warn(
                        f"VERIFICATION FAILED at {pt.name}: {v.message}",
                        RuntimeWarning,
                        stacklevel=2,
                    )
            results.append((pt.name, pt.weight, r))
        first = results[0][2]
        hw = {m.param_names[j]: first.params[m.param_names[j]] for j in self.hardware}
        msg = (
            f"one design for {len(points)} operating points ({status}, "
            f"{best['iterations']} iterations)"
            if success
            else f"IPOPT did not converge: {status}. "
            + "; ".join(f"{n}: {r.message}" for n, _w, r in results if not r.success)
        )
        return MultiPointResult(
            success,
            status,
            msg,
            hw,
            results,
            {
                "iterations": best["iterations"],
                "time_s": dt,
                "objective": float(sol["f"]),
                "points": len(points),
                "n_x": n_X,
            },
        )

    def _check(self, points: list[OperatingPoint]) -> None:
        if not points:
            raise ConfigError(
                "no operating points", where="operating_points", fix="give at least one"
            )
        names = [p.name for p in points]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f"operating point names {dup} used twice", where="operating_points")
        for p in points:
            if not (math.isfinite(p.weight) and p.weight >= 0):
                raise ConfigError(
                    f"weight {p.weight} of {p.name!r} must be a finite number >= 0",
                    where=f"operating_points.{p.name}.weight",
                )
        if sum(p.weight for p in points) <= 0:
            raise ConfigError("the operating points' weights are all 0", where="operating_points")

    def _row_bounds(self, nlp, preps, idx) -> tuple[np.ndarray, np.ndarray]:
        """All points' row bounds; a hardware-only row equal to the first point's is kept once."""
        lbg = np.concatenate([p.lbg for p in preps])
        ubg = np.concatenate([p.ubg for p in preps])
        jac = nlp.derivatives["jac_g"]
        rows, cols = jac.sparsity_out(1).get_triplet()
        hw = set(self.hardware)
        touches_other = np.zeros(len(nlp.g_names), bool)
        for r, c in zip(rows, cols, strict=True):
            if c not in hw:
                touches_other[r] = True
        hw_rows = np.flatnonzero(~touches_other)
        if len(preps) < 2 or not len(hw_rows):
            return lbg, ubg
        rng = np.random.default_rng(0)
        tests = [
            preps[0].nlp.x_from(self.model.param_vector({})) * rng.uniform(0.7, 1.3, nlp.n_x)
            for _ in range(2)
        ]
        g0 = [np.array(jac(x, preps[0].theta)[0]).ravel() for x in tests]
        n_g = len(nlp.g_names)
        for j in range(1, len(preps)):
            gj = [np.array(jac(x, preps[j].theta)[0]).ravel() for x in tests]
            same = np.ones(len(hw_rows), bool)
            for a, b in zip(g0, gj, strict=True):
                same &= np.isclose(a[hw_rows], b[hw_rows], rtol=1e-12, atol=1e-14)
            same &= (preps[0].lbg[hw_rows] == preps[j].lbg[hw_rows]) & (
                preps[0].ubg[hw_rows] == preps[j].ubg[hw_rows]
            )
            drop = hw_rows[same] + j * n_g
            lbg[drop], ubg[drop] = -np.inf, np.inf
        return lbg, ubg
