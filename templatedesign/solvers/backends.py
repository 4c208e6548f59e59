"""The registry of solver backends, and the Hessian choices: the one list of each.

``solver.backend`` (settings, config schema, ``--backend``) takes its choices from
:data:`BACKEND_NAMES`, ``solver.hessian`` (and ``--hessian``) from :data:`HESSIANS`. A new
backend implements :class:`~.run.Backend` and is added to :data:`BACKENDS`.
"""

from __future__ import annotations

from collections.abc import Callable

from .ipopt import IpoptBackend
from .run import Backend

__all__ = ["BACKENDS", "BACKEND_HELP", "BACKEND_NAMES", "HESSIANS", "make_backend"]


def _reduced() -> Backend:
    from .reduced import ReducedBackend  # SciPy's sparse and band solvers only when used

    return ReducedBackend()


#: Backend name -> factory (one backend per compiled problem: it keeps its own caches).
BACKENDS: dict[str, Callable[[], Backend]] = {
    "ipopt": IpoptBackend,
    "reduced": _reduced,
}

#: The backend names, in the order of :data:`BACKENDS` (the first is the default).
BACKEND_NAMES: tuple[str, ...] = tuple(BACKENDS)

#: One line per backend, for ``--help`` and docs.
BACKEND_HELP: dict[str, str] = {
    "ipopt": "IPOPT on the full NLP (default)",
    "reduced": "experimental: the reduced-space interior-point method (passive rows solved per "
    "design; falls back to IPOPT when it fails)",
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
