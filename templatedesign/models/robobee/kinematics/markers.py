"""Stroke and hinge angles from tracked markers: centre of rotation, point roles, hinge offsets.

The method is described in :mod:`templatedesign.models.robobee.kinematics`.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ....errors import DataFormatError
from ..data import MarkerTrack, load_markers
from .cycle import WingKinematics, fourier_eval, fourier_fit
from .presets import SDAB_SPAR_DISTANCES_MM

__all__ = ["wing_kinematics_from_markers", "load_wing_kinematics"]

FloatArray = NDArray[np.float64]


def _centre(xy: FloatArray, spar: tuple[int, int]) -> tuple[FloatArray, float, FloatArray]:
    """Centre of rotation, RMS line distance, and the frames used (least squares)."""
    a, b = xy[:, spar[0]], xy[:, spar[1]]
    v = b - a
    length = np.linalg.norm(v, axis=1)
    ok = np.isfinite(length) & (length > 0)
    normal = np.stack([-v[ok, 1], v[ok, 0]], axis=1) / length[ok, None]
    rhs = np.sum(normal * a[ok], axis=1)
    if ok.sum() < 3 or np.linalg.svd(normal, compute_uv=False)[-1] < 1e-3 * np.sqrt(ok.sum()):
        raise ValueError("the spar line hardly rotates: the centre of rotation is undetermined")
    c, *_ = np.linalg.lstsq(normal, rhs, rcond=None)
    return c, float(np.sqrt(np.mean((normal @ c - rhs) ** 2))), ok


def _spar_direction(xy: FloatArray, spar: tuple[int, int], c: FloatArray) -> FloatArray:
    """Unit spar direction per frame, oriented away from the centre (NaN where missing)."""
    a, b = xy[:, spar[0]], xy[:, spar[1]]
    v = b - a
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    outward = np.sum(v * (0.5 * (a + b) - c), axis=1)
    return np.where((outward < 0)[:, None], -v, v)


def _offset(xy: FloatArray, k: int, c: FloatArray, u: FloatArray) -> FloatArray:
    """Offset of point k from the spar line along its counter-clockwise normal [mm]."""
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    return np.sum((xy[:, k] - c) * n, axis=1)


def _consistent(o: FloatArray, d: float) -> bool:
    o = o[np.isfinite(o)]
    if o.size == 0:
        return False
    exceed = np.mean(np.abs(o) > 1.05 * d + 0.05)
    return bool(exceed <= 0.1 and o.max() > 0.1 * d and o.min() < -0.1 * d)


def _assign(xy, spar, rest, distances):
    """Membrane points among ``rest`` taking ``distances`` in order, and a rigidity score.

    The score [mm] is the RMS departure from a rigid wing seen from above: spar lines off the
    centre, spar points changing their distance from it, membrane points changing their
    position along the spar (only their offset across it, ``d sin psi``, may change).
    """
    c, _, ok = _centre(xy, spar)
    u = _spar_direction(xy, spar, c)
    chosen: list[int] = []
    used: list[float] = []
    for k in rest:
        if len(used) == len(distances):
            break
        if _consistent(_offset(xy, k, c, u), distances[len(used)]):
            chosen.append(k)
            used.append(distances[len(used)])
    n = np.stack([-u[:, 1], u[:, 0]], axis=1)
    dev = [np.sum((xy[:, i] - c) * n, axis=1) for i in spar]
    dev += [np.linalg.norm(xy[:, i] - c, axis=1) for i in spar]
    dev += [np.sum((xy[:, k] - c) * u, axis=1) for k in chosen]
    dev = [d[ok & np.isfinite(d)] for d in dev]
    dev[2:] = [d - d.mean() for d in dev[2:]]
    score = float(np.sqrt(np.mean(np.concatenate(dev) ** 2)))
    return chosen, used, score


def _resolve_roles(track, spar, membrane, distances, report):
    """Spar and membrane points: given, the data README's order, or the most rigid reading."""
    n = track.n_points
    if spar is not None:
        spar = (int(spar[0]), int(spar[1]))
        if membrane is None:
            membrane = tuple(k for k in range(n) if k not in spar)
        membrane = tuple(int(k) for k in membrane)
        if len(distances) < len(membrane):
            raise ValueError(f"{len(membrane)} membrane points but {len(distances)} distances")
        return spar, membrane, tuple(distances[: len(membrane)])
    names = track.point_names
    default = tuple(range(2, n))[: len(distances)]
    readings = {}
    for pair in itertools.combinations(range(n), 2):
        rest = tuple(k for k in range(n) if k not in pair)
        try:
            chosen, used, score = _assign(track.xy, pair, rest, distances)
        except ValueError:
            continue
        if chosen:
            readings[pair] = ((-len(chosen), score), tuple(chosen), tuple(used))
    readme = readings.get((0, 1))
    if readme is not None and readme[1] == default:
        rivals = [r for p, r in readings.items() if p != (0, 1) and r[0][0] <= readme[0][0]]
        if not rivals or readme[0][1] <= 2.0 * min(r[0][1] for r in rivals):
            return (0, 1), default, readme[2]
    if not readings:
        report.append(
            f"the points cannot be read as spar + membrane points with distances {distances} mm: "
            f"used the first two ({names[0]}, {names[1]}) as the spar anyway; check the hinge"
        )
        return (0, 1), default, tuple(distances[: len(default)])
    pair, (_, chosen_t, used_t) = min(readings.items(), key=lambda item: item[1][0])
    dropped = [names[k] for k in range(n) if k not in pair and k not in chosen_t]
    report.append(
        f"the first two points ({names[0]}, {names[1]}) do not behave as the spar of a rigid "
        f"wing; using {names[pair[0]]}, {names[pair[1]]} as the spar and "
        + ", ".join(f"{names[k]} (d = {d:g} mm)" for k, d in zip(chosen_t, used_t))
        + " as membrane points"
        + (f"; ignored {', '.join(dropped)}" if dropped else "")
        + ". Pass spar_points/membrane_points to override."
    )
    return pair, chosen_t, used_t


def wing_kinematics_from_markers(
    track: MarkerTrack,
    *,
    frequency_hz: float,
    spar_distances_mm: Sequence[float] = SDAB_SPAR_DISTANCES_MM,
    spar_points: tuple[int, int] | None = None,
    membrane_points: Sequence[int] | None = None,
    n_harmonics: int = 5,
) -> WingKinematics:
    """Stroke and hinge angle over one cycle from tracked markers (method in the module doc).

    Parameters
    ----------
    track : MarkerTrack
        Tracked points over one flapping period (see :func:`templatedesign.models.robobee.data.load_markers`).
    frequency_hz : float
        Drive frequency [Hz]; the file spans one period ``1/f``.
    spar_distances_mm : sequence of float, optional
        Perpendicular distances of the membrane points from the spar [mm], in the order of the
        membrane points (default: the SDAB wing's 5.345 and 4.047 mm).
    spar_points : tuple of int, optional
        Indices of the two spar points; default the first two, checked (see module doc).
    membrane_points : sequence of int, optional
        Indices of the membrane points (only with ``spar_points``); default the others.
    n_harmonics : int, optional
        Harmonics of the smoothing Fourier series.

    Returns
    -------
    WingKinematics
        Angles, rates, amplitudes and a report.

    Raises
    ------
    DataFormatError
        If the spar does not rotate (no centre of rotation) or there are too few frames.
    ValueError
        For a non-positive frequency or inconsistent roles.
    """
    if not frequency_hz > 0:
        raise ValueError(f"frequency_hz must be positive, got {frequency_hz!r}")
    distances = tuple(float(d) for d in spar_distances_mm)
    if not distances or not all(d > 0 for d in distances):
        raise ValueError(f"spar distances must be positive, got {spar_distances_mm!r}")
    if track.n_points < 3:
        raise DataFormatError(
            f"{track.n_points} tracked points: need two on the spar, one or more on the membrane",
            where=track.path,
            fix="track two spar points and one or two membrane points",
        )
    report = list(track.report)
    spar, membrane, used = _resolve_roles(track, spar_points, membrane_points, distances, report)
    try:
        c, rms, _ = _centre(track.xy, spar)
    except ValueError as exc:
        raise DataFormatError(
            str(exc), where=track.path, fix="check that the first two points lie on the wing spar"
        ) from None
    u = _spar_direction(track.xy, spar, c)
    theta_spar = np.full(track.n_frames, np.nan)
    ok = np.isfinite(u).all(axis=1)
    theta_spar[ok] = np.unwrap(np.arctan2(u[ok, 1], u[ok, 0]))
    offsets = np.stack([_offset(track.xy, k, c, u) for k in membrane], axis=1)
    d = np.array(used)
    have = np.isfinite(offsets)
    num = np.sum(np.where(have, offsets * d, 0.0), axis=1)
    den = np.sum(np.where(have, d**2, 0.0), axis=1)
    sin_psi = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)
    clipped = np.abs(sin_psi) > 1
    psi_raw = np.arcsin(np.clip(sin_psi, -1.0, 1.0))
    if clipped.any():
        report.append(
            f"{int(clipped.sum())} frames with |sin psi| > 1 clipped to ±90 deg (check distances)"
        )
    n_skip = int((~np.isfinite(theta_spar) | ~np.isfinite(psi_raw)).sum())
    if n_skip:
        report.append(f"{n_skip} frames lacked spar or membrane points: left out of the fits")
    n_need = 2 * n_harmonics + 2
    if min(np.isfinite(theta_spar).sum(), np.isfinite(psi_raw).sum()) < n_need:
        raise DataFormatError(
            f"too few usable frames for {n_harmonics} harmonics (need {n_need})",
            where=track.path,
            fix="use fewer harmonics or a file with more frames per cycle",
        )
    ok = np.flatnonzero(np.isfinite(theta_spar))
    rng_spar = float(np.ptp(theta_spar[ok]))
    gap = abs(float(theta_spar[ok[-1]] - theta_spar[ok[0]]))
    if rng_spar > 0 and gap > 0.5 * rng_spar:
        raise DataFormatError(
            f"the markers do not describe one flapping cycle: the stroke angle ends "
            f"{np.degrees(gap):.1f} deg from where it starts ({gap / rng_spar:.0%} of its range)",
            where=track.path,
            fix="give a file covering exactly one period of the flapping motion (transmission "
            "poke files are read by templatedesign.models.robobee.transmission_data)",
        )
    span = float(track.t[-1] - track.t[0])
    theta = 2 * np.pi * (track.t - track.t[0]) / span
    period = 1000.0 / frequency_hz
    t_ms = (track.t - track.t[0]) / span * period
    phi_c, phi_rms = fourier_fit(theta, theta_spar, n_harmonics)
    psi_c, psi_rms = fourier_fit(theta, psi_raw, n_harmonics)
    mean = phi_c[0]
    phi_c = phi_c.copy()
    phi_c[0] = 0.0
    dense = np.linspace(0, 2 * np.pi, 2001)
    w = 2 * np.pi / period
    report.append(
        f"file spans one period: {span:g} s of video = {period:.4g} ms at {frequency_hz:g} Hz"
    )
    return WingKinematics(
        t_ms=t_ms, phi_measured=theta_spar - mean, psi_measured=psi_raw,
        phi=fourier_eval(phi_c, theta), psi=fourier_eval(psi_c, theta),
        dphi_dt=w * fourier_eval(phi_c, theta, True),
        dpsi_dt=w * fourier_eval(psi_c, theta, True),
        phi_fourier=phi_c, psi_fourier=psi_c, frequency_hz=float(frequency_hz),
        n_harmonics=n_harmonics,
        stroke_pp_deg=float(np.degrees(np.ptp(fourier_eval(phi_c, dense)))),
        hinge_pp_deg=float(np.degrees(np.ptp(fourier_eval(psi_c, dense)))),
        centre_mm=c, centre_rms_mm=rms, point_names=track.point_names, spar_points=spar,
        membrane_points=tuple(membrane), spar_distances_mm=tuple(used),
        fit_rms_deg=(float(np.degrees(phi_rms)), float(np.degrees(psi_rms))),
        n_clipped=int(clipped.sum()), report=tuple(report),
    )  # fmt: skip


def load_wing_kinematics(
    path: str | Path,
    *,
    frequency_hz: float,
    spar_distances_mm: Sequence[float] = SDAB_SPAR_DISTANCES_MM,
    n_harmonics: int = 5,
) -> WingKinematics:
    """Load a tracked-marker file and compute its wing kinematics.

    Missing cells are left out of the fits rather than interpolated (the Fourier series fills
    them in).

    Parameters
    ----------
    path : str or Path
        Tracked-marker CSV (either tracker layout).
    frequency_hz : float
        Drive frequency [Hz].
    spar_distances_mm : sequence of float, optional
        Distances of the membrane points from the spar [mm].
    n_harmonics : int, optional
        Harmonics of the smoothing series.

    Returns
    -------
    WingKinematics
        See :func:`wing_kinematics_from_markers`.
    """
    track = load_markers(path, missing="keep")
    return wing_kinematics_from_markers(
        track, frequency_hz=frequency_hz, spar_distances_mm=spar_distances_mm,
        n_harmonics=n_harmonics,
    )  # fmt: skip
