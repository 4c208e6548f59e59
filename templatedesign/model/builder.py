"""Declaring a model step by step: :class:`ModelBuilder`."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import sympy as sp

from ..errors import ModelError, ModelWarning
from .declarations import (
    Actuator,
    Constant,
    ConstraintData,
    Coordinate,
    DesignConstraint,
    Output,
    Parameter,
)
from .family import GENERIC, ModelFamily

if TYPE_CHECKING:  # pragma: no cover
    from .model import Model

__all__ = ["ModelBuilder"]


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
        self._outputs: dict[str, Output] = {}
        self._metadata: dict[str, Any] = {}
        self._constraint_defaults: dict[str, float] = {}
        self._template_defaults: dict[str, Any] = {}
        self._data: list[ConstraintData] = []
        self._constraints: list[DesignConstraint] = []
        self._family: ModelFamily = GENERIC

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
        operational: bool = False,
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
        operational : bool
            An operating condition, not hardware: with several operating points it takes one
            value per point (:mod:`templatedesign.design.multipoint`).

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
        if not (math.isfinite(initial) and lower <= initial <= upper):
            raise ModelError(
                f"parameter {name!r}: initial value {initial} is outside its bounds "
                f"[{lower:g}, {upper:g}]",
                where=f"model.{name}",
                fix="give an initial value inside the bounds",
            )
        s = scale if scale is not None else (abs(initial) if initial != 0 else max(abs(upper), 1.0))
        if not (math.isfinite(s) and s > 0):
            raise ModelError(f"parameter {name!r}: scale {s} must be a positive number")
        p = Parameter(
            name,
            float(initial),
            float(lower),
            float(upper),
            unit,
            float(s),
            description,
            operational,
        )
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
        lower: float = -math.inf,
        upper: float = math.inf,
        positive: bool = False,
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
        lower, upper : float
            Physically admissible values (inclusive): a value outside (given here or, for a
            runtime constant, per solve) is reported as an error naming the constant.
        positive : bool
            The value must be strictly positive.

        Returns
        -------
        sympy.Symbol
        """
        self._check_new(name)
        c = Constant(name, float(value), unit, runtime, description, lower, upper, positive)
        c.check(value)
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

    def add_kinetic_energy(self, T: sp.Expr) -> None:
        """Add a term to the kinetic energy [mN mm] (e.g. a fluid's added mass).

        Parameters
        ----------
        T : sympy.Expr
            Kinetic energy [mN mm] in ``q``, ``dq``, parameters and constants, added to what
            :meth:`kinetic_energy` set (call that first: it replaces the whole).
        """
        self._T = self._T + sp.sympify(T)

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

    def actuator_force(self, coordinate: str) -> sp.Symbol:
        """The actuator force [mN] of an actuated coordinate, as a symbol for outputs.

        In an output it stands for the force the actuator applies (the actuated row of the
        effort, eq. 7: the NLP's ``u`` and the simulation's drive), so an output can be, e.g.,
        the actuator's power ``u * v`` or a force balance; like accelerations it keeps the
        output linear in the lumped parameters.

        Parameters
        ----------
        coordinate : str
            Name of a coordinate declared with ``actuated=True``.

        Returns
        -------
        sympy.Symbol
            ``coordinate.u`` of that coordinate.
        """
        for c in self._coords:
            if c.name == coordinate:
                if not c.actuated:
                    raise ModelError(
                        f"actuator_force({coordinate!r}): {coordinate!r} is a passive coordinate",
                        fix="name a coordinate declared with actuated=True",
                    )
                return c.u
        raise ModelError(
            f"actuator_force({coordinate!r}): no coordinate of that name",
            fix=f"use one of {[c.name for c in self._coords if c.actuated]}",
        )

    def output(
        self,
        name: str,
        expr: sp.Expr,
        *,
        unit: str = "",
        scale: float | None = None,
        verify: bool = True,
        verify_atol: float | None = None,
    ) -> None:
        """Declare a named output (e.g. lift [mN]) as a function of the motion and parameters.

        Its cycle mean is reported as ``mean_<name>`` and compared in the verification; a solve
        can bound its mean, its peak and its signed value over the cycle (``[outputs.<name>]``:
        ``min_mean``, ``max_mean``, ``max_peak``, ``min_value``, ``max_value``), bound a ratio of
        two outputs' means (``[ratios.<name>]``) and weight its mean in the objective
        (``[weights.outputs]``).

        Parameters
        ----------
        name : str
            Output name.
        expr : sympy.Expr
            Expression in ``q``, ``dq``, ``ddq`` (accelerations [unit/ms^2]), actuator forces
            (:meth:`actuator_force`, ``coordinate.u`` [mN]), parameters and constants.
        unit : str
            Physical unit, for reports and bounds.
        scale : float, optional
            Nominal magnitude of its mean [unit]: constraint rows and objective weights are
            divided by it (default: the mean magnitude at the initial design). The verification
            measures the error of its mean relative to the larger of |predicted mean| and this
            scale (default: the predicted cycle amplitude), so a zero-mean output verifies.
        verify : bool
            Compare its mean between prediction and simulation (``False``: not verified).
        verify_atol : float, optional
            Absolute tolerance [unit] of its mean in the verification, used instead of the
            relative tolerance.
        """
        if not name.isidentifier():
            raise ModelError(
                f"output name {name!r} is not a valid identifier", fix="use letters, digits, _"
            )
        if scale is not None and not (math.isfinite(scale) and scale > 0):
            raise ModelError(f"output {name!r}: scale = {scale} must be a positive number")
        if verify_atol is not None and not (math.isfinite(verify_atol) and verify_atol > 0):
            raise ModelError(
                f"output {name!r}: verify_atol = {verify_atol} must be a positive number",
                fix=f"give its absolute tolerance in [{unit or 'its unit'}], or verify=False",
            )
        if not isinstance(verify, bool):
            raise ModelError(f"output {name!r}: verify = {verify!r} must be True or False")
        self._outputs[name] = Output(
            name, sp.sympify(expr), unit, scale, verify=verify, verify_atol=verify_atol
        )

    def constraint_data(
        self,
        name: str,
        default: float,
        *,
        unit: str = "",
        lower: float = -math.inf,
        upper: float = math.inf,
        description: str = "",
    ) -> sp.Symbol:
        """Declare a named number for constraints, changeable per solve; returns its symbol.

        Parameters
        ----------
        name : str
            Identifier (``constraints.<name>`` in a config).
        default : float
            Value when a solve gives none [unit]; ``inf``/``-inf`` are not allowed (use a bound
            that is far away, or leave the constraint out).
        unit : str
            Physical unit.
        lower, upper : float
            Admissible values (a value outside is reported as a configuration error).
        description : str
            One line for docs and messages.

        Returns
        -------
        sympy.Symbol
        """
        self._check_new(name)
        if not math.isfinite(default):
            raise ModelError(f"constraint data {name!r}: default {default} must be finite")
        d = ConstraintData(name, float(default), unit, float(lower), float(upper), description)
        self._data.append(d)
        return d.symbol

    def constraint(
        self,
        name: str,
        expr: sp.Expr,
        *,
        lower: float | None = None,
        upper: float | None = None,
        description: str = "",
    ) -> None:
        """Declare an algebraic design constraint ``lower <= expr <= upper``.

        The expression may use design parameters, constants and constraint data (declared with
        :meth:`constraint_data`), not the state; it is reported as ``name`` in
        ``active_constraints``. A constraint linear in the design parameters also enters the
        feasibility check that runs before a failed solve is reported.

        Parameters
        ----------
        name : str
            Constraint name.
        expr : sympy.Expr
            Expression in design parameters, constants and constraint data.
        lower, upper : float, optional
            Bounds (at least one).
        description : str
            One line for reports.
        """
        if lower is None and upper is None:
            raise ModelError(f"constraint {name!r} has neither a lower nor an upper bound")
        if name in {c.name for c in self._constraints}:
            raise ModelError(f"the constraint name {name!r} is declared twice")
        lo = -math.inf if lower is None else float(lower)
        hi = math.inf if upper is None else float(upper)
        if lo > hi:
            raise ModelError(f"constraint {name!r}: lower bound {lo} is above upper bound {hi}")
        self._constraints.append(DesignConstraint(name, sp.sympify(expr), lo, hi, description))

    def family(self, family: ModelFamily) -> None:
        """Attach the model's family (its constraints, metrics, template recipe; :mod:`.family`).

        Parameters
        ----------
        family : ModelFamily
        """
        if not isinstance(family, ModelFamily):
            raise ModelError(f"{family!r} is not a ModelFamily")
        self._family = family

    def metadata(self, **items: Any) -> None:
        """Attach free-form metadata (preset name, description, sources).

        Parameters
        ----------
        **items : Any
            Stored in :attr:`Model.metadata`. The core reads none of it: default constraint data
            are :meth:`constraint_defaults`, default template settings :meth:`template_defaults`.

        Warns
        -----
        ModelWarning
            For the keys ``constraints`` and ``template``, which earlier versions read.
        """
        for key, method in (
            ("constraints", "constraint_defaults"),
            ("template", "template_defaults"),
        ):
            if key in items:
                warnings.warn(
                    f"metadata[{key!r}] is free-form and not read by a solve: declare it with "
                    f"builder.{method}(...)",
                    ModelWarning,
                    stacklevel=2,
                )
        self._metadata.update(items)

    def constraint_defaults(self, **values: float) -> None:
        """Default constraint data of every solve of the model (a solve's own data win).

        Parameters
        ----------
        **values : float
            Constraint data name -> value [unit of the datum], e.g. the wing's
            ``min_lift_mg=180.0`` or the core's ``frequency_min_hz=50.0``.
        """
        for name, value in values.items():
            v = float(value)
            if not math.isfinite(v):
                raise ModelError(
                    f"constraint default {name} = {value!r} is not a finite number",
                    where=f"constraint_defaults.{name}",
                )
            self._constraint_defaults[name] = v

    def template_defaults(self, **settings: Any) -> None:
        """Defaults of the model's template settings (the ``[template]`` keys of a config).

        Parameters
        ----------
        **settings : Any
            ``amplitudes`` (one per coordinate [unit]) and ``phases_deg`` [deg] of a sinusoidal
            template, the open-loop drive ``drive_frequency_hz`` [Hz] and
            ``force_amplitude_mN`` [mN], and the keys of the family's recipe
            (:attr:`~templatedesign.model.ModelFamily.template_keys`, e.g. the wing's
            ``stroke_pp_deg``). Unknown keys are refused when the model is built.
        """
        self._template_defaults.update(settings)

    def build(self) -> Model:
        """Validate the declarations and return the immutable :class:`Model`.

        Raises
        ------
        ModelError
            A declaration that cannot be used (an actuator naming an undeclared parameter, a
            symbol nothing declares), with where it is and what to do.

        Warns
        -----
        ModelWarning
            A passive coordinate with no restoring force at rest, or a constant far outside
            its unit's typical range (:mod:`templatedesign.model.checks`).
        """
        from .checks import check_model
        from .model import Model

        model = Model(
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
            constraint_data=tuple(self._data),
            design_constraints=tuple(self._constraints),
            family=self._family,
            constraint_defaults=dict(self._constraint_defaults),
            template_defaults=dict(self._template_defaults),
        )
        check_model(model)
        return model

    def _check_new(self, name: str) -> None:
        taken = {c.name for c in self._coords} | {p.name for p in self._params}
        taken |= {c.name for c in self._consts}
        taken |= {f"d{c.name}" for c in self._coords} | {f"dd{c.name}" for c in self._coords}
        taken |= {f"u_{c.name}" for c in self._coords if c.actuated}
        taken |= {d.name for d in self._data}
        if name in taken:
            raise ModelError(f"the name {name!r} is declared twice", fix="use a distinct name")
        if not name.isidentifier():
            raise ModelError(f"{name!r} is not a valid identifier", fix="use letters, digits, _")
