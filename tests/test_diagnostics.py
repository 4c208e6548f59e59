"""Diagnoses of models and configs: each names what is wrong, where, and what to do.

Checked at :meth:`ModelBuilder.build`: actuator names that nothing declares, a passive coordinate
that no force restores at rest, constants far outside their unit's range. Checked on configs: a
config meant for a user model that names no ``model_factory``, a mistyped output in
``[weights.outputs]``. Long factorisation messages are shortened, the whole term kept.
"""

from __future__ import annotations

import warnings

import pytest
import sympy as sp

from templatedesign import Actuator, CubicTransmission, ModelBuilder, lumped_form
from templatedesign.errors import ModelError, ModelWarning, NonSeparableTermError, shorten


def _two_dof(
    *,
    passive_spring: bool = True,
    gravity: bool = False,
    rest_force: bool = False,
    transmission=None,
    rho: float = 1.0,
):
    """Driven x [mm] and passive y [mm] coupled through the kinetic energy, drag on y."""
    b = ModelBuilder("two_dof")
    x = b.coordinate("x", unit="mm", actuated=True)
    y = b.coordinate("y", unit="mm")
    k = b.parameter("k", initial=1.0, lower=0.1, upper=10.0, unit="mN/mm")
    ky = b.parameter("ky", initial=1.0, lower=0.1, upper=10.0, unit="mN/mm")
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10.0, unit="rad/mm")
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1.0, scale=1.0, unit="rad/mm^3")
    b.parameter("delta", initial=0.1, lower=0.01, upper=1.0, unit="ms")
    r = b.constant("rho", rho, unit="mg/mm^3")
    g = b.constant("g", 9.81e-3, unit="mm/ms^2")
    b.kinetic_energy((x.dq + y.dq) ** 2 / 2 + x.dq**2 / 2)
    V = k * x.q**2 / 2
    if passive_spring:
        V += ky * (y.q - x.q) ** 2 / 2
    if gravity:
        V += g * (1 - sp.cos(y.q))  # a pendulum's potential
    b.potential_energy(V)
    Q = -r * y.dq * abs(y.dq)
    b.generalised_force([0, Q - (ky * y.q if rest_force else 0)])
    b.actuator(
        "x", Actuator(max_displacement=1.0, transmission=transmission or CubicTransmission())
    )
    b.time_scale("delta")
    return b.build()


def test_a_well_declared_model_builds_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _two_dof()
        _two_dof(passive_spring=False, gravity=True)  # restored by gravity: d2V/dy2 = g cos y
        _two_dof(passive_spring=False, rest_force=True)  # a spring written as a force


def test_springless_passive_coordinate_is_named_at_build():
    with pytest.warns(ModelWarning) as rec:
        _two_dof(passive_spring=False)  # only inertia and drag act on y
    (w,) = rec
    msg = str(w.message)
    assert "passive coordinate 'y' has no restoring force" in msg
    assert "d^2V/dy^2 = 0" in msg and "add a spring" in msg
    assert w.filename == __file__  # points at the caller of build()


def test_a_failed_solve_names_the_coordinate_without_a_restoring_force():
    from templatedesign.design.assemble import _unrestored_hint
    from templatedesign.model.checks import unrestored

    loose = _model_quietly()
    assert unrestored(_two_dof()) == () and unrestored(loose) == ("y",)
    assert _unrestored_hint(_two_dof()) == ""
    assert "Passive coordinate(s) y have no restoring force" in _unrestored_hint(loose)


def _model_quietly():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ModelWarning)
        return _two_dof(passive_spring=False)


def test_actuator_naming_an_undeclared_parameter_fails_at_build_with_its_location():
    with pytest.raises(ModelError) as err:
        _two_dof(transmission=CubicTransmission("tau_1", "tau2"))
    e = err.value
    assert e.where == "model 'two_dof': actuator of coordinate 'x', transmission.tau1"
    assert "'tau_1' is neither a design parameter nor a constant" in e.what
    assert e.fix.startswith("did you mean 'tau1'")
    assert "'delta'" in e.fix  # the valid names are listed


def test_undeclared_symbol_in_an_output_names_the_output():
    b = ModelBuilder("stray")
    x = b.coordinate("x", unit="mm", actuated=True)
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10.0)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1.0, scale=1.0)
    b.parameter("delta", initial=0.1, lower=0.01, upper=1.0)
    k_spring = b.parameter("k_spring", initial=1.0, lower=0.1, upper=10.0)
    b.kinetic_energy(x.dq**2 / 2)
    b.potential_energy(k_spring * x.q**2 / 2)
    b.output("energy", sp.Symbol("k_sprng") * x.q**2 / 2)  # mistyped
    b.actuator("x", Actuator(max_displacement=1.0))
    b.time_scale("delta")
    with pytest.raises(ModelError) as err:
        b.build()
    assert err.value.where == "model 'stray': output 'energy'"
    assert "unknown symbol(s) ['k_sprng']" in err.value.what
    assert err.value.fix.startswith("did you mean 'k_spring'?")


def test_density_in_the_wrong_unit_is_flagged():
    with pytest.warns(ModelWarning, match=r"constant 'rho' = 1000 mg/mm\^3 is far above") as rec:
        _two_dof(rho=1000.0)  # water given in kg/m^3
    assert "kg/m^3" in str(rec[0].message)


def test_non_separable_term_message_is_short_and_keeps_the_whole_term():
    b = ModelBuilder("long")
    x = b.coordinate("x", unit="mm", actuated=True)
    k = b.parameter("k", initial=1.0, lower=0.1, upper=10)
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1, scale=1)
    b.parameter("delta", initial=0.1, lower=0.01, upper=1)
    b.kinetic_energy(x.dq**2 / 2)
    long_poly = sum(x.q**j / (j + 1) for j in range(1, 120))  # a long function of the motion
    b.potential_energy(sp.cos(k * long_poly))
    b.actuator("x", Actuator(max_displacement=1.0))
    b.time_scale("delta")
    with pytest.raises(NonSeparableTermError) as err:
        lumped_form(b.build(), use_cache=False)
    e = err.value
    assert len(e.term) > 1500 and len(e.kinematic_factor) > 1500  # the whole term is kept ...
    assert len(str(e)) < 1300 < len(e.term) + len(e.kinematic_factor)  # ... shown shortened
    assert "characters left out" in str(e) and e.where == "x"
    assert str(e.term).startswith(shorten(e.term)[:100])


def test_shorten_keeps_short_text_and_cuts_long_text():
    assert shorten("abc") == "abc"
    s = shorten("x" * 1000, limit=90)
    assert s.startswith("x" * 60) and s.endswith("x" * 30) and "910 characters left out" in s


# ---------------------------------------------------------------- configs
ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
FISH = ROOT / "examples" / "fishtail.toml"


def _cli(args, capsys):
    from templatedesign.cli import main

    code = main(args)
    return code, capsys.readouterr().err


def test_config_for_an_own_model_without_model_factory_is_refused(tmp_path, capsys):
    text = FISH.read_text(encoding="utf-8")
    cfg = tmp_path / "fish.toml"
    cfg.write_text(
        "\n".join(line for line in text.splitlines() if "model_factory" not in line),
        encoding="utf-8",
    )  # the example without its model_factory line: the SDAB wing used to run silently
    code, err = _cli(["optimize", "--config", str(cfg), "--json"], capsys)
    assert code == 2
    assert "template.amplitudes is given but the config names no model_factory" in err
    assert "default preset 'sdab'" in err and 'model_factory = "path/to/model.py' in err


def test_model_entries_unknown_to_the_default_preset_mention_model_factory(tmp_path, capsys):
    cfg = tmp_path / "own.toml"
    cfg.write_text("[model]\nL_fin = 20.0\n", encoding="utf-8")
    code, err = _cli(["optimize", "--config", str(cfg)], capsys)
    assert code == 2 and "model: unknown flapping-wing override 'L_fin'" in err
    assert "names no model_factory and no preset" in err and "add model_factory" in err


def test_empty_config_still_runs_the_default_preset():
    from templatedesign.config.files import check
    from templatedesign.config.schema import validate

    model, _ = check(validate({}))
    assert model.name == "flapping_wing[sdab]"


def test_amplitudes_ignored_by_a_template_recipe_are_an_error(capsys):
    code, err = _cli(
        ["optimize", "--preset", "sdab", "--set", "template.amplitudes=[1.0, 0.5]"], capsys
    )
    assert code == 2 and "template.amplitudes is not used" in err
    assert 'template.kind = "sinusoid"' in err


def test_mistyped_output_weight_is_named_with_its_full_key(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # the example's model_factory path is relative to the repository
    code, err = _cli(
        ["optimize", "--config", str(FISH), "--set", "weights.outputs.thurst=1.0"], capsys
    )
    assert code == 2
    assert "weights.outputs.thurst: model 'fish_tail' has no output 'thurst'" in err
    assert "did you mean 'thrust'?" in err


# ---------------------------------------------------------------- multipliers with their unit
def test_multiplier_per_unit_is_the_objectives_slope_in_the_bound():
    """Known answer: re-solving with the bound moved by +-h gives dJ/d(bound) by central
    differences; the reported multiplier per unit must equal it."""
    import numpy as np
    from test_outputs import X, _resonator

    from templatedesign import DesignProblem, DesignSpec, Structure, sinusoid_template
    from templatedesign.model.family import OutputBounds
    from templatedesign.present.display import multiplier_text

    problem = DesignProblem(_resonator(), Structure(knots=40))

    def solve(**spec):
        t = sinusoid_template(("x",), [X], [0.0], knots=40)
        return problem.solve(DesignSpec(template=t, **spec), evaluate_initial=False, verify=False)

    k_need = 2.5 * solve().params["k"]
    floor = k_need * X**2 / 4  # the mean spring energy at k_need: a floor that binds

    def on_floor(f):
        return solve(outputs={"spring_energy": OutputBounds(min_mean=f)})

    entry = on_floor(floor).constraints["output:spring_energy:min_mean"]
    h = 1e-2 * floor  # large enough that the solver tolerance in J does not show
    slope = (on_floor(floor + h).solver["objective"] - on_floor(floor - h).solver["objective"]) / (
        2 * h
    )
    assert entry["multiplier_unit"] == "per mN mm"
    np.testing.assert_allclose(entry["multiplier_per_unit"], slope, rtol=1e-3)
    np.testing.assert_allclose(entry["multiplier"], slope * entry["scale"], rtol=1e-3)
    assert "per (bound / " in multiplier_text(entry) and "per mN mm" in multiplier_text(entry)

    def on_bound(k):
        return solve(bounds={"k": (k, 1e4)})

    entry = on_bound(k_need).constraints["bound:k_min"]
    h = 2e-2 * k_need
    slope = (
        on_bound(k_need + h).solver["objective"] - on_bound(k_need - h).solver["objective"]
    ) / (2 * h)
    assert entry["multiplier_unit"] == "per mN/mm" and entry["scale"] == 100.0
    # IPOPT's bound multipliers are less exact than its row multipliers (bound relaxation)
    np.testing.assert_allclose(entry["multiplier_per_unit"], slope, rtol=5e-3)


# ---------------------------------------------------------------- departure from the template
def test_departure_parts_of_a_known_signal():
    import numpy as np

    from templatedesign.cycle.departure import departure_parts

    th = 2 * np.pi * np.arange(64) / 64
    y = np.sin(th - np.pi / 2)  # the template: unit amplitude, phase -90 deg
    q = 0.8 * np.sin(th - np.radians(110)) + 0.1 * np.sin(3 * th) + 0.05
    p = departure_parts(q, y)
    np.testing.assert_allclose(p["amplitude_ratio"], 0.8, rtol=1e-12)
    np.testing.assert_allclose(p["phase_deg"], -20.0, rtol=1e-12)
    np.testing.assert_allclose(p["template_phase_deg"], -90.0, rtol=1e-12)
    np.testing.assert_allclose(p["harmonic_ratio"], 0.1 / 0.8, rtol=1e-12)
    np.testing.assert_allclose(p["template_harmonic_ratio"], 0.0, atol=1e-12)
    np.testing.assert_allclose(p["offset"], 0.05, rtol=1e-12)
    np.testing.assert_allclose(p["harmonics"], 0.1, rtol=1e-12)
    # the fundamental of q - y: |0.8 e^{-i 110 deg} - e^{-i 90 deg}|
    want = abs(0.8 * np.exp(-1j * np.radians(110)) - np.exp(-1j * np.radians(90)))
    np.testing.assert_allclose(p["fundamental"], want, rtol=1e-12)


@pytest.mark.slow
def test_fish_departure_note_names_the_phase_and_its_advice_works(monkeypatch):
    """The fish tail's fin lags its sinusoidal template by ~20 deg (quadratic drag and damping).
    The note says so instead of blaming the bounds: relaxing the active area bound leaves the
    departure, while the template phase it proposes brings the fin within the note threshold."""
    import re

    from templatedesign.config.files import build, load_config
    from templatedesign.config.schema import validate
    from templatedesign.design.results import TEMPLATE_DEVIATION_NOTE

    monkeypatch.chdir(ROOT)
    raw = load_config(FISH)
    raw["outputs"] = {"thrust": {"min_mean": 20.0}}

    from templatedesign import DesignProblem

    first = build(validate(raw))
    problem = DesignProblem(first.model, first.structure)  # compiled once for the three solves

    def solve(raw):
        return build(validate(raw)).solve(problem, verify=False)

    res = solve(raw)
    assert res.success and res.solver["template_deviation"]["alpha"] > 0.3
    assert "bound:A_fin_max" in res.active_constraints
    msg = res.message
    assert "most of the departure is the fundamental's phase" in msg and "not checked" in msg
    target = float(re.search(r"alpha's phase near (-?\d+) deg", msg).group(1))
    parts = res.solver["template_departure"]["alpha"]
    assert (
        abs(parts["phase_deg"]) > 10 and parts["harmonic_ratio"] > parts["template_harmonic_ratio"]
    )

    relaxed = solve({**raw, "bounds": {"A_fin": [200.0, 20000.0]}})  # the bound held the area ...
    assert "bound:A_fin_max" not in relaxed.active_constraints
    assert relaxed.solver["template_deviation"]["alpha"] > 0.3  # ... but not the fin's phase

    shifted = solve({**raw, "template": {**raw["template"], "phases_deg": [0.0, target]}})
    assert shifted.success
    assert shifted.solver["template_deviation"]["alpha"] < TEMPLATE_DEVIATION_NOTE
    assert "departs from the template" not in shifted.message


_LONG_MODEL = """
import sympy as sp
from templatedesign import Actuator, ModelBuilder


def build():
    b = ModelBuilder("long")
    x = b.coordinate("x", unit="mm", actuated=True)
    k = b.parameter("k", initial=1.0, lower=0.1, upper=10)
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1, scale=1)
    b.parameter("delta", initial=0.1, lower=0.01, upper=1)
    b.kinetic_energy(x.dq**2 / 2)
    b.potential_energy(sp.cos(k * sum(x.q**j / (j + 1) for j in range(1, 120))))
    b.actuator("x", Actuator(max_displacement=1.0))
    b.time_scale("delta")
    return b.build()
"""


def test_verbose_prints_the_whole_non_separable_term(tmp_path, capsys):
    (tmp_path / "long.py").write_text(_LONG_MODEL, encoding="utf-8")
    cfg = tmp_path / "long.toml"
    cfg.write_text(
        f'model_factory = "{tmp_path / "long.py"}:build"\n[template]\namplitudes = [0.5]\n',
        encoding="utf-8",
    )
    code, err = _cli(["optimize", "--config", str(cfg)], capsys)
    assert code == 2 and "is not a product of a design factor" in err
    assert "--verbose prints the whole expression" in err and len(err) < 2000
    code, err = _cli(["optimize", "--config", str(cfg), "--verbose"], capsys)
    assert code == 2 and "full term: " in err and "k*x**119/120" in err and len(err) > 3000


_RUNTIME_MODEL = """
from templatedesign import Actuator, ModelBuilder


def build(rho_default=1.0):
    b = ModelBuilder("drag_resonator")
    x = b.coordinate("x", unit="mm", actuated=True)
    k = b.parameter("k", initial=1.0, lower=0.1, upper=10.0, unit="mN/mm")
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10.0)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=1.0, scale=1.0)
    b.parameter("delta", initial=0.1, lower=0.01, upper=1.0, unit="ms")
    rho = b.constant("rho", rho_default, unit="mg/mm^3", runtime=True, positive=True)
    b.kinetic_energy(x.dq**2 / 2)
    b.potential_energy(k * x.q**2 / 2)
    b.generalised_force([-rho * x.dq * abs(x.dq)])
    b.actuator("x", Actuator(max_displacement=1.0))
    b.time_scale("delta")
    return b.build()
"""


def test_constants_given_in_a_config_are_unit_checked(tmp_path):
    from templatedesign.config.files import check
    from templatedesign.config.schema import validate

    (tmp_path / "drag.py").write_text(_RUNTIME_MODEL, encoding="utf-8")
    base = {"model_factory": f"{tmp_path / 'drag.py'}:build", "template": {"amplitudes": [0.5]}}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check(validate({**base, "model": {"rho": 1.2}}))  # a plausible density: no warning
    # a runtime constant is not rebuilt into the model: the config's value is checked itself
    with pytest.warns(ModelWarning, match=r"'rho' = 1000 mg/mm\^3 \(config: model.rho\)"):
        check(validate({**base, "model": {"rho": 1000.0}}))
    # a baked constant's value goes into the model's build, which checks it
    with pytest.warns(ModelWarning, match=r"constant 'rho' = 1000 mg/mm\^3 is far above"):
        check(validate({**base, "model": {"rho_default": 1000.0}}))


def test_operating_points_of_a_preset_keep_working_with_the_amplitude_checks():
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    raw = {
        "template": {"knots": 40},
        "operating_points": [{"name": "a"}, {"name": "b", "constraints": {"min_lift_mg": 150.0}}],
    }  # each point's config is rebuilt from a full dump of this one (amplitudes = None)
    built = build(validate(raw))
    assert [name for name, _, _ in built.points] == ["a", "b"]
