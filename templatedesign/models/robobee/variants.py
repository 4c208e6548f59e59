"""The vehicles of the paper's Table I as changes of the flapping-wing presets.

One source of the numbers: a variant is a preset of
:data:`~templatedesign.models.robobee.wing.PRESETS` with some design values replaced (the modified SDAB's nonlinear transmission, the high-AR wing).
The measured-data figures (5, 6) draw each data file against one of them, and the wing presets of
the kinematics estimate (:data:`~templatedesign.models.robobee.kinematics.WING_PRESETS`) are
read from them.

The high-AR wing keeps the SDAB area with L_w = 18.4 mm (Table I); its mass and hinge are the SDAB
preset's (the thicker spar is not modelled).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .wing import PRESETS

__all__ = ["ModelVariant", "VARIANTS"]


@dataclass(frozen=True)
class ModelVariant:
    """A flapping-wing preset with changed design values.

    Attributes
    ----------
    name, preset : str
        Variant name; flapping-wing preset it starts from.
    overrides : dict
        Design values replaced (``tau1``, ``tau2``, ``cbar2``, ``Aw``).
    description : str
        What it stands for.
    """

    name: str
    preset: str
    overrides: dict[str, float] = field(default_factory=dict)
    description: str = ""

    @property
    def wing_area_mm2(self) -> float:
        """A_w [mm^2]."""
        return float(self.params()["Aw"])

    @property
    def wing_length_mm(self) -> float:
        """L_w = A_w / cbar [mm]."""
        p = self.params()
        return float(p["Aw"] / p["cbar2"] ** 0.5)

    @property
    def force_amplitude_mN(self) -> float:
        """The preset's actuator force amplitude [mN]."""
        return float(PRESETS[self.preset]["force_amplitude"])

    def params(self) -> dict[str, float]:
        """Initial design of the preset with the overrides."""
        return {**PRESETS[self.preset]["initial"], **self.overrides}


#: The modified SDAB's transmission (Table I, "Modified").
_NONLINEAR = {"tau1": 1.8, "tau2": 3.6}
#: The high-AR wing (Table I): the SDAB area, L_w = 18.4 mm.
_HIGH_AR = {"Aw": 54.4, "cbar2": (54.4 / 18.4) ** 2}

VARIANTS: dict[str, ModelVariant] = {
    "sdab": ModelVariant("sdab", "sdab", {}, "SDAB preset: SDAB wing, linear transmission"),
    "sdab-nonlinear": ModelVariant(
        "sdab-nonlinear", "sdab", dict(_NONLINEAR),
        "modified SDAB (Table I): SDAB wing, tau1 = 1.8 rad/mm, tau2 = 3.6 rad/mm^3",
    ),
    "sdab-highar": ModelVariant(
        "sdab-highar", "sdab", dict(_HIGH_AR),
        "SDAB, high-AR wing (Table I: A_w = 54.4 mm^2, L_w = 18.4 mm; mass, hinge as SDAB)",
    ),
    "sdab-nonlinear-highar": ModelVariant(
        "sdab-nonlinear-highar", "sdab", {**_NONLINEAR, **_HIGH_AR},
        "modified SDAB, high-AR wing (Table I; mass, hinge as SDAB)",
    ),
    "bigbee": ModelVariant("bigbee", "bigbee", {}, "BigBee preset: original wing (Table I)"),
}  # fmt: skip
