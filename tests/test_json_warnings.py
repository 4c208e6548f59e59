"""The ``warnings`` list of a command's JSON document: what stderr said, by code (DESIGN §8)."""

from __future__ import annotations

import json
import warnings

from templatedesign.cli import main


def _run(capsys, argv):
    with warnings.catch_warnings():
        # shown as the command line shows them, not raised (libraries' deprecations left out)
        warnings.simplefilter("ignore")
        warnings.filterwarnings("always", category=UserWarning)
        code = main(argv)
    out = capsys.readouterr()
    return code, json.loads(out.out), out.err


def test_no_warning_gives_an_empty_list(capsys, tmp_path):
    code, doc, _ = _run(
        capsys,
        ["optimize", "--preset", "resonator", "--json", "--no-plots", "--out", str(tmp_path)],
    )
    assert code == 0 and doc["warnings"] == []


def test_a_suspicious_unit_is_listed_and_printed(capsys, tmp_path):
    """A water density given in kg/m^3 (1000) instead of mg/mm^3 (1)."""
    argv = [
        "optimize",
        "--config",
        "examples/fishtail.toml",
        "--set",
        "model.rho=1000",
        "--json",
        "--no-plots",
        "--out",
        str(tmp_path),
    ]
    code, doc, err = _run(capsys, argv)
    assert code in (0, 1)  # the solve may or may not manage such a heavy fluid
    codes = [w["code"] for w in doc["warnings"]]
    assert codes.count("suspicious_unit") == 1
    (w,) = [w for w in doc["warnings"] if w["code"] == "suspicious_unit"]
    assert "'rho' = 1000" in w["message"] and "kg/m^3" in w["message"]
    assert "warning:" in err and "'rho' = 1000" in err  # the same text on stderr
    # a second command in the same process starts with an empty list
    code, doc, _ = _run(
        capsys,
        ["optimize", "--preset", "resonator", "--json", "--no-plots", "--out", str(tmp_path)],
    )
    assert doc["warnings"] == []
