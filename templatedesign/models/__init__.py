"""Ready-made models: the RoboBee flapping wing and a resonator."""

from .aero import AeroModel, SinusoidalCoefficients
from .flapping import MG_PER_MN, PRESETS, flapping_wing
from .resonator import resonator, resonator_optimum

__all__ = [
    "AeroModel",
    "MG_PER_MN",
    "PRESETS",
    "SinusoidalCoefficients",
    "flapping_wing",
    "resonator",
    "resonator_optimum",
]
