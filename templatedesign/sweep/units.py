"""Units of the columns of a sweep's results table.

Every column of a results file carries its unit in the Parquet schema's field metadata (key
``unit``): ``pyarrow.parquet.read_schema(path).field("metric.mean_lift_mg").metadata ==
{b"unit": b"mg"}``. A dimensionless number has the unit ``-``; a column that holds no quantity
(text, yes/no: ``status``, ``message``, ``ok``) has the empty unit ``""``.

A unit comes from the column's name where the name says it (``time.solve_s``, the DESIGN §5 metrics,
``constraints.min_lift_mg``), else from the models of the sweep's cases (a parameter's, a model
constant's, an output's declared unit).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "UNIT_KEY",
    "column_unit",
    "column_units",
    "model_units",
    "case_units",
    "read_units",
    "unit_from_name",
    "with_units",
]

#: Key of a Parquet field's metadata that holds the column's unit.
UNIT_KEY = b"unit"

#: Columns that hold no quantity.
_TEXT = {
    "case_id",
    "status",
    "success",
    "ok",
    "message",
    "formulation",
    "backend",
    "active_constraints",
    "warnings",
    "traceback",
    "worker",
    "finished_at",
    "solver_compiled",
}
#: Dimensionless numbers.
_PLAIN = {"case_index", "objective", "iterations", "objective_group"}
#: Units said by the end of a name (``..._mg``), longest first.
_SUFFIXES = (
    ("_mg_per_mN", "mg/mN"),
    ("_mNmm", "mN mm"),
    ("_hz", "Hz"),
    ("_Hz", "Hz"),
    ("_mg", "mg"),
    ("_mN", "mN"),
    ("_mW", "mW"),
    ("_mm2", "mm^2"),
    ("_mm", "mm"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_ms", "ms"),
    ("_s", "s"),
    ("_V", "V"),
)
_BRACKET = re.compile(r"\[([^\]]*)\]\s*$")
_PREFIX = re.compile(r"^(?:scenario\.\d+\.)?point\.[^.]+\.")


def unit_from_name(name: str) -> str | None:
    """The unit the end of a (dotted) name says (``lift_mg`` -> ``mg``), else None."""
    last = name.rsplit(".", 1)[-1]
    for suffix, unit in _SUFFIXES:
        if last.endswith(suffix) and len(last) > len(suffix):
            return unit
    return None


def _label_unit(label: str) -> str | None:
    m = _BRACKET.search(label)
    return (m.group(1) or "-") if m else None


def column_unit(name: str, known: Mapping[str, str] | None = None) -> str | None:
    """The unit of one column of a results table, ``None`` when it cannot be told.

    Parameters
    ----------
    name : str
        Column name (``metric.mean_lift_mg``, ``input.model.k_phi``, ``param.tau1``, ...).
    known : mapping, optional
        Units the models of the sweep give (:func:`model_units`), by column name.

    Returns
    -------
    str or None
        The unit (``-`` dimensionless, ``""`` not a quantity).
    """
    from ..present.html import METRIC_LABELS, metric_label

    known = known or {}
    if name in known:
        return known[name]
    if name in _TEXT or name.startswith(("version.", "verify.")) and not name.endswith("_error"):
        return ""
    if name in _PLAIN or name.endswith("_error"):
        return "-"
    if name.startswith("time."):
        return "s"
    tail = _PREFIX.sub("", name)
    if tail != name:  # a point's or a scenario's column: the unit of the plain column
        if tail in known:
            return known[tail]
        return column_unit(tail, known) if tail not in ("active_constraints",) else ""
    if name.startswith("metric."):
        key = name.removeprefix("metric.")
        if key in METRIC_LABELS or key.startswith("actuators."):
            unit = _label_unit(metric_label(key))
            if unit:
                return unit
        return unit_from_name(key)
    if name.startswith("input."):
        key = name.removeprefix("input.")
        if key.startswith("weights."):
            if key == "weights.frequency_target_hz":
                return "Hz"
            if key.startswith("weights.pull.") and key.endswith(".target"):
                return known.get(f"param.{key.split('.')[2]}")
            return "-"
        if key.startswith("solver.") or key in ("preset", "model_factory", "formulation"):
            return unit_from_name(key) or ("-" if key.startswith("solver.") else "")
        if key == "template.knots" or key.startswith("verify."):
            return unit_from_name(key) or "-"
        return unit_from_name(key)
    return unit_from_name(name)


def column_units(names: Iterable[str], known: Mapping[str, str] | None = None) -> dict[str, str]:
    """:func:`column_unit` of each column; a column whose unit cannot be told gets ``?``."""
    out = {}
    for n in names:
        unit = column_unit(n, known)
        out[n] = "?" if unit is None else unit
    return out


def model_units(model: Any) -> dict[str, str]:
    """Units of the columns that a model's cases fill, by column name (parameters, constants,
    outputs, the model's metrics and constraint data)."""
    from ..cycle.metrics import metric_rows

    def unit(u: str | None) -> str:
        return u or "-"

    out: dict[str, str] = {}
    for p in model.parameters:
        u = unit(p.unit)
        out[f"param.{p.name}"] = u
        for where in ("initial", "fixed"):
            out[f"input.{where}.{p.name}"] = u
        out[f"input.weights.pull.{p.name}.target"] = u
    for c in model.constants:
        out[f"input.model.{c.name}"] = unit(c.unit)
    for d in getattr(model, "constraint_data", ()):
        out[f"input.constraints.{d.name}"] = unit(d.unit)
    for name, o in model.outputs.items():
        for bound in ("min_mean", "max_mean", "max_peak", "min_value", "max_value"):
            out[f"input.outputs.{name}.{bound}"] = unit(o.unit)
        out[f"input.weights.outputs.{name}"] = "-"
    for key, label in metric_rows(model):
        u = _label_unit(label)
        if u:
            out[f"metric.{key}"] = u
    for c in model.coordinates:
        out[f"metric.amplitude_{c.name}"] = unit(c.unit)
    return out


def case_units(cases: Iterable[Any]) -> dict[str, str]:
    """Units from the models of a sweep's cases (each distinct model built once).

    A column two models give different units is left to the name (or ``?``).
    """
    from ..config.files import check
    from ..config.schema import validate
    from ..errors import UserInputError

    out: dict[str, str] = {}
    clash: set[str] = set()
    seen: set[tuple[Any, ...]] = set()
    cache: dict = {}
    for case in cases:
        raw = case.raw if hasattr(case, "raw") else case["raw"]
        options = sorted((k, v) for k, v in raw.get("model", {}).items() if isinstance(v, str))
        key = (raw.get("model_factory"), raw.get("preset"), tuple(options))
        if key in seen:
            continue
        seen.add(key)
        try:
            model, _ = check(validate(raw, source="sweep case"), source="sweep case", cache=cache)
        except UserInputError:  # the case fails with its own message when it runs
            continue
        for col, u in model_units(model).items():
            if out.get(col, u) != u:
                clash.add(col)
            out.setdefault(col, u)
    return {k: v for k, v in out.items() if k not in clash}


def read_units(path: str | Path) -> dict[str, str]:
    """The units recorded in a results file's Parquet schema, by column (empty if none)."""
    import pyarrow.parquet as pq

    try:
        schema = pq.read_schema(path)
    except (OSError, ValueError):
        return {}
    out = {}
    for field in schema:
        meta = field.metadata or {}
        if UNIT_KEY in meta:
            out[field.name] = meta[UNIT_KEY].decode()
    return out


def with_units(schema: Any, known: Mapping[str, str] | None = None) -> Any:
    """A pyarrow schema with each field's unit in its metadata (``{b"unit": ...}``)."""
    import pyarrow as pa

    units = column_units(schema.names, known)
    return pa.schema(
        [f.with_metadata({**(f.metadata or {}), UNIT_KEY: units[f.name].encode()}) for f in schema]
    )
