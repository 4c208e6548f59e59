"""Solving the design problem: prepare, run, assemble.

:class:`DesignProblem` compiles the NLP once for a model and a :class:`~.problem.Structure` and
solves it for any :class:`DesignSpec` (template, weights, constraint data, bounds, runtime
constants) without rebuilding: :meth:`~DesignProblem.prepare` makes a :class:`PreparedSolve` of
the spec, :func:`run_starts` runs its starts on a backend (:mod:`templatedesign.solvers`) and
:meth:`~DesignProblem.assemble` makes the :class:`DesignResult`. :func:`optimize_design` is the
one-call entry point.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from ..cycle.template import Template
from ..errors import ConfigError, InfeasibleDesignError
from ..lumped.form import lumped_form
from ..model.model import Model
from ..solvers.backends import make_backend
from ..solvers.run import Backend, SolverRun, WarmStart
from ..verify.verification import verify_design
from .assemble import ResultAssembly, evaluate_fixed_design
from .batch import BatchSolve
from .feasibility import check_linear_feasibility
from .multipoint import MultiPointProblem
from .problem import DesignNLP, check_structure
from .result_warnings import SPELLING_CONFLICT, ResultWarning, bound_warnings
from .results import (
    PHASE_TOLERANCE_DEG,
    VERIFY_TOLERANCE,
    DesignResult,
    DesignSpec,
    PreparedSolve,
    Verification,
    versions,
)
from .settings import Structure, Weights, family_options
from .spec_inputs import EXTRA_DATA, SpecInputs, check_data, known_data

__all__ = [
    "EXTRA_DATA",
    "check_data",
    "known_data",
    "DesignProblem",
    "DesignResult",
    "DesignSpec",
    "InfeasibleDesignError",
    "PreparedSolve",
    "SolverRun",
    "Verification",
    "WarmStart",
    "optimize_design",
    "run_starts",
    "verify_design",
    "versions",
    "VERIFY_TOLERANCE",
]


#: Cutoff of the low-pass filter of a prefitted template's perturbation [kHz] (the authors'
#: ``smoothDelta y``: 0.5 at a sampling rate of 1 / delta).
PREFIT_CUTOFF_KHZ = 0.5


class DesignProblem(SpecInputs, ResultAssembly, BatchSolve):
    """A compiled design problem, solved many times with different specifications.

    A solve is a pipeline of values: :meth:`prepare` (spec -> :class:`PreparedSolve`: the NLP
    with the rows the spec needs, its bounds, start and solver parameters), the backend
    (:attr:`backend`, prepared solve and start -> :class:`~templatedesign.solvers.run.SolverRun`)
    and :meth:`assemble` (-> :class:`DesignResult`). What the problem keeps between solves is
    compiled (its NLPs by structure, the backend's per-structure caches) and the warm start of
    ``solve(spec, warm=True)``, :attr:`last_warm_start` (a value). :meth:`solve_batch` solves many
    specifications together (:class:`~.batch.BatchSolve`).

    Parameters
    ----------
    model : Model
        The robot model.
    structure : Structure
        Structural options (knots, Hessian, formulations, backend).
    """

    def __init__(self, model: Model, structure: Structure | None = None) -> None:
        t0 = time.perf_counter()
        self.model = model
        self.structure = structure or Structure()
        check_structure(model, self.structure)
        # the model factorised now (memoised; every solve needs it), so that a model that is not
        # lumped-parameter-linear is refused here (NonSeparableTermError), not at its first solve
        lumped_form(model)
        #: compiled NLPs by structure (a solve that bounds another output adds its rows), each
        #: built on first use: a spec whose bounds need more rows than ``structure`` has (the
        #: wing's lift floor) is never solved on the NLP of ``structure`` itself (:attr:`nlp`)
        self._nlps: dict[Structure, DesignNLP] = {}
        self.build_time_s = time.perf_counter() - t0
        #: the backend of ``structure.backend`` (from the registry of :mod:`..solvers.backends`)
        self.backend: Backend = make_backend(self.structure.backend)
        #: the last successful solution with its multipliers: the start of ``warm=True``
        self.last_warm_start: WarmStart | None = None
        self._multipoint: MultiPointProblem | None = None

    def multipoint(self) -> MultiPointProblem:
        """The operating-point (and robust) problem of this problem's model and structure, kept
        with it: the composed IPOPT solver of a set of points and scenarios is built once
        (:data:`~.multipoint.KEPT_SOLVERS` are kept), not at every solve.

        Returns
        -------
        MultiPointProblem
        """
        if self._multipoint is None:
            self._multipoint = MultiPointProblem(self)
        return self._multipoint

    def prepare(self, spec: DesignSpec, **kwargs: Any) -> PreparedSolve:
        """:meth:`SpecInputs.prepare <templatedesign.design.spec_inputs.SpecInputs.prepare>`,
        on the template fitted to the start design first where ``spec.prefit`` asks for it
        (:meth:`prefitted_template`).

        Parameters
        ----------
        spec : DesignSpec
            The specification of a solve.
        **kwargs
            Passed on (``with_theta``, ``rows``, ...).
        """
        if spec.prefit:
            spec = replace(spec, template=self.prefitted_template(spec), prefit=False)
        return super().prepare(spec, **kwargs)

    def prefitted_template(self, spec: DesignSpec) -> Template:
        """The template of ``spec`` fitted to its start design's dynamics (:attr:`DesignSpec.prefit`).

        A solve with the design fixed at the start (only the dynamics and the perturbation's
        rows hold: how closely that design can follow the template), its perturbation of the
        positions filtered forward and backward by a 2nd-order Butterworth low-pass of cutoff
        :data:`PREFIT_CUTOFF_KHZ` (sampled at 1 / delta_0), added to the template. Memoised per
        template, start and solver parameters (a sweep's cases that share them fit once).

        Parameters
        ----------
        spec : DesignSpec
            The specification whose template is fitted (its ``prefit`` is ignored).
        """
        from scipy.signal import butter, filtfilt

        prep = super().prepare(replace(spec, prefit=False))
        key = (
            prep.spec.template.q.tobytes(),
            prep.x0.tobytes(),
            prep.theta.tobytes(),
            prep.nlp.structure,
        )
        memo = self.__dict__.setdefault("_prefits", {})
        if key in memo:
            return memo[key]
        nlp, m = prep.nlp, self.model
        run = evaluate_fixed_design(prep, prep.x0)
        N = nlp.structure.knots
        dy = run.x[nlp.n_p : nlp.n_p + nlp.n_dy].reshape(nlp.dy_shape, order="F") * nlp.dy_scale
        d0 = float(prep.initial[m.param_names.index(m.time_scale)])
        b, a = butter(2, min(PREFIT_CUTOFF_KHZ * 2 * d0, 0.99))
        smooth = filtfilt(b, a, dy, axis=0)
        names = list(prep.spec.template.coordinate_names)
        Y = np.array(prep.spec.template.q, dtype=float)
        cols = [names.index(m.coordinate_names[j]) for j in range(m.n)]
        velocities = None
        if nlp.state:  # positions and velocities (model order), N + 1 knots
            V = prep.theta[nlp.theta_slices["template_velocity"]].reshape(N + 1, m.n, order="F")
            V = V + m.parameter(m.time_scale).initial * smooth[:, m.n :]
            velocities = np.zeros_like(V)
            for j in range(m.n):
                Y[:, cols[j]] += smooth[:N, j]
                velocities[:, cols[j]] = V[:, j]
        else:
            for c, j in enumerate(nlp.perturbed):
                Y[:, cols[j]] += smooth[:, c]
        source = f"{prep.spec.template.source}, fitted to the start design ({run.status})"
        out = replace(prep.spec.template, q=Y, source=source, velocities=velocities)
        if len(memo) >= 16:
            memo.pop(next(iter(memo)))
        memo[key] = out
        return out

    @property
    def nlp(self) -> DesignNLP:
        """The compiled NLP of the problem's own structure (built on first use).

        A spec whose output bounds need more rows is solved with another one, the ``nlp`` of its
        :class:`PreparedSolve` (``problem.prepare(spec).nlp``).
        """
        return self._nlp_for({})

    # ------------------------------------------------------------------ inputs
    def solve(
        self,
        spec: DesignSpec,
        *,
        starts: int = 1,
        verify: bool = True,
        warm: bool | WarmStart | DesignResult = False,
        seed: int = 0,
        evaluate_initial: bool = True,
        verify_tolerance: float = VERIFY_TOLERANCE,
        phase_tolerance_deg: float = PHASE_TOLERANCE_DEG,
        on_start: Callable[[int, int], None] | None = None,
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
        warm : bool, WarmStart or DesignResult
            Start from a neighbouring solution first (sweeps): ``True`` the last successful
            solution of this problem (:attr:`last_warm_start`), or the given warm start or
            result (its ``warm_start``). Its multipliers are used when it solved an NLP of the
            same structure; a warm start that fails is followed by the cold start.
        seed : int
            Seed of the multi-start sampler.
        evaluate_initial : bool
            Also evaluate the reference design on the template (for tables).
        verify_tolerance : float
            Largest relative error of a verified design.
        phase_tolerance_deg : float
            Largest phase error of a coordinate's fundamental in a verified design [deg].
        on_start : callable, optional
            Called as ``on_start(done, total)`` after each start (progress of a multi-start).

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
        bad = [self.model.param_names[j] for j in np.flatnonzero(prep.lower > prep.upper)]
        if bad:
            raise ConfigError(
                f"lower bound above upper bound for {bad}",
                where="bounds",
                fix="correct the bounds (the frequency limits also bound the time scale)",
            )
        first = self._warm_start(warm)
        best, runs, wall = run_starts(
            self.backend, prep, starts=starts, warm=first, seed=seed, on_start=on_start
        )
        if not any(r.success for r in runs):
            # Only now, so that a successful solve never pays for it: if the linear constraints
            # and bounds admit no design at all, say which ones conflict.
            check_linear_feasibility(prep.nlp, prep.theta, prep.lower, prep.upper)
        if best.success:
            self.last_warm_start = best.warm_start(prep.nlp.structure)
        result = self.assemble(prep, best, runs, wall, evaluate_initial=evaluate_initial)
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
        result = replace(
            result, warnings=self.result_warnings(prep, spec, result, verify_tolerance)
        )
        if not result.success:
            warnings.warn(result.message, RuntimeWarning, stacklevel=2)
        return result

    def result_warnings(
        self, prep, spec: DesignSpec, result: DesignResult, tolerance: float = VERIFY_TOLERANCE
    ) -> tuple[ResultWarning, ...]:
        """The warnings of a result: two spellings of one quantity, missed requested bounds.

        Parameters
        ----------
        prep : PreparedSolve
            The prepared solve of ``spec`` (:meth:`prepare`).
        spec : DesignSpec
            The specification as given.
        result : DesignResult
            Its result (verified or not).
        tolerance : float
            Relative tolerance of a bound where the verification gives none.

        Returns
        -------
        tuple of ResultWarning
            (:mod:`~templatedesign.design.result_warnings`).
        """
        family = self.model.family
        opts = family_options(self.model, self.structure)
        # the data in effect (a preset's defaults too: a floor it sets is overridden all the same)
        conflicts = family.spelling_conflicts(self.model, self._data(spec), spec.outputs, opts)
        bounds = family.metric_bounds(self.model, self._requested_of(prep))
        missed = bound_warnings(
            bounds,
            result.metrics,
            result.verification,
            success=result.success,
            tolerance=tolerance,
        )
        return (*(ResultWarning(SPELLING_CONFLICT, m) for m in conflicts), *missed)

    def _warm_start(self, warm: bool | WarmStart | DesignResult) -> WarmStart | None:
        if isinstance(warm, WarmStart):
            return warm
        if isinstance(warm, DesignResult):
            if warm.warm_start is None:
                raise ConfigError(
                    "the result given as a warm start carries no solution with multipliers",
                    where="warm",
                    fix="pass a result of DesignProblem.solve (not one read from JSON), or warm=True",
                )
            return warm.warm_start
        return self.last_warm_start if warm else None

    def default_start(self, spec: DesignSpec) -> dict[str, Any]:
        """The cold start a solve of ``spec`` uses: what the backend is called with.

        Parameters
        ----------
        spec : DesignSpec
            The specification of a solve.

        Returns
        -------
        dict
            ``nlp`` (the NLP the spec selects), ``x0``, ``theta``, ``lbx``, ``ubx``, ``lbg``,
            ``ubg`` (of :meth:`prepare`).
        """
        prep = self.prepare(spec)
        return {
            "nlp": prep.nlp,
            "x0": prep.x0,
            "theta": prep.theta,
            "lbx": prep.lbx,
            "ubx": prep.ubx,
            "lbg": prep.lbg,
            "ubg": prep.ubg,
        }


def run_starts(
    backend: Backend,
    prep: PreparedSolve,
    *,
    starts: int = 1,
    warm: WarmStart | None = None,
    seed: int = 0,
    on_start: Callable[[int, int], None] | None = None,
) -> tuple[SolverRun, list[SolverRun], float]:
    """Run the starts of a solve: the warm start (if any), the cold start, random designs.

    Parameters
    ----------
    backend : Backend
        What solves each start.
    prep : PreparedSolve
        The prepared solve.
    starts : int
        Cold starts: the initial design, then ``starts - 1`` random designs in the bounds.
    warm : WarmStart, optional
        Tried first; with ``starts == 1`` a warm start that succeeds is the only run.
    seed : int
        Seed of the random designs.
    on_start : callable, optional
        Called as ``on_start(done, total)`` after each start.

    Returns
    -------
    best : SolverRun
        The successful run of least objective (of all runs when none succeeded).
    runs : list of SolverRun
        Every run, in order.
    wall_time_s : float
        Time of all runs [s].
    """
    rng = np.random.default_rng(seed)
    lo, hi = prep.lower, prep.upper
    x_starts: list[Callable[[], np.ndarray | WarmStart]] = []
    if warm is not None:
        x_starts.append(lambda: warm)
    x_starts.append(lambda: prep.x0)
    for _ in range(starts - 1):
        p_random = _random_design(rng, lo, hi)
        x_starts.append(lambda p_random=p_random: prep.start(p_random))
    runs: list[SolverRun] = []
    t0 = time.perf_counter()
    for start in x_starts:  # built when needed: a warm solve that succeeds needs no other
        runs.append(backend.solve(prep, start()))
        if on_start is not None:
            on_start(len(runs), len(x_starts))
        if warm is not None and runs[-1].success and starts == 1:
            break
    wall = time.perf_counter() - t0
    ok_runs = [r for r in runs if r.success]
    best = min(ok_runs or runs, key=lambda r: r.objective)
    return best, runs, wall


def _random_design(rng, lo, hi) -> np.ndarray:
    lo_f = np.where(np.isfinite(lo), lo, -1e3)
    hi_f = np.where(np.isfinite(hi), hi, 1e3)
    pos = lo_f > 0
    out = rng.uniform(lo_f, hi_f)
    out[pos] = np.exp(rng.uniform(np.log(lo_f[pos]), np.log(hi_f[pos])))
    return out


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
