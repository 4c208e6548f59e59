"""Benchmark of the sweep results store: per-row commit cost, memory and export cost at 100 000 rows.

Usage::

    python benchmarks/store.py               # 100 000 synthetic rows, table on stdout
    python benchmarks/store.py --rows 20000  # fewer
    python benchmarks/store.py --json        # one JSON document on stdout (table on stderr)
    python benchmarks/store.py --rows 2000 --synchronous FULL   # every commit synced to disk

Rows are synthetic but shaped like a sweep's (55 columns: ids, status, message, 7 parameters, 16
metrics, timings, versions, worker). Each row is committed on its own, as the sweep runner commits
each finished case; the periodic Parquet export runs under its default rule (at most every 10 s,
and no sooner than ten times its own last duration). Everything runs in this process.

Keys of the JSON document:

``blocks``
    Per block of 10 % of the rows: ``rows`` (at the end of the block), ``us_per_row`` (mean wall
    time of one commit, exports included) and ``rss_mb`` (resident memory after the block).
``flatness``
    ``us_per_row`` of the last block over that of the first (1: flat).
``rss_growth_mb``
    Resident memory after the last block minus after the first.
``exports``, ``export_share``
    Periodic exports during the run and the fraction of the run's time they took.
``final_export_s``, ``final_export_rss_peak_mb``
    The export of all rows at the end, and the process's peak resident memory after it.
``read_results_s``
    ``read_results`` of the finished store (all rows into one DataFrame).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        pages = int(fh.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _row(i: int, rng: random.Random) -> dict:
    row = {
        "case_id": f"{i:016x}",
        "case_index": i,
        "input.constraints.min_lift_mg": 150.0 + i * 1e-3,
        "input.model.k_phi": 24.0 + (i % 13),
        "status": "Solve_Succeeded" if i % 17 else "Infeasible_Problem_Detected",
        "success": bool(i % 17),
        "ok": bool(i % 17),
        "message": "Optimal Solution Found",
        "objective": rng.random(),
        "iterations": rng.randrange(5, 60),
        "active_constraints": "lift,ar_max,density_min",
    }
    row.update({f"param.p{k}": rng.random() for k in range(7)})
    row.update({f"metric.m{k}": rng.random() for k in range(16)})
    row.update({"verify.ok": True, "verify.converged": True, "verify.message": ""})
    row.update({f"verify.e{k}_error": rng.random() * 1e-3 for k in range(3)})
    row.update({f"time.{k}": rng.random() * 0.1 for k in ("build_s", "solve_s", "verify_s")})
    row.update({f"version.{k}": "3.6.7" for k in ("templatedesign", "casadi", "ipopt", "python")})
    row.update(worker="host:12345", finished_at="2026-01-01T00:00:00+00:00")
    return row


def run(rows: int, synchronous: str = "NORMAL") -> dict:
    from templatedesign.sweep import ResultStore, read_results

    rng = random.Random(0)
    block = max(1, rows // 10)
    with tempfile.TemporaryDirectory(prefix="store-bench-") as tmp:
        path = Path(tmp) / "results.parquet"
        store = ResultStore(path, owner="benchmark", synchronous=synchronous)
        exports = [0, 0.0]
        original = store.export

        def counted() -> None:
            t = time.perf_counter()
            dirty = store._dirty
            original()
            if dirty:
                exports[0] += 1
                exports[1] += time.perf_counter() - t

        store.export = counted  # count the periodic exports the default rule makes
        blocks = []
        t_run = time.perf_counter()
        for start in range(0, rows, block):
            t = time.perf_counter()
            n = min(block, rows - start)
            for i in range(start, start + n):
                store.add([_row(i, rng)])
            dt = time.perf_counter() - t
            blocks.append(
                {"rows": start + n, "us_per_row": dt / n * 1e6, "rss_mb": round(_rss_mb(), 1)}
            )
            print(f"  {start + n:>7} rows: {dt / n * 1e6:7.1f} us/row, {_rss_mb():6.1f} MB",
                  file=sys.stderr)  # fmt: skip
        run_s = time.perf_counter() - t_run
        periodic = list(exports)
        store.export = original
        t = time.perf_counter()
        store.close()
        final = time.perf_counter() - t
        peak = _peak_mb()
        t = time.perf_counter()
        df = read_results(path)
        read_s = time.perf_counter() - t
        assert len(df) == rows and df["case_id"].is_unique
        size_mb = path.stat().st_size / 2**20
    return {
        "rows": rows,
        "synchronous": synchronous,
        "columns": int(df.shape[1]),
        "blocks": blocks,
        "flatness": blocks[-1]["us_per_row"] / blocks[0]["us_per_row"],
        "rss_growth_mb": blocks[-1]["rss_mb"] - blocks[0]["rss_mb"],
        "run_s": run_s,
        "rows_per_s": rows / run_s,
        "exports": periodic[0],
        "export_share": periodic[1] / run_s,
        "final_export_s": final,
        "final_export_rss_peak_mb": peak,
        "parquet_mb": size_mb,
        "read_results_s": read_s,
    }


def table(doc: dict) -> str:
    lines = [
        f"sweep store, {doc['rows']} rows x {doc['columns']} columns, one commit per row",
        f"{'rows':>8} {'us/row':>8} {'RSS MB':>8}",
    ]
    lines += [f"{b['rows']:>8} {b['us_per_row']:>8.1f} {b['rss_mb']:>8.1f}" for b in doc["blocks"]]
    lines += [
        f"rows/s {doc['rows_per_s']:.0f}; last/first block per-row cost {doc['flatness']:.2f}; "
        f"RSS growth {doc['rss_growth_mb']:.1f} MB",
        f"periodic exports {doc['exports']} ({doc['export_share']:.1%} of the run); final export "
        f"{doc['final_export_s']:.2f} s ({doc['parquet_mb']:.1f} MB), peak RSS "
        f"{doc['final_export_rss_peak_mb']:.0f} MB; read_results {doc['read_results_s']:.2f} s",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=100_000, help="synthetic rows (default 100000)")
    ap.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    ap.add_argument(
        "--synchronous",
        choices=["NORMAL", "FULL"],
        default="NORMAL",
        help="SQLite synchronous setting of the store (default NORMAL, as a sweep uses)",
    )
    args = ap.parse_args(argv)
    if args.rows < 10:
        ap.error("--rows: need at least 10")
    doc = run(args.rows, args.synchronous)
    if args.json:
        print(table(doc), file=sys.stderr)
        print(json.dumps(doc, indent=2))
    else:
        print(table(doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
