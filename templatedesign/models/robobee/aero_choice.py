"""The aerodynamic models of the wing by name: ``model.aero`` and ``flapping_wing(aero=...)``.

:data:`AERO_MODELS` is the one list of the names: the wing builder, the config check and the docs
use it. ``"sinusoidal"`` (the default, the paper's :class:`~.aero.SinusoidalCoefficients`),
``"dickinson1999"`` (:class:`~.aero.Dickinson1999Coefficients`) and ``"blade-element"``
(:class:`~.blade_element.BladeElement`, its terms set by the ``aero_*`` model keys).
"""

from __future__ import annotations

from collections.abc import Callable

from ...errors import ModelError
from .aero import DEFAULT_AERO, AeroModel, Dickinson1999Coefficients
from .blade_element import BLADE_ELEMENT_KEYS, BladeElement

__all__ = ["AERO_MODELS", "AERO_KEYS", "aero_model"]

#: The model keys that set an aerodynamic model's options (the blade-element model's).
AERO_KEYS: tuple[str, ...] = tuple(BLADE_ELEMENT_KEYS)

#: The aerodynamic models by name (``model.aero``): name -> factory taking the model keys
#: ``aero_*`` (only the blade-element model has any). The first is the default.
AERO_MODELS: dict[str, Callable[..., AeroModel]] = {
    "sinusoidal": lambda: DEFAULT_AERO,
    "dickinson1999": lambda: Dickinson1999Coefficients(),
    "blade-element": BladeElement.from_keys,
}


def aero_model(aero: str | AeroModel | None = None, **keys: float) -> AeroModel:
    """The aerodynamic model of a name in :data:`AERO_MODELS` (or a model, returned as is).

    Parameters
    ----------
    aero : str or AeroModel, optional
        ``"sinusoidal"`` (default), ``"dickinson1999"``, ``"blade-element"``, or a model.
    **keys : float
        The blade-element model's switches and settings (``aero_strips``, ``aero_rotational``,
        ``aero_added_mass``, ``aero_rotational_damping``, ``aero_moving_cop``, ``aero_x0``;
        :meth:`~templatedesign.models.robobee.blade_element.BladeElement.from_keys`).

    Raises
    ------
    ModelError
        An unknown name, or keys the model does not take.
    """
    if isinstance(aero, AeroModel):
        if keys:
            raise ModelError(
                f"model keys {sorted(keys)} set with an AeroModel instance",
                where=f"model.{sorted(keys)[0]}",
                fix="give the settings to the model's constructor, or name the model",
            )
        return aero
    name = "sinusoidal" if aero is None else aero
    if name not in AERO_MODELS:
        raise ModelError(
            f"unknown aerodynamic model {name!r}",
            where="model.aero",
            fix=f"use one of {list(AERO_MODELS)}",
        )
    if keys and name != "blade-element":
        raise ModelError(
            f"model keys {sorted(keys)} belong to the blade-element model, not {name!r}",
            where=f"model.{sorted(keys)[0]}",
            fix='set model.aero = "blade-element" or drop them',
        )
    return AERO_MODELS[name](**keys)
