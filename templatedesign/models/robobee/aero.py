"""Replaceable quasi-steady aerodynamic coefficient models.

An aerodynamic model maps the angle of attack alpha [rad] to lift and drag coefficients as SymPy
expressions. The wing model multiplies them by the blade-element force magnitude
(1/2) rho dphi^2 A_w L_w^2 r2^2 (no wind, paper Sec. III-B.2).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import sympy as sp

__all__ = ["AeroModel", "SinusoidalCoefficients"]


class AeroModel(ABC):
    """Base class of quasi-steady coefficient models."""

    @abstractmethod
    def coefficients(self, alpha: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
        """Return ``(C_L, C_D)`` at angle of attack ``alpha`` [rad]."""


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
