"""The reduced-space solve path: banded solves, the interior-point method, exact reduced
derivatives (against finite differences) and optima (against IPOPT on the full NLP)."""

from __future__ import annotations

import importlib.util
import json
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from helpers import cyclic_pattern
from hypothesis import given, settings
from hypothesis import strategies as st

from templatedesign.design.results import DesignSpec
from templatedesign.design.settings import Structure
from templatedesign.design.solve import DesignProblem
from templatedesign.errors import ConfigError
from templatedesign.solvers.banded import CyclicBanded
from templatedesign.solvers.ipm import IPMOptions, interior_point

ROOT = Path(__file__).resolve().parents[1]


# ------------------------------------------------------------------ cyclic banded solves
@pytest.mark.parametrize("N, n", [(80, 1), (7, 2), (30, 3), (3, 1)])
def test_cyclic_banded_solves_equal_dense(N, n):
    rng = np.random.default_rng(N + n)
    rows, cols = cyclic_pattern(N, n)
    vals = rng.normal(size=rows.size)
    vals[rows == cols] += 3.0 * n
    A = np.zeros((N * n, N * n))
    np.add.at(A, (rows, cols), vals)
    fac = CyclicBanded(rows, cols, N, n).factor(vals)
    b = rng.normal(size=(N * n, 4))
    np.testing.assert_allclose(fac.solve(b), np.linalg.solve(A, b), atol=1e-12)
    np.testing.assert_allclose(fac.solve(b, "T"), np.linalg.solve(A.T, b), atol=1e-12)
    np.testing.assert_allclose(fac.solve(b[:, 1]), np.linalg.solve(A, b[:, 1]), atol=1e-12)


def test_cyclic_banded_refuses_far_couplings():
    rows, cols = cyclic_pattern(10, 1)
    with pytest.raises(ValueError, match="neighbours"):
        CyclicBanded(np.r_[rows, 0], np.r_[cols, 5], 10, 1)


# ------------------------------------------------------------------ interior-point method
class _HS071:
    """Hock-Schittkowski problem 71: known optimum f = 17.0140173 at (1, 4.743, 3.8211, 1.3794)."""

    def point(self, x):
        self.x = np.asarray(x, float)
        return True

    def values(self):
        x = self.x
        f = x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2]
        g = np.array(
            [
                x[0] * x[3] + x[3] * (x[0] + x[1] + x[2]),
                x[0] * x[3],
                x[0] * x[3] + 1,
                x[0] * (x[0] + x[1] + x[2]),
            ]
        )
        c = np.array([np.prod(x), np.sum(x**2)])
        jc = np.vstack([np.prod(x) / x, 2 * x])
        return f, g, c, jc

    def hessian(self, lam):
        x = self.x
        H = np.zeros((4, 4))
        H[0, 0] = 2 * x[3]
        H[0, 1] = H[1, 0] = x[3]
        H[0, 2] = H[2, 0] = x[3]
        H[0, 3] = H[3, 0] = 2 * x[0] + x[1] + x[2]
        H[1, 3] = H[3, 1] = x[0]
        H[2, 3] = H[3, 2] = x[0]
        P = np.zeros((4, 4))  # Hessian of the product
        for i in range(4):
            for j in range(4):
                if i != j:
                    P[i, j] = np.prod([x[k] for k in range(4) if k not in (i, j)])
        return H + lam[0] * P + lam[1] * 2 * np.eye(4)


@pytest.mark.parametrize(
    "strategy, oracle", [("adaptive", "loqo"), ("adaptive", "probing"), ("monotone", "loqo")]
)
def test_interior_point_solves_hs071(strategy, oracle):
    res = interior_point(
        _HS071(),
        np.array([1.0, 5.0, 5.0, 1.0]),
        np.ones(4),
        5 * np.ones(4),
        np.array([25.0, 40.0]),
        np.array([np.inf, 40.0]),
        IPMOptions(mu_strategy=strategy, mu_oracle=oracle),
    )
    assert res.success, res.status
    assert res.f == pytest.approx(17.0140173, rel=1e-7)
    np.testing.assert_allclose(res.x, [1.0, 4.7429994, 3.8211503, 1.3794082], rtol=1e-6)
    # stationarity with CasADi-signed multipliers: grad f + J' lam_c + lam_x = 0
    p = _HS071()
    p.point(res.x)
    _f, g, _c, jc = p.values()
    np.testing.assert_allclose(g + jc.T @ res.lam_c + res.lam_x, 0, atol=1e-6)
    assert res.lam_c[0] < 0 and res.lam_x[0] < 0  # product and x0 at their lower bounds


def test_interior_point_options_refuse_unknown_rules():
    with pytest.raises(ValueError, match="mu_oracle = 'quality'"):
        IPMOptions(mu_oracle="quality")
    with pytest.raises(ValueError, match="mu_strategy = 'fast'"):
        IPMOptions(mu_strategy="fast")


def test_probing_barrier_takes_fewer_iterations_to_the_same_sdab_optimum(
    sdab_problem, sdab_template
):
    """Mehrotra's probing against LOQO's rule on the SDAB preset's reduced problem: the same
    optimum (to the tolerance) in fewer iterations."""
    from dataclasses import replace

    from templatedesign.design.results import DesignSpec
    from templatedesign.solvers.reduced import OPTIONS, solve_reduced

    prep = sdab_problem.prepare(DesignSpec(template=sdab_template))
    runs = {
        oracle: solve_reduced(
            prep.nlp, prep.x0, prep.theta, prep.lbx, prep.ubx, prep.lbg, prep.ubg,
            options=replace(OPTIONS, mu_oracle=oracle),
        )
        for oracle in ("loqo", "probing")
    }  # fmt: skip
    assert all(r.success for r in runs.values())
    assert runs["probing"].objective == pytest.approx(runs["loqo"].objective, rel=1e-8)
    assert runs["probing"].iterations < runs["loqo"].iterations


@pytest.mark.parametrize("preset", ["sdab", "fishtail"])
def test_knotwise_passive_rows_equal_the_whole_cycle_ones(preset):
    """The passive rows and their Jacobian derived for one knot and mapped over the knots are
    those derived from the whole cycle's expressions: same sparsity, values to rounding."""
    from templatedesign.config.files import build, load_config
    from templatedesign.config.schema import validate
    from templatedesign.solvers.reduced import _passive_knotwise, _passive_whole, passive_layout

    examples = Path(__file__).parents[1] / "examples"
    raw = {"preset": "sdab"} if preset == "sdab" else load_config(examples / "fishtail.toml")
    b = build(validate(raw))
    prep = b.problem({}).prepare(b.spec)
    nlp = prep.nlp
    ua = passive_layout(nlp)[0]
    knot, whole = _passive_knotwise(nlp, ua), _passive_whole(nlp, ua)
    assert knot is not None
    assert knot.sparsity_out(1) == whole.sparsity_out(1)
    rng = np.random.default_rng(4)
    for _ in range(3):
        x = prep.x0 + 0.05 * rng.standard_normal(prep.x0.size)
        for a, w in zip(knot(x, prep.theta), whole(x, prep.theta), strict=True):
            a, w = np.asarray(ca.DM(a).nonzeros()), np.asarray(ca.DM(w).nonzeros())
            np.testing.assert_allclose(a, w, rtol=1e-12, atol=1e-12 * np.abs(w).max())


def test_interior_point_fixed_variable_and_bound_multiplier():
    class Quad:  # min (x0 - 3)^2 + (x1 - 1)^2 with x0 <= 2 and x1 fixed at 0.5
        def point(self, x):
            self.x = x
            return True

        def values(self):
            x = self.x
            return (
                float((x[0] - 3) ** 2 + (x[1] - 1) ** 2),
                2 * (x - [3, 1]),
                np.zeros(0),
                np.zeros((0, 2)),
            )

        def hessian(self, lam):
            return 2 * np.eye(2)

    res = interior_point(
        Quad(), np.zeros(2), np.array([-5, 0.5]), np.array([2, 0.5]), np.zeros(0), np.zeros(0)
    )
    assert res.success
    np.testing.assert_allclose(res.x, [2.0, 0.5], atol=1e-7)
    np.testing.assert_allclose(res.lam_x, [2.0, 1.0], atol=1e-6)  # -grad f at the optimum


# ------------------------------------------------------------------ reduced derivatives
@pytest.fixture
def reduced_sdab(sdab_problem, sdab_template):  # a space of its own: the test moves it
    from templatedesign.solvers.reduced import ReducedSpace

    start = sdab_problem.default_start(DesignSpec(template=sdab_template))
    nlp = start["nlp"]
    space = ReducedSpace(nlp)
    space.start(start["x0"], start["theta"])
    return space, start


def test_reduced_derivatives_equal_finite_differences(reduced_sdab):
    space, start = reduced_sdab
    space.newton_tol = 1e-12  # finite differences of step h see the Newton residual / h
    r0 = start["x0"][space.i_r] * (1 + 0.02 * np.sin(np.arange(space.n_r) + 1.0))
    assert space.point(r0)
    f0, grad, c0, jc = space.values()
    rng = np.random.default_rng(3)
    lam = rng.normal(size=space.n_c) * 0.1
    H = space.hessian(lam)
    h = 1e-5
    fd_grad, fd_jac, fd_lag = [], [], []
    for i in range(space.n_r):
        e = np.zeros(space.n_r)
        e[i] = h
        out = []
        for sgn in (1, -1):
            assert space.point(r0 + sgn * e)
            f, g, c, j = space.values()
            out.append((f, c, g + j.T @ lam))
        fd_grad.append((out[0][0] - out[1][0]) / (2 * h))
        fd_jac.append((out[0][1] - out[1][1]) / (2 * h))
        fd_lag.append((out[0][2] - out[1][2]) / (2 * h))
    space.newton_tol = 1e-10
    space.point(r0)
    np.testing.assert_allclose(grad, fd_grad, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(jc, np.array(fd_jac).T, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(H, np.array(fd_lag).T, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(H, H.T, atol=1e-10)
    # the perturbation really solves the underactuation rows
    res, _ = space._ua(space.x, space.theta)
    assert np.abs(res).max() <= space.newton_tol


# ------------------------------------------------------------------ optima against IPOPT
def _pair(model, structure):
    return DesignProblem(model, replace(structure, backend="ipopt")), DesignProblem(
        model, replace(structure, backend="reduced")
    )


@pytest.fixture(scope="module")
def ipopt_sdab_result(sdab, sdab_template):
    """The SDAB's optimum by IPOPT on the full NLP (the default backend "auto" runs the reduced
    path on it: the reference of these tests is IPOPT's)."""
    return DesignProblem(sdab, Structure(backend="ipopt")).solve(DesignSpec(template=sdab_template))


def _same_optimum(model, a, b):
    assert a.success and b.success, (a.message, b.message)
    assert a.solver["backend"] == "ipopt" and b.solver["backend"] == "reduced"
    assert abs(b.solver["objective"] / a.solver["objective"] - 1) <= 1e-6
    for k, v in a.params.items():  # a bound with a small multiplier is met to ~1e-5 of the scale
        scale = model.parameter(k).scale
        assert b.params[k] == pytest.approx(v, rel=1e-4, abs=1e-4 * scale), k
    # the same active set, up to parameter bounds met within the tolerance above
    differ = set(a.active_constraints) ^ set(b.active_constraints)
    assert all(n.startswith("bound:") for n in differ), differ


def test_reduced_sdab_equals_ipopt(sdab, sdab_problem, sdab_template, ipopt_sdab_result):
    reduced = DesignProblem(sdab, replace(sdab_problem.structure, backend="reduced"))
    spec = DesignSpec(template=sdab_template)
    b = reduced.solve(spec)
    _same_optimum(sdab, ipopt_sdab_result, b)
    assert b.verification.ok
    # warm start from a neighbouring design reaches the same optimum as the cold start
    near = replace(spec, data={"min_lift_mg": 0.97 * b.metrics["mean_lift_mg"]})
    reduced.solve(near, verify=False)
    w = reduced.solve(spec, verify=False, warm=True)
    assert w.solver["backend"] == "reduced"
    assert w.solver["objective"] == pytest.approx(b.solver["objective"], rel=1e-7)
    assert w.solver["iterations"] < b.solver["iterations"]
    # the monotone barrier strategy reaches the same optimum
    from templatedesign.solvers.reduced import solve_reduced

    start = reduced.default_start(spec)
    mono = solve_reduced(
        start["nlp"],
        start["x0"],
        start["theta"],
        start["lbx"],
        start["ubx"],
        start["lbg"],
        start["ubg"],
        options=IPMOptions(mu_strategy="monotone"),
    )
    assert mono.success and mono.backend == "reduced"
    assert mono.objective == pytest.approx(b.solver["objective"], rel=1e-7)


def test_pinned_row_pair_becomes_one_equality():
    """A prescribed ratio written as two opposite one-sided rows (as tau2_min/max_ratio are):
    min (x0 - 2)^2 + (x1 - 2)^2 with x1 - 0.5 x0 >= 0 and 0.5 x0 - x1 >= 0, i.e. x1 = x0 / 2;
    the optimum on that line is x0 = 2.4, x1 = 1.2."""

    class Pinned:
        def point(self, x):
            self.x = x
            return True

        def values(self):
            x = self.x
            f = float((x[0] - 2) ** 2 + (x[1] - 2) ** 2)
            c = np.array([x[1] - 0.5 * x[0], 0.5 * x[0] - x[1]])
            return f, 2 * (x - [2, 2]), c, np.array([[-0.5, 1.0], [0.5, -1.0]])

        def hessian(self, lam):
            return 2 * np.eye(2)

    inf = np.full(2, np.inf)
    res = interior_point(Pinned(), np.array([3.0, 0.0]), -inf, inf, np.zeros(2), inf)
    assert res.success, res.status
    np.testing.assert_allclose(res.x, [2.4, 1.2], atol=1e-7)
    # the active side carries the multiplier: the optimum pulls x1 up, against x1 <= x0 / 2
    assert res.lam_c[0] == 0.0 and res.lam_c[1] < 0
    p = Pinned()
    p.point(res.x)
    _f, g, _c, jc = p.values()
    np.testing.assert_allclose(g + jc.T @ res.lam_c, 0, atol=1e-6)


def test_reduced_bigbee_equals_ipopt():
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    built = build(validate({"preset": "bigbee"}))
    a_p, b_p = _pair(built.model, built.structure)
    _same_optimum(
        built.model, a_p.solve(built.spec, verify=False), b_p.solve(built.spec, verify=False)
    )


def test_reduced_two_link_arm_equals_ipopt():
    """A second underactuated model (not a wing): the passive elbow solved per design."""
    spec_ = importlib.util.spec_from_file_location("arm2link", ROOT / "examples" / "arm2link.py")
    arm = importlib.util.module_from_spec(spec_)
    spec_.loader.exec_module(arm)
    model = arm.arm_model()
    tpl = arm.swing_template()
    a_p, b_p = _pair(model, Structure(knots=tpl.knots))
    a = arm.design(model, tpl, problem=a_p, verify=False)
    b = arm.design(model, tpl, problem=b_p, verify=False)
    _same_optimum(model, a, b)


def test_reduced_failure_falls_back_to_ipopt(
    sdab, sdab_problem, sdab_template, ipopt_sdab_result, monkeypatch
):
    import templatedesign.solvers.reduced as reduced_mod

    real = reduced_mod.interior_point

    def two_iterations(*args, **kw):
        args = list(args)
        args[6] = IPMOptions(max_iter=2)
        return real(*args, **kw)

    monkeypatch.setattr(reduced_mod, "interior_point", two_iterations)
    problem = DesignProblem(sdab, replace(sdab_problem.structure, backend="reduced"))
    r = problem.solve(DesignSpec(template=sdab_template), verify=False)
    assert r.success
    assert r.solver["backend"] == "ipopt"
    assert r.solver["fallback"] == "IPM_Iteration_Limit"
    assert r.solver["backend_requested"] == "reduced"
    assert r.solver["objective"] == pytest.approx(ipopt_sdab_result.solver["objective"], rel=1e-9)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    "kw, match",
    [
        ({"backend": "reduced", "perturb": "all"}, "solver.perturb = 'passive'"),
        ({"backend": "reduced", "hessian": "limited-memory"}, "exact second derivatives"),
        ({"backend": "fatrop"}, "backend = 'fatrop' is not one of"),
    ],
)
def test_structure_refuses_unsupported_backends(kw, match):
    with pytest.raises(ConfigError, match=match):
        Structure(**kw)


def test_reduced_needs_passive_rows():
    from templatedesign.models import resonator
    from templatedesign.solvers.reduced import ReducedSpace

    problem = DesignProblem(resonator(), Structure(knots=40))
    with pytest.raises(ConfigError, match="passive coordinates"):
        ReducedSpace(problem.nlp)


def test_cli_backend(capsys, tmp_path):
    from templatedesign.cli import main

    code = main(["optimize", "--preset", "sdab", "--backend", "reduced", "--json", "--no-plots"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["solver"]["backend"] == "reduced" and doc["verification"]["ok"]
    code = main(["optimize", "--preset", "sdab", "--backend", "reduced", "--formulation", "paper"])
    err = capsys.readouterr().err
    assert code == 2 and "solver.hessian" in err and "Traceback" not in err
    cfg = tmp_path / "mp.toml"
    cfg.write_text(
        'preset = "sdab"\n[solver]\nbackend = "reduced"\n'
        '[[operating_points]]\nname = "hover"\n[[operating_points]]\nname = "climb"\n'
        '"constraints.min_lift_mg" = 200.0\n'
    )
    code = main(["optimize", "--config", str(cfg)])
    err = capsys.readouterr().err
    assert code == 2 and "solver.backend" in err and "mp.toml" in err


# ------------------------------------------------------------------ honest statuses
class _Quadratic:
    """min x'x (or ``f``) with rows ``c(x) = J x``: a DenseNLP for the interior point."""

    def __init__(self, J, f=None, grad=None):
        self.J = np.asarray(J, float)
        self.f = f or (lambda x: float(x @ x))
        self.grad = grad or (lambda x: 2 * x)
        self.hess = np.zeros((2, 2)) if f else 2 * np.eye(2)

    def point(self, x):
        self.x = np.array(x, float)
        return True

    def values(self):
        return self.f(self.x), self.grad(self.x), self.J @ self.x, self.J

    def hessian(self, lam):
        return self.hess


_INF2 = np.full(2, np.inf)


def _ipm_status(problem, lbc, ubc):
    from templatedesign.solvers import ipm

    res = interior_point(problem, np.zeros(2), -_INF2, _INF2, np.asarray(lbc), np.asarray(ubc))
    assert res.status in ipm.STATUSES
    return res


def test_interior_point_reports_an_infeasible_problem_as_a_failed_line_search():
    from templatedesign.design.results import SolveStatus
    from templatedesign.solvers import ipm

    # x0 + x1 >= 2 and x0 + x1 <= 1: no point satisfies both, and the method has no
    # restoration phase: it says that no step was acceptable, not that a restoration failed
    res = _ipm_status(_Quadratic([[1, 1], [1, 1]]), [2.0, -np.inf], [np.inf, 1.0])
    assert not res.success
    assert res.status == ipm.LINE_SEARCH_FAILED
    outcome = SolveStatus.from_status(res.status)
    assert outcome is SolveStatus.REDUCED_LINE_SEARCH and not outcome.ok
    assert "restoration" in outcome.fix and "ipopt" in outcome.fix


def test_interior_point_degenerate_rows():
    from templatedesign.design.results import SolveStatus
    from templatedesign.solvers import ipm

    twice = _Quadratic([[1, 1], [1, 1]])
    # the same equality row twice (no unique multipliers): still the optimum (0.5, 0.5), with
    # multipliers that make the Lagrangian stationary
    res = _ipm_status(twice, [1.0, 1.0], [1.0, 1.0])
    assert res.success, res.status
    np.testing.assert_allclose(res.x, [0.5, 0.5], atol=1e-7)
    np.testing.assert_allclose(2 * res.x + twice.J.T @ res.lam_c, 0, atol=1e-6)
    # contradictory equality rows x0 + x1 = 1 and = 2
    res = _ipm_status(twice, [1.0, 2.0], [1.0, 2.0])
    assert not res.success and res.status == ipm.LINE_SEARCH_FAILED
    # unbounded below (min -x0, no bounds): the iteration limit, with its own advice
    down = _Quadratic(
        np.zeros((0, 2)), f=lambda x: float(-x[0]), grad=lambda x: np.array([-1.0, 0])
    )
    res = _ipm_status(down, np.zeros(0), np.zeros(0))
    assert not res.success and res.status == ipm.ITERATION_LIMIT
    outcome = SolveStatus.from_status(res.status)
    assert outcome is SolveStatus.REDUCED_ITERATION_LIMIT
    assert "max_iter" not in outcome.fix.split("(")[0]  # not IPOPT's option as the remedy


def test_reduced_sdab_infeasible_and_singular_statuses(sdab, sdab_template, monkeypatch):
    """A lift no SDAB design reaches, and a singular passive Jacobian: the reduced path's own
    statuses (never IPOPT's restoration), mapped to their own advice; the backend then solves
    the start with IPOPT and names why."""
    from templatedesign.design.results import SolveStatus
    from templatedesign.solvers import reduced as reduced_mod
    from templatedesign.solvers.banded import SingularBandError

    problem = DesignProblem(sdab, Structure(backend="reduced"))
    prep = problem.prepare(DesignSpec(template=sdab_template, data={"min_lift_mg": 3000.0}))
    run = reduced_mod.solve_reduced(
        prep.nlp, prep.x0, prep.theta, prep.lbx, prep.ubx, prep.lbg, prep.ubg
    )
    assert not run.success
    assert run.status in reduced_mod.STATUSES and run.status != "Restoration_Failed"
    assert SolveStatus.from_status(run.status).name.startswith("REDUCED_")

    def singular(self, values, b=None):
        raise SingularBandError("singular (test)")

    monkeypatch.setattr(reduced_mod.CyclicBanded, "factor", singular)
    monkeypatch.setattr(reduced_mod.CyclicBanded, "factor_solve", singular)
    prep = problem.prepare(DesignSpec(template=sdab_template))
    run = reduced_mod.solve_reduced(
        prep.nlp, prep.x0, prep.theta, prep.lbx, prep.ubx, prep.lbg, prep.ubg
    )
    assert run.status == reduced_mod.PASSIVE_SINGULAR and run.iterations == 0
    assert SolveStatus.from_status(run.status) is SolveStatus.REDUCED_PASSIVE_SINGULAR
    fallback = problem.backend.solve(prep, prep.x0)
    assert fallback.success
    assert fallback.backend == "ipopt" and fallback.fallback == run.status


# ------------------------------------------------------------------ band matrices
def _dense(rows, cols, vals, size):
    A = np.zeros((size, size))
    np.add.at(A, (rows, cols), vals)
    return A


def test_a_singular_cyclic_band_matrix_is_refused():
    from templatedesign.solvers.banded import SingularBandError

    for N, n in [(10, 1), (8, 2), (3, 1)]:
        rows, cols = cyclic_pattern(N, n)
        same = rows // N == cols // N  # the periodic second difference of each coordinate
        vals = np.where(rows == cols, 2.0, np.where(same, -1.0, 0.0))  # constants: its null space
        assert np.linalg.matrix_rank(_dense(rows, cols, vals, N * n)) < N * n
        with pytest.raises(SingularBandError, match="singular"):
            CyclicBanded(rows, cols, N, n).factor(vals)
    rows, cols = cyclic_pattern(6, 1)
    with pytest.raises(SingularBandError, match="non-finite"):
        CyclicBanded(rows, cols, 6, 1).factor(np.full(rows.size, np.nan))


@st.composite
def _band_problems(draw):
    N = draw(st.integers(3, 12))
    n = draw(st.integers(1, 3))
    rows, cols = cyclic_pattern(N, n)
    keep = np.array(draw(st.lists(st.booleans(), min_size=rows.size, max_size=rows.size)))
    keep |= rows == cols  # the diagonal always
    rows, cols = rows[keep], cols[keep]
    vals = np.array(draw(st.lists(st.floats(-1, 1), min_size=rows.size, max_size=rows.size)))
    shift = draw(st.floats(0.0, 2.0))  # diagonally dominant for shift > 0
    vals = vals + np.where(rows == cols, 3.0 * n + shift, 0.0)
    seed = draw(st.integers(0, 2**16))
    zero_row = draw(st.integers(0, N * n - 1))
    return N, n, rows, cols, vals, seed, zero_row


@settings(max_examples=60, deadline=None)
@given(_band_problems())
def test_random_band_patterns_solve_as_a_dense_solve(problem):
    from templatedesign.solvers.banded import SingularBandError

    N, n, rows, cols, vals, seed, zero_row = problem
    A = _dense(rows, cols, vals, N * n)
    b = np.random.default_rng(seed).normal(size=(N * n, 2))
    fac = CyclicBanded(rows, cols, N, n).factor(vals)
    scale = np.abs(np.linalg.solve(A, b)).max()
    np.testing.assert_allclose(fac.solve(b), np.linalg.solve(A, b), atol=1e-10 * scale)
    np.testing.assert_allclose(fac.solve(b, "T"), np.linalg.solve(A.T, b), atol=1e-10 * scale)
    # the same pattern with one row of zeros is singular: refused, not solved
    singular = np.where(rows == zero_row, 0.0, vals)
    with pytest.raises(SingularBandError):
        CyclicBanded(rows, cols, N, n).factor(singular)
