"""The design NLP (paper eq. 21), compiled once and re-solved many times.

Decision variables (scaled, so IPOPT sees O(1) numbers): the design p / p_scale, the perturbation
Delta of the perturbed coordinates at every knot (divided by ``dy_scale``), and one peak-force
slack per actuator. With Q = Y + Delta, Q' = D1 Q and Q'' = D2 Q (periodic central differences, so
perturbed velocities and accelerations follow from perturbed positions)::

    u_k          = [H(Q_k, Q'_k, Q''_k) f(p)]_actuated          actuator force [mN]
    0            = [H(Q_k, Q'_k, Q''_k) f(p)]_passive           underactuation (eq. 18, right)
    -s <= u_k <= s                                              peak force (epigraph form)
    |Delta_{k+1} - Delta_k| <= dy_step_max                      no spiky perturbations
    named constraints (displacement, nonlinearity, wing density, aspect ratio, min lift)

Objective: w_power mean ramp(P_k)/P_ref + w_force mean |u_k|/u_ref + w_rms mean (u_k/u_ref)^2
+ w_peak s/u_ref + w_dy sum Delta^2 / N + sum_i w_i (p_i / target_i - 1)^2, with smooth ramp and
absolute value. The peak term can use log-sum-exp instead (the paper's choice).

Everything a sweep varies (template, constraint data, weights, pull targets, runtime constants
such as k_phi, bounds) is a solver parameter or a bound, so one compiled solver serves a sweep.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from .constraints import DATA_DEFAULTS, ConstraintContext, constraint_set
from .errors import ConfigError
from .lumped import lumped_form
from .model import Model

__all__ = ["Structure", "Weights", "DesignNLP", "WEIGHT_NAMES"]

WEIGHT_NAMES = ("power", "force", "rms", "peak", "dy")


@dataclass(frozen=True)
class Weights:
    """Objective weights (dimensionless; each term is normalised by a nominal value).

    Parameters
    ----------
    power : float
        Mean positive mechanical power / P_ref.
    force : float
        Mean |actuator force| / u_ref.
    rms : float
        Mean squared actuator force / u_ref^2.
    peak : float
        Peak actuator force / u_ref.
    dy : float
        Sum of squared perturbations [rad^2] / N.
    pulls : mapping
        Parameter name -> (target [unit], weight): adds weight (p / target - 1)^2.
    """

    power: float = 1.0
    force: float = 0.0
    rms: float = 0.0
    peak: float = 1.0
    dy: float = 10.0
    pulls: Mapping[str, tuple[float, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class Structure:
    """Choices that change the NLP's structure (a new structure means a new compiled solver).

    Parameters
    ----------
    knots : int
        Template knots N.
    hessian : {"exact", "limited-memory"}
        Exact second derivatives or IPOPT's L-BFGS approximation.
    peak : {"epigraph", "logsumexp"}
        Peak-force formulation.
    displacement : {"linearized", "series"}
        Actuator displacement constraint: paper eq. (25), or per knot with the series inverse.
    perturb : {"passive", "all"}
        Coordinates perturbed by Delta.
    lift : {"exact", "linear", "off"}
        Minimum-lift constraint form (flapping wing): ``"exact"`` bounds the predicted mean lift
        (smooth, nonlinear); ``"linear"`` is the paper's A_w >= alpha delta (approximate).
    dy_step_max : float
        Bound on |Delta_{k+1} - Delta_k| [unit per knot].
    dy_max : float
        Bound on |Delta_k| [unit].
    lse_sharpness : float
        beta of the log-sum-exp peak, in units of 1/u_ref.
    ipopt : tuple of (str, value)
        Extra IPOPT options.
    """

    knots: int = 80
    hessian: str = "exact"
    peak: str = "epigraph"
    displacement: str = "linearized"
    perturb: str = "passive"
    lift: str = "exact"
    dy_step_max: float = 0.05
    dy_max: float = 1.5
    lse_sharpness: float = 20.0
    ipopt: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        choices = {
            "hessian": ("exact", "limited-memory"),
            "peak": ("epigraph", "logsumexp"),
            "displacement": ("linearized", "series"),
            "perturb": ("passive", "all"),
            "lift": ("linear", "exact", "off"),
        }
        for key, allowed in choices.items():
            if getattr(self, key) not in allowed:
                raise ConfigError(
                    f"{key} = {getattr(self, key)!r} is not one of {list(allowed)}",
                    where=f"solver.{key}",
                )
        if self.knots < 8:
            raise ConfigError(f"knots = {self.knots}: need at least 8", where="template.knots")


def _circulant(n: int, offsets: Mapping[int, float]) -> np.ndarray:
    D = np.zeros((n, n))
    for off, val in offsets.items():
        D += val * np.roll(np.eye(n), off, axis=1)
    return D


class DesignNLP:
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
    (:data:`WEIGHT_NAMES`), ``pull_target``, ``pull_weight`` (per design parameter) and ``data``
    (constraint data, :attr:`data_names`).
    """

    def __init__(self, model: Model, structure: Structure = Structure()) -> None:
        if model.time_scale is None:
            raise ConfigError(
                f"model {model.name!r} has no time-scale parameter",
                fix="declare one with builder.time_scale('delta')",
            )
        self.model = model
        self.structure = structure
        self.lumped = lumped_form(model)
        self.constraints = constraint_set(model, lift_mode=structure.lift)
        self.data_names = tuple(DATA_DEFAULTS) + ("min_lift_alpha",)
        self._build()

    # ------------------------------------------------------------------ layout
    def _layout(self) -> None:
        m, N = self.model, self.structure.knots
        sizes = [
            ("template", N * m.n),
            ("constants", len(m.runtime_constant_names)),
            ("weights", len(WEIGHT_NAMES)),
            ("pull_target", len(m.param_names)),
            ("pull_weight", len(m.param_names)),
            ("data", len(self.data_names)),
        ]
        self.theta_slices: dict[str, slice] = {}
        start = 0
        for name, size in sizes:
            self.theta_slices[name] = slice(start, start + size)
            start += size
        self.n_theta = start
        self.perturbed = (
            tuple(range(m.n)) if self.structure.perturb == "all" else tuple(m.passive_indices)
        )
        self.n_p = len(m.param_names)
        self.n_dy = N * len(self.perturbed)
        self.n_s = len(m.actuated_indices) if self.structure.peak == "epigraph" else 0
        self.n_x = self.n_p + self.n_dy + self.n_s
        self.p_scale = np.array([p.scale for p in m.parameters])
        self.dy_scale = 0.1

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        self._layout()
        m, st, N = self.model, self.structure, self.structure.knots
        L = self.lumped
        x = ca.SX.sym("x", self.n_x)
        th = ca.SX.sym("theta", self.n_theta)
        ts = self.theta_slices
        p = x[: self.n_p] * self.p_scale
        dy = ca.reshape(x[self.n_p : self.n_p + self.n_dy], N, len(self.perturbed)) * self.dy_scale
        s = x[self.n_p + self.n_dy :]
        Y = ca.reshape(th[ts["template"]], m.n, N).T  # row-major (N, n)
        c = th[ts["constants"]]
        w = dict(zip(WEIGHT_NAMES, ca.vertsplit(th[ts["weights"]]), strict=True))
        data = dict(zip(self.data_names, ca.vertsplit(th[ts["data"]]), strict=True))
        P = {name: p[i] for i, name in enumerate(m.param_names)}
        delta = P[m.time_scale]

        cols = []
        for j in range(m.n):
            col = Y[:, j]
            if j in self.perturbed:
                col = col + dy[:, self.perturbed.index(j)]
            cols.append(col)
        Q = ca.horzcat(*cols)
        D1 = _circulant(N, {1: 0.5, -1: -0.5})  # (Q_{k+1} - Q_{k-1}) / 2
        D2 = _circulant(N, {-1: 1.0, 0: -2.0, 1: 1.0})
        D1, D2 = ca.DM(D1), ca.DM(D2)
        Qp, Qpp = ca.mtimes(D1, Q), ca.mtimes(D2, Q)

        def lumped_rows(group: str):
            f = L[f"f_{group}"](p, c)
            sq, sqp, sqpp = ca.SX.sym("q", m.n), ca.SX.sym("qp", m.n), ca.SX.sym("qpp", m.n)
            sf = ca.SX.sym("f", f.numel())
            row = ca.Function(
                "row", [sq, sqp, sqpp, sf], [ca.mtimes(L[f"H_{group}"](sq, sqp, sqpp), sf)]
            )
            return row.map(N)(Q.T, Qp.T, Qpp.T, f)  # (rows, N)

        E = lumped_rows("effort")
        act, pas = list(m.actuated_indices), list(m.passive_indices)
        U = ca.vertcat(*[E[i, :] for i in act])  # (na, N) actuator force [mN]
        V = lumped_rows("velocity") / delta  # (na, N) actuator velocity [mm/ms]
        outs = lumped_rows("outputs") if m.output_exprs else ca.SX.zeros(0, N)
        mean_outputs = {name: ca.sum2(outs[i, :]) / N for i, name in enumerate(m.output_exprs)}

        u_ref = np.array([m.actuator_of(i).force_scale for i in act])[:, None]
        x_ref = np.array([m.actuator_of(i).max_displacement for i in act])
        x_ref = np.where(np.isfinite(x_ref), x_ref, 1.0)[:, None]
        d0 = m.parameter(m.time_scale).initial
        P_ref = float(np.sum(u_ref * x_ref) * 2 * np.pi / (N * d0))
        self.u_ref, self.P_ref = u_ref.ravel(), P_ref
        eps_u, eps_p = 1e-3, 1e-3 * P_ref
        Un = U / u_ref
        power = U * V
        ramp = (power + ca.sqrt(power**2 + eps_p**2)) / 2
        absu = ca.sqrt(Un**2 + eps_u**2)
        J = w["power"] * ca.sum1(ca.sum2(ramp)) / N / P_ref
        J += w["force"] * ca.sum1(ca.sum2(absu)) / N
        J += w["rms"] * ca.sum1(ca.sum2(Un**2)) / N
        if st.peak == "epigraph":
            J += w["peak"] * ca.sum1(s)
        else:
            beta = st.lse_sharpness
            big = ca.horzcat(Un, -Un)
            lse = ca.log(ca.sum2(ca.exp(beta * big))) / beta
            J += w["peak"] * ca.sum1(lse)
        J += w["dy"] * ca.sumsqr(dy) / N
        tgt = th[ts["pull_target"]]
        pw = th[ts["pull_weight"]]
        J += ca.sum1(pw * (p / tgt - 1) ** 2)

        g, lbg, ubg, names = [], [], [], []

        def add(expr, lb, ub, name):
            expr = ca.vec(expr)
            g.append(expr)
            lbg.extend([lb] * expr.numel())
            ubg.extend([ub] * expr.numel())
            names.extend([name] * expr.numel())

        if pas:
            add(
                ca.vertcat(*[E[i, :] for i in pas])
                / np.array([self._passive_scale(i) for i in pas])[:, None],
                0.0,
                0.0,
                "underactuation",
            )
        if st.peak == "epigraph":
            add(s - Un, 0.0, np.inf, "peak_force")
            add(s + Un, 0.0, np.inf, "peak_force")
            # actuator force limit (data ``max_force_mN``; the default 1e12 is no limit), as
            # s u_ref / max_force - 1 <= 0 so that the row stays O(1) for any limit (written as
            # s - max_force / u_ref <= 0 the default limit gives a row of -1e10, and IPOPT needs
            # three times the iterations)
            add(s * ca.DM(u_ref) / data["max_force_mN"] - 1.0, -np.inf, 0.0, "max_force")
        if self.perturbed:
            step = ca.mtimes(ca.DM(_circulant(N, {0: -1.0, 1: 1.0})), dy)
            add(step, -st.dy_step_max, st.dy_step_max, "dy_step")
        qa = {i: Q[:, i] for i in act}
        qa_max = {i: ca.mmax(ca.fabs(Y[:, i])) for i in act}
        ctx = ConstraintContext(
            model=m,
            P=P,
            data=data,
            qa=qa,
            qa_max_template=qa_max,
            mean_outputs=mean_outputs,
            displacement_mode=st.displacement,
            lift_mode=st.lift,
        )
        lin_exprs, lin_lb, lin_ub, lin_names = [], [], [], []
        for con in self.constraints:
            expr, lb, ub = con.build(ctx)
            add(expr, lb, ub, con.name)
            series = con.name == "actuator_displacement" and st.displacement == "series"
            if con.linear and not series:
                lin_exprs.append(ca.vec(expr))
                n_rows = lin_exprs[-1].numel()
                lin_lb += [lb] * n_rows
                lin_ub += [ub] * n_rows
                lin_names += [con.name] * n_rows
        G_lin = ca.vertcat(*lin_exprs) if lin_exprs else ca.SX.zeros(0, 1)
        self.linear_rows = ca.Function(
            "linear_rows", [x, th], [G_lin, ca.jacobian(G_lin, x[: self.n_p])]
        )
        self.linear_names = lin_names
        self.linear_lb = np.array(lin_lb, dtype=float)
        self.linear_ub = np.array(lin_ub, dtype=float)
        G = ca.vertcat(*g)
        self.g_names = names
        self.lbg = np.array(lbg, dtype=float)
        self.ubg = np.array(ubg, dtype=float)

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
        self.nlp_sx, self.solver_options = nlp, opts
        self.solver = ca.nlpsol("design", "ipopt", nlp, opts)
        # evaluation of everything a result needs, at a solution
        self.evaluate = ca.Function(
            "evaluate",
            [x, th],
            [p, Q, U, V, outs, J, G],
            ["x", "theta"],
            ["p", "Q", "U", "V", "outputs", "J", "g"],
        )

    def _passive_scale(self, i: int) -> float:
        """Nominal generalised force of a passive row, so the equality rows are O(1)."""
        m = self.model
        a = m.actuated_indices[0]
        tr = m.actuator_of(a).transmission
        t1 = m.parameter(tr.tau1).initial if isinstance(tr.tau1, str) else float(tr.tau1)
        return float(m.actuator_of(a).force_scale / max(abs(t1), 1e-9)) * 0.1

    # ------------------------------------------------------------------ numeric helpers
    def theta(
        self,
        template_q: np.ndarray,
        *,
        constants: Sequence[float],
        weights: Weights,
        data: Mapping[str, float],
    ) -> np.ndarray:
        """Assemble the solver parameter vector."""
        m = self.model
        th = np.zeros(self.n_theta)
        ts = self.theta_slices
        if template_q.shape != (self.structure.knots, m.n):
            raise ConfigError(
                f"template has shape {template_q.shape}, the problem expects "
                f"({self.structure.knots}, {m.n})"
            )
        th[ts["template"]] = np.asarray(template_q, float).ravel()
        th[ts["constants"]] = np.asarray(constants, float)
        th[ts["weights"]] = [float(getattr(weights, k)) for k in WEIGHT_NAMES]
        tgt = np.array([p.initial if p.initial != 0 else p.scale for p in m.parameters])
        pw = np.zeros(len(m.param_names))
        for name, (target, weight) in weights.pulls.items():
            if name not in m.param_names:
                raise ConfigError(f"pull on unknown parameter {name!r}", where="weights.pull")
            j = m.param_names.index(name)
            if target == 0:
                raise ConfigError(f"pull target of {name!r} is 0", fix="give a nonzero target")
            tgt[j], pw[j] = float(target), float(weight)
        th[ts["pull_target"]] = tgt
        th[ts["pull_weight"]] = pw
        th[ts["data"]] = [float(data.get(k, DATA_DEFAULTS.get(k, 0.0))) for k in self.data_names]
        return th

    def x_from(self, params: np.ndarray, dy: np.ndarray | None = None, s: np.ndarray | None = None):
        """Pack a physical design (and optional perturbation, slack) into a decision vector."""
        x = np.zeros(self.n_x)
        x[: self.n_p] = np.asarray(params, float) / self.p_scale
        if dy is not None:
            x[self.n_p : self.n_p + self.n_dy] = (
                np.asarray(dy, float).ravel(order="F") / self.dy_scale
            )
        if s is not None and self.n_s:
            x[self.n_p + self.n_dy :] = s
        return x

    def bounds(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Decision-vector bounds from physical parameter bounds."""
        st = self.structure
        lbx = np.full(self.n_x, -np.inf)
        ubx = np.full(self.n_x, np.inf)
        lbx[: self.n_p] = lower / self.p_scale
        ubx[: self.n_p] = upper / self.p_scale
        lbx[self.n_p : self.n_p + self.n_dy] = -st.dy_max / self.dy_scale
        ubx[self.n_p : self.n_p + self.n_dy] = st.dy_max / self.dy_scale
        lbx[self.n_p + self.n_dy :] = 0.0
        return lbx, ubx
