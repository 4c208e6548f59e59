"""Named design constraints (the feasible set P, paper Sec. III-A.3).

Each constraint builds CasADi expressions ``lb <= g <= ub`` from a :class:`ConstraintContext`
(physical design parameters, the problem's data parameters, template quantities). Constraints
marked ``linear`` are linear in the design parameters; they form the polytope checked with an LP
before a failed solve is reported. Constraint data (limits, ratios) are CasADi parameters of the
compiled solver, so a sweep changes them without rebuilding.

Three sources, none of which knows what a model is for:

- the transmission of every actuated coordinate (the core's :class:`~.declarations.Actuator`):
  actuator displacement, and the nonlinearity limits when tau2 is a design parameter;
- the constraints the model declares (:meth:`~templatedesign.model.builder.ModelBuilder.constraint`);
- the constraints its family adds for a structural option (:meth:`.ModelFamily.constraints`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import sympy as sp

from ..model.declarations import ConstraintData
from ..model.model import Model
from ..model.symbolic import to_casadi
from ..model.transmission import series_expressions

__all__ = [
    "ACTUATOR_DISPLACEMENT",
    "DYNAMICS_ROWS",
    "DY_STEP",
    "MAX_FORCE",
    "PEAK_FORCE",
    "TRANSMISSION_NONLINEARITY",
    "TRANSMISSION_NONLINEARITY_MIN",
    "UNDERACTUATION",
    "Constraint",
    "ConstraintContext",
    "constraint_set",
    "CORE_DATA_DECL",
    "is_linear_in",
]

INF = float("inf")

# Names of the row groups the core writes (keys of ``DesignNLP.g_rows`` and of a result's
# ``constraints``); every module spells them through these.
#: The passive rows of the dynamics (paper eq. 18, right): zero generalised force.
UNDERACTUATION = "underactuation"
#: The epigraph rows of the peak actuator force, -s <= u_k <= s.
PEAK_FORCE = "peak_force"
#: The actuator force limit s <= max_force_mN.
MAX_FORCE = "max_force"
#: The knot-to-knot bound on the perturbation, |Delta_{k+1} - Delta_k| <= dy_step_max.
DY_STEP = "dy_step"
#: The actuator displacement limit (paper eq. 25, or per knot in the series form).
ACTUATOR_DISPLACEMENT = "actuator_displacement"
#: The transmission's nonlinearity limits, tau2 <= ratio tau1 and tau2 >= ratio tau1.
TRANSMISSION_NONLINEARITY = "transmission_nonlinearity"
TRANSMISSION_NONLINEARITY_MIN = "transmission_nonlinearity_min"
#: Row groups of the dynamics, not reported as constraints.
DYNAMICS_ROWS = (UNDERACTUATION, PEAK_FORCE)

#: Constraint data of the core (the transmission and the actuator force).
CORE_DATA_DECL: tuple[ConstraintData, ...] = (
    ConstraintData("tau2_max_ratio", 2.0, "1/mm^2", lower=0.0, description="tau2 <= ratio tau1"),
    # the series' validity at the template's stroke: tau2 q_a,max^2 / tau1^3 <= epsilon (set per
    # solve: 0 where tau2_max_ratio is given, else the dimensionless default)
    ConstraintData(
        "tau2_max_epsilon",
        0.0,
        lower=0.0,
        description="tau2 x^2 / tau1 at the template's actuator stroke x = q_a,max / tau1",
    ),
    # the scale of that row (1 with the ratio; q_a,max^2 / tau1_0^3 with epsilon, so that the
    # row is O(epsilon)); set per solve
    ConstraintData("tau2_row_scale", 1.0, positive=True, computed=True),
    ConstraintData("tau2_min_ratio", 0.0, "1/mm^2", lower=0.0, description="tau2 >= ratio tau1"),
    # peak actuator force limit (epigraph peak form); none by default
    ConstraintData("max_force_mN", 1e12, "mN", positive=True, description="peak actuator force"),
)


@dataclass
class ConstraintContext:
    """What a constraint builder may use.

    Attributes
    ----------
    model : Model
    P : dict of casadi.SX
        Design parameters in physical units, by name.
    C : dict of casadi.SX
        Runtime constants, by name.
    data : dict of casadi.SX
        Constraint data parameters, by name.
    qa : dict of casadi.SX
        Actuated coordinate trajectory (N,) per actuated index (perturbed if it is perturbed).
    qa_max_template : dict of casadi.SX
        max |q_a| of the template per actuated index.
    mean_outputs : dict of casadi.SX
        Cycle mean of each model output (physical units).
    displacement_mode : str
        ``"linearized"`` (paper eq. 25) or ``"series"`` (per knot, truncated series).
    options : mapping
        The family's structural options.
    perturbed : frozenset of int
        Coordinates the perturbation moves: a limit on one of them holds at every knot of the
        perturbed trajectory (``qa``), not on the template's (``qa_max_template``).
    """

    model: Model
    P: dict[str, Any]
    data: dict[str, Any]
    qa: dict[int, Any]
    qa_max_template: dict[int, Any]
    mean_outputs: dict[str, Any]
    C: dict[str, Any] = field(default_factory=dict)
    displacement_mode: str = "linearized"
    options: Mapping[str, str] = field(default_factory=dict)
    perturbed: frozenset[int] = frozenset()


@dataclass(frozen=True)
class Constraint:
    """A named constraint ``lb <= g(context) <= ub``.

    Parameters
    ----------
    name : str
        Name reported in results (``active_constraints``).
    build : callable
        ``build(ctx) -> (g, lb, ub)`` with ``g`` a CasADi column and numeric bounds.
    linear : bool
        True when ``g`` is linear in the design parameters only.
    description : str
        One line for reports.
    """

    name: str
    build: Callable[[ConstraintContext], tuple[Any, float, float]]
    linear: bool = True
    description: str = ""


def _tau(ctx: ConstraintContext, i: int):
    """(tau1, tau2) of the actuator of coordinate ``i``: design parameters, constants or numbers."""
    tr = ctx.model.actuator_of(i).transmission
    out = []
    for v in (tr.tau1, tr.tau2):
        if isinstance(v, str):
            out.append(ctx.P.get(v, ctx.C.get(v, ctx.model.constant_values().get(v))))
        else:
            out.append(float(v))
    return out


def _displacement(i: int) -> Constraint:
    def build(ctx: ConstraintContext):
        t1, t2 = _tau(ctx, i)
        xm = ctx.model.actuator_of(i).max_displacement
        if ctx.displacement_mode == "series":
            return series_expressions(ctx.qa[i], t1, t2)["tau_inv"], -xm, xm
        # paper eq. (25): linearisation at (tau1_0, 0) of the series inverse at max |q_a|;
        # for an odd cubic it coincides with tau(x_max) >= max|q_a| (exact for tau2 >= 0)
        if i in ctx.perturbed:
            # the actuated coordinate is perturbed: the same condition at every knot of the
            # perturbed trajectory, tau(x_max) >= +-q_a,k (two rows per knot), so that the limit
            # holds on the trajectory the design flaps, not only on the template
            qa = ctx.qa[i]
            rows = [t2 - 3 * (sign * qa / xm - t1) / xm**2 for sign in (1.0, -1.0)]
            return ca.vertcat(*rows), 0.0, INF
        tau10 = ctx.qa_max_template[i] / xm
        return t2 - 3 * (tau10 - t1) / xm**2, 0.0, INF

    return Constraint(ACTUATOR_DISPLACEMENT, build, linear=True, description="|q_act| <= qact_max")


def _nonlinearity(i: int) -> list[Constraint]:
    def upper(ctx: ConstraintContext):
        # one row for both spellings of the limit, exactly one of them nonzero in a solve: the
        # dimensional tau2 <= ratio tau1, or the dimensionless relative stiffening at the stroke
        # the template asks of the actuator, tau2 x^2 / tau1 <= epsilon with x = q_a,max / tau1
        # (first order; the exact stroke is shorter for tau2 > 0, so the limit is conservative)
        t1, t2 = _tau(ctx, i)
        qa2 = ctx.qa_max_template[i] ** 2 + 1e-300
        eps = ctx.data["tau2_max_epsilon"]
        g = ctx.data["tau2_max_ratio"] * t1 + eps * t1**3 / qa2 - t2
        return g * ctx.data["tau2_row_scale"], 0.0, INF

    def lower(ctx: ConstraintContext):
        t1, t2 = _tau(ctx, i)
        return t2 - ctx.data["tau2_min_ratio"] * t1, 0.0, INF

    return [
        Constraint(
            TRANSMISSION_NONLINEARITY,
            upper,
            linear=False,
            description="tau2 <= tau2_max_ratio * tau1, or tau2 x^2 / tau1 <= tau2_max_epsilon",
        ),
        Constraint(
            TRANSMISSION_NONLINEARITY_MIN,
            lower,
            description="tau2 >= tau2_min_ratio * tau1 (with the default ratio 0: the bound tau2 >= 0)",
        ),
    ]


def is_linear_in(expr: sp.Expr, symbols) -> bool:
    """True when ``expr`` is a polynomial of degree <= 1 in ``symbols``."""
    try:
        return sp.Poly(sp.expand(expr), *symbols).total_degree() <= 1
    except sp.PolynomialError:
        return False


def _declared(model: Model, con) -> Constraint:
    """A model-declared constraint as a :class:`Constraint`."""
    expr = model.bake(con.expr)

    def build(ctx: ConstraintContext):
        symbols = {model.parameter(n).symbol: v for n, v in ctx.P.items()}
        symbols.update({c.symbol: ctx.C[c.name] for c in model.constants if c.runtime})
        symbols.update({d.symbol: ctx.data[d.name] for d in model.constraint_data})
        return to_casadi(expr, symbols), con.lower, con.upper

    return Constraint(
        con.name,
        build,
        linear=is_linear_in(expr, model.p_symbols),
        description=con.description or f"{con.lower} <= {con.expr} <= {con.upper}",
    )


def constraint_set(model: Model, *, options: Mapping[str, str] | None = None) -> list[Constraint]:
    """The named constraints that apply to ``model``.

    Every model gets the actuator displacement and transmission nonlinearity constraints of each
    actuated coordinate whose tau2 is a design parameter, then the constraints it declares, then
    those its family adds for ``options``.
    """
    out: list[Constraint] = []
    for i in model.actuated_indices:
        out.append(_displacement(i))
        tr = model.actuator_of(i).transmission
        if isinstance(tr.tau2, str) and tr.tau2 in model.param_names:
            out.extend(_nonlinearity(i))
    # the transmission rows of several actuators share their names (one group each); a declared
    # or family constraint needs a name of its own
    taken = {c.name for c in out}
    own = [_declared(model, c) for c in model.design_constraints]
    own += model.family.constraints(model, dict(options or {}))
    names = [c.name for c in own]
    dup = sorted({n for n in names if names.count(n) > 1 or n in taken})
    if dup:
        from ..errors import ModelError

        raise ModelError(
            f"model {model.name!r}: constraint name(s) {dup} used twice",
            fix="give each declared constraint its own name (the transmission's are "
            "actuator_displacement and transmission_nonlinearity[_min])",
        )
    out.extend(own)
    return out
