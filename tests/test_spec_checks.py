"""Inputs of a solve that used to be taken silently: data keys, fixed values, template names."""

import numpy as np
import pytest

from templatedesign.cycle.template import Template
from templatedesign.design.results import DesignSpec
from templatedesign.design.settings import Weights
from templatedesign.errors import ConfigError


def test_unknown_constraint_data_is_an_error(sdab_problem, sdab_template):
    spec = DesignSpec(template=sdab_template, data={"frequency_min": 100.0})
    with pytest.raises(ConfigError, match="frequency_min.*unknown key"):
        sdab_problem.solve(spec, verify=False)


def test_fixed_value_outside_its_bounds_is_an_error(sdab_problem, sdab_template):
    spec = DesignSpec(template=sdab_template, fixed={"mw": 50.0})
    with pytest.raises(ConfigError, match="outside its bounds"):
        sdab_problem.solve(spec, verify=False)


def test_template_columns_are_matched_by_name(sdab_problem, sdab_template, sdab_result):
    swapped = Template(sdab_template.q[:, ::-1].copy(), ("psi", "phi"), source="test")
    res = sdab_problem.solve(DesignSpec(template=swapped), verify=False)
    for k, v in sdab_result.params.items():
        assert res.params[k] == pytest.approx(v, rel=1e-6)
    wrong = Template(sdab_template.q.copy(), ("phi", "tail"), source="test")
    with pytest.raises(ConfigError, match="not the model's"):
        sdab_problem.solve(DesignSpec(template=wrong), verify=False)


def test_template_deviation_is_reported_and_noted(
    sdab_problem, sdab_template, sdab_result, monkeypatch
):
    dev = sdab_result.solver["template_deviation"]
    assert set(dev) == {"psi"} and 0 <= dev["psi"] < 0.25
    assert "departs from the template" not in sdab_result.message
    # Independently: the hinge trajectory against the template.
    q = np.asarray(sdab_result.trajectory["q"])[:, 1]
    y = sdab_template.q[:, 1]
    assert dev["psi"] == pytest.approx(np.abs(q - y).max() / (np.ptp(y) / 2), rel=1e-9)
    # A weak hold on the template (tiny dy weight) lets the hinge drift (18 % here); with the
    # note threshold below that, the message says so.
    import templatedesign.design.assemble as assembly

    spec = DesignSpec(template=sdab_template, weights=Weights(dy=1e-4))
    res = sdab_problem.solve(spec, verify=False)
    assert res.solver["template_deviation"]["psi"] > 1.5 * dev["psi"]
    assert "departs from the template" not in res.message
    monkeypatch.setattr(assembly, "TEMPLATE_DEVIATION_NOTE", 0.1)
    res = sdab_problem.solve(spec, verify=False)
    assert "psi departs from the template by 18%" in res.message
    # the note names the part of the departure (here the fundamental's amplitude: the weak dy
    # weight lets the hinge fall short) and, as a possibility, the active constraints and bounds
    # whose multiplier is not zero
    assert "most of the departure is the fundamental's amplitude (0.87 x" in res.message
    held = [
        a
        for a in res.active_constraints
        if a != "dy_step" and res.constraints[a]["multiplier"] > 1e-6
    ]
    assert held and all(a in res.message for a in held[:6])
    assert "not checked" in res.message
