"""The values of a multi-point design: operating points, model scenarios, the result.

(:class:`~templatedesign.design.multipoint.MultiPointProblem` solves them.)
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..cycle.metrics import nested_metrics
from ..errors import DataFormatError
from .result_json import (
    CYCLE_KEY,
    design_document,
    document_from_json,
    jsonable,
    numbers,
    point_fields,
    record_of,
)
from .result_warnings import ResultWarning, warnings_from_dicts
from .results import DesignResult, DesignSpec, SolverStats

__all__ = ["MultiPointResult", "OperatingPoint", "ROBUST_OBJECTIVES", "Scenario"]


@dataclass(frozen=True)
class OperatingPoint:
    """One operating point of a multi-point design.

    Parameters
    ----------
    name : str
        Name in results and tables.
    spec : DesignSpec
        What the point asks for (template, constraint data, output bounds, weights).
    weight : float
        Weight of the point's objective in the sum (>= 0).
    """

    name: str
    spec: DesignSpec
    weight: float = 1.0


@dataclass(frozen=True)
class Scenario:
    """A spread of the model: other values of its constants (manufacturing variance, wear).

    Parameters
    ----------
    values : dict
        What differs from the nominal model, dotted config key -> value (for reports), e.g.
        ``{"model.k_phi": 27.0}``.
    problem : DesignProblem, optional
        The compiled problem of the scenario's model, when a constant baked into the model
        differs (the same parameters and structure as the nominal one); ``None``: the nominal
        problem.
    constants : dict
        Runtime constants of the scenario (changed per solve without a new model).
    """

    values: dict[str, float] = field(default_factory=dict)
    problem: Any = None
    constants: dict[str, float] = field(default_factory=dict)


ROBUST_OBJECTIVES = ("nominal", "worst", "mean")


@dataclass(frozen=True)
class MultiPointResult:
    """Outcome of a multi-point design.

    Attributes
    ----------
    success : bool
        IPOPT converged.
    status : str
        IPOPT's return status.
    message : str
        What happened.
    params : dict
        The shared hardware, name -> value [unit].
    points : list of (str, float, DesignResult)
        Per point its name, weight and result (operational parameters, metrics, active
        constraints and verification of that point).
    solver : dict
        ``iterations``, ``backend`` (what solved the joint NLP: ``"ipopt"``), ``time_s``,
        ``objective`` (weighted sum), ``points``.
    scenarios : list of (dict, list of (str, DesignResult))
        Per model scenario other than the nominal one (robust design): its values and the result
        of every point in it.
    x : ndarray
        The solver's (scaled) decision vector of the whole multi-point NLP.
    lam_g, lam_x : ndarray
        Its multipliers (a warm start; not written to JSON).
    record : dict
        Further keys of the JSON document, added by the command (``model``, ``figures``).
    notes : tuple of ResultWarning
        Warnings of the whole run besides the points' own (:attr:`warnings` lists both).

    Notes
    -----
    :meth:`from_json` reads back every field but ``lam_g`` and ``lam_x`` and the points'
    models and warm starts (see :class:`~templatedesign.design.results.DesignResult`).
    """

    success: bool
    status: str
    message: str
    params: dict[str, float]
    points: list[tuple[str, float, DesignResult]]
    solver: dict[str, Any] = field(default_factory=dict)
    scenarios: list[tuple[dict, list[tuple[str, DesignResult]]]] = field(default_factory=list)
    x: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    lam_g: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    lam_x: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    record: dict[str, Any] = field(default_factory=dict, repr=False)
    notes: tuple[ResultWarning, ...] = ()

    @property
    def ok(self) -> bool:
        """Solved, and every point of every scenario verified (when verified)."""
        rs = [r for _n, _w, r in self.points] + [r for _v, pr in self.scenarios for _n, r in pr]
        return self.success and all(r.ok for r in rs)

    @property
    def warnings(self) -> tuple[ResultWarning, ...]:
        """Every point's warnings (of every scenario), each message led by where it arose."""
        out = [
            ResultWarning(w.code, f"operating point {n}: {w.message}")
            for n, _w, r in self.points
            for w in r.warnings
        ]
        for values, results in self.scenarios:
            label = ", ".join(f"{k} = {v:g}" for k, v in values.items())
            out += [
                ResultWarning(w.code, f"scenario {label}, operating point {n}: {w.message}")
                for n, r in results
                for w in r.warnings
            ]
        return tuple(out) + tuple(w for w in self.notes if w not in out)

    def point(self, name: str) -> DesignResult:
        """The result of the point called ``name``.

        Parameters
        ----------
        name : str
        """
        for n, _w, r in self.points:
            if n == name:
                return r
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """JSON document: top-level hardware ``params`` and ``operating_points``."""
        pts = []
        for name, w, r in self.points:
            ops = {k: v for k, v in r.params.items() if k not in self.params}
            pts.append(
                {
                    "name": name,
                    "weight": w,
                    "params_operational": ops,
                    "metrics": nested_metrics(r.metrics),
                    "active_constraints": r.active_constraints,
                    "constraints": r.constraints,
                    "verification": None if r.verification is None else r.verification.to_dict(),
                    "warnings": [w.to_dict() for w in r.warnings],
                    **({"trajectory": r.record["trajectory"]} if "trajectory" in r.record else {}),
                }
            )
        doc = {
            "status": self.status,
            "success": self.success,
            "message": self.message,
            "params": self.params,
            "operating_points": pts,
            "solver": self.solver,
            "warnings": [w.to_dict() for w in self.warnings],
        }
        if self.scenarios:
            doc["scenarios"] = [
                {
                    "values": values,
                    "points": [
                        {
                            "name": name,
                            "params_operational": {
                                k: v for k, v in r.params.items() if k not in self.params
                            },
                            "metrics": nested_metrics(r.metrics),
                            "active_constraints": r.active_constraints,
                            "verification": None
                            if r.verification is None
                            else r.verification.to_dict(),
                            "warnings": [w.to_dict() for w in r.warnings],
                        }
                        for name, r in results
                    ],
                }
                for values, results in self.scenarios
            ]
        return doc

    def json_document(self) -> dict[str, Any]:
        """The JSON document :meth:`to_json` writes, as a dict (JSON-ready values).

        Returns
        -------
        dict
            :meth:`to_dict`, the :attr:`record` keys, and ``cycle``: the whole document of
            every point's result (``points``, and per scenario ``scenarios``), with its arrays.
        """
        doc = self.to_dict()
        doc.update(self.record)
        doc[CYCLE_KEY] = {
            "points": [design_document(r) for _n, _w, r in self.points],
            "scenarios": [[design_document(r) for _n, r in rs] for _v, rs in self.scenarios],
            "x": np.asarray(self.x),
        }
        return jsonable(doc)

    def to_json(self, indent: int | None = 2) -> str:
        """The JSON document: what ``templatedesign optimize --json`` prints for a config with
        ``[[operating_points]]`` (or ``[robust]``).

        Parameters
        ----------
        indent : int or None
            Indentation of the text (None: one line).
        """
        return json.dumps(self.json_document(), indent=indent)

    @classmethod
    def from_json(cls, text_or_path: str | Path | Mapping[str, Any]) -> MultiPointResult:
        """The result of a multi-point JSON document (:meth:`to_json`, ``optimize --json``).

        Parameters
        ----------
        text_or_path : str, Path or mapping
            The JSON text (a string starting with ``{``), the path of a file holding it, or
            the parsed document.

        Returns
        -------
        MultiPointResult
            A document without its ``cycle`` block reads back each point from its
            ``operating_points`` entry (no trajectories, the run's ``solver``).

        Raises
        ------
        templatedesign.errors.DataFormatError
            If the file cannot be read or is not a multi-point result's JSON.
        """
        doc = document_from_json(text_or_path)
        if "operating_points" not in doc:
            raise DataFormatError(
                "this document is a single-point result (no operating_points)",
                where="operating_points",
                fix="read it with templatedesign.DesignResult.from_json",
            )
        cycle = doc.get(CYCLE_KEY) or {}
        shared = numbers(doc["params"])

        def point(entry, full) -> DesignResult:
            if full is not None:
                return DesignResult.from_json(full)
            fields_ = point_fields({**doc, **entry, CYCLE_KEY: {}})
            fields_["params"] = {**shared, **numbers(entry.get("params_operational"))}
            return DesignResult(**fields_, solver=SolverStats.from_dict(doc.get("solver") or {}))

        fulls = list(cycle.get("points") or [])
        points = [
            (e["name"], float(e.get("weight", 1.0)), point(e, fulls[i] if i < len(fulls) else None))
            for i, e in enumerate(doc["operating_points"])
        ]
        scen_full = list(cycle.get("scenarios") or [])
        scenarios = []
        for i, s in enumerate(doc.get("scenarios") or []):
            full = scen_full[i] if i < len(scen_full) else []
            scenarios.append(
                (
                    numbers(s.get("values")),
                    [
                        (e["name"], point(e, full[j] if j < len(full) else None))
                        for j, e in enumerate(s.get("points") or [])
                    ],
                )
            )
        res = cls(
            success=bool(doc.get("success", False)),
            status=str(doc.get("status", "")),
            message=str(doc.get("message", "")),
            params=shared,
            points=points,
            solver=dict(doc.get("solver") or {}),
            scenarios=scenarios,
            x=np.asarray(cycle.get("x") or [], dtype=float),
            record=record_of(doc),
        )
        own = set(res.warnings)
        notes = tuple(w for w in warnings_from_dicts(doc.get("warnings")) if w not in own)
        return replace(res, notes=notes)
