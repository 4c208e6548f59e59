"""Running sweep cases in a worker: one compiled solver per (model, structure), re-used.

A worker (a local process or a Dask worker) keeps, per thread, the models, templates and compiled
:class:`~templatedesign.design.solve.DesignProblem` objects it has built; every case that shares a model
and solver structure re-solves the same compiled solver with new parameters and bounds, warm-started
from the previous case of its chunk.

A cold-started sweep with ``batch > 1`` hands consecutive cases of a chunk that share one
compiled structure to one batched solve (:func:`solve_batch`), verifies them together
(:func:`verify_batch`) and reports their rows together (:func:`run_batch`).
"""

from __future__ import annotations

import datetime as _dt
import os
import socket
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from ..config.files import build
from ..config.schema import validate
from ..cycle.metrics import flat_metrics
from ..design.formulation import ALIASES
from ..errors import ConfigError, UserInputError

__all__ = [
    "run_chunk",
    "iter_chunk",
    "iter_groups",
    "run_case",
    "run_batch",
    "solve_batch",
    "verify_batch",
    "result_row",
    "failure_row",
    "set_reporting",
]

_STATE = threading.local()


def _state() -> dict[str, Any]:
    if not hasattr(_STATE, "cache"):
        _STATE.cache = {}
        _STATE.problems = {}
    return _STATE.__dict__


def _base_row(case: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {"case_id": case["case_id"], "case_index": int(case["index"])}
    name = str(case.get("raw", {}).get("formulation", "ours"))
    row["formulation"] = ALIASES.get(name, name)
    for key, value in case["inputs"].items():
        row[f"input.{key}"] = value
    return row


def failure_row(case: Mapping[str, Any], status: str, message: str, **extra: Any) -> dict[str, Any]:
    """The row of a case that produced no design (infeasible, invalid, exception)."""
    from .._version import versions

    row = _base_row(case)
    row.update(status=status, success=False, ok=False, message=message)
    row.update(extra)
    row.update({f"version.{k}": v for k, v in versions().items()})
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["finished_at"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return row


def warnings_text(found) -> str:
    """A result's warnings as the ``warnings`` column holds them: the JSON list of
    ``{"code", "message"}`` (``"[]"`` when none)."""
    import json

    return json.dumps([w.to_dict() for w in found])


def result_row(case: Mapping[str, Any], result, timings: Mapping[str, float]) -> dict[str, Any]:
    """Flatten a :class:`~templatedesign.design.solve.DesignResult` into one table row.

    Metrics are ``metric.KEY``; the per-actuator ones ``metric.actuators.NAME.FIELD`` (e.g.
    ``metric.actuators.x1.peak_force_mN``, :func:`~templatedesign.cycle.metrics.flat_metrics`).
    ``backend`` names what solved the case and ``fallback`` the reduced solve's status where it
    failed and IPOPT solved the case instead (``""`` otherwise), as the JSON ``solver`` does.
    """
    from .._version import versions

    row = _base_row(case)
    v = result.verification
    row.update(
        status=result.status,
        success=bool(result.success),
        ok=bool(result.ok),
        message=result.message if v is None or v.ok else v.message,
        objective=float(result.solver.get("objective", float("nan"))),
        iterations=int(result.solver.get("iterations", -1)),
        backend=str(result.solver.get("backend", "ipopt")),
        fallback=str(result.solver.get("fallback", "")),
        active_constraints=",".join(result.active_constraints),
        warnings=warnings_text(result.warnings),
    )
    row.update({f"param.{k}": float(x) for k, x in result.params.items()})
    row.update({f"metric.{k}": float(x) for k, x in flat_metrics(result.metrics).items()})
    if v is not None:
        row["verify.ok"] = bool(v.ok)
        row["verify.converged"] = bool(v.converged)
        row.update({f"verify.{k}_error": float(e) for k, e in v.relative_errors.items()})
        row["verify.message"] = v.message
    row.update({f"time.{k}": float(t) for k, t in timings.items()})
    row.update({f"version.{k}": x for k, x in versions().items()})
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["finished_at"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return row


def multipoint_row(case: Mapping[str, Any], res, timings: Mapping[str, float]) -> dict[str, Any]:
    """Flatten a :class:`~templatedesign.design.multipoint.MultiPointResult` into one table row.

    Shared hardware as ``param.*``; per point ``point.NAME.param.*`` (operational),
    ``point.NAME.metric.*`` and ``point.NAME.verify.ok``; per scenario the same under
    ``scenario.K.point.NAME.*`` (K counts the scenarios besides the nominal one from 1).
    """
    from .._version import versions

    row = _base_row(case)
    row.update(
        status=res.status,
        success=bool(res.success),
        ok=bool(res.ok),
        message=res.message,
        objective=float(res.solver.get("objective", float("nan"))),
        iterations=int(res.solver.get("iterations", -1)),
        backend=str(res.solver.get("backend", "ipopt")),
        fallback="",  # one joint NLP, on IPOPT from the start
        warnings=warnings_text(res.warnings),
    )
    row.update({f"param.{k}": float(x) for k, x in res.params.items()})

    def point(prefix: str, r) -> None:
        row[f"{prefix}active_constraints"] = ",".join(r.active_constraints)
        row.update(
            {f"{prefix}param.{k}": float(x) for k, x in r.params.items() if k not in res.params}
        )
        row.update({f"{prefix}metric.{k}": float(x) for k, x in flat_metrics(r.metrics).items()})
        if r.verification is not None:
            row[f"{prefix}verify.ok"] = bool(r.verification.ok)

    for name, _w, r in res.points:
        point(f"point.{name}.", r)
    for k, (_values, results) in enumerate(res.scenarios, start=1):
        for name, r in results:
            point(f"scenario.{k}.point.{name}.", r)
    row["verify.ok"] = bool(res.ok) if res.success else False
    row.update({f"time.{k}": float(t) for k, t in timings.items()})
    row["time.solve_s"] = float(res.solver.get("time_s", float("nan")))
    row.update({f"version.{k}": x for k, x in versions().items()})
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    row["finished_at"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return row


def run_case(case: Mapping[str, Any], *, warm: bool = False) -> dict[str, Any]:
    """Solve (and verify, unless the case's config disables it) one case; never raises.

    Parameters
    ----------
    case : mapping
        ``case_id``, ``index``, ``inputs`` and ``raw`` (the case's config) of a
        :class:`~templatedesign.sweep.Case`.
    warm : bool
        Warm-start from this worker's previous solution of the same solver.

    Returns
    -------
    dict
        The case's table row.
    """
    out = _solve_case(case, warm)
    return out if isinstance(out, dict) else _finish([out])[0]


@dataclass
class _Solved:
    """A case solved, its verification and row to come (:func:`_finish`)."""

    case: Mapping[str, Any]
    built: Any
    problem: Any
    #: the :class:`~templatedesign.design.results.DesignResult`, or the exception its solve raised
    result: Any
    t0: float
    t_build: float
    t_solve: float
    compiled: bool
    #: the result carries its warnings (False: a batched solve left them to :func:`_finish`)
    warned: bool = True


def _solve_case(case: Mapping[str, Any], warm: bool) -> dict[str, Any] | _Solved:
    """:func:`run_case` up to the verification: the row where none follows (a failure, a
    multi-point case, verification off or an unsuccessful solve), else the solved case."""
    st = _state()
    t0 = time.perf_counter()
    try:
        cfg = validate(case["raw"], source=f"sweep case {case['index']}")
        built = build(cfg, source=f"sweep case {case['index']}", cache=st["cache"])
        compiled = (built.model.content_hash, built.structure) not in st["problems"]
        problem = built.problem(st["problems"])
        warm = warm and not compiled
        t_build = time.perf_counter() - t0
        if built.points or built.scenarios:  # one hardware for several points / scenarios
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                mres = built.solve_points(problem, evaluate_initial=False)
            row = multipoint_row(
                case, mres, {"build_s": t_build, "total_s": time.perf_counter() - t0}
            )
            row["solver_compiled"] = compiled
            return row
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = built.solve(problem, verify=False, warm=warm, evaluate_initial=False)
        t1 = time.perf_counter()
        solved = _Solved(case, built, problem, result, t0, t_build, t1 - t0 - t_build, compiled)
        if _to_verify(solved):
            return solved
        return _finish([solved])[0]
    except Exception as exc:  # a failing case is recorded, the sweep goes on
        return exception_row(case, exc, time.perf_counter() - t0)


def _to_verify(s: _Solved) -> bool:
    """The case's config verifies and its solve succeeded."""
    r = s.result
    return s.built.config.verify.enabled and not isinstance(r, BaseException) and r.success


def _finish(solved: Sequence[_Solved]) -> list[dict[str, Any]]:
    """The rows of solved cases (one case at a time, or a batch's).

    The cases to verify (:func:`_to_verify`) are verified first, together where they share a
    model and tolerances (:func:`verify_batch`; one case alone is verified by
    :func:`~templatedesign.verify.verification.verify_design`); a case's verification time is
    its share of its group's. A verified case's warnings are found again, its simulated cycle
    known (and those of a case whose batched solve left them out, found). A result that is an
    exception, or a verification that raised, makes the case's row the exception's.
    """
    verified: dict[int, Any] = {}
    t_verify = [0.0] * len(solved)
    groups: dict[Any, list[int]] = {}
    for k, s in enumerate(solved):
        if _to_verify(s):
            v = s.built.config.verify
            key = (s.built.model.content_hash, v.tolerance, v.phase_tolerance_deg)
            groups.setdefault(key, []).append(k)
    for (_h, tol, ptol), ks in groups.items():
        t = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            got = verify_batch(solved[ks[0]].built.model, [solved[k].result for k in ks], tol, ptol)
        share = (time.perf_counter() - t) / len(ks)
        for k, v in zip(ks, got, strict=True):
            verified[k], t_verify[k] = v, share
    rows = []
    for k, s in enumerate(solved):
        t = time.perf_counter()
        spent = s.t_build + s.t_solve + t_verify[k]
        try:
            result = s.result
            if isinstance(result, BaseException):
                raise result
            if k in verified:
                if isinstance(verified[k], BaseException):
                    raise verified[k]
                result = replace(result, verification=verified[k])
            if k in verified or not s.warned:  # with the case's own tolerance
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    prep = s.problem.prepare(s.built.spec, with_theta=False)
                    found = s.problem.result_warnings(
                        prep, s.built.spec, result, s.built.config.verify.tolerance
                    )
                result = replace(result, warnings=found)
            timings = {
                "build_s": s.t_build,
                "solve_s": float(result.solver.get("time_s", s.t_solve)),
                "verify_s": t_verify[k],
                "total_s": spent + time.perf_counter() - t,
            }
            row = result_row(s.case, result, timings)
            row["solver_compiled"] = s.compiled  # False: this worker's solver was re-used
        except Exception as exc:  # noqa: BLE001 - a failing case is recorded, the sweep goes on
            row = exception_row(s.case, exc, spent + time.perf_counter() - t)
        rows.append(row)
    return rows


#: Statuses of a case whose build or solve raised (:func:`exception_row`).
INFEASIBLE, INVALID, ERROR = "infeasible", "invalid", "error"


def exception_row(case: Mapping[str, Any], exc: BaseException, total_s: float) -> dict[str, Any]:
    """The row of a case whose build or solve raised ``exc`` (``infeasible``: no design meets
    the linear constraints, ``invalid``: a bad input, else ``error`` with the traceback)."""
    from ..errors import InfeasibleDesignError

    if isinstance(exc, InfeasibleDesignError):
        return failure_row(case, INFEASIBLE, str(exc), **{"time.total_s": total_s})
    if isinstance(exc, UserInputError):
        return failure_row(case, INVALID, str(exc), **{"time.total_s": total_s})
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__, limit=8))
    return failure_row(
        case, ERROR, f"{type(exc).__name__}: {exc}", traceback=tb, **{"time.total_s": total_s}
    )


#: Set in a local worker process by its initialiser: where rows go as each case finishes, and
#: the event that tells the worker to stop after the case in progress.
_REPORT: dict[str, Any] = {}


def set_reporting(queue: Any = None, stop_event: Any = None) -> None:
    """Send each case's start and row to ``queue`` as it happens; stop when ``stop_event`` is set.

    Called by a local worker's initialiser (see :class:`~templatedesign.sweep.LocalExecutor`).
    """
    _REPORT.clear()
    if queue is not None:
        _REPORT["queue"] = queue
    if stop_event is not None:
        _REPORT["stop"] = stop_event


def solve_batch(problem, specs: Sequence[Any], *, with_warnings: bool = True) -> list[Any]:
    """Solve the specifications of one compiled problem together, cold, unverified.

    The one place a sweep worker calls the batched solve:
    :meth:`~templatedesign.design.solve.DesignProblem.solve_batch` (a design's error in its
    place); a batch that raises is solved again one by one with ``problem.solve(spec,
    verify=False, evaluate_initial=False)``, so that each specification's own failure is known.

    Parameters
    ----------
    problem : DesignProblem
        The compiled problem every specification belongs to.
    specs : sequence of DesignSpec
        Specifications (single-point, one start each).
    with_warnings : bool
        Give the batch's results their warnings (False: left empty, for a caller that finds
        them after its verification, as :func:`run_batch` does).

    Returns
    -------
    list
        Per specification, in order, its :class:`~templatedesign.design.solve.DesignResult`
        or the exception its solve raised (e.g. ``InfeasibleDesignError``).
    """
    if len(specs) > 1:
        try:
            return list(
                problem.solve_batch(
                    list(specs),
                    verify=False,
                    evaluate_initial=False,
                    return_exceptions=True,
                    with_warnings=with_warnings,
                )
            )
        except Exception:  # noqa: BLE001 - which specification failed is found below
            pass
    out: list[Any] = []
    for spec in specs:
        try:
            out.append(problem.solve(spec, verify=False, evaluate_initial=False))
        except Exception as exc:  # noqa: BLE001 - recorded as this case's failure
            out.append(exc)
    return out


def verify_batch(model, results: Sequence[Any], tolerance: float, phase_tolerance_deg: float):
    """Verify designs of one model by simulation, together where the library can.

    The one place a sweep worker verifies a batch:
    :func:`~templatedesign.verify.batch.verify_designs`; a batch that raises is verified again
    one by one (:func:`~templatedesign.verify.verification.verify_design`).

    Parameters
    ----------
    model : Model
        The model the results were solved on.
    results : sequence of DesignResult
        Successful results.
    tolerance : float
        Largest relative error of a verified design.
    phase_tolerance_deg : float
        Largest phase error of a coordinate's fundamental [deg].

    Returns
    -------
    list
        Per result, its :class:`~templatedesign.design.results.Verification` or the exception
        the simulation raised.
    """
    from ..verify import verification
    from ..verify.batch import verify_designs

    kw = {"tolerance": tolerance, "phase_tolerance_deg": phase_tolerance_deg}
    if len(results) > 1:
        try:
            return list(verify_designs(model, list(results), **kw))
        except Exception:  # noqa: BLE001 - which design failed is found below
            pass
    out: list[Any] = []
    for result in results:
        try:
            out.append(verification.verify_design(model, result, **kw))
        except Exception as exc:  # noqa: BLE001 - recorded as this case's failure
            out.append(exc)
    return out


def _batchable(built) -> bool:
    """A single-point, single-start problem: one that :func:`solve_batch` can take."""
    return not (built.points or built.scenarios) and built.config.solver.starts == 1


def run_batch(cases: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Solve cases cold together: those that share a compiled structure in one batched solve.

    Each case is validated and built on its own; the single-point, single-start ones are
    grouped by compiled problem (model, structure) and each group goes to :func:`solve_batch`,
    its successful results to :func:`verify_batch`. Other cases (operating points, robust
    scenarios, several starts) run alone (:func:`run_case`). The rows equal those of
    :func:`run_case` with ``warm=False`` case by case, except the timing columns (a batch's
    solve and verification time is shared among its cases); never raises on a case's failure.

    Parameters
    ----------
    cases : sequence of mapping
        Cases as for :func:`run_case`.

    Returns
    -------
    list of dict
        The cases' rows, in the order of ``cases``.
    """
    st = _state()
    rows: dict[int, dict[str, Any]] = {}
    groups: dict[Any, list[tuple[int, Any, float]]] = {}
    for i, case in enumerate(cases):
        t0 = time.perf_counter()
        try:
            cfg = validate(case["raw"], source=f"sweep case {case['index']}")
            built = build(cfg, source=f"sweep case {case['index']}", cache=st["cache"])
        except Exception as exc:  # noqa: BLE001 - a failing case is recorded, the sweep goes on
            rows[i] = exception_row(case, exc, time.perf_counter() - t0)
            continue
        if not _batchable(built):
            rows[i] = run_case(case, warm=False)
            continue
        key = (built.model.content_hash, built.structure)
        groups.setdefault(key, []).append((i, built, time.perf_counter() - t0))
    for key, members in groups.items():
        rows.update(_run_group(cases, key, members, st["problems"]))
    return [rows[i] for i in range(len(cases))]


def _run_group(cases, key, members, problems) -> dict[int, dict[str, Any]]:
    """Rows of the members (index, built, build time) of one compiled problem ``key``: solved
    together (:func:`solve_batch`), then verified and made rows as one case's are
    (:func:`_finish`); the problem's build is charged to the first member."""
    t0 = time.perf_counter()
    compiled = key not in problems
    try:
        problem = members[0][1].problem(problems)
    except Exception as exc:  # noqa: BLE001 - every member fails as run_case would
        t = time.perf_counter() - t0
        return {i: exception_row(cases[i], exc, t_build + t) for i, _b, t_build in members}
    t_compile = time.perf_counter() - t0
    t1 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # (the warnings are found by ``_finish``, once the designs are verified)
        results = solve_batch(problem, [b.spec for _i, b, _t in members], with_warnings=False)
    t_solve = (time.perf_counter() - t1) / len(members)
    solved = [
        _Solved(
            cases[i],
            b,
            problem,
            results[k],
            t1,
            t_build + (t_compile if k == 0 else 0.0),
            t_solve,
            compiled and k == 0,
            warned=False,
        )  # fmt: skip
        for k, (i, b, t_build) in enumerate(members)
    ]
    return dict(zip([i for i, _b, _t in members], _finish(solved), strict=True))


#: Cases of a warm-started chain whose verifications are run together (solved one after the
#: other, each from its predecessor, then verified by one batched simulation: 1.8 ms per design
#: against 9.5 ms alone, ``benchmarks/verify_batch.py``); their rows follow together, at most
#: :data:`WARM_VERIFY_WAIT_S` after the first of them started (slow cases go one by one).
WARM_VERIFY_BATCH = 16
WARM_VERIFY_WAIT_S = 1.0


#: The environment variable that overrides :data:`WARM_VERIFY_BATCH`.
WARM_VERIFY_ENV = "TEMPLATEDESIGN_WARM_VERIFY_BATCH"


def warm_verify_batch() -> int:
    """:data:`WARM_VERIFY_BATCH`, or :data:`WARM_VERIFY_ENV` if set (``1``: each case verified
    as it is solved, as before; the benchmarks' baseline).

    Raises
    ------
    ConfigError
        If the variable is set to anything but a positive whole number.
    """
    text = os.environ.get(WARM_VERIFY_ENV, "").strip()
    if not text:
        return WARM_VERIFY_BATCH
    if not (text.isdigit() and int(text) >= 1):
        raise ConfigError(
            f"{WARM_VERIFY_ENV}={text!r}: need a positive whole number of cases",
            where=WARM_VERIFY_ENV,
            fix=f"unset it for the default {WARM_VERIFY_BATCH}",
        )
    return int(text)


def iter_groups(
    cases: Sequence[Mapping[str, Any]],
    warm: bool = True,
    stop: Callable[[], bool] | None = None,
    batch: int = 1,
    on_start: Callable[[list[str]], None] | None = None,
) -> Iterator[list[dict[str, Any]]]:
    """Run consecutive cases, yielding the rows of each case (or batch) as it finishes.

    With ``batch == 1`` or ``warm``, each case is solved alone, warm-started from its
    predecessor, and the solved cases are verified together, up to :data:`WARM_VERIFY_BATCH`
    of them or those of :data:`WARM_VERIFY_WAIT_S`, their rows yielded together (in the order of the cases; a row is as
    :func:`run_case` makes it, the verification batched); a case flagged ``replay`` is solved
    only to warm-start the next one (neither verified nor yielded). Cold with ``batch > 1``, up
    to ``batch`` consecutive cases run together (:func:`run_batch`). ``stop`` is polled between
    cases (batches); the cases solved by then are verified and yielded. ``on_start`` is called
    with the ids of the cases about to run (not those replayed).
    """
    if batch <= 1 or warm:
        together = warm_verify_batch()
        waiting: list[_Solved] = []  # solved, verified together (``together`` at most)
        ok = False
        for i, case in enumerate(cases):
            if stop is not None and stop():
                break
            replay = bool(case.get("replay"))
            if on_start is not None and not replay:
                on_start([case["case_id"]])
            out = _solve_case(case, warm=warm and i > 0 and ok)
            ok = bool(out.result.success if isinstance(out, _Solved) else out.get("success"))
            if replay:  # solved only to warm-start the next case: neither verified nor yielded
                continue
            if isinstance(out, _Solved):
                waiting.append(out)
                if (
                    len(waiting) >= together
                    or time.perf_counter() - waiting[0].t0 >= WARM_VERIFY_WAIT_S
                ):
                    yield _finish(waiting)
                    waiting = []
                continue
            if waiting:  # the rows in the order of the cases
                yield _finish(waiting)
                waiting = []
            yield [out]
        if waiting:
            yield _finish(waiting)
        return
    for first in range(0, len(cases), batch):
        if stop is not None and stop():
            return
        group = [c for c in cases[first : first + batch] if not c.get("replay")]
        if group:
            if on_start is not None:
                on_start([c["case_id"] for c in group])
            yield run_batch(group)


def iter_chunk(
    cases: Sequence[Mapping[str, Any]],
    warm: bool = True,
    stop: Callable[[], bool] | None = None,
    batch: int = 1,
) -> Iterator[dict[str, Any]]:
    """Run consecutive cases, yielding each case's row as it finishes (see :func:`run_chunk`)."""
    for rows in iter_groups(cases, warm, stop, batch):
        yield from rows


def run_chunk(
    cases: Sequence[Mapping[str, Any]],
    warm: bool = True,
    stop: Callable[[], bool] | None = None,
    batch: int = 1,
) -> list[dict[str, Any]]:
    """Run consecutive cases; each one after the first is warm-started from its predecessor.

    The first case of a chunk starts cold, so a case's result does not depend on which worker ran
    the chunk or on what that worker ran before. A case flagged ``replay`` (recorded already) is
    solved only to warm-start the next one: its row is neither sent nor returned. Cold
    (``warm=False``) with ``batch > 1``, up to ``batch`` consecutive cases are solved together
    (:func:`run_batch`). ``stop`` (polled between cases, or batches) ends the chunk early; the
    case (batch) in progress always finishes. In a local worker process, the start and the rows
    of each case (batch) are also sent to the parent as they happen (:func:`set_reporting`):
    ``("start", id)`` and ``("row", row)`` for a case alone, ``("starts", ids)`` and
    ``("rows", rows)`` for a batch.
    """
    queue = _REPORT.get("queue")
    event = _REPORT.get("stop")
    if stop is None and event is not None:
        stop = event.is_set

    def started(ids: list[str]) -> None:
        if queue is not None:
            queue.put(("start", ids[0]) if len(ids) == 1 else ("starts", ids))

    rows: list[dict[str, Any]] = []
    for got in iter_groups(cases, warm, stop, batch, on_start=started):
        rows.extend(got)
        if queue is not None:
            queue.put(("row", got[0]) if len(got) == 1 else ("rows", got))
    return rows
