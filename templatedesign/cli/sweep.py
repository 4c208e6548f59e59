"""``templatedesign sweep SWEEP.toml --out results.parquet`` and ``sweep --summary FILE``."""

from __future__ import annotations

import argparse
from typing import Any

from ..design.formulation import canonical_formulation
from .common import (
    add_calibration_option,
    add_formulation_option,
    add_yes_option,
    check_output_file,
    jsonable,
    print_json,
    stderr_console,
    stdout_console,
    stdout_to_stderr,
)
from .outputs import add_report_option

__all__ = ["register", "run"]


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand."""
    p = subparsers.add_parser(
        "sweep",
        help="many design problems (grid or cases) on local processes or Dask, to Parquet",
        description=(
            "Run the cases of a sweep file (a config with a [sweep] table: grid and/or cases over "
            "dotted config keys). Each finished case is committed at once to a database beside the "
            "results file (.NAME.db) and the table is exported to the Parquet file periodically "
            "and at the end. Re-running the same command skips the cases already recorded. "
            "With --summary FILE, print the table and best designs of a results file."
        ),
    )
    p.add_argument("sweep_file", nargs="?", metavar="SWEEP.toml", help="sweep file")
    p.add_argument("--out", default="sweep.parquet", metavar="FILE.parquet", help="results file")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address")
    where.add_argument("--dask-local", type=int, metavar="N", help="start a Dask LocalCluster")
    p.add_argument(
        "--wait-workers",
        type=float,
        metavar="SECONDS",
        help="with --scheduler: give up (exit 2) if no worker has joined after SECONDS",
    )
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override an entry of the base config (repeatable)",
    )
    add_calibration_option(p)
    add_formulation_option(
        p, help="problem formulation of every case (default: the sweep file's, else ours)"
    )
    p.add_argument(
        "--retry",
        action="append",
        default=[],
        metavar="STATUS",
        help="run recorded cases with this status again (e.g. --retry error)",
    )
    p.add_argument(
        "--force-unlock",
        action="store_true",
        help="take the results over even if their owner record names a sweep that looks alive "
        "(only when that process is not a sweep of these results: two writers would mix)",
    )
    add_yes_option(p)
    p.add_argument("--summary", metavar="FILE.parquet", help="summarise a results file and exit")
    p.add_argument("--top", type=int, default=5, help="best designs shown (default 5)")
    p.add_argument(
        "--sort",
        "--by",
        dest="sort",
        default="objective",
        metavar="COLUMN",
        help="column or metric the best designs are ranked by, e.g. --by metric.mean_lift_mg "
        "(default objective: ranked within each group of cases with equal weights)",
    )
    p.add_argument("--descending", action="store_true", help="rank the largest first")
    p.add_argument(
        "--columns",
        metavar="NAMES",
        help="columns of the best designs, comma separated (input keys, metric names, objective), "
        "or all; tables continue below when they do not fit the terminal (default: the columns "
        "that fit)",
    )
    p.add_argument("--csv", metavar="FILE.csv", help="also write the results as CSV")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_report_option(p, "beside the results file (FILE.html for FILE.parquet)")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.set_defaults(func=run)
    return p


def recorded_statuses() -> tuple[str, ...]:
    """Statuses a sweep records: IPOPT's return statuses, those of the reduced path and of the
    energy check after a solve, and the sweep's own for a case that did not solve (an error, a
    bad input, no linearly feasible design, a lost worker, a hung one)."""
    from ..design.results import ENERGY_STATUS
    from ..solvers.ipm import STATUSES as IPM_STATUSES
    from ..solvers.ipopt import RETURN_STATUSES
    from ..solvers.reduced import STATUSES as REDUCED_STATUSES
    from ..sweep.executors import HUNG
    from ..sweep.store import INFRASTRUCTURE_ERROR
    from ..sweep.worker import ERROR, INFEASIBLE, INVALID

    found = (*RETURN_STATUSES, ENERGY_STATUS, *IPM_STATUSES, *REDUCED_STATUSES)
    found += (ERROR, INVALID, INFEASIBLE, INFRASTRUCTURE_ERROR, HUNG)
    return tuple(dict.fromkeys(found))


def _check_retry(statuses: list[str], out: str) -> None:
    """Refuse a ``--retry`` status that no case can have (a sweep records one of
    :func:`recorded_statuses`, or a status already in the results)."""
    import contextlib

    from ..errors import ConfigError, did_you_mean
    from ..sweep import ResultStore, database_path

    recorded = recorded_statuses()
    known = set(recorded)
    bad = [s for s in statuses if s not in known]
    if bad and database_path(out).exists():
        with contextlib.suppress(Exception), ResultStore(out, readonly=True) as store:
            known |= {str(v) for v in store.table().get("status", ()) if v is not None}
        bad = [s for s in bad if s not in known]
    if bad:
        raise ConfigError(
            f"{bad[0]!r} is not a status a sweep records"
            + (f"; {did_you_mean(bad[0], known).strip()}" if did_you_mean(bad[0], known) else ""),
            where="--retry",
            fix=f"use one of {', '.join(recorded)}",
        )


def run(args) -> int:
    """Run the subcommand; returns the exit code."""
    from ..errors import ConfigError
    from ..sweep import StoreWriteError, load_sweep_file, read_results, run_sweep

    console = stderr_console()  # progress and notices
    out = console if args.json else stdout_console()  # the summary, like optimize's table
    if args.top < 0:
        raise ConfigError(f"--top {args.top}: need 0 or more", where="--top")
    if args.summary:
        df = read_results(args.summary)
        _check_sort(df, args.sort, saved="")
        _report(df, args, out, extra={"path": args.summary})
        return 0
    if not args.sweep_file:
        raise ConfigError(
            "no sweep file given", where="command line", fix="give SWEEP.toml or --summary FILE"
        )
    for opt, n in (("--workers", args.workers), ("--dask-local", args.dask_local)):
        if n is not None and n < 1:
            raise ConfigError(f"need at least 1 (got {n})", where=opt, fix=f"give {opt} 1 or more")
    if args.wait_workers is not None:
        if args.scheduler is None:
            raise ConfigError(
                "--wait-workers needs --scheduler", where="--wait-workers", fix="drop it"
            )
        if not args.wait_workers > 0:
            raise ConfigError(
                f"--wait-workers {args.wait_workers}: need a positive number of seconds",
                where="--wait-workers",
            )
    check_output_file(args.out, "--out")
    _check_retry(args.retry, args.out)
    if args.csv:
        check_output_file(args.csv, "--csv")
    form = [f"formulation={args.formulation}"] if getattr(args, "formulation", None) else []
    cal = []
    if getattr(args, "calibration", None):
        from ..config.calibration_file import calibration_sets

        # as --set entries before the command's own (a grid key keeps the grid's values)
        cal = calibration_sets(args.calibration, args.sets)
    with stdout_to_stderr(args.json):  # a user's model may print when imported or built
        sf = load_sweep_file(args.sweep_file, [*form, *cal, *args.sets])
    console.print(
        f"{len(sf.cases)} cases over {', '.join(sf.keys) or 'the base config'} -> {args.out}"
    )
    try:
        with stdout_to_stderr(args.json):  # the solver's own log never on stdout
            res = run_sweep(
                cases=sf.cases,
                out=args.out,
                workers=args.workers,
                scheduler=args.scheduler,
                dask_local=args.dask_local,
                warm=sf.warm,
                chunk=sf.chunk,
                batch=sf.batch,
                retry=args.retry,
                progress=not (args.no_progress or args.json),
                wait_workers=args.wait_workers,
                force_unlock=args.force_unlock,
            )
    except StoreWriteError as exc:  # a full disk, a folder turned read-only
        return _write_failure(exc, sf, args, out)
    except KeyboardInterrupt:
        console.print(_interrupted(args, sf), highlight=False, markup=False)
        raise
    # Only this sweep's cases (the file may hold others from an earlier sweep).
    ids = {c.case_id for c in sf.cases}
    df = res.table[res.table["case_id"].isin(ids)]
    _check_sort(df, args.sort)
    if args.csv:
        try:
            df.to_csv(args.csv, index=False)
        except OSError as exc:
            console.print(f"[red]cannot write {args.csv}[/red]: {exc.strerror or exc}")
    out.print(
        f"ran {res.ran}, skipped {res.skipped} already done, {res.failed} without a verified design;"
        f" {res.wall_s:.1f} s on {res.workers} worker(s) ({res.designs_per_s:.2f} designs/s)"
    )
    if res.requeued:
        console.print(
            f"{res.requeued} case(s) went back to the queue after a dead worker or a lost cluster"
        )
    if res.infrastructure_errors:
        console.print(
            f"[red]{res.infrastructure_errors} case(s) lost their worker or cluster on every "
            "attempt[/red] (status infrastructure_error); rerun the same command to retry them"
        )
    _report(
        df,
        args,
        out,
        extra={
            "path": args.out,
            "formulation": sorted(
                {canonical_formulation(str(c.raw.get("formulation", "ours"))) for c in sf.cases}
            ),
            "ran": res.ran,
            "skipped": res.skipped,
            "wall_s": res.wall_s,
            "workers": res.workers,
            "designs_per_s": res.designs_per_s if res.ran else None,
            "infrastructure_errors": res.infrastructure_errors,
            "requeued": res.requeued,
        },
    )
    return 1 if res.infrastructure_errors else 0


def _interrupted(args, sf) -> str:
    """What an interrupted sweep saved, where, and the command that resumes it."""
    import shlex

    from ..sweep import read_results

    ids = {c.case_id for c in sf.cases}
    try:
        table = read_results(args.out)
        saved = int(table["case_id"].isin(ids).sum()) if "case_id" in table else 0
        count = f"{saved} of {len(ids)} cases are saved"
    except Exception:  # noqa: BLE001 - the notice must not fail: say what is certain
        count = "the finished cases are saved"
    again = shlex.join(["templatedesign", "sweep", args.sweep_file, "--out", args.out])
    return (
        f"interrupted: {count} in {args.out} (and its database beside it); resume with the "
        f"same command ({again}): the saved cases are skipped"
    )


def _write_failure(exc, sf, args, console) -> int:
    """One message and the summary of what is recorded; exit 1 if this sweep recorded cases
    (a partial run: a rerun resumes), else 2."""
    import sys

    import pandas as pd

    print(f"templatedesign sweep: error: {exc}", file=sys.stderr, flush=True)
    res = exc.result
    table = res.table if res is not None else pd.DataFrame(columns=["case_id", "status", "ok"])
    ids = {c.case_id for c in sf.cases}
    df = table[table["case_id"].isin(ids)] if "case_id" in table else table
    extra: dict[str, Any] = {"path": args.out, "error": str(exc)}
    if res is not None:
        extra.update(ran=res.ran, skipped=res.skipped, wall_s=res.wall_s, workers=res.workers)
    args.report = False  # the disk that refused the results would refuse the report too
    _report(df, args, console, extra=extra)
    return 1 if len(df) else 2


def _check_sort(df, by: str, saved: str = " (the results are saved)") -> None:
    from ..errors import ConfigError

    metrics = sorted(c.removeprefix("metric.") for c in df.columns if c.startswith("metric."))
    if metrics and by not in df.columns and f"metric.{by}" not in df.columns:
        raise ConfigError(
            f"--sort {by}: no such column in the results",
            where="--sort",
            fix=f"use objective or a metric: {', '.join(metrics)}{saved}",
        )


def _report(df, args, console, extra: dict[str, Any]) -> None:
    from rich.table import Table

    from ..sweep import best_designs, summarise

    summary = summarise(df)
    best = best_designs(df, args.top, by=args.sort, descending=getattr(args, "descending", False))
    units = _units(df, extra["path"])
    doc = {**extra, **summary, "best": best.to_dict(orient="records")}
    doc["units"] = {c: units[c] for c in best.columns if c in units}
    if getattr(args, "report", False):
        from pathlib import Path

        from ..present.report import sweep_report, write_report

        doc["report"] = str(Path(extra["path"]).with_suffix(".html"))
        doc = jsonable(doc)
        write_report(sweep_report(doc, df, top_by=args.sort), doc["report"])
        console.print(f"report: {doc['report']}")
    if args.json:
        print_json(doc)
        return
    table = Table(title=f"sweep results ({summary['cases']} cases)")
    table.add_column("status")
    table.add_column("cases", justify="right")
    for status, n in summary["by_status"].items():
        table.add_row(status, str(n))
    console.print(table)
    console.print(
        f"solver success {summary['succeeded']}, verified {summary['verified']}, "
        f"median solve {summary['median_solve_s']:.3f} s, "
        f"median verification {summary['median_verify_s']:.3f} s"
    )
    if len(best):
        _print_best(console, best, units, args)
    if summary.get("with_warnings"):
        console.print(
            f"[yellow]{summary['with_warnings']} case(s) with warnings[/yellow] (a requested "
            "bound missed, two spellings of one quantity): the results' 'warnings' column"
        )
    failed = df[~df["ok"].fillna(False).astype(bool)] if "ok" in df else df.head(0)
    for _, row in failed.head(5).iterrows():
        console.print(f"[red]case {row['case_index']} {row['status']}[/red]: {row['message']}")


def _units(df, path) -> dict[str, str]:
    """Each column's unit: the results file's record, else what the column's name tells."""
    from ..sweep.units import column_units, read_units

    return column_units(df.columns, read_units(path) if path else {})


def _print_best(console, best, units, args) -> None:
    """The best designs (per group of comparable objectives), fitted to the terminal."""
    from rich.markup import escape

    from .sweep_tables import best_tables

    order = " (largest first)" if getattr(args, "descending", False) else ""
    groups = [("", best)]
    if "objective_group" in best.columns:
        groups = [(g, part) for g, part in best.groupby("objective_group", sort=False)]
        console.print(
            "objective values of cases with different weights are not comparable: the best "
            f"designs of each of the {len(groups)} groups (--by METRIC ranks all cases by a metric)"
        )
    left_out: list[str] = []
    for label, part in groups:
        shown = part.drop(columns=["case_id", "objective_group"], errors="ignore")
        title = f"best designs by {args.sort}{order}" + (f", {label}" if label else "")
        tables, dropped = best_tables(
            shown.reset_index(drop=True),
            units,
            width=console.width,
            title=escape(title),
            columns=getattr(args, "columns", None),
        )
        for t in tables:
            console.print(t)
        left_out += [c for c in dropped if c not in left_out]
    if left_out:
        names = ", ".join(c.removeprefix("metric.").removeprefix("input.") for c in left_out)
        console.print(
            f"not shown ({len(left_out)} columns, wider than the terminal): {escape(names)}; "
            "choose with --columns NAME,... or --columns all",
            highlight=False,
        )
