"""``templatedesign reproduce {fig2,fig3,fig4c,fig4d,fig5,fig6,table1,pareto,robobee-envelope,all} --out DIR``."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from ..design.formulation import FORMULATIONS, canonical_formulation
from .common import (
    add_calibration_option,
    add_formulation_option,
    check_output_folder,
    jsonable,
    print_json,
    stderr_console,
    stdout_to_stderr,
)
from .outputs import add_report_option

__all__ = ["register", "run"]


def register(sub) -> None:
    """Add the ``reproduce`` subcommand."""
    from ..reproduce import FIGURES, FORMULATION_CHOICES

    p = sub.add_parser(
        "reproduce",
        help="reproduce the paper's figures and tables",
        description=(
            "Compute and draw one of the paper's figures or tables: PNG and SVG figure, CSV data "
            "and summary numbers in --out. --quick uses a small grid."
        ),
    )
    p.add_argument("figure", choices=[*FIGURES, "all"], help="figure or table to reproduce")
    p.add_argument("--out", default="templatedesign-reproduce", metavar="DIR", help="output folder")
    p.add_argument("--quick", action="store_true", help="small grid (for a quick look or CI)")
    p.add_argument(
        "--workers", type=int, default=None, help="worker processes (default: all cores)"
    )
    p.add_argument(
        "--data-dir",
        metavar="DIR",
        help="measured RoboBee data for fig5/fig6 (default: the copy shipped with the package)",
    )
    p.add_argument(
        "--manifest",
        metavar="FILE.toml",
        help="data manifest for fig5/fig6: which file is which design (default: the shipped one)",
    )
    add_formulation_option(
        p,
        default="ours",
        choices=FORMULATION_CHOICES,
        help="problem formulation of every design solved: ours (default), the authors' code's "
        "(paper is an alias of authors; docs/reproduce.md), or both: each into its own "
        "subfolder of --out, the PNGs of the two side by side in NAME_both.png",
    )
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config entry of every design solved, e.g. --set constraints.ar_max=12 "
        "(repeatable; a sweep's grid keys keep the grid's values)",
    )
    add_calibration_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    add_report_option(p)
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the subcommand; returns the exit code."""
    from ..errors import ConfigError
    from ..reproduce import FIGURES, reproduce

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers {args.workers}: need at least 1", where="--workers")
    if args.data_dir is not None:
        if not Path(args.data_dir).is_dir():
            raise ConfigError(f"not a folder: {args.data_dir}", where="--data-dir")
        os.environ["TEMPLATEDESIGN_ROBOBEE_DATA"] = str(Path(args.data_dir).resolve())
    check_output_folder(args.out, "--out")  # before the work, not after it
    if args.manifest is not None:
        from ..reproduce.manifest import load_manifest

        load_manifest(args.manifest)  # a bad manifest fails before any figure runs
        os.environ["TEMPLATEDESIGN_ROBOBEE_MANIFEST"] = str(Path(args.manifest).resolve())
    sets = list(args.sets)
    if getattr(args, "calibration", None):
        from ..config.calibration_file import calibration_sets

        sets = [*calibration_sets(args.calibration, args.sets), *sets]
    names = list(FIGURES) if args.figure == "all" else [args.figure]
    console = stderr_console()
    summaries = {}
    failed = []
    outputs = []
    for i, name in enumerate(names):
        if len(names) > 1:
            console.print(f"[{i + 1}/{len(names)}] {name}", style="bold", markup=False)
        t0 = time.perf_counter()
        out_dir = Path(args.out) / name if args.figure == "all" else Path(args.out)
        try:
            with stdout_to_stderr(args.json):  # the solver's own log never on the JSON stdout
                res = reproduce(
                    name, out_dir, quick=args.quick, workers=args.workers,
                    formulation=args.formulation, sets=tuple(sets),
                )  # fmt: skip
        except Exception as exc:
            if args.figure != "all":
                raise
            failed.append(name)  # one figure failing does not stop the others
            summaries[name] = {"error": f"{type(exc).__name__}: {exc}"}
            console.print(f"[bold red]{name} failed[/bold red]: {exc}", highlight=False)
            continue
        wall = time.perf_counter() - t0
        outputs.append(res)
        summaries[name] = dict(res.summary)
        console.print(f"[bold]{name}[/bold] ({wall:.1f} s): {len(res.files)} files in {out_dir}")
        _print_summary(console, res.summary)
        for note in res.notes:
            console.print(f"  {note}", style="dim", markup=False)
    form = (
        args.formulation if args.formulation == "both" else canonical_formulation(args.formulation)
    )
    if args.figure == "all":
        doc = {"figure": "all", "formulation": form, "summary": summaries}
    else:
        doc = {"figure": names[0], "formulation": form, "summary": summaries[names[0]]}
    if args.report:
        from ..present.report import reproduce_report, write_report

        doc = jsonable(doc)
        path = write_report(reproduce_report(doc, outputs), Path(args.out))
        console.print(f"report: {path}", markup=False)
    if args.json:
        print_json(doc)
    sys.stdout.flush()
    if failed:
        console.print(f"failed: {', '.join(failed)} (the others are in {args.out})")
        return 1
    return 0


def _print_summary(console, summary) -> None:
    """The summary numbers as a table (a column per formulation under ``both``)."""
    console.print(summary_table(summary))


def summary_table(summary):
    """A figure's summary as a :class:`rich.table.Table`: one row per (flattened) entry, with
    the unit its name gives and 4 significant digits; a column per formulation when the
    summary holds one per formulation (``--formulation both``)."""
    from rich.markup import escape
    from rich.table import Table

    from ..sweep.units import unit_from_name

    parts = {k: v for k, v in summary.items() if k in FORMULATIONS and isinstance(v, dict)}
    columns = {f: _flat(v) for f, v in parts.items()} or {"value": _flat(summary)}
    rest = {k: v for k, v in summary.items() if k not in parts} if parts else {}
    t = Table(show_edge=False, pad_edge=False, box=None, padding=(0, 1, 0, 2))
    t.add_column("quantity")
    t.add_column("unit", style="dim")
    for name in columns:
        t.add_column(name, justify="right")
    for key, value in _flat(rest).items():
        t.add_row(escape(key), "", escape(_short(value)), *([""] * (len(columns) - 1)))
    keys = list(dict.fromkeys(k for flat in columns.values() for k in flat))
    for key in keys:
        cells = [_short(flat[key]) if key in flat else "" for flat in columns.values()]
        t.add_row(escape(key), escape(unit_from_name(key) or ""), *map(escape, cells))
    return t


def _flat(summary, prefix: str = "") -> dict:
    out: dict = {}
    for k, v in summary.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _short(value) -> str:
    if isinstance(value, bool) or value is None:
        return {True: "yes", False: "no", None: "-"}[value]
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)) and len(value) > 8:
        return f"[{len(value)} values]"
    if isinstance(value, (list, tuple)):
        return ", ".join(_short(v) for v in value)
    return str(value)
