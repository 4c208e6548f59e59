"""The fast paths (C code generation of the simulator's RK4 step, compiled NLP functions) agree
with the interpreted ones, and everything still works, silently, without a C compiler."""

import importlib
import warnings

import casadi as ca
import numpy as np
import pytest

from templatedesign.lumped import form as lumped
from templatedesign.models import resonator

sim = importlib.import_module("templatedesign.verify.simulate")

needs_cc = pytest.mark.skipif(lumped.c_compiler() is None, reason="no C compiler")


@pytest.fixture
def fresh_maps(monkeypatch):
    """Forget the period maps built so far (so the next one is built under the test's env)."""
    monkeypatch.setattr(sim, "_MAPS", {})


@pytest.fixture
def no_compiler(monkeypatch, fresh_maps):
    monkeypatch.setenv("TEMPLATEDESIGN_CC", "no-such-compiler-anywhere")


def _drive():
    return sim.PeriodicDrive.sinusoid(2.0, 40.0)


@needs_cc
def test_compiled_rk4_step_matches_the_interpreted_one(monkeypatch, fresh_maps):
    model = resonator()
    fns = sim._step_functions(model)
    assert fns["rk4"].class_name() == "External"
    monkeypatch.setenv("TEMPLATEDESIGN_COMPILE", "0")
    sim._MAPS.clear()
    plain = sim._step_functions(model)
    assert plain["rk4"].class_name() == "SXFunction"
    rng = np.random.default_rng(1)
    for name in ("rk4", "rk4_sens"):
        f_c, f_i = fns[name], plain[name]
        args = [rng.normal(size=f_i.size_in(k)) for k in range(f_i.n_in())]
        np.testing.assert_allclose(
            np.array(f_c(*args)), np.array(f_i(*args)), rtol=1e-13, atol=1e-13
        )


def test_steady_state_is_the_same_without_a_compiler(monkeypatch, fresh_maps):
    model = resonator()
    params = model.initial_params()
    fast = sim.periodic_steady_state(model, params, _drive())
    monkeypatch.setenv("TEMPLATEDESIGN_COMPILE", "0")
    sim._MAPS.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        slow = sim.periodic_steady_state(model, params, _drive())
    assert fast.converged and slow.converged
    np.testing.assert_allclose(fast.q, slow.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.dq, slow.dq, rtol=0, atol=1e-10)


def test_missing_compiler_falls_back_silently(no_compiler):
    x = ca.SX.sym("x")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert lumped.compiled_external("t", [ca.Function("sq", [x], [x**2])]) is None
        ss = sim.periodic_steady_state(resonator(), resonator().initial_params(), _drive())
    assert ss.converged
    assert sim._step_functions(resonator())["rk4"].class_name() == "SXFunction"


def test_failing_compiler_falls_back_silently(monkeypatch, tmp_path):
    monkeypatch.setenv("TEMPLATEDESIGN_CC", "false")  # exists, always fails
    monkeypatch.setenv("TEMPLATEDESIGN_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert lumped.compiled_external("t", [ca.Function("cube", [x], [x**3])]) is None
    assert not list((tmp_path / "compiled").glob("*.so"))


@needs_cc
def test_compiled_library_is_cached_on_disk_by_content(monkeypatch, tmp_path):
    monkeypatch.setenv("TEMPLATEDESIGN_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    f = ca.Function("quad", [x], [3 * x**2 + 1])
    out = lumped.compiled_external("t", [f])
    assert out is not None and float(out["quad"](2.0)) == 13.0
    libs = list((tmp_path / "compiled").glob("t-*.so"))
    assert len(libs) == 1
    g = ca.Function("quad", [x], [3 * x**2 + 2])  # other content: other library
    assert float(lumped.compiled_external("t", [g])["quad"](2.0)) == 14.0
    assert len(list((tmp_path / "compiled").glob("t-*.so"))) == 2


def test_warm_start_from_multipliers_gives_the_cold_solution(sdab, sdab_template):
    from dataclasses import replace

    from templatedesign.design.results import DesignSpec
    from templatedesign.design.settings import Structure
    from templatedesign.design.solve import DesignProblem

    problem = DesignProblem(sdab, Structure(backend="ipopt"))  # IPOPT's multiplier warm start
    spec = DesignSpec(template=sdab_template)
    cold = problem.solve(spec, verify=False, evaluate_initial=False)
    near = replace(spec, data={"min_lift_mg": 175.0}, constants={"k_phi": 31.0})
    problem.solve(near, verify=False, evaluate_initial=False)
    warm = problem.solve(spec, verify=False, evaluate_initial=False, warm=True)
    # the multiplier warm start was used: the NLP of the spec built its warm solver
    assert "warm_solver" in problem.prepare(spec).nlp.__dict__
    assert cold.success and warm.success
    np.testing.assert_allclose(warm.solver["objective"], cold.solver["objective"], rtol=1e-7)
    for name in sdab.param_names:
        np.testing.assert_allclose(warm.params[name], cold.params[name], rtol=1e-5, atol=1e-8)


@needs_cc
def test_design_solve_is_the_same_with_interpreted_derivatives(monkeypatch, sdab, sdab_template):
    """The NLP's derivative functions compiled to C and run by CasADi's VM give one design."""
    from templatedesign.design.results import DesignSpec
    from templatedesign.design.settings import Structure
    from templatedesign.design.solve import DesignProblem

    spec = DesignSpec(template=sdab_template)
    fast = DesignProblem(sdab, Structure())
    assert fast.nlp.compiled
    assert fast.nlp.derivatives["hess_lag"].class_name() == "External"
    monkeypatch.setenv("TEMPLATEDESIGN_COMPILE", "0")
    plain = DesignProblem(sdab, Structure())
    assert not plain.nlp.compiled
    assert plain.nlp.derivatives["hess_lag"].class_name() == "MXFunction"
    a = fast.solve(spec, verify=False, evaluate_initial=False)
    b = plain.solve(spec, verify=False, evaluate_initial=False)
    assert a.success and b.success
    assert a.solver["iterations"] == b.solver["iterations"]
    np.testing.assert_allclose(a.solver["objective"], b.solver["objective"], rtol=1e-10)
    for name in sdab.param_names:
        np.testing.assert_allclose(a.params[name], b.params[name], rtol=1e-8, atol=1e-10)
