"""IPOPT through CasADi: the one place an IPOPT solver is built and run.

:func:`ipopt_solver` builds ``casadi.nlpsol(..., "ipopt", ...)`` (cold, or with IPOPT's
warm-start settings), :func:`ipopt_run` calls one and returns a :class:`~.run.SolverRun`, and
:class:`IpoptBackend` is the ``"ipopt"`` backend of the design NLP. Within :func:`ipopt_log`,
the solvers built write IPOPT's own log to a file (``optimize --ipopt-output FILE``).
"""

from __future__ import annotations

import contextlib
import contextvars
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .run import SolverRun, WarmStart, converged

__all__ = [
    "IpoptBackend",
    "RETURN_STATUSES",
    "WARM_OPTIONS",
    "ipopt_log",
    "ipopt_run",
    "ipopt_solver",
]

#: IPOPT's return statuses (``solver.stats()["return_status"]``, as CasADi names them).
RETURN_STATUSES = (
    "Solve_Succeeded", "Solved_To_Acceptable_Level", "Infeasible_Problem_Detected",
    "Search_Direction_Becomes_Too_Small", "Diverging_Iterates", "User_Requested_Stop",
    "Feasible_Point_Found", "Maximum_Iterations_Exceeded", "Restoration_Failed",
    "Error_In_Step_Computation", "Maximum_CpuTime_Exceeded", "Maximum_WallTime_Exceeded",
    "Not_Enough_Degrees_Of_Freedom", "Invalid_Problem_Definition", "Invalid_Option",
    "Invalid_Number_Detected", "Unrecoverable_Exception", "NonIpopt_Exception_Thrown",
    "Insufficient_Memory", "Internal_Error",
)  # fmt: skip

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

#: The file IPOPT's log goes to, for the solvers built within :func:`ipopt_log` (else None).
_LOG_FILE: contextvars.ContextVar[str | None] = contextvars.ContextVar("ipopt_log", default=None)

#: IPOPT's print level in the log file: its default (the iteration table and the final
#: statistics), whatever ``print_level`` the terminal gets.
LOG_PRINT_LEVEL = 5


@contextlib.contextmanager
def ipopt_log(path: str | Path | None) -> Iterator[None]:
    """Send IPOPT's own log to ``path``, for the IPOPT solvers built within this block.

    Each solver built (:func:`ipopt_solver`) appends its solves' log (IPOPT's ``output_file``
    at ``file_print_level`` :data:`LOG_PRINT_LEVEL`, ``file_append = "yes"``, so that a warm
    solver built later does not truncate what the cold one wrote) for as long as it lives; the
    caller chooses (and checks) the file and empties it first. ``path`` None: no log.

    This is the one way to get IPOPT's log in a file: a config may not set ``output_file``
    (:data:`~templatedesign.solvers.ipopt_options.REFUSED_OPTIONS`).

    Parameters
    ----------
    path : str or Path or None
        The log file (its folder must exist).
    """
    token = _LOG_FILE.set(None if path is None else str(path))
    try:
        yield
    finally:
        _LOG_FILE.reset(token)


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
    stray ``ipopt.opt`` in the working folder would otherwise change the solve silently. It
    writes a log file only when built within :func:`ipopt_log`.
    """
    opts = {"ipopt.option_file_name": "", **options}
    log = _LOG_FILE.get()
    if log is not None:
        opts["ipopt.output_file"] = log
        opts["ipopt.file_print_level"] = LOG_PRINT_LEVEL
        opts["ipopt.file_append"] = "yes"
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
