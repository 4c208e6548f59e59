"""Wing pitch from the pitch columns (``spar1``, ``spar2``) of the stroke-vs-frequency tables.

**What is measured.** At some points of a table the experimenters read, in the high-speed video at
the instant of largest pitch (mid-stroke), the angle ``a`` [deg] at which one of the wing's two
spars appears (hence two columns; the authors' code calls it the spar projection angle). The same
spar's angle on the flat wing, read from the wing's drawing, is ``a0`` [deg] (the authors' wing table, repository
avikde/robobee3d, ``flapopt/``: 45.45 / 45.8 deg for wing 1A, 45 / 46 deg for the high-AR wing 4B,
45 deg for the BigBee wing and by default). The columns are therefore *projected* angles: how the
pitch amplitude ``psi`` [deg] follows from them depends on the view, and two readings are in use.

- ``"authors"`` (:func:`pitch_from_spar_projection`): the authors' conversion
  (``wingPitchFromSparProjAng``), ``psi = acos(1 - tan a / tan a0)``, i.e.
  ``tan a = tan a0 (1 - cos psi)``. The spar appears at ``a = 0`` when the wing is not
  pitched and at its true angle (``a = a0``) when the wing is pitched 90 deg, seen face-on; in
  between its apparent slope grows with the pitch like ``1 - cos psi``.
  (For comparison, an exact edge-on view of a rigid plane rotating about the leading edge would
  give ``tan a = tan a0 sin psi``; the authors' derivation, which gives the ``1 - cos`` form, is in
  their issue robobee3d#145.) The packaged tables' 24-42 deg, against ``a0`` of 45-46 deg,
  become pitch amplitudes of 56-84 deg.
- ``"projected"`` (:func:`pitch_as_projected`): the projected angle is taken as the pitch
  amplitude itself (``psi = a``, the data README's description of the columns, and what Fig. 6
  used before both readings were kept).

The pitch of a point is the mean over the columns recorded there, each converted with its own
``a0`` (:func:`table_pitch_amplitude`), as in the authors' code.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "PITCH_READINGS",
    "DEFAULT_PITCH_READING",
    "DEFAULT_SPAR_REST_ANGLE_DEG",
    "pitch_from_spar_projection",
    "pitch_as_projected",
    "table_pitch_amplitude",
]

#: The readings of the pitch columns: the authors' conversion and the projected angle as pitch.
PITCH_READINGS = ("authors", "projected")
#: The reading Fig. 6 uses by default (the authors').
DEFAULT_PITCH_READING = "authors"
#: The spar's angle on the flat wing [deg] where the wing's is not known (the authors' default).
DEFAULT_SPAR_REST_ANGLE_DEG = 45.0


def pitch_from_spar_projection(angle_deg, rest_angle_deg=DEFAULT_SPAR_REST_ANGLE_DEG):
    """The authors' reading: pitch amplitude ``acos(1 - tan a / tan a0)`` [deg].

    Parameters
    ----------
    angle_deg : float or array_like
        Projected spar angle ``a`` measured in the video at the largest pitch [deg].
    rest_angle_deg : float or array_like
        The spar's angle ``a0`` on the flat wing [deg], in (0, 90).

    Returns
    -------
    float or ndarray
        Pitch amplitude ``psi`` [deg]: 0 at ``a = 0``, 90 at ``a = a0``.

    Raises
    ------
    ValueError
        If ``a0`` is not in (0, 90) deg or ``tan a / tan a0`` is outside [0, 2] (no pitch in
        [0, 180] deg gives that projection).
    """
    a = np.radians(np.asarray(angle_deg, dtype=float))
    a0 = np.asarray(rest_angle_deg, dtype=float)
    if np.any(~((a0 > 0) & (a0 < 90))):
        raise ValueError(f"the spar's rest angle must be in (0, 90) deg, got {rest_angle_deg!r}")
    ratio = np.tan(a) / np.tan(np.radians(a0))
    if np.any(~((ratio >= 0) & (ratio <= 2))):
        raise ValueError(
            f"tan a / tan a0 must be in [0, 2] for a pitch in [0, 180] deg "
            f"(a = {angle_deg!r} deg, a0 = {rest_angle_deg!r} deg)"
        )
    psi = np.degrees(np.arccos(1.0 - ratio))
    return float(psi) if psi.ndim == 0 else psi


def pitch_as_projected(angle_deg):
    """The projected reading: the projected spar angle is the pitch amplitude [deg].

    Parameters
    ----------
    angle_deg : float or array_like
        Projected spar angle measured in the video at the largest pitch [deg].

    Returns
    -------
    float or ndarray
        Pitch amplitude [deg], equal to ``angle_deg``.
    """
    psi = np.asarray(angle_deg, dtype=float)
    return float(psi) if psi.ndim == 0 else psi.copy()


def table_pitch_amplitude(
    angles_deg: Sequence[float],
    rest_angles_deg: Sequence[float] | None = None,
    reading: str = DEFAULT_PITCH_READING,
) -> float:
    """Pitch amplitude of one table point: the mean over its recorded columns [deg].

    Parameters
    ----------
    angles_deg : sequence of float
        The point's projected spar angles (``spar1``, ``spar2``) [deg]; NaN where not recorded.
    rest_angles_deg : sequence of float, optional
        Each spar's angle on the flat wing [deg] (default :data:`DEFAULT_SPAR_REST_ANGLE_DEG`);
        used by the ``"authors"`` reading only.
    reading : {"authors", "projected"}
        Which reading (see the module doc).

    Returns
    -------
    float
        Pitch amplitude [deg]; NaN if no column is recorded.

    Raises
    ------
    ValueError
        For an unknown reading, or a projected angle the authors' conversion cannot take.
    """
    a = np.asarray(angles_deg, dtype=float)
    if rest_angles_deg is None:
        rest_angles_deg = [DEFAULT_SPAR_REST_ANGLE_DEG] * a.size
    a0 = np.asarray(rest_angles_deg, dtype=float)
    if a0.shape != a.shape:
        raise ValueError(f"{a.size} projected angles but {a0.size} rest angles")
    have = np.isfinite(a)
    if not have.any():
        return float("nan")
    if reading == "authors":
        psi = pitch_from_spar_projection(a[have], a0[have])
    elif reading == "projected":
        psi = pitch_as_projected(a[have])
    else:
        raise ValueError(f"unknown pitch reading {reading!r}: use one of {PITCH_READINGS}")
    return float(np.mean(psi))
