"""Formulations: named sets of dotted config overrides (DESIGN §8, ``--formulation ours|authors``).

``ours`` is the default problem. ``authors`` (alias ``paper``) is the formulation of the authors'
public code, point by point (docs/reproduce.md lists each difference and its effect). Its generic part, which any model shares, is here: every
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

__all__ = [
    "ALIASES",
    "FORMULATIONS",
    "FORMULATION_CHOICES",
    "GENERIC_OVERRIDES",
    "canonical_formulation",
    "formulation_overrides",
]

#: The formulations (canonical names).
FORMULATIONS = ("ours", "authors")

#: Other spellings -> canonical name (``paper`` was the name of ``authors`` before it followed
#: the authors' code point by point).
ALIASES: dict[str, str] = {"paper": "authors"}

#: Every name a config or the command line accepts.
FORMULATION_CHOICES = (*FORMULATIONS, *ALIASES)

#: Overrides every model shares, per formulation.
GENERIC_OVERRIDES: dict[str, dict[str, Any]] = {
    "ours": {},
    "authors": {"solver.perturb": "all"},
}


def canonical_formulation(name: str) -> str:
    """The canonical name of formulation ``name`` (``paper`` -> ``authors``).

    Raises
    ------
    ConfigError
        For an unknown formulation.
    """
    name = ALIASES.get(name, name)
    if name not in FORMULATIONS:
        raise ConfigError(
            f"unknown formulation {name!r}",
            where="formulation",
            fix=f"use one of {', '.join(FORMULATION_CHOICES)}",
        )
    return name


def formulation_overrides(name: str, model: Model | None = None) -> dict[str, Any]:
    """The dotted overrides of formulation ``name`` for a model.

    Parameters
    ----------
    name : str
        One of :data:`FORMULATION_CHOICES`.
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
    name = canonical_formulation(name)
    out = dict(GENERIC_OVERRIDES[name])
    if model is not None:
        out.update(model.family.formulation(name, model))
    return out
