"""Batched reduced-space solves against the unbatched reduced path, in one process.

Usage::

    python benchmarks/batched.py [--quick] [--json]

The designs are Fig. 4C's (:func:`templatedesign.reproduce.fig4c.grid` x its prescribed
tau2 / tau1 cases: 1600 SDAB designs; with ``--quick`` 128 of them, every 12th), prepared once
(cold starts, the compiled-function cache warm). Each is solved by the unbatched reduced path
(:func:`templatedesign.solvers.reduced.solve_reduced`, the reduced backend's solve without its
IPOPT fallback) and by :func:`templatedesign.solvers.reduced_batch.solve_reduced_batch` in
batches of B = 16, 64 and 128 designs, in the same process, the orders alternated so that load
from other processes affects both alike. Keys of the JSON document:

``batched_agreement_max_rel``
    Largest relative difference (design vector, objective) between the batched and the unbatched
    run of a design, over the designs both solved (B = 64).
``batched_status_mismatches``
    Designs whose status or iteration count differs between the two.
``batched_designs``, ``batched_success``, ``unbatched_success``
    Designs, and those each path solved itself (the batched path: in its batch, no fallback).
``unbatched_per_design_s``
    Unbatched solve time per design [s] (sum over the designs / designs).
``batched_per_design_s``
    By batch size: batched wall time per design [s].
``batched_speedup``
    By batch size: unbatched over batched time per design.
``batched_profile``
    Where the time of a batched solve (B = 64) goes per design [s]: the compiled functions
    (``evaluation``, by function), Newton's method on the passive rows besides its evaluations
    (``newton``: the band factorisations and solves, the line search), the reduced derivatives
    besides their evaluations (``reduced_derivatives``: Z, the products, the adjoint solve), and
    the interior-point arithmetic (``ipm``: everything else), and per batched iteration.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def fig4c_preps(quick: bool):
    """The Fig. 4C designs prepared for one compiled problem: (problem, preps)."""
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.reproduce.fig4c import _cases, grid
    from templatedesign.sweep import expand_cases

    cases = expand_cases({"preset": "sdab"}, grid=grid(False), cases=_cases(False), source="bench")
    if quick:
        cases = cases[::12][:128]
    problems, cache, preps = {}, {}, []
    for c in cases:
        b = build(validate(c.raw), cache=cache)
        preps.append(b.problem(problems).prepare(b.spec))
    nlps = {id(p.nlp) for p in preps}
    if len(nlps) != 1:
        raise RuntimeError(f"the Fig. 4C designs use {len(nlps)} compiled NLPs, expected 1")
    return preps


def _unbatched(preps, backend):
    from templatedesign.solvers.reduced import solve_reduced

    runs, total = [], 0.0
    for p in preps:
        t = time.perf_counter()
        runs.append(
            solve_reduced(
                p.nlp, p.x0, p.theta, p.lbx, p.ubx, p.lbg, p.ubg, space=backend.space(p.nlp)
            )
        )
        total += time.perf_counter() - t
    return runs, total


def _batched(preps, space, fallback, B):
    from templatedesign.solvers.reduced_batch import solve_reduced_batch

    t = time.perf_counter()
    runs = solve_reduced_batch(
        preps, [p.x0 for p in preps], space=space, fallback=fallback, batch_size=B
    )
    return runs, time.perf_counter() - t


def _agreement(single, batch) -> tuple[float, int]:
    worst, mismatch = 0.0, 0
    for a, b in zip(single, batch, strict=True):
        if a.status != b.status or a.iterations != b.iterations:
            mismatch += 1
        if a.success and b.success and b.details.get("batched"):
            dx = np.abs(a.x - b.x).max() / max(1.0, np.abs(a.x).max())
            df = abs(a.objective - b.objective) / max(abs(a.objective), 1e-12)
            worst = max(worst, float(dx), float(df))
    return worst, mismatch


def profile_batched(preps, space, fallback, B: int = 64) -> dict:
    """Time split of batched solves of ``preps`` in batches of ``B`` (wrappers)."""
    from templatedesign.solvers import reduced_batch

    acc: dict[str, float] = {}
    counts = {"iterations": 0}
    depth = {"space": 0}  # the space's methods call each other: time the outermost call

    def wrap(obj, name, key):
        f = getattr(obj, name)

        def timed(*a, **k):
            outer = depth["space"] == 0 or key == "_newton"
            depth["space"] += key != "_newton"
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                depth["space"] -= key != "_newton"
                if outer:
                    acc[key] = acc.get(key, 0.0) + time.perf_counter() - t

        setattr(obj, name, timed)
        return f

    mapped = {n: getattr(space, n) for n in ("_ua", "_fg", "_jac", "_grad", "_hess")}
    orig_call = reduced_batch._Mapped.__call__

    def call(self, *a):
        t = time.perf_counter()
        try:
            return orig_call(self, *a)
        finally:  # the NLP's functions (the band solves are timed as such, below)
            name = next((k for k, v in mapped.items() if v is self), None)
            if name is not None:
                acc["eval" + name] = acc.get("eval" + name, 0.0) + time.perf_counter() - t

    orig_hess = reduced_batch.ReducedSpaceBatch.hessian

    def hess(self, *a):
        counts["iterations"] += 1
        return orig_hess(self, *a)

    reduced_batch._Mapped.__call__ = call
    reduced_batch.ReducedSpaceBatch.hessian = hess
    originals = {
        n: wrap(space, n, n) for n in ("point", "derivatives", "hessian", "multipliers", "_newton")
    }
    orig_factor = reduced_batch.BandFactors.factor
    orig_solve = reduced_batch.BandFactors.solve

    def factor(self, *a):
        t = time.perf_counter()
        try:
            return orig_factor(self, *a)
        finally:
            acc["band"] = acc.get("band", 0.0) + time.perf_counter() - t

    def solve(self, *a, **k):
        t = time.perf_counter()
        try:
            return orig_solve(self, *a, **k)
        finally:
            acc["band"] = acc.get("band", 0.0) + time.perf_counter() - t

    reduced_batch.BandFactors.factor, reduced_batch.BandFactors.solve = factor, solve
    try:
        t = time.perf_counter()
        runs = reduced_batch.solve_reduced_batch(
            preps, [p.x0 for p in preps], space=space, fallback=fallback, batch_size=B
        )
        total = time.perf_counter() - t
    finally:
        reduced_batch._Mapped.__call__ = orig_call
        reduced_batch.ReducedSpaceBatch.hessian = orig_hess
        reduced_batch.BandFactors.factor, reduced_batch.BandFactors.solve = (
            orig_factor,
            orig_solve,
        )
        for n in originals:
            delattr(space, n)
    n = len(preps)
    ev = {k[len("eval_") :]: v / n for k, v in acc.items() if k.startswith("eval_")}
    ev_sum = sum(ev.values())
    newton = (acc["_newton"] - acc.get("eval_ua", 0.0)) / n
    in_space = sum(acc.get(k, 0.0) for k in ("point", "derivatives", "hessian", "multipliers"))
    deriv = (in_space - acc["_newton"]) / n - (ev_sum - ev.get("ua", 0.0))
    per = {
        "total": total / n,
        "evaluation": ev_sum,
        "evaluation_by_function": ev,
        "newton": newton,
        "band_factorisations_and_solves": acc.get("band", 0.0) / n,
        "reduced_derivatives": deriv,
        "ipm": (total - in_space) / n,
    }
    iters = max(counts["iterations"], 1)
    return {
        "batch_size": B,
        "designs": n,
        "succeeded_in_batch": int(sum(bool(r.details.get("batched")) for r in runs)),
        "per_design_s": per,
        "batched_iterations": counts["iterations"],
        "per_batched_iteration_s": {
            k: v * n / iters for k, v in per.items() if not isinstance(v, dict)
        },
    }


def bench_batched(quick: bool = False) -> dict:
    from templatedesign.solvers.reduced import ReducedBackend
    from templatedesign.solvers.reduced_batch import ReducedSpaceBatch

    _log("preparing the Fig. 4C designs ...")
    preps = fig4c_preps(quick)
    backend = ReducedBackend()
    space = ReducedSpaceBatch(preps[0].nlp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _unbatched(preps[:2], backend)  # first calls (lazy loading)
        for B in (16, 64, 128):  # the maps of every batch size
            _batched(preps[: min(B, len(preps))], space, backend, B)
        times: dict[str, float] = {}
        results: dict[str, list] = {}
        for B in (16, 64, 128):
            _log(f"unbatched, then batched B = {B} ...")
            single, t1 = _unbatched(preps, backend)
            times.setdefault("unbatched", 0.0)
            times["unbatched"] += t1
            results["unbatched"] = single
            results[str(B)], times[str(B)] = _batched(preps, space, backend, B)
        times["unbatched"] /= 3
        _log("profile (B = 64) ...")
        prof = profile_batched(preps, space, backend, 64)
    n = len(preps)
    single = results["unbatched"]
    worst, mismatch = _agreement(single, results["64"])
    per = {B: times[str(B)] / n for B in (16, 64, 128)}
    return {
        "batched_designs": n,
        "batched_agreement_max_rel": worst,
        "batched_status_mismatches": mismatch,
        "batched_success": int(sum(bool(r.details.get("batched")) for r in results["64"])),
        "unbatched_success": int(sum(r.success for r in single)),
        "unbatched_per_design_s": times["unbatched"] / n,
        "batched_per_design_s": {str(B): v for B, v in per.items()},
        "batched_speedup": {str(B): times["unbatched"] / n / v for B, v in per.items()},
        "batched_agreement_by_size": {
            str(B): _agreement(single, results[str(B)])[0] for B in (16, 64, 128)
        },
        "batched_profile": prof,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="128 of the 1600 Fig. 4C designs")
    ap.add_argument("--json", action="store_true", help="one JSON document on stdout")
    args = ap.parse_args(argv)
    doc = bench_batched(args.quick)
    text = json.dumps(doc, indent=2)
    print(text, file=sys.stderr)
    if args.json:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
