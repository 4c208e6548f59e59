"""Where a sweep's time goes besides the solves: its overhead per part, per case.

Usage::

    python benchmarks/sweep_overhead.py            # table on stdout (200 designs)
    python benchmarks/sweep_overhead.py --json     # one JSON document on stdout (table on stderr)
    python benchmarks/sweep_overhead.py --quick    # 40 designs, fewer repetitions

The sweep is ``sweep_designs_per_s``'s of ``benchmarks/run.py``: SDAB, min lift x k_phi, every
design verified, on a warm on-disk cache (run a sweep once before). Each part is measured in this
process (or in fresh interpreters, for the start-up) together with the way it was done before
(the *baseline*), alternating between the two, so that load from other processes affects both
alike; reported figures are medians. ``ratio`` is baseline / now (above 1: faster now).

Parts (``parts`` in the JSON document; ``per_case_ms`` now, ``baseline_per_case_ms``, ``ratio``):

``worker_import``
    A fresh interpreter importing what a sweep worker imports (once per worker; per case: divided
    by the cases per worker). Baseline: the sweep package as it was imported before (its
    ``__init__`` brought the runner, the store and the summaries, hence pandas and pyarrow).
``worker_first_build``
    The first case's config build and solver construction in a fresh worker (the model and the
    compiled NLP from the on-disk cache), per worker; no baseline (unchanged).
``worker_exit``
    Shutting down the pool of two workers (the sweep waits for it), per worker. Baseline: workers
    that tear their interpreter down on exit; now they leave at once (their queue flushed).
``transfer``
    Pickling the case to the worker, and the queue messages back (the case's start and its row),
    through a ``spawn`` queue. Baseline: two messages per case; now one ``starts`` and one
    ``rows`` message per batch.
``validate``, ``build``
    :func:`~templatedesign.config.schema.validate` and :func:`~templatedesign.config.files.build`
    of a case's config (models and templates memoised as in a worker).
``assembly``
    The result's warnings (``prepare`` + ``result_warnings``) and its table row
    (:func:`~templatedesign.sweep.worker.result_row`).
``commit``
    :meth:`~templatedesign.sweep.ResultStore.add` of the rows (JSON, one SQLite transaction).
    Baseline: one transaction per case; now one per batch.
``export``
    The final Parquet export of all rows, and reading the table back (``run_sweep``'s result).

Parts of a cold sweep in batches (``batched_parts``; per case, no baseline: compare runs of two
versions of the library): ``expand``, ``worker_import``, ``worker_exit``, ``transfer``,
``commit`` and ``export`` as above, and

``worker_first_batch``
    What a fresh worker's first batch (2 cases, through to their rows) takes above its second
    one: the model, the template, the NLP and its compiled functions loaded from the on-disk
    cache, the solvers' set-up (``worker_first_batch_extra_s``; per case: divided by the cases
    per worker). ``worker_first_batch_s`` and ``worker_second_batch_s`` are the two batches.
``batch``
    :func:`~templatedesign.sweep.worker.run_batch` of ``--batch`` cases (at most the sweep's)
    in this process, its problem built, less the batched solver
    (:func:`~templatedesign.solvers.reduced_batch.solve_reduced_batch`) and the verification
    (:func:`~templatedesign.verify.batch.verify_designs`): each case's validate and build, the
    results' assembly, warnings and rows. ``batched_reference``: the solver's and the
    verification's time per case of that batch.

Reference (not overhead): ``solve`` and ``verify`` per case. Whole sweeps (``sweeps``): the same
cases on 2 workers, warm-started one at a time (what ``sweep_designs_per_s`` runs), cold one at a
time, and cold in batches of ``--batch`` (default 64).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import pickle
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import asdict, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

_IMPORT_NOW = "import templatedesign.sweep.worker, templatedesign.sweep.executors"
_IMPORT_BEFORE = (
    _IMPORT_NOW + ", templatedesign.sweep.runner, templatedesign.sweep.store, "
    "templatedesign.sweep.summary"
)


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _grid(n: int) -> dict:
    import numpy as np

    n_k = 10 if n >= 100 else 5
    n_l = max(1, n // n_k)
    return {
        "constraints.min_lift_mg": [float(v) for v in np.linspace(150.0, 210.0, n_l)],
        "model.k_phi": [float(v) for v in np.linspace(24.0, 36.0, n_k)],
    }


def _fresh_import(code: str) -> float:
    snippet = f"import time; t = time.perf_counter(); {code}; print(time.perf_counter() - t)"
    out = subprocess.run(
        [sys.executable, "-c", snippet], capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip())


def _first_build() -> float:
    """The first case's build + solver construction in a fresh interpreter [s]."""
    snippet = (
        "import time\n"
        "from templatedesign.sweep import worker\n"
        "from templatedesign.config.files import build\n"
        "from templatedesign.config.schema import validate\n"
        "t = time.perf_counter()\n"
        "st = worker._state()\n"
        "b = build(validate({'preset': 'sdab'}), cache=st['cache'])\n"
        "b.problem(st['problems'])\n"
        "print(time.perf_counter() - t)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", snippet], capture_output=True, text=True, check=True
    )
    return float(out.stdout.strip())


def _reduced_cases(n: int) -> list[dict]:
    """``n`` cases of the grid on the reduced path (what a batched sweep solves), as dicts."""
    from templatedesign.sweep import expand_cases

    base = {"preset": "sdab", "solver": {"backend": "reduced"}}
    return [asdict(c) for c in expand_cases(base, grid=_grid(max(n, 10)))][:n]


def _first_batch(cases_file: str) -> tuple[float, float]:
    """A fresh worker's first batch of 2 cases and its second one, through to their rows [s]:
    what the first batch pays above the second is the worker's first build (the model, the
    template, the NLP and the loading of its compiled functions, the solver's set-up)."""
    snippet = (
        "import pickle, time, warnings\n"
        "warnings.simplefilter('ignore')\n"
        f"cases = pickle.load(open({cases_file!r}, 'rb'))\n"
        "from templatedesign.sweep import worker\n"
        "t = time.perf_counter()\n"
        "worker.run_batch(cases[:2])\n"
        "t1 = time.perf_counter()\n"
        "worker.run_batch(cases[2:4])\n"
        "print(t1 - t, time.perf_counter() - t1)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", snippet], capture_output=True, text=True, check=True
    )
    first, second = (float(v) for v in out.stdout.split())
    return first, second


def _batch_overhead(cases: list[dict], reps: int) -> tuple[float, float, float]:
    """Per case of a batch (:func:`~templatedesign.sweep.worker.run_batch` in this process,
    its problem built): the time outside the batched solver and the verification (validate,
    build, assembly of the results, warnings, rows), the solver's and the verification's [s]."""
    import templatedesign.design.batch as design_batch
    import templatedesign.verify.batch as verify_batch
    from templatedesign.sweep import worker

    spent = {"solve": 0.0, "verify": 0.0}

    def timed(fn, key):
        def wrapper(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[key] += time.perf_counter() - t

        return wrapper

    solve, verify = design_batch.solve_reduced_batch, verify_batch.verify_designs
    design_batch.solve_reduced_batch = timed(solve, "solve")
    verify_batch.verify_designs = timed(verify, "verify")
    over, sol, ver = [], [], []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            worker.run_batch(cases[:2])  # the problem built and loaded
            for _ in range(reps):
                spent.update(solve=0.0, verify=0.0)
                t = time.perf_counter()
                worker.run_batch(cases)
                wall = time.perf_counter() - t
                over.append((wall - spent["solve"] - spent["verify"]) / len(cases))
                sol.append(spent["solve"] / len(cases))
                ver.append(spent["verify"] / len(cases))
    finally:
        design_batch.solve_reduced_batch, verify_batch.verify_designs = solve, verify
    return statistics.median(over), statistics.median(sol), statistics.median(ver)


def _import_worker(_: int) -> int:
    import os

    import templatedesign.sweep.worker  # noqa: F401 - what a sweep worker has loaded

    return os.getpid()


def _exit_cost(quick: bool) -> float:
    """Shutting down a pool of two workers that imported the sweep worker [s]: with the
    workers' initialiser (``quick``: they leave without tearing the interpreter down) or
    without (the baseline)."""
    import os
    from concurrent.futures import ProcessPoolExecutor

    from templatedesign.sweep.executors import _worker_init

    ctx = multiprocessing.get_context("spawn")
    q, ev = ctx.Queue(), ctx.Event()
    kw = {"initializer": _worker_init, "initargs": (os.getpid(), q, ev)} if quick else {}
    pool = ProcessPoolExecutor(2, mp_context=ctx, **kw)
    for f in [pool.submit(_import_worker, i) for i in range(4)]:
        f.result()
    t = time.perf_counter()
    pool.shutdown(wait=True)
    return time.perf_counter() - t


def _queue_cost(payloads: list, reps: int) -> float:
    """Median time of putting ``payloads`` on a spawn queue and getting them back [s]."""
    q = multiprocessing.get_context("spawn").Queue()
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        for p in payloads:
            q.put(p)
        for _ in payloads:
            q.get()
        times.append(time.perf_counter() - t)
    q.close()
    return statistics.median(times)


def _per_case_parts(cases: list[dict]) -> tuple[dict, list[dict]]:
    """Validate, build, solve, verify, assembly per case, as a worker runs them [s each]."""
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.sweep import worker

    st = worker._state()
    parts: dict[str, list[float]] = {}
    rows = []

    def tic(key: str, t: float) -> float:
        now = time.perf_counter()
        parts.setdefault(key, []).append(now - t)
        return now

    for case in cases:
        t = time.perf_counter()
        cfg = validate(case["raw"], source="case")
        t = tic("validate", t)
        built = build(cfg, source="case", cache=st["cache"])
        problem = built.problem(st["problems"])
        t = tic("build", t)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = built.solve(problem, verify=False, warm=False, evaluate_initial=False)
            t = tic("solve", t)
            result = replace(result, verification=built.verify(result))
            t = tic("verify", t)
        prep = problem.prepare(built.spec, with_theta=False)
        found = problem.result_warnings(prep, built.spec, result, cfg.verify.tolerance)
        row = worker.result_row(case, replace(result, warnings=found), {"total_s": 0.0})
        tic("assembly", t)
        rows.append(row)
    # the first case builds the model and loads the solver: that is the worker's first build
    return {k: statistics.median(v[1:] or v) for k, v in parts.items()}, rows


def _commit_cost(rows: list[dict], group: int, reps: int) -> float:
    """Median time per row of committing ``rows`` in transactions of ``group`` rows [s]."""
    from templatedesign.sweep import ResultStore

    times = []
    for _ in range(reps):
        with tempfile.TemporaryDirectory(prefix="sweep-overhead-") as tmp:
            store = ResultStore(Path(tmp) / "r.parquet", owner="bench", export_interval_s=1e9)
            t = time.perf_counter()
            for i in range(0, len(rows), group):
                store.add(rows[i : i + group])
            times.append((time.perf_counter() - t) / len(rows))
            store.close()
    return statistics.median(times)


def _export_cost(rows: list[dict]) -> tuple[float, float]:
    """The final export of ``rows`` and reading the table back [s]."""
    from templatedesign.sweep import ResultStore, read_results

    with tempfile.TemporaryDirectory(prefix="sweep-overhead-") as tmp:
        path = Path(tmp) / "r.parquet"
        store = ResultStore(path, owner="bench", export_interval_s=1e9)
        store.add(rows)
        t = time.perf_counter()
        store.close()
        export = time.perf_counter() - t
        t = time.perf_counter()
        read_results(path)
        return export, time.perf_counter() - t


def _sweep(n: int, workers: int, warm: bool, batch: int) -> dict:
    from templatedesign.sweep import run_sweep

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = time.perf_counter()
        res = run_sweep({"preset": "sdab"}, grid=_grid(n), workers=workers, warm=warm, batch=batch)
        wall = time.perf_counter() - t
    tab = res.table
    return {
        "warm": warm,
        "batch": batch,
        "designs": len(tab),
        "ok": int(tab["ok"].sum()),
        "wall_s": wall,
        "designs_per_s": len(tab) / wall,
    }


def run(n: int, reps: int, batch: int, workers: int = 2) -> dict:
    from templatedesign.sweep import expand_cases

    per_worker = math.ceil(n / workers)
    _log(f"{n} SDAB cases, {workers} workers, batch {batch}, {reps} repetitions")
    t = time.perf_counter()
    cases = [asdict(c) for c in expand_cases({"preset": "sdab"}, grid=_grid(n))]
    expand = (time.perf_counter() - t) / n

    _log("worker start-up (fresh interpreters) ...")
    now_i, before_i, first = [], [], []
    for _ in range(reps):
        now_i.append(_fresh_import(_IMPORT_NOW))
        before_i.append(_fresh_import(_IMPORT_BEFORE))
    for _ in range(max(1, reps // 2)):
        first.append(_first_build())
    red = _reduced_cases(max(4, min(n, batch)))
    firsts, seconds = [], []
    with tempfile.TemporaryDirectory(prefix="sweep-overhead-") as tmp:
        path = str(Path(tmp) / "cases.pkl")
        Path(path).write_bytes(pickle.dumps(red))
        for _ in range(max(1, reps // 2)):
            f, sec = _first_batch(path)
            firsts.append(f)
            seconds.append(sec)
    exit_now, exit_before = [], []
    for _ in range(max(1, reps // 2)):
        exit_now.append(_exit_cost(True))
        exit_before.append(_exit_cost(False))

    _log("per-case parts (in this process) ...")
    sample = cases[: min(n, 24 if reps < 5 else 60)]
    parts, rows = _per_case_parts(sample)
    _log(f"a batch of {len(red)} cases on the reduced path (in this process) ...")
    b_over, b_solve, b_verify = _batch_overhead(red, max(1, reps // 2))
    rows = [dict(rows[i % len(rows)], case_id=f"c{i}", case_index=i) for i in range(n)]

    _log("transfer, commit, export ...")
    task = pickle.dumps(cases[0])
    t = time.perf_counter()
    for _ in range(200):
        pickle.loads(pickle.dumps(cases[0]))
    case_pickle = (time.perf_counter() - t) / 200
    k = min(batch, len(rows))
    one = [m for r in rows[:k] for m in (("start", r["case_id"]), ("row", r))]
    grouped = [("starts", [r["case_id"] for r in rows[:k]]), ("rows", rows[:k])]
    q_before = _queue_cost(one, reps) / k
    q_now = _queue_cost(grouped, reps) / k
    c_before = _commit_cost(rows, 1, reps)
    c_now = _commit_cost(rows, k, reps)
    export, read = _export_cost(rows)

    def part(now: float, before: float | None = None) -> dict:
        d = {"per_case_ms": now * 1e3}
        if before is not None:
            d.update(baseline_per_case_ms=before * 1e3, ratio=before / now if now > 0 else None)
        return d

    imp_now, imp_before = statistics.median(now_i), statistics.median(before_i)
    doc = {
        "cases": n,
        "workers": workers,
        "batch": batch,
        "repetitions": reps,
        "case_bytes": len(task),
        "row_bytes": len(pickle.dumps(rows[0])),
        "worker_import_s": imp_now,
        "worker_import_baseline_s": imp_before,
        "worker_first_build_s": statistics.median(first),
        "worker_exit_s": statistics.median(exit_now),
        "worker_exit_baseline_s": statistics.median(exit_before),
        "parts": {
            "expand": part(expand),
            "worker_import": part(imp_now / per_worker, imp_before / per_worker),
            "worker_first_build": part(statistics.median(first) / per_worker),
            "worker_exit": part(
                statistics.median(exit_now) / per_worker,
                statistics.median(exit_before) / per_worker,
            ),
            "transfer": part(case_pickle + q_now, case_pickle + q_before),
            "validate": part(parts["validate"]),
            "build": part(parts["build"]),
            "assembly": part(parts["assembly"]),
            "commit": part(c_now, c_before),
            "export": part((export + read) / n),
        },
        "reference": {"solve_ms": parts["solve"] * 1e3, "verify_ms": parts["verify"] * 1e3},
    }
    over = sum(p["per_case_ms"] for p in doc["parts"].values())
    base = sum(p.get("baseline_per_case_ms", p["per_case_ms"]) for p in doc["parts"].values())
    work = parts["solve"] * 1e3 + parts["verify"] * 1e3
    doc["overhead_per_case_ms"] = over
    doc["overhead_baseline_per_case_ms"] = base
    doc["overhead_share"] = over / (over + work)
    doc["overhead_share_baseline"] = base / (base + work)
    # a cold sweep in batches: the first batch's extra, the batch's own overhead per case
    extra = max(0.0, statistics.median(firsts) - statistics.median(seconds))
    doc["worker_first_batch_s"] = statistics.median(firsts)
    doc["worker_second_batch_s"] = statistics.median(seconds)
    doc["worker_first_batch_extra_s"] = extra
    doc["batched_parts"] = {
        "expand": doc["parts"]["expand"],
        "worker_import": doc["parts"]["worker_import"],
        "worker_first_batch": part(extra / per_worker),
        "worker_exit": doc["parts"]["worker_exit"],
        "transfer": doc["parts"]["transfer"],
        "batch": part(b_over),
        "commit": doc["parts"]["commit"],
        "export": doc["parts"]["export"],
    }
    doc["batched_reference"] = {
        "batch_cases": len(red),
        "solve_ms": b_solve * 1e3,
        "verify_ms": b_verify * 1e3,
    }
    b_total = sum(p["per_case_ms"] for p in doc["batched_parts"].values())
    doc["batched_overhead_per_case_ms"] = b_total
    doc["batched_overhead_share"] = b_total / (b_total + (b_solve + b_verify) * 1e3)

    _log("whole sweeps on 2 workers ...")
    doc["sweeps"] = [
        _sweep(n, workers, True, 1),
        _sweep(n, workers, False, 1),
        _sweep(n, workers, False, batch),
    ]
    return doc


def table(doc: dict) -> str:
    lines = [
        f"sweep overhead: {doc['cases']} SDAB designs, {doc['workers']} workers, batch "
        f"{doc['batch']} (medians of {doc['repetitions']})",
        f"{'part':20s} {'ms/case':>9s} {'baseline':>9s} {'ratio':>7s}",
    ]
    for name, p in doc["parts"].items():
        b = p.get("baseline_per_case_ms")
        r = p.get("ratio")
        lines.append(
            f"{name:20s} {p['per_case_ms']:9.3f} "
            f"{'' if b is None else f'{b:9.3f}':>9s} {'' if r is None else f'{r:7.2f}':>7s}"
        )
    ref = doc["reference"]
    lines += [
        f"{'overhead, total':20s} {doc['overhead_per_case_ms']:9.3f} "
        f"{doc['overhead_baseline_per_case_ms']:9.3f}",
        f"reference: solve {ref['solve_ms']:.2f} ms, verify {ref['verify_ms']:.2f} ms per case; "
        f"overhead share {doc['overhead_share']:.1%} (baseline "
        f"{doc['overhead_share_baseline']:.1%})",
        f"worker import {doc['worker_import_s']:.2f} s (baseline "
        f"{doc['worker_import_baseline_s']:.2f} s), first build {doc['worker_first_build_s']:.2f} s, "
        f"pool shutdown {doc['worker_exit_s']:.2f} s (baseline {doc['worker_exit_baseline_s']:.2f} s)",
    ]
    br = doc["batched_reference"]
    lines.append(
        f"batched ({br['batch_cases']} cases a batch, reduced path): "
        + ", ".join(f"{k} {p['per_case_ms']:.3f}" for k, p in doc["batched_parts"].items())
        + f" ms/case; total {doc['batched_overhead_per_case_ms']:.3f} ms/case against solve "
        f"{br['solve_ms']:.2f} + verify {br['verify_ms']:.2f} ms/case (share "
        f"{doc['batched_overhead_share']:.1%}); first batch {doc['worker_first_batch_s']:.2f} s, "
        f"second {doc['worker_second_batch_s']:.2f} s (2 cases each)"
    )
    for s in doc["sweeps"]:
        lines.append(
            f"sweep warm={s['warm']!s:5s} batch={s['batch']:<4d} {s['designs']} designs "
            f"({s['ok']} verified) in {s['wall_s']:.2f} s: {s['designs_per_s']:.1f} designs/s"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    ap.add_argument("--quick", action="store_true", help="40 designs, fewer repetitions")
    ap.add_argument("--batch", type=int, default=64, help="batch size of the batched sweep")
    args = ap.parse_args(argv)
    if args.batch < 1:
        ap.error("--batch: need at least 1")
    doc = run(40 if args.quick else 200, 3 if args.quick else 7, args.batch)
    if args.json:
        print(table(doc), file=sys.stderr)
        print(json.dumps(doc, indent=2))
    else:
        print(table(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
