"""The automatic lumped-parameter-linear form against the direct evaluation of the model."""

import numpy as np
import pytest
import sympy as sp
from helpers import random_designs

from templatedesign.errors import NonSeparableTermError
from templatedesign.lumped.form import factorise, lumped_form
from templatedesign.model.builder import ModelBuilder
from templatedesign.model.declarations import Actuator
from templatedesign.models import flapping_wing, resonator


@pytest.mark.parametrize(
    "make", [lambda: flapping_wing("sdab"), resonator, lambda: flapping_wing("bigbee")]
)
def test_factorised_matches_direct_effort(make):
    model = make()
    L = lumped_form(model)
    rng = np.random.default_rng(1)
    designs = random_designs(model, rng, 120)
    worst = 0.0
    for d in designs:
        q = rng.uniform(-1.2, 1.2, model.n)
        dq = rng.normal(0, 3, model.n)
        ddq = rng.normal(0, 30, model.n)
        direct = model.actuator_effort(q, dq, ddq, d)
        delta = d[model.time_scale]
        H = np.array(L["H_effort"](q, dq * delta, ddq * delta**2))
        f = np.array(L["f_effort"](model.param_vector(d), model.constant_vector())).ravel()
        fact = H @ f
        np.testing.assert_allclose(fact, direct, rtol=1e-9, atol=1e-9 * np.abs(direct).max())
        worst = max(worst, float(np.max(np.abs(fact - direct) / (np.abs(direct) + 1e-30))))
    assert worst < 1e-9


@pytest.mark.parametrize("make", [lambda: flapping_wing("sdab"), resonator])
def test_lumped_vector_has_independent_columns(make):
    model = make()
    L = lumped_form(model)
    rng = np.random.default_rng(2)
    rows = [
        np.array(
            L["f_effort"](
                model.param_vector(d),
                model.constant_vector(
                    {
                        c: v * rng.uniform(0.5, 2)
                        for c, v in zip(model.runtime_constant_names, model.constant_vector())
                    }
                ),
            )
        ).ravel()
        for d in random_designs(model, rng, 200)
    ]
    F = np.array(rows)
    F = F / np.abs(F).max(axis=0)
    nf = F.shape[1]
    assert np.linalg.matrix_rank(F, tol=1e-10) == nf
    assert len(L.f_names["effort"]) == nf


def test_output_and_velocity_factorisations(sdab):
    L = lumped_form(sdab)
    rng = np.random.default_rng(3)
    for d in random_designs(sdab, rng, 30):
        q = rng.uniform(-1, 1, 2)
        dq = rng.normal(0, 2, 2)
        delta = d["delta"]
        lift = sdab.output("lift", q, dq, d)
        H = np.array(L["H_outputs"](q, dq * delta, 0 * q))
        f = np.array(L["f_outputs"](sdab.param_vector(d), sdab.constant_vector())).ravel()
        np.testing.assert_allclose((H @ f)[0], lift, rtol=1e-10)
        v = (1 / d["tau1"] - d["tau2"] * q[0] ** 2 / d["tau1"] ** 4) * dq[0]
        Hv = np.array(L["H_velocity"](q, dq * delta, 0 * q))
        fv = np.array(L["f_velocity"](sdab.param_vector(d), sdab.constant_vector())).ravel()
        np.testing.assert_allclose((Hv @ fv)[0] / delta, v, rtol=1e-10)


def test_non_separable_term_is_named():
    b = ModelBuilder("bad")
    x = b.coordinate("x", unit="mm", actuated=True)
    k = b.parameter("k", initial=1.0, lower=0.1, upper=10)
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1, scale=1)
    b.parameter("delta", initial=0.1, lower=0.01, upper=1)
    b.kinetic_energy(x.dq**2 / 2)
    b.potential_energy(sp.cos(k * x.q))  # design inside a nonlinear function of the state
    b.actuator("x", Actuator(max_displacement=1.0))
    b.time_scale("delta")
    model = b.build()
    with pytest.raises(NonSeparableTermError, match=r"sin\(k\*x\)"):
        lumped_form(model, use_cache=False)


def test_dependent_design_factors_are_folded():
    a, q = sp.Symbol("a", positive=True), sp.Symbol("q", real=True)
    row = q + sp.cos(a) ** 2 * q**2 + sp.sin(a) ** 2 * q**3  # sin^2 = 1 - cos^2: dependent
    fac = factorise([row], [q], [a])
    assert len(fac.f) == 2
    total = sum(h * f for h, f in zip(fac.H[0], fac.f, strict=True))
    for av, qv in ((0.3, 0.7), (1.1, -0.4), (2.0, 1.5)):
        got = float(total.subs({a: av, q: qv}))
        want = float(row.subs({a: av, q: qv}))
        assert abs(got - want) < 1e-12 * (1 + abs(want))


def test_disk_cache_round_trip(tmp_path, monkeypatch):
    from templatedesign.lumped import form as lmod

    monkeypatch.setenv("TEMPLATEDESIGN_CACHE", str(tmp_path))
    model = resonator(m=3.0)
    lmod.clear_memory_cache()
    first = lumped_form(model)
    assert any(tmp_path.iterdir())
    lmod.clear_memory_cache()
    second = lumped_form(model)
    args = ([0.3], [0.1], [-0.2])
    np.testing.assert_allclose(
        np.array(first["H_effort"](*args)), np.array(second["H_effort"](*args))
    )
    assert first.f_names == second.f_names


def _two_joint_drag_model():
    """Actuated base and passive fin; quadratic drag |v_n| v_n at a point of the fin, where v_n
    is a sum of both joints' velocities (the time scale lands inside |.| after dq -> q'/delta)."""
    b = ModelBuilder("drag")
    a = b.coordinate("a", unit="rad", actuated=True)
    f = b.coordinate("f", unit="rad")
    m = b.parameter("m", initial=1.0, lower=0.1, upper=10)
    k = b.parameter("k", initial=5.0, lower=0.1, upper=50)
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1, scale=1)
    b.parameter("delta", initial=0.1, lower=0.01, upper=1)
    L1, r = 2.0, 1.0
    # fin point: on the base link's end, offset r along the fin
    px = L1 * sp.cos(a.q) + r * sp.cos(a.q + f.q)
    py = L1 * sp.sin(a.q) + r * sp.sin(a.q + f.q)
    vx, vy = (
        sp.diff(px, a.q) * a.dq + sp.diff(px, f.q) * f.dq,
        sp.diff(py, a.q) * a.dq + sp.diff(py, f.q) * f.dq,
    )
    nx, ny = -sp.sin(a.q + f.q), sp.cos(a.q + f.q)
    vn = sp.simplify(vx * nx + vy * ny)  # = L1 cos(f) da + r (da + df)
    b.kinetic_energy(m * (vx**2 + vy**2) / 2 + a.dq**2 / 2)
    b.potential_energy(k * f.q**2 / 2)
    cd = 0.3
    b.point_force([px, py, 0], [-cd * sp.Abs(vn) * vn * nx, -cd * sp.Abs(vn) * vn * ny, 0])
    b.actuator("a", Actuator(max_displacement=1.0))
    b.time_scale("delta")
    return b.build()


def test_drag_with_a_sum_of_velocities_inside_abs_is_separable():
    model = _two_joint_drag_model()
    L = lumped_form(model, use_cache=False)
    rng = np.random.default_rng(3)
    for d in random_designs(model, rng, 30):
        q, dq, ddq = rng.uniform(-1, 1, 2), rng.normal(0, 3, 2), rng.normal(0, 30, 2)
        direct = model.actuator_effort(q, dq, ddq, d)
        delta = d["delta"]
        H = np.array(L["H_effort"](q, dq * delta, ddq * delta**2))
        fv = np.array(L["f_effort"](model.param_vector(d), model.constant_vector())).ravel()
        np.testing.assert_allclose(H @ fv, direct, rtol=1e-9, atol=1e-12)


def test_time_scale_inside_a_saturation_gets_a_precise_message():
    b = ModelBuilder("sat")
    x = b.coordinate("x", unit="mm", actuated=True)
    b.parameter("m", initial=1.0, lower=0.1, upper=10)
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1, scale=1)
    b.parameter("delta", initial=0.1, lower=0.01, upper=1)
    b.kinetic_energy(x.dq**2 / 2)
    b.generalised_force([-sp.tanh(x.dq / 2)])  # smooth friction: not homogeneous in dq
    b.actuator("x", Actuator(max_displacement=1.0))
    b.time_scale("delta")
    with pytest.raises(NonSeparableTermError) as err:
        lumped_form(b.build(), use_cache=False)
    assert "delta is the time scale" in str(err.value) and "homogeneous" in str(err.value)
