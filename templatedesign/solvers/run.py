"""What a solver backend is given and gives back: the values of the solver seam.

A backend (:class:`Backend`) solves a prepared problem (:class:`Prepared`: the compiled NLP, its
solver parameters and bounds) from a start, a decision vector or a :class:`WarmStart`, and returns
a :class:`SolverRun`. The registry of backends is :mod:`templatedesign.solvers.backends`.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

__all__ = [
    "ACCEPTABLE",
    "IPM_ITERATION_LIMIT",
    "IPM_LINE_SEARCH_FAILED",
    "IPM_SINGULAR_KKT",
    "IPM_UNDEFINED_START",
    "PASSIVE_SINGULAR",
    "PASSIVE_UNSOLVED",
    "Backend",
    "Prepared",
    "SOLVED",
    "SolverRun",
    "WarmStart",
    "converged",
]

#: The status of a solve that met its tolerance (IPOPT's name; the reduced path uses it too).
SOLVED = "Solve_Succeeded"
#: The status of a solve that met the looser acceptable tolerance only.
ACCEPTABLE = "Solved_To_Acceptable_Level"

# The reduced path's own outcomes (:mod:`.ipm`, :mod:`.reduced`); IPOPT's names are IPOPT's.
#: The interior point's iteration limit (``IPMOptions.max_iter``) was reached.
IPM_ITERATION_LIMIT = "IPM_Iteration_Limit"
#: No step length along the interior point's Newton direction was acceptable to the filter, even
#: with a stronger regularisation (there is no restoration phase to fall back on).
IPM_LINE_SEARCH_FAILED = "IPM_Line_Search_Failed"
#: No regularisation of the Hessian gave the interior point's Newton (KKT) matrix the right
#: inertia.
IPM_SINGULAR_KKT = "IPM_Singular_KKT"
#: The functions are undefined (``nlp.point`` refused) at the interior point's start.
IPM_UNDEFINED_START = "IPM_Undefined_At_Start"
#: At the start design the Jacobian of the passive rows in the perturbation is singular.
PASSIVE_SINGULAR = "Reduced_Passive_Jacobian_Singular"
#: At the start design Newton's method does not solve the passive rows for the perturbation.
PASSIVE_UNSOLVED = "Reduced_Passive_Rows_Unsolved"


def converged(success: bool, status: str) -> bool:
    """The success rule of every backend: the solver says so, or it stopped at the acceptable
    tolerance (which CasADi does not count as success).

    Parameters
    ----------
    success : bool
        The solver's own success flag.
    status : str
        Its return status.
    """
    return bool(success) or status == ACCEPTABLE


@dataclass(frozen=True)
class SolverRun:
    """One start of one backend: where it ended and how.

    Attributes
    ----------
    x : ndarray
        Decision vector at the end (scaled, full space).
    lam_g, lam_x : ndarray
        Multipliers of the rows and the variable bounds (CasADi's signs).
    objective : float
        Objective at ``x`` (NaN where the caller does not know it per part).
    status : str
        The backend's own return status (IPOPT's names for IPOPT, the reduced path's own names
        for its failures; ``Energy_Balance_Violated`` after the design layer's energy check).
    success : bool
        Converged (:func:`converged`).
    iterations : int
        Iterations of the start.
    time_s : float
        Solver time of the start [s].
    backend : str
        What solved it: ``"ipopt"`` or ``"reduced"`` (IPOPT also after a reduced solve that
        failed: :attr:`fallback` names that solve's status).
    return_status : str
        The solver's status where ``status`` was overruled afterwards (else ``""``).
    details : mapping
        Backend-specific counts (the reduced path's ``newton_iterations``, ``evaluations``,
        ``passive_start``) and, from ``"auto"``, ``backend_choice`` (why it chose the path).
    fallback : str
        Where IPOPT solved the start after the reduced path failed: the status of the reduced
        solve (else ``""``).
    """

    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    objective: float
    status: str
    success: bool
    iterations: int
    time_s: float
    backend: str = "ipopt"
    return_status: str = ""
    details: Mapping[str, Any] = field(default_factory=dict)
    fallback: str = ""

    def warm_start(self, structure: Hashable) -> WarmStart:
        """This run's end point and multipliers as a warm start of an NLP of ``structure``."""
        return WarmStart(self.x, self.lam_g, self.lam_x, structure)


@dataclass(frozen=True, eq=False)
class WarmStart:
    """A start with multipliers: a neighbouring solution of the same NLP structure.

    Attributes
    ----------
    x : ndarray
        Decision vector (scaled, full space).
    lam_g, lam_x : ndarray
        Its multipliers.
    structure : hashable
        The structure (``templatedesign.design.settings.Structure``) of the NLP it solved: its
        multipliers are used only by an NLP of an equal structure (compared by value); any
        other starts from ``x`` alone.
    """

    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    structure: Hashable

    def __post_init__(self) -> None:
        for name in ("x", "lam_g", "lam_x"):  # own copies: a value, whatever the caller does
            a = np.array(getattr(self, name), dtype=float).ravel()
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def fits(self, structure: Hashable, n_x: int, n_g: int) -> bool:
        """Its multipliers belong to an NLP of ``structure`` with ``n_x`` variables, ``n_g``
        rows."""
        return (
            self.structure == structure and self.x.size == n_x and self.lam_x.size == n_x
        ) and self.lam_g.size == n_g

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, WarmStart):
            return NotImplemented
        return (
            self.structure == other.structure
            and np.array_equal(self.x, other.x)
            and np.array_equal(self.lam_g, other.lam_g)
            and np.array_equal(self.lam_x, other.lam_x)
        )

    __hash__ = None  # type: ignore[assignment]


class Prepared(Protocol):
    """What a backend needs of a prepared solve
    (``templatedesign.design.results.PreparedSolve``)."""

    nlp: Any  #: the compiled design NLP (``templatedesign.design.problem.DesignNLP``)
    theta: np.ndarray  #: solver parameters
    lbx: np.ndarray  #: variable bounds (scaled)
    ubx: np.ndarray
    lbg: np.ndarray  #: row bounds
    ubg: np.ndarray


class Backend(Protocol):
    """A way of solving a prepared design NLP.

    ``name`` is its key in :data:`templatedesign.solvers.backends.BACKENDS`.
    """

    name: str

    def solve(self, problem: Prepared, start: np.ndarray | WarmStart) -> SolverRun:
        """Solve ``problem`` from ``start`` (a decision vector, or a warm start whose multipliers
        are used when it fits the problem's NLP)."""
