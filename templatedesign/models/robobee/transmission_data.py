"""Measured transmission function from quasi-static "poke" tracking.

Each poke file tracks three points while the actuator is pushed slowly: the actuator tip, then
two points on the wing spar (:func:`templatedesign.models.robobee.data.load_poke`). From each file:

- actuator displacement ``x`` [mm]: the tip's image x relative to the first frame;
- wing angle [rad]: the direction of the vector from the second to the third point, as the
  signed angle from its direction in the first frame (so it never wraps at ±pi), minus its value
  at ``x = 0``: the intercept of a straight-line fit over the frames with
  ``|x| <= x0_tolerance_mm`` (their mean if they all sit at one x).

The files are pooled and the frames with ``|x| < x_limit_mm`` are kept (0.2 mm: the tracking is
unreliable near the ends of travel). Then:

- **fit**: linear least squares of ``angle = offset + tau1 x + tau2 x^3 / 3`` on the kept frames,
  with standard errors ``sqrt(diag(s^2 (A^T A)^-1))``, ``s^2 = RSS / (n - p)``. Consecutive
  frames are not independent (the poke dwells, with some hysteresis), so read the standard errors
  as lower bounds. Each file's zero (its angle and tip position at ``x = 0``) is itself measured
  with tracking noise, which the single offset cannot absorb when the files cover different sides
  of the stroke; ``offsets="per-file"`` fits one offset per file instead (and removes them from
  ``angle_rad``);
- **binned curve**: frames grouped in bins of ``bin_width_mm`` in x (mean x, mean and standard
  deviation of the angle per bin);
- **measured slope** (instantaneous transmission ratio): finite differences of the binned curve
  (:func:`numpy.gradient`, second-order central differences on the uneven bin positions).

The sign of the measured angle depends on the camera view and on the direction of actuator
travel; with ``orientation="auto"`` the angles are negated if needed so that ``tau1 > 0``, and
the report says so.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .data import MarkerTrack, load_poke

__all__ = [
    "TransmissionMeasurement",
    "poke_curve",
    "transmission_from_poke",
    "load_transmission_measurement",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TransmissionMeasurement:
    """Measured transmission function, its slope and the fitted cubic.

    Attributes
    ----------
    x_mm, angle_rad : ndarray
        Kept frames: actuator displacement [mm] and wing angle [rad] (sign-corrected).
    source : ndarray of int
        Index into ``sources`` of each kept frame.
    sources : tuple of str
        The poke files.
    bin_x_mm, bin_mean_rad, bin_std_rad : ndarray
        Non-empty bins: mean displacement [mm], mean and standard deviation of the angle [rad].
    bin_count : ndarray of int
        Frames per bin.
    slope_rad_per_mm : ndarray
        Finite-difference slope of the binned curve at ``bin_x_mm`` [rad/mm].
    tau1, tau2, offset_rad : float
        Fitted ``angle = offset + tau1 x + tau2 x^3/3`` [rad/mm], [rad/mm^3], [rad].
    tau1_se, tau2_se, offset_se : float
        Their standard errors (same units).
    residual_rms_rad : float
        RMS residual of the fit [rad].
    x_limit_mm : float
        Frames with ``|x| < x_limit_mm`` were kept [mm].
    sign : float
        +1, or -1 if the measured angles were negated.
    fit_x_mm, fit_tau_rad, fit_slope_rad_per_mm : ndarray
        The fitted cubic and its slope ``tau1 + tau2 x^2`` sampled over the kept range.
    report : tuple of str
        Frames discarded, sign changes, missing cells.
    """

    x_mm: FloatArray
    angle_rad: FloatArray
    source: NDArray[np.int64]
    sources: tuple[str, ...]
    bin_x_mm: FloatArray
    bin_mean_rad: FloatArray
    bin_std_rad: FloatArray
    bin_count: NDArray[np.int64]
    slope_rad_per_mm: FloatArray
    tau1: float
    tau2: float
    offset_rad: float
    tau1_se: float
    tau2_se: float
    offset_se: float
    residual_rms_rad: float
    x_limit_mm: float
    sign: float
    fit_x_mm: FloatArray
    fit_tau_rad: FloatArray
    fit_slope_rad_per_mm: FloatArray
    report: tuple[str, ...] = ()

    @property
    def n_points(self) -> int:
        """Number of frames used in the fit."""
        return int(self.x_mm.size)


def poke_curve(
    track: MarkerTrack, *, x0_tolerance_mm: float = 0.01
) -> tuple[FloatArray, FloatArray]:
    """Actuator displacement and wing angle of one poke file.

    Parameters
    ----------
    track : MarkerTrack
        Three points: actuator tip, then two spar points.
    x0_tolerance_mm : float, optional
        Frames with ``|x|`` up to this define the zero of the wing angle [mm].

    Raises
    ------
    ValueError
        If the track does not hold three points.

    Returns
    -------
    x_mm, angle_rad : ndarray
        Displacement [mm] and angle [rad] per frame (NaN where a point is missing).
    """
    if track.n_points != 3:
        raise ValueError(f"a poke track has 3 points, got {track.n_points}")
    tip = track.point(0)
    x = tip[:, 0] - tip[0, 0]
    v = track.point(2) - track.point(1)
    ref = v[0]
    angle = np.arctan2(ref[0] * v[:, 1] - ref[1] * v[:, 0], v @ ref)
    near = (np.abs(x) <= x0_tolerance_mm) & np.isfinite(angle)
    if np.ptp(x[near]) > 0 and near.sum() >= 3:
        zero = np.polynomial.polynomial.polyfit(x[near], angle[near], 1)[0]
    else:
        zero = angle[near].mean()
    return x, angle - zero


def transmission_from_poke(
    tracks: Sequence[MarkerTrack],
    *,
    x_limit_mm: float = 0.2,
    bin_width_mm: float = 0.02,
    x0_tolerance_mm: float = 0.01,
    orientation: Literal["auto", "as-measured"] = "auto",
    offsets: Literal["common", "per-file"] = "common",
) -> TransmissionMeasurement:
    """Pool poke files, bin them, and fit the cubic transmission (method in the module doc).

    Parameters
    ----------
    tracks : sequence of MarkerTrack
        Poke files (three points each).
    x_limit_mm : float, optional
        Keep frames with ``|x| < x_limit_mm`` [mm].
    bin_width_mm : float, optional
        Width of the displacement bins [mm].
    x0_tolerance_mm : float, optional
        Frames with ``|x|`` up to this define each file's zero angle [mm].
    orientation : {"auto", "as-measured"}, optional
        Negate the angles if needed so that ``tau1 > 0``, or keep the measured sign.
    offsets : {"common", "per-file"}, optional
        One offset for all files, or one per file (removed from the stored angles).

    Returns
    -------
    TransmissionMeasurement
        The binned curve, its slope, and ``tau1``, ``tau2`` with standard errors.

    Raises
    ------
    ValueError
        With no tracks, bad limits, or fewer than 4 frames or 2 bins within the limit.
    """
    if not tracks:
        raise ValueError("no poke files given")
    if not (x_limit_mm > 0 and 0 < bin_width_mm <= x_limit_mm):
        raise ValueError("need x_limit_mm > 0 and 0 < bin_width_mm <= x_limit_mm")
    report: list[str] = []
    xs, angles, src = [], [], []
    for i, track in enumerate(tracks):
        x, a = poke_curve(track, x0_tolerance_mm=x0_tolerance_mm)
        ok = np.isfinite(x) & np.isfinite(a)
        keep = ok & (np.abs(x) < x_limit_mm)
        name = Path(track.path).name
        if (ok & ~keep).any():
            report.append(f"{name}: {int((ok & ~keep).sum())} frames with |x| >= {x_limit_mm:g} mm")
        report += [f"{name}: {r}" for r in track.report]
        xs.append(x[keep])
        angles.append(a[keep])
        src.append(np.full(int(keep.sum()), i, dtype=np.int64))
    x, angle, source = np.concatenate(xs), np.concatenate(angles), np.concatenate(src)
    if x.size < 4:
        raise ValueError(f"only {x.size} frames with |x| < {x_limit_mm:g} mm: cannot fit")
    if offsets not in ("common", "per-file"):
        raise ValueError(f"offsets must be 'common' or 'per-file', got {offsets!r}")
    n_off = len(tracks) if offsets == "per-file" else 1
    ones = np.eye(n_off)[source if n_off > 1 else np.zeros_like(source)]
    basis = np.column_stack([ones, x, x**3 / 3])
    coef, *_ = np.linalg.lstsq(basis, angle, rcond=None)
    sign = 1.0
    if orientation == "auto" and coef[n_off] < 0:
        sign = -1.0
        report.append("angles negated so that tau1 > 0 (the sign depends on the camera view)")
    angle = sign * angle
    coef = sign * coef
    resid = angle - basis @ coef
    dof = max(x.size - basis.shape[1], 1)
    cov = (resid @ resid / dof) * np.linalg.pinv(basis.T @ basis)
    se = np.sqrt(np.diag(cov))
    if n_off > 1:
        angle = angle - coef[source]
        report.append(
            "per-file offsets removed from the angles: "
            + ", ".join(f"{v:+.4f} ± {e:.4f} rad" for v, e in zip(coef[:n_off], se[:n_off]))
        )
        coef = np.concatenate([[0.0], coef[n_off:]])
        se = np.concatenate([[0.0], se[n_off:]])
    edges = np.arange(-x_limit_mm, x_limit_mm + 0.5 * bin_width_mm, bin_width_mm)
    which = np.clip(np.digitize(x, edges) - 1, 0, len(edges) - 2)
    counts = np.bincount(which, minlength=len(edges) - 1)
    used = np.flatnonzero(counts)
    if used.size < 2:
        raise ValueError("fewer than two displacement bins hold frames: use narrower bins")
    bin_x = np.array([x[which == b].mean() for b in used])
    bin_mean = np.array([angle[which == b].mean() for b in used])
    bin_std = np.array([angle[which == b].std() for b in used])
    fit_x = np.linspace(x.min(), x.max(), 101)
    tau1, tau2, offset = float(coef[1]), float(coef[2]), float(coef[0])
    return TransmissionMeasurement(
        x_mm=x, angle_rad=angle, source=source, sources=tuple(t.path for t in tracks),
        bin_x_mm=bin_x, bin_mean_rad=bin_mean, bin_std_rad=bin_std, bin_count=counts[used],
        slope_rad_per_mm=np.gradient(bin_mean, bin_x), tau1=tau1, tau2=tau2, offset_rad=offset,
        tau1_se=float(se[1]), tau2_se=float(se[2]), offset_se=float(se[0]),
        residual_rms_rad=float(np.sqrt(np.mean(resid**2))), x_limit_mm=float(x_limit_mm),
        sign=sign, fit_x_mm=fit_x, fit_tau_rad=offset + tau1 * fit_x + tau2 * fit_x**3 / 3,
        fit_slope_rad_per_mm=tau1 + tau2 * fit_x**2, report=tuple(report),
    )  # fmt: skip


def load_transmission_measurement(
    paths: Sequence[str | Path], **options: float | str
) -> TransmissionMeasurement:
    """Load poke files and compute the measured transmission.

    Parameters
    ----------
    paths : sequence of str or Path
        Poke CSV files.
    **options
        Passed to :func:`transmission_from_poke` (``x_limit_mm``, ``bin_width_mm``,
        ``x0_tolerance_mm``, ``orientation``).

    Returns
    -------
    TransmissionMeasurement
        See :func:`transmission_from_poke`.
    """
    return transmission_from_poke([load_poke(p) for p in paths], **options)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------------------------
# Is a recording a slow poke? Per-file fits and a bootstrap over files (the `transmission` CLI).

#: A turning point of the actuator displacement counts once the travel reverses by this fraction
#: of the file's whole range (hysteresis, so tracking noise does not count as a reversal).
REVERSAL_FRACTION = 0.25
#: A slow poke goes out and back (one reversal), or through both sides (two); more is cycling.
MAX_REVERSALS = 2


@dataclass(frozen=True)
class PokeCheck:
    """Whether a recording is a quasi-static poke.

    Attributes
    ----------
    path : str
        The file.
    reversals : int
        Turning points of the actuator displacement (hysteresis :data:`REVERSAL_FRACTION`).
    range_mm : float
        Range of the actuator displacement [mm].
    quasi_static : bool
        At most :data:`MAX_REVERSALS` reversals: a slow push out and back, not a cycling drive.
    reason : str
        Why not, if not.
    """

    path: str
    reversals: int
    range_mm: float
    quasi_static: bool
    reason: str = ""


def count_reversals(x: FloatArray, fraction: float = REVERSAL_FRACTION) -> int:
    """Turning points of ``x`` whose reversal exceeds ``fraction`` of its range."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size < 3 or np.ptp(x) == 0:
        return 0
    h = fraction * float(np.ptp(x))
    count, direction, extreme = 0, 0, x[0]
    for v in x[1:]:
        if direction == 0:  # not yet moved clearly away from the start
            if abs(v - extreme) > h:
                direction, extreme = (1 if v > extreme else -1), v
        elif direction * (v - extreme) > 0:  # still travelling the same way
            extreme = v
        elif direction * (extreme - v) > h:  # turned back by more than h
            count += 1
            direction, extreme = -direction, v
    return count


def check_poke(track: MarkerTrack) -> PokeCheck:
    """Classify a poke recording as quasi-static or not (see :class:`PokeCheck`)."""
    x, _ = poke_curve(track)
    n = count_reversals(x)
    finite = x[np.isfinite(x)]
    span = float(np.ptp(finite)) if finite.size else 0.0
    ok = n <= MAX_REVERSALS
    reason = "" if ok else (
        f"the actuator reverses {n} times ({n / 2:g} cycles): a dynamic, cycling recording, "
        "not a slow poke"
    )  # fmt: skip
    if not span > 0:  # an all-zero (or constant) recording: nothing was poked
        ok = False
        reason = (
            "the actuator tip does not move (displacement range 0 mm): an empty or all-zero "
            "recording, not a poke"
        )
    return PokeCheck(track.path, n, span, ok, reason)


def _fit(x: FloatArray, angle: FloatArray, source: NDArray[np.int64]) -> tuple[float, float]:
    """tau1, tau2 of ``angle = offset_file + tau1 x + tau2 x^3 / 3`` (one offset per source)."""
    _, inv = np.unique(source, return_inverse=True)
    basis = np.column_stack([np.eye(inv.max() + 1)[inv], x, x**3 / 3])
    coef, *_ = np.linalg.lstsq(basis, angle, rcond=None)
    return float(coef[-2]), float(coef[-1])


@dataclass(frozen=True)
class TransmissionFit:
    """tau1, tau2 with intervals that reflect the variation between recordings.

    Attributes
    ----------
    tau1, tau2 : float
        Pooled fit over the quasi-static files, one offset per file [rad/mm], [rad/mm^3].
    tau1_ci, tau2_ci : tuple of float
        95 % percentile intervals of the bootstrap [same units].
    bootstrap : str
        ``"files"`` (files resampled with replacement, each keeps its frames) or ``"blocks"``
        (within each file, blocks of consecutive frames resampled: used with one file).
    n_boot : int
        Bootstrap resamples.
    tau1_se_frames, tau2_se_frames : float
        Standard errors that treat every frame as independent (too small: frames of a poke are
        correlated), for comparison.
    per_file : list of dict
        ``path``, ``quasi_static``, ``reversals``, ``range_mm``, ``n_points`` and, for a file
        with enough frames, its own ``tau1``, ``tau2`` (with frame standard errors).
    excluded : tuple of str
        Files left out of the pooled fit (not quasi-static).
    measurement : TransmissionMeasurement
        The pooled measurement (binned curve, slope) of the files used.
    """

    tau1: float
    tau2: float
    tau1_ci: tuple[float, float]
    tau2_ci: tuple[float, float]
    bootstrap: str
    n_boot: int
    tau1_se_frames: float
    tau2_se_frames: float
    per_file: list[dict]
    excluded: tuple[str, ...]
    measurement: TransmissionMeasurement


#: Most bootstrap resamples drawn without ``--yes`` (50 times the default 2000; each takes about
#: 0.1 ms, so 1e8 would run for hours).
MAX_BOOT = 100_000


def check_boot_count(n_boot: int, where: str = "--boot", announce: bool = True) -> None:
    """Announce a large bootstrap (with ``announce``) and refuse one above :data:`MAX_BOOT`
    unless ``--yes`` (:func:`~templatedesign.errors.check_work_size`)."""
    from ...errors import check_work_size

    check_work_size(
        "bootstrap resamples",
        n_boot,
        MAX_BOOT,
        where=where,
        announce_above=MAX_BOOT / 5 if announce else math.inf,
        fix="give fewer (the default is 2000)",
    )


def fit_transmission(
    tracks: Sequence[MarkerTrack],
    *,
    x_limit_mm: float = 0.2,
    n_boot: int = 2000,
    block_frames: int = 10,
    seed: int = 0,
) -> TransmissionFit:
    """Fit tau1, tau2 to poke recordings with a bootstrap over files (or frame blocks).

    Recordings that are not quasi-static (:func:`check_poke`) are reported and left out. With
    two or more files left, the interval resamples whole files; with one, blocks of
    ``block_frames`` consecutive frames.

    Raises
    ------
    ValueError
        If no quasi-static recording is left, or too few frames to fit.
    """
    check_boot_count(n_boot, "n_boot", announce=False)  # the command line said it already
    checks = [check_poke(t) for t in tracks]
    used = [t for t, c in zip(tracks, checks, strict=True) if c.quasi_static]
    if not used:
        raise ValueError(
            "no quasi-static poke among the files: " + "; ".join(
                f"{Path(c.path).name}: {c.reason}" for c in checks
            )
        )  # fmt: skip
    m = transmission_from_poke(used, x_limit_mm=x_limit_mm, offsets="per-file")
    per_file = []
    for t, c in zip(tracks, checks, strict=True):
        d = {"path": t.path, "quasi_static": c.quasi_static, "reversals": c.reversals,
             "range_mm": c.range_mm}  # fmt: skip
        if not c.quasi_static:
            d["reason"] = c.reason
        try:
            f = transmission_from_poke([t], x_limit_mm=x_limit_mm)
            d.update(n_points=f.n_points, tau1=f.tau1, tau2=f.tau2, tau1_se_frames=f.tau1_se,
                     tau2_se_frames=f.tau2_se)  # fmt: skip
        except ValueError as exc:
            d["fit_error"] = str(exc)
        per_file.append(d)
    rng = np.random.default_rng(seed)
    files = [np.flatnonzero(m.source == i) for i in range(len(used))]
    boot = np.empty((n_boot, 2))
    method = "files" if len(used) >= 2 else "blocks"
    for b in range(n_boot):
        if method == "files":
            pick = rng.integers(0, len(used), len(used))
            idx = [files[i] for i in pick]
            src = [np.full(len(files[i]), k) for k, i in enumerate(pick)]
        else:
            idx, src = [], []
            for k, fi in enumerate(files):
                nb = max(1, len(fi) // block_frames)
                starts = rng.integers(0, max(1, len(fi) - block_frames + 1), nb)
                idx += [fi[s : s + block_frames] for s in starts]
                src += [np.full(len(fi[s : s + block_frames]), k) for s in starts]
        ii, ss = np.concatenate(idx), np.concatenate(src)
        boot[b] = _fit(m.x_mm[ii], m.angle_rad[ii], ss)
    lo, hi = np.percentile(boot, [2.5, 97.5], axis=0)
    return TransmissionFit(
        tau1=m.tau1, tau2=m.tau2, tau1_ci=(float(lo[0]), float(hi[0])),
        tau2_ci=(float(lo[1]), float(hi[1])), bootstrap=method, n_boot=int(n_boot),
        tau1_se_frames=m.tau1_se, tau2_se_frames=m.tau2_se, per_file=per_file,
        excluded=tuple(c.path for c in checks if not c.quasi_static), measurement=m,
    )  # fmt: skip
