"""Formulations: named sets of dotted config overrides (DESIGN §7, ``--formulation ours|paper``).

``ours`` is the default problem. ``paper`` is the authors' published formulation as far as the
paper and their public code define it. Its generic part, which any model shares, is here: every
coordinate of the template is perturbed (``solver.perturb = "all"``; the paper's Delta y of (21)
perturbs the whole state trajectory), where ``ours`` perturbs only the passive coordinates. A
model's family adds its own values (the wing: the paper's constraint data and its linear
minimum-lift form) with :meth:`~templatedesign.model.ModelFamily.formulation`, for every model of
the family — a preset or a model built through ``model_factory`` alike.

A config selects one with its top-level ``formulation`` key. The overrides are applied under the
config once its model is built (:func:`templatedesign.config.build`): a key the config (or
``--set``) gives explicitly keeps its value.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from ..model.model import Model

__all__ = ["FORMULATIONS", "GENERIC_OVERRIDES", "formulation_overrides"]

#: The formulations known to the command line.
FORMULATIONS = ("ours", "paper")

#: Overrides every model shares, per formulation.
GENERIC_OVERRIDES: dict[str, dict[str, Any]] = {
    "ours": {},
    "paper": {"solver.perturb": "all"},
}


def formulation_overrides(name: str, model: Model | None = None) -> dict[str, Any]:
    """The dotted overrides of formulation ``name`` for a model.

    Parameters
    ----------
    name : str
        One of :data:`FORMULATIONS`.
    model : Model, optional
        The model solved: its family's part
        (:meth:`~templatedesign.model.ModelFamily.formulation`) is added over the generic part.
        ``None``: the generic part only.

    Returns
    -------
    dict
        Dotted config key -> value.

    Raises
    ------
    ConfigError
        For an unknown formulation.
    """
    if name not in FORMULATIONS:
        raise ConfigError(
            f"unknown formulation {name!r}",
            where="formulation",
            fix=f"use one of {', '.join(FORMULATIONS)}",
        )
    out = dict(GENERIC_OVERRIDES[name])
    if model is not None:
        out.update(model.family.formulation(name, model))
    return out
