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
import warnings
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..solvers.ipopt import ipopt_run, ipopt_solver
from ..solvers.run import SolverRun
from ..verify.verification import verify_design
from .operating_points import ROBUST_OBJECTIVES, MultiPointResult, OperatingPoint, Scenario
from .results import PHASE_TOLERANCE_DEG, VERIFY_TOLERANCE

__all__ = [
    "MultiPointProblem",
    "MultiPointResult",
    "OperatingPoint",
    "ROBUST_OBJECTIVES",
    "Scenario",
]


#: IPOPT settings of a multi-point solve started from a solution and its multipliers (on its
#: central path; they replace the problem's own ``ipopt.*`` values of these options).
MULTIPOINT_WARM_OPTIONS: dict[str, Any] = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-6,
    "ipopt.warm_start_mult_bound_push": 1e-6,
}


#: Composed IPOPT solvers a :class:`MultiPointProblem` keeps (by points, scenarios, weights and
#: layout; the least recently used goes first): building one takes about 75 ms for two SDAB
#: points, longer than their solve (about 55 ms).
KEPT_SOLVERS = 8


class MultiPointProblem:
    """Several operating points of one compiled :class:`~templatedesign.design.solve.DesignProblem`.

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

    def _functions(self, nlps, idx, n_X: int, weights, groups, worst: bool, warm: bool = False):
        """The NLP of all copies and its derivatives, composed of the single-point ones.

        ``groups[j]`` is the scenario of copy j; with ``worst`` the objective is an epigraph
        variable t (the last entry of X) with rows t - sum_{j in s} w_j f_j >= 0 per scenario s.
        """
        layout = b"".join(ix.tobytes() for ix in idx)  # shared parameters change the layout
        # the compiled NLPs by identity: the cache holds them, so that no identity is reused
        key = (tuple(id(n) for n in nlps), layout, tuple(weights), tuple(groups), worst, warm)
        if key in self._solvers:
            self._solvers[key] = self._solvers.pop(key)  # the most recently used last
            return self._solvers[key][1]
        n_th = [n.n_theta for n in nlps]
        n_gs = [len(n.g_names) for n in nlps]
        th_off = np.concatenate([[0], np.cumsum(n_th)])
        g_off = np.concatenate([[0], np.cumsum(n_gs)])
        n_S = max(groups) + 1 if worst else 0
        n_g_all = int(g_off[-1]) + n_S
        X, TH = ca.MX.sym("x", n_X), ca.MX.sym("theta", int(th_off[-1]))
        sigma, LAM = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g_all)
        hess = all("hess_lag" in n.derivatives for n in nlps)
        GRAD, HESS = ca.MX(n_X, 1), ca.MX(n_X, n_X)
        G, JAC, Fs, Gs = [], [], [], []
        per_scen_f = [0] * n_S
        per_scen_grad = [ca.MX(n_X, 1) for _ in range(n_S)]
        per_scen_fs = [0] * n_S
        F = 0
        for j, ix in enumerate(idx):
            nlp, d, w = nlps[j], nlps[j].derivatives, weights[j]
            S = ca.DM(ca.Sparsity.triplet(nlp.n_x, n_X, list(range(nlp.n_x)), ix.tolist()), 1.0)
            xj, thj = X[ix.tolist()], TH[int(th_off[j]) : int(th_off[j + 1])]
            # f and g of one copy as a differentiable graph (IPOPT's interface derives its own
            # gradient function from them); the derivatives IPOPT calls are the compiled ones
            sx = nlp.nlp_sx
            fs, gs = ca.Function("copy_fg", [sx["x"], sx["p"]], [sx["f"], sx["g"]])(xj, thj)
            Gs.append(gs)
            fj, gj = d["grad_f"](xj, thj)
            gv, Jj = d["jac_g"](xj, thj)
            G.append(gv)
            JAC.append(ca.mtimes(Jj, S))
            if worst:
                sc = groups[j]
                per_scen_f[sc] += w * fj
                per_scen_fs[sc] += w * fs
                per_scen_grad[sc] += w * ca.mtimes(S.T, gj)
                # the epigraph row t - sum w f carries the objective's curvature, with its sign
                sig_j = -w * LAM[n_g_all - n_S + sc]
            else:
                F += w * fj
                Fs.append(w * fs)
                GRAD += w * ca.mtimes(S.T, gj)
                sig_j = w * sigma
            if hess:
                lam_j = LAM[int(g_off[j]) : int(g_off[j + 1])]
                Hj = d["hess_lag"](xj, thj, sig_j, lam_j)
                Hs = Hj + Hj.T - ca.diag(ca.diag(Hj))  # the full symmetric block, then mapped
                HESS += ca.mtimes([S.T, Hs, S])
        if worst:
            t = X[n_X - 1]
            e = ca.DM(ca.Sparsity.triplet(n_X, 1, [n_X - 1], [0]), 1.0)
            F, GRAD = t, e
            for sc in range(n_S):
                G.append(t - per_scen_f[sc])
                JAC.append(e.T - per_scen_grad[sc].T)
                Gs.append(t - per_scen_fs[sc])
            Fs = [t]
        G, JAC = ca.vertcat(*G), ca.vertcat(*JAC)
        fns = {
            # dense: IPOPT's interface copies the gradient's nonzeros as a dense vector
            "grad_f": ca.Function(
                "mp_grad_f", [X, TH], [F, ca.densify(GRAD)], ["x", "p"], ["f", "grad_f_x"]
            ),
            "jac_g": ca.Function("mp_jac_g", [X, TH], [G, JAC], ["x", "p"], ["g", "jac_g_x"]),
        }
        if hess:
            fns["hess_lag"] = ca.Function(
                "mp_hess_lag",
                [X, TH, sigma, LAM],
                [ca.triu(HESS)],
                ["x", "p", "lam_f", "lam_g"],
                ["triu_hess_gamma_x_x"],
            )
        opts = {k: v for k, v in nlps[0].solver_options.items() if k not in nlps[0].derivatives}
        opts.update(fns)
        nlp_mp = {"x": X, "p": TH, "f": sum(Fs), "g": ca.vertcat(*Gs)}
        solver = ipopt_solver(  # warm: start on a solution's central path, with its multipliers
            "multipoint",
            nlp_mp,
            opts,
            warm=MULTIPOINT_WARM_OPTIONS if warm else None,
            warm_overrides=True,
        )
        while len(self._solvers) >= KEPT_SOLVERS:  # the least recently used goes
            self._solvers.pop(next(iter(self._solvers)))
        self._solvers[key] = (tuple(nlps), solver)
        #: the last composed NLP and its derivative functions (for checks against AD)
        self.composed = (nlp_mp, fns)
        return solver

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        points: Sequence[OperatingPoint],
        *,
        scenarios: Sequence[Scenario] = (),
        objective: str = "nominal",
        verify: bool = True,
        evaluate_initial: bool = True,
        verify_tolerance: float = VERIFY_TOLERANCE,
        phase_tolerance_deg: float = PHASE_TOLERANCE_DEG,
        start: np.ndarray | None = None,
        share: Sequence[str] = (),
    ) -> MultiPointResult:
        """Find the hardware that serves every point (in every scenario) with the least effort.

        Parameters
        ----------
        points : sequence of OperatingPoint
            At least one; names must be distinct.
        scenarios : sequence of Scenario
            Model spreads besides the nominal model (robust design): every constraint of every
            point holds in every scenario; each scenario has its own operational variables and
            trajectories.
        objective : {"nominal", "worst", "mean"}
            The nominal model's weighted objective, the worst scenario's (epigraph form), or the
            mean over scenarios.
        verify : bool
            Verify every point of every scenario by simulation.
        evaluate_initial : bool
            Also evaluate the reference design at every point (for tables).
        verify_tolerance : float
            Largest relative error of a verified point.
        phase_tolerance_deg : float
            Largest phase error of a verified point [deg].
        start : ndarray, optional
            Start from this decision vector (``MultiPointResult.x`` of the same points and
            scenarios) instead of each point's default start.
        share : sequence of str
            Operational parameters that take one value per operating point in all scenarios
            instead of a value per scenario (``"frequency"`` names the time scale, i.e. the
            drive frequency; other entries are names of operational parameters): a drive
            setting chosen once for every spread of the model.

        Returns
        -------
        MultiPointResult
        """
        m = self.model
        points = list(points)
        self._check(points)
        if objective not in ROBUST_OBJECTIVES:
            raise ConfigError(
                f"robust objective {objective!r} is not one of {list(ROBUST_OBJECTIVES)}",
                where="robust.objective",
            )
        scen = [Scenario()] + list(scenarios)
        copies = []  # (scenario index, point, problem, spec)
        for k, sc in enumerate(scen):
            pb = sc.problem or self.problem
            if pb.model.param_names != m.param_names or pb.structure != self.problem.structure:
                raise ConfigError(
                    f"scenario {sc.values} changes the design parameters or the structure",
                    where="robust",
                )
            for pt in points:
                spec = pt.spec
                if sc.constants:
                    spec = replace(spec, constants={**spec.constants, **sc.constants})
                copies.append((k, pt, pb, spec))
        # one NLP per problem for all copies: the union of the output rows their bounds need
        rows: set = set()
        weighted: set = set()
        ratios: set = set()
        ratio_weighted: set = set()
        for _k, _pt, pb, spec in copies:
            for name, b in pb.prepare(spec, with_theta=False).outputs.items():
                rows |= {(name, kind) for kind in b.rows}
            weighted |= {k for k, w in spec.weights.outputs.items() if w}
            ratios |= {(n, r.numerator, r.denominator) for n, r in spec.ratios.items()}
            ratio_weighted |= {k for k, w in spec.weights.ratios.items() if w}
        preps = [
            pb.prepare(
                spec,
                rows=frozenset(rows),
                weighted_rows=frozenset(weighted),
                ratio_rows=frozenset(ratios),
                ratio_weighted_rows=frozenset(ratio_weighted),
            )
            for _k, _pt, pb, spec in copies
        ]
        nlps = [p.nlp for p in preps]
        if len({n.n_x for n in nlps}) != 1:
            raise ConfigError("the scenarios' problems differ in size", where="robust")
        nlp = nlps[0]
        worst = objective == "worst"
        idx, n_X = self._layout(nlp, len(copies))
        shared = self._shared(share)
        # a shared parameter of a scenario's copy is the nominal copy's variable of that point;
        # the copy's own slot is left unused (fixed at zero)
        unused = []
        nominal_copy = {pt.name: j for j, (k, pt, _pb, _s) in enumerate(copies) if k == 0}
        for j, (k, pt, _pb, _s) in enumerate(copies):
            if k and shared:
                unused += [int(idx[j][a]) for a in shared]
                idx[j] = idx[j].copy()
                idx[j][shared] = idx[nominal_copy[pt.name]][shared]
        n_X += 1 if worst else 0
        if objective == "nominal":
            weights = [float(pt.weight) if k == 0 else 0.0 for k, pt, _pb, _s in copies]
        elif objective == "mean":
            weights = [float(pt.weight) / len(scen) for _k, pt, _pb, _s in copies]
        else:
            weights = [float(pt.weight) for _k, pt, _pb, _s in copies]
        groups = [k for k, _pt, _pb, _s in copies]
        lbx, ubx = np.full(n_X, -np.inf), np.full(n_X, np.inf)
        X0 = np.zeros(n_X)
        hw = np.zeros(nlp.n_x, bool)
        hw[self.hardware] = True
        for j, ((k, _pt, _pb, _spec), prep) in enumerate(zip(copies, preps, strict=True)):
            lb, ub, x0 = prep.lbx, prep.ubx, prep.x0
            ix = idx[j]
            own = ~hw.copy()
            if k:
                own[shared] = False
            if j == 0:
                X0[ix], lbx[ix], ubx[ix] = x0, lb, ub
            else:  # hardware (and shared parameters): the intersection of the copies' bounds
                X0[ix[own]] = x0[own]
                lbx[ix[own]], ubx[ix[own]] = lb[own], ub[own]
                h = ix[~own]
                lbx[h], ubx[h] = np.maximum(lbx[h], lb[~own]), np.minimum(ubx[h], ub[~own])
        X0[unused], lbx[unused], ubx[unused] = 0.0, 0.0, 0.0
        bad = [m.param_names[j] for j, i in enumerate(idx[0][: nlp.n_p]) if lbx[i] > ubx[i]]
        if bad:
            raise ConfigError(
                f"the operating points' bounds on the shared hardware {bad} do not overlap",
                where="operating_points",
                fix="give the points compatible bounds on hardware parameters",
            )
        lbg, ubg = self._row_bounds(preps)
        if worst:
            lbg = np.concatenate([lbg, np.zeros(len(scen))])
            ubg = np.concatenate([ubg, np.full(len(scen), np.inf)])
            X0[-1] = 0.0  # set below from the start's objectives
        warm_from = None
        if worst and start is None:
            # the epigraph form is started from the mean-objective optimum and its multipliers
            # (the scenario rows with 1 / S each): from a cold start IPOPT ends at other points
            warm_from = self.solve(
                points,
                scenarios=scenarios,
                objective="mean",
                verify=False,
                evaluate_initial=False,
                share=share,
            )
            if not warm_from.success:
                warm_from = None
        solver = self._functions(nlps, idx, n_X, weights, groups, worst, warm=warm_from is not None)
        TH = np.concatenate([p.theta for p in preps])
        warm_args: dict[str, Any] = {}
        if warm_from is not None:
            X0[:-1] = warm_from.x
            n_S = len(scen)
            warm_args = {
                "lam_g0": np.concatenate([warm_from.lam_g, np.full(n_S, -1.0 / n_S)]),
                "lam_x0": np.concatenate([warm_from.lam_x, [0.0]]),
            }
        if start is not None:
            start = np.asarray(start, float)
            n_own = n_X - int(worst)
            if start.size not in (n_own, n_X):
                raise ConfigError(
                    f"start has {start.size} entries, the problem {n_own}",
                    where="start",
                    fix="pass the x of a result of the same points and scenarios",
                )
            X0[:n_own] = start[:n_own]
        if worst:  # start t above every scenario's objective
            f0 = np.zeros(len(scen))
            for j, prep in enumerate(preps):
                f0[groups[j]] += weights[j] * float(
                    prep.nlp.derivatives["grad_f"](X0[idx[j]], prep.theta)[0]
                )
            # cold: t a little above every scenario's objective; warm: on the worst one (the
            # epigraph row of the worst scenario active, as its multiplier says)
            X0[-1] = float(f0.max()) * (1 + 1e-8 if warm_from is not None else 1.01) + 1e-9
        run = ipopt_run(solver, x0=X0, p=TH, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, **warm_args)
        status, success, iters, dt = run.status, run.success, run.iterations, run.time_s
        X, lam_g, lam_x = run.x, run.lam_g, run.lam_x
        g_off = np.concatenate([[0], np.cumsum([len(n.g_names) for n in nlps])])
        per_copy = []
        for j, ((k, pt, pb, spec_k), prep) in enumerate(zip(copies, preps, strict=True)):
            ix, sl = idx[j], slice(int(g_off[j]), int(g_off[j + 1]))
            best = SolverRun(
                x=X[ix],
                lam_g=lam_g[sl],
                lam_x=lam_x[ix],
                objective=float("nan"),
                status=status,
                success=success,
                iterations=iters,
                time_s=dt,
            )
            r = pb.assemble(  # the point's rows as the multi-point solve bounded them
                replace(prep, lbg=lbg[sl], ubg=ubg[sl]),
                best,
                evaluate_initial=evaluate_initial and k == 0,
            )
            if verify:
                v = verify_design(
                    pb.model, r, tolerance=verify_tolerance, phase_tolerance_deg=phase_tolerance_deg
                )
                r = replace(r, verification=v)
                if not v.ok:
                    where = f"{pt.name}" + (f" in scenario {scen[k].values}" if k else "")
                    warnings.warn(
                        f"VERIFICATION FAILED at {where}: {v.message}", RuntimeWarning, stacklevel=2
                    )
            r = replace(r, warnings=pb.result_warnings(prep, spec_k, r, verify_tolerance))
            per_copy.append((k, pt, r))
        results = [(pt.name, pt.weight, r) for k, pt, r in per_copy if k == 0]
        scen_results = [
            (scen[k].values, [(pt.name, r) for kk, pt, r in per_copy if kk == k])
            for k in range(1, len(scen))
        ]
        first = results[0][2]
        hw_params = {m.param_names[j]: first.params[m.param_names[j]] for j in self.hardware}
        n_s = len(scen)
        what = f"{len(points)} operating point(s)" + (f" x {n_s} scenarios" if n_s > 1 else "")
        if success:
            msg = f"one design for {what} ({status}, {iters} iterations)"
        else:
            bad = [
                f"{pt.name}" + (f" {scen[k].values}" if k else "") + f": {r.message}"
                for k, pt, r in per_copy
                if "Violated" in r.message
            ]
            msg = f"IPOPT did not converge for {what}: {status}. " + "; ".join(bad[:4])
        return MultiPointResult(
            success,
            status,
            msg,
            hw_params,
            results,
            {
                "iterations": iters,
                "backend": run.backend,
                "time_s": dt,
                "objective": run.objective,
                "robust_objective": objective,
                "shared": [m.param_names[a] for a in shared] if len(scen) > 1 else [],
                "points": len(points),
                "scenarios": n_s,
                "n_x": n_X,
            },
            scen_results,
            X[: n_X - int(worst)],
            lam_g[: len(lam_g) - (len(scen) if worst else 0)],
            lam_x[: n_X - int(worst)],
        )

    def _shared(self, share: Sequence[str]) -> list[int]:
        """Indices of the operational parameters named in ``share`` (``"frequency"``: the time
        scale)."""
        m = self.model
        if isinstance(share, str):
            share = [share]
        out = []
        ops = [m.param_names[j] for j in self.operational]
        for name in share:
            pname = m.time_scale if name == "frequency" else name
            if pname not in ops:
                raise ConfigError(
                    f"share: {name!r} is not an operational parameter of model {m.name!r}",
                    where="robust.share",
                    fix=f"use 'frequency' or one of {ops} (hardware is always shared)",
                )
            j = m.param_names.index(pname)
            if j not in out:
                out.append(j)
        return out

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

    def _row_bounds(self, preps) -> tuple[np.ndarray, np.ndarray]:
        """All copies' row bounds; a hardware-only row equal to the first copy's is kept once."""
        lbg = np.concatenate([p.lbg for p in preps])
        ubg = np.concatenate([p.ubg for p in preps])
        if len(preps) < 2:
            return lbg, ubg
        nlp0 = preps[0].nlp
        rows, cols = nlp0.derivatives["jac_g"].sparsity_out(1).get_triplet()
        hw = set(self.hardware)
        other = np.zeros(len(nlp0.g_names), bool)
        for r, c in zip(rows, cols, strict=True):
            if c not in hw:
                other[r] = True
        hw_rows = np.flatnonzero(~other)
        if not len(hw_rows):
            return lbg, ubg
        rng = np.random.default_rng(0)
        x_ref = nlp0.x_from(self.model.param_vector({}))
        tests = [x_ref * rng.uniform(0.7, 1.3, nlp0.n_x) for _ in range(2)]

        def rows_at(prep):
            jac = prep.nlp.derivatives["jac_g"]
            return [np.array(jac(x, prep.theta)[0]).ravel()[hw_rows] for x in tests]

        g0 = rows_at(preps[0])
        off = 0
        for prep in preps[1:]:
            off += len(preps[0].nlp.g_names)
            same = (preps[0].lbg[hw_rows] == prep.lbg[hw_rows]) & (
                preps[0].ubg[hw_rows] == prep.ubg[hw_rows]
            )
            for a, b in zip(g0, rows_at(prep), strict=True):
                same &= np.isclose(a, b, rtol=1e-12, atol=1e-14)
            drop = hw_rows[same] + off
            lbg[drop], ubg[drop] = -np.inf, np.inf
        return lbg, ubg
