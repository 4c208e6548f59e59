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

**Lift and power** (paper Fig. 6, :func:`predict_lift_power`): quasi-steady blade-element lift from
the measured ``phi, dphi/dt, psi`` and the wing geometry (DESIGN.md §3), and the resonance power
estimate of eq. (28).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from templatedesign.data import MarkerTrack, load_markers
from templatedesign.errors import DataFormatError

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
]

FloatArray = NDArray[np.float64]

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


@dataclass(frozen=True)
class PeriodicKnots:
    """Kinematics at N evenly spaced knots over one period (k = 0..N-1; knot N is knot 0).

    Attributes
    ----------
    t_ms : ndarray, shape (N,)
        Knot times ``k T / N`` [ms].
    q : ndarray, shape (N, 2)
        ``(phi, psi)`` [rad].
    dq_dt : ndarray, shape (N, 2)
        ``(dphi/dt, dpsi/dt)`` [rad/ms].
    period_ms : float
        Period T [ms].
    """

    t_ms: FloatArray
    q: FloatArray
    dq_dt: FloatArray
    period_ms: float


@dataclass(frozen=True)
class WingKinematics:
    """Stroke and hinge angle over one measured cycle, smoothed by a Fourier series.

    Attributes
    ----------
    t_ms : ndarray, shape (n_frames,)
        Real time of the frames [ms], from 0 to one period.
    phi_measured, psi_measured : ndarray
        Per-frame stroke and hinge angles [rad] (NaN where a frame lacked the points).
    phi, psi, dphi_dt, dpsi_dt : ndarray
        Fourier series and its time derivatives at ``t_ms`` [rad], [rad/ms].
    phi_fourier, psi_fourier : ndarray, shape (2 H + 1,)
        Coefficients ``[a0, a1, b1, ..., aH, bH]`` of ``a0 + sum(a_h cos h w t + b_h sin h w t)``
        [rad] (``phi``'s ``a0`` is zero: the stroke is centred on its mean).
    frequency_hz, n_harmonics : float, int
        Drive frequency [Hz]; number of harmonics H.
    stroke_pp_deg, hinge_pp_deg : float
        Peak-to-peak stroke and hinge of the series [deg].
    centre_mm, centre_rms_mm : ndarray, float
        Centre of rotation in image coordinates [mm]; RMS distance of the spar lines from it [mm].
    point_names, spar_points, membrane_points : tuple
        Names of the tracked points; indices of those used as spar and membrane points.
    spar_distances_mm : tuple of float
        Distance from the spar of each membrane point used [mm].
    fit_rms_deg, n_clipped : tuple of float, int
        RMS residual of the Fourier fits of phi and psi [deg]; frames where the least-squares
        ``sin(psi)`` fell outside [-1, 1] and was clipped.
    report : tuple of str
        What was assumed, skipped, clipped or chosen.
    """

    t_ms: FloatArray
    phi_measured: FloatArray
    psi_measured: FloatArray
    phi: FloatArray
    psi: FloatArray
    dphi_dt: FloatArray
    dpsi_dt: FloatArray
    phi_fourier: FloatArray
    psi_fourier: FloatArray
    frequency_hz: float
    n_harmonics: int
    stroke_pp_deg: float
    hinge_pp_deg: float
    centre_mm: FloatArray
    centre_rms_mm: float
    point_names: tuple[str, ...]
    spar_points: tuple[int, int]
    membrane_points: tuple[int, ...]
    spar_distances_mm: tuple[float, ...]
    fit_rms_deg: tuple[float, float]
    n_clipped: int
    report: tuple[str, ...] = ()

    @property
    def period_ms(self) -> float:
        """Flapping period 1/f [ms]."""
        return 1000.0 / self.frequency_hz

    def evaluate(self, t_ms: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """The smoothed kinematics at arbitrary times (periodic).

        Parameters
        ----------
        t_ms : array_like
            Times [ms].

        Returns
        -------
        phi, psi, dphi_dt, dpsi_dt : ndarray
            Angles [rad] and rates [rad/ms].
        """
        theta = 2 * np.pi * np.asarray(t_ms, dtype=float) / self.period_ms
        w = 2 * np.pi / self.period_ms
        return (
            _fourier_eval(self.phi_fourier, theta),
            _fourier_eval(self.psi_fourier, theta),
            w * _fourier_eval(self.phi_fourier, theta, derivative=True),
            w * _fourier_eval(self.psi_fourier, theta, derivative=True),
        )

    def resample(self, n_knots: int) -> PeriodicKnots:
        """The smoothed kinematics at ``n_knots`` periodic knots (e.g. a template, N = 80).

        Parameters
        ----------
        n_knots : int
            Number of knots N over one period.

        Returns
        -------
        PeriodicKnots
            Knots at ``t_k = k T / N``, k = 0..N-1.
        """
        if n_knots < 3:
            raise ValueError(f"n_knots must be at least 3, got {n_knots!r}")
        t = np.arange(n_knots) * self.period_ms / n_knots
        phi, psi, dphi, dpsi = self.evaluate(t)
        return PeriodicKnots(
            t_ms=t,
            q=np.stack([phi, psi], axis=1),
            dq_dt=np.stack([dphi, dpsi], axis=1),
            period_ms=self.period_ms,
        )


def _design(theta: FloatArray, n_harmonics: int) -> FloatArray:
    cols = [np.ones_like(theta)]
    for h in range(1, n_harmonics + 1):
        cols += [np.cos(h * theta), np.sin(h * theta)]
    return np.stack(cols, axis=1)


def _fourier_fit(theta: FloatArray, y: FloatArray, n_harmonics: int) -> tuple[FloatArray, float]:
    ok = np.isfinite(y)
    coef, *_ = np.linalg.lstsq(_design(theta[ok], n_harmonics), y[ok], rcond=None)
    rms = float(np.sqrt(np.mean((_design(theta[ok], n_harmonics) @ coef - y[ok]) ** 2)))
    return coef, rms


def _fourier_eval(coef: FloatArray, theta: FloatArray, derivative: bool = False) -> FloatArray:
    """Series at phases theta [rad]; with ``derivative`` its derivative in theta."""
    out = np.zeros_like(theta) if derivative else np.full_like(theta, coef[0])
    for h in range(1, (len(coef) - 1) // 2 + 1):
        a, b = coef[2 * h - 1], coef[2 * h]
        if derivative:
            out += h * (-a * np.sin(h * theta) + b * np.cos(h * theta))
        else:
            out += a * np.cos(h * theta) + b * np.sin(h * theta)
    return out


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
        Tracked points over one flapping period (see :func:`templatedesign.data.load_markers`).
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
    span = float(track.t[-1] - track.t[0])
    theta = 2 * np.pi * (track.t - track.t[0]) / span
    period = 1000.0 / frequency_hz
    t_ms = (track.t - track.t[0]) / span * period
    phi_c, phi_rms = _fourier_fit(theta, theta_spar, n_harmonics)
    psi_c, psi_rms = _fourier_fit(theta, psi_raw, n_harmonics)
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
        phi=_fourier_eval(phi_c, theta), psi=_fourier_eval(psi_c, theta),
        dphi_dt=w * _fourier_eval(phi_c, theta, True),
        dpsi_dt=w * _fourier_eval(psi_c, theta, True),
        phi_fourier=phi_c, psi_fourier=psi_c, frequency_hz=float(frequency_hz),
        n_harmonics=n_harmonics,
        stroke_pp_deg=float(np.degrees(np.ptp(_fourier_eval(phi_c, dense)))),
        hinge_pp_deg=float(np.degrees(np.ptp(_fourier_eval(psi_c, dense)))),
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


@dataclass(frozen=True)
class LiftPowerEstimate:
    """Model-predicted lift and power from measured kinematics (paper Fig. 6).

    Attributes
    ----------
    predicted_lift_mN, predicted_lift_mg : float
        Cycle-mean quasi-steady lift [mN] and the same in mg (x 1000/9.81).
    stroke_amplitude_rad : float
        Half the peak-to-peak stroke [rad].
    actuator_amplitude_mm : float
        Actuator amplitude ``tau^-1(stroke amplitude)`` [mm].
    predicted_power_mW : float or None
        Eq. (28): ``u_act q_act f`` [mW]; None without an actuator force amplitude.
    peak_power_sinusoid_mW : float or None
        Peak force times the peak velocity ``2 pi f q_act`` of a sinusoidal actuator motion [mW].
    assumptions : tuple of str
        What the estimates assume.
    """

    predicted_lift_mN: float
    predicted_lift_mg: float
    stroke_amplitude_rad: float
    actuator_amplitude_mm: float
    predicted_power_mW: float | None
    peak_power_sinusoid_mW: float | None
    assumptions: tuple[str, ...]


def _inverse_cubic(q: float, tau1: float, tau2: float) -> float:
    """x >= 0 with tau1 x + tau2 x^3 / 3 = q >= 0."""
    if tau2 == 0:
        return q / tau1
    roots = np.roots([tau2 / 3.0, 0.0, tau1, -q])
    real = roots[np.abs(roots.imag) < 1e-9].real
    real = real[real >= 0]
    if real.size == 0:
        raise ValueError(f"no actuator displacement realises {q:g} rad with tau2 = {tau2:g}")
    return float(real.min())


def predict_lift_power(
    phi: ArrayLike,
    dphi_dt: ArrayLike,
    psi: ArrayLike,
    *,
    frequency_hz: float,
    wing_area_mm2: float,
    wing_length_mm: float,
    tau1: float,
    tau2: float = 0.0,
    actuator_force_amplitude_mN: float | None = None,
    air_density_mg_mm3: float = 1.225e-3,
    r2: float = 0.551,
    cl_max: float = 1.8,
) -> LiftPowerEstimate:
    """Quasi-steady lift and resonance power from one cycle of kinematics.

    Lift (DESIGN.md 3, blade element, quasi-steady, no wind), averaged over the samples:
    ``F_z = (1/2) rho dphi^2 A_w L_w^2 r2^2 C_L(alpha) sign(-dphi)`` with ``alpha = pi/2 - psi``
    and ``C_L = cl_max sin(2 alpha)``. The ``sign(-dphi)`` makes the lift positive when the
    membrane trails the spar.

    Power, eq. (28), at resonance: ``P = u_act q_act f``, with ``u_act`` the actuator force
    amplitude and ``q_act = tau^-1(phi_amp)`` the actuator amplitude that produces the measured
    stroke amplitude ``phi_amp`` through the transmission (exact inverse of the cubic). As in
    the paper, ``q_act f`` stands for the peak actuator velocity. The factor ``2 pi`` of a
    sinusoidal motion is dropped, which does not change comparisons between designs; it is kept
    in ``peak_power_sinusoid_mW``. The estimate assumes resonance (force in phase with velocity)
    and that the force amplitude is the one given.

    Parameters
    ----------
    phi, dphi_dt, psi : array_like
        Stroke [rad], stroke rate [rad/ms] and hinge [rad], evenly sampled over one period.
    frequency_hz : float
        Flapping frequency [Hz].
    wing_area_mm2, wing_length_mm : float
        Wing area A_w [mm^2] and length L_w [mm].
    tau1, tau2 : float
        Transmission coefficients [rad/mm], [rad/mm^3].
    actuator_force_amplitude_mN : float, optional
        Actuator force amplitude [mN]; without it no power is estimated.
    air_density_mg_mm3 : float, optional
        Air density [mg/mm^3].
    r2 : float, optional
        Dimensionless second moment of wing area.
    cl_max : float, optional
        Lift coefficient amplitude.

    Returns
    -------
    LiftPowerEstimate
        Lift [mN, mg], amplitudes, power [mW] and the assumptions.
    """
    phi, dphi, psi = (np.asarray(a, dtype=float) for a in (phi, dphi_dt, psi))
    if not (phi.shape == dphi.shape == psi.shape and phi.ndim == 1 and phi.size >= 3):
        raise ValueError("phi, dphi_dt and psi must be 1-D arrays of the same length >= 3")
    if not (frequency_hz > 0 and wing_area_mm2 > 0 and wing_length_mm > 0 and tau1 > 0):
        raise ValueError("frequency, wing area, wing length and tau1 must be positive")
    k = 0.5 * air_density_mg_mm3 * wing_area_mm2 * wing_length_mm**2 * r2**2
    alpha = np.pi / 2 - psi
    lift_mN = float(np.mean(k * dphi**2 * cl_max * np.sin(2 * alpha) * np.sign(-dphi)))
    amp = 0.5 * float(np.ptp(phi))
    q_act = _inverse_cubic(amp, tau1, tau2)
    f_khz = frequency_hz / 1000.0
    power = (
        None if actuator_force_amplitude_mN is None else actuator_force_amplitude_mN * q_act * f_khz
    )
    assumptions = [
        f"quasi-steady blade element: rho = {air_density_mg_mm3:g} mg/mm^3, r2 = {r2:g}, "
        f"C_L = {cl_max:g} sin 2 alpha, A_w = {wing_area_mm2:g} mm^2, L_w = {wing_length_mm:g} mm",
        f"actuator amplitude tau^-1({amp:.4g} rad) = {q_act:.4g} mm with tau1 = {tau1:g}, "
        f"tau2 = {tau2:g}",
    ]
    if power is None:
        assumptions.append("no actuator force amplitude: no power estimate")
    else:
        assumptions.append(
            f"eq. (28) at resonance: P = u_act q_act f with u_act = "
            f"{actuator_force_amplitude_mN:g} mN, f = {frequency_hz:g} Hz"
        )
    return LiftPowerEstimate(
        predicted_lift_mN=lift_mN,
        predicted_lift_mg=lift_mN * 1000.0 / 9.81,
        stroke_amplitude_rad=amp,
        actuator_amplitude_mm=q_act,
        predicted_power_mW=power,
        peak_power_sinusoid_mW=None if power is None else 2 * np.pi * power,
        assumptions=tuple(assumptions),
    )
