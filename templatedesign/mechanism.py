"""Planar model of the RoboBee-style transmission and synthesis of its link lengths.

The RoboBee transmission turns the nearly straight motion of the piezoelectric actuator's tip
into rotation of the wing through a slider-crank-like linkage (paper Sec. IV-B.1). We model it as
an **offset slider-crank** seen from above (lengths [mm], angles [rad])::

        y
        ^        C (crank tip)              P (actuator tip)
        |        o--------------------------o------>  x      line of motion y = l1
        |       /          coupler l2
        |      / crank l3
        |     /  (rigid with the wing)
        +----o-------------------------------------->
             O (wing axis)

- the wing axis O is the origin; the crank of length ``l3`` is rigid with the wing and its tip is
  ``C = l3 (sin phi, cos phi)``: the stroke angle ``phi`` is measured clockwise from +y;
- the actuator tip ``P = (s0 + x, l1)`` moves on the straight line ``y = l1`` (``l1`` is the
  perpendicular distance between the actuator's line of motion and the wing axis); ``x`` is the
  actuator displacement;
- a coupler of length ``l2`` joins P and C.

The configuration at ``x = 0`` is the mid-stroke one, with the crank perpendicular to the line of
motion (``phi = 0``); then ``s0 = sqrt(l2^2 - (l1 - l3)^2)``. It is symmetric when ``l1 = l3``
(the coupler then lies along the line of motion); otherwise the coupler is tilted and the
transmission function ``tau(x) = phi`` picks up even terms. The loop closure is closed-form: with
``s = s0 + x`` and ``d = |OP| = sqrt(s^2 + l1^2)``::

    tau(x) = atan2(s, l1) - arccos((l3^2 + d^2 - l2^2) / (2 l3 d))

To the orders kept by :func:`taylor_coefficients` (``tau = tau1 x + c2 x^2 + tau2 x^3/3 + c4 x^4``),
``tau1 = 1 / l3`` exactly, and ``tau2 = 1/(2 l3^3) + 3 (l1 - l3)^2 / (2 s0^2 l3^3)``: a short
crank gives a large transmission ratio and a growing EMA towards the stroke ends, an offset
``l1 != l3`` adds nonlinearity but also asymmetry (``c2 = (l3 - l1) / (2 s0 l3^2)``).

The paper's link lengths in this model
---------------------------------------
Taking the paper's ``l1 = 0.5, l2 = 0.8, l3 = 0.55`` mm as (offset, coupler, crank) gives, at
``x = 0``, ``tau1 = 1.818 rad/mm`` and ``tau2 = 3.04 rad/mm^3`` (even terms ``c2 = -0.104
rad/mm^2``, ``c4 = 0.686 rad/mm^4``). Over the stroke ``|x| <= 0.3`` mm the least-squares cubic of
the slope ``dtau/dx`` is ``tau1 = 1.81, tau2 = 3.76`` (of ``tau`` itself: ``1.81, 3.55``): the
higher-order terms of the linkage stiffen the slope near the stroke ends, so over the stroke it
behaves like the paper's ``tau1 = 1.8, tau2 = 3.6``. Its EMA deviates from that cubic's by at most
5.1 % over ±0.3 mm (at the stroke end ``x = +0.3`` mm; -1.0 % at mid-stroke, +1.0 % at
``x = -0.3`` mm: the asymmetry). The stroke is -33.1 deg to +33.0 deg over ±0.3 mm.
:func:`synthesize_linkage` for ``(1.8, 3.6)`` finds ``l1 = 0.50, l2 = 2.00`` (the upper bound: a
longer coupler is more symmetric), ``l3 = 0.55`` mm with a maximum EMA error of 2.1 %; with the
coupler limited to 0.8 mm it finds ``(0.499, 0.800, 0.554)`` mm, the paper's design (EMA error
3.5 %). See ``docs/mechanism.md``; the tests check these numbers.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

__all__ = [
    "Linkage",
    "LinkagePose",
    "TaylorCoefficients",
    "CubicFit",
    "LinkageResult",
    "PAPER_LINKAGE",
    "linkage_tau",
    "linkage_dtau_dx",
    "linkage_ema",
    "linkage_pose",
    "taylor_coefficients",
    "fit_cubic",
    "analyse_linkage",
    "synthesize_linkage",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Linkage:
    """Link lengths of the offset slider-crank (see the module docstring).

    Parameters
    ----------
    l1 : float
        Perpendicular distance between the actuator tip's line of motion and the wing axis [mm].
    l2 : float
        Coupler length, actuator tip to crank tip [mm].
    l3 : float
        Crank length, wing axis to crank tip [mm].
    """

    l1: float
    l2: float
    l3: float

    def __post_init__(self) -> None:
        for name in ("l1", "l2", "l3"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"link length {name} must be positive and finite, got {value!r}")
        if self.l2 <= abs(self.l1 - self.l3):
            raise ValueError(
                f"coupler l2 = {self.l2} mm cannot reach: the mid-stroke configuration needs "
                f"l2 > |l1 - l3| = {abs(self.l1 - self.l3):.4g} mm"
            )

    @property
    def s0(self) -> float:
        """Position of the actuator tip along its line at mid-stroke [mm]."""
        return float(np.sqrt(self.l2**2 - (self.l1 - self.l3) ** 2))

    def as_tuple(self) -> tuple[float, float, float]:
        """The lengths ``(l1, l2, l3)`` [mm]."""
        return (self.l1, self.l2, self.l3)


LinksLike = Linkage | tuple[float, float, float]

#: The paper's link lengths (Sec. IV-B.1), read as (offset, coupler, crank) in this model.
PAPER_LINKAGE = Linkage(0.5, 0.8, 0.55)


@dataclass(frozen=True)
class LinkagePose:
    """Joint positions of the linkage at a set of actuator displacements.

    Attributes
    ----------
    x_mm, phi : ndarray, shape (n,)
        Actuator displacements [mm] and stroke angles tau(x) [rad].
    wing_axis : ndarray, shape (2,)
        Wing axis O [mm] (the origin).
    crank_tip, actuator_tip : ndarray, shape (n, 2)
        Crank tip C and actuator tip P [mm].
    """

    x_mm: FloatArray
    wing_axis: FloatArray
    crank_tip: FloatArray
    actuator_tip: FloatArray
    phi: FloatArray


@dataclass(frozen=True)
class TaylorCoefficients:
    """Coefficients of ``tau(x) = tau1 x + c2 x^2 + tau2 x^3 / 3 + c4 x^4 + O(x^5)`` at x = 0.

    Attributes
    ----------
    tau1, tau2 : float
        Linear [rad/mm] and cubic [rad/mm^3] coefficients in the paper's convention (eq. 4).
    c2, c4 : float
        Even (asymmetry) coefficients [rad/mm^2], [rad/mm^4].
    """

    tau1: float
    tau2: float
    c2: float
    c4: float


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


def _lengths(links: LinksLike) -> tuple[float, float, float]:
    if isinstance(links, Linkage):
        return links.as_tuple()
    l1, l2, l3 = (float(v) for v in links)
    return l1, l2, l3


def _closure(x: FloatArray, l1: float, l2: float, l3: float):
    """s, d^2, cos(gamma) of the loop closure (NaN-free; validity checked by callers)."""
    s0 = np.sqrt(max(l2**2 - (l1 - l3) ** 2, 0.0))
    s = s0 + x
    d2 = s**2 + l1**2
    cos_gamma = (l3**2 + d2 - l2**2) / (2.0 * l3 * np.sqrt(d2))
    return s, d2, cos_gamma


def _check_assembles(cos_gamma: FloatArray, links: tuple[float, float, float]) -> None:
    if not np.all(np.abs(cos_gamma) < 1.0):
        raise ValueError(
            f"linkage {links} mm does not assemble over the requested actuator positions "
            "(the coupler cannot reach the crank, or the crank passes a dead point); "
            "use a longer crank l3 or a smaller stroke"
        )


def linkage_tau(links: LinksLike, x: ArrayLike) -> FloatArray:
    """Stroke angle tau(x) of the linkage (exact loop closure, vectorised).

    Parameters
    ----------
    links : Linkage or tuple of float
        Link lengths ``(l1, l2, l3)`` [mm].
    x : array_like
        Actuator displacement [mm].

    Returns
    -------
    ndarray
        Stroke angle [rad], zero at x = 0.

    Raises
    ------
    ValueError
        If the linkage does not assemble at some x.
    """
    l1, l2, l3 = _lengths(links)
    x = np.asarray(x, dtype=float)
    s, d2, cos_gamma = _closure(x, l1, l2, l3)
    _check_assembles(cos_gamma, (l1, l2, l3))
    return np.arctan2(s, l1) - np.arccos(cos_gamma)


def linkage_dtau_dx(links: LinksLike, x: ArrayLike) -> FloatArray:
    """Instantaneous transmission ratio dtau/dx of the linkage (closed form).

    Parameters
    ----------
    links : Linkage or tuple of float
        Link lengths ``(l1, l2, l3)`` [mm].
    x : array_like
        Actuator displacement [mm].

    Returns
    -------
    ndarray
        dtau/dx [rad/mm].
    """
    l1, l2, l3 = _lengths(links)
    x = np.asarray(x, dtype=float)
    s, d2, cos_gamma = _closure(x, l1, l2, l3)
    _check_assembles(cos_gamma, (l1, l2, l3))
    sin_gamma = np.sqrt(1.0 - cos_gamma**2)
    d = np.sqrt(d2)
    return l1 / d2 + (d2 - l3**2 + l2**2) / (2.0 * l3 * d2) * (s / d) / sin_gamma


def linkage_ema(links: LinksLike, x: ArrayLike) -> FloatArray:
    """Effective mechanical advantage 1 / (dtau/dx) [mm/rad] along the stroke.

    Parameters
    ----------
    links : Linkage or tuple of float
        Link lengths ``(l1, l2, l3)`` [mm].
    x : array_like
        Actuator displacement [mm].

    Returns
    -------
    ndarray
        EMA [mm/rad].
    """
    return 1.0 / linkage_dtau_dx(links, x)


def linkage_pose(links: LinksLike, x: ArrayLike) -> LinkagePose:
    """Joint positions at actuator displacements ``x``.

    Parameters
    ----------
    links : Linkage or tuple of float
        Link lengths ``(l1, l2, l3)`` [mm].
    x : array_like
        Actuator displacements [mm].

    Returns
    -------
    LinkagePose
        Wing axis, crank tip and actuator tip positions [mm] and the stroke angle [rad].
    """
    l1, l2, l3 = _lengths(links)
    x = np.atleast_1d(np.asarray(x, dtype=float))
    phi = linkage_tau((l1, l2, l3), x)
    s0 = np.sqrt(l2**2 - (l1 - l3) ** 2)
    crank_tip = l3 * np.stack([np.sin(phi), np.cos(phi)], axis=-1)
    actuator_tip = np.stack([s0 + x, np.full_like(x, l1)], axis=-1)
    return LinkagePose(
        x_mm=x, wing_axis=np.zeros(2), crank_tip=crank_tip, actuator_tip=actuator_tip, phi=phi
    )


def _min_transmission_angle_deg(links: tuple[float, float, float], x: FloatArray) -> float:
    pose = linkage_pose(links, x)
    crank = pose.crank_tip
    coupler = pose.actuator_tip - pose.crank_tip
    cos_mu = np.sum(crank * coupler, axis=1) / (
        np.linalg.norm(crank, axis=1) * np.linalg.norm(coupler, axis=1)
    )
    mu = np.degrees(np.arccos(np.clip(np.abs(cos_mu), 0.0, 1.0)))
    return float(np.min(mu))


def taylor_coefficients(links: LinksLike) -> TaylorCoefficients:
    """Taylor coefficients of tau(x) at x = 0, in closed form.

    The loop closure gives the actuator position as a function of the stroke angle,
    ``x(phi) = l3 sin(phi) + sqrt(l2^2 - (l1 - l3 cos(phi))^2) - s0``, whose series
    ``a1 phi + a2 phi^2 + a3 phi^3 + a4 phi^4`` (with ``k = l1 - l3``) has ``a1 = l3``,
    ``a2 = -k l3 / (2 s0)``, ``a3 = -l3 / 6`` and
    ``a4 = -(l3^2/4 - k l3/12) / (2 s0) - k^2 l3^2 / (8 s0^3)``; series reversion gives tau.

    Parameters
    ----------
    links : Linkage or tuple of float
        Link lengths ``(l1, l2, l3)`` [mm].

    Returns
    -------
    TaylorCoefficients
        ``tau1`` [rad/mm], ``tau2`` [rad/mm^3] (paper convention ``tau2 x^3 / 3``) and the even
        coefficients ``c2`` [rad/mm^2], ``c4`` [rad/mm^4].
    """
    l1, l2, l3 = _lengths(links)
    k = l1 - l3
    s0 = np.sqrt(l2**2 - k**2)
    a1 = l3
    a2 = -k * l3 / (2.0 * s0)
    a3 = -l3 / 6.0
    a4 = -(l3**2 / 4.0 - k * l3 / 12.0) / (2.0 * s0) - k**2 * l3**2 / (8.0 * s0**3)
    b1 = 1.0 / a1
    b2 = -a2 / a1**3
    b3 = (2.0 * a2**2 - a1 * a3) / a1**5
    b4 = (5.0 * a1 * a2 * a3 - a1**2 * a4 - 5.0 * a2**3) / a1**7
    return TaylorCoefficients(tau1=float(b1), tau2=float(3.0 * b3), c2=float(b2), c4=float(b4))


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
