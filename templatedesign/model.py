"""Robot models written as physics.

A model is declared with a :class:`ModelBuilder`: generalised coordinates (actuated through an odd
cubic transmission, or passive), named design parameters with units and bounds, named constants,
kinetic and potential energy, a Rayleigh dissipation function, generalised external forces, and an
actuator per actuated coordinate. :meth:`ModelBuilder.build` returns an immutable :class:`Model`
that derives the Euler–Lagrange equations and the actuator effort of the paper's eq. (7)::

    actuated row  u_act = Dtau [M qdd + h1 + h2 + D qd - J^T F]_a
                          + m_act (Dtau)^-1 qdd_a + k_act tau^-1(q_a)
    passive row   r     = [M qdd + h1 + h2 + D qd - J^T F]_u      (zero on a consistent motion)

with the transmission q_a = tau(q_act) = tau1 q_act + tau2 q_act^3 / 3 expanded in output
coordinates to the order the paper keeps (eq. 11)::

    Dtau        = tau1 + tau2 q_a^2 / tau1^2
    (Dtau)^-1   = 1/tau1 - tau2 q_a^2 / tau1^4
    tau^-1(q_a) = q_a/tau1 - tau2 q_a^3 / (3 tau1^4)

The series truncation is part of the model: the direct evaluation here and the lumped form in
:mod:`templatedesign.lumped` use the same truncated expressions. Time derivatives here are in
physical time.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import sympy as sp

from .errors import ModelError

__all__ = [
    "Actuator",
    "Constant",
    "Coordinate",
    "CubicTransmission",
    "Model",
    "ModelBuilder",
    "Parameter",
]

MODEL_FORMAT_VERSION = "1"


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
    """

    name: str
    initial: float
    lower: float
    upper: float
    unit: str = ""
    scale: float = 1.0
    description: str = ""

    @property
    def symbol(self) -> sp.Symbol:
        """The SymPy symbol of this parameter (positive unless its lower bound is below zero)."""
        return _param_symbol(self.name, self.lower >= 0)


@dataclass(frozen=True)
class Constant:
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
    """

    name: str
    value: float
    unit: str = ""
    runtime: bool = False
    description: str = ""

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


class ModelBuilder:
    """Declare a model step by step, then :meth:`build` it.

    Parameters
    ----------
    name : str
        Model name (reports, cache key).

    Examples
    --------
    >>> import sympy as sp
    >>> b = ModelBuilder("oscillator")
    >>> x = b.coordinate("x", unit="mm", actuated=True)
    >>> k = b.parameter("k", initial=1.0, lower=0.1, upper=10.0, unit="mN/mm")
    >>> tau1 = b.parameter("tau1", initial=1.0, lower=0.1, upper=10.0, unit="1")
    >>> tau2 = b.parameter("tau2", initial=0.0, lower=0.0, upper=1.0, scale=0.1)
    >>> delta = b.parameter("delta", initial=0.01, lower=1e-3, upper=1.0, unit="ms")
    >>> b.kinetic_energy(sp.Rational(1, 2) * 2.0 * x.dq**2)
    >>> b.potential_energy(k * x.q**2 / 2)
    >>> b.actuator("x", Actuator(max_displacement=1.0, force_scale=1.0))
    >>> b.time_scale("delta")
    >>> model = b.build()
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self._coords: list[Coordinate] = []
        self._params: list[Parameter] = []
        self._consts: list[Constant] = []
        self._T: sp.Expr = sp.Integer(0)
        self._V: sp.Expr = sp.Integer(0)
        self._R: sp.Expr = sp.Integer(0)
        self._Q: list[sp.Expr] = []
        self._point_forces: list[tuple[sp.Matrix, sp.Matrix]] = []
        self._actuators: dict[str, Actuator] = {}
        self._time_scale: str | None = None
        self._outputs: dict[str, tuple[sp.Expr, str]] = {}
        self._metadata: dict[str, Any] = {}

    def coordinate(self, name: str, *, unit: str = "rad", actuated: bool = False) -> Coordinate:
        """Declare a generalised coordinate; returns it (use ``.q``, ``.dq`` in expressions).

        Parameters
        ----------
        name : str
            Identifier, e.g. ``"shoulder"``; the velocity and acceleration symbols are
            ``d<name>`` and ``dd<name>``.
        unit : str
            Unit of the coordinate (``"rad"``, ``"mm"``).
        actuated : bool
            True when an actuator drives it through a transmission (attach one with
            :meth:`actuator`); false for a passive coordinate.

        Returns
        -------
        Coordinate
        """
        self._check_new(name)
        c = Coordinate(name, unit, actuated)
        self._coords.append(c)
        return c

    def parameter(
        self,
        name: str,
        *,
        initial: float,
        lower: float,
        upper: float,
        unit: str = "",
        scale: float | None = None,
        description: str = "",
    ) -> sp.Symbol:
        """Declare a design parameter [unit] with default bounds; returns its symbol.

        Parameters
        ----------
        name : str
            Identifier used in configs, results, bounds and ``fixed``.
        initial : float
            Initial (reference) design value [unit]; the solver starts here.
        lower, upper : float
            Default bounds [unit] (a solve can override them).
        unit : str
            Physical unit, for reports.
        scale : float, optional
            Nominal magnitude; the solver sees ``value / scale``. Default: ``|initial|``, or
            ``max(|upper|, 1)`` when the initial value is 0.
        description : str
            One line for tables and docs.

        Returns
        -------
        sympy.Symbol
            Positive when ``lower >= 0``, real otherwise.
        """
        self._check_new(name)
        if not lower <= upper:
            raise ModelError(
                f"parameter {name!r}: lower bound {lower} is above upper bound {upper}",
                fix="swap or correct the bounds",
            )
        s = scale if scale is not None else (abs(initial) if initial != 0 else max(abs(upper), 1.0))
        p = Parameter(name, float(initial), float(lower), float(upper), unit, float(s), description)
        self._params.append(p)
        return p.symbol

    def constant(
        self,
        name: str,
        value: float,
        *,
        unit: str = "",
        runtime: bool = False,
        description: str = "",
    ) -> sp.Symbol:
        """Declare a named constant [unit]; returns its symbol.

        Parameters
        ----------
        name : str
            Identifier.
        value : float
            Value [unit].
        unit : str
            Physical unit.
        runtime : bool
            Keep it symbolic in the compiled functions so that a solve can change it without
            rebuilding (``DesignSpec(constants=...)``); otherwise its value is baked in.
        description : str
            One line for docs.

        Returns
        -------
        sympy.Symbol
        """
        self._check_new(name)
        c = Constant(name, float(value), unit, runtime, description)
        self._consts.append(c)
        return c.symbol

    def kinetic_energy(self, T: sp.Expr) -> None:
        """Set the kinetic energy [mg mm^2/ms^2 = mN mm] in terms of ``q``, ``dq``, parameters.

        Parameters
        ----------
        T : sympy.Expr
            Kinetic energy of the output side [mN mm] (the reflected actuator mass is added for
            you), in the coordinates' ``q`` and ``dq`` symbols, parameters and constants.
        """
        self._T = sp.sympify(T)

    def potential_energy(self, V: sp.Expr) -> None:
        """Set the potential energy [mN mm] (the reflected actuator stiffness is added for you).

        Parameters
        ----------
        V : sympy.Expr
            Potential energy [mN mm] (springs, gravity) in ``q``, parameters and constants.
        """
        self._V = sp.sympify(V)

    def dissipation(self, R: sp.Expr) -> None:
        """Set the Rayleigh dissipation function; its ``dq``-gradient is the damping force.

        Parameters
        ----------
        R : sympy.Expr
            Rayleigh function [mW], e.g. ``b * x.dq**2 / 2`` for a viscous damper b.
        """
        self._R = sp.sympify(R)

    def generalised_force(self, Q: Sequence[sp.Expr]) -> None:
        """Add generalised external forces, one entry per coordinate (in declaration order).

        Parameters
        ----------
        Q : sequence of sympy.Expr
            Generalised force per coordinate [mN for mm coordinates, mN mm for rad], in ``q``,
            ``dq``, parameters and constants; repeated calls add up.
        """
        Q = [sp.sympify(x) for x in Q]
        if self._Q:
            self._Q = [a + b for a, b in zip(self._Q, Q, strict=True)]
        else:
            self._Q = Q

    def point_force(self, point: Sequence[sp.Expr], force: Sequence[sp.Expr]) -> None:
        """Add a force [mN] applied at a point [mm]; its generalised force is J^T F, J = dp/dq.

        Parameters
        ----------
        point : sequence of sympy.Expr
            Position of the point of application [mm] as a function of ``q`` (and parameters).
        force : sequence of sympy.Expr
            Force vector [mN] in the same frame, as a function of ``q``, ``dq`` and parameters.
        """
        self._point_forces.append((sp.Matrix(list(point)), sp.Matrix(list(force))))

    def actuator(self, coordinate: str, actuator: Actuator) -> None:
        """Attach an actuator (through its transmission) to an actuated coordinate.

        Parameters
        ----------
        coordinate : str
            Name of a coordinate declared with ``actuated=True``.
        actuator : Actuator
            Actuator mass, stiffness, displacement limit, force scale and transmission.
        """
        self._actuators[coordinate] = actuator

    def time_scale(self, parameter: str) -> None:
        """Name the design parameter that is the time per template knot, delta [ms].

        Parameters
        ----------
        parameter : str
            A declared design parameter [ms]; the cycle frequency is 1 / (N delta) for a
            template of N knots.
        """
        self._time_scale = parameter

    def output(self, name: str, expr: sp.Expr, *, unit: str = "") -> None:
        """Declare a named output (e.g. lift [mN]) as a function of ``q``, ``dq`` and parameters.

        Its cycle mean is reported as ``mean_<name>`` and compared in the verification.

        Parameters
        ----------
        name : str
            Output name.
        expr : sympy.Expr
            Expression in ``q``, ``dq``, parameters and constants (no accelerations).
        unit : str
            Physical unit, for reports.
        """
        self._outputs[name] = (sp.sympify(expr), unit)

    def metadata(self, **items: Any) -> None:
        """Attach free-form metadata (preset name, constraint data, sources).

        Parameters
        ----------
        **items : Any
            Stored in :attr:`Model.metadata`; ``constraints`` (a dict) gives default constraint
            data for every solve of the model.
        """
        self._metadata.update(items)

    def build(self) -> Model:
        """Validate the declarations and return the immutable :class:`Model`."""
        return Model(
            name=self.name,
            coordinates=tuple(self._coords),
            parameters=tuple(self._params),
            constants=tuple(self._consts),
            kinetic=self._T,
            potential=self._V,
            dissipation=self._R,
            generalised_forces=tuple(self._Q),
            point_forces=tuple(self._point_forces),
            actuators=dict(self._actuators),
            time_scale=self._time_scale,
            outputs=dict(self._outputs),
            metadata=dict(self._metadata),
        )

    def _check_new(self, name: str) -> None:
        taken = {c.name for c in self._coords} | {p.name for p in self._params}
        taken |= {c.name for c in self._consts}
        taken |= {f"d{c.name}" for c in self._coords} | {f"dd{c.name}" for c in self._coords}
        if name in taken:
            raise ModelError(f"the name {name!r} is declared twice", fix="use a distinct name")
        if not name.isidentifier():
            raise ModelError(f"{name!r} is not a valid identifier", fix="use letters, digits, _")


class Model:
    """An immutable robot model (build it with :class:`ModelBuilder`).

    Positions ``q``, velocities ``dq`` [unit/ms] and accelerations ``ddq`` [unit/ms^2] are in
    physical time; parameters are addressed by name.

    Parameters
    ----------
    name : str
        Model name.
    coordinates : tuple of Coordinate
        Generalised coordinates, in order.
    parameters : tuple of Parameter
        Design parameters, in order.
    constants : tuple of Constant
        Named constants.
    kinetic, potential, dissipation : sympy.Expr
        Kinetic energy [mN mm], potential energy [mN mm] and Rayleigh function [mW].
    generalised_forces : tuple of sympy.Expr
        Generalised external force per coordinate (empty for none).
    point_forces : tuple of (sympy.Matrix, sympy.Matrix)
        (point [mm], force [mN]) pairs.
    actuators : dict
        Actuated coordinate name -> :class:`Actuator`.
    time_scale : str or None
        Name of the time-per-knot parameter delta [ms].
    outputs : dict
        Output name -> (expression, unit).
    metadata : dict
        Free-form metadata.
    """

    def __init__(
        self,
        *,
        name: str,
        coordinates: tuple[Coordinate, ...],
        parameters: tuple[Parameter, ...],
        constants: tuple[Constant, ...],
        kinetic: sp.Expr,
        potential: sp.Expr,
        dissipation: sp.Expr,
        generalised_forces: tuple[sp.Expr, ...],
        point_forces: tuple[tuple[sp.Matrix, sp.Matrix], ...],
        actuators: dict[str, Actuator],
        time_scale: str | None,
        outputs: dict[str, tuple[sp.Expr, str]],
        metadata: dict[str, Any],
    ) -> None:
        self.name = name
        self.coordinates = coordinates
        self.parameters = parameters
        self.constants = constants
        self.kinetic = kinetic
        self.potential = potential
        self.dissipation = dissipation
        self.generalised_forces = generalised_forces
        self.point_forces = point_forces
        self.actuators = actuators
        self.time_scale = time_scale
        self.outputs = outputs
        self.metadata = metadata
        self._validate()

    # ------------------------------------------------------------------ names and symbols
    @property
    def n(self) -> int:
        """Number of generalised coordinates."""
        return len(self.coordinates)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Names of the coordinates, in order."""
        return tuple(c.name for c in self.coordinates)

    @property
    def param_names(self) -> tuple[str, ...]:
        """Names of the design parameters, in order."""
        return tuple(p.name for p in self.parameters)

    @property
    def runtime_constant_names(self) -> tuple[str, ...]:
        """Names of the runtime constants (changeable per solve without rebuilding)."""
        return tuple(c.name for c in self.constants if c.runtime)

    @property
    def actuated_indices(self) -> tuple[int, ...]:
        """Indices of the actuated coordinates."""
        return tuple(i for i, c in enumerate(self.coordinates) if c.actuated)

    @property
    def passive_indices(self) -> tuple[int, ...]:
        """Indices of the passive coordinates."""
        return tuple(i for i, c in enumerate(self.coordinates) if not c.actuated)

    @property
    def q_symbols(self) -> list[sp.Symbol]:
        """Position symbols."""
        return [c.q for c in self.coordinates]

    @property
    def dq_symbols(self) -> list[sp.Symbol]:
        """Velocity symbols (physical time)."""
        return [c.dq for c in self.coordinates]

    @property
    def ddq_symbols(self) -> list[sp.Symbol]:
        """Acceleration symbols (physical time)."""
        return [c.ddq for c in self.coordinates]

    @property
    def p_symbols(self) -> list[sp.Symbol]:
        """Design parameter symbols, in order."""
        return [p.symbol for p in self.parameters]

    @property
    def c_symbols(self) -> list[sp.Symbol]:
        """Runtime constant symbols, in order."""
        return [c.symbol for c in self.constants if c.runtime]

    def parameter(self, name: str) -> Parameter:
        """The :class:`Parameter` called ``name``.

        Parameters
        ----------
        name : str
            Parameter name.
        """
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def constant_values(self) -> dict[str, float]:
        """All constants, name -> value."""
        return {c.name: c.value for c in self.constants}

    def initial_params(self) -> dict[str, float]:
        """The reference design, name -> value."""
        return {p.name: p.initial for p in self.parameters}

    def param_vector(self, params: Mapping[str, float]) -> np.ndarray:
        """Design values in :attr:`param_names` order (missing names take their initial value).

        Parameters
        ----------
        params : mapping
            Parameter (or runtime constant) name -> value [unit].
        """
        unknown = set(params) - set(self.param_names) - set(self.runtime_constant_names)
        if unknown:
            raise KeyError(f"unknown parameter(s) {sorted(unknown)}; known: {self.param_names}")
        return np.array([float(params.get(p.name, p.initial)) for p in self.parameters])

    def constant_vector(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """Runtime constant values in order (overrides from ``values``, else the defaults).

        Parameters
        ----------
        values : mapping, optional
            Runtime constant name -> value [unit].
        """
        values = values or {}
        return np.array([float(values.get(c.name, c.value)) for c in self.constants if c.runtime])

    def actuator_of(self, index: int) -> Actuator:
        """The actuator driving coordinate ``index``.

        Parameters
        ----------
        index : int
            Index of an actuated coordinate.
        """
        return self.actuators[self.coordinates[index].name]

    def actuator_value(self, value: str | float) -> sp.Expr:
        """A number, or the symbol / value of the named parameter or constant.

        Parameters
        ----------
        value : str or float
            A number, or the name of a design parameter or constant.
        """
        if isinstance(value, str):
            for p in self.parameters:
                if p.name == value:
                    return p.symbol
            for c in self.constants:
                if c.name == value:
                    return c.symbol if c.runtime else sp.Float(c.value)
            raise ModelError(f"{value!r} is neither a parameter nor a constant")
        return sp.sympify(value)

    # ------------------------------------------------------------------ derivation
    @cached_property
    def _baked(self) -> dict[sp.Symbol, sp.Expr]:
        return {c.symbol: sp.Float(c.value) for c in self.constants if not c.runtime}

    def bake(self, expr: sp.Expr) -> sp.Expr:
        """Substitute the values of the non-runtime constants into ``expr``.

        Parameters
        ----------
        expr : sympy.Expr
            Expression in the model's symbols.
        """
        return sp.sympify(expr).xreplace(self._baked)

    @cached_property
    def transmission_series(self) -> dict[int, dict[str, sp.Expr]]:
        """Per actuated coordinate: ``Dtau``, ``Dtau_inv``, ``tau_inv`` (truncated series, eq. 11)."""
        out = {}
        for i in self.actuated_indices:
            tr = self.actuator_of(i).transmission
            t1, t2 = self.actuator_value(tr.tau1), self.actuator_value(tr.tau2)
            qa = self.coordinates[i].q
            out[i] = {
                "Dtau": t1 + t2 * qa**2 / t1**2,
                "Dtau_inv": 1 / t1 - t2 * qa**2 / t1**4,
                "tau_inv": qa / t1 - t2 * qa**3 / (3 * t1**4),
                "tau1": t1,
                "tau2": t2,
            }
        return out

    @cached_property
    def generalised_force_vector(self) -> list[sp.Expr]:
        """Generalised external force per coordinate, J^T F summed over point forces plus Q."""
        q = sp.Matrix(self.q_symbols)
        Q = [sp.sympify(x) for x in self.generalised_forces] or [sp.Integer(0)] * self.n
        for point, force in self.point_forces:
            J = point.jacobian(q)
            Q = [a + b for a, b in zip(Q, list(J.T * force), strict=True)]
        return [self.bake(x) for x in Q]

    @cached_property
    def output_side_effort(self) -> list[sp.Expr]:
        """M qdd + h1 + h2 + D qd - J^T F per coordinate (paper eq. 2, left minus right)."""
        T, V, R = self.bake(self.kinetic), self.bake(self.potential), self.bake(self.dissipation)
        q, dq, ddq = self.q_symbols, self.dq_symbols, self.ddq_symbols
        Q = self.generalised_force_vector
        rows = []
        for i in range(self.n):
            dT = sp.diff(T, dq[i])
            ddt = sum(
                sp.diff(dT, dq[j]) * ddq[j] + sp.diff(dT, q[j]) * dq[j] for j in range(self.n)
            )
            rows.append(ddt - sp.diff(T, q[i]) + sp.diff(V, q[i]) + sp.diff(R, dq[i]) - Q[i])
        return rows

    @cached_property
    def effort(self) -> list[sp.Expr]:
        """Actuator effort B u_act per coordinate (actuated: force [mN]; passive: residual)."""
        rows = list(self.output_side_effort)
        for i, s in self.transmission_series.items():
            act = self.actuator_of(i)
            m_act, k_act = self.actuator_value(act.mass), self.actuator_value(act.stiffness)
            ddqa = self.coordinates[i].ddq
            rows[i] = s["Dtau"] * rows[i] + m_act * s["Dtau_inv"] * ddqa + k_act * s["tau_inv"]
        return rows

    @cached_property
    def actuator_velocity(self) -> dict[int, sp.Expr]:
        """Actuator velocity (Dtau)^-1 dq_a [mm/ms] per actuated coordinate (paper eq. 16)."""
        return {
            i: s["Dtau_inv"] * self.coordinates[i].dq for i, s in self.transmission_series.items()
        }

    @cached_property
    def output_exprs(self) -> dict[str, sp.Expr]:
        """The declared outputs with constants baked in."""
        return {k: self.bake(e) for k, (e, _u) in self.outputs.items()}

    # ------------------------------------------------------------------ numerical evaluation
    @cached_property
    def _lambdas(self) -> dict[str, Any]:
        args = self.q_symbols + self.dq_symbols + self.ddq_symbols + self.p_symbols + self.c_symbols
        return {
            "effort": sp.lambdify(args, self.effort, modules="numpy"),
            "outputs": {
                k: sp.lambdify(args, e, modules="numpy") for k, e in self.output_exprs.items()
            },
        }

    def _args(self, q, dq, ddq, params):
        q, dq, ddq = (np.asarray(a, dtype=float) for a in (q, dq, ddq))
        p = self.param_vector({k: v for k, v in params.items() if k in self.param_names})
        c = self.constant_vector(params)
        cols = [q[..., i] for i in range(self.n)] + [dq[..., i] for i in range(self.n)]
        cols += [ddq[..., i] for i in range(self.n)]
        return cols + list(p) + list(c), q.shape[:-1]

    def actuator_effort(self, q, dq, ddq, params: Mapping[str, float]) -> np.ndarray:
        """Direct (unfactorised) actuator effort B u_act in physical time.

        Parameters
        ----------
        q, dq, ddq : array_like, shape (..., n)
            Positions [unit], velocities [unit/ms], accelerations [unit/ms^2].
        params : mapping
            Design parameter name -> value (missing ones take their initial value); runtime
            constants may be given by name too.

        Returns
        -------
        numpy.ndarray, shape (..., n)
            Actuated rows: actuator force [mN]; passive rows: residual generalised force
            (zero when the motion is dynamically consistent).
        """
        args, shape = self._args(q, dq, ddq, params)
        rows = self._lambdas["effort"](*args)
        return np.stack([np.broadcast_to(np.asarray(r, float), shape) for r in rows], axis=-1)

    def output(self, name: str, q, dq, params: Mapping[str, float]) -> np.ndarray:
        """Evaluate the declared output ``name`` (e.g. ``"lift"`` [mN]) at states (..., n).

        Parameters
        ----------
        name : str
            Output name.
        q, dq : array_like, shape (..., n)
            Positions [unit] and velocities [unit/ms].
        params : mapping
            Design parameter (and runtime constant) name -> value.
        """
        args, shape = self._args(q, dq, np.zeros_like(np.asarray(q, float)), params)
        return np.broadcast_to(np.asarray(self._lambdas["outputs"][name](*args), float), shape)

    def forward_dynamics(self, q, dq, u_act, params: Mapping[str, float]) -> np.ndarray:
        """Accelerations d^2q/dt^2 [unit/ms^2] from state and actuator forces (one state).

        Parameters
        ----------
        q, dq : array_like, shape (n,)
            Position [unit] and velocity [unit/ms].
        u_act : array_like, shape (n_actuated,)
            Actuator force per actuated coordinate [mN].
        params : mapping
            Design parameter name -> value.

        Returns
        -------
        numpy.ndarray, shape (n,)
        """
        from .lumped import compiled_functions

        fns = compiled_functions(self)
        p = self.param_vector({k: v for k, v in params.items() if k in self.param_names})
        c = self.constant_vector(params)
        out = fns["ddq"](np.asarray(q, float), np.asarray(dq, float), np.atleast_1d(u_act), p, c)
        return np.asarray(out, dtype=float).ravel()

    # ------------------------------------------------------------------ identity
    @cached_property
    def content_hash(self) -> str:
        """SHA-256 of everything that defines the model's equations (the cache key)."""
        h = hashlib.sha256()
        parts = [
            MODEL_FORMAT_VERSION,
            self.name,
            repr([(c.name, c.actuated) for c in self.coordinates]),
            repr([(p.name, p.lower >= 0) for p in self.parameters]),
            repr([(c.name, c.value, c.runtime) for c in self.constants]),
            sp.srepr(self.kinetic),
            sp.srepr(self.potential),
            sp.srepr(self.dissipation),
            repr([sp.srepr(x) for x in self.generalised_forces]),
            repr([(sp.srepr(a), sp.srepr(b)) for a, b in self.point_forces]),
            repr(sorted((k, repr(v)) for k, v in self.actuators.items())),
            repr(self.time_scale),
            repr(sorted((k, sp.srepr(e)) for k, (e, _u) in self.outputs.items())),
        ]
        for part in parts:
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()

    def __repr__(self) -> str:
        kinds = ", ".join(f"{c.name}{'*' if c.actuated else ''}" for c in self.coordinates)
        return f"Model({self.name!r}, q=({kinds}), params={list(self.param_names)})"

    # ------------------------------------------------------------------ checks
    def _validate(self) -> None:
        if not self.coordinates:
            raise ModelError(f"model {self.name!r} has no coordinates", fix="declare coordinates")
        if not self.actuated_indices:
            raise ModelError(
                f"model {self.name!r} has no actuated coordinate",
                fix="declare one with coordinate(..., actuated=True) and attach an actuator",
            )
        for i in self.actuated_indices:
            name = self.coordinates[i].name
            if name not in self.actuators:
                raise ModelError(
                    f"actuated coordinate {name!r} has no actuator",
                    fix=f"call builder.actuator({name!r}, Actuator(...))",
                )
        for name in self.actuators:
            if (
                name not in self.coordinate_names
                or not self.coordinates[self.coordinate_names.index(name)].actuated
            ):
                raise ModelError(
                    f"actuator attached to {name!r}, which is not an actuated coordinate"
                )
        if self.time_scale is not None and self.time_scale not in self.param_names:
            raise ModelError(f"time scale {self.time_scale!r} is not a design parameter")
        if self.generalised_forces and len(self.generalised_forces) != self.n:
            raise ModelError(
                f"generalised_force has {len(self.generalised_forces)} entries for {self.n} "
                "coordinates",
                fix="give one entry per coordinate, in declaration order",
            )
        allowed = set(self.q_symbols + self.dq_symbols + self.p_symbols)
        allowed |= {c.symbol for c in self.constants}
        exprs = [self.kinetic, self.potential, self.dissipation, *self.generalised_forces]
        exprs += [e for pair in self.point_forces for m in pair for e in m]
        exprs += [e for e, _u in self.outputs.values()]
        for e in exprs:
            stray = sp.sympify(e).free_symbols - allowed
            if stray:
                raise ModelError(
                    f"model {self.name!r}: unknown symbol(s) {sorted(map(str, stray))} in {e}",
                    fix="declare them with builder.parameter(...) or builder.constant(...), and use "
                    "coordinate.q / coordinate.dq for the state",
                )
