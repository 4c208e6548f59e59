"""Configs of several operating points (``[[operating_points]]``) and scenarios (``[robust]``).

Each point is the config with the point's overrides; each scenario the config with other values
of model constants. Both are built like any config (:func:`templatedesign.config.build`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from ..design.dotted import copy_tables, flatten_dotted, set_dotted
from ..errors import ConfigError, check_work_size
from .schema import Config, validate

__all__ = [
    "POINT_PREFIXES",
    "MAX_SCENARIOS",
    "build_points",
    "build_scenarios",
    "scenario_count",
    "check_scenario_count",
]

#: What an operating point may override.
POINT_PREFIXES = ("template.", "constraints.", "outputs.")


#: Most ``[robust]`` scenarios (the product of the value lists) built without ``--yes``: every
#: scenario is a copy of the NLP per operating point, and 2 values of 8 constants are 256.
MAX_SCENARIOS = 256


def scenario_count(robust: Any) -> int:
    """How many scenarios a ``[robust]`` table makes (the product of its list lengths), counted
    without building them (0 for no table)."""
    if not isinstance(robust, dict) or not robust:
        return 0
    lists = [v for k, v in flatten_dotted(robust).items()
             if k not in ("objective", "share") and isinstance(v, list)]  # fmt: skip
    return math.prod(len(v) for v in lists) if lists else 0


def check_scenario_count(robust: Any, where: str) -> None:
    """Announce a large ``[robust]`` product on stderr and refuse one above
    :data:`MAX_SCENARIOS` unless ``--yes`` (:func:`~templatedesign.errors.check_work_size`)."""
    n = scenario_count(robust)
    if n == 0:
        return
    keys = [k for k in flatten_dotted(robust) if k not in ("objective", "share")]
    check_work_size(
        f"scenarios ([robust]: the product of {len(keys)} value lists)",
        n,
        MAX_SCENARIOS,
        where=where,
        announce_above=MAX_SCENARIOS / 4,
        fix="give fewer values or fewer constants",
    )


#: builds one validated config: ``build(cfg, source=..., cache=...) -> Built``
Builder = Callable[..., Any]


def build_points(cfg: Config, source: str, cache: dict, structure, build: Builder) -> tuple:
    """(name, weight, DesignSpec) of each operating point: the config with the point's overrides.

    ``build`` builds each point's config (:func:`templatedesign.config.build`).
    """
    base = cfg.model_dump(exclude={"operating_points"})
    out, names = [], set()
    for i, entry in enumerate(cfg.operating_points):
        name = entry.get("name")
        where = f"{source}: operating_points[{i}]"
        if not isinstance(name, str) or not name:
            raise ConfigError("an operating point needs a name", where=where, fix='name = "hover"')
        where = f"{source}: operating_points.{name}"
        if name in names:
            raise ConfigError(f"the name {name!r} is used by two operating points", where=where)
        names.add(name)
        weight = entry.get("weight", 1.0)
        if (
            isinstance(weight, bool)
            or not isinstance(weight, (int, float))
            or not (math.isfinite(weight) and weight >= 0)
        ):
            raise ConfigError(f"weight = {weight!r}: need a number >= 0", where=f"{where}.weight")
        raw = copy_tables(base)
        for key, value in flatten_dotted(
            {k: v for k, v in entry.items() if k not in ("name", "weight")}
        ).items():
            if not key.startswith(POINT_PREFIXES):
                raise ConfigError(
                    f"{key!r} cannot differ between operating points",
                    where=f"{where}.{key}",
                    fix=f"override keys under {', '.join(p.rstrip('.') for p in POINT_PREFIXES)}",
                )
            set_dotted(raw, key, value, where=f"{where}.{key}")
        built = build(validate(raw, source=where), source=where, cache=cache)
        if built.structure != structure:
            raise ConfigError(
                "an operating point changes the problem's structure (e.g. template.knots)",
                where=where,
                fix="keep the knots and solver settings the same for every point",
            )
        out.append((name, float(weight), built.spec))
    if not out:
        raise ConfigError("operating_points is empty", where=f"{source}: operating_points")
    return tuple(out)


def build_scenarios(
    cfg: Config, source: str, cache: dict, structure, build: Builder, model_of: Builder
) -> tuple:
    """(values, Built) of every combination of the ``[robust]`` model values.

    ``objective`` and ``share`` (operational parameters shared by the scenarios, e.g.
    ``["frequency"]``) are read by :meth:`~templatedesign.config.Built.solve_points`.
    ``build`` builds each scenario's config and ``model_of(cfg, source, cache)`` gives the
    config's model (:mod:`templatedesign.config.files`).
    """
    import itertools

    from ..design.multipoint import ROBUST_OBJECTIVES

    where = f"{source}: robust"
    table = dict(cfg.robust or {})
    objective = table.pop("objective", "nominal")
    if objective not in ROBUST_OBJECTIVES:
        raise ConfigError(
            f"objective = {objective!r} is not one of {list(ROBUST_OBJECTIVES)}",
            where=f"{where}.objective",
        )
    share = table.pop("share", [])
    if not (isinstance(share, list) and all(isinstance(s, str) for s in share)):
        raise ConfigError(
            f"share = {share!r}: need a list of names",
            where=f"{where}.share",
            fix='write e.g. share = ["frequency"]',
        )
    model = model_of(cfg, source, cache)
    ops = [p.name for p in model.parameters if p.operational or p.name == model.time_scale]
    for name in share:
        if name != "frequency" and name not in ops:
            raise ConfigError(
                f"share: {name!r} is not an operational parameter of model {model.name!r}",
                where=f"{where}.share",
                fix=f"use 'frequency' or one of {ops} (hardware is always shared)",
            )
    table = flatten_dotted(table)
    if not table:
        raise ConfigError("[robust] lists no model values", where=where,
                          fix='write e.g. "model.k_phi" = [27.0, 33.0]')  # fmt: skip
    for key, values in table.items():
        if not key.startswith("model."):
            raise ConfigError(
                f"{key!r}: scenarios vary model constants only",
                where=f"{where}.{key}",
                fix='write "model.NAME" = [values]',
            )
        ok = (
            isinstance(values, list)
            and values
            and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in values
            )
        )
        if not ok:
            raise ConfigError(
                f"{key} = {values!r}: need a non-empty list of finite numbers",
                where=f"{where}.{key}",
            )
    check_scenario_count(table, where)
    base = cfg.model_dump(exclude={"operating_points", "robust"}, exclude_unset=True)
    out = []
    for combo in itertools.product(*table.values()):
        values = dict(zip(table, (float(v) for v in combo), strict=True))
        raw = copy_tables(base)
        for key, value in values.items():
            set_dotted(raw, key, value, where=f"{where}.{key}")
        label = ", ".join(f"{k}={v:g}" for k, v in values.items())
        built = build(validate(raw, source=f"{where} ({label})"), source=f"{where} ({label})",
                      cache=cache)  # fmt: skip
        if (
            built.structure != structure
            or built.model.param_names != model_of(cfg, source, cache).param_names
        ):
            raise ConfigError("a scenario changes the problem's structure", where=where)
        out.append((values, built))
    return tuple(out)
