"""IPOPT through CasADi: the one place an IPOPT solver is built and run.

:func:`ipopt_solver` builds ``casadi.nlpsol(..., "ipopt", ...)`` (cold, or with IPOPT's
warm-start settings), :func:`ipopt_run` calls one and returns a :class:`~.run.SolverRun`, and
:class:`IpoptBackend` is the ``"ipopt"`` backend of the design NLP.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from .run import SolverRun, WarmStart, converged

__all__ = ["IpoptBackend", "WARM_OPTIONS", "ipopt_run", "ipopt_solver"]

#: IPOPT settings of a warm start from a neighbouring solution and its multipliers: start close to
#: its central path, with a small barrier parameter and small pushes off the bounds (6 iterations
#: instead of 7-8 for a neighbouring design, the same objective to 1e-10; a failed warm solve
#: falls back to the cold start).
WARM_OPTIONS: dict[str, Any] = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-4,
    "ipopt.warm_start_bound_push": 1e-5,
    "ipopt.warm_start_mult_bound_push": 1e-5,
}


def ipopt_solver(
    name: str,
    nlp: Mapping[str, Any],
    options: Mapping[str, Any],
    *,
    warm: Mapping[str, Any] | None = None,
    warm_overrides: bool = False,
) -> ca.Function:
    """An IPOPT solver of ``nlp`` (``casadi.nlpsol``).

    Parameters
    ----------
    name : str
        Name of the CasADi function.
    nlp : mapping
        ``x``, ``p``, ``f``, ``g`` expressions.
    options : mapping
        CasADi/IPOPT options (``ipopt.*`` and, e.g., the derivative functions to use).
    warm : mapping, optional
        Warm-start settings (e.g. :data:`WARM_OPTIONS`), added where ``options`` do not set
        them.
    warm_overrides : bool
        The warm-start settings replace those of ``options`` instead.

    Returns
    -------
    casadi.Function

    Notes
    -----
    IPOPT reads no options file (``option_file_name`` is empty unless ``options`` name one): a
    stray ``ipopt.opt`` in the working folder would otherwise change the solve silently.
    """
    opts = {"ipopt.option_file_name": "", **options}
    for k, v in (warm or {}).items():
        if warm_overrides or k == "ipopt.warm_start_init_point":
            opts[k] = v
        else:
            opts.setdefault(k, v)
    return ca.nlpsol(name, "ipopt", dict(nlp), opts)


def ipopt_run(solver: ca.Function, backend: str = "ipopt", **args: Any) -> SolverRun:
    """Call an IPOPT solver with ``args`` (``x0``, ``p``, bounds, optional multipliers).

    Parameters
    ----------
    solver : casadi.Function
        From :func:`ipopt_solver`.
    backend : str
        The run's backend label.
    **args
        The solver's inputs.

    Returns
    -------
    SolverRun
    """
    t0 = time.perf_counter()
    sol = solver(**args)
    dt = time.perf_counter() - t0
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    return SolverRun(
        x=np.array(sol["x"]).ravel(),
        lam_g=np.array(sol["lam_g"]).ravel(),
        lam_x=np.array(sol["lam_x"]).ravel(),
        objective=float(sol["f"]),
        status=status,
        success=converged(bool(stats.get("success", False)), status),
        iterations=int(stats.get("iter_count", -1)),
        time_s=dt,
        backend=backend,
    )


class IpoptBackend:
    """IPOPT on the full design NLP (``nlp.solver``; with a fitting warm start, the NLP's warm
    solver and the start's multipliers)."""

    name = "ipopt"

    def solve(self, problem, start: np.ndarray | WarmStart) -> SolverRun:
        """Solve ``problem`` (:class:`~.run.Prepared`) from ``start``."""
        nlp = problem.nlp
        args = {"p": problem.theta, "lbx": problem.lbx, "ubx": problem.ubx}
        args.update(lbg=problem.lbg, ubg=problem.ubg)
        solver = nlp.solver
        if isinstance(start, WarmStart):
            args["x0"] = start.x
            if start.fits(nlp.structure, nlp.n_x, len(nlp.g_names)):
                solver = nlp.warm_solver
                args.update(lam_g0=start.lam_g, lam_x0=start.lam_x)
        else:
            args["x0"] = start
        return ipopt_run(solver, **args)
