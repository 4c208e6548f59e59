"""Named design constraints (the feasible set P, paper Sec. III-A.3).

Each constraint builds CasADi expressions ``lb <= g <= ub`` from a :class:`ConstraintContext`
(physical design parameters, the problem's data parameters, template quantities). Constraints
marked ``linear`` are linear in the design parameters; they form the polytope checked with an LP
before the solver runs. Constraint data (limits, ratios) are CasADi parameters of the compiled
solver, so a sweep changes them without rebuilding.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from .model import Model

__all__ = ["Constraint", "ConstraintContext", "constraint_set", "DATA_DEFAULTS"]

INF = float("inf")

DATA_DEFAULTS: dict[str, float] = {
    "tau2_max_ratio": 2.0,
    "tau2_min_ratio": 0.0,
    "min_lift_mg": 0.0,
    "density_min": 0.0,
    "density_max": INF,
    "ar_min": 0.0,
    "ar_max": INF,
    "max_force_mN": 1e12,  # peak actuator force limit [mN] (epigraph peak form); none by default
}


@dataclass
class ConstraintContext:
    """What a constraint builder may use.

    Attributes
    ----------
    model : Model
    P : dict of casadi.SX
        Design parameters in physical units, by name.
    data : dict of casadi.SX
        Constraint data parameters, by name (see :data:`DATA_DEFAULTS`).
    qa : dict of casadi.SX
        Actuated coordinate trajectory (N,) per actuated index (perturbed if it is perturbed).
    qa_max_template : dict of casadi.SX
        max |q_a| of the template per actuated index.
    mean_outputs : dict of casadi.SX
        Cycle mean of each model output (physical units).
    displacement_mode : str
        ``"linearized"`` (paper eq. 25) or ``"series"`` (per knot, truncated series).
    lift_mode : str
        ``"linear"`` (A_w >= alpha delta), ``"exact"`` (mean lift >= requested) or ``"off"``.
    """

    model: Model
    P: dict[str, Any]
    data: dict[str, Any]
    qa: dict[int, Any]
    qa_max_template: dict[int, Any]
    mean_outputs: dict[str, Any]
    displacement_mode: str = "linearized"
    lift_mode: str = "linear"
    extra: dict[str, Any] = field(default_factory=dict)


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
    tr = ctx.model.actuator_of(i).transmission
    out = []
    for v in (tr.tau1, tr.tau2):
        out.append(ctx.P[v] if isinstance(v, str) and v in ctx.P else _num(ctx.model, v))
    return out


def _num(model: Model, v) -> float:
    if isinstance(v, str):
        return model.constant_values()[v]
    return float(v)


def _displacement(i: int) -> Constraint:
    def build(ctx: ConstraintContext):
        t1, t2 = _tau(ctx, i)
        xm = ctx.model.actuator_of(i).max_displacement
        if ctx.displacement_mode == "series":
            qa = ctx.qa[i]
            x = qa / t1 - t2 * qa**3 / (3 * t1**4)
            return x, -xm, xm
        # paper eq. (25): linearisation at (tau1_0, 0) of the series inverse at max |q_a|;
        # for an odd cubic it coincides with tau(x_max) >= max|q_a| (exact for tau2 >= 0)
        tau10 = ctx.qa_max_template[i] / xm
        return t2 - 3 * (tau10 - t1) / xm**2, 0.0, INF

    return Constraint(
        "actuator_displacement", build, linear=True, description="|q_act| <= qact_max"
    )


def _nonlinearity(i: int) -> list[Constraint]:
    def upper(ctx: ConstraintContext):
        t1, t2 = _tau(ctx, i)
        return ctx.data["tau2_max_ratio"] * t1 - t2, 0.0, INF

    def lower(ctx: ConstraintContext):
        t1, t2 = _tau(ctx, i)
        return t2 - ctx.data["tau2_min_ratio"] * t1, 0.0, INF

    return [
        Constraint("transmission_nonlinearity", upper, description="tau2 <= tau2_max_ratio * tau1"),
        Constraint(
            "transmission_nonlinearity_min",
            lower,
            description="tau2 >= tau2_min_ratio * tau1 (with the default ratio 0: the bound tau2 >= 0)",
        ),
    ]


def _wing_constraints() -> list[Constraint]:
    def density_min(ctx):
        return ctx.P["mw"] - ctx.data["density_min"] * ctx.P["Aw"], 0.0, INF

    def density_max(ctx):
        return ctx.data["density_max"] * ctx.P["Aw"] - ctx.P["mw"], 0.0, INF

    def ar_min(ctx):
        return ctx.P["Aw"] - ctx.data["ar_min"] * ctx.P["cbar2"], 0.0, INF

    def ar_max(ctx):
        return ctx.data["ar_max"] * ctx.P["cbar2"] - ctx.P["Aw"], 0.0, INF

    def min_lift(ctx):
        if ctx.lift_mode == "exact":
            from .models.flapping import MG_PER_MN

            return ctx.mean_outputs["lift"] * MG_PER_MN - ctx.data["min_lift_mg"], 0.0, INF
        # A_w >= alpha delta (paper III-A.3.e), alpha calibrated per solve from the template
        return ctx.P["Aw"] - ctx.data["min_lift_alpha"] * ctx.P["delta"], 0.0, INF

    return [
        Constraint("wing_density_min", density_min, description="m_w >= rho_min A_w"),
        Constraint("wing_density_max", density_max, description="m_w <= rho_max A_w"),
        Constraint("aspect_ratio_min", ar_min, description="A_w >= AR_min cbar^2"),
        Constraint("aspect_ratio_max", ar_max, description="A_w <= AR_max cbar^2"),
        Constraint("min_lift", min_lift, description="lift >= min_lift_mg (A_w >= alpha delta)"),
    ]


def constraint_set(model: Model, *, lift_mode: str = "linear") -> list[Constraint]:
    """The named constraints that apply to ``model``.

    Every model gets the actuator displacement and transmission nonlinearity constraints of each
    actuated coordinate whose tau2 is a design parameter; the flapping wing adds wing density,
    aspect ratio and minimum lift (paper III-A.3 (a)-(e)).
    """
    out: list[Constraint] = []
    for i in model.actuated_indices:
        out.append(_displacement(i))
        tr = model.actuator_of(i).transmission
        if isinstance(tr.tau2, str) and tr.tau2 in model.param_names:
            out.extend(_nonlinearity(i))
    if model.metadata.get("kind") == "flapping_wing":
        wing = _wing_constraints()
        if lift_mode == "off":
            wing = [c for c in wing if c.name != "min_lift"]
        elif lift_mode == "exact":
            wing = [
                Constraint(c.name, c.build, linear=False, description=c.description)
                if c.name == "min_lift"
                else c
                for c in wing
            ]
        out.extend(wing)
    return out
