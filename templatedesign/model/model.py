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

import dataclasses
import hashlib
from collections.abc import Mapping
from functools import cached_property
from typing import Any

import numpy as np
import sympy as sp

from ..errors import ModelError, did_you_mean, shorten
from .declarations import (
    Actuator,
    Constant,
    ConstraintData,
    Coordinate,
    DesignConstraint,
    Output,
    Parameter,
)
from .family import GENERIC, TEMPLATE_DEFAULT_KEYS, ModelFamily
from .transmission import series_expressions

__all__ = ["Model"]

MODEL_FORMAT_VERSION = "3"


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
        Output name -> :class:`Output`.
    metadata : dict
        Free-form metadata (preset name, description, sources); the core reads none of it.
    constraint_data : tuple of ConstraintData
        Named data used by the design constraints.
    design_constraints : tuple of DesignConstraint
        Model-declared algebraic constraints on the design.
    family : ModelFamily
        The model family (its constraints, metrics, template recipe; :mod:`.family`).
    constraint_defaults : dict
        Default constraint data of every solve of the model, name -> value (a solve's own data
        take precedence; :meth:`ModelBuilder.constraint_defaults`).
    template_defaults : dict
        Defaults of the model's template settings, key -> value (the ``[template]`` keys of a
        config: :data:`~.family.TEMPLATE_DEFAULT_KEYS` and the family's ``template_keys``;
        :meth:`ModelBuilder.template_defaults`).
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
        outputs: dict[str, Output],
        metadata: dict[str, Any],
        constraint_data: tuple[ConstraintData, ...] = (),
        design_constraints: tuple[DesignConstraint, ...] = (),
        family: ModelFamily = GENERIC,
        constraint_defaults: dict[str, float] | None = None,
        template_defaults: dict[str, Any] | None = None,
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
        self.constraint_data = constraint_data
        self.design_constraints = design_constraints
        self.family = family
        self.constraint_defaults = dict(constraint_defaults or {})
        self.template_defaults = dict(template_defaults or {})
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

    def with_runtime_constants(self, names) -> Model:
        """The same model with the named constants also runtime (symbolic in compiled code).

        Nothing else changes: the equations, outputs and declared values are those of this
        model, so a runtime constant left at its value computes the same numbers. Use it where
        a constant is varied many times without rebuilding, e.g. fitted to measurements
        (its derivatives then come with the compiled functions). The content hash records the
        runtime flags, so compiled functions are not shared with the model as declared.

        Parameters
        ----------
        names : iterable of str
            Constants to make runtime (already runtime ones may be named too).

        Returns
        -------
        Model
            ``self`` when nothing changes.

        Raises
        ------
        ModelError
            A name that is not a constant of the model.
        """
        names = tuple(dict.fromkeys(names))
        known = {c.name for c in self.constants}
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ModelError(
                f"{unknown[0]!r} is not a constant of model {self.name!r}",
                fix=f"use one of {sorted(known)}",
            )
        if all(c.runtime for c in self.constants if c.name in names):
            return self
        consts = tuple(
            dataclasses.replace(c, runtime=True) if c.name in names else c for c in self.constants
        )
        return Model(
            name=self.name, coordinates=self.coordinates, parameters=self.parameters,
            constants=consts, kinetic=self.kinetic, potential=self.potential,
            dissipation=self.dissipation, generalised_forces=self.generalised_forces,
            point_forces=self.point_forces, actuators=self.actuators,
            time_scale=self.time_scale, outputs=self.outputs, metadata=self.metadata,
            constraint_data=self.constraint_data, design_constraints=self.design_constraints,
            family=self.family, constraint_defaults=self.constraint_defaults,
            template_defaults=self.template_defaults,
        )  # fmt: skip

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
            out[i] = {**series_expressions(self.coordinates[i].q, t1, t2), "tau1": t1, "tau2": t2}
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
        """The declared outputs with constants baked in and each actuator force symbol
        (``coordinate.u``) replaced by the actuated row of :attr:`effort`."""
        syms = {self.coordinates[i].u: i for i in self.actuated_indices}
        out = {}
        for k, o in self.outputs.items():
            e = self.bake(o.expr)
            used = e.free_symbols & set(syms)
            if used:  # (the effort is derived only for an output that needs it)
                e = e.xreplace({s: self.effort[syms[s]] for s in used})
            out[k] = e
        return out

    @cached_property
    def outputs_with_accelerations(self) -> tuple[str, ...]:
        """Outputs that depend on accelerations (directly or through an actuator force)."""
        acc = set(self.ddq_symbols)
        return tuple(k for k, e in self.output_exprs.items() if e.free_symbols & acc)

    def output_unit(self, name: str) -> str:
        """Unit of output ``name``.

        Parameters
        ----------
        name : str
            Output name.
        """
        return self.outputs[name].unit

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

    def output(self, name: str, q, dq, params: Mapping[str, float], ddq=None) -> np.ndarray:
        """Evaluate the declared output ``name`` (e.g. ``"lift"`` [mN]) at states (..., n).

        Parameters
        ----------
        name : str
            Output name.
        q, dq : array_like, shape (..., n)
            Positions [unit] and velocities [unit/ms].
        params : mapping
            Design parameter (and runtime constant) name -> value.
        ddq : array_like, shape (..., n), optional
            Accelerations [unit/ms^2]; needed by an output in accelerations or actuator forces
            (:attr:`outputs_with_accelerations`).
        """
        if ddq is None:
            if name in self.outputs_with_accelerations:
                raise ModelError(
                    f"output {name!r} depends on accelerations (or an actuator force)",
                    fix="pass ddq= (accelerations [unit/ms^2] at the same states)",
                )
            ddq = np.zeros_like(np.asarray(q, float))
        args, shape = self._args(q, dq, ddq, params)
        return np.broadcast_to(np.asarray(self._lambdas["outputs"][name](*args), float), shape)

    # ------------------------------------------------------------------ identity
    @cached_property
    def content_hash(self) -> str:
        """SHA-256 of everything that defines the model's equations and their meaning.

        It is the key of every derived and compiled function of the model, so it covers, in
        declaration order, every field of every declaration (coordinates, parameters with their
        bounds and scales, constants, actuators, outputs with their names, units and scales,
        constraint data and design constraints), the energies and forces, the family's
        fingerprint, the default constraint data and template settings and the metadata: two
        models with the same hash compute the same things under the same names.
        """
        h = hashlib.sha256()
        parts = [
            MODEL_FORMAT_VERSION,
            self.name,
            _declared(self.coordinates),
            _declared(self.parameters),
            _declared(self.constants),
            sp.srepr(self.kinetic),
            sp.srepr(self.potential),
            sp.srepr(self.dissipation),
            repr([sp.srepr(x) for x in self.generalised_forces]),
            repr([(sp.srepr(a), sp.srepr(b)) for a, b in self.point_forces]),
            repr([(k, _declared(v)) for k, v in self.actuators.items()]),
            repr(self.time_scale),
            repr([(k, _declared(o)) for k, o in self.outputs.items()]),
            _declared(self.constraint_data),
            _declared(self.design_constraints),
            self.family.fingerprint(),
            _declared(tuple(sorted(self.constraint_defaults.items()))),
            _declared(tuple(sorted(self.template_defaults.items()))),
            repr(sorted((k, repr(v)) for k, v in self.metadata.items())),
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
        exprs = [
            ("kinetic energy", self.kinetic),
            ("potential energy", self.potential),
            ("dissipation", self.dissipation),
        ]
        exprs += [
            (f"generalised force on {c.name!r}", e)
            for c, e in zip(self.coordinates, self.generalised_forces, strict=False)
        ]
        exprs += [
            (f"point force {k + 1} ({part})", e)
            for k, pair in enumerate(self.point_forces)
            for part, mat in zip(("point", "force"), pair, strict=True)
            for e in mat
        ]
        # outputs may also use accelerations and the actuator forces
        in_outputs = set(self.ddq_symbols) | {self.coordinates[i].u for i in self.actuated_indices}
        checks = [(label, e, allowed) for label, e in exprs]
        checks += [
            (f"output {o.name!r}", o.expr, allowed | in_outputs) for o in self.outputs.values()
        ]
        names = [str(s) for s in allowed]
        for label, e, known in checks:
            stray = sp.sympify(e).free_symbols - known
            if stray:
                first = sorted(map(str, stray))[0]
                raise ModelError(
                    f"unknown symbol(s) {sorted(map(str, stray))} in {shorten(e)}",
                    where=f"model {self.name!r}: {label}",
                    fix=did_you_mean(first, names)
                    + "declare them with builder.parameter(...) or builder.constant(...), and use "
                    "coordinate.q / coordinate.dq for the state",
                )
        design_syms = set(self.p_symbols) | {c.symbol for c in self.constants}
        design_syms |= {d.symbol for d in self.constraint_data}
        for con in self.design_constraints:
            stray = sp.sympify(con.expr).free_symbols - design_syms
            if stray:
                state = stray & set(self.q_symbols + self.dq_symbols + self.ddq_symbols)
                raise ModelError(
                    f"model {self.name!r}: constraint {con.name!r} uses "
                    + (
                        f"the state {sorted(map(str, state))}"
                        if state
                        else f"unknown symbol(s) {sorted(map(str, stray))}"
                    ),
                    fix="a design constraint is algebraic in parameters, constants and constraint "
                    "data; bound an output over the cycle with [outputs.NAME] instead"
                    if state
                    else "declare them with builder.parameter, builder.constant or "
                    "builder.constraint_data",
                )
        known = set(TEMPLATE_DEFAULT_KEYS) | set(self.family.template_keys)
        bad = sorted(set(self.template_defaults) - known)
        if bad:
            raise ModelError(
                f"model {self.name!r}: unknown template setting(s) {bad}",
                where="template_defaults",
                fix=f"use {sorted(known)} (a family adds keys with its template_keys)",
            )


def _declared(obj: Any) -> str:
    """A stable text of a declaration (or a sequence of them): every dataclass field, in order,
    with sympy expressions in their full ``srepr`` form (assumptions included)."""
    if isinstance(obj, (list, tuple)):
        return "[" + ", ".join(_declared(o) for o in obj) + "]"
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        inner = ", ".join(
            f"{f.name}={_declared(getattr(obj, f.name))}" for f in dataclasses.fields(obj)
        )
        return f"{type(obj).__name__}({inner})"
    if isinstance(obj, sp.Basic):
        return sp.srepr(obj)
    return repr(obj)
