"""Solving the design problem: IPOPT via CasADi.

:class:`DesignProblem` compiles the NLP once for a model and a :class:`~.problem.Structure` and
solves it for any :class:`DesignSpec` (template, weights, constraint data, bounds, runtime
constants) without rebuilding. :func:`optimize_design` is the one-call entry point.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from ..cycle.template import Template
from ..errors import ConfigError, InfeasibleDesignError
from ..model.model import Model
from ..verify.verification import verify_design
from .assemble import ResultAssembly
from .feasibility import check_linear_feasibility
from .problem import DesignNLP
from .results import (
    PHASE_TOLERANCE_DEG,
    VERIFY_TOLERANCE,
    DesignResult,
    DesignSpec,
    PreparedSolve,
    Verification,
    versions,
)
from .settings import Structure, Weights
from .spec_inputs import EXTRA_DATA, SpecInputs, check_data, known_data

__all__ = [
    "EXTRA_DATA",
    "check_data",
    "known_data",
    "DesignProblem",
    "DesignResult",
    "DesignSpec",
    "InfeasibleDesignError",
    "PreparedSolve",
    "Verification",
    "optimize_design",
    "verify_design",
    "versions",
    "VERIFY_TOLERANCE",
]


class DesignProblem(SpecInputs, ResultAssembly):
    """A compiled design problem, solved many times with different specifications.

    Parameters
    ----------
    model : Model
        The robot model.
    structure : Structure
        Structural options (knots, Hessian, formulations).
    """

    def __init__(self, model: Model, structure: Structure | None = None) -> None:
        t0 = time.perf_counter()
        self.model = model
        self.structure = structure or Structure()
        self.nlp = DesignNLP(model, self.structure)
        #: compiled NLPs by structure (a solve that bounds another output adds its rows)
        self._nlps: dict[Structure, DesignNLP] = {self.structure: self.nlp}
        self.build_time_s = time.perf_counter() - t0
        self._last: np.ndarray | None = None
        # multipliers of recent solutions (by identity of their x), for warm starts
        self._duals: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, DesignNLP]] = {}
        self._warm: dict[int, Any] = {}  # IPOPT warm-start solvers by NLP (built on demand)
        self._reduced: dict[int, Any] = {}  # reduced spaces by NLP (built on demand)

    # ------------------------------------------------------------------ inputs
    def solve(
        self,
        spec: DesignSpec,
        *,
        starts: int = 1,
        verify: bool = True,
        warm: bool = False,
        seed: int = 0,
        evaluate_initial: bool = True,
        verify_tolerance: float = VERIFY_TOLERANCE,
        phase_tolerance_deg: float = PHASE_TOLERANCE_DEG,
        on_start: Callable[[int, int], None] | None = None,
    ) -> DesignResult:
        """Solve for the optimal design of ``spec``.

        Parameters
        ----------
        spec : DesignSpec
            Template, weights, constraint data, bounds.
        starts : int
            Number of starts (the initial design, then random designs in the bounds).
        verify : bool
            Simulate the optimal actuator force and compare with the prediction.
        warm : bool
            Start from the previous solution of this problem (sweeps).
        seed : int
            Seed of the multi-start sampler.
        evaluate_initial : bool
            Also evaluate the reference design on the template (for tables).
        verify_tolerance : float
            Largest relative error of a verified design.
        phase_tolerance_deg : float
            Largest phase error of a coordinate's fundamental in a verified design [deg].
        on_start : callable, optional
            Called as ``on_start(done, total)`` after each start (progress of a multi-start).

        Returns
        -------
        DesignResult

        Raises
        ------
        InfeasibleDesignError
            If the linear constraints and bounds admit no design.
        """
        if starts < 1:
            raise ConfigError(f"starts = {starts}: need at least 1", where="--starts")
        prep = self.prepare(spec)
        spec, data, th = prep.spec, prep.data, prep.theta
        nlp = self.nlp = prep.nlp
        lo, hi = self._bounds(spec, data)
        bad = [self.model.param_names[j] for j in np.flatnonzero(lo > hi)]
        if bad:
            raise ConfigError(
                f"lower bound above upper bound for {bad}",
                where="bounds",
                fix="correct the bounds (the frequency limits also bound the time scale)",
            )
        lbx, ubx = nlp.bounds(lo, hi)
        p0 = np.clip(self._initial(spec), lo, hi)
        rng = np.random.default_rng(seed)
        x_starts = []
        if warm and self._last is not None:
            x_starts.append(lambda: self._last)
        x_starts.append(lambda: self._start(p0, th))
        for _ in range(starts - 1):
            p_random = self._random_design(rng, lo, hi)
            x_starts.append(lambda p_random=p_random: self._start(p_random, th))
        runs = []
        t0 = time.perf_counter()
        for start in x_starts:  # built when needed: a warm solve that succeeds needs no other
            runs.append(self._run(start(), th, lbx, ubx, prep.lbg, prep.ubg))
            if on_start is not None:
                on_start(len(runs), len(x_starts))
            if warm and runs[-1]["success"] and starts == 1:
                break
        wall = time.perf_counter() - t0
        ok_runs = [r for r in runs if r["success"]]
        if not ok_runs:
            # Only now, so that a successful solve never pays for it: if the linear constraints
            # and bounds admit no design at all, say which ones conflict.
            check_linear_feasibility(nlp, th, lo, hi)
        best = min(ok_runs or runs, key=lambda r: r["objective"])
        if best["success"]:
            self._last = best["x"]
        result = self._result(prep, best, runs, wall, lbx, ubx, evaluate_initial)
        if verify:
            result = replace(
                result,
                verification=verify_design(
                    self.model,
                    result,
                    tolerance=verify_tolerance,
                    phase_tolerance_deg=phase_tolerance_deg,
                ),
            )
            if not result.verification.ok:
                warnings.warn(
                    "VERIFICATION FAILED: " + result.verification.message,
                    RuntimeWarning,
                    stacklevel=2,
                )
        if not result.success:
            warnings.warn(result.message, RuntimeWarning, stacklevel=2)
        return result

    def default_start(self, spec: DesignSpec) -> dict[str, Any]:
        """The cold start a solve of ``spec`` uses: what IPOPT is called with.

        Parameters
        ----------
        spec : DesignSpec
            The specification of a solve.

        Returns
        -------
        dict
            ``nlp`` (the NLP the spec selects), ``x0``, ``theta``, ``lbx``, ``ubx``, ``lbg``,
            ``ubg``.
        """
        prep = self.prepare(spec)
        self.nlp = prep.nlp
        lo, hi = self._bounds(prep.spec, prep.data)
        lbx, ubx = prep.nlp.bounds(lo, hi)
        x0 = self._start(np.clip(self._initial(prep.spec), lo, hi), prep.theta)
        return {
            "nlp": prep.nlp,
            "x0": x0,
            "theta": prep.theta,
            "lbx": lbx,
            "ubx": ubx,
            "lbg": prep.lbg,
            "ubg": prep.ubg,
        }

    def _random_design(self, rng, lo, hi) -> np.ndarray:
        lo_f = np.where(np.isfinite(lo), lo, -1e3)
        hi_f = np.where(np.isfinite(hi), hi, 1e3)
        pos = lo_f > 0
        out = rng.uniform(lo_f, hi_f)
        out[pos] = np.exp(rng.uniform(np.log(lo_f[pos]), np.log(hi_f[pos])))
        return out

    def _start(self, p: np.ndarray, th: np.ndarray) -> np.ndarray:
        x = self.nlp.x_from(p)
        if self.nlp.n_s:
            U = np.array(self.nlp.evaluate(x, th)[2])
            x[-self.nlp.n_s :] = np.abs(U / self.nlp.u_ref[:, None]).max(axis=1) * 1.01
        return x

    def _run(self, x0, th, lbx, ubx, lbg, ubg) -> dict[str, Any]:
        """One start on the structure's backend (a failed reduced solve falls back to IPOPT)."""
        if self.structure.backend != "reduced":
            return {**self._ipopt(x0, th, lbx, ubx, lbg, ubg), "backend": "ipopt"}
        from ..solvers.reduced import ReducedSpace, solve_reduced

        nlp = self.nlp
        if id(nlp) not in self._reduced:
            self._reduced[id(nlp)] = (nlp, ReducedSpace(nlp))
        space = self._reduced[id(nlp)][1]
        duals = self._duals.get(id(x0))
        warm = duals is not None and duals[0] is x0 and duals[3] is nlp
        run = solve_reduced(
            nlp,
            x0,
            th,
            lbx,
            ubx,
            lbg,
            ubg,
            space=space,
            lam_g0=duals[1] if warm else None,
            lam_x0=duals[2] if warm else None,
        )
        if not run["success"] and warm:  # a warm start that fails: the cold one from x0
            run = solve_reduced(nlp, x0, th, lbx, ubx, lbg, ubg, space=space)
        if run["success"]:
            self._remember_duals(run["x"], run["lam_g"], run["lam_x"])
            return {**run, "backend": "reduced"}
        fallback = self._ipopt(x0, th, lbx, ubx, lbg, ubg)
        return {
            **fallback,
            "time_s": fallback["time_s"] + run["time_s"],
            "backend": "ipopt (after the reduced solve ended with " + run["status"] + ")",
        }

    def _remember_duals(self, x, lam_g, lam_x) -> None:
        if len(self._duals) >= 8:
            self._duals.pop(next(iter(self._duals)))
        self._duals[id(x)] = (x, lam_g, lam_x, self.nlp)

    def _ipopt(self, x0, th, lbx, ubx, lbg, ubg, relax_design: bool = False) -> dict[str, Any]:
        nlp = self.nlp
        if relax_design:  # evaluate a fixed design: keep only the dynamics and the perturbation
            keep = np.array([n in ("underactuation", "peak_force", "dy_step") for n in nlp.g_names])
            lbg = np.where(keep, lbg, -np.inf)
            ubg = np.where(keep, ubg, np.inf)
        duals = None if relax_design else self._duals.get(id(x0))
        solver = nlp.solver
        args = {"x0": x0, "p": th, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if duals is not None and duals[0] is x0 and duals[3] is nlp:  # start from its multipliers
            solver = self._warm_solver()
            args.update(lam_g0=duals[1], lam_x0=duals[2])
        t0 = time.perf_counter()
        sol = solver(**args)
        dt = time.perf_counter() - t0
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
        x = np.array(sol["x"]).ravel()
        lam_g = np.array(sol["lam_g"]).ravel()
        lam_x = np.array(sol["lam_x"]).ravel()
        if success and not relax_design:
            self._remember_duals(x, lam_g, lam_x)
        return {
            "x": x,
            "lam_g": lam_g,
            "lam_x": lam_x,
            "objective": float(sol["f"]),
            "status": status,
            "success": success,
            "iterations": int(stats.get("iter_count", -1)),
            "time_s": dt,
        }

    def _warm_solver(self):
        """IPOPT with ``warm_start_init_point``, sharing the derivative functions of the cold one."""
        nlp = self.nlp
        if id(nlp) not in self._warm:
            import casadi as ca

            opts = dict(nlp.solver_options)  # includes the derivative functions (grad, jac, hess)
            opts["ipopt.warm_start_init_point"] = "yes"
            # Start close to the previous solution's central path: a small barrier parameter and
            # small pushes off the bounds (6 iterations instead of 7-8 for a neighbouring design,
            # the same objective to 1e-10; a failed warm solve falls back to the cold start).
            opts.setdefault("ipopt.mu_init", 1e-4)
            opts.setdefault("ipopt.warm_start_bound_push", 1e-5)
            opts.setdefault("ipopt.warm_start_mult_bound_push", 1e-5)
            self._warm[id(nlp)] = ca.nlpsol("design_warm", "ipopt", nlp.nlp_sx, opts)
        return self._warm[id(nlp)]

    # ------------------------------------------------------------------ result


def optimize_design(
    model: Model,
    template: Template,
    *,
    structure: Structure | None = None,
    weights: Weights | None = None,
    data: Mapping[str, float] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    fixed: Mapping[str, float] | None = None,
    constants: Mapping[str, float] | None = None,
    starts: int = 1,
    verify: bool = True,
) -> DesignResult:
    """Find the design that realises ``template`` with the least actuator effort.

    Parameters
    ----------
    model : Model
        Robot model.
    template : Template
        Target cycle.
    structure : Structure, optional
        Knots, Hessian, formulations (defaults: 80 knots of the template, exact Hessian).
    weights : Weights, optional
        Objective weights.
    data : mapping, optional
        Constraint data (see :class:`DesignSpec`).
    bounds, fixed : mapping, optional
        Parameter bounds [unit] and fixed values.
    constants : mapping, optional
        Runtime constants (e.g. ``k_phi``).
    starts : int
        Multi-start count.
    verify : bool
        Verify by simulation.

    Returns
    -------
    DesignResult
    """
    structure = structure or Structure(knots=template.knots)
    spec = DesignSpec(
        template=template,
        weights=weights or Weights(),
        data=dict(data or {}),
        bounds=dict(bounds or {}),
        fixed=dict(fixed or {}),
        constants=dict(constants or {}),
    )
    return DesignProblem(model, structure).solve(spec, starts=starts, verify=verify)
