"""Wing geometry and drive of the vehicles, for the lift and power estimates."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SDAB_SPAR_DISTANCES_MM", "WingPreset", "WING_PRESETS"]

#: Perpendicular distances [mm] of the two membrane points from the spar used for the SDAB wing.
SDAB_SPAR_DISTANCES_MM = (5.345, 4.047)


@dataclass(frozen=True)
class WingPreset:
    """Wing geometry and drive of a vehicle, for the lift and power estimates.

    Attributes
    ----------
    name : str
        Preset name.
    wing_area_mm2, wing_length_mm : float
        Wing area A_w [mm^2] and length L_w [mm].
    tau1, tau2 : float
        Transmission coefficients [rad/mm], [rad/mm^3].
    actuator_force_amplitude_mN : float or None
        Actuator force amplitude [mN]; None if unknown (no power estimate).
    spar_distances_mm : tuple of float or None
        Distances of the tracked membrane points from the spar [mm], if known.
    source : str
        Where the numbers come from.
    """

    name: str
    wing_area_mm2: float
    wing_length_mm: float
    tau1: float
    tau2: float
    actuator_force_amplitude_mN: float | None
    spar_distances_mm: tuple[float, ...] | None
    source: str

    @property
    def mean_chord_mm(self) -> float:
        """Mean chord A_w / L_w [mm]."""
        return self.wing_area_mm2 / self.wing_length_mm


WING_PRESETS: dict[str, WingPreset] = {
    "sdab": WingPreset(
        "sdab", 54.4, 54.4 / 3.2, 2.6666, 0.0, 75.0, SDAB_SPAR_DISTANCES_MM,
        "SDAB (paper Table I, DESIGN.md 3): A_w = 54.4 mm^2, cbar = 3.2 mm, "
        "L_w = A_w/cbar = 17 mm; linear transmission tau1 = 2.666 rad/mm; "
        "actuator force amplitude about 75 mN",
    ),
    "sdab-nonlinear": WingPreset(
        "sdab-nonlinear", 54.4, 54.4 / 3.2, 1.8, 3.6, 75.0, SDAB_SPAR_DISTANCES_MM,
        "modified SDAB (paper Table I, 'Modified'): SDAB wing, nonlinear transmission "
        "tau1 = 1.8 rad/mm, tau2 = 3.6 rad/mm^3; actuator force amplitude about 75 mN (as SDAB)",
    ),
    "bigbee": WingPreset(
        "bigbee", 179.0, 25.5, 3.28, 0.0, 250.0, None,
        "BigBee (paper Table I): L_w = 25.5 mm, A_w = 179 mm^2, tau1 = 3.28 rad/mm; the paper "
        "gives no actuator force amplitude: 250 mN is the assumption of the project's BigBee "
        "model (docs/models.md); no membrane-point distances are known",
    ),
}  # fmt: skip
