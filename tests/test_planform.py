"""The wing planform: Ellington's relations, beta moments, strip sums, distributed mass."""

import math

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from scipy import integrate, stats
from scipy.special import beta as B

from templatedesign.model.symbolic import to_casadi
from templatedesign.models.robobee.planform import (
    STRIPS,
    BetaPlanform,
    BetaSpanCP,
    BetaStripChord,
    BetaStripMoment,
    LumpedPlanform,
    RectanglePlanform,
    make_planform,
)

RHAT1 = (0.4, 0.45, 0.49, 0.55, 0.6)


def _pq(r1):
    """Ellington's beta exponents, written out from the paper's formulas."""
    r2 = 0.929 * r1**0.732
    bracket = r1 * (1 - r1) / (r2**2 - r1**2) - 1
    return r1 * bracket, (1 - r1) * bracket


def test_ellington_relation_gives_the_lumped_constants_at_rhat1_049():
    b = BetaPlanform(0.49)
    assert round(b.r2(), 3) == 0.551 == LumpedPlanform().r2()
    assert b.r1() == 0.49 == LumpedPlanform().r1()
    for r1 in RHAT1:
        assert BetaPlanform(r1).r2() == pytest.approx(0.929 * r1**0.732, rel=1e-15)


@pytest.mark.parametrize("r1", RHAT1)
def test_beta_moments_are_the_beta_distributions(r1):
    p, q = _pq(r1)
    dist = stats.beta(p, q)
    b = BetaPlanform(r1)
    np.testing.assert_allclose(b.pq(), (p, q), rtol=1e-12)
    assert dist.moment(1) == pytest.approx(b.r1(), rel=1e-12)
    assert dist.moment(2) == pytest.approx(b.r2() ** 2, rel=1e-12)
    assert dist.moment(3) == pytest.approx(b.r3() ** 3, rel=1e-12)
    # the spanwise centre of pressure of a force per span ~ r^2 c: int r^3 c / int r^2 c
    num = integrate.quad(lambda r: r**3 * dist.pdf(r), 0, 1)[0]
    den = integrate.quad(lambda r: r**2 * dist.pdf(r), 0, 1)[0]
    assert b.span_cp() == pytest.approx(num / den, rel=1e-8)


def test_rectangle_moments():
    r = RectanglePlanform()
    assert r.r1() == 0.5
    assert r.r2() == pytest.approx(1 / math.sqrt(3), rel=1e-15)
    assert r.r3() == pytest.approx(0.25 ** (1 / 3), rel=1e-15)
    assert r.span_cp() == pytest.approx(0.75, rel=1e-14)  # (1/4) / (1/3)
    assert r.chord_cp() == pytest.approx(1.0, rel=1e-14)
    np.testing.assert_allclose(r.inertia_moments(), (1 / 3, 1 / 2, 1.0), rtol=1e-14)
    strips = r.chord_strips(10)
    assert all(c == 1.0 for _, c, _ in strips)
    assert sum(w for _, _, w in strips) == pytest.approx(1.0, rel=1e-14)


@pytest.mark.parametrize("r1", (0.4, 0.49, 0.6))
def test_strip_sums_against_the_closed_forms(r1):
    p, q = _pq(r1)
    b = BetaPlanform(r1)
    strips = b.chord_strips()
    assert len(strips) == STRIPS
    assert sum(c * w for _, c, w in strips) == pytest.approx(1.0, rel=1e-13)
    assert sum(w for _, _, w in strips) == pytest.approx(1.0, rel=1e-13)
    # int c^m r^k over the beta chord c = r^(p-1) (1-r)^(q-1) / B(p, q)
    closed = {
        (0, 3): B(3 * p - 2, 3 * q - 2) / B(p, q) ** 3,
        (1, 2): B(2 * p, 2 * q - 1) / B(p, q) ** 2,
        (2, 2): B(2 * p + 1, 2 * q - 1) / B(p, q) ** 2,
        (2, 1): B(p + 2, q) / B(p, q),
    }
    for (k, m), want in closed.items():
        # the inertia terms within 0.1 % with the default strips (the choice of STRIPS)
        assert b.strip_moment(k, m) == pytest.approx(want, rel=1e-3), (k, m)
    # and they converge: 4x the strips within 0.01 %
    fine = BetaPlanform(r1, strips=4 * STRIPS)
    for (k, m), want in closed.items():
        assert fine.strip_moment(k, m) == pytest.approx(want, rel=1e-4), (k, m)
    r2sq, j21, j3 = b.inertia_moments()
    assert r2sq == pytest.approx(b.r2() ** 2, rel=1e-15)
    assert (j21, j3) == (b.strip_moment(1, 2), b.strip_moment(0, 3))


def test_symbolic_strip_quantities_evaluate_alike_in_sympy_numpy_and_casadi():
    x = sp.Symbol("rhat1", positive=True)
    sym = BetaPlanform(x)
    exprs = [
        *sym.inertia_moments(),
        sym.span_cp(),
        sym.chord_cp(),
        sym.chord_strips(16)[3][1],
    ]
    assert isinstance(exprs[2], BetaStripMoment) and isinstance(exprs[3], BetaSpanCP)
    assert isinstance(exprs[5], BetaStripChord)
    X = ca.SX.sym("x")
    for v in (0.43, 0.52):
        num = BetaPlanform(v)
        want = [*num.inertia_moments(), num.span_cp(), num.chord_cp(), num.chord_strips(16)[3][1]]
        f = sp.lambdify(x, exprs, modules="numpy")
        np.testing.assert_allclose(f(v), want, rtol=1e-12)
        np.testing.assert_allclose([float(e.subs(x, v)) for e in exprs], want, rtol=1e-12)
        g = ca.Function("g", [X], [ca.vertcat(*[to_casadi(e, {x: X}) for e in exprs])])
        np.testing.assert_allclose(g(v).full().ravel(), want, rtol=1e-12)
        # CasADi's exact derivative against a central difference of the numbers
        jac = ca.Function("j", [X], [ca.jacobian(g(X), X)])
        h = 1e-6
        fd = (np.array(f(v + h)) - np.array(f(v - h))) / (2 * h)
        np.testing.assert_allclose(jac(v).full().ravel(), fd, rtol=1e-6, atol=1e-9)


def test_unknown_planform_names_the_choices():
    from templatedesign.errors import ModelError

    with pytest.raises(ModelError, match="lumped"):
        make_planform("ellipse")


# ------------------------------------------------------------------ the wing model
def _position(phi, psi, r, d):
    """The wing's point at span r, depth d below the spar (wing.py's geometry, written out)."""
    local = np.array([-d * np.sin(psi), r, -d * np.cos(psi)])
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ local


def _kinetic_by_quadrature(chord, span, mass, area, state):
    """(1/2) sigma |v|^2 over the plate, v by central differences of the position in time."""
    phi, psi, dphi, dpsi = state
    h = 1e-6

    def v2(d, r):
        a = _position(phi + h * dphi, psi + h * dpsi, r, d)
        b = _position(phi - h * dphi, psi - h * dpsi, r, d)
        return float(np.sum(((a - b) / (2 * h)) ** 2))

    val, _ = integrate.dblquad(v2, 0, span, 0, chord, epsabs=1e-10, epsrel=1e-9)
    return 0.5 * mass / area * val


def _model_kinetic(model, params, state):
    phi, psi, dphi, dpsi = state
    subs = {model.parameter(k).symbol: v for k, v in params.items()}
    q, dq = model.q_symbols, model.dq_symbols
    subs.update({q[0]: phi, q[1]: psi, dq[0]: dphi, dq[1]: dpsi})
    return float(model.bake(model.kinetic).subs(subs))


@pytest.mark.parametrize("name", ["beta", "rectangle"])
def test_distributed_kinetic_energy_against_a_quadrature_over_the_outline(name):
    from templatedesign.models.robobee.family import sdab

    model = sdab(planform=name)
    rng = np.random.default_rng(7)
    params = model.initial_params()
    if name == "beta":
        params["rhat1"] = 0.53
    state = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-30, 30), rng.uniform(-40, 40))
    cbar = math.sqrt(params["cbar2"])
    span = params["Aw"] / cbar
    if name == "beta":
        dist = stats.beta(*_pq(0.53))

        def chord(r):
            return cbar * dist.pdf(r / span)

        rel = 1e-3  # J_3 and J_21 are strip sums (0.1 %)
    else:

        def chord(r):
            return cbar

        rel = 1e-7
    want = _kinetic_by_quadrature(chord, span, params["mw"], params["Aw"], state)
    assert _model_kinetic(model, params, state) == pytest.approx(want, rel=rel)


def test_point_force_has_the_torques_of_the_strip_distributed_force():
    """Stroke and hinge torques of the model's force = those of the quasi-steady force spread
    over span strips (force per strip ~ r^2 c, chordwise at r_cp of the local chord)."""
    from templatedesign.models.robobee.family import sdab

    model = sdab(planform="beta")
    params = {**model.initial_params(), "rhat1": 0.45}
    state = (0.3, -0.7, 12.0, -5.0)
    phi, psi, dphi, dpsi = state
    q, dq = np.array([[phi, psi]]), np.array([[dphi, dpsi]])
    lift = float(model.output("lift", q, dq, params)[0])
    drag = float(model.output("drag", q, dq, params)[0])
    force = drag * np.sign(dphi) * np.array([np.cos(phi), np.sin(phi), 0.0])
    force += np.array([0.0, 0.0, lift])
    cbar = math.sqrt(params["cbar2"])
    span = params["Aw"] / cbar
    r_cp = model.constant_values()["r_cp"]
    strips = BetaPlanform(0.45, strips=400).chord_strips()
    weights = np.array([r**2 * c * w for r, c, w in strips])
    weights /= weights.sum()
    Q = np.zeros(2)
    h = 1e-7
    for (r, c, _), wt in zip(strips, weights, strict=True):
        for j, dq_j in enumerate(np.eye(2)):
            a = _position(phi + h * dq_j[0], psi + h * dq_j[1], r * span, r_cp * c * cbar)
            b = _position(phi - h * dq_j[0], psi - h * dq_j[1], r * span, r_cp * c * cbar)
            Q[j] += wt * force @ ((a - b) / (2 * h))
    subs = {model.parameter(k).symbol: v for k, v in params.items()}
    subs.update(dict(zip(model.q_symbols, (phi, psi), strict=True)))
    subs.update(dict(zip(model.dq_symbols, (dphi, dpsi), strict=True)))
    got = [float(model.bake(e).subs(subs)) for e in model.generalised_force_vector]
    np.testing.assert_allclose(got, Q, rtol=2e-4)


def test_beta_planform_model_declarations():
    from templatedesign.errors import ModelError
    from templatedesign.models.robobee.family import sdab

    lumped, beta = sdab(), sdab(planform="beta", rhat1=0.45)
    assert "rhat1" not in lumped.param_names
    assert {"r1", "r2", "r_m"} <= set(lumped.constant_values())
    assert beta.param_names[-1] == "rhat1"
    p = beta.parameter("rhat1")
    assert (p.lower, p.upper, p.initial) == (0.4, 0.6, 0.45)
    assert not {"r1", "r2", "r_m"} & set(beta.constant_values())
    with pytest.raises(ModelError, match="lumped planform"):
        sdab(planform="beta", r1=0.5)
    with pytest.raises(ModelError, match="unknown planform"):
        sdab(planform="ellipse")
    with pytest.raises(ModelError, match="rhat1"):
        sdab(rhat1=0.5)  # the lumped wing has no rhat1
