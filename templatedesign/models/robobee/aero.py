"""The quasi-steady aerodynamics of the wing: replaceable coefficient models and the lift formula.

An aerodynamic model maps the angle of attack alpha [rad] to lift and drag coefficients as SymPy
expressions. :func:`quasi_steady_forces` multiplies them by the blade-element force magnitude
(1/2) rho dphi^2 A_w L_w^2 r2^2 (no wind, paper Sec. III-B.2). It is the one formula of the lift:
the wing model builds its ``lift`` output with it (symbolically) and the paper's Fig. 6 estimate
from measured kinematics evaluates it (numerically,
:func:`~templatedesign.models.robobee.kinematics.predict_lift_power`), so a change of aerodynamic
model changes both.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import sympy as sp

__all__ = ["AeroModel", "SinusoidalCoefficients", "DEFAULT_AERO", "quasi_steady_forces"]


class AeroModel(ABC):
    """Base class of quasi-steady coefficient models."""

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

    CLmax: float = 1.8
    CDmax: float = 3.4
    CD0: float = 0.4

    def coefficients(self, alpha: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        CL = self.CLmax * sp.sin(2 * alpha)
        CD = (self.CDmax + self.CD0) / 2 - (self.CDmax - self.CD0) / 2 * sp.cos(2 * alpha)
        return CL, CD

    def describe(self) -> str:
        return f"C_L = {self.CLmax:g} sin 2 alpha"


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
    ``(1/2) rho dphi^2 A_w L_w^2 r2^2 C_D(alpha)`` (it opposes the stroke).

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
