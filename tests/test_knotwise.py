"""The per-knot derivatives of the design NLP against CasADi's derivation of the whole graph."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from templatedesign.design.problem import DesignNLP
from templatedesign.design.settings import Structure
from templatedesign.models import flapping_wing


def _reference(nlp: DesignNLP) -> dict[str, ca.Function]:
    """Gradient, Jacobian and upper Hessian derived by CasADi from the whole SX expression."""
    x, th = nlp.nlp_sx["x"], nlp.nlp_sx["p"]
    f, g = nlp.nlp_sx["f"], nlp.nlp_sx["g"]
    sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", g.numel())
    H = ca.triu(ca.hessian(sigma * f + ca.dot(lam, g), x)[0])
    return {
        "grad_f": ca.Function("ref_grad", [x, th], [f, ca.gradient(f, x)]),
        "jac_g": ca.Function("ref_jac", [x, th], [g, ca.jacobian(g, x)]),
        "hess_lag": ca.Function("ref_hess", [x, th, sigma, lam], [H]),
    }


def _point(nlp: DesignNLP, seed: int):
    """A random point near the reference design, random multipliers, the default parameters."""
    rng = np.random.default_rng(seed)
    m = nlp.model
    x = nlp.x_from(np.array([p.initial for p in m.parameters]))
    x[: nlp.n_p] *= rng.uniform(0.8, 1.2, nlp.n_p)
    x[nlp.n_p : nlp.n_p + nlp.n_dy] = rng.normal(0, 0.5, nlp.n_dy)
    x[nlp.n_p + nlp.n_dy :] = rng.uniform(0.5, 1.5, nlp.n_s)
    N = nlp.structure.knots
    t = np.arange(N) / N * 2 * np.pi
    Y = np.column_stack([0.6 * np.cos(t), 0.8 * np.cos(t + 1.2)])
    from templatedesign.design.settings import Weights

    th = nlp.theta(
        Y,
        constants=[m.constant_values()[k] for k in m.runtime_constant_names],
        weights=Weights(
            rms=0.3, force=0.2, pulls={"mw": (0.6, 0.5)}, outputs={"lift": -0.4, "drag": 0.3}
        ),
        output_scale=[1.7, 0.9],
        data={
            "min_lift_mg": 150.0,
            "min_lift_alpha": 500.0,
            "max_force_mN": 200.0,
            "density_max": 0.05,  # finite limits: the defaults (inf) make rows of inf
            "ar_max": 8.0,
        },
    )
    return x, th, rng.normal(size=len(nlp.g_names)), float(rng.uniform(0.5, 2))


def _compare(ours: dict, ref: dict, args: dict) -> None:
    for key, fn in ref.items():
        want = [np.array(ca.densify(v)) for v in fn.call(args[key])]
        got = [np.array(ca.densify(v)) for v in ours[key].call(args[key])]
        for w, g in zip(want, got, strict=True):
            scale = max(np.abs(w).max(), 1.0)
            assert np.abs(g - w).max() <= 1e-9 * scale, key
        # the structure covers every nonzero of the reference (IPOPT relies on it)
        sp_ref = fn.sparsity_out(fn.n_out() - 1)
        sp_ours = ours[key].sparsity_out(ours[key].n_out() - 1)
        assert sp_ref.is_subset(sp_ours) or (
            set(zip(*sp_ref.get_triplet())) <= set(zip(*sp_ours.get_triplet()))
        ), key


STRUCTURES = {
    "default": Structure(knots=24),
    # log-sum-exp peak: the objective is a nonlinear function of sums over the knots
    "logsumexp": Structure(knots=24, peak="logsumexp"),
    # per-knot named constraint (series displacement), both coordinates perturbed, linear lift
    "series_all": Structure(
        knots=24, displacement="series", perturb="all", options=(("lift", "linear"),)
    ),
    # the authors' formulation: whole-state perturbation on N + 1 non-periodic knots, relaxed
    # passive rows, the objective in the model's units with the signed log-sum-exp peak
    "state_raw": Structure(
        knots=24,
        perturb="state",
        objective="raw",
        peak="logsumexp-signed",
        lse_sharpness=0.02,  # [1/mN]: no overflow at the unshifted random points
        power_smoothing=10.0,
        underactuation_tol=1.0,
    ),
    # output bounds: a cycle-mean row (lift) and per-knot peak rows (drag), weighted outputs
    "outputs": Structure(
        knots=24,
        outputs=(("lift", "mean"), ("drag", "peak"), ("drag", "mean")),
        weighted=("lift", "drag"),
    ),
}


@pytest.mark.parametrize("name", list(STRUCTURES))
def test_knotwise_derivatives_equal_whole_graph_derivation(name):
    nlp = DesignNLP(flapping_wing("sdab"), STRUCTURES[name])
    ref = _reference(nlp)
    mx = nlp.knotwise.functions(hessian=True)
    for seed in (0, 1):
        x, th, lam, sigma = _point(nlp, seed)
        args = {"grad_f": [x, th], "jac_g": [x, th], "hess_lag": [x, th, sigma, lam]}
        _compare(mx, ref, args)
        if nlp.compiled:  # the functions the solver uses (compiled C where a compiler exists)
            _compare(nlp.derivatives, {k: ref[k] for k in nlp.derivatives}, args)
    assert nlp.knotwise.affine_in_M == (name not in ("logsumexp", "state_raw"))


def test_knot_rows_and_names_line_up():
    """Every knot contributes the same rows; names and bounds follow the row order of g."""
    st = Structure(knots=16, displacement="series")
    nlp = DesignNLP(flapping_wing("sdab"), st)
    N, r = st.knots, nlp.knotwise.r
    per_knot = nlp.g_names[:r]
    assert nlp.g_names[: N * r] == per_knot * N
    assert per_knot.count("underactuation") == 1 and per_knot.count("peak_force") == 2
    assert "actuator_displacement" in per_knot  # series form: one row per knot
    assert len(nlp.g_names) == len(nlp.lbg) == len(nlp.ubg) == nlp.knotwise.n_g
    # the underactuation rows are the passive generalised force at each knot
    x, th, _, _ = _point(nlp, 3)
    g = np.array(nlp.evaluate(x, th)[6]).ravel()
    rows = [i for i, n in enumerate(nlp.g_names) if n == "dy_step"]
    dy = x[nlp.n_p : nlp.n_p + nlp.n_dy] * nlp.dy_scale
    np.testing.assert_allclose(g[rows], np.roll(dy, -1) - dy, atol=1e-12)


def test_limited_memory_builds_no_hessian():
    nlp = DesignNLP(flapping_wing("sdab"), Structure(knots=16, hessian="limited-memory"))
    assert set(nlp.derivatives) == {"grad_f", "jac_g"}


def test_knot_seeing_a_variable_twice_is_refused():
    """With N = 2 the neighbours k-1 and k+1 coincide: the Hessian map would count wrong."""
    from templatedesign.lumped.knotwise import KnotSeparable

    xk, tk, th = ca.SX.sym("xk", 2), ca.SX.sym("tk", 0), ca.SX.sym("th", 0)
    knot = ca.Function("k", [xk, tk, th], [xk[0] * xk[1], ca.SX.zeros(0, 1), ca.SX.zeros(0, 1)])
    xg, M = ca.SX.sym("xg", 0), ca.SX.sym("M", 0)
    glob = ca.Function("g", [xg, M, th], [ca.SX(0), ca.SX.zeros(0, 1)])
    ok = KnotSeparable(
        knot, glob, np.array([[0, 1], [1, 2], [2, 0]]), np.zeros(0), np.zeros((3, 0)), 3, 0
    )
    H = np.array(ca.densify(ok.functions()["hess_lag"](np.ones(3), [], 1.0, [])))
    np.testing.assert_allclose(H, np.triu(np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]])))
    with pytest.raises(ValueError, match="twice"):
        KnotSeparable(knot, glob, np.array([[0, 0]]), np.zeros(0), np.zeros((1, 0)), 1, 0)
