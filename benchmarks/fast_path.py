"""The reduced-space solve path (``solver.backend = "reduced"``) against IPOPT, in one process.

Usage::

    python benchmarks/fast_path.py [--repeats 25] [--json]

Cold SDAB solves (default start, N = 80, ``DesignProblem.solve(spec, verify=False,
evaluate_initial=False)``) of the same NLP from the same start by IPOPT with the exact Hessian
(the default path), IPOPT with a limited-memory Hessian, and the reduced-space path, alternated
so that load from other processes affects all alike; then warm solves (from a neighbouring
design's solution, as a sweep's cases start). Keys:

``speedup_vs_ipopt``
    Median cold solve time of the IPOPT path over that of the reduced path.
``fast_vs_limited_memory``
    Median cold solve time of limited-memory IPOPT over that of the reduced path.
``fast_cold_median_s``, ``fast_iterations``, ``objective_gap_fast``
    The reduced path's median cold solve [s], iterations, and relative objective gap to IPOPT.
``fast_warm_median_s``, ``fast_warm_iterations``, ``speedup_warm_vs_ipopt``
    The same for warm solves (and IPOPT's warm median over the reduced path's).
``fast_profile``
    Where one reduced solve's time goes: Newton solves of the perturbation, the compiled
    functions (gradient, row Jacobian, Hessian of the Lagrangian, underactuation rows), the
    reduced derivatives' linear algebra, the interior-point iterations themselves, and the
    surrounding ``DesignProblem.solve`` (start, result assembly).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _solve(problem, spec, warm=False):
    t = time.perf_counter()
    r = problem.solve(spec, verify=False, evaluate_initial=False, warm=warm)
    return time.perf_counter() - t, r


def profile_fast(problem, spec) -> dict:
    """Time split of one cold reduced-space solve (wrappers around the reduced space)."""
    problem.solve(spec, verify=False, evaluate_initial=False)
    space = problem.backend.space(problem.prepare(spec).nlp)
    acc: dict[str, float] = {}

    def wrap(obj, name, key):
        f = getattr(obj, name)

        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                acc[key] = acc.get(key, 0.0) + time.perf_counter() - t

        setattr(obj, name, timed)
        return f

    names = ("point", "values", "hessian", "multipliers", "_newton")
    originals = {n: wrap(space, n, n) for n in names}
    buffers = {n: getattr(space, n) for n in ("_ua", "_jac", "_grad", "_hess")}
    evals = {n: wrap(b, "_eval", "compiled" + n) for n, b in buffers.items()}
    try:
        t = time.perf_counter()
        r = problem.solve(spec, verify=False, evaluate_initial=False)
        total = time.perf_counter() - t
    finally:
        for n, f in originals.items():
            setattr(space, n, f)
        for n, f in evals.items():
            buffers[n]._eval = f
    compiled = {k[len("compiled_") :]: v for k, v in acc.items() if k.startswith("compiled")}
    c_sum = sum(compiled.values())
    in_ipm = acc["point"] + acc["values"] + acc["hessian"] + acc.get("multipliers", 0.0)
    solver = float(r.solver["time_s"])
    return {
        "total_s": total,
        "solver_s": solver,
        "iterations": int(r.solver["iterations"]),
        "compiled_functions_s": c_sum,
        "compiled_by_function_s": compiled,
        "newton_s": acc["_newton"],
        "reduced_linear_algebra_s": in_ipm - c_sum - (acc["_newton"] - compiled.get("ua", 0.0)),
        "interior_point_own_s": solver - in_ipm,
        "around_the_solver_s": total - solver,
    }


def bench_fast_solve(repeats: int = 25) -> dict:
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem

    built = build(validate({"preset": "sdab"}))
    model, structure, spec = built.model, built.structure, built.spec
    paths = {
        "ipopt": DesignProblem(model, replace(structure, backend="ipopt")),
        "limited_memory": DesignProblem(
            model, replace(structure, backend="ipopt", hessian="limited-memory")
        ),
        "fast": DesignProblem(model, replace(structure, backend="reduced")),
    }
    times: dict[str, list[float]] = {k: [] for k in paths}
    last = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in paths.values():  # first calls (lazy loading)
            _solve(p, spec)
        for _ in range(repeats):
            for k, p in paths.items():
                dt, last[k] = _solve(p, spec)
                times[k].append(dt)
        nearby = replace(spec, data={**dict(spec.data), "min_lift_mg": 175.0})
        warm: dict[str, list[float]] = {"ipopt": [], "fast": []}
        for _ in range(repeats):
            for k in warm:
                _solve(paths[k], nearby)
                dt, last[f"{k}_warm"] = _solve(paths[k], spec, warm=True)
                warm[k].append(dt)
        prof = profile_fast(paths["fast"], spec)
    med = {k: statistics.median(v) for k, v in times.items()}
    wmed = {k: statistics.median(v) for k, v in warm.items()}
    f_ip = last["ipopt"].solver["objective"]
    return {
        "speedup_vs_ipopt": med["ipopt"] / med["fast"],
        "fast_vs_limited_memory": med["limited_memory"] / med["fast"],
        "fast_cold_median_s": med["fast"],
        "fast_ipopt_cold_median_s": med["ipopt"],
        "fast_limited_memory_cold_median_s": med["limited_memory"],
        "fast_iterations": int(last["fast"].solver["iterations"]),
        "fast_backend_used": last["fast"].solver["backend"],
        "objective_gap_fast": (f_ip - last["fast"].solver["objective"]) / abs(f_ip),
        "fast_warm_median_s": wmed["fast"],
        "fast_ipopt_warm_median_s": wmed["ipopt"],
        "fast_warm_iterations": int(last["fast_warm"].solver["iterations"]),
        "speedup_warm_vs_ipopt": wmed["ipopt"] / wmed["fast"],
        "fast_profile": prof,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=25)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    doc = bench_fast_solve(args.repeats)
    text = json.dumps(doc, indent=2)
    print(text, file=sys.stderr)
    if args.json:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
