"""Running sweep cases in a worker: one compiled solver per (model, structure), re-used.

A worker (a local process or a Dask worker) keeps, per thread, the models, templates and compiled
:class:`~templatedesign.design.solve.DesignProblem` objects it has built; every case that shares a model
and solver structure re-solves the same compiled solver with new parameters and bounds, warm-started
from the previous case of its chunk.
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
from dataclasses import replace
from typing import Any

from ..config.files import build
from ..config.schema import validate
from ..cycle.metrics import flat_metrics
from ..design.formulation import ALIASES
from ..errors import UserInputError

__all__ = ["run_chunk", "iter_chunk", "run_case", "result_row", "failure_row", "set_reporting"]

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
    from ..errors import InfeasibleDesignError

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
            t_verify = 0.0
            if cfg.verify.enabled and result.success:
                result = replace(result, verification=built.verify(result))
                # the warnings again, now that the simulated cycle is known
                prep = problem.prepare(built.spec, with_theta=False)
                found = problem.result_warnings(prep, built.spec, result, cfg.verify.tolerance)
                result = replace(result, warnings=found)
                t_verify = time.perf_counter() - t1
        timings = {
            "build_s": t_build,
            "solve_s": float(result.solver.get("time_s", t1 - t0 - t_build)),
            "verify_s": t_verify,
            "total_s": time.perf_counter() - t0,
        }
        row = result_row(case, result, timings)
        row["solver_compiled"] = compiled  # False: this worker's solver was re-used
        return row
    except InfeasibleDesignError as exc:
        return failure_row(
            case, "infeasible", str(exc), **{"time.total_s": time.perf_counter() - t0}
        )
    except UserInputError as exc:
        return failure_row(case, "invalid", str(exc), **{"time.total_s": time.perf_counter() - t0})
    except Exception as exc:  # a failing case is recorded, the sweep goes on
        return failure_row(
            case,
            "error",
            f"{type(exc).__name__}: {exc}",
            traceback=traceback.format_exc(limit=8),
            **{"time.total_s": time.perf_counter() - t0},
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


def iter_chunk(
    cases: Sequence[Mapping[str, Any]],
    warm: bool = True,
    stop: Callable[[], bool] | None = None,
) -> Iterator[dict[str, Any]]:
    """Run consecutive cases, yielding each case's row as it finishes (see :func:`run_chunk`)."""
    previous: dict[str, Any] | None = None
    for i, case in enumerate(cases):
        if stop is not None and stop():
            return
        ok = previous is not None and previous.get("success", False)
        previous = run_case(case, warm=warm and i > 0 and ok)
        if not case.get("replay"):
            yield previous


def run_chunk(
    cases: Sequence[Mapping[str, Any]],
    warm: bool = True,
    stop: Callable[[], bool] | None = None,
) -> list[dict[str, Any]]:
    """Run consecutive cases; each one after the first is warm-started from its predecessor.

    The first case of a chunk starts cold, so a case's result does not depend on which worker ran
    the chunk or on what that worker ran before. A case flagged ``replay`` (recorded already) is
    solved only to warm-start the next one: its row is neither sent nor returned. ``stop`` (polled between cases) ends the chunk
    early; the case in progress always finishes. In a local worker process, each case's start and
    row are also sent to the parent as they happen (:func:`set_reporting`).
    """
    queue = _REPORT.get("queue")
    event = _REPORT.get("stop")
    if stop is None and event is not None:
        stop = event.is_set
    rows: list[dict[str, Any]] = []
    previous: dict[str, Any] | None = None
    for i, case in enumerate(cases):
        if stop is not None and stop():
            break
        replay = bool(case.get("replay"))
        if queue is not None and not replay:
            queue.put(("start", case["case_id"]))
        ok = previous is not None and previous.get("success", False)
        previous = run_case(case, warm=warm and i > 0 and ok)
        if replay:  # solved again only to warm-start the next case: recorded already
            continue
        rows.append(previous)
        if queue is not None:
            queue.put(("row", rows[-1]))
    return rows
