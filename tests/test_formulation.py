"""``--formulation ours|authors`` (``paper`` an alias): named dotted overrides, recorded in every
result."""

from __future__ import annotations

import json

import pytest

from templatedesign.cli import main
from templatedesign.config.files import build, formulation_record
from templatedesign.config.schema import validate, with_defaults
from templatedesign.design.formulation import formulation_overrides
from templatedesign.errors import ConfigError
from templatedesign.models import flapping_wing, resonator


def test_paper_overrides_are_the_authors_values():
    """The values of the authors' code (flapopt/: w2d_paramopt.jl opt1, w2d_model.jl, run_w2d.jl)."""
    wing = flapping_wing("sdab")
    ours = formulation_overrides("ours", wing)
    paper = formulation_overrides("paper", wing)
    assert ours == {}
    assert paper["solver.perturb"] == "state" and paper["solver.lift"] == "linear"
    # run_w2d.jl POPTS: R = (0, 1e-2 mech. power, 0, wDy 1e4, wlse 0.75), eps_unact = 1,
    # DySpikyBound = 0.05, pdesQ[dt] = 3e4; opt1's tol 1e-3 with the limited-memory Hessian
    assert paper["weights.power"] == 0.005 and paper["weights.peak"] == 0.75
    assert paper["weights.dy"] == 1e4 and paper["solver.underactuation_tol"] == 1.0
    assert paper["solver.dy_step_max"] == 0.05 and paper["solver.dy_max"] == 1e3
    assert paper["weights.pull.delta.target"] == 0 and paper["weights.pull.delta.weight"] == 1.5e4
    assert paper["solver.objective"] == "raw" and paper["solver.peak"] == "logsumexp-signed"
    assert paper["solver.hessian"] == "limited-memory" and paper["solver.ipopt.tol"] == 1e-3
    assert paper["template.prefit"] is True
    # estimateWingDensity: rholims = [0.009, 0.02]
    assert paper["constraints.density_min"] == 0.009 and paper["constraints.density_max"] == 0.02
    assert (paper["constraints.ar_min"], paper["constraints.ar_max"]) == (4.0, 6.0)
    assert paper["constraints.tau2_max_ratio"] == 2.0
    # POPTS.plimsL / plimsU; the knot time through cycleFreqLims = [0.3, 0.05] kHz
    bounds = {k.split(".")[1]: v for k, v in paper.items() if k.startswith("bounds.")}
    assert bounds == {
        "cbar2": (0.1, 50.0),
        "tau1": (1.0, 3.5),
        "mw": (0.1, 100.0),
        "w_hinge": (0.5, 20.0),
        "tau2": (0.0, 100.0),
        "Aw": (20.0, 500.0),
    }
    assert (paper["constraints.frequency_min_hz"], paper["constraints.frequency_max_hz"]) == (
        50.0,
        300.0,
    )
    # rcopnondim = 0.4; the aerodynamic torque at the initial design scaled by Aw^2 AR
    assert paper["model.r_cp"] == 0.4 and paper["model.frozen_aero_arms"] == 1.0
    # avgLift0 of the 160 Hz template (knot time 1 / (80 x 0.16 kHz)) with param0's dt
    assert paper["constraints.min_lift_calibration_delta"] == pytest.approx(1000 / (80 * 160))
    big = formulation_overrides("paper", flapping_wing("bigbee"))  # the family's values
    assert big["constraints.min_lift_calibration_delta"] == pytest.approx(1000 / (80 * 80))
    key = "constraints.min_lift_calibration_delta"
    assert {k: v for k, v in big.items() if k != key} == {
        k: v for k, v in paper.items() if k != key
    }
    generic = formulation_overrides("paper")  # the generic part: no model, no time-scale pull
    assert generic["solver.perturb"] == "state" and "solver.lift" not in generic
    assert not any(k.startswith("weights.pull") for k in generic)
    # a fully actuated model: the pull of delta, and nothing perturbed (their code leaves the
    # perturbation out of its actuator force)
    res = formulation_overrides("paper", resonator())
    pull = {"weights.pull.delta.target": 0.0, "weights.pull.delta.weight": 1.5e4}
    assert res == {**generic, **pull, "solver.perturb": "passive"}
    with pytest.raises(ConfigError, match="unknown formulation"):
        formulation_overrides("theirs", wing)


def test_model_keys_of_the_formulation_rebuild_the_model():
    """``model.r_cp`` and ``model.frozen_aero_arms`` reach the model the problem is built on; a
    model key the config gives keeps its value (and is reported as kept)."""
    built = build(validate({"formulation": "authors"}))
    assert built.model.constant_values()["r_cp"] == 0.4
    assert built.model.metadata.get("frozen_aero_arms") is True
    assert (
        built.model.content_hash == flapping_wing("sdab", r_cp=0.4, frozen_aero_arms=1).content_hash
    )
    rec = formulation_record(built)
    assert rec["settings"]["model.r_cp"] == 0.4 and rec["kept"] == []
    own = build(validate({"formulation": "authors", "model": {"r_cp": 0.3}}))
    assert own.model.constant_values()["r_cp"] == 0.3 and own.config.model["frozen_aero_arms"] == 1
    assert formulation_record(own)["kept"] == ["model.r_cp"]
    assert formulation_record(own)["settings"]["model.r_cp"] == 0.3
    plain = build(validate({}))
    assert plain.model.constant_values()["r_cp"] == 0.25 and "frozen_aero_arms" not in (
        plain.model.metadata
    )


def test_config_values_win_over_the_formulation():
    raw = {"formulation": "authors", "solver": {"perturb": "passive"}}
    cfg = validate(raw)
    out = with_defaults(cfg, formulation_overrides("paper", flapping_wing("sdab")))
    assert out.solver.perturb == "passive" and out.solver.options == {"lift": "linear"}
    assert out.constraints["density_min"] == 0.009 and raw == {
        "formulation": "authors",
        "solver": {"perturb": "passive"},
    }  # the input is not changed
    assert cfg.solver.options == {} and "density_min" not in cfg.constraints
    built = build(validate({"formulation": "authors"}))
    assert built.config.formulation == "authors" and built.config.solver.perturb == "state"
    assert built.config.solver.options["lift"] == "linear"
    assert built.config.constraints["density_min"] == 0.009
    # a family key given in the config's own spelling (solver.lift) keeps its value too
    own = build(validate({"formulation": "authors", "solver": {"lift": "exact"}})).config
    assert own.solver.options == {"lift": "exact"} and own.solver.perturb == "state"
    plain = build(validate({})).config
    assert plain.formulation == "ours" and plain.solver.perturb == "passive"
    res = build(validate({"formulation": "authors", "preset": "resonator"})).config
    assert "lift" not in res.solver.options and res.solver.perturb == "passive"
    with pytest.raises(ConfigError, match="formulation"):
        validate({"formulation": "theirs"})


def test_optimize_under_the_authors_formulation_records_it_and_is_checked_by_simulation(capsys):
    """Paper Fig. 2 under the authors' formulation: the nonlinearity, displacement and minimum
    lift are active (tau2 = 2 tau1); every setting is recorded; the predicted cycle (positions
    and velocities perturbed independently, passive rows within +-1 mN mm) is checked by
    simulation, which finds less lift than predicted: the exit code says so."""
    code = main(["optimize", "--preset", "sdab", "--formulation", "paper", "--json", "--no-plots"])
    doc = json.loads(capsys.readouterr().out)
    assert doc["formulation"]["name"] == "authors" and doc["formulation"]["kept"] == []
    settings = doc["formulation"]["settings"]
    assert settings == json.loads(
        json.dumps(formulation_overrides("authors", flapping_wing("sdab")))
    )
    assert doc["status"] == "Solve_Succeeded" and doc["solver"]["hessian"] == "limited-memory"
    active = set(doc["active_constraints"])
    assert {"min_lift", "transmission_nonlinearity", "actuator_displacement"} <= active
    p = doc["params"]
    assert p["tau2"] == pytest.approx(2 * p["tau1"], rel=1e-3)  # IPOPT's tol is 1e-3
    assert 1.0 <= p["tau1"] <= 3.5 and 20.0 <= p["Aw"] <= 500.0  # their bounds
    v = doc["verification"]
    sim, pred = v["simulated"]["mean_lift_mg"], v["predicted"]["mean_lift_mg"]
    assert pred == pytest.approx(doc["metrics"]["mean_lift_mg"])
    assert v["ok"] == (abs(sim - pred) <= v["tolerance"] * abs(pred))
    assert code == (0 if v["ok"] else 1)


def test_sweep_records_the_formulation(tmp_path, capsys):
    import pandas as pd

    sweep = tmp_path / "s.toml"
    sweep.write_text('preset = "resonator"\n[sweep]\ngrid = { "model.k" = [1.0, 2.0] }\n')
    out = tmp_path / "r.parquet"
    argv = ["sweep", str(sweep), "--out", str(out), "--workers", "1", "--no-progress", "--json"]
    assert main([*argv, "--formulation", "paper"]) == 0
    assert json.loads(capsys.readouterr().out)["formulation"] == ["authors"]
    df = pd.read_parquet(out)
    assert list(df["formulation"]) == ["authors", "authors"] and df["ok"].all()
    assert main(argv) == 0  # the same grid under ours: new cases, not skipped
    capsys.readouterr()
    df = pd.read_parquet(out)
    assert sorted(df["formulation"]) == ["authors", "authors", "ours", "ours"]
