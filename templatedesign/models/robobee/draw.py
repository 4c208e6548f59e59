"""The flapping wing's own drawing: the chord section seen from the wing tip.

At the spanwise centre of pressure y_cp = r1 L_w (the radius of the model's blade element; with a
planform other than the lumped one, (r^3^3 / r^2^2) L_w), the
spar moves along the stroke arc s = y_cp phi [mm] and the chord of length cbar hangs below it,
pitched by the hinge angle psi: with the geometry of :mod:`templatedesign.models.robobee.wing` (a
point at chordwise distance d is at R_z(phi) (-d sin psi, y, -d cos psi)), seen from the tip
towards the root the leading edge (the spar) is at (s, 0) and the trailing edge at
(s + cbar sin psi, -cbar cos psi). The drawing reads the design and the stored trajectory only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...present.animate import GeometryArtist
from .planform import model_planform

__all__ = ["WingSection"]

#: Faint chords drawn over the whole cycle behind the moving one.
GHOSTS = 16


class WingSection(GeometryArtist):
    """The wing's chord at the blade-element radius, leading edge marked, over one cycle.

    Parameters
    ----------
    model : Model
        A flapping-wing model (coordinates ``phi``, ``psi``; parameters ``cbar2``, ``Aw``;
        constant ``r1``).
    params : mapping
        The design [unit].
    trajectory : mapping
        One cycle of a result (``q`` [rad]).

    Raises
    ------
    KeyError
        If the model lacks a coordinate, parameter or constant the drawing needs.
    """

    xlabel = "stroke arc at the centre of pressure [mm]"
    ylabel = "height [mm]"

    def __init__(self, model, params: Mapping[str, float], trajectory: Mapping[str, Any]) -> None:
        super().__init__(model, params, trajectory)
        names = list(model.coordinate_names)
        phi = self.q[:, names.index("phi")] if "phi" in names else _missing("phi")
        psi = self.q[:, names.index("psi")] if "psi" in names else _missing("psi")
        self.chord_mm = math.sqrt(float(params["cbar2"]))
        span = float(params["Aw"]) / self.chord_mm
        self.radius_mm = _span_cp(model, params) * span
        s = self.radius_mm * phi
        self.le = np.column_stack([s, np.zeros_like(s)])
        self.te = np.column_stack([s + self.chord_mm * np.sin(psi), -self.chord_mm * np.cos(psi)])
        self._chord = self._edge = None

    def extent(self) -> tuple[float, float, float, float]:
        xs = np.concatenate([self.le[:, 0], self.te[:, 0]])
        ys = np.concatenate([self.le[:, 1], self.te[:, 1]])
        pad = 0.15 * self.chord_mm
        return xs.min() - pad, xs.max() + pad, ys.min() - pad, max(ys.max(), 0.0) + 2 * pad

    def draw(self, ax) -> list:
        ax.axhline(0.0, color="0.8", lw=0.8, zorder=0)  # the stroke arc, unrolled
        for k in np.linspace(0, self.knots, GHOSTS, endpoint=False).astype(int):
            ax.plot(*zip(self.le[k], self.te[k], strict=True), color="0.82", lw=0.8, zorder=1)
        (self._chord,) = ax.plot(*zip(self.le[0], self.te[0], strict=True), color="C0", lw=2.5)
        (self._edge,) = ax.plot(
            [self.le[0, 0]], [self.le[0, 1]], "o", color="C3", ms=6, label="leading edge"
        )
        return [self._chord, self._edge]

    def update(self, k: int) -> list:
        k %= self.knots
        self._chord.set_data([self.le[k, 0], self.te[k, 0]], [self.le[k, 1], self.te[k, 1]])
        self._edge.set_data([self.le[k, 0]], [self.le[k, 1]])
        return [self._chord, self._edge]


def _span_cp(model, params: Mapping[str, float]) -> float:
    """Spanwise centre of pressure / L_w: the constant r1 of the lumped wing, else the
    planform's r^3^3 / r^2^2 at the design's ``rhat1``."""
    return float(model_planform(model, params).span_cp())


def _missing(name: str):
    raise KeyError(f"the wing drawing needs a coordinate {name!r}")
