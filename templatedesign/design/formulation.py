"""Formulations: named sets of dotted config overrides (DESIGN §8, ``--formulation ours|authors``).

``ours`` is the default problem. ``authors`` (alias ``paper``) is the formulation of the authors'
public code, point by point (docs/reproduce.md lists each item and measures its effect by a run
that reverts it alone). Its generic part, which any model shares, is here
(:data:`GENERIC_OVERRIDES`): the whole state perturbed at N + 1 non-periodic knots, the relaxed
passive rows, the objective in the model's units with their weights and signed log-sum-exp peak,
the pull of the time scale towards 0, IPOPT's settings and the prefitted template. A model's
family adds its own values (the wing: its constraint data, bounds, centre of pressure, frozen
moment arms and linear minimum-lift form) with
:meth:`~templatedesign.model.ModelFamily.formulation`, for every model of the family — a preset
or a model built through ``model_factory`` alike.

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
    # the authors' code (avikde/robobee3d, flapopt/: run_w2d.jl's POPTS and opt1, OptParams.jl,
    # w2d_model.jl); docs/reproduce.md measures each item's effect by a run that changes it alone
    "authors": {
        # (1) the whole state (positions and velocities) perturbed independently, N + 1 knots,
        # not periodic, central differences of the velocities
        "solver.perturb": "state",
        # (2) |Delta_{k+1} - Delta_k| <= 0.05 on every component, |Delta| <= 1e3
        "solver.dy_step_max": 0.05,
        "solver.dy_max": 1e3,
        # (3) the passive rows within +-1 (eps_unact = 1.0, their units: mN mm)
        "solver.underactuation_tol": 1.0,
        # (4) the objective in the model's units: 1/2 1e-2 mean ramp(power) [mW] (their ramp,
        # eps 0.1 on 1e-2 P: 10 mW on P), 1e4/N ||Delta||^2, 1/2 3e4 delta^2 towards 0
        "solver.objective": "raw",
        "weights.power": 0.005,
        "solver.power_smoothing": 10.0,
        "weights.force": 0.0,
        "weights.rms": 0.0,
        "weights.dy": 1e4,
        # (5) peak force: 0.75 LSE(u) of the signed force [mN] (beta = 1 / mN)
        "solver.peak": "logsumexp-signed",
        "solver.lse_sharpness": 1.0,
        "weights.peak": 0.75,
        # (10) IPOPT with the limited-memory Hessian, tol 1e-3, its default iteration limit and
        # barrier strategy
        "solver.hessian": "limited-memory",
        "solver.ipopt.tol": 1e-3,
        "solver.ipopt.max_iter": 3000,
        "solver.ipopt.mu_strategy": "monotone",
        # (11) the template first fitted to the start design (opt1 with the design fixed)
        "template.prefit": True,
    },
}


def _time_scale_pull(model: Model) -> dict[str, Any]:
    """(4) the authors' pull 1/2 3e4 delta^2 of the time scale towards 0 (``pdesQ``)."""
    if model.time_scale is None:
        return {}
    return {
        f"weights.pull.{model.time_scale}.target": 0.0,
        f"weights.pull.{model.time_scale}.weight": 1.5e4,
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
    if model is not None and name == "authors":
        out.update(_time_scale_pull(model))
        if not model.passive_indices:
            # their code leaves the perturbation out of the actuator force of a fully actuated
            # model (OptParams.jl, HdepDy = false): nothing to perturb
            out["solver.perturb"] = "passive"
    if model is not None:
        out.update(model.family.formulation(name, model))
    return out
