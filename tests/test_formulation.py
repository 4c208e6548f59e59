"""``--formulation ours|paper``: named dotted overrides, recorded in every result."""

from __future__ import annotations

import json

import pytest

from templatedesign.cli import main
from templatedesign.config.files import build
from templatedesign.config.schema import validate, with_defaults
from templatedesign.design.formulation import formulation_overrides
from templatedesign.errors import ConfigError
from templatedesign.models import flapping_wing, resonator


def test_paper_overrides_are_the_authors_values():
    wing = flapping_wing("sdab")
    ours = formulation_overrides("ours", wing)
    paper = formulation_overrides("paper", wing)
    assert ours == {}
    assert paper["solver.perturb"] == "all" and paper["solver.lift"] == "linear"
    assert paper["constraints.density_min"] == 0.01 and paper["constraints.density_max"] == 0.02
    assert (paper["constraints.ar_min"], paper["constraints.ar_max"]) == (4.0, 6.0)
    assert paper["constraints.tau2_max_ratio"] == 2.0
    assert formulation_overrides("paper", flapping_wing("bigbee")) == paper  # the family's values
    assert formulation_overrides("paper") == {"solver.perturb": "all"}  # generic part
    assert formulation_overrides("paper", resonator()) == {"solver.perturb": "all"}
    with pytest.raises(ConfigError, match="unknown formulation"):
        formulation_overrides("theirs", wing)


def test_config_values_win_over_the_formulation():
    raw = {"formulation": "authors", "solver": {"perturb": "passive"}}
    cfg = validate(raw)
    out = with_defaults(cfg, formulation_overrides("paper", flapping_wing("sdab")))
    assert out.solver.perturb == "passive" and out.solver.options == {"lift": "linear"}
    assert out.constraints["density_min"] == 0.01 and raw == {
        "formulation": "authors",
        "solver": {"perturb": "passive"},
    }  # the input is not changed
    assert cfg.solver.options == {} and "density_min" not in cfg.constraints
    built = build(validate({"formulation": "authors"}))
    assert built.config.formulation == "authors" and built.config.solver.perturb == "all"
    assert built.config.solver.options["lift"] == "linear"
    assert built.config.constraints["density_min"] == 0.01
    # a family key given in the config's own spelling (solver.lift) keeps its value too
    own = build(validate({"formulation": "authors", "solver": {"lift": "exact"}})).config
    assert own.solver.options == {"lift": "exact"} and own.solver.perturb == "all"
    plain = build(validate({})).config
    assert plain.formulation == "ours" and plain.solver.perturb == "passive"
    res = build(validate({"formulation": "authors", "preset": "resonator"})).config
    assert "lift" not in res.solver.options and res.solver.perturb == "all"
    with pytest.raises(ConfigError, match="formulation"):
        validate({"formulation": "theirs"})


def test_optimize_paper_formulation_verifies_with_the_papers_active_set(capsys):
    """Paper Fig. 2: density, minimum lift, nonlinearity and displacement are active."""
    code = main(["optimize", "--preset", "sdab", "--formulation", "paper", "--json", "--no-plots"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0 and doc["formulation"]["name"] == "authors" and doc["verification"]["ok"]
    active = set(doc["active_constraints"])
    assert {"wing_density_min", "min_lift", "transmission_nonlinearity"} <= active
    assert "actuator_displacement" in active
    p = doc["params"]
    assert p["tau2"] == pytest.approx(2 * p["tau1"], rel=1e-6)
    assert p["mw"] == pytest.approx(0.01 * p["Aw"], rel=1e-6)
    # the linear lift form holds A_w >= alpha delta, not the lift itself: the attained lift is short
    assert doc["metrics"]["mean_lift_mg"] < 0.9 * doc["requested"]["min_lift_mg"]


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
