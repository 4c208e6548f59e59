"""Wing geometry and drive of the vehicles, for the lift and power estimates.

Read from the model's own presets (:data:`~templatedesign.models.robobee.variants.VARIANTS`, which
start from :data:`~templatedesign.models.robobee.wing.PRESETS`): one source of the numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..variants import VARIANTS, ModelVariant

__all__ = ["SDAB_SPAR_DISTANCES_MM", "SPAR_DISTANCE_RANGE_MM", "WingPreset", "WING_PRESETS"]

#: Perpendicular distances [mm] of the two membrane points from the spar used for the SDAB wing.
SDAB_SPAR_DISTANCES_MM = (5.345, 4.047)

#: Plausible distances [mm] of a membrane point from the spar on a RoboBee-scale wing (its span is
#: 10-30 mm): outside, the hinge angle read from the markers is meaningless (clipped or near 0).
SPAR_DISTANCE_RANGE_MM = (0.2, 50.0)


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

    @classmethod
    def from_variant(
        cls, variant: ModelVariant, spar_distances_mm: tuple[float, ...] | None, source: str
    ) -> WingPreset:
        """The wing of a model variant (its initial design and the preset's force amplitude).

        ``source`` is a format string; it may name the fields (``{wing_area_mm2:g}`` etc.).
        """
        p = variant.params()
        values = dict(
            wing_area_mm2=variant.wing_area_mm2,
            wing_length_mm=variant.wing_length_mm,
            tau1=float(p["tau1"]),
            tau2=float(p["tau2"]),
            actuator_force_amplitude_mN=variant.force_amplitude_mN,
        )
        text = source.format(mean_chord_mm=values["wing_area_mm2"] / values["wing_length_mm"],
                             **values)  # fmt: skip
        return cls(variant.name, **values, spar_distances_mm=spar_distances_mm, source=text)


WING_PRESETS: dict[str, WingPreset] = {
    "sdab": WingPreset.from_variant(
        VARIANTS["sdab"], SDAB_SPAR_DISTANCES_MM,
        "SDAB (paper Table I, DESIGN.md 3): A_w = {wing_area_mm2:g} mm^2, "
        "cbar = {mean_chord_mm:g} mm, L_w = A_w/cbar = {wing_length_mm:g} mm; linear transmission "
        "tau1 = {tau1:g} rad/mm; actuator force amplitude about {actuator_force_amplitude_mN:g} mN",
    ),
    "sdab-nonlinear": WingPreset.from_variant(
        VARIANTS["sdab-nonlinear"], SDAB_SPAR_DISTANCES_MM,
        "modified SDAB (paper Table I, 'Modified'): SDAB wing, nonlinear transmission "
        "tau1 = {tau1:g} rad/mm, tau2 = {tau2:g} rad/mm^3; actuator force amplitude about "
        "{actuator_force_amplitude_mN:g} mN (as SDAB)",
    ),
    "bigbee": WingPreset.from_variant(
        VARIANTS["bigbee"], None,
        "BigBee (paper Table I): L_w = {wing_length_mm:g} mm, A_w = {wing_area_mm2:g} mm^2, "
        "tau1 = {tau1:g} rad/mm; the paper gives no actuator force amplitude: "
        "{actuator_force_amplitude_mN:g} mN is the assumption of the project's BigBee model "
        "(docs/models.md); no membrane-point distances are known",
    ),
}  # fmt: skip
