"""Kinematics of the offset slider-crank transmission: loop closure, slope, EMA, poses, Taylor series.

The model and its conventions are described in :mod:`templatedesign.models.robobee.mechanism`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "Linkage",
    "LinksLike",
    "LinkagePose",
    "TaylorCoefficients",
    "PAPER_LINKAGE",
    "linkage_tau",
    "linkage_dtau_dx",
    "linkage_ema",
    "linkage_pose",
    "taylor_coefficients",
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
