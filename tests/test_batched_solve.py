"""Batched solves: the batched interior point and reduced space against the unbatched ones.

The batched path makes per design the decisions and (in the same order) the arithmetic of the
unbatched one, so its results are compared with a tolerance of 1e-9 relative (x and f), the
statuses and iteration counts exactly.
"""

from __future__ import annotations

import copy
import warnings
from dataclasses import replace

import numpy as np
import pytest

from templatedesign.solvers.ipm import SOLVED, UNDEFINED_START, IPMOptions, interior_point
from templatedesign.solvers.ipm_batch import interior_point_batch

TOL = 1e-9


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(1.0, np.abs(a).max()))


# ---------------------------------------------------------------------- synthetic problems
class _QP:
    """f = x'Qx/2 + q'x with linear rows A x (convex)."""

    def __init__(self, rng, n=5, m=7):
        M = rng.standard_normal((n, n))
        self.Q = M @ M.T + 0.1 * np.eye(n)
        self.q = rng.standard_normal(n)
        self.A = rng.standard_normal((m, n))

    def point(self, x):
        self.x = np.array(x, float)
        return True

    def values(self):
        x = self.x
        return 0.5 * x @ self.Q @ x + self.q @ x, self.Q @ x + self.q, self.A @ x, self.A.copy()

    def hessian(self, lam):
        return self.Q.copy()


class _Rosenbrock:
    """A nonconvex objective inside a disc, with a linear row; undefined far out."""

    def __init__(self, rng):
        self.a = 1 + 0.3 * rng.standard_normal()
        self.b = 100 * (1 + 0.2 * rng.random())
        self.r = 1.2 + rng.random()
        self.limit = 50.0

    def point(self, x):
        self.x = np.array(x, float)
        return bool(np.all(np.abs(x) < self.limit))

    def values(self):
        x0, x1 = self.x
        a, b = self.a, self.b
        f = (a - x0) ** 2 + b * (x1 - x0**2) ** 2
        g = np.array([-2 * (a - x0) - 4 * b * x0 * (x1 - x0**2), 2 * b * (x1 - x0**2)])
        c = np.array([x0**2 + x1**2, x0 - x1])
        return f, g, c, np.array([[2 * x0, 2 * x1], [1.0, -1.0]])

    def hessian(self, lam):
        x0, x1 = self.x
        b = self.b
        H = np.array(
            [[2 - 4 * b * (x1 - x0**2) + 8 * b * x0**2, -4 * b * x0], [-4 * b * x0, 2 * b]]
        )
        return H + 2 * lam[0] * np.eye(2)


class _Stacked:
    """A batch of DenseNLPs as a BatchNLP (each evaluated on its own)."""

    def __init__(self, problems):
        self.p = problems
        self.store = [None] * len(problems)

    def point(self, X, active):
        ok = np.zeros(len(self.p), bool)
        for i in np.flatnonzero(active):
            ok[i] = self.p[i].point(X[i])
            if ok[i]:
                self.store[i] = self.p[i].values()
        return ok

    def values(self):
        s = [v if v is not None else self.store[0] for v in self.store]
        return tuple(np.array([v[j] for v in s]) for j in range(4))

    def hessian(self, lam, active):
        n = self.store[0][1].size
        H = np.zeros((len(self.p), n, n))
        for i in np.flatnonzero(active):
            H[i] = self.p[i].hessian(lam[i])
        return H


def _compare(problems, x0, lbx, ubx, lbc, ubc, options=None, batch_nlp=None, **kw):
    single = []
    for i, p in enumerate(problems):
        w = {k: v[i] for k, v in kw.items()}
        single.append(
            interior_point(copy.deepcopy(p), x0[i], lbx[i], ubx[i], lbc[i], ubc[i], options, **w)
        )
    stacked = (batch_nlp or _Stacked)(copy.deepcopy(problems))
    batch = interior_point_batch(stacked, x0, lbx, ubx, lbc, ubc, options, **kw)
    assert len(batch) == len(single)
    for a, b in zip(single, batch, strict=True):
        assert b.status == a.status
        assert b.iterations == a.iterations and b.evaluations == a.evaluations
        if a.status != UNDEFINED_START:
            assert _rel(a.x, b.x) <= TOL
            assert abs(a.f - b.f) <= TOL * max(1.0, abs(a.f))
            assert _rel(a.lam_c, b.lam_c) <= 1e-7
    return single, batch


def _qp_batch(B=6, n=5, m=7, seed=1):
    rng = np.random.default_rng(seed)
    problems = [_QP(rng, n, m) for _ in range(B)]
    x0 = rng.standard_normal((B, n))
    lbx, ubx = np.full((B, n), -1.0), np.full((B, n), 1.0)
    lbx[:, 0] = ubx[:, 0] = 0.3  # a fixed variable
    ubx[:, 1] = np.inf  # a one-sided bound
    lbc, ubc = np.full((B, m), -np.inf), np.full((B, m), 0.5)
    lbc[:, 0] = -0.5  # a two-sided row
    lbc[:, 1] = ubc[:, 1] = 0.1 * rng.standard_normal(B)  # an equality row
    return problems, x0, lbx, ubx, lbc, ubc


@pytest.mark.parametrize("oracle", ["loqo", "probing"])
def test_batched_ipm_convex_qps_equal_unbatched(oracle):
    single, _ = _compare(*_qp_batch(), IPMOptions(mu_oracle=oracle))
    assert all(r.status == SOLVED for r in single)


def test_batched_ipm_monotone_and_warm_start_equal_unbatched():
    problems, x0, lbx, ubx, lbc, ubc = _qp_batch(seed=3)
    _compare(problems, x0, lbx, ubx, lbc, ubc, IPMOptions(mu_strategy="monotone"))
    cold = [interior_point(copy.deepcopy(p), x0[i], lbx[i], ubx[i], lbc[i], ubc[i])
            for i, p in enumerate(problems)]  # fmt: skip
    lam_c0 = np.array([r.lam_c for r in cold])
    lam_x0 = np.array([r.lam_x for r in cold])
    warm = IPMOptions(mu_init=1e-4, bound_push=1e-5)
    _compare(problems, x0 + 0.01, lbx, ubx, lbc, ubc, warm, lam_c0=lam_c0, lam_x0=lam_x0)


def test_batched_ipm_nonconvex_equal_unbatched():
    rng = np.random.default_rng(7)
    B = 8
    problems = [_Rosenbrock(rng) for _ in range(B)]
    x0 = rng.standard_normal((B, 2))
    lbx, ubx = np.full((B, 2), -2.0), np.full((B, 2), 2.0)
    lbc = np.full((B, 2), -np.inf)
    ubc = np.array([[p.r, 0.5] for p in problems])
    single, _ = _compare(problems, x0, lbx, ubx, lbc, ubc)
    assert len({r.iterations for r in single}) > 1  # the designs stop at different iterations
    _compare(problems, x0, lbx, ubx, lbc, ubc, IPMOptions(mu_oracle="probing"))
    problems[2].limit = 0.0  # undefined at its start: that design alone fails
    single, batch = _compare(problems, x0, lbx, ubx, lbc, ubc)
    assert batch[2].status == UNDEFINED_START
    assert sum(r.status == UNDEFINED_START for r in batch) == 1


class _LazyRosenbrock(_Rosenbrock):
    """``_Rosenbrock`` with lazy derivatives, undefined where ``x0 > cut`` (f and c are not)."""

    lazy_derivatives = True
    cut = np.inf

    def trial_values(self):
        f, _g, c, _jc = _Rosenbrock.values(self)
        return f, c

    def derivatives(self):
        self.asked = getattr(self, "asked", 0) + 1
        return bool(self.x[0] <= self.cut)


class _LazyStacked(_Stacked):
    """A batch of lazy DenseNLPs as a lazy BatchNLP."""

    lazy_derivatives = True

    def trial_values(self):
        f, _g, c, _jc = self.values()
        return f, c

    def derivatives(self, active):
        return np.array([bool(a) and p.derivatives() for p, a in zip(self.p, active)])


def test_lazy_derivatives_change_nothing_but_where_they_are_asked():
    """An NLP with lazy derivatives: the same iterates as the eager one; derivatives asked at
    the start and at accepted points only; where they are undefined the step is cut, as at an
    undefined point, batched as unbatched."""
    rng = np.random.default_rng(11)
    B = 6
    eager = [_Rosenbrock(rng) for _ in range(B)]
    lazy = [_LazyRosenbrock.__new__(_LazyRosenbrock) for _ in range(B)]
    for a, b in zip(eager, lazy, strict=True):
        b.__dict__.update(a.__dict__)
    x0 = rng.standard_normal((B, 2))
    lbx, ubx = np.full((B, 2), -2.0), np.full((B, 2), 2.0)
    lbc = np.full((B, 2), -np.inf)
    ubc = np.array([[p.r, 0.5] for p in eager])
    for i in range(B):
        r_e = interior_point(copy.deepcopy(eager[i]), x0[i], lbx[i], ubx[i], lbc[i], ubc[i])
        p = copy.deepcopy(lazy[i])
        r_l = interior_point(p, x0[i], lbx[i], ubx[i], lbc[i], ubc[i])
        assert (r_l.status, r_l.iterations, r_l.evaluations) == (
            r_e.status, r_e.iterations, r_e.evaluations
        )  # fmt: skip
        assert np.array_equal(r_l.x, r_e.x)
        assert p.asked <= r_l.iterations + 1 < r_l.evaluations  # not at rejected trials
    for p in lazy:
        p.cut = 0.9  # the optimum (a, a^2) of most designs lies beyond: their steps are cut
    single, batch = _compare(lazy, x0, lbx, ubx, lbc, ubc, batch_nlp=_LazyStacked)
    assert all(r.x[0] <= 0.9 + 1e-12 for r in single)
    assert any(r.x[0] > 0.9 for r in _compare(eager, x0, lbx, ubx, lbc, ubc)[0])


def test_batched_ipm_refuses_mixed_patterns():
    problems, x0, lbx, ubx, lbc, ubc = _qp_batch()
    ubc[2, 3] = np.inf
    with pytest.raises(ValueError, match="finite upper row bounds"):
        interior_point_batch(_Stacked(problems), x0, lbx, ubx, lbc, ubc)
    problems, x0, lbx, ubx, lbc, ubc = _qp_batch()
    ubx[1, 0] = 0.4  # free in one design, fixed in the others
    with pytest.raises(ValueError, match="free variables"):
        interior_point_batch(_Stacked(problems), x0, lbx, ubx, lbc, ubc)


class _Quadratic:
    """min |x - a|^2 with linear rows ``J x``."""

    def __init__(self, J, a):
        self.J, self.a = np.asarray(J, float), np.asarray(a, float)

    def point(self, x):
        self.x = np.array(x, float)
        return True

    def values(self):
        d = self.x - self.a
        return float(d @ d), 2 * d, self.J @ self.x, self.J.copy()

    def hessian(self, lam):
        return 2 * np.eye(self.a.size)


@pytest.mark.parametrize(
    "strategy, oracle", [("adaptive", "loqo"), ("adaptive", "probing"), ("monotone", "loqo")]
)
def test_batched_ipm_hs071_equals_unbatched(strategy, oracle):
    from test_reduced import _HS071

    B = 5
    lbx = np.ones((B, 4)) * np.linspace(1.0, 1.2, B)[:, None]
    ubx = 5 * np.ones((B, 4))
    lbc = np.array([[25.0 + i, 40.0 - 0.5 * i] for i in range(B)])
    ubc = np.array([[np.inf, 40.0 - 0.5 * i] for i in range(B)])
    x0 = np.tile([1.0, 5.0, 5.0, 1.0], (B, 1))
    single, _ = _compare([_HS071() for _ in range(B)], x0, lbx, ubx, lbc, ubc,
                         IPMOptions(mu_strategy=strategy, mu_oracle=oracle))  # fmt: skip
    assert single[0].f == pytest.approx(17.0140173, rel=1e-7)


def test_batched_ipm_failing_design_leaves_the_others_alone():
    """An infeasible design (x0 + x1 >= 2 and <= 1) ends with a failed line search in the batch,
    as alone; the feasible ones of the batch converge as alone."""
    J = [[1.0, 1.0], [1.0, 1.0]]
    B = 4
    problems = [_Quadratic(J, [1.0 + i, -0.5 * i]) for i in range(B)]
    lbc = np.array([[0.5, -np.inf], [0.2, -np.inf], [2.0, -np.inf], [-1.0, -np.inf]])
    ubc = np.array([[np.inf, 1.0]] * B)
    inf = np.full((B, 2), np.inf)
    single, batch = _compare(problems, np.zeros((B, 2)), -inf, inf, lbc, ubc)
    assert [r.success for r in batch] == [True, True, False, True]
    assert batch[2].status == single[2].status != SOLVED


def test_batched_ipm_pinned_pairs_in_one_batch():
    """Two opposite rows pinning x1 = x0 / 2 in some designs (one equality) and leaving a gap in
    the others (two inequalities): solved as two groups, each design as alone."""
    J = [[-0.5, 1.0], [0.5, -1.0]]
    B = 5
    problems = [_Quadratic(J, [2.0, 2.0 + 0.1 * i]) for i in range(B)]
    lbc = np.zeros((B, 2))
    lbc[1::2, 1] = -0.3  # a gap: x0 / 2 - 0.3 <= x1 <= ... >= x0 / 2
    inf = np.full((B, 2), np.inf)
    x0 = np.tile([3.0, 0.0], (B, 1))
    single, _ = _compare(problems, x0, -inf, inf, lbc, inf)
    np.testing.assert_allclose(single[0].x, [2.4, 1.2], atol=1e-7)


# ---------------------------------------------------------------------- the SDAB reduced path
@pytest.fixture(scope="module")
def fig4c():
    """The quick Fig. 4C designs (lift x k_phi x tau2 ratio, 18 SDAB designs) prepared."""
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.reproduce.fig4c import _cases, grid
    from templatedesign.sweep import expand_cases

    base = {"preset": "sdab", "solver": {"backend": "reduced"}}
    cases = expand_cases(base, grid=grid(True), cases=_cases(True), source="test")
    problems, cache, built = {}, {}, []
    for c in cases:
        b = build(validate(c.raw), cache=cache)
        built.append((b, b.problem(problems)))
    problem = built[0][1]
    preps = [problem.prepare(b.spec) for b, _ in built]
    assert len(problems) == 1 and len({id(p.nlp) for p in preps}) == 1
    return problem, [b.spec for b, _ in built], preps


@pytest.fixture(scope="module")
def unbatched(fig4c):
    from templatedesign.solvers.reduced import ReducedBackend, solve_reduced

    _, _, preps = fig4c
    be = ReducedBackend()
    return [
        solve_reduced(p.nlp, p.x0, p.theta, p.lbx, p.ubx, p.lbg, p.ubg, space=be.space(p.nlp))
        for p in preps
    ]


def _same_runs(a, b):
    assert b.status == a.status and b.success == a.success
    assert b.iterations == a.iterations
    assert _rel(a.x, b.x) <= TOL
    assert abs(a.objective - b.objective) <= TOL * abs(a.objective)
    assert b.details["newton_iterations"] == a.details["newton_iterations"]


def test_batched_reduced_equals_unbatched_per_design(fig4c, unbatched):
    from templatedesign.solvers.reduced_batch import ReducedSpaceBatch, solve_reduced_batch

    _, _, preps = fig4c
    space = ReducedSpaceBatch(preps[0].nlp)
    runs = solve_reduced_batch(preps[:16], [p.x0 for p in preps[:16]], space=space)
    assert all(r.success and r.details["batched"] and r.backend == "reduced" for r in runs)
    for a, b in zip(unbatched[:16], runs, strict=True):
        _same_runs(a, b)
        assert _rel(a.lam_g, b.lam_g) <= 1e-7
    # in chunks of 5 (the last smaller) and shuffled: the same per design
    order = np.random.default_rng(0).permutation(len(preps))
    shuffled = solve_reduced_batch(
        [preps[i] for i in order], [preps[i].x0 for i in order], space=space, batch_size=5
    )
    for j, i in enumerate(order):
        _same_runs(unbatched[i], shuffled[j])


def test_batched_reduced_bad_design_falls_back_alone(fig4c, unbatched):
    from templatedesign.solvers.reduced import ReducedBackend, solve_reduced
    from templatedesign.solvers.reduced_batch import solve_reduced_batch

    _, _, preps = fig4c
    chosen = list(preps[:6])
    theta = chosen[3].theta.copy()
    theta[:] = np.nan  # no motion can be computed for this design
    x0 = [p.x0 for p in chosen]
    chosen[3] = replace(chosen[3], theta=theta)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = solve_reduced_batch(chosen, x0, fallback=ReducedBackend())
        alone = ReducedBackend().solve(chosen[3], x0[3])
        q = chosen[3]
        reduced_alone = solve_reduced(q.nlp, x0[3], q.theta, q.lbx, q.ubx, q.lbg, q.ubg)
    for i in (0, 1, 2, 4, 5):
        _same_runs(unbatched[i], runs[i])
        assert runs[i].details["batched"]
    bad = runs[3]
    assert not bad.success and not bad.details["batched"]
    assert not reduced_alone.success
    assert bad.details["batched_status"] == reduced_alone.status  # what it ended with in the batch
    assert bad.backend == alone.backend == "ipopt"
    assert bad.fallback == alone.fallback and bad.fallback  # the reduced solve's status
    assert bad.status == alone.status


def test_solve_batch_equals_solve(fig4c):
    from templatedesign.design.solve import DesignProblem

    problem, specs, _ = fig4c
    reduced = DesignProblem(problem.model, replace(problem.structure, backend="reduced"))
    chosen = [specs[i] for i in (0, 5, 9, 17)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        batch = problem.solve_batch(chosen, verify=False, evaluate_initial=False)
        one = [reduced.solve(s, verify=False, evaluate_initial=False) for s in chosen]
    for a, b in zip(one, batch, strict=True):
        assert b.status == a.status and b.success == a.success
        assert b.solver["backend"] == "reduced" and b.solver["batched"] is True
        assert b.solver["batch_size"] == len(chosen)
        assert abs(b.solver["objective"] - a.solver["objective"]) <= TOL * abs(
            a.solver["objective"]
        )
        for k, v in a.params.items():
            assert abs(b.params[k] - v) <= TOL * max(1.0, abs(v))
        assert b.active_constraints == a.active_constraints
        assert b.metrics.keys() == a.metrics.keys()
        assert [w.code for w in b.warnings] == [w.code for w in a.warnings]
    with pytest.raises(Exception, match="starts"):
        problem.solve_batch(chosen, starts=2)


def test_solve_batch_verifies(fig4c):
    problem, specs, _ = fig4c
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = problem.solve_batch(specs[:2], verify=True)
        one = problem.solve(specs[0], verify=True, evaluate_initial=False)
    assert all(r.verification is not None for r in res)
    assert res[0].verification.ok == one.verification.ok
    assert res[0].verification.relative_errors == pytest.approx(
        one.verification.relative_errors, rel=1e-4, abs=1e-6
    )


def test_solve_batch_on_ipopt_solves_one_by_one(fig4c):
    """A problem on IPOPT (``solver.backend = "ipopt"``) is solved design by design by IPOPT."""
    from templatedesign.design.solve import DesignProblem

    problem, specs, _ = fig4c
    ipopt = DesignProblem(problem.model, replace(problem.structure, backend="ipopt"))
    chosen = [specs[i] for i in (0, 9)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        batch = ipopt.solve_batch(chosen, verify=False, evaluate_initial=False)
        one = [ipopt.solve(s, verify=False, evaluate_initial=False) for s in chosen]
    for a, b in zip(one, batch, strict=True):
        assert b.solver["backend"] == a.solver["backend"] == "ipopt"
        assert b.solver["objective"] == a.solver["objective"]
        assert b.params == a.params


def test_solve_batch_on_auto_is_batched_and_equals_solve(fig4c):
    """Under ``solver.backend = "auto"`` (the default) a single-point SDAB batch runs batched on
    the reduced path, with the results of ``solve`` design by design."""
    from templatedesign.design.solve import DesignProblem

    problem, specs, _ = fig4c
    auto = DesignProblem(problem.model, replace(problem.structure, backend="auto"))
    chosen = [specs[i] for i in (1, 4, 11)]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        batch = auto.solve_batch(chosen, verify=False, evaluate_initial=False)
        one = [auto.solve(s, verify=False, evaluate_initial=False) for s in chosen]
    for a, b in zip(one, batch, strict=True):
        assert b.solver["batched"] is True and b.solver["backend"] == a.solver["backend"]
        assert b.solver["backend_choice"] == a.solver["backend_choice"] == "reduced"
        assert abs(b.solver["objective"] - a.solver["objective"]) <= TOL * abs(
            a.solver["objective"]
        )
        for k, v in a.params.items():
            assert abs(b.params[k] - v) <= TOL * max(1.0, abs(v))
