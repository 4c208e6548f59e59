"""Solving the design problem: IPOPT via CasADi, results, verification by simulation.

:class:`DesignProblem` compiles the NLP once for a model and a :class:`~.problem.Structure` and
solves it for any :class:`DesignSpec` (template, weights, constraint data, bounds, runtime
constants) without rebuilding. :func:`optimize_design` is the one-call entry point.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .declarations import ConstraintData
from .errors import ConfigError, UserInputError
from .family import OutputBounds
from .feasibility import check_linear_feasibility
from .fourier import FourierSeries, phase_difference_deg
from .metrics import cycle_metrics, verification_keys
from .model import Model
from .problem import DesignNLP, Structure, Weights, data_declarations, family_options
from .simulate import PeriodicDrive, periodic_steady_state
from .template import Template

__all__ = [
    "DesignProblem",
    "DesignResult",
    "DesignSpec",
    "InfeasibleDesignError",
    "PreparedSolve",
    "Verification",
    "optimize_design",
    "verify_design",
    "versions",
    "VERIFY_TOLERANCE",
]

VERIFY_TOLERANCE = 0.05
#: Largest phase error of a coordinate's fundamental in a verified design [deg].
PHASE_TOLERANCE_DEG = 3.0
#: Constraint data that bound the time scale instead of building rows, and the dimensionless
#: transmission nonlinearity limit folded into ``tau2_max_ratio``.
EXTRA_DATA = (
    ConstraintData("frequency_min_hz", 0.0, "Hz", positive=True, description="min cycle frequency"),
    ConstraintData("frequency_max_hz", 0.0, "Hz", positive=True, description="max cycle frequency"),
    ConstraintData(
        "tau2_max_epsilon", 0.0, lower=0.0, description="tau2 qact_max^2 / tau1, dimensionless"
    ),
)
#: A passive coordinate departing from the template by more than this share of its amplitude is
#: noted in the result's message.
TEMPLATE_DEVIATION_NOTE = 0.25
#: An orbit counts as attracting when its largest Floquet multiplier is below this (1 minus a
#: margin for the integrator's own numerical damping, so an undamped orbit is not passed).
ATTRACTING = 1.0 - 1e-3
_HIDDEN_CONSTRAINTS = {"underactuation", "peak_force"}


def versions() -> dict[str, str]:
    """Library, CasADi, IPOPT (as bundled with CasADi) and NumPy versions of this run."""
    import platform

    import casadi

    from . import __version__

    return {
        "templatedesign": __version__,
        "casadi": casadi.__version__,
        "ipopt": f"bundled with casadi {casadi.__version__} (linear solver mumps)",
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


class InfeasibleDesignError(UserInputError):
    """The linear constraints and bounds admit no design."""


@dataclass(frozen=True)
class DesignSpec:
    """Everything one solve needs besides the compiled structure.

    Parameters
    ----------
    template : Template
        Target cycle; its columns are matched to the model's coordinates by name, and a template
        with another number of knots is resampled periodically to the structure's.
    weights : Weights
        Objective weights.
    data : mapping
        Constraint data by name (``min_lift_mg``, ``tau2_max_ratio``, ``density_min``,
        ``density_max``, ``ar_min``, ``ar_max``, ``frequency_min_hz``, ``frequency_max_hz``).
    bounds : mapping
        Parameter name -> (lower, upper) overriding the model's bounds [unit].
    fixed : mapping
        Parameter name -> value held fixed [unit].
    constants : mapping
        Runtime constant name -> value (e.g. ``k_phi``).
    initial : mapping
        Parameter name -> starting value (default: the model's initial design); a value outside
        the bounds is moved onto the nearest bound.
    outputs : mapping
        Output name -> :class:`~templatedesign.family.OutputBounds` (``min_mean``, ``max_mean``,
        ``max_peak`` in the output's unit), exact rows of the NLP.
    """

    template: Template
    weights: Weights = field(default_factory=Weights)
    data: Mapping[str, float] = field(default_factory=dict)
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    fixed: Mapping[str, float] = field(default_factory=dict)
    constants: Mapping[str, float] = field(default_factory=dict)
    initial: Mapping[str, float] = field(default_factory=dict)
    outputs: Mapping[str, OutputBounds] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, b in self.outputs.items():
            if not isinstance(b, OutputBounds):
                raise ConfigError(
                    f"outputs[{name!r}] is a {type(b).__name__}, not OutputBounds",
                    where=f"outputs.{name}",
                    fix="write DesignSpec(outputs={'thrust': OutputBounds(min_mean=20.0)})",
                )


@dataclass(frozen=True)
class PreparedSolve:
    """A specification made ready for one solve (:meth:`DesignProblem.prepare`).

    Attributes
    ----------
    spec : DesignSpec
        The specification, resampled to the structure's knots.
    nlp : DesignNLP
        The compiled NLP with the rows the output bounds need.
    data : dict
        Constraint data of the solve.
    outputs : dict
        Output bounds (the family's spellings translated).
    theta : ndarray
        Solver parameters.
    lbg, ubg : ndarray
        Constraint bounds of the solve.
    output_scale : ndarray
        Objective scale of each output [unit].
    """

    spec: DesignSpec
    nlp: DesignNLP
    data: dict[str, float]
    outputs: dict[str, OutputBounds]
    theta: np.ndarray | None
    lbg: np.ndarray | None
    ubg: np.ndarray | None
    output_scale: np.ndarray | None


@dataclass(frozen=True)
class Verification:
    """Simulation of the optimal actuator force against the optimiser's prediction.

    Attributes
    ----------
    ok : bool
        The simulation converged to a periodic orbit that attracts nearby motions and every
        relative error is within ``tolerance``.
    converged : bool
        The shooting method found a periodic orbit.
    tolerance : float
        Largest acceptable relative error.
    relative_errors : dict
        |simulated - predicted| / |predicted| per compared metric.
    predicted, simulated : dict
        The compared metrics.
    residual : float
        Periodicity residual max |x(T) - x(0)| of the simulated orbit.
    message : str
        What the comparison found and, on failure, what to try.
    simulated_metrics : dict
        All cycle metrics of the simulated steady state (same names as ``DesignResult.metrics``).
    trajectory : dict of ndarray
        The simulated cycle: ``t`` [ms], ``q``, ``dq``, ``u`` [mN], ``outputs``.
    floquet_multiplier : float
        Largest modulus of the orbit's Floquet multipliers (below 1: the orbit is attracting).
    phase_errors_deg : dict
        Per coordinate: phase of the simulated fundamental minus the predicted one [deg].
    phases_deg : dict
        Per coordinate: phase of the fundamental of the ``template``, the ``predicted`` and the
        ``simulated`` motion [deg] (sine convention, A sin(2 pi t / T + phase)).
    phase_tolerance_deg : float
        Largest acceptable phase error [deg].
    """

    ok: bool
    converged: bool
    tolerance: float
    relative_errors: dict[str, float]
    predicted: dict[str, float]
    simulated: dict[str, float]
    residual: float
    message: str
    simulated_metrics: dict[str, float] = field(default_factory=dict)
    trajectory: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    floquet_multiplier: float = float("nan")
    phase_errors_deg: dict[str, float] = field(default_factory=dict)
    phases_deg: dict[str, dict[str, float]] = field(default_factory=dict)
    phase_tolerance_deg: float = PHASE_TOLERANCE_DEG

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "ok": self.ok,
            "converged": self.converged,
            "floquet_multiplier": self.floquet_multiplier,
            "tolerance": self.tolerance,
            "relative_errors": self.relative_errors,
            "phase_errors_deg": self.phase_errors_deg,
            "phase_tolerance_deg": self.phase_tolerance_deg,
            "phases_deg": self.phases_deg,
            "predicted": self.predicted,
            "simulated": self.simulated,
            "periodicity_residual": self.residual,
            "message": self.message,
        }


@dataclass(frozen=True)
class DesignResult:
    """Outcome of a design optimisation.

    Attributes
    ----------
    success : bool
        IPOPT converged (to tolerance or acceptable level).
    status : str
        IPOPT's return status.
    message : str
        What happened and, on failure, what to try.
    params : dict
        Optimal design, name -> value [unit].
    metrics : dict
        Predicted cycle metrics of the optimal design (see :func:`~.metrics.cycle_metrics`).
    initial_params, initial_metrics : dict
        The reference design and its metrics on the same template.
    active_constraints : list of str
        Names of active constraints and bounds (``bound:<name>_min|max``).
    constraints : dict
        Per named constraint: ``active``, ``slack`` (distance to the nearest bound) and
        ``multiplier``; ``actuator_displacement`` also has ``exact_mm``, ``series_mm``,
        ``limit_mm`` and ``form``.
    solver : dict
        ``iterations``, ``time_s``, ``objective``, ``hessian``, ``starts`` and multi-start info.
    verification : Verification or None
    trajectory : dict of ndarray
        Predicted cycle: ``t`` [ms], ``q``, ``dq``, ``u`` [mN], ``v`` [mm/ms], ``outputs``.
    initial_trajectory : dict of ndarray
        The same for the reference design.
    x : ndarray
        The solver's (scaled) decision vector at the solution: design / scale, perturbation
        Delta / 0.1, peak-force slacks.
    """

    success: bool
    status: str
    message: str
    params: dict[str, float]
    metrics: dict[str, float]
    initial_params: dict[str, float]
    initial_metrics: dict[str, float]
    active_constraints: list[str]
    constraints: dict[str, dict[str, Any]]
    solver: dict[str, Any]
    verification: Verification | None
    trajectory: dict[str, Any] = field(repr=False)
    initial_trajectory: dict[str, Any] = field(repr=False)
    x: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    @property
    def ok(self) -> bool:
        """Solved and, if verified, verified."""
        return self.success and (self.verification is None or self.verification.ok)

    def to_dict(self) -> dict[str, Any]:
        """The DESIGN §5 JSON document."""
        return {
            "status": self.status,
            "success": self.success,
            "message": self.message,
            "params": self.params,
            "metrics": self.metrics,
            "initial_params": self.initial_params,
            "initial_metrics": self.initial_metrics,
            "active_constraints": self.active_constraints,
            "constraints": self.constraints,
            "solver": self.solver,
            "verification": None if self.verification is None else self.verification.to_dict(),
        }


class DesignProblem:
    """A compiled design problem, solved many times with different specifications.

    Parameters
    ----------
    model : Model
        The robot model.
    structure : Structure
        Structural options (knots, Hessian, formulations).
    """

    def __init__(self, model: Model, structure: Structure | None = None) -> None:
        t0 = time.perf_counter()
        self.model = model
        self.structure = structure or Structure()
        self.nlp = DesignNLP(model, self.structure)
        #: compiled NLPs by structure (a solve that bounds another output adds its rows)
        self._nlps: dict[Structure, DesignNLP] = {self.structure: self.nlp}
        self.build_time_s = time.perf_counter() - t0
        self._last: np.ndarray | None = None
        # multipliers of recent solutions (by identity of their x), for warm starts
        self._duals: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, DesignNLP]] = {}
        self._warm: dict[int, Any] = {}  # IPOPT warm-start solvers by NLP (built on demand)

    # ------------------------------------------------------------------ inputs
    def known_data(self) -> set[str]:
        """Constraint data names a solve of this problem accepts."""
        return known_data(self.model, self.structure)

    def _data(self, spec: DesignSpec) -> dict[str, float]:
        check_data(self.model, self.structure, spec.data)
        data = dict(self.model.metadata.get("constraints", {}))
        data.update(spec.data)
        for lo_key in [k for k in data if k.endswith("_min")]:
            hi_key = lo_key[:-4] + "_max"
            if hi_key in data and data[lo_key] > data[hi_key]:
                raise ConfigError(
                    f"{lo_key} = {data[lo_key]} is above {hi_key} = {data[hi_key]}",
                    where="constraints",
                    fix="swap or correct the limits",
                )
        return data

    def _tau2_ratio(self, data: dict[str, float], spec: DesignSpec) -> None:
        """Fold the dimensionless limit tau2_max_epsilon into tau2_max_ratio; warn on stiff ones.

        epsilon = tau2 qact_max^2 / tau1 is the relative rise of the transmission ratio
        D tau = tau1 + tau2 x^2 at full actuator stroke.
        """
        m = self.model
        xmax = [
            m.actuator_of(i).max_displacement
            for i in m.actuated_indices
            if isinstance(m.actuator_of(i).transmission.tau2, str)
            and m.actuator_of(i).transmission.tau2 in m.param_names
        ]
        xmax = [x for x in xmax if math.isfinite(x)]
        eps = data.pop("tau2_max_epsilon", None)
        if eps is not None:
            if eps < 0:
                raise ConfigError(
                    f"tau2_max_epsilon = {eps} is negative", where="constraints.tau2_max_epsilon"
                )
            if xmax:
                limit = eps / max(xmax) ** 2
                data["tau2_max_ratio"] = min(data.get("tau2_max_ratio", limit), limit)
        if "tau2_max_ratio" in spec.data and xmax:
            implied = float(spec.data["tau2_max_ratio"]) * max(xmax) ** 2
            if implied > 1.0:
                warnings.warn(
                    f"tau2_max_ratio = {spec.data['tau2_max_ratio']} [1/mm^2] lets the "
                    f"transmission ratio rise by {implied:.0%} at full actuator stroke "
                    f"({max(xmax):g} mm): a strongly stiffening transmission, outside the range "
                    "where the truncated series of the model holds; consider "
                    "constraints.tau2_max_epsilon (dimensionless, e.g. 0.5)",
                    UserWarning,
                    stacklevel=3,
                )

    def requested(self, spec: DesignSpec) -> dict[str, Any]:
        """The constraint data and output bounds a solve of ``spec`` uses (for reports).

        Parameters
        ----------
        spec : DesignSpec
            The specification of a solve.

        Returns
        -------
        dict
            Constraint data by name, and ``outputs`` (name -> bounds) when any are set.
        """
        prep = self.prepare(spec, with_theta=False)
        out: dict[str, Any] = {k: v for k, v in prep.data.items() if k != "min_lift_alpha"}
        if prep.outputs:
            out["outputs"] = {
                n: {k: v for k, v in vars(b).items() if v is not None}
                for n, b in prep.outputs.items()
            }
        return out

    def _nlp_for(self, outputs: Mapping[str, OutputBounds]) -> DesignNLP:
        """The NLP with rows for ``outputs`` (built once per set of output rows)."""
        rows = {(n, k) for n, b in outputs.items() for k in b.rows}
        st = self.structure
        if not rows <= set(st.outputs):
            st = st.with_outputs(rows)
        if st not in self._nlps:
            t0 = time.perf_counter()
            self._nlps[st] = DesignNLP(self.model, st)
            self.build_time_s += time.perf_counter() - t0
        return self._nlps[st]

    def prepare(self, spec: DesignSpec, *, with_theta: bool = True) -> PreparedSolve:
        """Data, output bounds, the NLP with their rows, and the solver parameters of ``spec``.

        Parameters
        ----------
        spec : DesignSpec
            The specification of a solve.
        with_theta : bool
            Also compute the solver parameters and constraint bounds (else only the data,
            output bounds and NLP).

        Returns
        -------
        PreparedSolve
        """
        m = self.model
        if spec.template.knots != self.structure.knots:
            spec = replace(spec, template=spec.template.resampled(self.structure.knots))
        data = self._data(spec)
        self._tau2_ratio(data, spec)
        opts = family_options(m, self.structure)
        for name in spec.outputs:
            if name not in m.output_exprs:
                raise ConfigError(
                    f"model {m.name!r} has no output {name!r}",
                    where=f"outputs.{name}",
                    fix=f"use one of {list(m.output_exprs) or 'none: declare one with builder.output'}",
                )
        data, outputs = m.family.translate(m, data, dict(spec.outputs), opts)
        nlp = self._nlp_for(outputs)
        if not with_theta:
            return PreparedSolve(spec, nlp, data, outputs, None, None, None, None)
        unknown = set(spec.constants) - set(m.runtime_constant_names)
        if unknown:
            raise ConfigError(
                f"unknown runtime constant(s) {sorted(unknown)}",
                fix=f"use one of {list(m.runtime_constant_names)}",
            )
        consts = m.constant_vector(spec.constants)
        th = nlp.theta(
            self._template_q(spec.template), constants=consts, weights=spec.weights, data=data
        )
        p0 = self._initial(spec)
        memo: dict[str, np.ndarray] = {}

        def initial_means() -> dict[str, float]:
            if "outs" not in memo:
                memo["outs"] = np.array(nlp.evaluate(nlp.x_from(p0), th)[4])
            return dict(zip(m.output_exprs, memo["outs"].mean(axis=1), strict=True))

        initial = dict(zip(m.param_names, p0, strict=True))
        extra = m.family.prepare(
            m, data, initial=initial, initial_output_means=initial_means, options=opts
        )
        if extra:
            data = {**data, **extra}
            ds = nlp.theta_slices["data"]
            th[ds] = [float(data.get(k, th[ds][i])) for i, k in enumerate(nlp.data_names)]
        # output scales: objective (declared, else the mean magnitude at the initial design) and
        # rows (the bounds' magnitude, so that a row is O(1) at its bound: IPOPT's complementarity
        # then leaves the solution on the bound to its tolerance, not the bound's share of it)
        names = list(m.output_exprs)
        weighted = {k for k, w in spec.weights.outputs.items() if w}
        obj_scale = np.ones(len(names))
        row_scale = np.ones(len(names))
        for j, name in enumerate(names):
            if name not in weighted and name not in outputs:
                continue
            sc = m.outputs[name].scale
            if sc is None:
                means = initial_means()
                sc = abs(means[name]) or float(np.abs(memo["outs"][j]).max()) or 1.0
            obj_scale[j] = sc
            b = outputs.get(name)
            vals = [] if b is None else [abs(v) for v in vars(b).values() if v]
            row_scale[j] = max(vals) if vals else sc
        th[nlp.theta_slices["output_scale"]] = row_scale
        th[nlp.theta_slices["output_weight"]] /= obj_scale
        lbg, ubg = nlp.row_bounds(outputs, row_scale)
        return PreparedSolve(spec, nlp, data, outputs, th, lbg, ubg, obj_scale)

    def _bounds(self, spec: DesignSpec, data: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        m = self.model
        lo = np.array([p.lower for p in m.parameters])
        hi = np.array([p.upper for p in m.parameters])
        for name, (a, b) in spec.bounds.items():
            j = self._index(name, "bounds")
            lo[j], hi[j] = float(a), float(b)
        j = m.param_names.index(m.time_scale)
        N = self.structure.knots
        if data.get("frequency_max_hz"):
            lo[j] = max(lo[j], 1000.0 / (N * float(data["frequency_max_hz"])))
        if data.get("frequency_min_hz"):
            hi[j] = min(hi[j], 1000.0 / (N * float(data["frequency_min_hz"])))
        for name, v in spec.fixed.items():
            j = self._index(name, "fixed")
            if not lo[j] <= float(v) <= hi[j]:
                raise ConfigError(
                    f"{name} = {v} is outside its bounds [{lo[j]:.6g}, {hi[j]:.6g}]",
                    where=f"fixed.{name}",
                    fix="give a value inside the bounds, or widen the bounds too",
                )
            lo[j] = hi[j] = float(v)
        return lo, hi

    def _index(self, name: str, where: str) -> int:
        if name not in self.model.param_names:
            raise ConfigError(
                f"unknown design parameter {name!r}",
                where=f"{where}.{name}",
                fix=f"use one of {list(self.model.param_names)}",
            )
        return self.model.param_names.index(name)

    def _initial(self, spec: DesignSpec) -> np.ndarray:
        p0 = self.model.param_vector({})
        for name, v in spec.initial.items():
            p0[self._index(name, "initial")] = float(v)
        return p0

    def theta(self, spec: DesignSpec) -> np.ndarray:
        """Solver parameters for ``spec`` (with the family's per-solve data, e.g. calibrations).

        Parameters
        ----------
        spec : DesignSpec
            Template, weights, constraint data and runtime constants of a solve.

        Returns
        -------
        numpy.ndarray
            The parameter vector of the compiled solver (layout: ``nlp.theta_slices`` of the NLP
            the spec's output bounds select).
        """
        return self.prepare(spec).theta

    def _template_q(self, template: Template) -> np.ndarray:
        """The template's samples in the model's coordinate order (matched by name)."""
        names, want = tuple(template.coordinate_names), tuple(self.model.coordinate_names)
        if names == want:
            return template.q
        if sorted(names) != sorted(want):
            raise ConfigError(
                f"the template's coordinates {list(names)} are not the model's {list(want)}",
                where="template",
                fix="name the template's columns after the model's coordinates",
            )
        return template.q[:, [names.index(n) for n in want]]

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        spec: DesignSpec,
        *,
        starts: int = 1,
        verify: bool = True,
        warm: bool = False,
        seed: int = 0,
        evaluate_initial: bool = True,
        verify_tolerance: float = VERIFY_TOLERANCE,
        phase_tolerance_deg: float = PHASE_TOLERANCE_DEG,
    ) -> DesignResult:
        """Solve for the optimal design of ``spec``.

        Parameters
        ----------
        spec : DesignSpec
            Template, weights, constraint data, bounds.
        starts : int
            Number of starts (the initial design, then random designs in the bounds).
        verify : bool
            Simulate the optimal actuator force and compare with the prediction.
        warm : bool
            Start from the previous solution of this problem (sweeps).
        seed : int
            Seed of the multi-start sampler.
        evaluate_initial : bool
            Also evaluate the reference design on the template (for tables).
        verify_tolerance : float
            Largest relative error of a verified design.
        phase_tolerance_deg : float
            Largest phase error of a coordinate's fundamental in a verified design [deg].

        Returns
        -------
        DesignResult

        Raises
        ------
        InfeasibleDesignError
            If the linear constraints and bounds admit no design.
        """
        if starts < 1:
            raise ConfigError(f"starts = {starts}: need at least 1", where="--starts")
        prep = self.prepare(spec)
        spec, data, th = prep.spec, prep.data, prep.theta
        nlp = self.nlp = prep.nlp
        lo, hi = self._bounds(spec, data)
        bad = [self.model.param_names[j] for j in np.flatnonzero(lo > hi)]
        if bad:
            raise ConfigError(
                f"lower bound above upper bound for {bad}",
                where="bounds",
                fix="correct the bounds (the frequency limits also bound the time scale)",
            )
        lbx, ubx = nlp.bounds(lo, hi)
        p0 = np.clip(self._initial(spec), lo, hi)
        rng = np.random.default_rng(seed)
        x_starts = []
        if warm and self._last is not None:
            x_starts.append(lambda: self._last)
        x_starts.append(lambda: self._start(p0, th))
        for _ in range(starts - 1):
            p_random = self._random_design(rng, lo, hi)
            x_starts.append(lambda p_random=p_random: self._start(p_random, th))
        runs = []
        t0 = time.perf_counter()
        for start in x_starts:  # built when needed: a warm solve that succeeds needs no other
            runs.append(self._ipopt(start(), th, lbx, ubx, prep.lbg, prep.ubg))
            if warm and runs[-1]["success"] and starts == 1:
                break
        wall = time.perf_counter() - t0
        ok_runs = [r for r in runs if r["success"]]
        if not ok_runs:
            # Only now, so that a successful solve never pays for it: if the linear constraints
            # and bounds admit no design at all, say which ones conflict.
            check_linear_feasibility(nlp, th, lo, hi)
        best = min(ok_runs or runs, key=lambda r: r["objective"])
        if best["success"]:
            self._last = best["x"]
        result = self._result(prep, best, runs, wall, lbx, ubx, evaluate_initial)
        if verify:
            result = replace(
                result,
                verification=verify_design(
                    self.model,
                    result,
                    tolerance=verify_tolerance,
                    phase_tolerance_deg=phase_tolerance_deg,
                ),
            )
            if not result.verification.ok:
                warnings.warn(
                    "VERIFICATION FAILED: " + result.verification.message,
                    RuntimeWarning,
                    stacklevel=2,
                )
        if not result.success:
            warnings.warn(result.message, RuntimeWarning, stacklevel=2)
        return result

    def default_start(self, spec: DesignSpec) -> dict[str, Any]:
        """The cold start a solve of ``spec`` uses: what IPOPT is called with.

        Parameters
        ----------
        spec : DesignSpec
            The specification of a solve.

        Returns
        -------
        dict
            ``nlp`` (the NLP the spec selects), ``x0``, ``theta``, ``lbx``, ``ubx``, ``lbg``,
            ``ubg``.
        """
        prep = self.prepare(spec)
        self.nlp = prep.nlp
        lo, hi = self._bounds(prep.spec, prep.data)
        lbx, ubx = prep.nlp.bounds(lo, hi)
        x0 = self._start(np.clip(self._initial(prep.spec), lo, hi), prep.theta)
        return {
            "nlp": prep.nlp,
            "x0": x0,
            "theta": prep.theta,
            "lbx": lbx,
            "ubx": ubx,
            "lbg": prep.lbg,
            "ubg": prep.ubg,
        }

    def _random_design(self, rng, lo, hi) -> np.ndarray:
        lo_f = np.where(np.isfinite(lo), lo, -1e3)
        hi_f = np.where(np.isfinite(hi), hi, 1e3)
        pos = lo_f > 0
        out = rng.uniform(lo_f, hi_f)
        out[pos] = np.exp(rng.uniform(np.log(lo_f[pos]), np.log(hi_f[pos])))
        return out

    def _start(self, p: np.ndarray, th: np.ndarray) -> np.ndarray:
        x = self.nlp.x_from(p)
        if self.nlp.n_s:
            U = np.array(self.nlp.evaluate(x, th)[2])
            x[-self.nlp.n_s :] = np.abs(U / self.nlp.u_ref[:, None]).max(axis=1) * 1.01
        return x

    def _ipopt(self, x0, th, lbx, ubx, lbg, ubg, relax_design: bool = False) -> dict[str, Any]:
        nlp = self.nlp
        if relax_design:  # evaluate a fixed design: keep only the dynamics and the perturbation
            keep = np.array([n in ("underactuation", "peak_force", "dy_step") for n in nlp.g_names])
            lbg = np.where(keep, lbg, -np.inf)
            ubg = np.where(keep, ubg, np.inf)
        duals = None if relax_design else self._duals.get(id(x0))
        solver = nlp.solver
        args = {"x0": x0, "p": th, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if duals is not None and duals[0] is x0 and duals[3] is nlp:  # start from its multipliers
            solver = self._warm_solver()
            args.update(lam_g0=duals[1], lam_x0=duals[2])
        t0 = time.perf_counter()
        sol = solver(**args)
        dt = time.perf_counter() - t0
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        success = bool(stats.get("success", False)) or status == "Solved_To_Acceptable_Level"
        x = np.array(sol["x"]).ravel()
        lam_g = np.array(sol["lam_g"]).ravel()
        lam_x = np.array(sol["lam_x"]).ravel()
        if success and not relax_design:
            if len(self._duals) >= 8:
                self._duals.pop(next(iter(self._duals)))
            self._duals[id(x)] = (x, lam_g, lam_x, nlp)
        return {
            "x": x,
            "lam_g": lam_g,
            "lam_x": lam_x,
            "objective": float(sol["f"]),
            "status": status,
            "success": success,
            "iterations": int(stats.get("iter_count", -1)),
            "time_s": dt,
        }

    def _warm_solver(self):
        """IPOPT with ``warm_start_init_point``, sharing the derivative functions of the cold one."""
        nlp = self.nlp
        if id(nlp) not in self._warm:
            import casadi as ca

            opts = dict(nlp.solver_options)  # includes the derivative functions (grad, jac, hess)
            opts["ipopt.warm_start_init_point"] = "yes"
            # Start close to the previous solution's central path: a small barrier parameter and
            # small pushes off the bounds (6 iterations instead of 7-8 for a neighbouring design,
            # the same objective to 1e-10; a failed warm solve falls back to the cold start).
            opts.setdefault("ipopt.mu_init", 1e-4)
            opts.setdefault("ipopt.warm_start_bound_push", 1e-5)
            opts.setdefault("ipopt.warm_start_mult_bound_push", 1e-5)
            self._warm[id(nlp)] = ca.nlpsol("design_warm", "ipopt", nlp.nlp_sx, opts)
        return self._warm[id(nlp)]

    # ------------------------------------------------------------------ result
    def _trajectory(self, x: np.ndarray, th: np.ndarray) -> tuple[dict, np.ndarray, float]:
        m, N = self.model, self.structure.knots
        p, Q, U, V, outs, J, G = (np.array(v) for v in self.nlp.evaluate(x, th))
        p = p.ravel()
        delta = p[m.param_names.index(m.time_scale)]
        Qp = (np.roll(Q, -1, axis=0) - np.roll(Q, 1, axis=0)) / 2
        traj = {
            "t": np.arange(N) * delta,
            "q": Q,
            "dq": Qp / delta,
            "u": U.T,
            "v": V.T,
            "outputs": {name: outs[i] for i, name in enumerate(m.output_exprs)},
            "period": N * delta,
        }
        return traj, G.ravel(), float(J.ravel()[0])

    def _metrics(self, params: dict[str, float], traj: dict) -> dict[str, float]:
        return cycle_metrics(
            self.model,
            params,
            q=traj["q"],
            dq=traj["dq"],
            u=traj["u"],
            outputs=traj["outputs"],
            period=traj["period"],
        )

    def _result(self, prep, best, runs, wall, lbx, ubx, evaluate_initial):
        m, nlp = self.model, self.nlp
        spec, th, data = prep.spec, prep.theta, prep.data
        traj, G, J = self._trajectory(best["x"], th)
        traj["template"] = self._template_q(spec.template)
        xp = np.clip(best["x"][: nlp.n_p], lbx[: nlp.n_p], ubx[: nlp.n_p])  # IPOPT relaxes bounds
        params = dict(zip(m.param_names, (xp * nlp.p_scale).tolist(), strict=True))
        consts = th[nlp.theta_slices["constants"]]
        constants = {k: float(v) for k, v in zip(m.runtime_constant_names, consts, strict=True)}
        design = dict(params)
        params.update(constants)
        metrics = self._metrics(params, traj)
        constraints, active = self._active(best, G, lbx, ubx, metrics, prep)
        if not data.get("tau2_min_ratio"):  # with ratio 0 it is the bound tau2 >= 0, shown as such
            constraints.pop("transmission_nonlinearity_min", None)
            active = [a for a in active if a != "transmission_nonlinearity_min"]
        p0 = self._initial(spec)
        init_params = dict(zip(m.param_names, p0.tolist(), strict=True))
        init_traj: dict[str, Any] = {}
        init_metrics: dict[str, float] = {}
        if evaluate_initial:
            x_init = self._start(p0, th)
            lbf, ubf = lbx.copy(), ubx.copy()
            lbf[: nlp.n_p] = ubf[: nlp.n_p] = x_init[: nlp.n_p]
            r0 = self._ipopt(x_init, th, lbf, ubf, prep.lbg, prep.ubg, relax_design=True)
            init_traj, _, _ = self._trajectory(r0["x"], th)
            ip = dict(init_params)
            ip.update({k: params[k] for k in m.runtime_constant_names})
            init_metrics = self._metrics(ip, init_traj)
            init_metrics["feasible_template_fit"] = float(r0["success"])
        ok = [r for r in runs if r["success"]]
        solver = {
            "iterations": best["iterations"],
            "time_s": best["time_s"],
            "wall_time_s": wall,
            "objective": J,
            "hessian": self.structure.hessian,
            "return_status": best["status"],
            "starts": len(runs),
            "succeeded_starts": len(ok),
            "build_time_s": self.build_time_s,
            "peak_formulation": self.structure.peak,
            "displacement_constraint": self.structure.displacement,
            "options": family_options(m, self.structure),
            # objective scale of each output (its weight divides by it) [unit]
            "output_scales": dict(zip(m.output_exprs, prep.output_scale.tolist(), strict=True)),
            "knots": self.structure.knots,
            "constants": constants,
            "ipopt_options": {k: v for k, v in self.nlp.ipopt_options.items()},
            "versions": versions(),
        }
        if len(runs) > 1 and ok:
            objs = np.array([r["objective"] for r in ok])
            solver["start_objectives"] = objs.tolist()
            solver["agreeing_starts"] = int(
                np.sum(objs <= objs.min() + 1e-6 * max(1, abs(objs.min())))
            )
        Y = self._template_q(spec.template)
        deviation = {}
        for j in nlp.perturbed:
            amp = float(np.ptp(Y[:, j])) / 2
            deviation[m.coordinate_names[j]] = float(
                np.abs(np.asarray(traj["q"])[:, j] - Y[:, j]).max() / max(amp, 1e-12)
            )
        solver["template_deviation"] = deviation
        if best["success"]:
            msg = f"optimal design found ({best['status']}, {best['iterations']} iterations)"
            far = {k: v for k, v in deviation.items() if v > TEMPLATE_DEVIATION_NOTE}
            if far:
                name, dev = max(far.items(), key=lambda kv: kv[1])
                held = [a for a in active if a != "dy_step"]
                msg += f"; note: {name} departs from the template by {dev:.0%} of its amplitude"
                if "dy_step" in active:
                    msg += " (the knot-to-knot perturbation bound solver.dy_step_max is active)"
                if held:
                    msg += (
                        f": the design is held at {', '.join(held[:6])}; relax these to let "
                        f"{name} follow the template (a larger dy weight only trades effort for "
                        "closeness within them)"
                    )
                else:
                    msg += (
                        "; no design bound or constraint is active, so raise the dy weight to "
                        "hold the design closer to the template"
                    )
        else:
            hints = [a for a in active if not a.startswith("bound:")][:4]
            violated = self._violated(G, prep, metrics)
            msg = (
                f"IPOPT did not converge: {best['status']}. "
                + (f"Violated at the last iterate: {'; '.join(violated)}. " if violated else "")
                + "Try more starts (starts=5, --starts 5)"
                + (
                    f", relaxing the constraints active at the last iterate ({', '.join(hints)})"
                    if hints
                    else ""
                )
                + (
                    ", a larger knot-to-knot perturbation bound (solver.dy_step_max)"
                    if "dy_step" in active
                    else ""
                )
                + ", or the limited-memory Hessian"
            )
        return DesignResult(
            success=best["success"],
            status=best["status"],
            message=msg,
            params=design,
            metrics=metrics,
            initial_params=init_params,
            initial_metrics=init_metrics,
            active_constraints=active,
            constraints=constraints,
            solver=solver,
            verification=None,
            trajectory=traj,
            initial_trajectory=init_traj,
            x=best["x"],
        )

    def _violated(self, G, prep, metrics) -> list[str]:
        """Named constraints the last iterate violates (output bounds with their values)."""
        nlp, m = self.nlp, self.model
        tol = 1e-6
        with np.errstate(invalid="ignore"):
            below = np.isfinite(prep.lbg) & (G < prep.lbg - tol * (1 + np.abs(prep.lbg)))
            above = np.isfinite(prep.ubg) & (G > prep.ubg + tol * (1 + np.abs(prep.ubg)))
        out = []
        for name, rows in nlp.g_rows.items():
            lo, hi = bool(below[rows].any()), bool(above[rows].any())
            if not (lo or hi) or name in ("peak_force",):
                continue
            if name in nlp.output_rows:
                oname, kind = nlp.output_rows[name]
                unit = m.output_unit(oname)
                b = prep.outputs[oname]
                if kind == "mean":
                    side, bound = ("min_mean", b.min_mean) if lo else ("max_mean", b.max_mean)
                    value = metrics[f"mean_{oname}"]
                    out.append(
                        f"output:{oname}:{side} (mean {oname} {value:.4g} {unit}, bound "
                        f"{bound:.4g} {unit})"
                    )
                else:
                    out.append(
                        f"output:{oname}:max_peak (peak {metrics[f'peak_{oname}']:.4g} {unit}, "
                        f"bound {b.max_peak:.4g} {unit})"
                    )
                continue
            out.append(name)
        return out

    def _active(self, best, G, lbx, ubx, metrics, prep) -> tuple[dict, list[str]]:
        m, nlp = self.model, self.nlp
        lam = best["lam_g"]
        lbg, ubg = prep.lbg, prep.ubg
        out: dict[str, dict[str, Any]] = {}
        with np.errstate(invalid="ignore"):
            gap_lo = np.where(np.isfinite(lbg), np.abs(G - lbg), np.inf)
            gap_hi = np.where(np.isfinite(ubg), np.abs(ubg - G), np.inf)
        gap = np.minimum(gap_lo, gap_hi)
        names = list(m.output_exprs)
        for name, rows in nlp.g_rows.items():
            if name in _HIDDEN_CONSTRAINTS:
                continue
            slack = float(gap[rows].min())
            if not np.isfinite(slack):  # an output row without bounds in this solve
                continue
            mult = float(np.max(np.abs(lam[rows])))
            scale = 1.0 + float(np.abs(G[rows]).max())
            entry = {
                "active": bool(slack <= 1e-6 * scale or (mult > 1e-6 and slack <= 1e-4 * scale)),
                "slack": float(slack),
                "multiplier": mult,
            }
            if name in nlp.output_rows:  # reported by side, in the output's unit
                oname, kind = nlp.output_rows[name]
                sc = float(th_output_scale(nlp, prep.theta)[names.index(oname)])
                unit = m.output_unit(oname)
                if kind == "mean":
                    value = metrics[f"mean_{oname}"]
                    b = prep.outputs[oname]
                    for side, bound, g in (
                        ("min_mean", b.min_mean, gap_lo),
                        ("max_mean", b.max_mean, gap_hi),
                    ):
                        if bound is None:
                            continue
                        sl = float(g[rows].min())
                        out[f"output:{oname}:{side}"] = {
                            "active": bool(
                                sl <= 1e-6 * scale or (mult > 1e-6 and sl <= 1e-4 * scale)
                            ),
                            "slack": sl * sc,
                            "multiplier": mult,
                            "value": value,
                            "bound": bound,
                            "unit": unit,
                        }
                    continue
                entry.update(
                    slack=slack * sc,
                    value=metrics[f"peak_{oname}"],
                    bound=prep.outputs[oname].max_peak,
                    unit=unit,
                )
            out[name] = entry
        x = best["x"][: nlp.n_p]
        lamx = best["lam_x"][: nlp.n_p]
        for j, name in enumerate(m.param_names):
            if lbx[j] == ubx[j]:
                continue
            for side, b in (("min", lbx[j]), ("max", ubx[j])):
                if np.isfinite(b) and abs(x[j] - b) <= 1e-6 * (1 + abs(b)):
                    out[f"bound:{name}_{side}"] = {
                        "active": True,
                        "slack": float(abs(x[j] - b)),
                        "multiplier": float(abs(lamx[j])),
                    }
        if "actuator_displacement" in out:
            lim = min(m.actuator_of(i).max_displacement for i in m.actuated_indices)
            out["actuator_displacement"].update(
                exact_mm=metrics["peak_actuator_displacement_mm"],
                series_mm=metrics["peak_actuator_displacement_series_mm"],
                limit_mm=lim,
                form=self.structure.displacement,
            )
        active = [k for k, v in out.items() if v["active"]]
        return out, active


def known_data(model: Model, structure: Structure) -> dict[str, ConstraintData]:
    """Constraint data a solve accepts, by name (``min_lift_alpha`` is computed, not given)."""
    decl = [*data_declarations(model, family_options(model, structure)), *EXTRA_DATA]
    return {d.name: d for d in decl if d.name != "min_lift_alpha"}


def check_data(
    model: Model, structure: Structure, data: Mapping[str, float], *, where: str = "constraints"
) -> None:
    """Raise :class:`ConfigError` for an unknown or inadmissible constraint data entry."""
    known = known_data(model, structure)
    for k, v in data.items():
        if k not in known:
            raise ConfigError(
                f"unknown key (constraint data) for model {model.name!r}",
                where=f"{where}.{k}",
                fix=f"use one of {sorted(known)}",
            )
        try:
            known[k].check(v, where=f"{where}.{k}")
        except UserInputError as exc:
            raise ConfigError(exc.what, where=exc.where, fix=exc.fix) from None


def th_output_scale(nlp: DesignNLP, th: np.ndarray) -> np.ndarray:
    """The output row scales in a solver parameter vector."""
    return th[nlp.theta_slices["output_scale"]]


def verify_design(
    model: Model,
    result: DesignResult,
    *,
    tolerance: float = VERIFY_TOLERANCE,
    phase_tolerance_deg: float = PHASE_TOLERANCE_DEG,
) -> Verification:
    """Drive the full model with the optimal force and compare its steady state with the prediction.

    Parameters
    ----------
    model : Model
    result : DesignResult
    tolerance : float
        Largest acceptable relative error.
    phase_tolerance_deg : float
        Largest acceptable phase error of a coordinate's fundamental [deg].

    Returns
    -------
    Verification
    """
    traj = result.trajectory
    drive = PeriodicDrive.from_samples(traj["u"], traj["period"])
    x0 = np.concatenate([traj["q"][0], traj["dq"][0]])
    params = _with_constants(model, result)
    try:
        ss = periodic_steady_state(model, params, drive, x0=x0)
    except Exception as exc:  # a simulation failure is a failed verification, not a crash
        return Verification(
            False,
            False,
            tolerance,
            {},
            {},
            {},
            float("nan"),
            f"simulation failed: {exc}",
            phase_tolerance_deg=phase_tolerance_deg,
        )
    sim = cycle_metrics(
        model, params, q=ss.q, dq=ss.dq, u=ss.u, outputs=ss.outputs, period=ss.period
    )
    keys = verification_keys(model)
    pred = {k: result.metrics[k] for k in keys}
    simv = {k: sim[k] for k in keys}
    errs = {k: abs(simv[k] - pred[k]) / max(abs(pred[k]), 1e-12) for k in keys}
    phases, phase_errs = _phases(model, result, sim)
    agree = all(np.isfinite(v) and v <= tolerance for v in errs.values())
    in_phase = all(abs(v) <= phase_tolerance_deg for v in phase_errs.values())
    stable = not np.isfinite(ss.floquet_multiplier) or ss.floquet_multiplier < ATTRACTING
    ok = ss.converged and agree and in_phase and stable
    worst = max(errs, key=errs.get) if errs else ""
    if not ss.converged:
        msg = f"the simulation found no periodic steady state (residual {ss.residual:.2e})"
    elif not agree:
        msg = (
            f"simulation disagrees with the prediction: {worst} off by {errs[worst]:.1%} "
            f"(predicted {pred[worst]:.4g}, simulated {simv[worst]:.4g}); the design is not "
            "trustworthy. Try a larger dy weight, a smaller dy step bound or more knots"
        )
    elif not in_phase:
        c = max(phase_errs, key=lambda k: abs(phase_errs[k]))
        msg = (
            f"simulation is out of phase with the prediction: {c} by {phase_errs[c]:+.1f} deg "
            f"(tolerance {phase_tolerance_deg:g} deg); the design is not trustworthy. Try more "
            "knots or a smaller dy step bound"
        )
    elif not stable:
        msg = (
            "the simulated periodic orbit matches the prediction but does not attract nearby "
            f"motions (largest Floquet multiplier {ss.floquet_multiplier:.4f} >= 1): the robot "
            "would not settle on it. Add damping to the passive joints or change the template"
        )
    else:
        big = max((abs(v) for v in phase_errs.values()), default=0.0)
        msg = (
            f"simulation agrees with the prediction (largest error {errs[worst]:.2%} in {worst}; "
            f"phases within {big:.2f} deg; orbit attracting, Floquet multiplier "
            f"{ss.floquet_multiplier:.3f})"
        )
    traj_sim = {"t": ss.t, "q": ss.q, "dq": ss.dq, "u": ss.u, "outputs": ss.outputs}
    return Verification(
        ok,
        ss.converged,
        tolerance,
        errs,
        pred,
        simv,
        ss.residual,
        msg,
        sim,
        traj_sim,
        ss.floquet_multiplier,
        phase_errs,
        phases,
        phase_tolerance_deg,
    )


def _phases(model: Model, result: DesignResult, sim: Mapping[str, float]):
    """Phases of each coordinate's fundamental (template, prediction, simulation) and errors.

    A coordinate whose predicted motion has (almost) no fundamental has no phase to compare.
    """
    phases: dict[str, dict[str, float]] = {}
    errs: dict[str, float] = {}
    Y = result.trajectory.get("template")
    q = np.asarray(result.trajectory["q"])
    for j, c in enumerate(model.coordinate_names):
        entry = {
            "predicted": result.metrics[f"phase_{c}_deg"],
            "simulated": sim[f"phase_{c}_deg"],
        }
        if Y is not None:
            entry["template"] = FourierSeries.from_samples(np.asarray(Y)[:, j]).phase_deg(1)
        phases[c] = entry
        fund = float(FourierSeries.from_samples(q[:, j]).amplitude(1)[0])
        if fund > 1e-6 * max(float(np.abs(q[:, j]).max()), 1e-300):
            errs[c] = phase_difference_deg(entry["simulated"], entry["predicted"])
    return phases, errs


def _with_constants(model: Model, result: DesignResult) -> dict[str, float]:
    params = dict(result.params)
    params.update(result.solver.get("constants", {}))
    return params


def optimize_design(
    model: Model,
    template: Template,
    *,
    structure: Structure | None = None,
    weights: Weights | None = None,
    data: Mapping[str, float] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    fixed: Mapping[str, float] | None = None,
    constants: Mapping[str, float] | None = None,
    starts: int = 1,
    verify: bool = True,
) -> DesignResult:
    """Find the design that realises ``template`` with the least actuator effort.

    Parameters
    ----------
    model : Model
        Robot model.
    template : Template
        Target cycle.
    structure : Structure, optional
        Knots, Hessian, formulations (defaults: 80 knots of the template, exact Hessian).
    weights : Weights, optional
        Objective weights.
    data : mapping, optional
        Constraint data (see :class:`DesignSpec`).
    bounds, fixed : mapping, optional
        Parameter bounds [unit] and fixed values.
    constants : mapping, optional
        Runtime constants (e.g. ``k_phi``).
    starts : int
        Multi-start count.
    verify : bool
        Verify by simulation.

    Returns
    -------
    DesignResult
    """
    structure = structure or Structure(knots=template.knots)
    spec = DesignSpec(
        template=template,
        weights=weights or Weights(),
        data=dict(data or {}),
        bounds=dict(bounds or {}),
        fixed=dict(fixed or {}),
        constants=dict(constants or {}),
    )
    return DesignProblem(model, structure).solve(spec, starts=starts, verify=verify)
