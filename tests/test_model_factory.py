"""Your own model in configs, optimize and sweeps: ``model_factory = "file.py:function"``."""

from pathlib import Path

import numpy as np
import pytest

from templatedesign.config.files import build
from templatedesign.config.schema import validate
from templatedesign.design.solve import DesignProblem
from templatedesign.errors import ConfigError

ARM = str(Path(__file__).resolve().parents[1] / "examples" / "arm2link.py")
BASE = {
    "model_factory": f"{ARM}:arm_model",
    "template": {"amplitudes": [0.5, 0.6], "phases_deg": [0.0, -60.0]},
    "constraints": {"frequency_min_hz": 20.0, "frequency_max_hz": 30.0},
    "weights": {"power": 1.0, "peak": 1.0, "dy": 1000.0},
}


def _load_example():
    import importlib.util

    spec = importlib.util.spec_from_file_location("arm2link_example", ARM)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_config_with_a_model_file_solves_like_the_python_api():
    built = build(validate(BASE))
    assert built.model.name == "arm2link"
    res = DesignProblem(built.model, built.structure).solve(built.spec)
    assert res.success and res.verification.ok
    arm = _load_example()  # the same problem written directly in Python
    direct = arm.design(arm.arm_model(), arm.swing_template())
    for name, value in direct.params.items():
        assert res.params[name] == pytest.approx(value, rel=1e-6, abs=1e-8)


def test_sweep_of_a_model_file_on_worker_processes(tmp_path):
    from templatedesign.sweep import run_sweep

    res = run_sweep(
        BASE,
        grid={"constraints.frequency_min_hz": [20.0, 26.0]},
        out=tmp_path / "arm.parquet",
        workers=2,
        chunk=1,
    )
    df = res.table
    assert list(df["status"]) == ["Solve_Succeeded"] * 2 and df["ok"].all()
    # The optimum sits at the lowest allowed frequency (resonance of the lightest design).
    np.testing.assert_allclose(df["metric.frequency_hz"], [20.0, 26.0], rtol=1e-5)
    assert df["param.k2"].iloc[1] > df["param.k2"].iloc[0]  # a faster swing needs a stiffer elbow


def test_module_function_form_gives_the_preset_design():
    raw = {
        "model_factory": "templatedesign.models.resonator:resonator",
        "template": {"amplitudes": [1.0]},
    }
    own = build(validate(raw))
    preset = build(validate({"preset": "resonator"}))
    assert own.model.content_hash == preset.model.content_hash  # knots passed through
    a = DesignProblem(own.model, own.structure).solve(own.spec, verify=False)
    b = DesignProblem(preset.model, preset.structure).solve(preset.spec, verify=False)
    assert a.success and b.success
    for name in a.params:
        assert a.params[name] == pytest.approx(b.params[name], rel=1e-8)


@pytest.mark.parametrize(
    ("factory", "expect"),
    [
        ("no_colon_here", "no ':function' part"),
        ("/nonexistent/model.py:make", "model file not found"),
        (f"{ARM}:no_such_function", "has no function"),
        ("templatedesign.nonexistent_module:f", "cannot import"),
        ("templatedesign.models.resonator:resonator_optimum", "bad model key"),
        ("math:pi", "has no function"),
        ("builtins:dict", "not a Model"),
    ],
)
def test_bad_factory_is_reported(factory, expect):
    raw = {**BASE, "model_factory": factory}
    with pytest.raises(ConfigError) as err:
        build(validate(raw))
    assert expect in str(err.value)


def test_own_model_needs_template_amplitudes():
    raw = {k: v for k, v in BASE.items() if k != "template"}
    with pytest.raises(ConfigError, match="template.amplitudes"):
        build(validate(raw))


def test_the_guides_sweep_file_runs(tmp_path, monkeypatch):
    import re
    import tomllib

    from templatedesign.sweep import expand_cases, run_sweep

    guide = (Path(__file__).resolve().parents[1] / "docs" / "guide.md").read_text()
    block = next(b for b in re.findall(r"```toml\n(.*?)```", guide, re.S) if "model_factory" in b)
    raw = tomllib.loads(block)
    monkeypatch.chdir(
        Path(__file__).resolve().parents[1]
    )  # the guide runs from the repository root
    sweep = raw.pop("sweep")
    grid = {k: v[:2] for k, v in sweep["grid"].items()}  # two of its cases
    res = run_sweep(cases=expand_cases(raw, grid=grid), workers=1)
    assert res.table["ok"].all() and len(res.table) == 2


def test_simulate_command_asks_for_a_frequency_for_own_models(tmp_path, capsys):
    from templatedesign.cli import main

    cfg = tmp_path / "arm.toml"
    cfg.write_text(
        f'model_factory = "{ARM}:arm_model"\n[template]\namplitudes = [0.5, 0.6]\n',
        encoding="utf-8",
    )
    assert main(["simulate", "--config", str(cfg)]) == 2
    assert "--frequency-hz" in capsys.readouterr().err
    assert (
        main(
            ["simulate", "--config", str(cfg), "--frequency-hz", "25", "--amplitude", "5", "--json"]
        )
        == 0
    )


def test_a_wing_of_ones_own_gets_the_whole_paper_formulation(tmp_path):
    """The family, not the preset name, gives the formulation: a flapping wing built through
    ``model_factory`` solves the same ``--formulation paper`` problem as ``preset = "sdab"``."""
    f = tmp_path / "mywing.py"
    f.write_text(
        "from templatedesign.models import flapping_wing\n\n\n"
        "def wing(**overrides):\n"
        '    return flapping_wing(preset="sdab", **overrides)\n',
        encoding="utf-8",
    )
    own = build(validate({"model_factory": f"{f}:wing", "formulation": "paper"}))
    preset = build(validate({"preset": "sdab", "formulation": "paper"}))
    # the module:function form of the preset's own factory gets it too
    named = build(
        validate(
            {"model_factory": "templatedesign.models.robobee.family:sdab", "formulation": "paper"}
        )
    )
    for b in (own, named):
        assert b.config.solver.options == {"lift": "linear"} == preset.config.solver.options
        assert b.config.constraints == preset.config.constraints
        assert b.config.constraints["density_min"] == 0.009 and b.config.solver.perturb == "state"
        assert b.structure == preset.structure
    a = own.solve(DesignProblem(own.model, own.structure), verify=False)
    p = preset.solve(DesignProblem(preset.model, preset.structure), verify=False)
    assert a.success and p.success
    assert "min_lift" in a.active_constraints  # the paper's linear lift form is in the problem
    for name, value in p.params.items():
        assert a.params[name] == pytest.approx(value, rel=1e-9, abs=1e-12)


OWN_FAMILY = """
from templatedesign import Actuator, CubicTransmission, ModelBuilder, ModelFamily
from templatedesign.present.animate import GeometryArtist

DRAWN = []


class Dot(GeometryArtist):
    def extent(self):
        return -2.0, 2.0, -1.0, 1.0

    def draw(self, ax):
        (self.dot,) = ax.plot([self.q[0, 0]], [0.0], "o")
        return [self.dot]

    def update(self, k):
        DRAWN.append(k)
        self.dot.set_data([self.q[k, 0]], [0.0])
        return [self.dot]


class Spring(ModelFamily):
    name = "spring"

    def formulation(self, name, model):
        if name != "authors":
            return {}
        return {"weights.peak": 2.0, "solver.perturb": "passive", "constraints.tau2_max_ratio": 0.5}

    def geometry_artist(self, model):
        return Dot


def spring(k=100.0, knots=80):
    b = ModelBuilder("spring")
    x = b.coordinate("x", unit="mm", actuated=True)
    b.parameter("tau1", initial=1.0, lower=0.02, upper=50.0, unit="-", scale=1.0)
    b.parameter("tau2", initial=0.0, lower=0.0, upper=10.0, unit="1/mm^2", scale=1.0)
    ks = b.parameter("k", initial=k, lower=1e-3, upper=1e5, unit="mN/mm", scale=k)
    d0 = 1000.0 / (500.0 * knots)
    b.parameter("delta", initial=d0, lower=d0, upper=d0, unit="ms", scale=d0)
    m = b.constant("m", 10.0, unit="mg", positive=True)
    c = b.constant("b", 2.0, unit="mN ms/mm", lower=0.0)
    b.constant("m_act", 2.0, unit="mg", lower=0.0)
    b.constant("k_act", 50.0, unit="mN/mm", lower=0.0)
    b.kinetic_energy(m * x.dq**2 / 2)
    b.potential_energy(ks * x.q**2 / 2)
    b.dissipation(c * x.dq**2 / 2)
    b.actuator("x", Actuator(mass="m_act", stiffness="k_act", max_displacement=100.0,
                             force_scale=50.0, transmission=CubicTransmission("tau1", "tau2")))
    b.time_scale("delta")
    b.family(Spring())
    b.template_defaults(amplitudes=[1.0])
    return b.build()
"""


def test_a_family_of_ones_own_gives_its_formulation_and_its_drawing(tmp_path):
    import sys

    from templatedesign.present import animate

    f = tmp_path / "myspring.py"
    f.write_text(OWN_FAMILY, encoding="utf-8")
    raw = {"model_factory": f"{f}:spring", "formulation": "paper"}
    cfg = build(validate(raw)).config
    assert cfg.weights.peak == 2.0 and cfg.constraints == {"tau2_max_ratio": 0.5}
    assert cfg.solver.perturb == "passive"  # the family's value over the generic part ("all")
    given = build(validate({**raw, "weights": {"peak": 3.0}})).config
    assert given.weights.peak == 3.0  # the config's own value wins
    ours = build(validate({**raw, "formulation": "ours"}))
    assert ours.config.weights.peak == 1.0 and ours.config.constraints == {}

    model = ours.model
    assert model.template_defaults == {"amplitudes": [1.0]}
    dot = animate.draw_hook(model)
    assert dot is not None and dot.__name__ == "Dot"
    drawn = sys.modules[dot.__module__].DRAWN
    r = ours.solve(verify=False)
    assert r.success
    fig = animate.frame_strip(model, r, frames=4)
    assert len(fig.axes) == 8 and sorted(set(drawn)) == [0, 20, 40, 60]


def _oscillator():
    from templatedesign import Actuator, CubicTransmission, ModelBuilder

    b = ModelBuilder("osc")
    x = b.coordinate("x", unit="mm", actuated=True)
    b.parameter("tau1", initial=1.0, lower=0.1, upper=10.0, unit="-")
    k = b.parameter("k", initial=100.0, lower=1.0, upper=1e4, unit="mN/mm")
    b.parameter("delta", initial=0.025, lower=0.01, upper=0.1, unit="ms")
    b.kinetic_energy(10.0 * x.dq**2 / 2)
    b.potential_energy(k * x.q**2 / 2)
    b.actuator(
        "x",
        Actuator(mass=2.0, stiffness=50.0, max_displacement=100.0, force_scale=50.0,
                 transmission=CubicTransmission("tau1", 0.0)),
    )  # fmt: skip
    b.time_scale("delta")
    return b


def test_declared_defaults_are_part_of_the_model_and_checked():
    from templatedesign.errors import ModelError, ModelWarning

    plain = _oscillator().build()
    assert plain.constraint_defaults == {} and plain.template_defaults == {}
    b = _oscillator()
    b.constraint_defaults(frequency_min_hz=20.0)
    b.template_defaults(amplitudes=[0.5])
    own = b.build()
    assert own.constraint_defaults == {"frequency_min_hz": 20.0}
    assert own.family.sinusoid_defaults(own, {}) == ([0.5], [0.0])
    assert plain.family.sinusoid_defaults(plain, {}) is None
    # they change what a solve does, so they are part of the identity of the model
    hashes = {plain.content_hash, own.content_hash}
    b = _oscillator()
    b.template_defaults(amplitudes=[0.6])
    hashes.add(b.build().content_hash)
    assert len(hashes) == 3
    b = _oscillator()
    b.template_defaults(stroke_pp_deg=90.0)  # a key of the wing's family, not of this model
    with pytest.raises(ModelError, match="stroke_pp_deg"):
        b.build()
    with pytest.warns(ModelWarning, match="template_defaults"):
        _oscillator().metadata(template={"amplitudes": [0.5]})
