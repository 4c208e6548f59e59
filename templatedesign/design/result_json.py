"""The JSON document of a design result, written and read back (``optimize --json``).

:meth:`DesignResult.to_json <templatedesign.design.results.DesignResult.to_json>` writes the
document that ``optimize --json`` prints; :meth:`DesignResult.from_json
<templatedesign.design.results.DesignResult.from_json>` reads it back (from the text or a file).
The DESIGN §5 keys are joined by the keys the command adds (``model``, ``formulation``,
``requested``, ``template``, ``figures``; kept in the result's ``record``) and by ``cycle``: the
predicted, original and simulated cycles as arrays and the solver's decision vector, so a result
read back plots as the one written. Non-finite numbers are written as ``null`` and read back as
NaN. What JSON cannot hold is not read back: the model object and the warm start.

This module holds the conversions; the classes call them.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..cycle.metrics import flat_metrics
from ..errors import DataFormatError
from ..verify.verification import PHASE_TOLERANCE_DEG, Verification
from .result_warnings import warnings_from_dicts

__all__ = [
    "CYCLE_KEY",
    "arrays_from_json",
    "document_from_json",
    "jsonable",
    "number",
    "numbers",
    "verification_from_dict",
]

#: Key of the document's block of arrays (predicted, original, simulated cycles, decision vector).
CYCLE_KEY = "cycle"


def jsonable(obj: Any) -> Any:
    """``obj`` with NumPy scalars and arrays as Python values and non-finite floats as ``None``.

    Parameters
    ----------
    obj : Any
        Mappings, sequences, arrays and scalars, nested.
    """
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def number(v: Any) -> Any:
    """A number read from JSON: ``None`` (a non-finite number written) as NaN, else ``v``."""
    return float("nan") if v is None else v


def numbers(d: Mapping[str, Any] | None) -> dict[str, Any]:
    """A mapping of numbers read from JSON, ``None`` values as NaN (nested mappings kept)."""
    out: dict[str, Any] = {}
    for k, v in (d or {}).items():
        out[k] = numbers(v) if isinstance(v, Mapping) else number(v)
    return out


def arrays_from_json(obj: Any) -> Any:
    """A block of arrays read back: lists as float arrays, numbers as NumPy floats, nested.

    Parameters
    ----------
    obj : Any
        A mapping of lists (of lists) and numbers, as :func:`jsonable` wrote it.
    """
    if isinstance(obj, Mapping):
        return {k: arrays_from_json(v) for k, v in obj.items()}
    if isinstance(obj, list):
        if any(isinstance(v, str) for v in obj):
            return list(obj)  # names
        return np.asarray(obj, dtype=float)
    if obj is None or isinstance(obj, (int, float)):
        return np.float64(number(obj))
    return obj


def document_from_json(text_or_path: str | Path | Mapping[str, Any]) -> dict[str, Any]:
    """The JSON document in ``text_or_path``: JSON text, a path to a file of it, or the dict.

    Parameters
    ----------
    text_or_path : str, Path or mapping
        A string that starts with ``{`` is the document's text; any other string or a
        :class:`~pathlib.Path` names a file holding it (``optimize --json > design.json``).

    Raises
    ------
    DataFormatError
        If the file cannot be read or the text is not one JSON object.
    """
    if isinstance(text_or_path, Mapping):
        return dict(text_or_path)
    where = "the JSON text"
    if isinstance(text_or_path, Path) or not str(text_or_path).lstrip().startswith("{"):
        where = str(text_or_path)
        try:
            text = Path(text_or_path).read_text(encoding="utf-8")
        except OSError as exc:
            raise DataFormatError(
                f"cannot read the result file ({exc.strerror or exc})",
                where=where,
                fix="give the path of a file written by `templatedesign optimize --json`, "
                "or the JSON text itself",
            ) from None
    else:
        text = str(text_or_path)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataFormatError(
            f"not a JSON document: {exc.msg} at line {exc.lineno}, column {exc.colno}",
            where=where,
            fix="give the output of `templatedesign optimize --json` (stdout only)",
        ) from None
    if not isinstance(doc, dict) or "params" not in doc:
        raise DataFormatError(
            "not a design result: a JSON object with 'params' is expected",
            where=where,
            fix="give the output of `templatedesign optimize --json`",
        )
    return doc


def verification_from_dict(
    d: Mapping[str, Any] | None,
    trajectory: Mapping[str, Any] | None = None,
    predicted: Mapping[str, Any] | None = None,
) -> Verification | None:
    """The :class:`~templatedesign.verify.verification.Verification` of its JSON form.

    Parameters
    ----------
    d : mapping or None
        The document's ``verification`` (``Verification.to_dict()``).
    trajectory : mapping, optional
        The simulated cycle (arrays), from the document's ``cycle`` block.
    predicted : mapping, optional
        The predicted cycle (arrays; its ``t`` and ``q`` are kept), from the same block.
    """
    if d is None:
        return None
    return Verification(
        ok=bool(d["ok"]),
        converged=bool(d["converged"]),
        tolerance=number(d["tolerance"]),
        relative_errors=numbers(d.get("relative_errors")),
        predicted=numbers(d.get("predicted")),
        simulated=numbers(d.get("simulated")),
        residual=number(d.get("periodicity_residual")),
        message=str(d.get("message", "")),
        simulated_metrics=numbers(d.get("simulated_metrics")),
        trajectory=dict(trajectory or {}),
        floquet_multiplier=number(d.get("floquet_multiplier")),
        phase_errors_deg=numbers(d.get("phase_errors_deg")),
        phases_deg=numbers(d.get("phases_deg")),
        phase_tolerance_deg=number(d.get("phase_tolerance_deg", PHASE_TOLERANCE_DEG)),
        scales=numbers(d.get("scales")),
        tolerances=numbers(d.get("tolerances")),
        coordinates=tuple(str(c) for c in d.get("coordinates") or ()),
        coordinate_units=tuple(str(c) for c in d.get("coordinate_units") or ()),
        predicted_trajectory={k: predicted[k] for k in ("t", "q") if k in (predicted or {})},
    )


def cycle_block(result) -> dict[str, Any]:
    """The arrays of a :class:`DesignResult` the §5 keys leave out (the document's ``cycle``).

    Parameters
    ----------
    result : DesignResult

    Returns
    -------
    dict
        ``trajectory``, ``initial_trajectory`` (predicted cycles), ``simulated`` (the
        verification's cycle), ``simulated_metrics``, ``x`` (the decision vector).
    """
    v = result.verification
    block: dict[str, Any] = {
        "trajectory": result.trajectory,
        "initial_trajectory": result.initial_trajectory,
        "simulated": {} if v is None else v.trajectory,
        "simulated_metrics": {} if v is None else v.simulated_metrics,
        "x": np.asarray(result.x),
    }
    return block


def design_document(result) -> dict[str, Any]:
    """The whole JSON document of a :class:`DesignResult` (what ``optimize --json`` prints).

    Parameters
    ----------
    result : DesignResult

    Returns
    -------
    dict
        ``result.to_dict()``, then ``model`` and ``coordinates`` (the names of the columns
        of ``q``; when the result knows its model), the result's
        ``record`` (the keys its command added), then :data:`CYCLE_KEY`; JSON-ready.
    """
    doc = result.to_dict()
    model = getattr(result, "model", None)
    if model is not None and "model" not in result.record:
        doc["model"] = model.name
    if model is not None and "coordinates" not in result.record:
        doc["coordinates"] = list(model.coordinate_names)  # the columns of q and dq
    doc.update(result.record)
    doc[CYCLE_KEY] = cycle_block(result)
    return jsonable(doc)


#: Keys of a design document that are not in its result's ``record``.
RESULT_KEYS = frozenset(
    {
        "status", "success", "message", "params", "metrics", "initial_params",
        "initial_metrics", "active_constraints", "constraints", "solver", "verification",
        "warnings", "operating_points", "scenarios", CYCLE_KEY,
    }
)  # fmt: skip


def _cli_trajectory(doc_trajectory: Mapping[str, Any]) -> dict[str, Any]:
    """The predicted cycle of a document's ``trajectory`` (``optimize --json --trajectory``)."""
    q = doc_trajectory.get("q", {})
    out: dict[str, Any] = {
        "t": np.asarray(doc_trajectory.get("t", []), dtype=float),
        "q": np.column_stack([np.asarray(v, dtype=float) for v in q.values()]),
        "dq": np.column_stack(
            [np.asarray(v, dtype=float) for v in doc_trajectory.get("dq", {}).values()]
        ),
    }
    if doc_trajectory.get("u"):
        out["u"] = np.column_stack(
            [np.asarray(v, dtype=float) for v in doc_trajectory["u"].values()]
        )
    if "period" in doc_trajectory:
        out["period"] = np.float64(number(doc_trajectory["period"]))
    return out


def point_fields(doc: Mapping[str, Any], cycle: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The fields of a :class:`DesignResult` in a design document (all but ``solver``, ``model``,
    ``warm_start`` and ``record``), the arrays from ``cycle``.

    Parameters
    ----------
    doc : mapping
        A design document (or one point's entry of a multi-point document).
    cycle : mapping, optional
        Its :data:`CYCLE_KEY` block (default ``doc["cycle"]``).
    """
    raw = dict(doc.get(CYCLE_KEY) or {}) if cycle is None else dict(cycle)
    metrics_sim = raw.pop("simulated_metrics", None)
    cycle = arrays_from_json(raw)
    trajectory = cycle.get("trajectory")
    if not trajectory and isinstance(doc.get("trajectory"), Mapping):
        trajectory = _cli_trajectory(doc["trajectory"])
    verification = verification_from_dict(
        doc.get("verification"), cycle.get("simulated"), trajectory
    )
    if verification is not None and metrics_sim:
        verification = replace(verification, simulated_metrics=numbers(metrics_sim))
    return {
        "success": bool(doc.get("success", False)),
        "status": str(doc.get("status", "")),
        "message": str(doc.get("message", "")),
        "params": numbers(doc.get("params")),
        "metrics": numbers(flat_metrics(doc.get("metrics", {}))),
        "initial_params": numbers(doc.get("initial_params")),
        "initial_metrics": numbers(flat_metrics(doc.get("initial_metrics", {}))),
        "active_constraints": list(doc.get("active_constraints", [])),
        "constraints": numbers(doc.get("constraints")),
        "verification": verification,
        "trajectory": dict(trajectory or {}),
        "initial_trajectory": dict(cycle.get("initial_trajectory") or {}),
        "x": np.asarray(cycle.get("x", np.zeros(0)), dtype=float).reshape(-1),
        "warnings": warnings_from_dicts(doc.get("warnings")),
    }


def record_of(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The keys of a document its command added (``model``, ``formulation``, ...)."""
    return {k: v for k, v in doc.items() if k not in RESULT_KEYS}


def stats_fields(d: Mapping[str, Any], names: set[str]) -> dict[str, Any]:
    """The fields of a :class:`SolverStats` in a JSON ``solver`` object (others in ``extra``).

    Parameters
    ----------
    d : mapping
        The ``solver`` object.
    names : set of str
        The fields of ``SolverStats`` but ``extra``.
    """
    nan = float("nan")
    out: dict[str, Any] = {
        "iterations": 0, "time_s": nan, "wall_time_s": nan, "objective": nan, "hessian": "",
        "return_status": "", "starts": 0, "succeeded_starts": 0, "build_time_s": nan,
        "peak_formulation": "", "displacement_constraint": "", "knots": 0,
    }  # fmt: skip
    for k, v in d.items():
        if k in names:
            out[k] = number(v) if k in ("time_s", "wall_time_s", "build_time_s", "objective") else v
    out["extra"] = {k: v for k, v in d.items() if k not in names}
    return out
