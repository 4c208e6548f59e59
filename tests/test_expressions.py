"""Signed bounds at every knot, ratios of cycle means, shared operational parameters.

Known answers on a fully actuated resonator driven along a sinusoid of amplitude X: an output
k (x + X/2) has its lowest value -k X/2 and its highest 3 k X/2 over the template (the template
has knots at both crests), so a signed bound on it is a bound on the stiffness k, and the solve
with the output bound must equal the solve with that parameter bound; the bound is checked again
on the result's trajectory with the model's own :meth:`Model.output`.

The ratio of the mean spring energy k X^2 / 4 to the mean damper power D (fixed by the template
and the fixed frequency) is linear in k: a bound on it is again a bound on k, and a weight on it
is a weight on the mean spring energy (with the objective scales of both the values at the
initial design, the two objectives are the same function).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import drive_through_cubic

from templatedesign import (
    ConfigError,
    DesignProblem,
    DesignSpec,
    ModelBuilder,
    RatioBounds,
    Structure,
    Weights,
    sinusoid_template,
)
from templatedesign.lumped import forward_dynamics
from templatedesign.model.family import OutputBounds

X = 0.8  # template amplitude [mm]
KNOTS = 40
W_MAX = {"spring_energy": -20.0}  # maximise the mean spring energy: pushes k up


def _resonator():
    b = ModelBuilder("signed_resonator")
    x = b.coordinate("x", unit="mm", actuated=True)
    b.parameter("tau1", initial=1.0, lower=0.05, upper=20.0, unit="-")
    b.parameter("tau2", initial=0.0, lower=0.0, upper=5.0, unit="1/mm^2", scale=1.0)
    k = b.parameter("k", initial=100.0, lower=1.0, upper=1e4, unit="mN/mm", scale=100.0)
    d0 = 1000.0 / (300.0 * KNOTS)
    b.parameter("delta", initial=d0, lower=d0, upper=d0, unit="ms", scale=d0)
    m = b.constant("m", 10.0, unit="mg", positive=True)
    c = b.constant("c", 2.0, unit="mN ms/mm", lower=0.0)
    b.constant("m_act", 2.0, unit="mg", lower=0.0)
    b.constant("k_act", 50.0, unit="mN/mm", lower=0.0)
    b.kinetic_energy(m * x.dq**2 / 2)
    b.potential_energy(k * x.q**2 / 2)
    b.dissipation(c * x.dq**2 / 2)
    b.output("spring_energy", k * x.q**2 / 2, unit="mN mm")
    b.output("offset_force", k * (x.q + X / 2), unit="mN")
    b.output("damper_power", c * x.dq**2, unit="mW")
    drive_through_cubic(b)
    return b.build()


def _template():
    return sinusoid_template(("x",), [X], [0.0], knots=KNOTS)


def _solve(problem, **spec):
    return problem.solve(DesignSpec(template=_template(), **spec), evaluate_initial=False)


@pytest.fixture(scope="module")
def problem():
    return DesignProblem(_resonator(), Structure(knots=KNOTS))


def _output_on_trajectory(result, name):
    """The output evaluated directly (sympy, numpy) on the result's trajectory."""
    tr = result.trajectory
    return result.model.output(name, tr["q"], tr["dq"], result.params)


@pytest.mark.parametrize(
    ("side", "bound", "k_cap"),
    [("min_value", -30.0, 2 * 30.0 / X), ("max_value", 90.0, 2 * 90.0 / (3 * X))],
)
def test_signed_bound_equals_the_parameter_bound(problem, side, bound, k_cap):
    assert _solve(problem, weights=Weights(outputs=W_MAX)).params["k"] > 1.5 * k_cap  # it binds
    bounded = {"offset_force": OutputBounds(**{side: bound})}
    got = _solve(problem, weights=Weights(outputs=W_MAX), outputs=bounded)
    ref = _solve(problem, weights=Weights(outputs=W_MAX), bounds={"k": (1.0, k_cap)})
    assert got.success and ref.success and got.verification.ok
    np.testing.assert_allclose(got.params["k"], k_cap, rtol=1e-6)
    np.testing.assert_allclose(got.params["tau1"], ref.params["tau1"], rtol=2e-5)
    np.testing.assert_allclose(got.solver["objective"], ref.solver["objective"], rtol=1e-6)
    # checked again with the model's direct evaluation on the trajectory
    y = _output_on_trajectory(got, "offset_force")
    extreme = y.min() if side == "min_value" else y.max()
    np.testing.assert_allclose(extreme, bound, rtol=1e-6)
    assert f"output:offset_force:{side}" in got.active_constraints
    entry = got.constraints[f"output:offset_force:{side}"]
    assert entry["unit"] == "mN" and entry["bound"] == bound
    np.testing.assert_allclose(entry["value"], extreme, rtol=1e-9)
    other = "max_value" if side == "min_value" else "min_value"
    assert f"output:offset_force:{other}" not in got.constraints


def test_signed_bounds_beside_a_peak_bound(problem):
    """min_value and max_peak on one output: both rows present, the tighter one active."""
    got = _solve(
        problem,
        weights=Weights(outputs=W_MAX),
        outputs={"offset_force": OutputBounds(min_value=-30.0, max_peak=500.0)},
    )
    assert got.success
    np.testing.assert_allclose(got.params["k"], 2 * 30.0 / X, rtol=1e-6)
    assert "output:offset_force:min_value" in got.active_constraints
    assert "output:offset_force:max_peak" in got.constraints
    assert "output:offset_force:max_peak" not in got.active_constraints


def test_signed_bounds_are_checked():
    with pytest.raises(ConfigError, match="min_value = 2.0 is above max_value = 1.0"):
        OutputBounds(min_value=2.0, max_value=1.0)
    with pytest.raises(ConfigError, match="not a finite number"):
        OutputBounds(max_value=float("nan"))


def _ratio(**bounds):
    return {"stored": RatioBounds("spring_energy", "damper_power", **bounds)}


def test_ratio_floor_equals_the_parameter_bound(problem):
    free = _solve(problem)
    d_mean = free.metrics["mean_damper_power"]
    k_need = 2.5 * free.params["k"]
    r_min = k_need * X**2 / 4 / d_mean
    got = _solve(problem, ratios=_ratio(min=r_min))
    ref = _solve(problem, bounds={"k": (k_need, 1e4)})
    assert got.success and ref.success and got.verification.ok
    np.testing.assert_allclose(got.params["k"], k_need, rtol=1e-6)
    np.testing.assert_allclose(got.params["tau1"], ref.params["tau1"], rtol=2e-5)
    np.testing.assert_allclose(got.solver["objective"], ref.solver["objective"], rtol=1e-6)
    # the ratio of the means from the model's direct evaluation on the trajectory
    direct = (
        _output_on_trajectory(got, "spring_energy").mean()
        / _output_on_trajectory(got, "damper_power").mean()
    )
    np.testing.assert_allclose(got.metrics["ratio_stored"], direct, rtol=1e-9)
    np.testing.assert_allclose(direct, r_min, rtol=1e-6)
    assert "ratio:stored:min" in got.active_constraints
    assert got.constraints["ratio:stored:min"]["bound"] == r_min
    assert "ratio:stored:max" not in got.constraints  # no upper bound given


def test_ratio_cap_and_weight(problem):
    d_mean = _solve(problem).metrics["mean_damper_power"]
    k_cap = 300.0
    r_max = k_cap * X**2 / 4 / d_mean
    # maximising the ratio is maximising the mean spring energy: one objective, two spellings
    by_ratio = _solve(problem, weights=Weights(ratios={"stored": -20.0}), ratios=_ratio(max=r_max))
    by_output = _solve(problem, weights=Weights(outputs=W_MAX), bounds={"k": (1.0, k_cap)})
    assert by_ratio.success and by_output.success
    np.testing.assert_allclose(by_ratio.params["k"], k_cap, rtol=1e-6)
    np.testing.assert_allclose(by_ratio.params["tau1"], by_output.params["tau1"], rtol=2e-5)
    np.testing.assert_allclose(
        by_ratio.solver["objective"], by_output.solver["objective"], rtol=1e-6
    )
    assert "ratio:stored:max" in by_ratio.active_constraints


def test_ratio_errors(problem):
    with pytest.raises(ConfigError, match="no output 'thrust'"):
        _solve(problem, ratios={"eff": RatioBounds("thrust", "damper_power", min=1.0)})
    with pytest.raises(ConfigError, match="not defined"):
        _solve(problem, weights=Weights(ratios={"eff": 1.0}))
    with pytest.raises(ConfigError, match="above max"):
        RatioBounds("spring_energy", "damper_power", min=2.0, max=1.0)


def test_config_load_with_signed_bounds_and_ratios(tmp_path):
    """``config.load`` returns the built problem; the config spellings of both bounds."""
    from templatedesign.config.files import Built, load

    here = Path(__file__).resolve()
    cfg = tmp_path / "resonator.toml"
    cfg.write_text(
        f'model_factory = "{here.as_posix()}:_resonator"\n'
        f'[template]\nkind = "sinusoid"\nknots = {KNOTS}\namplitudes = [{X}]\n'
        "[weights.outputs]\nspring_energy = -20.0\n"
        '[ratios.stored]\nnumerator = "spring_energy"\ndenominator = "damper_power"\n',
        encoding="utf-8",
    )
    built = load(cfg, sets=["outputs.offset_force.min_value=-30", "verify.enabled=false"])
    assert isinstance(built, Built)
    assert built.spec.outputs["offset_force"] == OutputBounds(min_value=-30.0)
    assert built.spec.ratios["stored"] == RatioBounds("spring_energy", "damper_power")
    result = built.solve(evaluate_initial=False)
    assert result.success
    np.testing.assert_allclose(result.params["k"], 2 * 30.0 / X, rtol=1e-6)
    assert "output:offset_force:min_value" in result.active_constraints
    m = result.metrics
    np.testing.assert_allclose(
        m["ratio_stored"], m["mean_spring_energy"] / m["mean_damper_power"], rtol=1e-12
    )
    with pytest.raises(ConfigError, match="ratios.stored.denominator"):
        load(cfg, sets=['ratios.stored.denominator="thrust"'])
    with pytest.raises(ConfigError, match="outputs.offset_force.max_value"):
        load(cfg, sets=["outputs.offset_force.max_value=nan"])


def _tunable():
    """A resonator with a free drive frequency and a runtime mass (the robust scenarios' spread)."""
    b = ModelBuilder("tunable_resonator")
    x = b.coordinate("x", unit="mm", actuated=True)
    b.parameter("tau1", initial=1.0, lower=0.05, upper=20.0, unit="-")
    b.parameter("tau2", initial=0.0, lower=0.0, upper=5.0, unit="1/mm^2", scale=1.0)
    k = b.parameter("k", initial=100.0, lower=1.0, upper=1e4, unit="mN/mm", scale=100.0)
    d0 = 1000.0 / (300.0 * KNOTS)
    b.parameter("delta", initial=d0, lower=d0 / 3, upper=3 * d0, unit="ms", scale=d0)
    m = b.constant("m", 10.0, unit="mg", positive=True, runtime=True)
    c = b.constant("c", 2.0, unit="mN ms/mm", lower=0.0)
    b.constant("m_act", 2.0, unit="mg", lower=0.0)
    b.constant("k_act", 50.0, unit="mN/mm", lower=0.0)
    b.kinetic_energy(m * x.dq**2 / 2)
    b.potential_energy(k * x.q**2 / 2)
    b.dissipation(c * x.dq**2 / 2)
    b.output("damper_power", c * x.dq**2, unit="mW")
    drive_through_cubic(b)
    return b.build()


@pytest.fixture(scope="module")
def robust_config(tmp_path_factory):
    here = Path(__file__).resolve()
    cfg = tmp_path_factory.mktemp("robust") / "robust.toml"
    cfg.write_text(
        f'model_factory = "{here.as_posix()}:_tunable"\n'
        f'[template]\nkind = "sinusoid"\nknots = {KNOTS}\namplitudes = [{X}]\n'
        "[outputs.damper_power]\nmin_mean = 5.0\n"  # a floor on the frequency
        "[fixed]\ntau1 = 1.0\ntau2 = 0.0\n"  # the stiffness k is the hardware
        '[robust]\nobjective = "mean"\n"model.m" = [6.0]\n'
        "[verify]\nenabled = false\n",
        encoding="utf-8",
    )
    return cfg


def _frequencies(res):
    return [res.point("nominal").metrics["frequency_hz"]] + [
        r.metrics["frequency_hz"] for _v, pts in res.scenarios for _n, r in pts
    ]


def test_robust_share_frequency(robust_config):
    from templatedesign.config.files import load

    own = load(robust_config).solve_points(evaluate_initial=False)
    shared = load(robust_config, sets=['robust.share=["frequency"]']).solve_points(
        evaluate_initial=False
    )
    assert own.success and shared.success
    f_own, f_shared = _frequencies(own), _frequencies(shared)
    assert abs(f_own[1] / f_own[0] - 1) > 0.02  # each scenario tunes its own frequency
    np.testing.assert_allclose(f_shared[1], f_shared[0], rtol=1e-12)
    assert shared.solver["shared"] == ["delta"] and own.solver["shared"] == []
    # sharing adds equalities to the same problem: its optimum cannot be lower
    assert shared.solver["objective"] >= own.solver["objective"] * (1 - 1e-8)
    # a second formulation: the frequency fixed at the shared value, each scenario left free
    delta = shared.point("nominal").params["delta"]
    fixed = load(robust_config, sets=[f"fixed.delta={delta!r}"]).solve_points(
        evaluate_initial=False
    )
    assert fixed.success
    np.testing.assert_allclose(fixed.solver["objective"], shared.solver["objective"], rtol=1e-6)
    # the objective is flat in k near its optimum: k agrees to the solver tolerance's square root
    np.testing.assert_allclose(fixed.params["k"], shared.params["k"], rtol=2e-4)


def test_robust_share_names_are_checked(robust_config):
    from templatedesign.config.files import load

    with pytest.raises(ConfigError, match="'k' is not an operational parameter"):
        load(robust_config, sets=['robust.share=["k"]'])
    load(robust_config, sets=['robust.share=["delta"]'])  # the time scale by its own name


def _forced():
    """The resonator with outputs in accelerations and in the actuator force."""
    b = ModelBuilder("forced_resonator")
    x = b.coordinate("x", unit="mm", actuated=True)
    tau1 = b.parameter("tau1", initial=1.0, lower=0.05, upper=20.0, unit="-")
    b.parameter("tau2", initial=0.0, lower=0.0, upper=5.0, unit="1/mm^2", scale=1.0)
    k = b.parameter("k", initial=100.0, lower=1.0, upper=1e4, unit="mN/mm", scale=100.0)
    d0 = 1000.0 / (300.0 * KNOTS)
    b.parameter("delta", initial=d0, lower=d0, upper=d0, unit="ms", scale=d0)
    m = b.constant("m", 10.0, unit="mg", positive=True)
    c = b.constant("c", 2.0, unit="mN ms/mm", lower=0.0)
    b.constant("m_act", 2.0, unit="mg", lower=0.0)
    b.constant("k_act", 50.0, unit="mN/mm", lower=0.0)
    b.kinetic_energy(m * x.dq**2 / 2)
    b.potential_energy(k * x.q**2 / 2)
    b.dissipation(c * x.dq**2 / 2)
    u = b.actuator_force("x")
    b.output("inertial_force", m * x.ddq, unit="mN", scale=1.0)
    b.output("actuator_force", u, unit="mN", scale=1.0)
    # the actuator's power (its velocity dx / tau1 for the linear transmission, tau2 = 0)
    b.output("actuator_power", u * x.dq / tau1, unit="mW")
    b.output("damper_power", c * x.dq**2, unit="mW")
    drive_through_cubic(b)
    return b.build()


def test_outputs_in_accelerations_and_the_actuator_force():
    from templatedesign import PeriodicDrive, periodic_steady_state

    model = _forced()
    assert set(model.outputs_with_accelerations) == {
        "inertial_force",
        "actuator_force",
        "actuator_power",
    }
    problem = DesignProblem(model, Structure(knots=KNOTS))
    bound = {"actuator_force": OutputBounds(max_value=30.0)}
    res = _solve(problem, fixed={"tau2": 0.0}, outputs=bound)
    assert res.success
    tr = res.trajectory
    # the output equal to the actuator force is the NLP's actuator force at every knot
    np.testing.assert_allclose(tr["outputs"]["actuator_force"], tr["u"][:, 0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(
        res.constraints["output:actuator_force:max_value"]["value"], tr["u"][:, 0].max()
    )
    # the inertial force is m times the periodic second difference of the knots / delta^2
    q = tr["q"][:, 0]
    delta = res.params["delta"]
    qpp = (np.roll(q, -1) - 2 * q + np.roll(q, 1)) / delta**2
    np.testing.assert_allclose(tr["outputs"]["inertial_force"], 10.0 * qpp, rtol=1e-9, atol=1e-9)
    # Model.output with the same accelerations, and a clear error without them
    direct = model.output("inertial_force", tr["q"], tr["dq"], res.params, ddq=qpp[:, None])
    np.testing.assert_allclose(direct, 10.0 * qpp, rtol=1e-12)
    with pytest.raises(Exception, match="pass ddq="):
        model.output("inertial_force", tr["q"], tr["dq"], res.params)
    # the simulation: the output is the drive itself, and the actuator's mean power equals the
    # mean power dissipated in the damper (energy balance over a periodic orbit)
    f0 = res.metrics["frequency_hz"]
    drive = PeriodicDrive.sinusoid(20.0, f0, 0.0)
    ss = periodic_steady_state(model, res.params, drive)
    assert ss.converged
    np.testing.assert_allclose(ss.outputs["actuator_force"], ss.u[:, 0], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(
        ss.outputs["actuator_power"].mean(), ss.outputs["damper_power"].mean(), rtol=1e-6
    )
    acc = np.array([forward_dynamics(model, a, b_, u_, res.params) for a, b_, u_ in
                    zip(ss.q, ss.dq, ss.u, strict=True)])  # fmt: skip
    np.testing.assert_allclose(ss.outputs["inertial_force"], 10.0 * acc[:, 0], rtol=1e-9, atol=1e-9)


def test_actuator_force_of_a_passive_coordinate_is_refused():
    from templatedesign import ModelError

    b = ModelBuilder("two")
    b.coordinate("x", unit="mm", actuated=True)
    b.coordinate("y", unit="mm")
    with pytest.raises(ModelError, match="'y' is a passive coordinate"):
        b.actuator_force("y")
    with pytest.raises(ModelError, match="no coordinate of that name"):
        b.actuator_force("z")


def test_optimize_json_trajectory_drives_a_simulation(capsys, tmp_path):
    """``optimize --json --trajectory``: the samples give the reported peak force and, fed to the
    library's simulation, the reported verification."""
    import json

    from templatedesign import PeriodicDrive, periodic_steady_state
    from templatedesign.cli import main
    from templatedesign.cycle.metrics import cycle_metrics

    here = Path(__file__).resolve()
    cfg = tmp_path / "resonator.toml"
    cfg.write_text(
        f'model_factory = "{here.as_posix()}:_resonator"\n'
        f'[template]\nkind = "sinusoid"\nknots = {KNOTS}\namplitudes = [{X}]\n',
        encoding="utf-8",
    )
    code = main(["optimize", "--config", str(cfg), "--json", "--trajectory", "--no-plots"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["verification"]["ok"]
    tr = doc["trajectory"]
    assert set(tr["q"]) == {"x"} and set(tr["u"]) == {"x"} and tr["units"]["u"] == "mN"
    u = np.array(tr["u"]["x"])
    assert len(u) == len(tr["t"]) == KNOTS
    np.testing.assert_allclose(tr["period"], KNOTS * doc["params"]["delta"], rtol=1e-12)
    np.testing.assert_allclose(np.diff(tr["t"]), doc["params"]["delta"], rtol=1e-9)
    np.testing.assert_allclose(
        np.abs(u).max(), doc["metrics"]["peak_actuator_force_mN"], rtol=1e-12
    )
    model = _resonator()
    drive = PeriodicDrive.from_samples(u[:, None], tr["period"])
    x0 = np.array([tr["q"]["x"][0], tr["dq"]["x"][0]])
    ss = periodic_steady_state(model, doc["params"], drive, x0=x0)
    assert ss.converged
    sim = cycle_metrics(
        model, doc["params"], q=ss.q, dq=ss.dq, u=ss.u, outputs=ss.outputs, period=ss.period
    )
    for key, value in doc["verification"]["simulated"].items():
        np.testing.assert_allclose(sim[key], value, rtol=1e-6, err_msg=key)
