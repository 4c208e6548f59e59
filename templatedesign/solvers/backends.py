"""The registry of solver backends, and the Hessian choices: the one list of each.

``solver.backend`` (settings, config schema, ``--backend``) takes its choices from
:data:`BACKEND_NAMES`, ``solver.hessian`` (and ``--hessian``) from :data:`HESSIANS`. A new
backend implements :class:`~.run.Backend` and is added to :data:`BACKENDS`.

``"auto"`` (:class:`AutoBackend`) chooses per compiled problem (:func:`reduced_serves`): the
reduced-space path where it serves, IPOPT elsewhere. Multi-point and robust problems are one
joint NLP solved by IPOPT (``templatedesign.design.multipoint``) whatever the backend.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from .ipopt import IpoptBackend
from .run import Backend, SolverRun, WarmStart

__all__ = [
    "AutoBackend",
    "BACKENDS",
    "BACKEND_HELP",
    "BACKEND_NAMES",
    "HESSIANS",
    "make_backend",
    "reduced_serves",
]


def _reduced() -> Backend:
    from .reduced import ReducedBackend  # SciPy's sparse and band solvers only when used

    return ReducedBackend()


def reduced_serves(nlp: Any) -> str:
    """Why the reduced path does not serve a compiled design NLP (``""`` where it does).

    The reduced path (:mod:`.reduced`) solves the underactuation rows exactly for the passive
    coordinates' perturbation and uses exact second derivatives, so it needs
    ``perturb = "passive"``, ``hessian = "exact"``, ``underactuation_tol = 0`` and a model with
    passive coordinates. ``"auto"`` also leaves to IPOPT a problem with IPOPT options of its own
    (``solver.ipopt.*``: they tune IPOPT, which the reduced path would ignore) and a model with
    more than one passive coordinate (the three-link swimmer of ``examples/swimmer.toml``, two
    passive joints, has two local optima, 0.6249 and 0.6287: the reduced path reaches the lower,
    IPOPT the other; ``auto`` keeps IPOPT's).

    Parameters
    ----------
    nlp : DesignNLP
        The compiled NLP (``templatedesign.design.problem.DesignNLP``; read: ``structure``,
        ``model.passive_indices``).

    Returns
    -------
    str
        ``""``, or the reason (a short phrase naming the setting).
    """
    st = nlp.structure
    passive = tuple(nlp.model.passive_indices)
    if st.perturb != "passive":
        return f"perturb = {st.perturb!r}"
    if st.hessian != "exact":
        return f"hessian = {st.hessian!r}"
    if st.underactuation_tol:
        return f"underactuation_tol = {st.underactuation_tol:g}"
    if not passive:
        return "no passive coordinates"
    if len(passive) > 1:
        return f"{len(passive)} passive coordinates"
    if st.ipopt:
        return "solver.ipopt options given"
    return ""


class AutoBackend:
    """The reduced-space path where it serves (:func:`reduced_serves`), IPOPT elsewhere.

    A run says what ran (``backend`` ``"reduced"`` or ``"ipopt"``; ``fallback`` where the
    reduced path failed and IPOPT solved the start) and why (``details["backend_choice"]``:
    ``"reduced"`` or ``"ipopt: REASON"``).
    """

    name = "auto"

    def __init__(self) -> None:
        self._ipopt = IpoptBackend()
        self._reduced: Backend | None = None

    def choice(self, nlp: Any) -> str:
        """``"reduced"``, or ``"ipopt: REASON"`` (:func:`reduced_serves`) for ``nlp``."""
        why = reduced_serves(nlp)
        return f"ipopt: {why}" if why else "reduced"

    def reduced(self) -> Backend:
        """The reduced-space backend this one runs where it serves (built on first use; it
        keeps the reduced spaces of the problems solved)."""
        if self._reduced is None:
            self._reduced = _reduced()
        return self._reduced

    def solve(self, problem: Any, start: np.ndarray | WarmStart) -> SolverRun:
        """Solve ``problem`` (:class:`~.run.Prepared`) from ``start`` on the chosen path."""
        choice = self.choice(problem.nlp)
        if choice == "reduced":
            run = self.reduced().solve(problem, start)
        else:
            run = self._ipopt.solve(problem, start)
        return replace(run, details={**run.details, "backend_choice": choice})


#: Backend name -> factory (one backend per compiled problem: it keeps its own caches).
BACKENDS: dict[str, Callable[[], Backend]] = {
    "ipopt": IpoptBackend,
    "reduced": _reduced,
    "auto": AutoBackend,
}

#: The backend names, in the order of :data:`BACKENDS`.
BACKEND_NAMES: tuple[str, ...] = tuple(BACKENDS)

#: One line per backend, for ``--help`` and docs.
BACKEND_HELP: dict[str, str] = {
    "ipopt": "IPOPT on the full NLP",
    "reduced": "the reduced-space interior-point method (passive rows solved per design; "
    "needs perturb = passive, the exact Hessian, underactuation_tol = 0; falls back to IPOPT "
    "when it fails)",
    "auto": "the reduced path where it serves (single point, one passive coordinate, perturb = "
    "passive, exact Hessian, underactuation_tol = 0, no solver.ipopt options), IPOPT elsewhere "
    "(default)",
}

#: Choices of ``solver.hessian``: exact second derivatives, or IPOPT's L-BFGS approximation.
HESSIANS: tuple[str, ...] = ("exact", "limited-memory")


def make_backend(name: str) -> Backend:
    """A new backend called ``name`` (one of :data:`BACKEND_NAMES`).

    Raises
    ------
    KeyError
        If no backend has that name.
    """
    return BACKENDS[name]()
