"""A solve is a pipeline of values: prepare, run (a backend), assemble.

Its result depends on the spec (and an explicit warm start) only, not on what the problem solved
before; a warm start is a value compared by content; the backend, Hessian and formulation
choices are one list each.
"""

from __future__ import annotations

import typing
from dataclasses import replace

import numpy as np
import pytest

from templatedesign.config.files import build
from templatedesign.config.schema import Config, SolverConfig, validate
from templatedesign.design.formulation import FORMULATION_CHOICES, FORMULATIONS
from templatedesign.design.results import DesignSpec, SolveStatus
from templatedesign.design.settings import Structure, Weights
from templatedesign.design.solve import DesignProblem, run_starts
from templatedesign.errors import ConfigError
from templatedesign.solvers.backends import BACKEND_NAMES, BACKENDS, HESSIANS, make_backend
from templatedesign.solvers.run import SolverRun, WarmStart, converged


@pytest.fixture(scope="module")
def resonator():
    """The resonator preset (immutable: model, structure, spec)."""
    built = build(validate({"preset": "resonator"}))
    return built.model, built.structure, built.spec


def _specs(spec: DesignSpec) -> tuple[DesignSpec, DesignSpec]:
    b = replace(spec, weights=Weights(rms=1.0, peak=0.5), data={"tau2_max_epsilon": 0.05})
    return spec, b


def _same(a, b) -> None:
    assert a.status == b.status
    assert a.params == b.params  # exactly: the same floats
    assert a.solver["objective"] == b.solver["objective"]
    assert a.solver["iterations"] == b.solver["iterations"]
    np.testing.assert_array_equal(a.x, b.x)


def _solve(problem, spec, **kw):
    return problem.solve(spec, verify=False, evaluate_initial=False, **kw)


def test_a_b_a_gives_a_twice_and_a_fresh_problems_a(resonator):
    model, structure, spec = resonator
    a, b = _specs(spec)
    problem = DesignProblem(model, structure)
    first = _solve(problem, a)
    other = _solve(problem, b)
    again = _solve(problem, a)
    fresh = _solve(DesignProblem(model, structure), a)
    assert first.success and other.success
    assert other.params != first.params  # B is another problem
    _same(first, again)
    _same(first, fresh)


def test_a_b_a_from_an_explicit_warm_start(resonator):
    model, structure, spec = resonator
    a, b = _specs(spec)
    problem = DesignProblem(model, structure)
    start = _solve(problem, b).warm_start  # a neighbouring solution, as a value
    assert isinstance(start, WarmStart)
    first = _solve(problem, a, warm=start)
    _solve(problem, b)
    again = _solve(problem, a, warm=start)
    fresh = _solve(DesignProblem(model, structure), a, warm=start)
    _same(first, again)
    _same(first, fresh)
    assert first.solver["starts"] == 1  # the warm start succeeded alone
    cold = _solve(problem, a)
    assert first.solver["objective"] == pytest.approx(cold.solver["objective"], rel=1e-8)


def test_warm_true_depends_on_the_solves_before_only(resonator):
    model, structure, spec = resonator
    a, b = _specs(spec)
    p, q = DesignProblem(model, structure), DesignProblem(model, structure)
    _solve(p, b)
    _solve(p, a)  # p and q then saw the same solves (p one more before)
    _solve(q, a)
    _same(_solve(p, b, warm=True), _solve(q, b, warm=True))
    assert p.last_warm_start == q.last_warm_start  # equal by content


def test_a_copied_warm_start_still_warm_starts(resonator):
    model, structure, spec = resonator
    a, b = _specs(spec)
    problem = DesignProblem(model, structure)
    prev = _solve(problem, b)
    ws = prev.warm_start
    copied = WarmStart(np.copy(prev.x), np.copy(ws.lam_g), np.copy(ws.lam_x), ws.structure)
    assert copied == ws and copied is not ws
    by_result = _solve(problem, a, warm=prev)
    by_copy = _solve(problem, a, warm=copied)
    _same(by_result, by_copy)
    # the multipliers were used: without them (a start from x alone) IPOPT takes another path
    cold_from_x = _solve(problem, a, warm=replace(copied, structure="another structure"))
    assert by_copy.solver["iterations"] != cold_from_x.solver["iterations"]


def test_a_warm_start_is_a_value_the_caller_cannot_change(resonator):
    model, structure, spec = resonator
    problem = DesignProblem(model, structure)
    r = _solve(problem, spec)
    x = r.x.copy()
    ws = WarmStart(x, r.warm_start.lam_g, r.warm_start.lam_x, structure)
    x[:] = 0.0  # the caller's array changes; the warm start does not
    np.testing.assert_array_equal(ws.x, r.x)
    with pytest.raises(ValueError):
        ws.x[0] = 1.0


def test_the_pipeline_by_hand_equals_solve(resonator):
    model, structure, spec = resonator
    problem = DesignProblem(model, structure)
    prep = problem.prepare(spec)
    best, runs, wall = run_starts(make_backend("ipopt"), prep)
    assert isinstance(best, SolverRun) and runs == [best] and wall >= best.time_s
    by_hand = problem.assemble(prep, best, runs, wall, evaluate_initial=False)
    _same(by_hand, _solve(problem, spec))
    start = problem.default_start(spec)
    np.testing.assert_array_equal(start["x0"], prep.x0)
    np.testing.assert_array_equal(start["lbx"], prep.lbx)


def test_a_result_without_a_warm_start_is_refused(resonator):
    model, structure, spec = resonator
    problem = DesignProblem(model, structure)
    r = replace(_solve(problem, spec), warm_start=None)  # as read from JSON
    with pytest.raises(ConfigError, match="no solution with multipliers"):
        _solve(problem, spec, warm=r)


# ------------------------------------------------------------------ one list of each choice
def _literal(model, name) -> tuple:
    return typing.get_args(model.model_fields[name].annotation)


def _cli_choices(option: str) -> list:
    import argparse

    from templatedesign.cli.optimize import register

    sub = argparse.ArgumentParser().add_subparsers()
    parser = register(sub)
    (action,) = [a for a in parser._actions if option in a.option_strings]
    return list(action.choices), action.help


def test_backend_choices_are_the_registry():
    assert BACKEND_NAMES == tuple(BACKENDS) == ("ipopt", "reduced", "auto")
    assert _literal(SolverConfig, "backend") == BACKEND_NAMES
    choices, help_text = _cli_choices("--backend")
    assert choices == list(BACKEND_NAMES)
    assert all(f"{name}: " in help_text for name in BACKEND_NAMES)
    for name in BACKEND_NAMES:
        assert Structure(backend=name).backend == name
        assert make_backend(name).name == name
    with pytest.raises(ConfigError, match="not one of"):
        Structure(backend="nope")


def test_hessian_and_formulation_choices_are_one_list_each():
    assert _literal(SolverConfig, "hessian") == HESSIANS
    assert _cli_choices("--hessian")[0] == list(HESSIANS)
    for h in HESSIANS:
        assert Structure(hessian=h).hessian == h
    assert _literal(Config, "formulation") == FORMULATION_CHOICES  # with the alias "paper"
    assert FORMULATION_CHOICES[: len(FORMULATIONS)] == FORMULATIONS


def test_the_success_rule():
    assert converged(True, "Solve_Succeeded")
    assert converged(False, "Solved_To_Acceptable_Level")
    assert not converged(False, "Maximum_Iterations_Exceeded")
    assert SolveStatus.from_status("Solved_To_Acceptable_Level").ok


def test_a_sweep_chunk_keeps_its_warm_start():
    """Consecutive sweep cases warm-start from their predecessor: far fewer iterations than a
    cold start, the same optima."""
    from templatedesign.sweep.worker import run_chunk

    cases = [
        {
            "case_id": f"c{i}",
            "index": i,
            "inputs": {"template.amplitudes": [a]},
            "raw": {
                "preset": "resonator",
                "verify": {"enabled": False},
                "template": {"kind": "sinusoid", "amplitudes": [a]},
            },
        }
        for i, a in enumerate((1.0, 1.05, 1.1, 1.15))
    ]
    cold, warm = run_chunk(cases, warm=False), run_chunk(cases, warm=True)
    assert all(r["success"] for r in cold + warm)
    assert warm[0]["iterations"] == cold[0]["iterations"]  # the first case of a chunk is cold
    for c, w in zip(cold[1:], warm[1:], strict=True):
        assert w["iterations"] < c["iterations"] / 2
        assert w["objective"] == pytest.approx(c["objective"], rel=1e-9)
