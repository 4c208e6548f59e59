"""The command line: JSON contract, figures, bad input (exit 2 with what/where)."""

import json
from pathlib import Path

import pytest

from templatedesign.cli import main


def _run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_optimize_json_contract(capsys, tmp_path):
    code, out, _ = _run(capsys, ["optimize", "--preset", "sdab", "--json", "--out", str(tmp_path)])
    assert code == 0
    doc = json.loads(out)
    assert doc["success"] is True
    for key in ("status", "params", "metrics", "active_constraints", "solver", "verification"):
        assert key in doc
    for key in (
        "frequency_hz",
        "mean_lift_mg",
        "peak_actuator_force_mN",
        "peak_actuator_displacement_mm",
        "mean_mech_power_mW",
        "specific_lift",
        "aspect_ratio",
        "wing_length_mm",
        "stroke_amplitude_deg",
        "hinge_amplitude_deg",
    ):
        assert key in doc["metrics"]
    assert list(doc["params"]) == ["cbar2", "tau1", "mw", "w_hinge", "tau2", "Aw", "delta"]
    assert doc["verification"]["ok"] is True
    assert set(doc["solver"]) >= {"iterations", "time_s", "objective", "hessian"}
    assert (tmp_path / "cycle.png").stat().st_size > 1000
    assert (tmp_path / "cycle.svg").exists()


def test_optimize_table_and_set(capsys, tmp_path):
    code, out, _ = _run(
        capsys,
        ["optimize", "--set", "constraints.tau2_max_ratio=0", "--no-plots", "--out", str(tmp_path)],
    )
    assert code == 0
    assert "original" in out and "optimised" in out and "verification: OK" in out


def test_simulate_json(capsys):
    code, out, _ = _run(capsys, ["simulate", "--preset", "sdab", "--frequency-hz", "160", "--json"])
    assert code == 0
    doc = json.loads(out)
    assert doc["converged"]
    assert 50 < 2 * doc["metrics"]["stroke_amplitude_deg"] < 120
    assert doc["metrics"]["mean_lift_mg"] > 0


def _bad(capsys, tmp_path, toml=None, sets=(), cmd="optimize"):
    argv = [cmd, "--no-plots"] if cmd == "optimize" else [cmd]
    if toml is not None:
        f = tmp_path / "bad.toml"
        f.write_text(toml)
        argv += ["--config", str(f)]
    for s in sets:
        argv += ["--set", s]
    code, out, err = _run(capsys, argv)
    assert code == 2, (out, err)
    assert "Traceback" not in err
    return err


def test_unknown_key(capsys, tmp_path):
    err = _bad(capsys, tmp_path, "[constraints]\nmin_lift = 200\n")
    assert "bad.toml" in err and "constraints.min_lift" in err and "unknown key" in err


def test_wrong_type(capsys, tmp_path):
    err = _bad(capsys, tmp_path, '[constraints]\nmin_lift_mg = "lots"\n')
    assert "constraints.min_lift_mg" in err


def test_nan(capsys, tmp_path):
    err = _bad(capsys, tmp_path, "[weights]\npower = nan\n")
    assert "weights.power" in err


def test_non_positive_physical(capsys, tmp_path):
    err = _bad(capsys, tmp_path, sets=["model.k_phi=-3"])
    assert "model.k_phi" in err
    err = _bad(capsys, tmp_path, sets=["constraints.frequency_max_hz=0"])
    assert "frequency_max_hz" in err


def test_lower_above_upper(capsys, tmp_path):
    err = _bad(capsys, tmp_path, "[bounds]\nAw = [100.0, 50.0]\n")
    assert "bounds" in err and "Aw" in err
    err = _bad(capsys, tmp_path, "[constraints]\nar_min = 7\nar_max = 5\n")
    assert "ar_min" in err


def test_malformed_toml(capsys, tmp_path):
    err = _bad(capsys, tmp_path, "[constraints\nmin_lift_mg = 3\n")
    assert "bad.toml" in err and "line 1" in err


def test_missing_file(capsys, tmp_path):
    code, _, err = _run(capsys, ["optimize", "--config", str(tmp_path / "nope.toml")])
    assert code == 2 and "not found" in err


def test_bad_set_syntax(capsys, tmp_path):
    err = _bad(capsys, tmp_path, sets=["constraints.min_lift_mg"])
    assert "--set" in err


def test_empty_feasible_set_names_conflict(capsys, tmp_path):
    err = _bad(capsys, tmp_path, "[bounds]\nAw = [10.0, 20.0]\ncbar2 = [10.0, 20.0]\n")
    named = err.split("conflict with each other:")[1].splitlines()[0]
    assert set(named.replace(",", " ").split()) == {"aspect_ratio_min", "bounds.Aw", "bounds.cbar2"}


def test_unknown_parameter(capsys, tmp_path):
    err = _bad(capsys, tmp_path, "[fixed]\nwing = 3.0\n")
    assert "wing" in err


@pytest.mark.parametrize(
    "argv", [["simulate", "--param", "tau2=abc"], ["simulate", "--param", "zz=1"]]
)
def test_simulate_bad_param(capsys, argv):
    code, _, err = _run(capsys, argv)
    assert code == 2 and "--param" in err


def test_readme_configuration_block_builds():
    """The README's annotated configuration is a valid config of the SDAB preset."""
    import re
    import tomllib

    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = next(b for b in re.findall(r"```toml\n(.*?)```", text, re.S) if "[verify]" in b)
    built = build(validate(tomllib.loads(block), source="README"))
    assert built.spec.data["min_lift_mg"] == 180.0
    assert "drag" in built.spec.outputs and built.structure.options == (("lift", "exact"),)
