"""Linear feasibility check of the design polytope before the NLP solver runs.

The constraints that are linear in the design (transmission nonlinearity, linearised
displacement, the model's linear declared constraints such as the wing's density and aspect
ratio) and the parameter bounds form a polytope.
An LP (HiGHS through SciPy) finds a point in it; when there is none, a deletion filter finds an
irreducible set of conflicting constraints, which the error names.
"""

from __future__ import annotations

import numpy as np

__all__ = ["check_linear_feasibility", "conflicting_constraints"]


class _Rows:
    def __init__(self, nlp, th, lo, hi):
        G0, A = nlp.linear_rows(np.zeros(nlp.n_x), th)
        self.g0 = np.array(G0).ravel()
        self.A = np.array(A)
        self.lb, self.ub = nlp.linear_lb, nlp.linear_ub
        self.names = list(nlp.linear_names)
        self.param_names = list(nlp.model.param_names)
        self.xlo = lo / nlp.p_scale
        self.xhi = hi / nlp.p_scale

    def feasible(self, drop: set[str]) -> bool:
        from scipy.optimize import linprog  # only after a failed solve: keep imports light

        rows_ub, rhs = [], []
        for i, name in enumerate(self.names):
            if name in drop:
                continue
            if np.isfinite(self.ub[i]):
                rows_ub.append(self.A[i])
                rhs.append(self.ub[i] - self.g0[i])
            if np.isfinite(self.lb[i]):
                rows_ub.append(-self.A[i])
                rhs.append(self.g0[i] - self.lb[i])
        bounds = []
        for j, name in enumerate(self.param_names):
            if f"bounds.{name}" in drop:
                bounds.append((None, None))
            else:
                bounds.append((self.xlo[j], self.xhi[j]))
        res = linprog(
            np.zeros(len(self.param_names)),
            A_ub=np.array(rows_ub) if rows_ub else None,
            b_ub=np.array(rhs) if rhs else None,
            bounds=bounds,
            method="highs",
        )
        return res.status != 2  # 2: infeasible


def conflicting_constraints(nlp, th, lo, hi) -> list[str] | None:
    """Names of an irreducible conflicting subset, or None when the polytope is non-empty."""
    rows = _Rows(nlp, th, lo, hi)
    if rows.feasible(set()):
        return None
    groups = list(dict.fromkeys(rows.names)) + [f"bounds.{n}" for n in rows.param_names]
    dropped: set[str] = set()
    for g in groups:
        if not rows.feasible(dropped | {g}):
            dropped.add(g)  # still infeasible without g: g is not needed for the conflict
    return [g for g in groups if g not in dropped]


def check_linear_feasibility(nlp, th, lo, hi) -> None:
    """Raise :class:`UserInputError` naming the conflicting constraints if P is empty."""
    from ..errors import InfeasibleDesignError

    conflict = conflicting_constraints(nlp, th, lo, hi)
    if conflict is None:
        return
    raise InfeasibleDesignError(
        "the design constraints admit no design: these conflict with each other: "
        + ", ".join(conflict),
        where="constraints",
        fix="relax one of them (the limits under [constraints], the bounds or the "
        "frequency range, raise constraints.tau2_max_ratio)",
    )
