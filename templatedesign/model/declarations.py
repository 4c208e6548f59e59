"""Declarations a model is made of: coordinates, parameters, constants, actuators, constraints.

These are frozen value objects; a :class:`~templatedesign.model.builder.ModelBuilder` collects them and
:class:`~templatedesign.model.Model` derives the dynamics from them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import sympy as sp

__all__ = [
    "Actuator",
    "Constant",
    "ConstraintData",
    "Coordinate",
    "CubicTransmission",
    "DesignConstraint",
    "Output",
    "Parameter",
]


class _Ranged:
    """Admissible values: ``lower <= value <= upper`` and, if ``positive``, ``value > 0``."""

    name: str
    unit: str
    lower: float
    upper: float
    positive: bool
    description: str
    kind = "value"

    def check(self, value: float, where: str | None = None) -> None:
        """Raise :class:`~templatedesign.errors.ModelError` when ``value`` is not admissible."""
        from ..errors import ModelError

        v = float(value)
        bad = not math.isfinite(v) or not self.lower <= v <= self.upper
        bad = bad or (self.positive and v <= 0)
        if bad:
            span = f"[{self.lower:g}, {self.upper:g}]"
            need = "a positive number" if self.positive else "a finite number"
            if math.isfinite(self.lower) or math.isfinite(self.upper):
                need += f" in {span}"
            unit = f" [{self.unit}]" if self.unit else ""
            raise ModelError(
                f"{self.kind} {self.name} = {value}{unit} is not admissible",
                where=where or f"model.{self.name}",
                fix=f"give {need}" + (f" ({self.description})" if self.description else ""),
            )


@dataclass(frozen=True)
class Parameter:
    """A design parameter: a decision variable of the design problem.

    Parameters
    ----------
    name : str
        Identifier used in configs, results and tables.
    initial : float
        Initial (reference) design value [unit].
    lower, upper : float
        Default bounds [unit].
    unit : str
        Physical unit, for reports.
    scale : float
        Nominal magnitude; the solver sees ``value / scale``.
    description : str
        One line for tables and docs.
    operational : bool
        An operating condition rather than hardware (a drive setting): in a design for several
        operating points it takes a value per point, while the hardware is shared. The time
        scale is always operational.
    """

    name: str
    initial: float
    lower: float
    upper: float
    unit: str = ""
    scale: float = 1.0
    description: str = ""
    operational: bool = False

    @property
    def symbol(self) -> sp.Symbol:
        """The SymPy symbol of this parameter (positive unless its lower bound is below zero)."""
        return _param_symbol(self.name, self.lower >= 0)


@dataclass(frozen=True)
class Constant(_Ranged):
    """A named model constant.

    Parameters
    ----------
    name : str
        Identifier (overridable by name when the model is built).
    value : float
        Value [unit].
    unit : str
        Physical unit.
    runtime : bool
        If true the constant stays symbolic in the compiled functions and can be changed per
        solve without rebuilding (a CasADi parameter; use it for quantities a sweep varies).
        If false its value is baked into the derivation.
    description : str
        One line for docs.
    lower, upper : float
        Physically admissible values (inclusive); a value outside is a model error.
    positive : bool
        The value must be strictly positive (a mass, a density, a length).
    """

    name: str
    value: float
    unit: str = ""
    runtime: bool = False
    description: str = ""
    lower: float = -math.inf
    upper: float = math.inf
    positive: bool = False

    kind = "constant"

    @property
    def symbol(self) -> sp.Symbol:
        """The SymPy symbol of this constant."""
        return sp.Symbol(self.name, real=True)


@dataclass(frozen=True)
class Coordinate:
    """A generalised coordinate with its physical-time velocity and acceleration symbols.

    Parameters
    ----------
    name : str
        Identifier, e.g. ``"phi"``.
    unit : str
        Unit of the coordinate (``"rad"``, ``"mm"``).
    actuated : bool
        True when an actuator drives it through a transmission.
    """

    name: str
    unit: str = "rad"
    actuated: bool = False

    @property
    def q(self) -> sp.Symbol:
        """Position symbol [unit]."""
        return sp.Symbol(self.name, real=True)

    @property
    def dq(self) -> sp.Symbol:
        """Velocity symbol d q / dt [unit/ms]."""
        return sp.Symbol(f"d{self.name}", real=True)

    @property
    def ddq(self) -> sp.Symbol:
        """Acceleration symbol d^2 q / dt^2 [unit/ms^2]."""
        return sp.Symbol(f"dd{self.name}", real=True)

    @property
    def u(self) -> sp.Symbol:
        """Symbol of the actuator force [mN] driving this (actuated) coordinate, for outputs.

        In an output it stands for the actuated row of the effort (the force the actuator
        applies through the transmission, the NLP's ``u``); see
        :meth:`~templatedesign.model.builder.ModelBuilder.actuator_force`.
        """
        return sp.Symbol(f"u_{self.name}", real=True)


@dataclass(frozen=True)
class CubicTransmission:
    """Odd cubic transmission q_a = tau1 q_act + tau2 q_act^3 / 3 (paper eq. 4).

    Parameters
    ----------
    tau1 : str or float
        Name of the design parameter (or a fixed value) of the linear coefficient [rad/mm].
    tau2 : str or float
        Name of the design parameter (or a fixed value) of the cubic coefficient [rad/mm^3];
        ``0`` gives a linear transmission of ratio 1/tau1.
    """

    tau1: str | float = "tau1"
    tau2: str | float = "tau2"


@dataclass(frozen=True)
class Actuator:
    """Actuator behind a transmission, reflected to the output (paper eqs. 5-7).

    Parameters
    ----------
    mass : str or float
        Effective actuator mass m_act [mg], or the name of a constant.
    stiffness : str or float
        Actuator stiffness k_act [mN/mm], or the name of a constant.
    max_displacement : float
        Displacement limit qact_max [mm].
    force_scale : float
        Nominal force [mN]: the objective is expressed in multiples of it.
    transmission : CubicTransmission
        The transmission between the actuator and its coordinate.
    """

    mass: str | float = 0.0
    stiffness: str | float = 0.0
    max_displacement: float = float("inf")
    force_scale: float = 1.0
    transmission: CubicTransmission = field(default_factory=CubicTransmission)


def _param_symbol(name: str, positive: bool) -> sp.Symbol:
    return sp.Symbol(name, positive=True) if positive else sp.Symbol(name, real=True)


@dataclass(frozen=True)
class Output:
    """A named output of the model (e.g. lift [mN]), a function of the motion and the design.

    Parameters
    ----------
    name : str
        Output name (``mean_<name>`` in metrics; ``[outputs.<name>]`` in configs).
    expr : sympy.Expr
        Expression in ``q``, ``dq``, ``ddq``, actuator forces (``coordinate.u``), parameters
        and constants.
    unit : str
        Physical unit, for reports and bounds.
    scale : float or None
        Nominal magnitude [unit] of its cycle mean: output constraint rows and objective weights
        are divided by it. ``None``: the mean magnitude at the initial design on the template.
        The verification compares the simulated mean with the predicted one relative to the
        larger of the predicted mean's magnitude and this scale (``None``: the predicted
        output's cycle amplitude, half its peak-to-peak value), so a zero-mean output verifies.
    verify : bool
        Compare its mean in the verification (``False`` leaves it out).
    verify_atol : float or None
        Absolute tolerance [unit] of its mean in the verification, in place of the relative one.
    """

    name: str
    expr: sp.Expr
    unit: str = ""
    scale: float | None = None
    verify: bool = True
    verify_atol: float | None = None


@dataclass(frozen=True)
class ConstraintData(_Ranged):
    """A named number that constraints use and solves may change without rebuilding.

    Parameters
    ----------
    name : str
        Identifier (``constraints.<name>`` in configs, ``DesignSpec(data=...)`` in Python).
    default : float
        Value used when a solve does not give one [unit].
    unit : str
        Physical unit.
    lower, upper : float
        Admissible range of values (a value outside is a configuration error).
    description : str
        One line for docs and messages.
    positive : bool
        The value must be strictly positive.
    computed : bool
        The value is computed per solve (by the model's family), not given by the user.
    """

    name: str
    default: float
    unit: str = ""
    lower: float = -math.inf
    upper: float = math.inf
    description: str = ""
    positive: bool = False
    computed: bool = False
    kind = "constraint data"

    @property
    def symbol(self) -> sp.Symbol:
        """The SymPy symbol standing for this value in constraint expressions."""
        return sp.Symbol(self.name, real=True)


@dataclass(frozen=True)
class DesignConstraint:
    """A model-declared algebraic constraint ``lower <= expr <= upper`` on the design.

    Parameters
    ----------
    name : str
        Name reported in ``active_constraints``.
    expr : sympy.Expr
        Expression in design parameters, constants and constraint data (no state).
    lower, upper : float
        Bounds (``-inf``/``inf`` for none).
    description : str
        One line for reports.
    """

    name: str
    expr: sp.Expr
    lower: float = -math.inf
    upper: float = math.inf
    description: str = ""
