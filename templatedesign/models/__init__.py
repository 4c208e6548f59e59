"""Ready-made models: the RoboBee flapping wing and a resonator."""

from .resonator import resonator, resonator_optimum
from .robobee.aero import AeroModel, SinusoidalCoefficients
from .robobee.family import MG_PER_MN
from .robobee.wing import PRESETS, flapping_wing

__all__ = [
    "AeroModel",
    "MG_PER_MN",
    "PRESETS",
    "SinusoidalCoefficients",
    "flapping_wing",
    "resonator",
    "resonator_optimum",
]
