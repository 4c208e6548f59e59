"""``templatedesign optimize``: the optimal design of a preset or config, verified by simulation."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..config.files import formulation_record
from ..cycle.metrics import flat_metrics, metric_rows
from ..design.constraints import ACTUATOR_DISPLACEMENT
from ..present.display import multiplier_text
from ..solvers.backends import BACKEND_HELP, BACKEND_NAMES, HESSIANS
from .common import (
    add_config_options,
    check_output_folder,
    config_from_args,
    print_result_json,
    print_warnings,
    stdout_to_stderr,
    with_record,
)
from .formatting import fmt_number as _fmt
from .ipopt_output import GivenOut, add_ipopt_output_option, check_ipopt_output, ipopt_output
from .ipopt_output import record_of as _log_record
from .outputs import add_animate_option, add_report_option, design_outputs
from .tables import print_design_table, progress_bar

__all__ = ["register", "run", "result_table", "trajectory_doc"]


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``optimize`` subcommand."""
    p = subparsers.add_parser(
        "optimize",
        help="optimal design for a template, verified by simulation",
        description="Find the design that realises the template with the least actuator effort "
        "under the constraints, verify it by simulation, print original vs optimised.",
    )
    add_config_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.add_argument(
        "--out",
        default="templatedesign-out",
        metavar="DIR",
        action=GivenOut,
        help="figure folder",
    )
    p.add_argument("--no-plots", action="store_true", help="do not write figures")
    p.add_argument("--hessian", choices=list(HESSIANS), help="Hessian of IPOPT")
    p.add_argument(
        "--backend",
        choices=list(BACKEND_NAMES),
        help="solve path (solver.backend): "
        + "; ".join(f"{k}: {v}" for k, v in BACKEND_HELP.items()),
    )
    p.add_argument("--starts", type=int, help="multi-start count")
    p.add_argument(
        "--trajectory",
        action="store_true",
        help="with --json: add the predicted cycle (time [ms], q and dq per coordinate, the "
        "actuator force u per actuator [mN]) as 'trajectory', e.g. to drive your own simulation",
    )
    add_ipopt_output_option(p)
    add_report_option(p)
    add_animate_option(p)
    p.set_defaults(func=run)
    return p


def result_table(model, result, requested: dict[str, float] | None = None) -> str:
    """Original vs optimised design and metrics as aligned text (Table I style)."""
    rows = [("parameter", "original", "optimised")]
    for p in model.parameters:
        unit = f" [{p.unit}]" if p.unit else ""
        rows.append(
            (
                f"{p.name}{unit}",
                _fmt(result.initial_params.get(p.name)),
                _fmt(result.params[p.name]),
            )
        )
    rows.append(("", "", ""))
    peaks = {f"peak_{o}" for o in model.output_exprs}  # the table shows the means
    labels = {k: v for k, v in metric_rows(model) if k not in peaks}
    met, init = flat_metrics(result.metrics), flat_metrics(result.initial_metrics)
    keys = [k for k in labels if k in met]
    for k in keys:
        rows.append((labels[k], _fmt(init.get(k)), _fmt(met[k])))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    lines = [f"{a:<{w0}}  {b:>{w1}}  {c:>12}" for a, b, c in rows]
    lines.insert(1, "-" * (w0 + w1 + 16))
    return "\n".join(lines)


def trajectory_doc(model, result) -> dict[str, Any]:
    """One predicted cycle of a design as JSON-ready samples (``optimize --json --trajectory``).

    Parameters
    ----------
    model : Model
    result : DesignResult

    Returns
    -------
    dict
        ``t`` [ms] (the knots, from 0), ``period`` [ms], ``q`` and ``dq`` (coordinate name ->
        samples [unit], [unit/ms]), ``u`` (actuated coordinate name -> actuator force [mN];
        periodic: the sample after the last is the first) and ``units``.
    """
    import numpy as np

    tr = result.trajectory
    q, dq, u = (np.asarray(tr[k]) for k in ("q", "dq", "u"))
    names = model.coordinate_names
    act = [names[i] for i in model.actuated_indices]
    return {
        "t": np.asarray(tr["t"]).tolist(),
        "period": float(tr["period"]),
        "q": {c: q[:, j].tolist() for j, c in enumerate(names)},
        "dq": {c: dq[:, j].tolist() for j, c in enumerate(names)},
        "u": {c: u[:, j].tolist() for j, c in enumerate(act)},
        "units": {
            "t": "ms",
            "period": "ms",
            "u": "mN",
            **{c.name: c.unit for c in model.coordinates},
        },
    }


def run(args) -> int:
    """Run ``optimize``."""
    import time

    t_start = time.perf_counter()
    extra: dict[str, Any] = {}
    if args.hessian:
        extra["solver.hessian"] = args.hessian
    if args.backend:
        extra["solver.backend"] = args.backend
    if args.starts is not None:
        extra["solver.starts"] = args.starts
    if not args.no_plots or getattr(args, "report", False) or getattr(args, "animate", False):
        check_output_folder(args.out, "--out")  # before the work, not after it
    log = check_ipopt_output(args.ipopt_output, args.out if args.out_given else None)
    built = config_from_args(args, extra)
    cfg, model = built.config, built.model
    if built.points or built.scenarios:
        return _run_points(args, built, log)
    t_built = time.perf_counter()
    bar = cfg.solver.starts > 1 and not args.json
    with stdout_to_stderr(args.json), ipopt_output(log) as solved_by:  # not on JSON stdout
        problem = built.problem()
        with progress_bar(cfg.solver.starts, "multi-start", enabled=bar) as advance:
            result = built.solve(problem, on_start=lambda done, total: advance())
        solved_by(result.solver.backend)
    t_solved = time.perf_counter()
    requested = problem.requested(built.spec)
    figures: list[str] = []
    if not args.no_plots:
        try:
            figures = _figures(model, result, args.out)
        except OSError as exc:  # the result is still printed below
            print(
                f"templatedesign optimize: cannot write the figures to {args.out} "
                f"({exc.strerror or exc}); the result follows",
                file=sys.stderr,
            )
    record: dict[str, Any] = {"model": model.name, "formulation": formulation_record(built)}
    record.update(_log_record(log))
    record["requested"] = {
        k: v for k, v in requested.items() if isinstance(v, (int, float, dict)) and k != "outputs"
    }
    if "outputs" in requested:
        record["requested"]["outputs"] = requested["outputs"]
    record["template"] = {
        "source": built.spec.template.source,
        "knots": built.spec.template.knots,
    }
    record["figures"] = figures
    if getattr(args, "trajectory", False):
        record["trajectory"] = trajectory_doc(model, result)
    shown = result.warnings
    result = with_record(result, record)  # the warnings shown so far join the result's
    if args.report or args.animate:
        timings = {
            "configuration and model": t_built - t_start,
            "problem build, solve and verification": t_solved - t_built,
        }
        doc = result.json_document()
        files = design_outputs(args, model, result, doc, cfg, timings)  # adds report, animation
        figures = [*figures, *files.values()]
        written = {k: doc[k] for k in ("animation", "report") if k in doc}
        result = with_record(result, {**record, **written})
    if args.json:
        print_warnings("optimize", shown)
        print_result_json(result)
    else:
        _print_human(model, result, requested, figures)
    return 0 if result.ok else 1


def _run_points(args, built, log=None) -> int:
    """``optimize`` of a config with ``[[operating_points]]``: one hardware, several points."""
    from ..errors import ConfigError

    if args.report or args.animate:
        raise ConfigError(
            "--report and --animate show one operating point; this config has several",
            where="operating_points",
            fix="drop --report/--animate, or run one point at a time",
        )
    model = built.model
    with stdout_to_stderr(args.json), ipopt_output(log):
        res = built.solve_points(built.problem())
    figures: list[str] = []
    if not args.no_plots:
        try:
            for name, _w, r in res.points:
                figures += _figures(model, r, str(Path(args.out) / name))
        except OSError as exc:
            print(f"templatedesign optimize: cannot write the figures ({exc})", file=sys.stderr)
    if getattr(args, "trajectory", False):
        points = [
            (n, w, replace(r, record={**r.record, "trajectory": trajectory_doc(model, r)}))
            for n, w, r in res.points
        ]
        res = replace(res, points=points)
    shown = res.warnings
    res = with_record(res, {"model": model.name, "figures": figures, **_log_record(log)})
    if args.json:
        print_warnings("optimize", shown)
        print_result_json(res)
    else:
        n_s = len(res.scenarios) + 1
        print(
            f"templatedesign optimize: {model.name}, {len(res.points)} operating point(s)"
            + (f" x {n_s} scenarios (robust design)" if n_s > 1 else "")
        )
        print(points_table(model, res))
        print()
        print(res.message)
        for name, _w, r in res.points:
            print(f"{name}: active constraints: {', '.join(r.active_constraints) or 'none'}")
            v = r.verification
            if v is not None:
                state = "OK" if v.ok else "FAILED"
                print(f"{name}: verification {state}: {v.message}")
        for values, results in res.scenarios:
            label = ", ".join(f"{k} = {v:g}" for k, v in values.items())
            for name, r in results:
                v = r.verification
                state = "" if v is None else f", verification {'OK' if v.ok else 'FAILED'}"
                lift = ", ".join(
                    f"{key} {r.metrics[key]:.4g}" for key in ("frequency_hz", "mean_lift_mg")
                    if key in r.metrics
                )  # fmt: skip
                print(f"scenario {label}, {name}: {lift}; active: "
                      f"{', '.join(r.active_constraints) or 'none'}{state}")  # fmt: skip
        if figures:
            print("figures: " + ", ".join(figures))
        print_warnings("optimize", res.warnings, banner=True)
    return 0 if res.ok else 1


def points_table(model, res) -> str:
    """Shared hardware, then one column per operating point (operational parameters, metrics)."""
    names = [n for n, _w, _r in res.points]
    rows = [("", *names)]
    for p in model.parameters:
        unit = f" [{p.unit}]" if p.unit else ""
        if p.name in res.params:
            shared = ["(shared)"] * (len(names) - 1)
            rows.append((f"{p.name}{unit}", _fmt(res.params[p.name]), *shared))
        else:
            rows.append((f"{p.name}{unit}", *[_fmt(r.params[p.name]) for _n, _w, r in res.points]))
    rows.append(("", *[""] * len(names)))
    peaks = {f"peak_{o}" for o in model.output_exprs}
    flat = [flat_metrics(r.metrics) for _n, _w, r in res.points]
    for key, label in metric_rows(model):
        if key in peaks or key not in flat[0]:
            continue
        rows.append((label, *[_fmt(f.get(key)) for f in flat]))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [
        "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in rows
    ]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def _figures(model, result, out: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..present.plots import plot_cycle, save_figure

    fig = plot_cycle(model, result)
    paths = save_figure(fig, Path(out), "cycle")
    plt.close(fig)
    return [str(p) for p in paths]


def _print_human(model, result, requested, figures) -> None:
    import sys

    print(f"templatedesign optimize: {model.name}")
    sys.stdout.flush()
    print_design_table(model, result)
    print()
    for line in model.family.requested_lines(model, requested, result.metrics):
        print(line)
    print(
        f"solver: {result.status}, {result.solver['iterations']} iterations, "
        f"{result.solver['time_s'] * 1e3:.1f} ms ({result.solver['hessian']} Hessian, "
        f"{result.solver['backend']}), "
        f"objective {result.solver['objective']:.6g}"
    )
    print("active constraints: " + (", ".join(result.active_constraints) or "none"))
    for name in result.active_constraints:
        entry = result.constraints.get(name, {})
        if entry.get("multiplier_per_unit") is not None and entry.get("multiplier", 0) > 0:
            print(f"  {name}: multiplier {multiplier_text(entry)}")
    disp = result.constraints.get(ACTUATOR_DISPLACEMENT)
    per = (disp or {}).get("actuators") or {}
    if len(per) > 1:  # one line per actuator, each stroke with its own limit
        for name, a in per.items():
            print(
                f"actuator {name} displacement: exact {a['exact_mm']:.4f} mm, series "
                f"{a['series_mm']:.4f} mm, limit {a['limit_mm']:.3g} mm ({disp['form']}"
                f"{', active' if a.get('active') else ''})"
            )
    elif disp:
        print(
            f"actuator displacement: exact {disp['exact_mm']:.4f} mm, series "
            f"{disp['series_mm']:.4f} mm, limit {disp['limit_mm']:.3g} mm ({disp['form']})"
        )
    if result.success and "note:" in result.message:
        print(result.message[result.message.index("note:") :])
    if not result.success:  # said first: nothing below reads as a success
        sys.stdout.flush()
        print(f"SOLVE FAILED: {result.message}", file=sys.stderr)
        sys.stderr.flush()
    v = result.verification
    if v is not None:
        errs = ", ".join(f"{k} {e:.2%}" for k, e in v.relative_errors.items())
        errs += "".join(f", {k} phase {e:+.2f} deg" for k, e in v.phase_errors_deg.items())
        if v.ok and result.success:
            print(
                f"verification: OK ({errs}; orbit attracting, "
                f"largest Floquet multiplier {v.floquet_multiplier:.3f})"
            )
        elif v.ok:  # the simulation follows the unsolved design: no design to trust
            print(
                f"verification of the unsolved design: the simulation agrees with its prediction "
                f"({errs}), but the design does not meet the constraints (solve failed)"
            )
        else:
            banner = "!" * 72
            sys.stdout.flush()
            print(banner, file=sys.stderr)
            print(f"VERIFICATION FAILED: {v.message}", file=sys.stderr)
            print(f"errors: {errs}", file=sys.stderr)
            print(banner, file=sys.stderr)
    if figures:
        print("figures: " + ", ".join(figures))
    print_warnings("optimize", result.warnings, banner=True)
