"""Solving many specifications of one compiled problem together: :meth:`BatchSolve.solve_batch`.

A part (mixin) of :class:`~templatedesign.design.solve.DesignProblem`. The designs of a call are
prepared one by one (:meth:`~.solve.DesignProblem.prepare`), grouped by what a batch must share
(the compiled NLP, i.e. the structure with the rows their output bounds need, then, inside the
solver, the free variables and the pattern of finite and equal bounds), solved by the batched
reduced-space interior point (:func:`~templatedesign.solvers.reduced_batch.solve_reduced_batch`,
each design from its cold start; a design the batch does not solve is solved again on its own:
the unbatched reduced solve, then IPOPT) and assembled exactly as :meth:`~.solve.DesignProblem.solve`
assembles a result. A problem on IPOPT (``solver.backend = "ipopt"``), or one the reduced path does not serve
(:func:`~templatedesign.solvers.backends.reduced_serves`: not ``perturb = "passive"``, the
limited-memory Hessian, ...; under ``"auto"`` also what ``auto`` leaves to IPOPT), is solved
design by design with the problem's own backend.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from ..errors import ConfigError, UserInputError
from ..solvers.backends import AutoBackend, reduced_serves
from ..solvers.reduced import ReducedBackend
from ..solvers.reduced_batch import ReducedSpaceBatch, solve_reduced_batch
from ..verify.batch import verify_designs
from .feasibility import check_linear_feasibility
from .results import PHASE_TOLERANCE_DEG, VERIFY_TOLERANCE, DesignResult, DesignSpec

__all__ = ["BATCH_SIZE", "BatchSolve"]

#: Designs solved together by default (``solve_batch(batch_size=...)``).
BATCH_SIZE = 128


class BatchSolve:
    """The batched half of :class:`~templatedesign.design.solve.DesignProblem` (a mixin)."""

    def solve_batch(
        self,
        specs: Sequence[DesignSpec],
        *,
        verify: bool = False,
        evaluate_initial: bool = False,
        starts: int = 1,
        batch_size: int = BATCH_SIZE,
        verify_tolerance: float = VERIFY_TOLERANCE,
        phase_tolerance_deg: float = PHASE_TOLERANCE_DEG,
        return_exceptions: bool = False,
        with_warnings: bool = True,
    ) -> list[DesignResult | Exception]:
        """Solve the designs of ``specs`` together (cold starts); one result per spec.

        Each result is the one ``solve(spec, verify=verify, evaluate_initial=evaluate_initial)``
        gives on the reduced path (``solver.backend = "reduced"``) to round-off, with
        ``solver["batched"]`` (True where the batch solved it) and ``solver["batch_size"]``.

        Parameters
        ----------
        specs : sequence of DesignSpec
            The specifications.
        verify : bool
            Simulate each optimal design, together
            (:func:`~templatedesign.verify.batch.verify_designs`).
        evaluate_initial : bool
            Also evaluate each reference design on its template.
        starts : int
            Starts per design: 1 (the cold start; more are refused, use :meth:`solve`).
        batch_size : int
            Largest number of designs solved together.
        verify_tolerance : float
            Largest relative error of a verified design.
        phase_tolerance_deg : float
            Largest phase error of a verified design [deg].
        return_exceptions : bool
            Put a design's error (e.g. :class:`~templatedesign.errors.InfeasibleDesignError`,
            a :class:`~templatedesign.errors.ConfigError` of its bounds) in its place of the
            list instead of raising it.
        with_warnings : bool
            Give each result its warnings (:meth:`~.solve.DesignProblem.result_warnings`);
            False leaves those of the batched designs empty, for a caller that computes them
            itself once it has verified the designs (a sweep worker).

        Returns
        -------
        list of DesignResult
            In the order of ``specs`` (an exception in a design's place with
            ``return_exceptions``).

        Raises
        ------
        ConfigError
            ``starts != 1``; a spec's bounds (as :meth:`solve`).
        InfeasibleDesignError
            A design no start solved whose linear constraints and bounds admit no design.
        """
        if starts != 1:
            raise ConfigError(
                f"starts = {starts}: a batched solve runs the cold start of each design",
                where="solve_batch",
                fix="use DesignProblem.solve(spec, starts=...) for a multi-start",
            )
        out: list[Any] = [None] * len(specs)
        preps: dict[int, Any] = {}
        for i, spec in enumerate(specs):
            try:
                preps[i] = self._batch_prepare(spec)
            except UserInputError as exc:
                if not return_exceptions:
                    raise
                out[i] = exc
        groups: dict[int, list[int]] = {}
        for i, prep in preps.items():
            groups.setdefault(id(prep.nlp), []).append(i)
        runs: dict[int, Any] = {}
        for members in groups.values():
            nlp = preps[members[0]].nlp
            space = self._batch_space(nlp)
            if space is None:  # not for the reduced path: one by one, with the problem's backend
                for i in members:
                    try:
                        out[i] = self.solve(
                            specs[i],
                            verify=verify,
                            evaluate_initial=evaluate_initial,
                            verify_tolerance=verify_tolerance,
                            phase_tolerance_deg=phase_tolerance_deg,
                        )
                    except UserInputError as exc:
                        if not return_exceptions:
                            raise
                        out[i] = exc
                continue
            group = [preps[i] for i in members]
            t0 = time.perf_counter()
            done = solve_reduced_batch(
                group,
                [p.x0 for p in group],
                space=space,
                fallback=self._batch_fallback(),
                batch_size=batch_size,
            )
            wall = time.perf_counter() - t0
            for i, run in zip(members, done, strict=True):
                runs[i] = (run, wall)
        assembled: dict[int, DesignResult] = {}
        for i, (run, _wall) in sorted(runs.items()):
            try:
                assembled[i] = self._batch_result(preps[i], run, evaluate_initial=evaluate_initial)
            except UserInputError as exc:
                if not return_exceptions:
                    raise
                out[i] = exc
        if verify:
            assembled = self._batch_verify(assembled, verify_tolerance, phase_tolerance_deg)
        for i, result in assembled.items():
            if with_warnings:
                found = self.result_warnings(preps[i], specs[i], result, verify_tolerance)
                result = replace(result, warnings=found)
            if not result.success:
                warnings.warn(result.message, RuntimeWarning, stacklevel=2)
            out[i] = result
        return out

    # ------------------------------------------------------------------ parts
    def _batch_prepare(self, spec: DesignSpec):
        """:meth:`prepare` with :meth:`solve`'s check of the bounds."""
        prep = self.prepare(spec)
        bad = [self.model.param_names[j] for j in (prep.lower > prep.upper).nonzero()[0]]
        if bad:
            raise ConfigError(
                f"lower bound above upper bound for {bad}",
                where="bounds",
                fix="correct the bounds (the frequency limits also bound the time scale)",
            )
        return prep

    def _batch_space(self, nlp) -> ReducedSpaceBatch | None:
        """The batched reduced space of ``nlp`` (kept per structure), or None where the reduced
        path does not serve it."""
        if isinstance(self.backend, AutoBackend):  # "auto": batched where the reduced path serves
            if reduced_serves(nlp):
                return None
        elif not isinstance(self.backend, ReducedBackend):  # IPOPT asked for: design by design
            return None
        spaces = self.__dict__.setdefault("_batch_spaces", {})
        key = nlp.structure
        if key not in spaces or (spaces[key] is not None and spaces[key].nlp is not nlp):
            space = None
            if "hess_lag" in nlp.derivatives:
                try:
                    space = ReducedSpaceBatch(nlp)
                except ConfigError:
                    space = None
            spaces[key] = space
        return spaces[key]

    def _batch_fallback(self) -> ReducedBackend:
        """What solves a design the batch did not: the problem's reduced backend (or one kept for
        the batched solves)."""
        if isinstance(self.backend, ReducedBackend):
            return self.backend
        if isinstance(self.backend, AutoBackend):  # its own reduced path (and its spaces)
            return self.backend.reduced()
        return self.__dict__.setdefault("_batch_backend", ReducedBackend())

    def _batch_result(self, prep, run, *, evaluate_initial) -> DesignResult:
        """A design's result from its run, assembled as :meth:`solve` assembles it (before its
        verification and warnings)."""
        if not run.success:
            check_linear_feasibility(prep.nlp, prep.theta, prep.lower, prep.upper)
        if run.success:
            self.last_warm_start = run.warm_start(prep.nlp.structure)
        if isinstance(self.backend, AutoBackend):  # why "auto" took this path
            run = replace(run, details={**run.details, "backend_choice": "reduced"})
        result = self.assemble(prep, run, [run], run.time_s, evaluate_initial=evaluate_initial)
        extra = {
            **result.solver.extra,
            "batched": bool(run.details.get("batched", False)),
            "batch_size": int(run.details.get("batch_size", 1)),
        }
        return replace(result, solver=replace(result.solver, extra=extra))

    def _batch_verify(
        self, results: dict[int, DesignResult], tolerance: float, phase_tolerance_deg: float
    ) -> dict[int, DesignResult]:
        """Verify the designs of a batch by simulation, together
        (:func:`~templatedesign.verify.batch.verify_designs`; the one place a batched solve
        verifies)."""
        keys = list(results)
        found = verify_designs(
            self.model,
            [results[i] for i in keys],
            tolerance=tolerance,
            phase_tolerance_deg=phase_tolerance_deg,
        )
        out = {}
        for i, ver in zip(keys, found, strict=True):
            out[i] = replace(results[i], verification=ver)
            if not ver.ok:
                warnings.warn("VERIFICATION FAILED: " + ver.message, RuntimeWarning, stacklevel=4)
        return out
