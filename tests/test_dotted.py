"""The one spelling of dotted config keys (design.dotted): formulations, config and sweeps."""

from __future__ import annotations

import pytest

from templatedesign import config
from templatedesign.config import schema
from templatedesign.design import formulation
from templatedesign.design.dotted import flatten_dotted, has_dotted, set_dotted
from templatedesign.errors import ConfigError
from templatedesign.sweep import cases


def test_set_has_flatten_round_trip():
    raw: dict = {"preset": "sdab", "constraints": {"ar_min": 4.0}}
    set_dotted(raw, "constraints.min_lift_mg", 200)
    set_dotted(raw, " model.k_phi", 25.0)
    assert raw == {"preset": "sdab", "constraints": {"ar_min": 4.0, "min_lift_mg": 200},
                   "model": {"k_phi": 25.0}}  # fmt: skip
    assert has_dotted(raw, "constraints.min_lift_mg") and has_dotted(raw, "preset")
    assert not has_dotted(raw, "constraints.ar_max") and not has_dotted(raw, "preset.x")
    flat = flatten_dotted(raw)
    assert flat == {"preset": "sdab", "constraints.ar_min": 4.0,
                    "constraints.min_lift_mg": 200, "model.k_phi": 25.0}  # fmt: skip
    rebuilt: dict = {}
    for k, v in flat.items():
        set_dotted(rebuilt, k, v)
    assert rebuilt == raw
    with pytest.raises(ConfigError, match="not a table"):
        set_dotted(raw, "preset.name", 1)
    with pytest.raises(ConfigError, match="empty key part"):
        set_dotted(raw, "constraints..x", 1)


def test_one_place():
    assert config.set_dotted is set_dotted and config.flatten_dotted is flatten_dotted
    assert cases.set_dotted is set_dotted and cases.flatten_dotted is flatten_dotted
    assert schema.set_dotted is set_dotted and schema.has_dotted is has_dotted


def test_formulation_fills_only_what_the_config_leaves_out():
    overrides = formulation.formulation_overrides("paper")
    kept = schema.with_defaults(schema.validate({"solver": {"perturb": "passive"}}), overrides)
    assert kept.solver.perturb == "passive"
    filled = schema.with_defaults(schema.validate({"model_factory": "x:y"}), overrides)
    assert filled.solver.perturb == "state"
