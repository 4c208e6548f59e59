"""The values of a multi-point design: operating points, model scenarios, the result.

(:class:`~templatedesign.design.multipoint.MultiPointProblem` solves them.)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..cycle.metrics import nested_metrics
from .result_warnings import ResultWarning
from .results import DesignResult, DesignSpec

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
        ``iterations``, ``time_s``, ``objective`` (weighted sum), ``points``.
    scenarios : list of (dict, list of (str, DesignResult))
        Per model scenario other than the nominal one (robust design): its values and the result
        of every point in it.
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
        return tuple(out)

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
