"""Cubic fits of a linkage over the stroke, analysis against a target, and synthesis of link lengths."""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from .linkage import (
    Linkage,
    LinksLike,
    TaylorCoefficients,
    _closure,
    _lengths,
    _min_transmission_angle_deg,
    linkage_dtau_dx,
    taylor_coefficients,
)

__all__ = ["CubicFit", "LinkageResult", "fit_cubic", "analyse_linkage", "synthesize_linkage"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CubicFit:
    """Least-squares fit ``dtau/dx ~ tau1 + 2 c2 x + tau2 x^2`` over the stroke.

    Attributes
    ----------
    tau1, tau2, c2 : float
        Coefficients of ``tau = tau1 x + c2 x^2 + tau2 x^3/3`` [rad/mm], [rad/mm^3], [rad/mm^2].
    qact_max_mm : float
        Half-width of the fitted stroke [mm].
    """

    tau1: float
    tau2: float
    c2: float
    qact_max_mm: float


@dataclass(frozen=True)
class LinkageResult:
    """A linkage compared with a target cubic transmission over the stroke.

    Attributes
    ----------
    links : Linkage
        Link lengths [mm].
    target_tau1, target_tau2 : float
        Target cubic ``tau1 x + tau2 x^3/3`` [rad/mm], [rad/mm^3].
    qact_max_mm : float
        Stroke half-width [mm].
    taylor : TaylorCoefficients
        Taylor coefficients of the linkage at x = 0.
    fit : CubicFit
        Least-squares cubic of the linkage's slope over the stroke.
    max_rel_ema_error : float
        ``max |EMA_linkage / EMA_target - 1|`` over the stroke [-].
    min_transmission_angle_deg : float
        Smallest angle between coupler and crank over the stroke [deg] (90 is ideal).
    x_mm, dtau_dx, dtau_dx_target, dtau_dx_linear : ndarray
        Stroke grid [mm] and the slopes [rad/mm] of the linkage, the target cubic and the linear
        transmission ``tau1`` on it.
    success, status, message : bool, str, str
        Whether the requirement was met (synthesis: EMA error within tolerance); ``"converged"``,
        ``"tolerance_not_met"`` or ``"analysed"``; what happened and, on failure, what to try.
    method : str
        ``"synthesis"`` or ``"analysis"``.
    n_starts, nfev : int
        Optimiser starts (0 for an analysis) and total residual evaluations.
    """

    links: Linkage
    target_tau1: float
    target_tau2: float
    qact_max_mm: float
    taylor: TaylorCoefficients
    fit: CubicFit
    max_rel_ema_error: float
    min_transmission_angle_deg: float
    x_mm: FloatArray
    dtau_dx: FloatArray
    dtau_dx_target: FloatArray
    dtau_dx_linear: FloatArray
    success: bool
    status: str
    message: str
    method: str
    n_starts: int = 0
    nfev: int = 0

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready summary (no arrays)."""
        return {
            "method": self.method,
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "links_mm": {"l1": self.links.l1, "l2": self.links.l2, "l3": self.links.l3},
            "target": {"tau1": self.target_tau1, "tau2": self.target_tau2},
            "qact_max_mm": self.qact_max_mm,
            "taylor": dataclasses.asdict(self.taylor),
            "fit": {"tau1": self.fit.tau1, "tau2": self.fit.tau2, "c2": self.fit.c2},
            "max_rel_ema_error": self.max_rel_ema_error,
            "min_transmission_angle_deg": self.min_transmission_angle_deg,
            "n_starts": self.n_starts,
            "nfev": self.nfev,
        }


def _stroke_grid(qact_max_mm: float, n_grid: int) -> FloatArray:
    if not qact_max_mm > 0:
        raise ValueError(f"qact_max_mm must be positive, got {qact_max_mm!r}")
    if n_grid < 5:
        raise ValueError(f"n_grid must be at least 5, got {n_grid!r}")
    return np.linspace(-qact_max_mm, qact_max_mm, n_grid)


def fit_cubic(links: LinksLike, *, qact_max_mm: float = 0.3, n_grid: int = 61) -> CubicFit:
    """Least-squares cubic of the linkage's slope over the stroke.

    Fits ``dtau/dx ~ tau1 + 2 c2 x + tau2 x^2`` on a uniform grid over ``|x| <= qact_max_mm``.

    Parameters
    ----------
    links : Linkage or tuple of float
        Link lengths ``(l1, l2, l3)`` [mm].
    qact_max_mm : float, optional
        Stroke half-width [mm].
    n_grid : int, optional
        Number of grid points.

    Returns
    -------
    CubicFit
        The fitted coefficients.
    """
    x = _stroke_grid(qact_max_mm, n_grid)
    basis = np.stack([np.ones_like(x), 2.0 * x, x**2], axis=1)
    coef, *_ = np.linalg.lstsq(basis, linkage_dtau_dx(links, x), rcond=None)
    return CubicFit(
        tau1=float(coef[0]), tau2=float(coef[2]), c2=float(coef[1]), qact_max_mm=qact_max_mm
    )


def _build_result(
    links: Linkage, tau1: float, tau2: float, qact_max_mm: float, n_grid: int, **meta: Any
) -> LinkageResult:
    x = _stroke_grid(qact_max_mm, n_grid)
    slope = linkage_dtau_dx(links, x)
    target = tau1 + tau2 * x**2
    return LinkageResult(
        links=links, target_tau1=float(tau1), target_tau2=float(tau2),
        qact_max_mm=float(qact_max_mm), taylor=taylor_coefficients(links),
        fit=fit_cubic(links, qact_max_mm=qact_max_mm, n_grid=n_grid),
        max_rel_ema_error=float(np.max(np.abs(target / slope - 1.0))),
        min_transmission_angle_deg=_min_transmission_angle_deg(links.as_tuple(), x),
        x_mm=x, dtau_dx=slope, dtau_dx_target=target, dtau_dx_linear=np.full_like(x, tau1),
        **meta,
    )  # fmt: skip


def analyse_linkage(
    links: LinksLike,
    *,
    tau1: float | None = None,
    tau2: float | None = None,
    qact_max_mm: float = 0.3,
    n_grid: int = 61,
) -> LinkageResult:
    """Kinematics of given links against a target cubic over the stroke.

    Parameters
    ----------
    links : Linkage or tuple of float
        Link lengths ``(l1, l2, l3)`` [mm].
    tau1, tau2 : float, optional
        Target cubic [rad/mm], [rad/mm^3]. Both or neither; if neither, the linkage's own
        least-squares cubic over the stroke is the target.
    qact_max_mm : float, optional
        Stroke half-width [mm].
    n_grid : int, optional
        Number of grid points on the stroke.

    Returns
    -------
    LinkageResult
        With ``method="analysis"``.

    Raises
    ------
    ValueError
        If the linkage does not assemble over the stroke or only one target coefficient is given.
    """
    if not isinstance(links, Linkage):
        links = Linkage(*_lengths(links))
    if (tau1 is None) != (tau2 is None):
        raise ValueError("give both tau1 and tau2 as the target, or neither")
    own = tau1 is None
    if own:
        fit = fit_cubic(links, qact_max_mm=qact_max_mm, n_grid=n_grid)
        tau1, tau2 = fit.tau1, fit.tau2
    assert tau1 is not None and tau2 is not None
    what = "its own least-squares cubic" if own else f"tau1={tau1:g}, tau2={tau2:g}"
    message = f"analysed the given links against {what} over |x| <= {qact_max_mm:g} mm"
    return _build_result(
        links, tau1, tau2, qact_max_mm, n_grid, success=True, status="analysed", message=message,
        method="analysis",
    )  # fmt: skip


def _residuals(p: FloatArray, x: FloatArray, target: FloatArray) -> FloatArray:
    """Relative slope error on the grid; a large smooth penalty where the linkage breaks."""
    l1, l2, l3 = (float(v) for v in p)
    reach = l2**2 - (l1 - l3) ** 2
    if reach <= 1e-12:
        return np.full_like(x, 10.0 + 100.0 * (1e-12 - reach))
    _, d2, cos_gamma = _closure(x, l1, l2, l3)
    bad = np.abs(cos_gamma) >= 1.0 - 1e-9
    if np.any(bad):
        excess = np.maximum(np.abs(cos_gamma) - (1.0 - 1e-9), 0.0)
        return 10.0 + 100.0 * excess
    return linkage_dtau_dx((l1, l2, l3), x) / target - 1.0


def synthesize_linkage(
    tau1: float,
    tau2: float,
    *,
    qact_max_mm: float = 0.3,
    bounds_mm: tuple[float, float] = (0.2, 2.0),
    n_starts: int = 8,
    seed: int = 0,
    n_grid: int = 61,
    ema_tolerance: float = 0.05,
) -> LinkageResult:
    """Link lengths whose slope best matches ``tau1 + tau2 x^2`` over the stroke.

    Minimises the squared relative error of dtau/dx on a uniform grid over
    ``|x| <= qact_max_mm`` with :func:`scipy.optimize.least_squares` (trust-region reflective,
    box bounds), from an informed start (``l3 = 1/tau1``, ``l1 = l3``, ``l2 = 1`` mm, clipped to
    the bounds) and ``n_starts - 1`` random starts that assemble over the stroke; the best is kept.

    Parameters
    ----------
    tau1, tau2 : float
        Target coefficients [rad/mm] (> 0), [rad/mm^3] (paper convention ``tau2 x^3 / 3``).
    qact_max_mm : float, optional
        Stroke half-width [mm].
    bounds_mm : tuple of float, optional
        Manufacturable range ``(min, max)`` of every link length [mm].
    n_starts, seed : int, optional
        Number of optimiser starts; seed of the random ones.
    n_grid : int, optional
        Number of grid points on the stroke.
    ema_tolerance : float, optional
        Largest acceptable ``max |EMA / EMA_target - 1|`` for ``success`` [-].

    Returns
    -------
    LinkageResult
        With ``method="synthesis"``. If the tolerance is not met, ``success`` is False and a
        warning says what to try.

    Raises
    ------
    ValueError
        For a non-positive tau1, a target slope that vanishes on the stroke, or bad bounds.
    """
    if not tau1 > 0:
        raise ValueError(f"tau1 must be positive, got {tau1!r}")
    lo, hi = (float(b) for b in bounds_mm)
    if not 0 < lo < hi:
        raise ValueError(f"bounds_mm must satisfy 0 < min < max, got {bounds_mm!r}")
    if n_starts < 1:
        raise ValueError(f"n_starts must be at least 1, got {n_starts!r}")
    x = _stroke_grid(qact_max_mm, n_grid)
    target = tau1 + tau2 * x**2
    if np.any(target <= 0):
        raise ValueError(
            f"the target slope tau1 + tau2 x^2 is not positive over |x| <= {qact_max_mm} mm"
        )
    rng = np.random.default_rng(seed)
    l3_guess = float(np.clip(1.0 / tau1, lo, hi))
    starts = [np.array([l3_guess, float(np.clip(1.0, lo, hi)), l3_guess])]
    attempts = 0
    while len(starts) < n_starts and attempts < 200 * n_starts:
        attempts += 1
        p0 = rng.uniform(lo, hi, size=3)
        if np.all(np.abs(_residuals(p0, x, target)) < 10.0):
            starts.append(p0)
    best = None
    nfev = 0
    for p0 in starts:
        sol = least_squares(
            _residuals, p0, bounds=([lo] * 3, [hi] * 3), args=(x, target), x_scale=0.5
        )
        nfev += int(sol.nfev)
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None
    links = Linkage(*(float(v) for v in best.x))
    feasible = bool(np.all(np.abs(best.fun) < 10.0))
    if feasible:
        result = _build_result(
            links, tau1, tau2, qact_max_mm, n_grid, success=True, status="converged",
            message="", method="synthesis", n_starts=len(starts), nfev=nfev,
        )  # fmt: skip
        err = result.max_rel_ema_error
        ok = err <= ema_tolerance
    else:
        err, ok = float("inf"), False
    if ok:
        message = (
            f"best of {len(starts)} starts: maximum EMA error {100 * err:.2f} % over "
            f"|x| <= {qact_max_mm:g} mm (tolerance {100 * ema_tolerance:g} %)"
        )
        return dataclasses.replace(result, message=message)
    advice = "try wider bounds_mm, more n_starts, a smaller qact_max_mm or a smaller tau2/tau1"
    if not feasible:
        raise ValueError(
            f"no linkage within [{lo:g}, {hi:g}] mm assembles over |x| <= {qact_max_mm:g} mm "
            f"for tau1={tau1:g}: the crank would have to be shorter than the stroke; {advice}"
        )
    message = (
        f"no linkage within [{lo:g}, {hi:g}] mm matches tau1={tau1:g}, tau2={tau2:g} to "
        f"{100 * ema_tolerance:g} % in EMA over |x| <= {qact_max_mm:g} mm "
        f"(best {100 * err:.2f} %); {advice}"
    )
    warnings.warn(message, RuntimeWarning, stacklevel=2)
    return dataclasses.replace(result, success=False, status="tolerance_not_met", message=message)
