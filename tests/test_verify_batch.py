"""Batched verification (templatedesign.verify.batch) against verify_design, design by design."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from templatedesign.verify.batch import periodic_steady_states, verify_designs
from templatedesign.verify.simulate import PeriodicDrive, periodic_steady_state
from templatedesign.verify.verification import _with_constants, verify_design

REL = 1e-6


def _rel(a: float, b: float) -> float:
    if a == b:
        return 0.0
    return abs(a - b) / max(abs(b), 1e-12)


@pytest.fixture(scope="module")
def designs():
    """Fig. 4C-like SDAB designs: requested lift x k_phi x prescribed tau2/tau1."""
    from templatedesign.reproduce.common import solve_config

    problems, cache, out = {}, {}, []
    for lift, k_phi, ratio in [
        (180.0, 20.0, 0.0),
        (180.0, 90.0, 1.5),
        (300.0, 20.0, 3.0),
        (300.0, 160.0, 0.0),
        (240.0, 90.0, 3.0),
        (240.0, 160.0, 1.5),
    ]:
        raw = {
            "preset": "sdab",
            "model": {"k_phi": k_phi},
            "constraints": {
                "min_lift_mg": lift,
                "density_min": 0.01,
                "tau2_min_ratio": ratio,
                "tau2_max_ratio": ratio,
            },
        }
        built, res = solve_config(raw, problems=problems, cache=cache, verify=False)
        out.append((built.model, res))
    model = out[0][0]
    assert all(m.content_hash == model.content_hash for m, _ in out)  # one model, one batch
    return model, [r for _, r in out]


@pytest.fixture(scope="module")
def serial(designs):
    model, results = designs
    return [verify_design(model, r) for r in results]


def _assert_same(a, b, rel=REL):
    """Fields and verdict of two verifications of one design agree."""
    assert a.ok == b.ok
    assert a.converged == b.converged
    assert set(a.simulated) == set(b.simulated)
    for k in b.simulated:  # amplitudes, mean lift, power, ... (the compared metrics)
        assert _rel(a.simulated[k], b.simulated[k]) <= rel, k
    assert list(a.simulated_metrics) == list(b.simulated_metrics)  # same keys, same order
    for k in b.simulated_metrics:
        va, vb = a.simulated_metrics[k], b.simulated_metrics[k]
        if k.startswith("phase_"):
            assert abs(va - vb) <= rel * 180, k
        else:
            assert _rel(va, vb) <= rel, k
    assert set(a.phase_errors_deg) == set(b.phase_errors_deg)
    for k in b.phase_errors_deg:
        assert abs(a.phase_errors_deg[k] - b.phase_errors_deg[k]) <= rel * 180
    if math.isfinite(b.floquet_multiplier):
        assert _rel(a.floquet_multiplier, b.floquet_multiplier) <= rel
    else:
        assert not math.isfinite(a.floquet_multiplier)
    assert set(a.relative_errors) == set(b.relative_errors)
    assert a.predicted == b.predicted
    assert a.trajectory["q"].shape == b.trajectory["q"].shape


def test_batched_equals_verify_design(designs, serial):
    model, results = designs
    batched = verify_designs(model, results)
    assert len(batched) == len(results)
    assert all(v.ok for v in serial)  # the designs verify: the comparison is not of failures
    for a, b in zip(batched, serial, strict=True):
        _assert_same(a, b)
        assert a.message.split("(")[0] == b.message.split("(")[0]


def test_the_batch_path_found_the_orbits(designs):
    """The orbits come from the batched Newton (not the serial fallback), and agree with it."""
    model, results = designs
    params = [_with_constants(model, r) for r in results]
    drives = [
        PeriodicDrive.from_samples(r.trajectory["u"], r.trajectory["period"]) for r in results
    ]
    x0 = [np.concatenate([r.trajectory["q"][0], r.trajectory["dq"][0]]) for r in results]
    states = periodic_steady_states(model, params, drives, x0)
    for ss, p, d, x in zip(states, params, drives, x0, strict=True):
        ref = periodic_steady_state(model, p, d, x0=x)
        assert ss.info["batched"] is True
        assert ss.converged and ss.residual <= 1e-9
        assert ss.steps == ref.steps
        np.testing.assert_allclose(ss.t, ref.t, rtol=1e-12)
        np.testing.assert_allclose(ss.u, ref.u, rtol=1e-9, atol=1e-9 * np.abs(ref.u).max())
        scale = np.abs(ref.q).max(axis=0)
        assert np.all(np.abs(ss.q - ref.q).max(axis=0) <= REL * scale)
        for k, v in ref.outputs.items():
            assert np.abs(ss.outputs[k] - v).max() <= REL * np.abs(v).max(), k
        # the Floquet check: the monodromy's largest multiplier at the orbit
        assert _rel(ss.floquet_multiplier, ref.floquet_multiplier) <= REL
        assert ss.stable == ref.stable


@pytest.mark.parametrize("min_steps, batched", [(100, False), (640, True)])
def test_other_step_counts(designs, min_steps, batched):
    """A step count the compiled chunks do not divide takes the serial path (the same answer
    exactly); a finer one is batched and agrees."""
    model, results = designs
    results = results[:3]
    params = [_with_constants(model, r) for r in results]
    drives = [
        PeriodicDrive.from_samples(r.trajectory["u"], r.trajectory["period"]) for r in results
    ]
    x0 = [np.concatenate([r.trajectory["q"][0], r.trajectory["dq"][0]]) for r in results]
    states = periodic_steady_states(model, params, drives, x0, min_steps=min_steps)
    for ss, p, d, x in zip(states, params, drives, x0, strict=True):
        ref = periodic_steady_state(model, p, d, x0=x, min_steps=min_steps)
        assert ss.info["batched"] is batched
        assert ss.steps == ref.steps == min_steps
        tol = 0.0 if not batched else REL * np.abs(ref.q).max()
        assert np.abs(ss.q - ref.q).max() <= tol
        assert _rel(ss.floquet_multiplier, ref.floquet_multiplier) <= (REL if batched else 0.0)


def test_shuffled_batch_gives_the_same(designs):
    model, results = designs
    order = np.random.default_rng(7).permutation(len(results))
    straight = verify_designs(model, results)
    shuffled = verify_designs(model, [results[i] for i in order])
    for j, i in enumerate(order):
        _assert_same(shuffled[j], straight[i], rel=1e-12)
    # a smaller batch (other batch sizes of the mapped functions) too
    part = verify_designs(model, results[1:4])
    for j in range(3):
        _assert_same(part[j], straight[j + 1], rel=1e-12)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize(
    "factor, converged",
    [(10.0, False), (30.0, False), (60.0, True)],  # diverges; does not settle; repels
)
def test_design_without_steady_state_in_a_batch(designs, serial, factor, converged):
    """A design whose drive throws the wing around is reported as verify_design reports it,
    and the others keep their answers."""
    model, results = designs
    traj = dict(results[2].trajectory)
    traj["u"] = factor * np.asarray(traj["u"])
    wild = dataclasses.replace(results[2], trajectory=traj)
    alone = verify_design(model, wild)
    assert not alone.ok and alone.converged == converged  # the case the test is about
    batch = [results[0], wild, results[1], results[3]]
    out = verify_designs(model, batch)
    assert out[1].ok == alone.ok and out[1].converged == alone.converged
    assert out[1].message == alone.message
    if alone.converged:
        _assert_same(out[1], alone)
    assert out[1].residual == alone.residual or (
        math.isnan(out[1].residual) and math.isnan(alone.residual)
    )
    for j, i in ((0, 0), (2, 1), (3, 3)):
        _assert_same(out[j], serial[i])


def test_resonator_batch():
    """Another model (one coordinate, no outputs): the same answers as verify_design."""
    from templatedesign import DesignProblem, DesignSpec, Structure, sinusoid_template
    from templatedesign.models import resonator

    model = resonator(knots=40)
    problem = DesignProblem(model, Structure(knots=40))
    results = [
        problem.solve(
            DesignSpec(template=sinusoid_template(("x",), [a], knots=40)), evaluate_initial=False
        )
        for a in (0.3, 0.5, 0.8)
    ]
    for a, b in zip(verify_designs(model, results), [verify_design(model, r) for r in results]):
        assert b.converged
        _assert_same(a, b)
    params = [_with_constants(model, r) for r in results]
    drives = [
        PeriodicDrive.from_samples(r.trajectory["u"], r.trajectory["period"]) for r in results
    ]
    x0 = [np.concatenate([r.trajectory["q"][0], r.trajectory["dq"][0]]) for r in results]
    assert all(s.info["batched"] for s in periodic_steady_states(model, params, drives, x0))


def test_empty_batch(designs):
    model, _ = designs
    assert verify_designs(model, []) == []
