"""The quasi-steady aerodynamics of the wing: replaceable models, their registry, the lift formula.

An aerodynamic model maps the angle of attack alpha [rad] to lift and drag coefficients as SymPy
expressions. :func:`quasi_steady_forces` multiplies them by the blade-element force magnitude
(1/2) rho dphi^2 A_w L_w^2 r2^2 (no wind, paper Sec. III-B.2). It is the one formula of the lift:
the wing model builds its ``lift`` output with it (symbolically) and the paper's Fig. 6 estimate
from measured kinematics evaluates it (numerically,
:func:`~templatedesign.models.robobee.kinematics.predict_lift_power`), so a change of aerodynamic
model changes both.

The models by name (``model.aero`` of a config, ``flapping_wing(preset, aero=NAME)``) are
:data:`~templatedesign.models.robobee.aero_choice.AERO_MODELS`: ``"sinusoidal"`` (:class:`SinusoidalCoefficients`, the default, the paper's),
``"dickinson1999"`` (:class:`Dickinson1999Coefficients`, the fitted curves of Dickinson, Lehmann
& Sane 1999) and ``"blade-element"``
(:class:`~templatedesign.models.robobee.blade_element.BladeElement`, Whitney & Wood 2010: strips,
rotational lift, added mass, rotational damping, a moving centre of pressure).

Angle of attack. The hinge angle psi is 0 with the chord hanging straight down; the angle between
the chord and the wing's velocity is ``alpha = pi/2 + sign(dphi) psi`` in [0, pi]: below pi/2
the membrane trails the spar, above it leads. A coefficient curve with the flat plate's symmetry
(``C_L(pi - alpha) = -C_L(alpha)``, ``C_D(pi - alpha) = C_D(alpha)``, :attr:`AeroModel.plate_symmetric`)
gives the same forces from ``alpha' = pi/2 - psi`` and the factor ``sign(-dphi)``, the paper's
form, which the sinusoidal model keeps. A fitted curve (Dickinson's is not odd about 0 or pi/2:
C_L(90 deg) = 0.10) is evaluated at ``alpha`` itself, written without a sign inside the
trigonometric functions as ``C(alpha) = E(psi) + sign(dphi) O(psi)``, E and O the even and odd
parts of ``C(pi/2 + psi)`` in psi (exact for sign(dphi) = +-1, and the force vanishes with dphi):
lift is upward in both half-strokes while the membrane trails, the forces are continuous in psi
and continuously differentiable in dphi. (Mirroring the curve onto [0, pi/2] with the sign of
psi instead would make the lift jump by 2 C_L(90 deg) q as psi crosses 0.)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import sympy as sp

if TYPE_CHECKING:
    from ...model.builder import ModelBuilder

__all__ = [
    "AeroModel",
    "DEFAULT_AERO",
    "Dickinson1999Coefficients",
    "SinusoidalCoefficients",
    "WingGeometry",
    "quasi_steady_forces",
    "stroke_coefficients",
]


@dataclass(frozen=True)
class WingGeometry:
    """What an aerodynamic model needs of the wing model it adds its forces to.

    Attributes
    ----------
    phi, psi : Coordinate
        The stroke and hinge coordinates (``.q``, ``.dq`` symbols) [rad, rad/ms].
    cbar, wing_length, wing_area : sympy.Expr
        Mean chord [mm], L_w [mm] and A_w [mm^2] of the design.
    constants : mapping of str to sympy.Symbol
        The wing's constant symbols by name (``rho_air``, ``r1``, ``r2``, ``r_cp``, ...).
    values : mapping of str to float
        Their values (e.g. to build a chord distribution from r1, r2).
    point : callable
        ``point(d, span)``: the position [mm] of the point d below the spar at span position
        ``span`` (default the centre of pressure r1 L_w), a function of q.
    frozen_point : sympy.Matrix or None
        The centre of pressure of the initial design (``frozen_aero_arms = 1``), else None.
    r2 : sympy.Expr or None
        The planform's second moment of area r^2 (the lumped wing's constant ``r2``, a function
        of ``rhat1`` for the beta planform); None: the constant ``r2``.
    cp_point : sympy.Matrix or None
        Where the planform puts the resultant of a quasi-steady force (the lumped wing's
        ``point(r_cp cbar, r1 L_w)``); None: that point.
    planform : Planform or None
        The wing's planform (:mod:`~templatedesign.models.robobee.planform`; its strip moments
        are floats, or SymPy functions of ``rhat1``); None: the lumped wing (a strip model takes
        the beta distribution of the constants r1, r2).
    """

    phi: Any
    psi: Any
    cbar: Any
    wing_length: Any
    wing_area: Any
    constants: Mapping[str, Any]
    values: Mapping[str, float]
    point: Callable[..., sp.Matrix]
    frozen_point: sp.Matrix | None = None
    r2: Any = None
    cp_point: sp.Matrix | None = None
    planform: Any = None


class AeroModel(ABC):
    """Base class of quasi-steady coefficient models.

    Attributes
    ----------
    plate_symmetric : bool
        Class attribute: the curves have the flat plate's symmetry about alpha = pi/2
        (C_L odd, C_D even); then the forces take the paper's form (module docstring).
    """

    plate_symmetric: ClassVar[bool] = False

    @abstractmethod
    def coefficients(self, alpha: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        """Return ``(C_L, C_D)`` at angle of attack ``alpha`` [rad]."""

    def evaluate(self, alpha: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(C_L, C_D)`` at the angles of attack ``alpha`` [rad] as arrays.

        The expressions of :meth:`coefficients`, evaluated with NumPy (no second formula).
        """
        fn = _numeric(self) if _hashable(self) else _lambdify(self)
        alpha = np.asarray(alpha, dtype=float)
        cl, cd = fn(alpha)
        return np.broadcast_to(cl, alpha.shape) * 1.0, np.broadcast_to(cd, alpha.shape) * 1.0

    def describe(self) -> str:
        """One line naming the model and its coefficients (for the assumptions of estimates)."""
        return repr(self)

    def declare(self, b: ModelBuilder, wing: WingGeometry) -> tuple[sp.Expr, sp.Expr]:
        """Add the aerodynamic forces to a wing model; return its ``(lift, drag)`` outputs [mN].

        A coefficient model's is one point force at the centre of pressure (spanwise r1 L_w,
        chordwise r_cp cbar, or the initial design's with ``frozen_aero_arms``), of the
        magnitude :func:`quasi_steady_forces`: the drag opposes the stroke, the lift is along +z.

        Parameters
        ----------
        b : ModelBuilder
            The wing's builder.
        wing : WingGeometry
            Its coordinates, geometry and constants.
        """
        C = wing.constants
        phi, psi = wing.phi, wing.psi
        lift, drag = quasi_steady_forces(
            phi.dq, psi.q, wing_area=wing.wing_area, wing_length=wing.wing_length,
            air_density=C["rho_air"], r2=C["r2"] if wing.r2 is None else wing.r2, aero=self,
        )  # fmt: skip
        drag_dir = sp.Matrix([sp.cos(phi.q), sp.sin(phi.q), 0])
        force = drag * sp.sign(phi.dq) * drag_dir + sp.Matrix([0, 0, lift])
        if wing.frozen_point is not None:
            b.point_force(wing.frozen_point, force)
        elif wing.cp_point is not None:
            b.point_force(wing.cp_point, force)
        else:
            b.point_force(wing.point(C["r_cp"] * wing.cbar), force)
        return lift, drag

    def cycle_lift(
        self,
        dphi: Any,
        psi: Any,
        dpsi: Any,
        *,
        wing_area: float,
        wing_length: float,
        air_density: float,
        r2: float,
        r1: float = 0.49,
    ) -> np.ndarray:
        """The lift [mN] along sampled kinematics, the same as the model's ``lift`` output.

        Parameters
        ----------
        dphi, psi, dpsi : array_like
            Stroke rate [rad/ms], hinge angle [rad] and hinge rate [rad/ms] (a coefficient model
            does not use the hinge rate).
        wing_area, wing_length, air_density, r2 : float
            A_w [mm^2], L_w [mm], rho [mg/mm^3], the second moment of area [-].
        r1 : float
            The first moment of area [-] (a strip model's chord distribution; not used here).
        """
        lift, _ = quasi_steady_forces(
            dphi, psi, wing_area=wing_area, wing_length=wing_length, air_density=air_density,
            r2=r2, aero=self,
        )  # fmt: skip
        return np.asarray(lift, dtype=float)


def _hashable(obj: object) -> bool:
    try:
        hash(obj)
    except TypeError:
        return False
    return True


def _lambdify(aero: AeroModel):
    a = sp.Symbol("alpha", real=True)
    return sp.lambdify(a, aero.coefficients(a), modules="numpy")


@lru_cache(maxsize=32)
def _numeric(aero: AeroModel):
    return _lambdify(aero)


@dataclass(frozen=True)
class SinusoidalCoefficients(AeroModel):
    """C_L = CLmax sin 2 alpha, C_D = (CDmax + CD0)/2 - (CDmax - CD0)/2 cos 2 alpha.

    Parameters
    ----------
    CLmax : float
        Peak lift coefficient [-] (1.8, Dickinson et al. fit used by the paper).
    CDmax : float
        Drag coefficient at alpha = 90 deg [-].
    CD0 : float
        Drag coefficient at alpha = 0 [-].
    """

    plate_symmetric: ClassVar[bool] = True

    CLmax: float = 1.8
    CDmax: float = 3.4
    CD0: float = 0.4

    def coefficients(self, alpha: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        CL = self.CLmax * sp.sin(2 * alpha)
        CD = (self.CDmax + self.CD0) / 2 - (self.CDmax - self.CD0) / 2 * sp.cos(2 * alpha)
        return CL, CD

    def describe(self) -> str:
        return f"C_L = {self.CLmax:g} sin 2 alpha"


@dataclass(frozen=True)
class Dickinson1999Coefficients(AeroModel):
    """The fitted translational coefficients of Dickinson, Lehmann & Sane (1999), alpha in degrees.

    ``C_L = CL0 + CL1 sin(a_L alpha - b_L)``, ``C_D = CD0 - CD1 cos(a_D alpha - b_D)`` with the
    published ``C_L = 0.225 + 1.58 sin(2.13 alpha - 7.20)``,
    ``C_D = 1.92 - 1.55 cos(2.04 alpha - 9.82)`` (Science 284:1954, alpha and the offsets in
    degrees). The fit covers alpha in [0, 90 deg]; beyond (membrane leading, near stroke
    reversal) the same curves continue (module docstring).

    Parameters
    ----------
    CL0, CL1, a_L, b_L_deg : float
        Lift curve: offset [-], amplitude [-], angle factor [-], phase [deg].
    CD0, CD1, a_D, b_D_deg : float
        Drag curve: offset [-], amplitude [-], angle factor [-], phase [deg].
    """

    CL0: float = 0.225
    CL1: float = 1.58
    a_L: float = 2.13
    b_L_deg: float = 7.20
    CD0: float = 1.92
    CD1: float = 1.55
    a_D: float = 2.04
    b_D_deg: float = 9.82

    def coefficients(self, alpha: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        deg = sp.pi / 180
        CL = self.CL0 + self.CL1 * sp.sin(self.a_L * alpha - self.b_L_deg * deg)
        CD = self.CD0 - self.CD1 * sp.cos(self.a_D * alpha - self.b_D_deg * deg)
        return CL, CD

    def describe(self) -> str:
        return (
            f"Dickinson 1999: C_L = {self.CL0:g} + {self.CL1:g} sin({self.a_L:g} alpha - "
            f"{self.b_L_deg:g} deg), C_D = {self.CD0:g} - {self.CD1:g} cos({self.a_D:g} alpha - "
            f"{self.b_D_deg:g} deg)"
        )


#: The aerodynamic model of the RoboBee wing unless one is given (the paper's).
DEFAULT_AERO: AeroModel = SinusoidalCoefficients()


def quasi_steady_forces(
    dphi: Any,
    psi: Any,
    *,
    wing_area: Any,
    wing_length: Any,
    air_density: Any,
    r2: Any,
    aero: AeroModel,
) -> tuple[Any, Any]:
    """Quasi-steady blade-element lift and drag magnitude at the centre of pressure.

    ``F_z = (1/2) rho dphi^2 A_w L_w^2 r2^2 C_L(alpha) sign(-dphi)`` with ``alpha = pi/2 - psi``
    (positive when the membrane trails the spar), and the drag magnitude
    ``(1/2) rho dphi^2 A_w L_w^2 r2^2 C_D(alpha)`` (it opposes the stroke), for a curve with the
    plate's symmetry; for another, ``F_z = (1/2) rho dphi^2 A_w L_w^2 r2^2 C_L(alpha)`` and
    the drag with ``C_D(alpha)``, ``alpha = pi/2 + sign(dphi) psi`` (the same for a symmetric one;
    module docstring).

    Works on SymPy expressions (the model's outputs and forces) and on NumPy arrays (estimates
    from measured kinematics): with any SymPy argument the result is symbolic.

    Parameters
    ----------
    dphi : sympy.Expr or array_like
        Stroke rate [rad/ms].
    psi : sympy.Expr or array_like
        Hinge angle [rad].
    wing_area, wing_length : sympy.Expr or float
        A_w [mm^2] and L_w [mm].
    air_density : sympy.Expr or float
        rho [mg/mm^3].
    r2 : sympy.Expr or float
        Dimensionless second moment of wing area.
    aero : AeroModel
        The coefficient model.

    Returns
    -------
    (lift, drag)
        Lift [mN] (signed, +z) and drag magnitude [mN].
    """
    symbolic = any(
        isinstance(v, sp.Basic) for v in (dphi, psi, wing_area, wing_length, air_density, r2)
    )
    if not aero.plate_symmetric:
        return _fitted_forces(dphi, psi, wing_area, wing_length, air_density, r2, aero, symbolic)
    if symbolic:
        alpha = sp.pi / 2 - psi
        CL, CD = aero.coefficients(alpha)
        sign = sp.sign(-dphi)
    else:
        dphi, psi = np.asarray(dphi, dtype=float), np.asarray(psi, dtype=float)
        CL, CD = aero.evaluate(np.pi / 2 - psi)
        sign = np.sign(-dphi)
    mag = air_density * dphi**2 * wing_area * wing_length**2 * r2**2 / 2
    return mag * CL * sign, mag * CD


def stroke_coefficients(aero: AeroModel, psi: sp.Expr, stroke_sign: sp.Expr):
    """``(C_L, C_D)`` at ``alpha = pi/2 + s psi`` written as ``E(psi) + s O(psi)`` (s = +-1).

    Parameters
    ----------
    aero : AeroModel
        The coefficient curves.
    psi : sympy.Expr
        Hinge angle [rad].
    stroke_sign : sympy.Expr
        sign(dphi).
    """
    up, down = aero.coefficients(sp.pi / 2 + psi), aero.coefficients(sp.pi / 2 - psi)
    return tuple((u + d) / 2 + stroke_sign * (u - d) / 2 for u, d in zip(up, down, strict=True))


def _fitted_forces(dphi, psi, wing_area, wing_length, air_density, r2, aero, symbolic):
    """Lift and drag of a curve without the plate's symmetry: alpha = pi/2 + sign(dphi) psi."""
    if symbolic:
        CL, CD = stroke_coefficients(aero, psi, sp.sign(dphi))
    else:
        dphi, psi = np.asarray(dphi, dtype=float), np.asarray(psi, dtype=float)
        CL, CD = aero.evaluate(np.pi / 2 + np.sign(dphi) * psi)
    mag = air_density * dphi**2 * wing_area * wing_length**2 * r2**2 / 2
    return mag * CL, mag * CD
