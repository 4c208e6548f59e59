"""The design NLP (paper eq. 21), compiled once and re-solved many times.

Decision variables (scaled, so IPOPT sees O(1) numbers): the design p / p_scale, the perturbation
Delta of the perturbed coordinates at every knot (divided by ``dy_scale``), and one peak-force
slack per actuator. With Q = Y + Delta, Q' = D1 Q and Q'' = D2 Q (periodic central differences, so
perturbed velocities and accelerations follow from perturbed positions)::

    u_k          = [H(Q_k, Q'_k, Q''_k) f(p)]_actuated          actuator force [mN]
    0            = [H(Q_k, Q'_k, Q''_k) f(p)]_passive           underactuation (eq. 18, right)
    -s <= u_k <= s                                              peak force (epigraph form)
    |Delta_{k+1} - Delta_k| <= dy_step_max                      no spiky perturbations
    named constraints (transmission, model-declared, the family's)
    output bounds: min_mean <= mean(y) <= max_mean, |y_k| <= max_peak,
                   min_value <= y_k <= max_value                   (rows / the output's scale)

Objective: w_power mean ramp(P_k)/P_ref + w_force mean |u_k|/u_ref + w_rms mean (u_k/u_ref)^2
+ w_peak s/u_ref + w_dy sum Delta^2 / N + sum_i w_i (p_i / target_i - 1)^2
+ sum_o w_o mean(y_o) / scale_o (w_o / scale_o is one solver parameter), with smooth ramp and absolute value. The peak term can use
log-sum-exp instead (the paper's choice).

The NLP is written once for one knot and once for its global part (design, slacks, cycle means);
its gradient, constraint Jacobian and Hessian of the Lagrangian are derived for one knot and
assembled by constant sparse maps (:mod:`templatedesign.lumped.knotwise`), then compiled to C where a
compiler is available, so building a solver derives nothing of size N.

Everything a sweep varies (template, constraint data, weights, pull targets, runtime constants
such as k_phi, bounds) is a solver parameter or a bound, so one compiled solver serves a sweep.
"""

from __future__ import annotations

import functools
from typing import Any

import casadi as ca
import numpy as np

from ..errors import ConfigError
from ..lumped.cache import compiled_external
from ..lumped.form import lumped_form
from ..lumped.knotwise import KnotSeparable
from ..model.model import Model
from ..solvers.ipopt import WARM_OPTIONS, ipopt_solver
from .constraints import (
    DY_STEP,
    MAX_FORCE,
    PEAK_FORCE,
    UNDERACTUATION,
    ConstraintContext,
    constraint_set,
)
from .nlp_vectors import NLPVectors
from .settings import (
    LSE_PEAKS,
    WEIGHT_NAMES,
    Structure,
    data_names,
    family_options,
    output_row_name,
    ratio_row_name,
)

__all__ = ["DesignNLP", "check_structure"]


#: Exponents of the log-sum-exp terms are smoothly capped at this value: exp of it (and its square,
#: in the Hessian) is finite, and a term so far above the shift c (beta max|u| at the start) is
#: never near a solution.
LSE_EXPONENT_CAP = 300.0


def _capped(a):
    """``a`` for ``a`` well below :data:`LSE_EXPONENT_CAP`, smoothly at most the cap above it:
    a - softplus(a - cap), softplus written without overflow (max(z, 0) + log1p(exp(-|z|)))."""
    z = a - LSE_EXPONENT_CAP
    return a - (ca.fmax(z, 0) + ca.log1p(ca.exp(-ca.fabs(z))))


def check_structure(model: Model, structure: Structure) -> None:
    """Raise :class:`ConfigError` where ``model`` cannot be solved with ``structure``: no
    time-scale parameter, an output row, objective term or ratio of an output it does not have
    (what :class:`DesignNLP` checks before it builds anything).

    Parameters
    ----------
    model : Model
        The robot model.
    structure : Structure
        Structural options.
    """
    if model.time_scale is None:
        raise ConfigError(
            f"model {model.name!r} has no time-scale parameter",
            fix="declare one with builder.time_scale('delta')",
        )
    family_options(model, structure)
    unknown = [n for n, _k in structure.outputs if n not in model.output_exprs]
    unknown += [n for n in structure.weighted if n not in model.output_exprs]
    unknown += [o for r in structure.ratios for o in r[1:] if o not in model.output_exprs]
    if unknown:
        raise ConfigError(
            f"model {model.name!r} has no output(s) {sorted(unknown)}",
            where="outputs",
            fix=f"use one of {list(model.output_exprs)}",
        )


class DesignNLP(NLPVectors):
    """The compiled design problem of a model for one :class:`Structure`.

    Parameters
    ----------
    model : Model
        The robot model.
    structure : Structure
        Structural options.

    Notes
    -----
    The parameter vector of the compiled solver is laid out by :attr:`theta_slices`:
    ``template`` (N x n, row-major), ``constants`` (runtime constants), ``weights``
    (:data:`WEIGHT_NAMES`), ``pull_target``, ``pull_weight`` (per design parameter), ``data``
    (constraint data, :attr:`data_names`), ``output_scale`` (per output the divisor of its mean
    row, then per output the divisor of its per-knot rows: peak and signed value),
    ``output_weight`` (per output: objective weight / objective scale) and ``ratios`` (per ratio:
    min, max, row divisor, objective weight / objective scale).
    """

    def __init__(self, model: Model, structure: Structure | None = None) -> None:
        structure = structure or Structure()
        check_structure(model, structure)
        self.model = model
        self.structure = structure
        self.options = family_options(model, structure)
        self.lumped = lumped_form(model)
        self.constraints = constraint_set(model, options=self.options)
        self.data_names = data_names(model, self.options)
        self._build()

    # ------------------------------------------------------------------ layout
    def _layout(self) -> None:
        m, N = self.model, self.structure.knots
        sizes = [
            ("template", N * m.n),
            # the state perturbation's template velocities at N + 1 knots [unit per knot]
            ("template_velocity", (N + 1) * m.n if self.structure.perturb == "state" else 0),
            ("constants", len(m.runtime_constant_names)),
            ("weights", len(WEIGHT_NAMES)),
            ("pull_target", len(m.param_names)),
            ("pull_weight", len(m.param_names)),
            ("pull_zero_weight", len(m.param_names)),  # pulls towards 0: weight p^2
            ("data", len(self.data_names)),
            ("output_scale", 2 * len(m.output_exprs)),  # mean rows, then peak rows
            ("output_weight", len(m.output_exprs)),
            # per ratio: min, max, row divisor, objective weight / objective scale
            ("ratios", 4 * len(self.structure.ratios)),
            # per actuator: the shift c of the log-sum-exp peak, sum exp(beta u - c) (set per
            # solve from the start design, so that no exponential overflows)
            ("lse_shift", len(m.actuated_indices)),
            # the constants 0 and 1, read by the knots that differ (first and last knot of the
            # non-periodic state perturbation)
            ("knot_flags", 2),
        ]
        self.theta_slices: dict[str, slice] = {}
        start = 0
        for name, size in sizes:
            self.theta_slices[name] = slice(start, start + size)
            start += size
        self.n_theta = start
        #: whole-state perturbation on N + 1 non-periodic knots (``perturb = "state"``)
        self.state = self.structure.perturb == "state"
        self.perturbed = (
            tuple(range(m.n)) if self.structure.perturb != "passive" else tuple(m.passive_indices)
        )
        #: perturbation knots and components: N x (perturbed positions), or (N + 1) x (all
        #: positions and velocities) for the state perturbation
        self.dy_shape = (N + 1, 2 * m.n) if self.state else (N, len(self.perturbed))
        self.n_p = len(m.param_names)
        self.n_dy = self.dy_shape[0] * self.dy_shape[1]
        self.n_s = len(m.actuated_indices) if self.structure.peak == "epigraph" else 0
        self.n_x = self.n_p + self.n_dy + self.n_s
        self.p_scale = np.array([p.scale for p in m.parameters])
        self.dy_scale = 0.1

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        self._layout()
        knot, glob, shared, lin = self._knot_functions()
        m, st, N = self.model, self.structure, self.structure.knots
        n_pert = len(self.perturbed)
        s0 = self.n_p + self.n_dy
        t0 = self.theta_slices["template"].start
        knot_index, knot_theta = [], []
        f0 = self.theta_slices["knot_flags"].start  # theta index of the constant 0 (then 1)
        for k in range(N):
            if self.state:
                # the state at knots k-1, k, k+1 of N + 1 (not periodic); knot 0 has no
                # predecessor: its slot reads knot N, weighted by 0 (see _knot_functions)
                rows = (N if k == 0 else k - 1, k, k + 1)
                nk = N + 1
                dy_idx = [self.n_p + j * nk + r for j in range(2 * m.n) for r in rows]
                window = (0,)
                v0 = self.theta_slices["template_velocity"].start
                extra = [v0 + j * nk + r for j in range(m.n) for r in rows]  # velocities
                extra += [f0 + (k == 0), f0 + (k == N - 1)]  # first and last knot
            else:
                dy_idx = [self.n_p + j * N + (k + r) % N for j in range(n_pert) for r in (-1, 0, 1)]
                window, extra = (-1, 0, 1), []
            knot_index.append(list(range(self.n_p)) + list(range(s0, s0 + self.n_s)) + dy_idx)
            knot_theta.append(
                [t0 + ((k + r) % N) * m.n + j for j in range(m.n) for r in window] + extra
            )
        glob_index = list(range(self.n_p)) + list(range(s0, s0 + self.n_s))
        self.knotwise = KnotSeparable(
            knot,
            glob,
            np.array(knot_index),
            np.array(glob_index),
            np.array(knot_theta),
            self.n_x,
            self.n_theta,
            shared=shared,
        )

        x = ca.SX.sym("x", self.n_x)
        th = ca.SX.sym("theta", self.n_theta)
        J, G, (q, U, V, outs) = self.knotwise.expressions(x, th)
        self.linear_rows = ca.Function("linear_rows", [x, th], list(lin(x[: self.n_p], th)))

        nlp = {"x": x, "p": th, "f": J, "g": G}
        opts: dict[str, Any] = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.tol": 1e-8,
            "ipopt.acceptable_tol": 1e-6,
            "ipopt.max_iter": 500,
            "ipopt.mu_strategy": "adaptive",
            "ipopt.hessian_approximation": st.hessian,
            "ipopt.linear_solver": "mumps",
        }
        for k, v in st.ipopt:
            opts[k if k.startswith("ipopt.") else f"ipopt.{k}"] = v
        self.ipopt_options = {k: v for k, v in opts.items() if k.startswith("ipopt.")}
        # derivatives derived per knot and assembled (knotwise.py): nlpsol derives nothing;
        # compiled to C where a compiler is available (once per model and structure, cached on
        # disk), else evaluated by CasADi's virtual machine
        self.derivatives = self.knotwise.functions(hessian=st.hessian == "exact")
        compiled = compiled_external(f"nlp-{m.name}", list(self.derivatives.values()))
        self.compiled = compiled is not None
        if compiled is not None:
            self.derivatives = {k: compiled[f.name()] for k, f in self.derivatives.items()}
        self.nlp_sx, self.solver_options = nlp, {**opts, **self.derivatives}
        # evaluation of everything a result needs, at a solution
        p = x[: self.n_p] * self.p_scale
        self.evaluate = ca.Function(
            "evaluate",
            [x, th],
            [p, q.T, U, V, outs, J, G],
            ["x", "theta"],
            ["p", "Q", "U", "V", "outputs", "J", "g"],
        )

    @functools.cached_property
    def solver(self) -> ca.Function:
        """IPOPT on this NLP, with the compiled derivative functions; built on first use (the
        reduced path never asks for it, unless it falls back on IPOPT)."""
        return ipopt_solver("design", self.nlp_sx, self.solver_options)

    @functools.cached_property
    def warm_solver(self) -> ca.Function:
        """IPOPT started from a neighbouring solution's point and multipliers
        (:data:`~templatedesign.solvers.ipopt.WARM_OPTIONS`), sharing the derivative functions of
        :attr:`solver`; built on first use."""
        return ipopt_solver("design_warm", self.nlp_sx, self.solver_options, warm=WARM_OPTIONS)

    def _knot_functions(self):
        """The NLP written for one knot and for the global part (see :mod:`.knotwise`).

        Knot k sees the design, the peak slacks and the perturbation at knots k-1, k, k+1 (its
        central differences) and the template there; it contributes its objective terms, its rows
        (underactuation, peak force, perturbation step, per-knot named constraints) and the
        quantities summed over the cycle (mean outputs; the log-sum-exp peak). The global part
        has the peak and pull terms, the force limit and the named constraints of the design and
        the cycle means. Returns (knot, glob, shared, linear) functions.
        """
        m, st, N = self.model, self.structure, self.structure.knots
        L = self.lumped
        n_pert = len(self.perturbed)
        th = ca.SX.sym("theta", self.n_theta)
        ts = self.theta_slices
        pz, s = ca.SX.sym("p", self.n_p), ca.SX.sym("s", self.n_s)
        # perturbation at knots k-1, k, k+1 (scaled): of the perturbed positions, or of the whole
        # state (positions, then velocities)
        z = ca.SX.sym("dy", 3, 2 * m.n if self.state else n_pert)
        # template positions at knots k-1, k, k+1 (at k, and its velocities at k-1, k, k+1, for
        # the state perturbation)
        Y3 = ca.SX.sym("y", 1 if self.state else 3, m.n)
        V3 = ca.SX.sym("v", 3 if self.state else 0, m.n)
        flags = ca.SX.sym("flags", 2 if self.state else 0)  # (first knot, last knot)
        p = pz * self.p_scale
        c = th[ts["constants"]]
        w = dict(zip(WEIGHT_NAMES, ca.vertsplit(th[ts["weights"]]), strict=True))
        data = dict(zip(self.data_names, ca.vertsplit(th[ts["data"]]), strict=True))
        P = {name: p[i] for i, name in enumerate(m.param_names)}
        delta = P[m.time_scale]

        dy3 = z * self.dy_scale
        dy_k = dy3[1, :]  # the perturbation at knot k
        if self.state:
            q, qp, qpp = self._state_kinematics(Y3, V3, dy3, flags)
        else:
            cols = []
            for j in range(m.n):
                col = Y3[:, j]
                if j in self.perturbed:
                    col = col + dy3[:, self.perturbed.index(j)]
                cols.append(col)
            Q3 = ca.horzcat(*cols)
            q = Q3[1, :].T
            qp = (Q3[2, :] - Q3[0, :]).T / 2  # periodic central differences
            qpp = (Q3[2, :] - 2 * Q3[1, :] + Q3[0, :]).T

        # The lumped vectors f(p) are the same at every knot: the knot function takes them as
        # an input (``shared``), so that the whole-cycle expressions compute them once; the
        # per-knot derivatives see the composition (knot of design).
        groups = ["effort", "velocity"] + (["outputs"] if m.output_exprs else [])
        f_sym = {g: ca.SX.sym(f"f_{g}", L[f"f_{g}"].size1_out(0)) for g in groups}
        phi = ca.vertcat(*f_sym.values())

        def rows(group: str):
            return ca.mtimes(L[f"H_{group}"](q, qp, qpp), f_sym[group])

        E = rows("effort")
        act, pas = list(m.actuated_indices), list(m.passive_indices)
        U = E[act]  # actuator force [mN]
        V = rows("velocity") / delta  # actuator velocity [mm/ms]
        outs = rows("outputs") if m.output_exprs else ca.SX.zeros(0, 1)

        u_ref = np.array([m.actuator_of(i).force_scale for i in act])
        x_ref = np.array([m.actuator_of(i).max_displacement for i in act])
        x_ref = np.where(np.isfinite(x_ref), x_ref, 1.0)
        d0 = m.parameter(m.time_scale).initial
        P_ref = float(np.sum(u_ref * x_ref) * 2 * np.pi / (N * d0))
        self.u_ref, self.P_ref = u_ref, P_ref
        Un = U / u_ref  # the rows' force, over its nominal value
        power = U * V
        if st.objective == "raw":
            # the terms in the model's own units ([mW], [mN]); the smooth ramp
            # x/2 (1 + x / sqrt(x^2 + eps^2)), which is 0 at 0 (the authors' code)
            Uo = U
            eps_p = st.power_smoothing or 1e-3 * P_ref
            ramp = power / 2 * (1 + power / ca.sqrt(power**2 + eps_p**2))
            absu = ca.sqrt(U**2 + (1e-3 * u_ref) ** 2)
            f_k = w["power"] * ca.sum1(ramp) / N
        else:
            Uo = Un
            eps_u, eps_p = 1e-3, st.power_smoothing or 1e-3 * P_ref
            ramp = (power + ca.sqrt(power**2 + eps_p**2)) / 2
            absu = ca.sqrt(Un**2 + eps_u**2)
            f_k = w["power"] * ca.sum1(ramp) / N / P_ref
        f_k += w["force"] * ca.sum1(absu) / N
        f_k += w["rms"] * ca.sum1(Uo**2) / N
        f_k += w["dy"] * ca.sumsqr(dy_k) / N
        if self.state:  # the last knot's state is only knot N-1's successor: count it there
            f_k += w["dy"] * flags[1] * ca.sumsqr(dy3[2, :]) / N

        # sums over the cycle: mean outputs, then (log-sum-exp peak) sum of exp(+-beta u - c),
        # shifted by c (solver parameter, beta max|u| at the start) so that no term overflows
        sums = [outs / N]
        lse_c = th[ts["lse_shift"]]
        if st.peak in LSE_PEAKS:
            beta = st.lse_sharpness
            terms = ca.exp(_capped(beta * Uo - lse_c))
            if st.peak == "logsumexp":
                terms += ca.exp(_capped(-beta * Uo - lse_c))
            sums.append(terms)
        m_k = ca.vertcat(*sums)
        Msym = ca.SX.sym("M", m_k.numel())
        n_out = len(m.output_exprs)
        mean_outputs = {name: Msym[i] for i, name in enumerate(m.output_exprs)}

        f_G = ca.sum1(th[ts["pull_weight"]] * (p / th[ts["pull_target"]] - 1) ** 2)
        f_G += ca.sum1(th[ts["pull_zero_weight"]] * p**2)
        if n_out:
            o_scale, o_weight = th[ts["output_scale"]], th[ts["output_weight"]]
            for name in st.weighted:  # weights come divided by their scale
                j = list(m.output_exprs).index(name)
                f_G += o_weight[j] * Msym[j]
        if st.peak == "epigraph":
            f_G += w["peak"] * ca.sum1(s * u_ref if st.objective == "raw" else s)
        else:
            f_G += w["peak"] * ca.sum1(ca.log(Msym[n_out:]) + lse_c) / st.lse_sharpness

        knot_rows: list = []
        glob_rows: list = []
        knot_bounds: list = []
        glob_bounds: list = []

        def add(target, bounds, expr, lb, ub, name):
            expr = ca.vec(expr)
            target.append(expr)
            bounds.extend([(lb, ub, name)] * expr.numel())

        if pas:
            scale = np.array([self._passive_scale(i) for i in pas])
            # zero passive force, or within +-eps (``underactuation_tol``, the rows' unit)
            eps = st.underactuation_tol
            for r, i in enumerate(pas):
                add(
                    knot_rows,
                    knot_bounds,
                    E[i] / scale[r],
                    -eps / scale[r],
                    eps / scale[r],
                    UNDERACTUATION,
                )
        if st.peak == "epigraph":
            add(knot_rows, knot_bounds, s - Un, 0.0, np.inf, PEAK_FORCE)
            add(knot_rows, knot_bounds, s + Un, 0.0, np.inf, PEAK_FORCE)
            # actuator force limit (data ``max_force_mN``; the default 1e12 is no limit), as
            # s u_ref / max_force - 1 <= 0 so that the row stays O(1) for any limit (written as
            # s - max_force / u_ref <= 0 the default limit gives a row of -1e10, and IPOPT needs
            # three times the iterations)
            add(
                glob_rows,
                glob_bounds,
                s * u_ref / data["max_force_mN"] - 1.0,
                -np.inf,
                0.0,
                MAX_FORCE,
            )
        if self.perturbed:
            add(
                knot_rows,
                knot_bounds,
                dy3[2, :] - dy3[1, :],
                -st.dy_step_max,
                st.dy_step_max,
                DY_STEP,
            )
        Y = ca.reshape(th[ts["template"]], m.n, N).T
        ctx = ConstraintContext(
            model=m,
            P=P,
            C=dict(zip(m.runtime_constant_names, ca.vertsplit(c), strict=True)),
            data=data,
            qa={i: q[i] for i in act},
            qa_max_template={i: ca.mmax(ca.fabs(Y[:, i])) for i in act},
            mean_outputs=mean_outputs,
            displacement_mode=st.displacement,
            options=self.options,
            perturbed=frozenset(self.perturbed),
        )
        local = ca.vertcat(ca.vec(z), ca.vec(Y3), ca.vec(V3))
        lin_exprs, self.linear_names, lin_lb, lin_ub = [], [], [], []
        for con in self.constraints:
            expr, lb, ub = con.build(ctx)
            expr = ca.vec(ca.SX(expr))
            per_knot = ca.depends_on(expr, local)
            if per_knot and ca.depends_on(expr, Msym):
                raise ConfigError(
                    f"constraint {con.name!r} mixes per-knot quantities and cycle means",
                    fix="write it as per-knot rows or as a function of the cycle means",
                )
            if per_knot:
                add(knot_rows, knot_bounds, expr, lb, ub, con.name)
                continue
            add(glob_rows, glob_bounds, expr, lb, ub, con.name)
            if con.linear:
                lin_exprs.append(expr)
                self.linear_names += [con.name] * expr.numel()
                lin_lb += [lb] * expr.numel()
                lin_ub += [ub] * expr.numel()
        out_names = list(m.output_exprs)
        for name, kind in st.outputs:  # output bounds: rows divided by the output's scale
            j = out_names.index(name)
            row = output_row_name(name, kind)
            if kind == "mean":
                add(glob_rows, glob_bounds, Msym[j] / o_scale[j], -np.inf, np.inf, row)
            else:  # peak and signed value rows: the output at the knot over its knot scale
                add(knot_rows, knot_bounds, outs[j] / o_scale[n_out + j], -np.inf, np.inf, row)
        # ratio bounds without division: (num - min den) / scale >= 0, (max den - num) / scale
        # >= 0 (the ratio's bounds while mean(den) > 0); a side without a bound has -inf
        r_th = th[ts["ratios"]]
        for r, (name, num, den) in enumerate(st.ratios):
            a, b = Msym[out_names.index(num)], Msym[out_names.index(den)]
            lo_r, hi_r, sc_r, w_r = (r_th[4 * r + i] for i in range(4))
            lo_row, hi_row = ratio_row_name(name, "min"), ratio_row_name(name, "max")
            add(glob_rows, glob_bounds, (a - lo_r * b) / sc_r, -np.inf, np.inf, lo_row)
            add(glob_rows, glob_bounds, (hi_r * b - a) / sc_r, -np.inf, np.inf, hi_row)
            if name in st.ratio_weighted:
                f_G += w_r * a / b
        #: output row group name -> (output name, kind)
        self.output_rows = {output_row_name(n, k): (n, k) for n, k in st.outputs}
        #: ratio row name -> (ratio name, "min" or "max")
        self.ratio_rows = {
            ratio_row_name(r[0], side): (r[0], side) for r in st.ratios for side in ("min", "max")
        }
        bounds = knot_bounds * N + glob_bounds
        self.g_names = [b[2] for b in bounds]
        names = np.array(self.g_names, dtype=object)
        #: row indices of each named group of constraints, in order of first appearance
        self.g_rows = {n: np.flatnonzero(names == n) for n in dict.fromkeys(self.g_names)}
        #: rows of the passive dynamics (empty for a fully actuated model)
        self.underactuation_rows = self.g_rows.get(UNDERACTUATION, np.zeros(0, dtype=np.int64))
        self.lbg = np.array([b[0] for b in bounds], dtype=float)
        self.ubg = np.array([b[1] for b in bounds], dtype=float)
        self.linear_lb = np.array(lin_lb, dtype=float)
        self.linear_ub = np.array(lin_ub, dtype=float)

        xk = ca.vertcat(pz, s, ca.vec(z))
        tk = ca.vertcat(ca.vec(Y3), ca.vec(V3), flags)
        g_k = ca.vertcat(*knot_rows) if knot_rows else ca.SX.zeros(0, 1)
        g_G = ca.vertcat(*glob_rows) if glob_rows else ca.SX.zeros(0, 1)
        xg = ca.vertcat(pz, s)
        shared = ca.Function("shared", [xg, th], [ca.vertcat(*[L[f"f_{g}"](p, c) for g in groups])])
        # the last four outputs (coordinates, force, velocity, outputs) are for results only
        knot = ca.Function("knot", [xk, tk, th, phi], [f_k, g_k, m_k, q, U, V, outs])
        glob = ca.Function("glob", [xg, Msym, th], [f_G, g_G])
        G_lin = ca.vertcat(*lin_exprs) if lin_exprs else ca.SX.zeros(0, 1)
        linear = ca.Function("linear", [pz, th], [G_lin, ca.jacobian(G_lin, pz)])
        return knot, glob, shared, linear

    def _state_kinematics(self, Y1, V3, dy3, flags):
        """Position, velocity and acceleration [per knot] at knot k of the state perturbation.

        The authors' discretisation: the state (q, dq/dt) at N + 1 knots, not periodic, its
        positions and velocities perturbed independently; the velocity perturbation is in
        [unit/ms] at the initial time scale delta_0 (a velocity per knot is ``template velocity
        + delta_0 Delta_v``); the acceleration at knot k is the central difference of the
        velocities at k-1 and k+1, and at knot 0 (no predecessor) half the forward difference,
        as in their code. The template's velocities are solver parameters
        (:attr:`templatedesign.cycle.template.Template.velocities`, by default its positions'
        periodic central differences).

        Parameters
        ----------
        Y1 : casadi.SX
            Template position at knot k (1 x n).
        V3 : casadi.SX
            Template velocities at knots k-1, k, k+1 (3 x n) [unit per knot].
        dy3 : casadi.SX
            State perturbation at knots k-1, k, k+1 (3 x 2n: positions, then velocities).
        flags : casadi.SX
            (1 at the first knot else 0, 1 at the last knot else 0).
        """
        n = self.model.n
        d0 = self.model.parameter(self.model.time_scale).initial
        v_prev, v_k, v_next = (V3[r, :].T + d0 * dy3[r, n:].T for r in range(3))
        v_prev = (1 - flags[0]) * v_prev + flags[0] * v_k  # knot 0: its predecessor is itself
        q = Y1[0, :].T + dy3[1, :n].T
        return q, v_k, (v_next - v_prev) / 2

    def _passive_scale(self, i: int) -> float:
        """Nominal generalised force of a passive row, so the equality rows are O(1)."""
        m = self.model
        a = m.actuated_indices[0]
        tr = m.actuator_of(a).transmission
        t1 = m.parameter(tr.tau1).initial if isinstance(tr.tau1, str) else float(tr.tau1)
        return float(m.actuator_of(a).force_scale / max(abs(t1), 1e-9)) * 0.1
