"""Warnings a design result carries: what it attains that is not what was asked.

A result that solved and verified can still miss what the user asked for: the simulated motion
falls short of a requested bound by more than the verification tolerance, or the solver held a
limit on something else than the predicted motion (the template, the paper's linear lift form)
so that the predicted cycle breaks it. Two spellings of one quantity given at once are said here
too, with the one that holds. Each warning is a :class:`ResultWarning` (a stable ``code`` and a
message); the result keeps them in :attr:`~templatedesign.design.results.DesignResult.warnings`,
its JSON document in ``warnings``, and the command line prints them on stderr.

Codes (docs/design.md, "Warnings"):

``output_short_of_bound``
    The simulated metric misses a requested bound by more than its verification tolerance.
``limit_on_template_only``
    The solve succeeded, yet the predicted (perturbed) cycle misses a requested bound by more than
    that tolerance: the solver's row for it was met on the template or in another form of it.
``spelling_conflict``
    One quantity given in two spellings, one of them by a preset's or a formulation's default;
    the message says which holds. (Both written in a config are refused when it is read.)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..model.family import MetricBound

__all__ = [
    "ResultWarning",
    "OUTPUT_SHORT_OF_BOUND",
    "LIMIT_ON_TEMPLATE_ONLY",
    "SPELLING_CONFLICT",
    "bound_warnings",
    "warnings_from_dicts",
]

OUTPUT_SHORT_OF_BOUND = "output_short_of_bound"
LIMIT_ON_TEMPLATE_ONLY = "limit_on_template_only"
SPELLING_CONFLICT = "spelling_conflict"


@dataclass(frozen=True)
class ResultWarning:
    """One warning of a result.

    Attributes
    ----------
    code : str
        A stable short identifier of the kind (``output_short_of_bound``, ...).
    message : str
        What is wrong, with the numbers, and which setting it concerns.
    """

    code: str
    message: str

    def to_dict(self) -> dict[str, str]:
        """``{"code", "message"}``, an entry of the JSON ``warnings`` list."""
        return {"code": self.code, "message": self.message}


def warnings_from_dicts(entries: Sequence[Mapping[str, Any]] | None) -> tuple[ResultWarning, ...]:
    """The warnings of a JSON ``warnings`` list (the inverse of :meth:`ResultWarning.to_dict`).

    Parameters
    ----------
    entries : sequence of mapping, optional
        ``[{"code", "message"}, ...]``.

    Returns
    -------
    tuple of ResultWarning
    """
    return tuple(ResultWarning(str(e["code"]), str(e["message"])) for e in entries or ())


def _tolerance(bound: MetricBound, verification, tolerance: float) -> float:
    """The absolute tolerance [unit] a bound is held to: the verification's relative tolerance
    times the bound (for a bound of 0, the verification's absolute tolerance of the metric)."""
    if verification is not None:
        tolerance = float(getattr(verification, "tolerance", tolerance))
        if bound.value == 0:
            tol = getattr(verification, "tolerances", {}).get(bound.key)
            if tol is not None:
                return float(tol)
    return tolerance * max(abs(bound.value), 1e-12)


def _asked(bound: MetricBound) -> str:
    side = "at least" if bound.kind == "min" else "at most"
    unit = f" {bound.unit}" if bound.unit else ""
    return f"{bound.label}: {bound.source} asks for {side} {bound.value:.4g}{unit}"


def bound_warnings(
    bounds: Sequence[MetricBound],
    metrics: Mapping[str, float],
    verification=None,
    *,
    success: bool,
    tolerance: float,
) -> tuple[ResultWarning, ...]:
    """Warnings for the requested bounds that the predicted or simulated cycle misses.

    Parameters
    ----------
    bounds : sequence of MetricBound
        The requested bounds (:meth:`~templatedesign.model.family.ModelFamily.metric_bounds`).
    metrics : mapping
        The predicted cycle's metrics (``DesignResult.metrics``).
    verification : Verification, optional
        The simulation of the design; its ``simulated_metrics`` are checked when it converged.
    success : bool
        The solve succeeded (only then is a missed bound on the prediction a warning: a failed
        solve says so itself).
    tolerance : float
        Relative tolerance where the verification gives none for a metric.

    Returns
    -------
    tuple of ResultWarning
        ``limit_on_template_only`` and ``output_short_of_bound`` entries, in the order of
        ``bounds``.
    """
    out: list[ResultWarning] = []
    if not success:
        return ()
    simulated = {}
    if verification is not None and getattr(verification, "converged", False):
        simulated = dict(getattr(verification, "simulated_metrics", {}) or {})
    for b in bounds:
        tol = _tolerance(b, verification, tolerance)
        unit = f" {b.unit}" if b.unit else ""
        pred = metrics.get(b.key)
        if pred is not None and b.shortfall(pred) > tol:
            out.append(
                ResultWarning(
                    LIMIT_ON_TEMPLATE_ONLY,
                    f"{_asked(b)} and the solver met its constraint, but the predicted cycle "
                    f"gives {pred:.4g}{unit} ({_share(b, pred, tol)}): the limit holds on the "
                    "template or in the solver's form of it, not on the perturbed motion",
                )
            )
        sim = simulated.get(b.key)
        if sim is not None and b.shortfall(sim) > tol:
            predicted = f"; predicted {pred:.4g}{unit}" if pred is not None else ""
            out.append(
                ResultWarning(
                    OUTPUT_SHORT_OF_BOUND,
                    f"{_asked(b)}; the simulation gives {sim:.4g}{unit} ({_share(b, sim, tol)})"
                    + predicted,
                )
            )
    return tuple(out)


def _share(bound: MetricBound, x: float, tol: float) -> str:
    """How far beyond the bound, against the tolerance it was held to."""
    unit = f" {bound.unit}" if bound.unit else ""
    if bound.value == 0:
        return f"{bound.shortfall(x):.4g}{unit} beyond it, tolerance {tol:.3g}{unit}"
    return (
        f"{bound.shortfall(x) / abs(bound.value):.1%} beyond it, more than the verification "
        f"tolerance of {tol / abs(bound.value):.1%}"
    )
