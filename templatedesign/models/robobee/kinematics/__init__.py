"""Wing stroke and hinge angles from tracked markers, and the lift and power they imply.

Method (top view of the wing; image coordinates [mm]):

1. **Centre of rotation.** The spar rotates about a fixed point, so every frame's spar line (through
   the two spar points) passes through it. Least squares over all frames: ``n_k . c = n_k . a_k``
   with ``n_k`` the unit normal of frame k's spar line and ``a_k`` a spar point.
2. **Stroke angle** ``phi``: the angle of the spar line (oriented away from the centre) about the
   centre, counter-clockwise in the image, unwrapped, zero at its cycle mean.
3. **Hinge angle** ``psi``: a membrane point at perpendicular distance ``d`` from the spar is seen
   at offset ``o = d sin(psi)`` from the spar line (measured along the spar's direction of
   increasing ``phi``, so that ``(phi, psi)`` follow the model's convention of DESIGN.md §3, up to a
   mirror image ``(-phi, -psi)`` which changes neither amplitudes nor lift). With several membrane
   points, ``sin(psi) = sum(d_j o_j) / sum(d_j^2)`` (least squares); values beyond ±1 are clipped
   and counted.
4. **Time.** The file spans one flapping period: real time is ``(t - t0) / (t_end - t0) / f``.
5. **Smoothing.** A truncated Fourier series of the cycle, fitted by least squares to the frames
   (missing frames simply drop out), with 5 harmonics by default. The stroke is nearly
   sinusoidal, but the passive hinge flattens at its extremes, which needs the 3rd and 5th
   harmonics. With 30-70 frames per cycle, more harmonics start to follow the tracking noise
   (about 0.01 mm, i.e. half a degree of hinge). The derivatives come from the series.

**Point roles.** By default the first two points are the spar and the others the membrane points,
with ``spar_distances_mm`` in the same order (the data README's convention). Every pair of points
is tried as the spar; a membrane point qualifies if its offset stays within its distance (in 90 %
of the frames) and changes sign (the hinge reverses). Each reading is scored by its RMS departure
from a rigid wing seen from above (spar lines off the centre, spar points changing their distance
from it, membrane points moving along the spar). The default reading is kept unless it has fewer
membrane points or scores more than twice worse than another; a change is reported. Pass
``spar_points`` and ``membrane_points`` to choose the roles yourself.

**Lift and power** (paper Fig. 6, :func:`predict_lift_power`): the wing model's quasi-steady
blade-element lift (:func:`templatedesign.models.robobee.aero.quasi_steady_forces`, with the
model's aerodynamic model) from the measured ``phi, dphi/dt, psi`` and the wing geometry
(DESIGN.md §3), and the resonance power estimate of eq. (28).

Layout: :mod:`.presets` (wing geometry and drive per vehicle, read from the model's presets),
:mod:`.cycle` (the smoothed cycle and its Fourier series), :mod:`.markers` (steps 1-4 from
tracked points), :mod:`.lift_power` (the Fig. 6 estimate), :mod:`.pitch` (the pitch amplitude
from the tables' projected spar angles, under the authors' reading and the projected one).
"""

from __future__ import annotations

from .cycle import PeriodicKnots, WingKinematics
from .lift_power import LiftPowerEstimate, predict_lift_power
from .markers import load_wing_kinematics, wing_kinematics_from_markers
from .pitch import (
    DEFAULT_PITCH_READING,
    PITCH_READINGS,
    pitch_as_projected,
    pitch_from_spar_projection,
    table_pitch_amplitude,
)
from .presets import SDAB_SPAR_DISTANCES_MM, WING_PRESETS, WingPreset

__all__ = [
    "SDAB_SPAR_DISTANCES_MM",
    "WingPreset",
    "WING_PRESETS",
    "PeriodicKnots",
    "WingKinematics",
    "LiftPowerEstimate",
    "wing_kinematics_from_markers",
    "load_wing_kinematics",
    "predict_lift_power",
    "PITCH_READINGS",
    "DEFAULT_PITCH_READING",
    "pitch_from_spar_projection",
    "pitch_as_projected",
    "table_pitch_amplitude",
]
