"""Per-actuator metrics of a model with two actuators, in results, JSON, tables and sweep rows.

Known answer: two uncoupled mass-spring-dampers x1, x2 [mm], each driven by its own actuator
through its own linear transmission x_j = tau_j x_act,j (no actuator mass or stiffness), with the
springs k1, k2 as design parameters and sinusoidal templates x_j = X_j sin(w t + phi_j) of
different amplitudes. The actuator force is u_j = tau_j (m_j x_j'' + c_j x_j' + k_j x_j): the
least force tunes each spring to resonance on the template's discrete operators, k_j* = m_j w2^2,
leaving u_j = tau_j c_j x_j' (velocity amplitude X_j w1). So, per actuator,

- peak force        tau_j c_j X_j w1,
- peak displacement X_j / tau_j,
- mean power        mean(u_j x_j' / tau_j) = c_j (X_j w1)^2 / 2 (the power is never negative),

where w1 = w sin(h)/h and w2 = w sin(h/2)/(h/2) are the frequencies the central first and the
compact second difference see on N knots (h = 2 pi / N). With phases 0 and 90 deg and N a
multiple of 4 the knots sample each sinusoid's peak.
"""

from __future__ import annotations

import io
import json
import math
from contextlib import redirect_stdout
from pathlib import Path

import pytest

from templatedesign import Actuator, CubicTransmission, ModelBuilder

N = 40
F_HZ = 200.0
X = {"x1": 0.8, "x2": 1.5}  # template amplitudes [mm]
TAU = {"x1": 0.5, "x2": 2.0}  # transmission ratios [mm/mm]
LIMIT = {"x1": 3.0, "x2": 5.0}  # actuator displacement limits [mm]
MASS = {"x1": 10.0, "x2": 4.0}  # [mg]
DAMP = {"x1": 2.0, "x2": 1.0}  # [mN ms/mm]
HERE = Path(__file__).resolve()


def two_resonators(knots: int = N, limits: dict[str, float] | None = None):
    """Two uncoupled resonators, each with its own actuator (the config's model factory)."""
    limits = {**LIMIT, **(limits or {})}
    d0 = 1000.0 / (F_HZ * knots)
    b = ModelBuilder("two_resonators")
    q = {n: b.coordinate(n, unit="mm", actuated=True) for n in X}
    k = {
        n: b.parameter(f"k{n[1]}", initial=50.0, lower=1.0, upper=1e4, unit="mN/mm", scale=50.0)
        for n in X
    }
    b.parameter("delta", initial=d0, lower=d0, upper=d0, unit="ms", scale=d0)
    m = {n: b.constant(f"m{n[1]}", MASS[n], unit="mg", positive=True) for n in X}
    c = {n: b.constant(f"c{n[1]}", DAMP[n], unit="mN ms/mm", lower=0.0) for n in X}
    b.kinetic_energy(sum(m[n] * q[n].dq ** 2 / 2 for n in X))
    b.potential_energy(sum(k[n] * q[n].q ** 2 / 2 for n in X))
    b.dissipation(sum(c[n] * q[n].dq ** 2 / 2 for n in X))
    b.output("dissipated", sum(c[n] * q[n].dq ** 2 for n in X), unit="mW")
    for n in X:
        tr = CubicTransmission(TAU[n], 0.0)
        b.actuator(n, Actuator(max_displacement=limits[n], force_scale=1.0, transmission=tr))
    b.time_scale("delta")
    return b.build()


def _expected() -> dict[str, dict[str, float]]:
    w = 2 * math.pi * F_HZ / 1000.0  # [rad/ms]
    h = 2 * math.pi / N
    w1 = w * math.sin(h) / h
    return {
        n: {
            "peak_force_mN": TAU[n] * DAMP[n] * X[n] * w1,
            "peak_displacement_mm": X[n] / TAU[n],
            "displacement_limit_mm": LIMIT[n],
            "mean_power_mW": DAMP[n] * (X[n] * w1) ** 2 / 2,
        }
        for n in X
    }


def _config(tmp_path: Path) -> Path:
    cfg = tmp_path / "two.toml"
    cfg.write_text(
        f'model_factory = "{HERE}:two_resonators"\n'
        f'[template]\nkind = "sinusoid"\nknots = {N}\n'
        f"amplitudes = [{X['x1']}, {X['x2']}]\nphases_deg = [0.0, 90.0]\n",
        encoding="utf-8",
    )
    return cfg


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """``optimize --json`` and the human ``optimize`` of the two-actuator model."""
    from templatedesign.cli import main

    cfg = _config(tmp_path_factory.mktemp("two"))
    out = {}
    for flag in ("--json", None):
        buf = io.StringIO()
        with redirect_stdout(buf):
            code = main(["optimize", "--config", str(cfg), "--no-plots", *([flag] if flag else [])])
        out[flag or "text"] = (code, buf.getvalue())
    return cfg, out


def test_json_has_each_actuator_metrics_in_closed_form(runs):
    _cfg, out = runs
    code, text = out["--json"]
    assert code == 0
    doc = json.loads(text)
    acts = doc["metrics"]["actuators"]
    assert set(acts) == {"x1", "x2"}
    for name, want in _expected().items():
        assert set(want) <= set(acts[name])
        for key, value in want.items():
            assert acts[name][key] == pytest.approx(value, rel=1e-5), (name, key)
        # the power is never negative here, so the positive and net means agree
        assert acts[name]["net_power_mW"] == pytest.approx(acts[name]["mean_power_mW"], rel=1e-6)
    met = doc["metrics"]
    # the totals keep their meaning: largest peaks over the actuators, power of all together
    assert met["peak_actuator_force_mN"] == pytest.approx(
        max(a["peak_force_mN"] for a in acts.values()), rel=1e-12
    )
    assert met["peak_actuator_displacement_mm"] == pytest.approx(
        max(a["peak_displacement_mm"] for a in acts.values()), rel=1e-12
    )
    assert met["mean_mech_power_mW"] == pytest.approx(
        sum(a["mean_power_mW"] for a in acts.values()), rel=1e-9
    )
    # energy balance of the cycle: what the actuators put in, the dampers take out
    assert met["mean_mech_power_mW"] == pytest.approx(met["mean_dissipated"], rel=1e-9)
    # the displacement constraint pairs each actuator's stroke with its own limit
    disp = doc["constraints"]["actuator_displacement"]
    for name, want in _expected().items():
        entry = disp["actuators"][name]
        assert entry["exact_mm"] == pytest.approx(want["peak_displacement_mm"], rel=1e-5)
        assert entry["limit_mm"] == LIMIT[name]
    # x1 uses 1.6 of 3 mm, x2 0.75 of 5 mm: the top-level numbers are x1's
    assert disp["actuator"] == "x1" and disp["limit_mm"] == LIMIT["x1"]
    assert doc["verification"]["ok"]


def test_table_shows_one_line_per_actuator_with_its_own_limit(runs):
    _cfg, out = runs
    code, text = out["text"]
    assert code == 0
    exp = _expected()
    for name in X:
        lines = text.splitlines()
        line = next(ln for ln in lines if ln.startswith(f"actuator {name} displacement"))
        assert f"exact {exp[name]['peak_displacement_mm']:.4f} mm" in line
        assert f"limit {LIMIT[name]:.3g} mm" in line
        force = next(ln for ln in text.splitlines() if f"actuator {name}: peak force" in ln)
        assert float(force.split()[-2]) == pytest.approx(exp[name]["peak_force_mN"], rel=1e-3)
        power = next(ln for ln in text.splitlines() if f"actuator {name}: mean positive" in ln)
        assert float(power.split()[-2]) == pytest.approx(exp[name]["mean_power_mW"], rel=1e-3)


def test_result_display_report_and_sweep_row_carry_each_actuator(runs, tmp_path):
    from templatedesign.cli.optimize import result_table
    from templatedesign.config.files import build, load_config
    from templatedesign.config.schema import validate
    from templatedesign.present.report import design_report
    from templatedesign.sweep.worker import result_row

    cfg, _out = runs
    built = build(validate(load_config(cfg)))
    result = built.solve(built.problem())
    exp = _expected()
    row = result_row({"case_id": "c0", "index": 0, "inputs": {}}, result, {})
    for name, want in exp.items():
        for key, value in want.items():
            assert row[f"metric.actuators.{name}.{key}"] == pytest.approx(value, rel=1e-5)
    assert row["metric.peak_actuator_force_mN"] == pytest.approx(exp["x2"]["peak_force_mN"], 1e-5)
    table = result_table(built.model, result)
    html = result._repr_html_()
    for name in X:
        assert f"actuator {name}: peak displacement [mm]" in table
        assert f"actuator {name}: displacement limit [mm]" in html
    doc = json.loads(json.dumps(result.to_dict()))
    page = design_report(doc, model=built.model)  # no result: no figures
    assert 'data-key="actuators.x2.mean_power_mW"' in page
    assert "Actuator x2 displacement: exact 0.75 mm" in page


def test_single_actuator_json_keeps_its_totals():
    """One actuator: the totals are its own metrics, and the keys of before are all there."""
    from templatedesign import DesignProblem, DesignSpec, Structure, sinusoid_template
    from templatedesign.models import resonator

    model = resonator(knots=40)
    res = DesignProblem(model, Structure(knots=40)).solve(
        DesignSpec(template=sinusoid_template(("x",), [0.5], knots=40)), evaluate_initial=False
    )
    met = res.metrics
    for key in (
        "peak_actuator_force_mN",
        "peak_actuator_displacement_mm",
        "mean_mech_power_mW",
        "net_mech_power_mW",
    ):
        assert isinstance(met[key], float)
    assert all(isinstance(v, float) for v in met.values())  # a result's metrics stay numbers
    own = res.actuators["x"]
    assert own["peak_force_mN"] == met["actuators.x.peak_force_mN"]
    assert res.to_dict()["metrics"]["actuators"]["x"] == own
    assert own["peak_force_mN"] == met["peak_actuator_force_mN"]
    assert own["peak_displacement_mm"] == met["peak_actuator_displacement_mm"]
    assert own["mean_power_mW"] == met["mean_mech_power_mW"]
    disp = res.constraints["actuator_displacement"]
    assert "actuators" not in disp and disp["limit_mm"] == model.actuator_of(0).max_displacement


def test_each_actuator_has_its_own_displacement_rows_in_the_series_form():
    """x2's stroke (X2 / tau2 = 0.75 mm) exactly at its limit, x1's far from it: only x2 active.

    In the series form every knot has one row per actuator; each actuator's slack is its own
    limit minus its own stroke (rows of the two interleave knot by knot).
    """
    from templatedesign import DesignProblem, DesignSpec, Structure, sinusoid_template

    stroke = X["x2"] / TAU["x2"]
    model = two_resonators(limits={"x2": stroke})
    template = sinusoid_template(("x1", "x2"), [X["x1"], X["x2"]], [0.0, math.pi / 2], knots=N)
    res = DesignProblem(model, Structure(knots=N, displacement="series")).solve(
        DesignSpec(template=template), evaluate_initial=False
    )
    assert res.success, res.message
    disp = res.constraints["actuator_displacement"]
    per = disp["actuators"]
    assert per["x2"]["active"] and not per["x1"]["active"]
    assert per["x2"]["slack"] == pytest.approx(0.0, abs=1e-9)
    assert per["x1"]["slack"] == pytest.approx(LIMIT["x1"] - X["x1"] / TAU["x1"], rel=1e-9)
    assert disp["actuator"] == "x2" and disp["limit_mm"] == pytest.approx(stroke)
    assert "actuator_displacement" in res.active_constraints
