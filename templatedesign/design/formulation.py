"""Formulations: named sets of dotted config overrides (DESIGN §7, ``--formulation ours|paper``).

``ours`` is the default problem. ``paper`` is the authors' published formulation as far as the
paper and their public code define it. Its generic part, which any model shares, is here: every
coordinate of the template is perturbed (``solver.perturb = "all"``; the paper's Delta y of (21)
perturbs the whole state trajectory), where ``ours`` perturbs only the passive coordinates. A model
adds its own values (the wing: the paper's constraint data and its linear minimum-lift form) by
registering them with :func:`register_overrides`.

A config selects one with its top-level ``formulation`` key. The overrides are applied under the
config: a key the config (or ``--set``) gives explicitly keeps its value.
"""

from __future__ import annotations

import copy
import importlib
from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError
from .dotted import has_dotted, set_dotted

__all__ = [
    "FORMULATIONS",
    "GENERIC_OVERRIDES",
    "register_overrides",
    "formulation_overrides",
    "apply_formulation",
]

#: The formulations known to the command line.
FORMULATIONS = ("ours", "paper")

#: Overrides every model shares, per formulation.
GENERIC_OVERRIDES: dict[str, dict[str, Any]] = {
    "ours": {},
    "paper": {"solver.perturb": "all"},
}

#: formulation -> model key (a preset name) -> dotted overrides; filled by model modules.
_MODEL_OVERRIDES: dict[str, dict[str, dict[str, Any]]] = {}

#: Modules that register model-specific values when first needed.
_PROVIDERS = ("templatedesign.models.robobee.paper",)
_loaded = False


def register_overrides(formulation: str, model_key: str, overrides: Mapping[str, Any]) -> None:
    """Add a model's dotted overrides to a formulation.

    Parameters
    ----------
    formulation : str
        One of :data:`FORMULATIONS`.
    model_key : str
        The model they apply to (its preset name).
    overrides : mapping
        Dotted config keys and values, e.g. ``{"solver.lift": "linear"}``.
    """
    if formulation not in FORMULATIONS:
        raise ValueError(f"unknown formulation {formulation!r} (use {', '.join(FORMULATIONS)})")
    _MODEL_OVERRIDES.setdefault(formulation, {})[model_key] = dict(overrides)


def _load_providers() -> None:
    global _loaded
    if not _loaded:
        _loaded = True
        for name in _PROVIDERS:
            importlib.import_module(name)


def formulation_overrides(name: str, model_key: str | None) -> dict[str, Any]:
    """The dotted overrides of formulation ``name`` for a model (None: the generic part only).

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
    _load_providers()
    out = dict(GENERIC_OVERRIDES[name])
    if model_key is not None:
        out.update(_MODEL_OVERRIDES.get(name, {}).get(model_key, {}))
    return out


def apply_formulation(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The raw config with its formulation's overrides filled in where it sets nothing.

    The model key is the config's ``preset`` (default ``"sdab"``); a config with a
    ``model_factory`` gets the generic overrides only. A config without ``formulation`` is
    returned unchanged (as a copy).
    """
    out = copy.deepcopy(dict(raw))
    name = out.get("formulation")
    if name is None:
        return out
    if not isinstance(name, str):
        raise ConfigError(
            f"formulation = {name!r}: expected text", where="formulation",
            fix=f"use one of {', '.join(FORMULATIONS)}",
        )  # fmt: skip
    key = None if out.get("model_factory") else str(out.get("preset", "sdab"))
    for dotted, value in formulation_overrides(name, key).items():
        if not has_dotted(out, dotted):
            set_dotted(out, dotted, copy.deepcopy(value), where=f"formulation {name}")
    return out
