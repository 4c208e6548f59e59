"""The planform as design: ``model.planform = "beta"`` with ``rhat1`` free, fixed or bounded."""

import contextlib
import io
import json

import numpy as np
import pytest

from templatedesign.cli import main


def _optimize(*sets, out=None):
    args = ["optimize", "--preset", "sdab", "--json", "--set", "model.planform=beta"]
    for s in sets:
        args += ["--set", s]
    args += ["--out", str(out), "--report"] if out is not None else ["--no-plots"]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(args)
    return code, json.loads(buf.getvalue())


def test_sdab_with_rhat1_free_verifies_and_the_report_draws_the_outline(tmp_path):
    code, doc = _optimize(out=tmp_path)
    assert code == 0 and doc["success"] and doc["verification"]["ok"]
    assert doc["initial_params"]["rhat1"] == 0.49
    assert 0.4 <= doc["params"]["rhat1"] <= 0.6
    assert doc["metrics"]["mean_lift_mg"] == pytest.approx(180.0, rel=1e-3)
    text = (tmp_path / "report.html").read_text(encoding="utf-8")
    start = text.index('<figure id="fig-outline">')
    figure = text[start : text.index("</figure>", start)]
    assert "<svg" in figure and "<path" in figure
    assert f"r\u03021 = {doc['params']['rhat1']:.3f}" in figure  # the optimised outline's caption
    assert "r\u03021 = 0.490" in figure  # the original's


def test_fixed_rhat1_holds_and_verifies():
    code, doc = _optimize("fixed.rhat1=0.45")
    assert code == 0 and doc["verification"]["ok"]
    assert doc["params"]["rhat1"] == 0.45


def test_bounds_on_rhat1_hold():
    code, doc = _optimize("bounds.rhat1=[0.55, 0.6]")
    assert code == 0 and doc["verification"]["ok"]
    assert 0.55 - 1e-9 <= doc["params"]["rhat1"] <= 0.6 + 1e-9


def test_planform_config_errors_name_the_key():
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown planform") as err:
        build(validate({"preset": "sdab", "model": {"planform": "ellipse"}}))
    assert "model" in str(err.value)
    with pytest.raises(ConfigError, match="lumped planform"):
        build(validate({"preset": "sdab", "model": {"planform": "beta", "r2": 0.6}}))
    with pytest.raises(ConfigError, match="rhat1"):
        build(validate({"preset": "sdab", "fixed": {"rhat1": 0.45}}))  # lumped: no rhat1
    # a string where the model takes a number
    for key in ("k_phi", "k_act"):
        with pytest.raises(ConfigError, match="number") as err:
            build(validate({"preset": "sdab", "model": {key: "stiff"}}))
        assert f"model.{key}" in err.value.where


@pytest.mark.slow
def test_sweep_over_fixed_rhat1():
    from templatedesign.sweep import run_sweep

    res = run_sweep(
        {"preset": "sdab", "model": {"planform": "beta"}},
        grid={"fixed.rhat1": [0.44, 0.56]},
        workers=1,
    )
    df = res.table
    np.testing.assert_allclose(sorted(df["param.rhat1"]), [0.44, 0.56], rtol=1e-12)
    assert df["verify.ok"].all()


@pytest.mark.parametrize("planform", ["lumped", "beta", "rectangle"])
def test_outline_figure_of_each_planform_from_result_values(planform):
    """The report's outline is drawn from the document's values through the family's hook."""
    from templatedesign.models.robobee.family import sdab
    from templatedesign.models.robobee.planform import model_planform
    from templatedesign.present.report import design_report

    model = sdab(planform=planform)
    initial = model.initial_params()
    params = {**initial, "Aw": 60.0, "cbar2": 10.0}
    if planform == "beta":
        params["rhat1"] = 0.55
    outline = model.family.outline(model, params)
    x, y = outline.x, outline.y
    span = 60.0 / 10.0**0.5
    assert max(x) == pytest.approx(span) and min(x) == 0.0 and max(y) == 0.0
    # the polygon's area is the wing area (trapezoid rule on the drawn stations)
    area = 0.5 * abs(sum(x[i] * y[i - 1] - x[i - 1] * y[i] for i in range(len(x))))
    assert area == pytest.approx(60.0, rel=2e-3)
    assert model_planform(model, params).name == planform
    doc = {"success": True, "params": params, "initial_params": initial, "model": model.name}
    text = design_report(doc, model=model)
    assert text.count('<figure id="fig-outline">') == 1


def test_no_outline_without_the_family_hook():
    from templatedesign.models.resonator import resonator
    from templatedesign.present.report import design_report

    model = resonator()
    p = model.initial_params()
    text = design_report({"success": True, "params": p, "initial_params": p}, model=model)
    assert "fig-outline" not in text
