"""Inputs and results of a design solve: :class:`DesignSpec`, :class:`DesignResult`, :class:`Verification`."""

from __future__ import annotations

import enum
import functools
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .._version import versions
from ..cycle.metrics import actuator_metrics, nested_metrics
from ..cycle.template import Template
from ..errors import ConfigError, DataFormatError
from ..model.family import OutputBounds, RatioBounds
from ..solvers import run as runs
from ..solvers.run import ACCEPTABLE, SOLVED, WarmStart
from ..verify.verification import (
    ATTRACTING,
    PHASE_TOLERANCE_DEG,
    VERIFY_TOLERANCE,
    Verification,
)
from . import result_json
from .problem import DesignNLP
from .result_warnings import ResultWarning
from .settings import Weights

__all__ = [
    "ATTRACTING",
    "ENERGY_STATUS",
    "SolveStatus",
    "SolverStats",
    "DesignResult",
    "DesignSpec",
    "PHASE_TOLERANCE_DEG",
    "PreparedSolve",
    "TEMPLATE_DEVIATION_NOTE",
    "VERIFY_TOLERANCE",
    "Verification",
    "versions",
]

#: A passive coordinate whose cycle departs from its template by more than this share (of its
#: template amplitude) gets the harmonics of the departure in the result's message.
TEMPLATE_DEVIATION_NOTE = 0.25


#: The status of a solve whose predicted cycle breaks the energy balance (set by the result's
#: energy check over the solver's own status).
ENERGY_STATUS = "Energy_Balance_Violated"


class SolveStatus(enum.Enum):
    """How a solve ended, from the backend's return status; each member says what to try.

    ``SolveStatus.from_status(status)`` (also ``from_ipopt``) maps a status string of IPOPT or
    of the reduced path; ``.ok`` is True for a usable design and ``.fix`` is the advice for the
    others. The reduced path (experimental) has its own members: it has no restoration phase
    and no infeasibility detection, so its failures are named for what happened.
    """

    SOLVED = "optimal design found"
    ACCEPTABLE = "solved to the acceptable (looser) tolerance"
    INFEASIBLE = "the constraints admit no design the solver could find"
    ITERATION_LIMIT = "the iteration limit was reached"
    RESTORATION_FAILED = "the solver could not restore feasibility"
    NUMERICAL = "numerical trouble in the solver"
    ENERGY = "the predicted cycle breaks the energy balance (energy from nowhere)"
    FAILED = "the solver failed"
    REDUCED_ITERATION_LIMIT = "the reduced path's interior point reached its iteration limit"
    REDUCED_LINE_SEARCH = "the reduced path's line search found no acceptable step"
    REDUCED_SINGULAR_KKT = "the reduced path's Newton (KKT) matrix is singular"
    REDUCED_PASSIVE_SINGULAR = (
        "the passive rows' Jacobian in the perturbation is singular at the start design"
    )
    REDUCED_PASSIVE_UNSOLVED = (
        "Newton's method does not solve the passive rows for the perturbation at the start design"
    )

    @classmethod
    def from_status(cls, status: str) -> SolveStatus:
        """The member of a backend's return status ``status``.

        Parameters
        ----------
        status : str
            IPOPT's ``return_status``, or a status of the reduced path
            (:data:`templatedesign.solvers.reduced.STATUSES`).
        """
        return _STATUS_TABLE.get(status, cls.FAILED)

    @classmethod
    def from_ipopt(cls, status: str) -> SolveStatus:
        """The member of ``status`` (as :meth:`from_status`).

        Parameters
        ----------
        status : str
            IPOPT's ``return_status`` (or a status of the reduced path).
        """
        return cls.from_status(status)

    @property
    def ok(self) -> bool:
        """A usable design."""
        return self in (SolveStatus.SOLVED, SolveStatus.ACCEPTABLE)

    @property
    def fix(self) -> str:
        """What to try."""
        return {
            SolveStatus.SOLVED: "",
            SolveStatus.ACCEPTABLE: "tighten nothing; check the verification",
            SolveStatus.INFEASIBLE: "relax the constraints named in the message, or widen bounds",
            SolveStatus.ITERATION_LIMIT: "more starts, or solver.ipopt.max_iter, or the "
            "limited-memory Hessian",
            SolveStatus.RESTORATION_FAILED: "more starts, or a start closer to a feasible design",
            SolveStatus.NUMERICAL: "check the model for non-finite values at the bounds",
            SolveStatus.ENERGY: "keep the cubic transmission in the range of its series "
            "(constraints.tau2_max_epsilon, default 0.2, or a smaller tau2_max_ratio) and check "
            "the model's dissipation and external forces",
            SolveStatus.FAILED: "more starts (--starts 5)",
            SolveStatus.REDUCED_ITERATION_LIMIT: "more starts, a start closer to the optimum, or "
            'solver.backend = "ipopt" (whose limit is solver.ipopt.max_iter)',
            SolveStatus.REDUCED_LINE_SEARCH: "the rows may admit no design near the start (the "
            "reduced path cannot tell, having no restoration phase): relax the constraints, "
            'try more starts, or solver.backend = "ipopt"',
            SolveStatus.REDUCED_SINGULAR_KKT: "check for rows that repeat or contradict each "
            'other and for parameters that do not enter the problem, or solver.backend = "ipopt"',
            SolveStatus.REDUCED_PASSIVE_SINGULAR: "give the passive coordinates a restoring force "
            "or inertia at the start design (a spring, a mass), start from another design, or "
            'solver.backend = "ipopt"',
            SolveStatus.REDUCED_PASSIVE_UNSOLVED: "start from another design (the template may "
            'ask more than the passive dynamics can follow there), or solver.backend = "ipopt"',
        }[self]


_STATUS_TABLE: dict[str, SolveStatus] = {
    SOLVED: SolveStatus.SOLVED,
    ACCEPTABLE: SolveStatus.ACCEPTABLE,
    "Infeasible_Problem_Detected": SolveStatus.INFEASIBLE,
    "Maximum_Iterations_Exceeded": SolveStatus.ITERATION_LIMIT,
    "Restoration_Failed": SolveStatus.RESTORATION_FAILED,
    "Error_In_Step_Computation": SolveStatus.NUMERICAL,
    "Invalid_Number_Detected": SolveStatus.NUMERICAL,
    ENERGY_STATUS: SolveStatus.ENERGY,
    runs.IPM_ITERATION_LIMIT: SolveStatus.REDUCED_ITERATION_LIMIT,
    runs.IPM_LINE_SEARCH_FAILED: SolveStatus.REDUCED_LINE_SEARCH,
    runs.IPM_SINGULAR_KKT: SolveStatus.REDUCED_SINGULAR_KKT,
    runs.PASSIVE_SINGULAR: SolveStatus.REDUCED_PASSIVE_SINGULAR,
    runs.PASSIVE_UNSOLVED: SolveStatus.REDUCED_PASSIVE_UNSOLVED,
}


@dataclass(frozen=True)
class SolverStats(Mapping):
    """What the solver did, typed; reads like the JSON ``solver`` object (``stats["iterations"]``).

    Attributes
    ----------
    iterations : int
        IPOPT iterations of the kept start.
    time_s, wall_time_s, build_time_s : float
        IPOPT's time for the kept start, all starts, building the problem [s].
    objective : float
        Objective at the solution.
    hessian : str
        ``"exact"`` or ``"limited-memory"``.
    return_status : str
        IPOPT's return status.
    starts, succeeded_starts : int
        Starts run and those that converged.
    knots : int
        Template knots.
    peak_formulation, displacement_constraint : str
        Structural choices.
    backend : str
        What solved the kept start: ``"ipopt"`` or ``"reduced"`` (the reduced-space
        interior-point method).
    backend_requested : str
        ``solver.backend`` as asked (``"ipopt"``, ``"reduced"`` or ``"auto"``).
    fallback : str
        Where the reduced path failed and IPOPT solved the start: the reduced solve's status
        (else ``""``).
    options : dict
        The family's structural options.
    output_scales : dict
        Objective scale of each output [unit].
    constants : dict
        Runtime constants of the solve.
    ipopt_options : dict
        IPOPT options.
    versions : dict
        Library versions.
    template_deviation : dict
        Per perturbed coordinate: largest departure from the template / its amplitude.
    extra : dict
        Multi-start details (``start_objectives``, ``agreeing_starts``) and other keys.
    """

    iterations: int
    time_s: float
    wall_time_s: float
    objective: float
    hessian: str
    return_status: str
    starts: int
    succeeded_starts: int
    build_time_s: float
    peak_formulation: str
    displacement_constraint: str
    knots: int
    backend: str = "ipopt"
    backend_requested: str = ""
    fallback: str = ""
    options: dict = field(default_factory=dict)
    output_scales: dict = field(default_factory=dict)
    constants: dict = field(default_factory=dict)
    ipopt_options: dict = field(default_factory=dict)
    versions: dict = field(default_factory=dict)
    template_deviation: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The JSON ``solver`` object."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "extra"}
        out.update(self.extra)
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SolverStats:
        """The stats of a JSON ``solver`` object (the inverse of :meth:`to_dict`).

        Parameters
        ----------
        d : mapping
            ``to_dict()``'s keys; keys that are not fields go to :attr:`extra`.
        """
        names = {f.name for f in fields(cls)} - {"extra"}
        return cls(**result_json.stats_fields(d, names))

    def __getitem__(self, key: str) -> Any:
        return self.to_dict()[key]

    def __iter__(self):
        return iter(self.to_dict())

    def __len__(self) -> int:
        return len(self.to_dict())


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
        Output name -> :class:`~templatedesign.model.family.OutputBounds` (``min_mean``, ``max_mean``,
        ``max_peak``, ``min_value``, ``max_value`` in the output's unit), exact rows of the NLP.
    ratios : mapping
        Ratio name -> :class:`~templatedesign.model.family.RatioBounds`: a ratio of two outputs'
        cycle means, bounded (``min``, ``max``) and reported as ``ratio_NAME`` in the metrics;
        ``Weights.ratios`` can weight it in the objective.
    prefit : bool
        First fit the template to the start design's dynamics (the authors' ``opt1`` start): a
        solve with the design held at its start value (the perturbation alone), whose
        perturbation of the positions, low-pass filtered (:data:`PREFIT_CUTOFF_KHZ`), is added
        to the template; the design is then solved on that template.
    """

    template: Template
    weights: Weights = field(default_factory=Weights)
    data: Mapping[str, float] = field(default_factory=dict)
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    fixed: Mapping[str, float] = field(default_factory=dict)
    constants: Mapping[str, float] = field(default_factory=dict)
    initial: Mapping[str, float] = field(default_factory=dict)
    outputs: Mapping[str, OutputBounds] = field(default_factory=dict)
    ratios: Mapping[str, RatioBounds] = field(default_factory=dict)
    prefit: bool = False

    def __post_init__(self) -> None:
        for name, r in self.ratios.items():
            if not isinstance(r, RatioBounds):
                raise ConfigError(
                    f"ratios[{name!r}] is a {type(r).__name__}, not RatioBounds",
                    where=f"ratios.{name}",
                    fix="write DesignSpec(ratios={'eff': RatioBounds('thrust', 'power', min=1)})",
                )
        for name, b in self.outputs.items():
            if not isinstance(b, OutputBounds):
                raise ConfigError(
                    f"outputs[{name!r}] is a {type(b).__name__}, not OutputBounds",
                    where=f"outputs.{name}",
                    fix="write DesignSpec(outputs={'thrust': OutputBounds(min_mean=20.0)})",
                )


@dataclass(frozen=True)
class PreparedSolve:
    """A specification made ready for one solve (:meth:`DesignProblem.prepare`): what a backend
    solves (:class:`templatedesign.solvers.run.Prepared`).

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
    lower, upper : ndarray
        Bounds of the physical design [unit] (the spec's, the frequency limits, fixed values).
    lbx, ubx : ndarray
        Bounds of the decision vector (scaled).
    initial : ndarray
        The start design [unit]: the spec's initial design moved into its bounds.
    x0 : ndarray
        The cold start (property): :attr:`initial` with no perturbation (computed on first use).
    """

    spec: DesignSpec
    nlp: DesignNLP
    data: dict[str, float]
    outputs: dict[str, OutputBounds]
    theta: np.ndarray | None
    lbg: np.ndarray | None
    ubg: np.ndarray | None
    output_scale: np.ndarray | None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    lbx: np.ndarray | None = None
    ubx: np.ndarray | None = None
    initial: np.ndarray | None = None

    @functools.cached_property
    def x0(self) -> np.ndarray:
        """The cold start: :attr:`initial` with no perturbation, slacks above its peak forces."""
        return self.nlp.start(self.initial, self.theta)

    def start(self, params: np.ndarray) -> np.ndarray:
        """The cold start from the design ``params`` [unit] (e.g. a random one of a multi-start)."""
        return self.nlp.start(params, self.theta)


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
        Predicted cycle metrics of the optimal design, name -> number (see
        :func:`~.metrics.cycle_metrics`); each actuator's are ``actuators.NAME.FIELD``
        (``peak_force_mN``, ``peak_displacement_mm``, ``displacement_limit_mm``,
        ``mean_power_mW``, ``peak_displacement_series_mm``, ``net_power_mW``), nested as
        ``metrics.actuators.NAME.FIELD`` in :meth:`to_dict` and by :attr:`actuators`.
    initial_params, initial_metrics : dict
        The reference design and its metrics on the same template.
    active_constraints : list of str
        Names of active constraints and bounds (``bound:<name>_min|max``).
    constraints : dict
        Per named constraint: ``active``, ``slack`` (distance to the nearest bound) and
        ``multiplier``; ``actuator_displacement`` also has ``exact_mm``, ``series_mm``,
        ``limit_mm`` and ``form``; with several actuators these are the actuator's nearest its
        limit (named in ``actuator``), and ``actuators`` maps each actuator's name to its own
        ``exact_mm``, ``series_mm``, ``limit_mm``, ``active``, ``slack``, ``multiplier``.
    solver : SolverStats
        ``iterations``, ``time_s``, ``objective``, ``hessian``, ``starts`` and multi-start info
        (typed; also read as a mapping, ``result.solver["iterations"]``).
    verification : Verification or None
    trajectory : dict of ndarray
        Predicted cycle: ``t`` [ms], ``q``, ``dq``, ``u`` [mN], ``v`` [mm/ms], ``outputs``.
    initial_trajectory : dict of ndarray
        The same for the reference design.
    x : ndarray
        The solver's (scaled) decision vector at the solution: design / scale, perturbation
        Delta / 0.1, peak-force slacks.
    model : Model or None
        The model that was solved (for plots, animations and notebook display).
    warm_start : WarmStart or None
        The solution with its multipliers, to start a neighbouring solve from
        (``problem.solve(spec, warm=result)``); None where the solver gave none.
    warnings : tuple of ResultWarning
        What the design attains that is not what was asked (a requested bound the simulated or
        the predicted cycle misses beyond the verification tolerance, a quantity given in two
        spellings); empty when none (:mod:`~templatedesign.design.result_warnings`). The JSON
        document's ``warnings``.
    record : dict
        Further keys of the JSON document, added by the command that made the result
        (``optimize`` adds ``model``, ``formulation``, ``requested``, ``template``,
        ``figures``); :meth:`to_json` writes them and :meth:`from_json` reads them back.

    Notes
    -----
    A result read by :meth:`from_json` has every field but ``model`` and ``warm_start`` (None):
    it prints, shows in a notebook, plots (:meth:`plot`, the functions of
    :mod:`templatedesign.present.plots` that take a result) and writes its JSON again;
    :meth:`animate` and :meth:`animation` need the model and say so. To solve again from it,
    build the model from the recorded ``formulation`` and config, and start from
    ``result.params``.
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
    solver: SolverStats
    verification: Verification | None
    trajectory: dict[str, Any] = field(repr=False)
    initial_trajectory: dict[str, Any] = field(repr=False)
    x: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    model: Any = field(default=None, repr=False, compare=False)
    warm_start: WarmStart | None = field(default=None, repr=False, compare=False)
    warnings: tuple[ResultWarning, ...] = ()
    record: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def outcome(self) -> SolveStatus:
        """How the solve ended (:class:`SolveStatus`, with advice in ``.fix``)."""
        return SolveStatus.from_status(self.status)

    @property
    def ok(self) -> bool:
        """Solved and, if verified, verified."""
        return self.success and (self.verification is None or self.verification.ok)

    @property
    def actuators(self) -> dict[str, dict[str, float]]:
        """Each actuator's predicted metrics by name (``metrics.actuators`` of the JSON)."""
        return actuator_metrics(self.metrics)

    def to_dict(self) -> dict[str, Any]:
        """The DESIGN §5 JSON document (per-actuator metrics nested as ``metrics.actuators``)."""
        return {
            "status": self.status,
            "success": self.success,
            "message": self.message,
            "params": self.params,
            "metrics": nested_metrics(self.metrics),
            "initial_params": self.initial_params,
            "initial_metrics": nested_metrics(self.initial_metrics),
            "active_constraints": self.active_constraints,
            "constraints": self.constraints,
            "solver": self.solver.to_dict()
            if isinstance(self.solver, SolverStats)
            else self.solver,
            "verification": None if self.verification is None else self.verification.to_dict(),
            "warnings": [w.to_dict() for w in self.warnings],
        }

    def json_document(self) -> dict[str, Any]:
        """The JSON document :meth:`to_json` writes, as a dict (JSON-ready values).

        Returns
        -------
        dict
            :meth:`to_dict`, ``model`` (when known), the :attr:`record` keys, and ``cycle``
            (the predicted, original and simulated cycles and the decision vector as arrays).
        """
        return result_json.design_document(self)

    def to_json(self, indent: int | None = 2) -> str:
        """The JSON document of the result: what ``templatedesign optimize --json`` prints.

        Parameters
        ----------
        indent : int or None
            Indentation of the text (None: one line).

        Returns
        -------
        str
            Non-finite numbers are written as ``null``; :meth:`from_json` reads the text back.
        """
        return json.dumps(self.json_document(), indent=indent)

    @classmethod
    def from_json(cls, text_or_path: str | Path | Mapping[str, Any]) -> DesignResult:
        """The result of a JSON document (:meth:`to_json`, ``optimize --json``), e.g. to plot a
        design computed elsewhere.

        Parameters
        ----------
        text_or_path : str, Path or mapping
            The JSON text (a string starting with ``{``), the path of a file holding it, or
            the parsed document.

        Returns
        -------
        DesignResult
            Every field of the result written, but ``model`` and ``warm_start`` (None; see the
            class notes). A document without its ``cycle`` block (an older one) reads back
            without trajectories (with the ``--trajectory`` samples, when present).

        Raises
        ------
        templatedesign.errors.DataFormatError
            If the file cannot be read or is not a design result's JSON.
        """
        doc = result_json.document_from_json(text_or_path)
        if "operating_points" in doc:
            raise DataFormatError(
                "this document is a multi-point result",
                where="operating_points",
                fix="read it with templatedesign.design.operating_points.MultiPointResult"
                ".from_json",
            )
        return cls(
            **result_json.point_fields(doc),
            solver=SolverStats.from_dict(doc.get("solver") or {}),
            record=result_json.record_of(doc),
        )

    def __repr__(self) -> str:
        from ..present.display import design_repr

        return design_repr(self)

    def _repr_html_(self) -> str:
        from ..present.display import design_html

        return design_html(self)

    def plot(self, ax=None):
        """The coordinates over the cycle: original (dashed), optimised, simulated (dotted).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on; created when omitted.

        Returns
        -------
        matplotlib.axes.Axes
            (:func:`templatedesign.present.plots.plot_cycle` draws every panel of the cycle.)
        """
        from ..present.display import plot_coordinates

        return plot_coordinates(self, ax=ax)

    def animate(self, frames: int = 40):
        """The original and the optimised motion side by side, with the coordinates' traces.

        Parameters
        ----------
        frames : int
            Frames over one cycle.

        Returns
        -------
        matplotlib.animation.FuncAnimation
            A matplotlib animation, to change or to save with a matplotlib writer. To play the
            motion in a notebook, :meth:`animation` is several times faster than
            ``IPython.display.HTML(anim.to_jshtml())``;
            :func:`templatedesign.present.animate.write_gif` writes it as a GIF.
        """
        from ..present.display import animate_result

        return animate_result(self, frames=frames)

    def animation(self, frames: int = 40, *, fps: float = 20.0, dpi: float = 80.0):
        """The motion of :meth:`animate`, rendered once as a GIF that a notebook plays inline.

        Parameters
        ----------
        frames : int
            Frames over one cycle.
        fps : float
            Frames per second when played [1/s].
        dpi : float
            Resolution [dots per inch]; the figure is 8 inches (640 pixels at 80 dpi) wide.

        Returns
        -------
        templatedesign.present.animate.MotionAnimation
            The last expression of a notebook cell shows it (the GIF embedded as base64);
            ``.save(path)`` writes the GIF. No figure is left open.
        """
        from ..present.display import notebook_animation_result

        return notebook_animation_result(self, frames=frames, fps=fps, dpi=dpi)
