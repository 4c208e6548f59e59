"""The on-disk cache never hands one model's derived functions to another.

A model that differs from a cached one only in the order of its declarations (two outputs, two
design constraints, two parameters) computes different things under the same names; with the cache
kept, it must get its own derivation. Every answer is compared with the model's direct sympy
evaluation (:meth:`Model.output`, which never touches the cache).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from templatedesign import DesignProblem, DesignSpec, ModelBuilder, OutputBounds, Structure
from templatedesign.cycle.template import sinusoid_template
from templatedesign.lumped import form as lumped_mod
from templatedesign.model.declarations import Actuator, CubicTransmission


def _oscillator(
    *, outputs_swapped=False, constraints_swapped=False, params_swapped=False, k_change=None
):
    """A driven spring-mass-damper with two outputs, two design constraints, two parameters
    (``k_change`` replaces fields of the declaration of k)."""
    b = ModelBuilder("identity_check")
    x = b.coordinate("x", unit="mm", actuated=True)
    k_decl = dict(initial=50.0, lower=1.0, upper=500.0, unit="mN/mm", scale=50.0)
    specs = [
        ("tau1", dict(initial=1.0, lower=0.2, upper=5.0, unit="mm/mm", scale=1.0)),
        ("k", {**k_decl, **(k_change or {})}),
    ]
    if params_swapped:
        specs.reverse()
    syms = {name: b.parameter(name, **kw) for name, kw in specs}
    b.parameter("delta", initial=0.025, lower=0.005, upper=0.2, unit="ms", scale=0.025)
    m = b.constant("m", 10.0, unit="mg", positive=True)
    c = b.constant("c", 2.0, unit="mN ms/mm", positive=True)
    b.constant("m_act", 1.0, unit="mg")
    b.constant("k_act", 0.0, unit="mN/mm")
    k = syms["k"]
    b.kinetic_energy(m * x.dq**2 / 2)
    b.potential_energy(k * x.q**2 / 2)
    b.dissipation(c * x.dq**2 / 2)
    outs = [
        ("damping_power", c * x.dq**2, "mW"),
        ("spring_energy", k * x.q**2 / 2, "uJ"),
    ]
    if outputs_swapped:
        outs.reverse()
    for name, expr, unit in outs:
        b.output(name, expr, unit=unit)
    cons = [("k_small", k, 0.0, 400.0), ("k_large", k, 2.0, 1e6)]
    if constraints_swapped:
        cons.reverse()
    for name, expr, lo, hi in cons:
        b.constraint(name, expr, lower=lo, upper=hi)
    b.actuator(
        "x",
        Actuator(
            mass="m_act",
            stiffness="k_act",
            max_displacement=100.0,
            force_scale=10.0,
            transmission=CubicTransmission("tau1", 0.0),
        ),
    )
    b.time_scale("delta")
    return b.build()


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """A fresh cache folder and no in-process memo, before and after."""
    monkeypatch.setenv("TEMPLATEDESIGN_CACHE", str(tmp_path / "cache"))
    lumped_mod.clear_memory_cache()
    yield tmp_path / "cache"
    lumped_mod.clear_memory_cache()


def _lumped_outputs(model, q, dq, params):
    """Outputs through the derived (cached) lumped form, in non-dimensional time."""
    lf = lumped_mod.lumped_form(model)
    delta = params["delta"]
    p = model.param_vector(params)
    c = model.constant_vector({})
    H = np.asarray(lf["H_outputs"](q, dq * delta, np.zeros_like(q)))
    f = np.asarray(lf["f_outputs"](p, c)).ravel()
    return dict(zip(model.outputs, H @ f, strict=True))


@pytest.mark.parametrize("swap", ["outputs_swapped", "constraints_swapped", "params_swapped"])
def test_declaration_order_changes_the_hash(swap):
    assert _oscillator().content_hash != _oscillator(**{swap: True}).content_hash


def test_every_declared_field_enters_the_hash():
    base = _oscillator()

    def variant(**change):
        return _oscillator(k_change=change)

    assert variant().content_hash == base.content_hash  # the same declarations: the same hash
    for change in ({"scale": 10.0}, {"upper": 600.0}, {"initial": 60.0}, {"unit": "N/m"}):
        assert variant(**change).content_hash != base.content_hash, change


def test_swapped_outputs_with_the_cache_kept(private_cache):
    rng = np.random.default_rng(3)
    q, dq = rng.uniform(-1, 1, 1), rng.uniform(-50, 50, 1)
    params = {"tau1": 1.3, "k": 70.0, "delta": 0.03}
    first = _oscillator()
    before = _lumped_outputs(first, q, dq, params)
    lumped_mod.clear_memory_cache()  # the next model reads the disk cache, as a new run would
    swapped = _oscillator(outputs_swapped=True)
    after = _lumped_outputs(swapped, q, dq, params)
    for model, got in ((first, before), (swapped, after)):
        for name in model.outputs:
            direct = float(np.asarray(model.output(name, q, dq, params)).ravel()[0])
            assert got[name] == pytest.approx(direct, rel=1e-12), name
    # both entries are on disk, each recorded under its own model's hash
    records = [json.loads(p.read_text()) for p in private_cache.glob("templatedesign-*/meta.json")]
    assert sorted(r["key"] for r in records) == sorted([first.content_hash, swapped.content_hash])


def test_swapped_folder_is_not_trusted(private_cache):
    """A cache folder moved under another model's name (a swap) is rebuilt, not used."""
    first, swapped = _oscillator(), _oscillator(outputs_swapped=True)
    lumped_mod.lumped_form(first)
    lumped_mod.clear_memory_cache()
    src = next(private_cache.glob("templatedesign-*"))
    dst = private_cache / src.name.replace(first.content_hash[:32], swapped.content_hash[:32])
    src.rename(dst)
    q, dq = np.array([0.4]), np.array([-20.0])
    params = {"tau1": 1.0, "k": 50.0, "delta": 0.025}
    got = _lumped_outputs(swapped, q, dq, params)
    for name in swapped.outputs:
        direct = float(np.asarray(swapped.output(name, q, dq, params)).ravel()[0])
        assert got[name] == pytest.approx(direct, rel=1e-12), name
    assert json.loads((dst / "meta.json").read_text())["key"] == swapped.content_hash


@pytest.mark.parametrize("swap", ["outputs_swapped", "constraints_swapped", "params_swapped"])
def test_solve_after_a_swap_reports_the_right_outputs(private_cache, swap):
    """A bound on one output, solved with the cache of the unswapped model on disk, holds on the
    output of that name (checked by the model's direct evaluation on the predicted cycle)."""
    tpl = sinusoid_template(["x"], [0.5], knots=40)
    spec_kw = dict(outputs={"spring_energy": OutputBounds(min_mean=6.0)})
    results = {}
    for variant in ({}, {swap: True}):
        lumped_mod.clear_memory_cache()
        model = _oscillator(**variant)
        res = DesignProblem(model, Structure(knots=40)).solve(
            DesignSpec(template=tpl, **spec_kw), verify=False
        )
        assert res.success, res.message
        traj = res.trajectory
        for name in model.outputs:
            direct = np.asarray(model.output(name, traj["q"], traj["dq"], res.params)).ravel()
            assert res.metrics[f"mean_{name}"] == pytest.approx(direct.mean(), rel=1e-6), name
        assert res.metrics["mean_spring_energy"] >= 6.0 * (1 - 1e-6)
        results[bool(variant)] = res
    # the design is the same whatever the order of the declarations
    for name, value in results[False].params.items():
        assert results[True].params[name] == pytest.approx(value, rel=1e-6, abs=1e-9), name


def test_file_tag_is_the_one_file_name_sanitiser():
    from templatedesign.lumped.cache import file_tag

    assert file_tag("flapping_wing[sdab]") == "flapping_wing_sdab_"
    assert file_tag("nlp-a b/c:d.e") == "nlp-a_b_c_d.e"
    assert file_tag(file_tag("x [y]")) == file_tag("x [y]") == "x_y_"
