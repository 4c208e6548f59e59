"""What a sweep worker does besides solving: the model derived once, the NLPs and IPOPT built
only when used, constraint data checked once per distinct data, the chunks of a batched sweep
balanced over the workers, and rows that do not depend on how the cases were batched."""

import functools
from dataclasses import asdict, replace
from types import SimpleNamespace

import pandas as pd
import pytest

from templatedesign.config import files
from templatedesign.config.files import build
from templatedesign.config.schema import validate
from templatedesign.design.settings import Structure
from templatedesign.design.solve import DesignProblem
from templatedesign.errors import ConfigError
from templatedesign.sweep import expand_cases, worker
from templatedesign.sweep.runner import _chains

#: columns that differ between two runs of the same cases however they are run
VOLATILE = ("worker", "finished_at", "solver_compiled")


def _comparable(rows: list[dict]) -> pd.DataFrame:
    df = pd.DataFrame(rows)
    cols = [c for c in df.columns if not c.startswith("time.") and c not in VOLATILE]
    return df[sorted(cols)].reset_index(drop=True)


def _counting(monkeypatch, preset: str) -> list[dict]:
    """Record the calls of ``preset``'s model factory (its signature kept)."""
    calls: list[dict] = []
    factory = files.PRESETS[preset]

    @functools.wraps(factory)
    def counted(**kwargs):
        calls.append(kwargs)
        return factory(**kwargs)

    monkeypatch.setitem(files.PRESETS, preset, counted)
    return calls


def test_a_config_without_model_overrides_derives_its_model_once(monkeypatch):
    calls = _counting(monkeypatch, "resonator")
    cache: dict = {}
    first = build(validate({"preset": "resonator"}), cache=cache)
    assert len(calls) == 1  # the probe for the runtime constants is the model itself
    again = build(validate({"preset": "resonator", "weights": {"power": 0.5}}), cache=cache)
    assert len(calls) == 1 and again.model is first.model
    # a model override is another model: derived (once) with it
    other = build(validate({"preset": "resonator", "model": {"k": 120.0}}), cache=cache)
    assert len(calls) == 2 and calls[-1]["k"] == 120.0
    assert other.model.content_hash != first.model.content_hash
    # the model derived alone, without the memo, is the same one
    alone = build(validate({"preset": "resonator"}), cache={})
    assert alone.model.content_hash == first.model.content_hash


def test_the_problem_builds_only_the_nlps_its_solves_use():
    built = build(validate({"preset": "resonator"}))
    problem = DesignProblem(built.model, built.structure)
    assert problem._nlps == {}  # nothing built before a solve asks for it
    prep = problem.prepare(built.spec)
    assert list(problem._nlps) == [prep.nlp.structure]
    assert "solver" not in vars(prep.nlp)  # IPOPT is built when a solve runs on it
    bare = problem.nlp
    assert bare.structure == problem.structure and problem.nlp is bare
    assert problem.structure in problem._nlps


def test_an_ipopt_solve_is_the_same_with_the_solver_built_late_or_early():
    built = build(validate({"preset": "resonator", "solver": {"backend": "ipopt"}}))
    late = DesignProblem(built.model, built.structure)
    early = DesignProblem(built.model, built.structure)
    early.nlp.solver  # noqa: B018 - the bare NLP and its IPOPT built first, as they were
    early.prepare(built.spec).nlp.solver  # noqa: B018
    r_late = late.solve(built.spec, verify=False, evaluate_initial=False)
    r_early = early.solve(built.spec, verify=False, evaluate_initial=False)
    assert r_late.success and r_early.success
    assert r_late.params == r_early.params
    assert r_late.solver["objective"] == r_early.solver["objective"]
    assert "solver" in vars(late.prepare(built.spec).nlp)  # IPOPT ran on it


def test_a_structure_the_model_cannot_take_is_refused_at_construction():
    model = build(validate({"preset": "resonator"})).model
    with pytest.raises(ConfigError, match="no output"):
        DesignProblem(model, Structure(outputs=(("no_such_output", "mean"),)))


def test_bad_constraint_data_is_refused_every_time_good_data_once_checked(monkeypatch):
    from templatedesign.design import spec_inputs

    built = build(validate({"preset": "sdab"}))
    problem = built.problem()
    checks = []
    check = spec_inputs.check_data

    def counted(*args, **kwargs):
        checks.append(args[2])
        return check(*args, **kwargs)

    monkeypatch.setattr(spec_inputs, "check_data", counted)

    bad = replace(built.spec, data={**built.spec.data, "no_such_limit": 1.0})
    for _ in range(2):
        with pytest.raises(ConfigError, match="no_such_limit"):
            problem.prepare(bad, with_theta=False)
    assert len(checks) == 2  # a failure is not remembered
    problem.prepare(built.spec, with_theta=False)
    problem.prepare(built.spec, with_theta=False)
    assert len(checks) == 3  # the good data: checked once
    # other data are checked: an inadmissible value is refused, an admissible one checked once
    for value, admissible in ((-5.0, False), (200.0, True), (200.0, True)):
        spec = replace(built.spec, data={**built.spec.data, "min_lift_mg": value})
        if admissible:
            problem.prepare(spec, with_theta=False)
        else:
            with pytest.raises(ConfigError, match="min_lift_mg"):
                problem.prepare(spec, with_theta=False)
    assert len(checks) == 5


@pytest.mark.parametrize(
    ("n", "batch", "workers"), [(1600, 64, 2), (50, 8, 2), (1000, 64, 3), (200, 64, 2), (9, 64, 2)]
)
def test_batched_chunks_are_balanced_over_the_workers(n, batch, workers):
    cases = [SimpleNamespace(index=i) for i in reversed(range(n))]
    chains = _chains(cases, None, False, None, workers, batch)
    assert [c.index for chain in chains for c in chain] == list(range(n))  # all, in order
    sizes = [len(chain) for chain in chains]
    assert max(sizes) - min(sizes) <= 1 and max(sizes) <= batch
    assert len(chains) % workers == 0 or len(chains) == n
    assert len(chains) >= min(n, 2 * workers)  # every worker has two chunks where it can


def test_batched_chunks_on_one_worker_or_of_a_given_size_are_kept():
    cases = [SimpleNamespace(index=i) for i in range(12)]
    assert [len(c) for c in _chains(cases, None, False, None, 1, 5)] == [5, 5, 2]
    assert [len(c) for c in _chains(cases, None, False, 5, 2, 8)] == [5, 5, 2]


def test_rows_do_not_depend_on_how_the_cases_are_batched():
    """The chunks of a batched sweep changed size: each case's row is the same in any batch."""
    base = {"preset": "sdab", "solver": {"backend": "reduced"}}
    cases = [
        asdict(c)
        for c in expand_cases(
            base,
            grid={"model.k_phi": [25.0, 60.0, 120.0], "constraints.min_lift_mg": [180.0, 300.0]},
        )
    ]
    together = worker.run_batch(cases)
    apart = worker.run_batch(cases[:2]) + worker.run_batch(cases[2:])
    assert sum(r["ok"] for r in together) >= 4
    pd.testing.assert_frame_equal(_comparable(together), _comparable(apart), check_exact=True)
