"""Automatic lumped-parameter-linear factorisation B u_act = H(q, q', q'') f(p).

The paper (Sec. II-B) derives the lumped vector f(p) by hand. Here it is derived from the model:

1. take the model's effort rows (Euler–Lagrange equations with the reflected actuator and the
   truncated transmission series, :attr:`Model.effort`);
2. non-dimensionalise time, dq = q' / delta and ddq = q'' / delta^2 (eqs. 8-9), with delta the
   model's time-scale parameter;
3. expand every row into a sum of terms and split each term into a design factor (parameters and
   runtime constants only) times a kinematic factor (q, q', q'' only); a term that cannot be split
   raises :class:`~templatedesign.errors.NonSeparableTermError` naming it;
4. collect the distinct design factors (numeric coefficients moved to the kinematic side) into f,
   drop columns of f that are numerically linearly dependent on others (folding their kinematic
   columns into the remaining ones), and compile H and f to CasADi functions.

The same factorisation is applied to the actuator velocity (eq. 16) and to the model's outputs
(e.g. lift), so that every quantity the design problem needs is linear in a lumped vector.

Compiled functions are cached on disk under ``$TEMPLATEDESIGN_CACHE`` (default
``~/.cache/templatedesign``), keyed by :attr:`Model.content_hash`, checked before use and rebuilt
when damaged (:mod:`templatedesign.lumped.cache`).

:func:`compiled_external` (from :mod:`templatedesign.lumped.cache`) turns CasADi functions into C, compiles
them into a shared library cached on disk and loads them back; where no compiler is available (or
``TEMPLATEDESIGN_COMPILE=0``) it returns ``None`` and callers keep the interpreted functions.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import sympy as sp

from ..errors import NonSeparableTermError, shorten
from .cache import c_compiler, cache_dir, compiled_external, load_functions, store_functions
from .progress import stage

if TYPE_CHECKING:  # pragma: no cover
    from ..model.model import Model
from ..model.symbolic import to_casadi, to_casadi_matrix

__all__ = [
    "LumpedForm",
    "compiled_external",
    "compiled_functions",
    "factorise",
    "forward_dynamics",
    "lumped_form",
    "cache_dir",
    "c_compiler",
]

_GROUPS = ("effort", "velocity", "outputs")
#: Layout of the stored functions (2: the direct ``outputs`` take accelerations).
FUNCTIONS_LAYOUT = "2"
_memory: dict[str, dict[str, ca.Function]] = {}


@dataclass(frozen=True)
class Factorisation:
    """Result of :func:`factorise`: rows = H f with H kinematic and f design-only."""

    H: list[list[sp.Expr]]
    f: list[sp.Expr]


@dataclass(frozen=True)
class LumpedForm:
    """Compiled lumped-parameter-linear form of a model.

    Attributes
    ----------
    functions : dict of casadi.Function
        ``H_effort(q, qp, qpp) -> (n, nf)``, ``f_effort(p, c) -> (nf,)``; likewise ``H_velocity``,
        ``f_velocity`` (one row per actuated coordinate, actuator velocity times delta [mm]) and
        ``H_outputs``, ``f_outputs`` (one row per output); plus the direct ``effort(q, dq, ddq, p,
        c)``, forward dynamics ``ddq(q, dq, u, p, c)`` and ``outputs(q, dq, ddq, p, c)`` in
        physical time.
    f_names : dict of list of str
        Printed design factors of each group's lumped vector.
    """

    functions: dict[str, ca.Function]
    f_names: dict[str, list[str]]

    def __getitem__(self, key: str) -> ca.Function:
        return self.functions[key]


def factorise(
    rows: list[sp.Expr],
    kinematic: list[sp.Symbol],
    design: list[sp.Symbol],
    row_names: list[str] | None = None,
    time_scale: sp.Symbol | None = None,
) -> Factorisation:
    """Split ``rows`` into H(kinematic) @ f(design) with a minimal set of design factors.

    Parameters
    ----------
    rows : list of sympy.Expr
        Expressions in the kinematic and design symbols.
    kinematic, design : list of sympy.Symbol
        The two disjoint groups of symbols.
    row_names : list of str, optional
        Names used in error messages.
    time_scale : sympy.Symbol, optional
        The time-scale parameter (for a precise message when it is the mixed symbol).

    Returns
    -------
    Factorisation

    Raises
    ------
    NonSeparableTermError
        When a term mixes design and kinematic symbols inside one function.
    """
    des = set(design)
    row_names = row_names or [f"row {i}" for i in range(len(rows))]
    # terms are collected per (design factor, row) and summed once at the end: adding them one
    # by one to a growing sum re-sorts the sum at every addition (quadratic in the terms)
    terms: dict[sp.Expr, list[list[sp.Expr]]] = {}
    for r, row in enumerate(rows):
        expanded = sp.expand(row, power_base=False, power_exp=False, log=False, trig=False)
        for term in sp.Add.make_args(expanded):
            if term == 0:
                continue
            d, k = term.as_independent(*kinematic, as_Add=False)
            if k.free_symbols & des:
                mixed = sorted(str(s) for s in k.free_symbols & des)
                fix = (
                    "rewrite the model so that every term is (function of parameters) x "
                    "(function of q, dq): expand sums inside trigonometric functions, take "
                    "parameters out of nonlinear functions of the state, or make the offending "
                    "quantity a fixed constant"
                )
                if time_scale is not None and mixed == [str(time_scale)]:
                    fix = (
                        f"{time_scale} is the time scale: it enters through the velocities "
                        f"(dq = q'/{time_scale}), so a velocity-dependent force must be "
                        "homogeneous in the velocities: powers and products of velocities, "
                        "|v| v and sign(v) are fine (v may be any combination of velocities), a "
                        "smooth saturation such as tanh(v / v0) or a velocity inside sin() is not; "
                        "replace it by a homogeneous law, or make the time scale a fixed constant"
                    )
                raise NonSeparableTermError(
                    f"the term {shorten(term)} in the {row_names[r]} equation is not a product "
                    f"of a design factor and a kinematic factor: design symbol(s) {mixed} appear "
                    f"inside a function of the motion ({shorten(k)})",
                    where=row_names[r],
                    fix=fix,
                    term=str(term),
                    kinematic_factor=str(k),
                )
            # every factor free of design symbols (numbers, pi, sqrt(2), ...) goes to H, so that
            # pi m and m are one design factor
            coeff, dfac = d.as_independent(*design, as_Add=False)
            terms.setdefault(dfac, [[] for _ in rows])[r].append(coeff * k)
    columns = {key: [sp.Add(*t) for t in col] for key, col in terms.items()}
    keys = [key for key, col in columns.items() if any(sp.expand(c) != 0 for c in col)]
    keys.sort(key=sp.default_sort_key)
    H_cols = [columns[key] for key in keys]
    keys, H_cols = _drop_dependent(keys, H_cols, design)
    H = [[H_cols[j][i] for j in range(len(keys))] for i in range(len(rows))]
    return Factorisation(H=H, f=keys)


def _drop_dependent(keys, H_cols, design, tol: float = 1e-10):
    """Remove design factors that are linear combinations of others, folding their H columns."""
    if len(keys) <= 1:
        return keys, H_cols
    rng = np.random.default_rng(12345)
    samples = rng.uniform(0.3, 3.0, size=(3 * len(keys) + 5, len(design)))
    fn = sp.lambdify(design, keys, modules="numpy")
    F = np.array([np.broadcast_to(np.asarray(fn(*s), float), (len(keys),)) for s in samples])
    F = F / np.maximum(np.abs(F).max(axis=0), 1e-300)
    kept: list[int] = []
    # factor j = sum of coef[a] * factor basis[a], over the factors kept when j was met
    folded: dict[int, tuple[np.ndarray, list[int]]] = {}
    for j in range(len(keys)):
        if kept:
            coef, *_ = np.linalg.lstsq(F[:, kept], F[:, j], rcond=None)
            resid = np.linalg.norm(F[:, kept] @ coef - F[:, j])
            if resid <= tol * max(1.0, np.linalg.norm(F[:, j])):
                folded[j] = (coef, list(kept))
                continue
        kept.append(j)
    if not folded:
        return keys, H_cols
    scale = np.maximum(np.abs(np.array([fn(*s) for s in samples], dtype=float)).max(axis=0), 1e-300)
    new_cols = {kj: list(H_cols[kj]) for kj in kept}
    for j, (coef, basis) in folded.items():
        for a, kj in enumerate(basis):
            c = sp.Float(coef[a] * scale[j] / scale[kj])
            new_cols[kj] = [x + c * y for x, y in zip(new_cols[kj], H_cols[j], strict=True)]
    return [keys[j] for j in kept], [new_cols[kj] for kj in kept]


def _nondimensional(model: Model):
    """Symbols of q, q', q'' and the substitution dq -> q'/delta, ddq -> q''/delta^2."""
    q = model.q_symbols
    qp = [sp.Symbol(f"{c.name}_p", real=True) for c in model.coordinates]
    qpp = [sp.Symbol(f"{c.name}_pp", real=True) for c in model.coordinates]
    if model.time_scale is None:
        delta = sp.Integer(1)
    else:
        delta = model.parameter(model.time_scale).symbol
    sub = {dq: a / delta for dq, a in zip(model.dq_symbols, qp, strict=True)}
    sub.update({dd: a / delta**2 for dd, a in zip(model.ddq_symbols, qpp, strict=True)})
    return q, qp, qpp, sub


def _time_scale_out(expr: sp.Expr, delta) -> sp.Expr:
    """Take the time scale out of ``Abs`` and ``sign``: |x / delta^k| = |x| / delta^k (delta > 0).

    After dq -> q'/delta a velocity-dependent force such as |v| v, with v a sum of velocities
    (e.g. the normal velocity of a point on a moving link), has delta inside the absolute value;
    since the time scale is positive, it can be taken out and the term becomes separable.
    """
    if not isinstance(delta, sp.Symbol):
        return expr

    def pull(node):
        num, den = sp.fraction(sp.together(node.args[0]))
        c, rest = den.as_coeff_Mul()
        if rest.free_symbols - {delta} or c == 0:
            return node
        if isinstance(node, sp.Abs):
            return sp.Abs(num) / (abs(c) * rest)
        return sp.sign(c) * sp.sign(num)

    return expr.replace(
        lambda e: isinstance(e, (sp.Abs, sp.sign)) and delta in e.free_symbols, pull
    )


def _derive(model: Model) -> tuple[dict[str, ca.Function], dict[str, list[str]]]:
    q, qp, qpp, sub = _nondimensional(model)
    delta = model.parameter(model.time_scale).symbol if model.time_scale else None
    design = model.p_symbols + model.c_symbols
    names = [c.name for c in model.coordinates]

    def nd(e):  # non-dimensional time, time scale out of |.| and sign(.)
        return _time_scale_out(e.xreplace(sub), delta)

    groups = {
        "effort": ([nd(e) for e in model.effort], names),
        "velocity": (
            [
                (nd(v) * model.parameter(model.time_scale).symbol) if model.time_scale else nd(v)
                for v in model.actuator_velocity.values()
            ],
            [f"actuator velocity of {names[i]}" for i in model.actuator_velocity],
        ),
        "outputs": (
            [nd(e) for e in model.output_exprs.values()],
            [f"output {k}" for k in model.output_exprs],
        ),
    }
    sx_q = ca.SX.sym("q", model.n)
    sx_qp = ca.SX.sym("qp", model.n)
    sx_qpp = ca.SX.sym("qpp", model.n)
    sx_p = ca.SX.sym("p", len(model.p_symbols))
    sx_c = ca.SX.sym("c", len(model.c_symbols))
    kin_map = {s: sx_q[i] for i, s in enumerate(q)}
    kin_map.update({s: sx_qp[i] for i, s in enumerate(qp)})
    kin_map.update({s: sx_qpp[i] for i, s in enumerate(qpp)})
    des_map = {s: sx_p[i] for i, s in enumerate(model.p_symbols)}
    des_map.update({s: sx_c[i] for i, s in enumerate(model.c_symbols)})
    fns: dict[str, ca.Function] = {}
    f_names: dict[str, list[str]] = {}
    for g, (rows, row_names) in groups.items():
        fac = factorise(rows, q + qp + qpp, design, row_names, time_scale=delta)
        H = to_casadi_matrix(fac.H, kin_map) if rows and fac.f else ca.SX.zeros(len(rows), 0)
        f = ca.vertcat(*[to_casadi(e, des_map) for e in fac.f]) if fac.f else ca.SX.zeros(0, 1)
        fns[f"H_{g}"] = ca.Function(f"H_{g}", [sx_q, sx_qp, sx_qpp], [H], ["q", "qp", "qpp"], ["H"])
        fns[f"f_{g}"] = ca.Function(f"f_{g}", [sx_p, sx_c], [f], ["p", "c"], ["f"])
        f_names[g] = [str(e) for e in fac.f]
    fns.update(_direct_functions(model, sx_p, sx_c, des_map))
    return fns, f_names


def _direct_functions(model: Model, sx_p, sx_c, des_map) -> dict[str, ca.Function]:
    """CasADi versions of the direct (physical-time) effort, forward dynamics and outputs."""
    n = model.n
    q, dq, ddq = ca.SX.sym("q", n), ca.SX.sym("dq", n), ca.SX.sym("ddq", n)
    u = ca.SX.sym("u", len(model.actuated_indices))
    m = dict(des_map)
    m.update({s: q[i] for i, s in enumerate(model.q_symbols)})
    m.update({s: dq[i] for i, s in enumerate(model.dq_symbols)})
    m.update({s: ddq[i] for i, s in enumerate(model.ddq_symbols)})
    memo: dict = {}
    effort = ca.vertcat(*[to_casadi(e, m, memo) for e in model.effort])
    A = ca.jacobian(effort, ddq)
    b = ca.substitute(effort, ddq, ca.SX.zeros(n))
    Bu = ca.SX.zeros(n)
    for j, i in enumerate(model.actuated_indices):
        Bu[i] = u[j]
    acc = ca.solve(A, Bu - b)
    outs = [to_casadi(e, m, memo) for e in model.output_exprs.values()]
    out = ca.vertcat(*outs) if outs else ca.SX.zeros(0, 1)
    return {
        "effort": ca.Function("effort", [q, dq, ddq, sx_p, sx_c], [effort]),
        "ddq": ca.Function("ddq", [q, dq, u, sx_p, sx_c], [acc]),
        "outputs": ca.Function("outputs", [q, dq, ddq, sx_p, sx_c], [out]),
    }


def lumped_form(model: Model, *, use_cache: bool = True) -> LumpedForm:
    """Derive (or load from cache) the compiled lumped form of ``model``.

    Parameters
    ----------
    model : Model
        The model.
    use_cache : bool
        Read and write the on-disk cache (in-process memoisation is always on).

    Returns
    -------
    LumpedForm
    """
    key = model.content_hash
    if key in _memory:
        fns, names = _memory[key]
        return LumpedForm(fns, names)
    # the layout of the stored functions is part of the entry's name: an entry of another layout
    # (read by another version of the library sharing the cache) is neither read nor replaced
    path = cache_dir() / f"templatedesign-{key[:32]}-f{FUNCTIONS_LAYOUT}"
    loaded = load_functions(path, key) if use_cache else None
    if loaded is None:  # missing or damaged (a damaged entry is replaced)
        where = f", cached in {cache_dir()}" if use_cache else ""
        with stage(f"deriving the lumped form of {model.name} (first run only{where})"):
            loaded = _derive(model)
        if use_cache:
            try:
                store_functions(path, *loaded, key=key)
            except OSError:  # a read-only cache: derived again next time
                pass
    _memory[key] = loaded
    return LumpedForm(*loaded)


def compiled_functions(model: Model) -> dict[str, ca.Function]:
    """The compiled CasADi functions of ``model`` (see :class:`LumpedForm`)."""
    return lumped_form(model).functions


def clear_memory_cache() -> None:
    """Forget the in-process memo (the on-disk cache is untouched)."""
    _memory.clear()


def forward_dynamics(model: Model, q, dq, u_act, params: Mapping[str, float]) -> np.ndarray:
    """Accelerations d^2q/dt^2 [unit/ms^2] of ``model`` from state and actuator forces (one state).

    The model's compiled ``ddq`` function (the mass matrix solved against the actuator and
    passive forces), the one the simulator integrates.

    Parameters
    ----------
    model : Model
        The robot model.
    q, dq : array_like, shape (n,)
        Position [unit] and velocity [unit/ms].
    u_act : array_like, shape (n_actuated,)
        Actuator force per actuated coordinate [mN].
    params : mapping
        Design parameter name -> value (and runtime constants).

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    fns = compiled_functions(model)
    p = model.param_vector({k: v for k, v in params.items() if k in model.param_names})
    c = model.constant_vector(params)
    out = fns["ddq"](np.asarray(q, float), np.asarray(dq, float), np.atleast_1d(u_act), p, c)
    return np.asarray(out, dtype=float).ravel()
