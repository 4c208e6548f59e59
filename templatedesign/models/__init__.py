"""Ready-made models: the RoboBee flapping wing and a resonator, each with its family.

:data:`FAMILIES` are the built-in model families; :data:`PRESET_FACTORIES` collects their named
models (:meth:`~templatedesign.model.ModelFamily.presets`), which a config's ``preset`` names.
"""

from collections.abc import Callable

from ..model.family import ModelFamily
from ..model.model import Model
from .resonator import ResonatorFamily, resonator, resonator_optimum
from .robobee.aero import AeroModel, Dickinson1999Coefficients, SinusoidalCoefficients
from .robobee.aero_choice import AERO_MODELS
from .robobee.blade_element import BladeElement
from .robobee.family import MG_PER_MN, FlappingWingFamily, flapping_wing
from .robobee.wing import PRESETS

#: The built-in model families.
FAMILIES: tuple[ModelFamily, ...] = (FlappingWingFamily(), ResonatorFamily())

#: Preset name -> model factory, from the families' presets (``sdab``, ``bigbee``, ``resonator``).
PRESET_FACTORIES: dict[str, Callable[..., Model]] = {
    name: factory for family in FAMILIES for name, factory in family.presets().items()
}

__all__ = [
    "AERO_MODELS",
    "AeroModel",
    "BladeElement",
    "Dickinson1999Coefficients",
    "FAMILIES",
    "FlappingWingFamily",
    "MG_PER_MN",
    "PRESETS",
    "PRESET_FACTORIES",
    "ResonatorFamily",
    "SinusoidalCoefficients",
    "flapping_wing",
    "resonator",
    "resonator_optimum",
]
