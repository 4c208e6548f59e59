"""Self-contained HTML reports of a design, a sweep and a reproduced figure.

Each report is one ``report.html``: tables, inline SVG figures, the configuration and the
versions, readable offline and printable, with no external resource of any kind. Every number
in a report's tables comes from the document that ``--json`` prints for the same run (for a
design, :meth:`DesignResult.to_dict` plus the command's additions); the figures are drawn from
the result's stored trajectories.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .html import esc, fmt, metric_label, page, section, svg_of, table, value_table

__all__ = ["design_report", "sweep_report", "reproduce_report", "write_report", "REPORT_NAME"]

#: File name of a report in its output folder.
REPORT_NAME = "report.html"


def write_report(text: str, path: str | Path) -> Path:
    """Write a report; ``path`` is a folder (the report is ``report.html`` in it) or a file."""
    path = Path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        path = path / REPORT_NAME
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def _stamp() -> str:
    return _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")


def _badge(ok: bool | None, yes: str, no: str) -> str:
    if ok is None:
        return '<span class="badge">not checked</span>'
    return f'<span class="badge {"ok" if ok else "bad"}">{esc(yes if ok else no)}</span>'


# ---------------------------------------------------------------------- design
def design_report(
    doc: Mapping[str, Any],
    *,
    model: Any = None,
    result: Any = None,
    config_toml: str | None = None,
    timings: Mapping[str, float] | None = None,
    command: str | None = None,
    frames: int = 6,
) -> str:
    """The HTML report of one design.

    Parameters
    ----------
    doc : mapping
        The run's JSON document (``result.to_dict()`` and the command's additions, JSON-ready):
        every number in the tables is taken from it.
    model : Model, optional
        The model (units and descriptions of parameters; the figures).
    result : DesignResult, optional
        The result (its trajectories, for the figures). Without it the report has no figures.
    config_toml : str, optional
        The full configuration that produced the result, as TOML.
    timings : mapping, optional
        Further timings of the run, name -> seconds [s].
    command : str, optional
        The command line that produced the result.
    frames : int
        Phases in the frame strip of the motion.

    Returns
    -------
    str
        The HTML document.
    """
    v = doc.get("verification")
    name = doc.get("model") or getattr(model, "name", "design")
    ok_solve = bool(doc.get("success"))
    ok_verify = None if v is None else bool(v.get("ok"))
    head = (
        f"<header><h1>Design report: {esc(name)}</h1>"
        f'<p class="meta">{_badge(ok_solve, "solved", "not solved")} '
        f"{_badge(ok_verify, 'verified by simulation', 'verification failed')} "
        f"· {esc(doc.get('status', ''))} · generated {esc(_stamp())}</p>"
        f'<p class="message {"ok" if ok_solve else "bad"}">{esc(doc.get("message", ""))}</p>'
        "</header>"
    )
    parts = [head]
    if doc.get("warnings"):  # first, where nobody reads past them
        parts.append(_warnings_section(doc["warnings"]))
    parts += [_design_section(doc, model), _metrics_section(doc, model)]
    parts.append(_constraints_section(doc))
    if v is not None:
        parts.append(_verification_section(v))
    extra = _extra_sections(doc)
    if extra:
        parts.append(extra)
    outline = _outline_section(doc, model)
    if outline:
        parts.append(outline)
    if result is not None and model is not None:
        parts.append(_figures_section(model, result, frames))
    parts.append(_config_section(config_toml, command, doc))
    parts.append(_run_section(doc, timings))
    return page(f"templatedesign report: {name}", "".join(parts), script=config_toml is not None)


def _warnings_section(entries) -> str:
    """The run's warnings (``{"code", "message"}``), each with its code."""
    items = "".join(
        f'<li class="bad"><code>{esc(w.get("code", ""))}</code> {esc(w.get("message", ""))}</li>'
        for w in entries
    )
    return section("Warnings", f'<ul id="warnings-list">{items}</ul>', "warnings")


def _unit_desc(model, pname: str) -> tuple[str, str]:
    if model is None or pname not in getattr(model, "param_names", ()):
        return "", ""
    p = model.parameter(pname)
    return p.unit or "-", getattr(p, "description", "") or ""


def _design_section(doc, model) -> str:
    params = doc.get("params", {})
    init = doc.get("initial_params", {}) or {}
    rows = []
    for k, val in params.items():
        unit, desc = _unit_desc(model, k)
        o = init.get(k)
        change = None
        if isinstance(o, (int, float)) and isinstance(val, (int, float)) and o:
            change = f"{(val - o) / abs(o):+.1%}"
        rows.append((k, unit, desc, o, val, change))
    body = [
        '<div class="scroll"><table id="design-table"><thead><tr><th class="key">parameter</th>'
        '<th class="unit">unit</th><th class="desc">meaning</th><th class="orig">original</th>'
        '<th class="opt">optimised</th><th class="change">change</th></tr></thead><tbody>'
    ]
    from .html import num_cell

    for k, unit, desc, o, val, change in rows:
        body.append(
            f'<tr data-key="{esc(k)}"><td class="key">{esc(k)}</td><td class="unit">{esc(unit)}'
            f'</td><td class="desc">{esc(desc)}</td>{num_cell(o, cls="orig")}'
            f"{num_cell(val, cls='opt')}<td class='num change'>{esc(change or '–')}</td></tr>"
        )
    body.append("</tbody></table></div>")
    req = doc.get("requested")
    if req:
        body.append("<h3>Constraint data of this run</h3>")
        body.append(value_table(_flat(req), css_id="requested-table", key_header="constraint"))
    return section("Design: original and optimised", "".join(body), "design")


def _metrics_section(doc, model) -> str:
    from ..cycle.metrics import flat_metrics
    from .html import num_cell

    met = flat_metrics(doc.get("metrics", {}) or {})
    init = flat_metrics(doc.get("initial_metrics", {}) or {})
    body = [
        '<div class="scroll"><table id="metrics-table"><thead><tr><th>metric</th><th>original'
        "</th><th>optimised</th></tr></thead><tbody>"
    ]
    for k, val in met.items():
        body.append(
            f'<tr data-key="{esc(k)}"><td>{esc(metric_label(k, model))}</td>'
            f"{num_cell(init.get(k))}{num_cell(val)}</tr>"
        )
    body.append("</tbody></table></div>")
    return section("Cycle metrics (prediction of the optimiser)", "".join(body), "metrics")


def _constraints_section(doc) -> str:
    active = list(doc.get("active_constraints", []) or [])
    cons = doc.get("constraints", {}) or {}
    body = [
        "<p>Active at the optimum: "
        + (", ".join(f"<b>{esc(a)}</b>" for a in active) or "none")
        + ".</p>"
    ]
    rows, classes = [], []
    for k, c in cons.items():
        per = c.get("multiplier_per_unit")
        per_text = f"{per:.4g} {c.get('multiplier_unit', '')}" if per is not None else ""
        rows.append((k, bool(c.get("active")), c.get("slack"), c.get("multiplier"), per_text))
        classes.append("active" if c.get("active") else "")
    if rows:
        body.append(
            "<p>A multiplier is the objective's change per unit the bound moves, in the scaled "
            "form the solver sees (the bound divided by its scale); the last column gives it per "
            "unit of the bound itself.</p>"
        )
        body.append(
            table(
                ["constraint", "active", "slack", "multiplier", "multiplier per unit"],
                rows,
                css_id="constraints-table",
                row_classes=classes,
            )
        )
    disp = cons.get("actuator_displacement") or {}
    per = disp.get("actuators") or {}
    if len(per) > 1:  # each actuator's stroke with its own limit
        for name, a in per.items():
            body.append(
                f"<p>Actuator {esc(name)} displacement: exact {esc(fmt(a.get('exact_mm')))} mm, "
                f"series {esc(fmt(a.get('series_mm')))} mm, limit "
                f"{esc(fmt(a.get('limit_mm')))} mm ({esc(disp.get('form', ''))} form).</p>"
            )
    elif "exact_mm" in disp:
        body.append(
            "<p>Actuator displacement: exact "
            f"{esc(fmt(disp['exact_mm']))} mm, series {esc(fmt(disp.get('series_mm')))} mm, "
            f"limit {esc(fmt(disp.get('limit_mm')))} mm ({esc(disp.get('form', ''))} form).</p>"
        )
    return section("Constraints", "".join(body), "constraints")


def _verification_section(v) -> str:
    body = [f'<p class="message {"ok" if v.get("ok") else "bad"}">{esc(v.get("message", ""))}</p>']
    pred, sim, err = v.get("predicted", {}), v.get("simulated", {}), v.get("relative_errors", {})
    scales = v.get("scales", {})
    rows = [(metric_label(k), pred.get(k), sim.get(k), err.get(k), scales.get(k)) for k in pred]
    body.append(
        table(
            ["compared metric", "predicted", "simulated", "relative error", "relative to"],
            rows,
            css_id="verification-table",
        )
    )
    phases = v.get("phase_errors_deg")
    if phases:
        body.append("<h3>Phase of the fundamental: simulated minus predicted [deg]</h3>")
        body.append(value_table(phases, css_id="phase-table", key_header="coordinate"))
    facts = {
        "largest Floquet multiplier [-]": v.get("floquet_multiplier"),
        "periodic orbit found": v.get("converged"),
        "periodicity residual [-]": v.get("periodicity_residual"),
        "tolerance (relative) [-]": v.get("tolerance"),
    }
    body.append(value_table(facts, css_id="stability-table"))
    return section("Verification by simulation", "".join(body), "verification")


def _extra_sections(doc) -> str:
    """Operating points and robust scenarios, when the document has them."""
    out = []
    for key, title, label in (
        ("operating_points", "Operating points", "name"),
        ("scenarios", "Robust-design scenarios", "values"),
    ):
        items = doc.get(key)
        if not items:
            continue
        metric_keys = [
            k
            for k, v in items[0].get("metrics", {}).items()
            if k in doc.get("metrics", {}) and not isinstance(v, Mapping)
        ][:6]
        rows = []
        for it in items:
            lab = it.get(label)
            lab = (
                ", ".join(f"{a}={fmt(b)}" for a, b in lab.items())
                if isinstance(lab, Mapping)
                else lab
            )
            ver = it.get("verification") or {}
            rows.append((lab, *(it.get("metrics", {}).get(k) for k in metric_keys), ver.get("ok")))
        header = [label, *(metric_label(k) for k in metric_keys), "verified"]
        out.append(section(title, table(header, rows, css_id=f"{key}-table"), key))
    return "".join(out)


def _outline_section(doc, model) -> str:
    """The optimised shape over the original, where the model's family draws an outline."""
    fam = getattr(model, "family", None)
    if fam is None or not doc.get("params") or not doc.get("initial_params"):
        return ""
    outlines = {
        "original": fam.outline(model, doc["initial_params"]),
        "optimised": fam.outline(model, doc["params"]),
    }
    if any(o is None for o in outlines.values()):
        return ""
    from .plots import plot_outlines

    svg = svg_of(plot_outlines(outlines))
    body = (
        f'<figure id="fig-outline">{svg}<figcaption>The optimised outline (solid) over the '
        f"original (dashed). Original: {esc(outlines['original'].note)}. Optimised: "
        f"{esc(outlines['optimised'].note)}.</figcaption></figure>"
    )
    return section("Outline", body, "outline")


def _figures_section(model, result, frames: int) -> str:
    from .animate import frame_strip
    from .plots import plot_cycle

    cycle = svg_of(plot_cycle(model, result))
    strip = svg_of(frame_strip(model, result, frames=frames))
    body = (
        f'<figure id="fig-cycle">{cycle}<figcaption>One cycle of the original (dashed) and the '
        "optimised design: the optimiser's prediction (solid) and the simulation of the "
        "optimal actuator force (dotted).</figcaption></figure>"
        f'<figure id="fig-strip">{strip}<figcaption>The motion over the cycle at equally spaced '
        "phases, original and optimised side by side (for the wing: the chord at the "
        "centre of pressure seen from the tip, the leading edge marked, the whole cycle "
        "in grey).</figcaption></figure>"
    )
    return section("Figures", body, "figures")


def _config_section(config_toml, command, doc) -> str:
    body = []
    if command:
        body.append(f"<p>Command: <code>{esc(command)}</code></p>")
    tmpl = doc.get("template")
    if tmpl:
        body.append(
            f"<p>Template: {esc(tmpl.get('source', ''))}, {esc(tmpl.get('knots', ''))} knots.</p>"
        )
    if config_toml is not None:
        body.append(
            '<p class="noprint"><button class="copy" type="button" '
            "onclick=\"copyText('config-toml')\">copy</button> "
            "(run it again with <code>templatedesign optimize --config FILE.toml</code>; a "
            "config is code, like a script: run only configs from sources you trust)</p>"
            f'<pre id="config-toml">{esc(config_toml)}</pre>'
        )
    return section("Configuration", "".join(body) or "<p>not recorded</p>", "config")


def _run_section(doc, timings) -> str:
    solver = doc.get("solver", {}) or {}
    ver = solver.get("versions", {}) or {}
    body = ['<div class="grid"><div><h3>Versions</h3>']
    body.append(value_table(ver, css_id="versions-table", key_header="package"))
    body.append("</div><div><h3>Solver and timings</h3>")
    keys = (
        ("iterations", "IPOPT iterations"),
        ("objective", "objective [-]"),
        ("hessian", "Hessian"),
        ("return_status", "return status"),
        ("starts", "starts"),
        ("succeeded_starts", "succeeded starts"),
        ("agreeing_starts", "starts agreeing on the best objective"),
        ("knots", "knots"),
        ("time_s", "solve time of the best start [s]"),
        ("wall_time_s", "wall time of all starts [s]"),
        ("build_time_s", "problem build time [s]"),
    )
    facts = {label: solver[k] for k, label in keys if k in solver}
    for k, t in (timings or {}).items():
        facts[f"{k} [s]"] = t
    body.append(value_table(facts, css_id="timings-table"))
    opts = solver.get("ipopt_options")
    if opts:
        body.append("<h3>IPOPT options</h3>")
        body.append(value_table(opts, css_id="ipopt-table", key_header="option"))
    body.append("</div></div>")
    return section("Run", "".join(body), "run")


# ---------------------------------------------------------------------- sweep
def sweep_report(doc: Mapping[str, Any], df: Any, *, top_by: str = "objective") -> str:
    """The HTML report of a sweep's results.

    Parameters
    ----------
    doc : mapping
        The document ``sweep --json`` prints (summary counts, timings, ``best`` records).
    df : pandas.DataFrame
        The results rows (for the failures' messages and the scatter plots).
    top_by : str
        Column the best designs are sorted by.

    Returns
    -------
    str
    """
    from .plots import plot_sweep_scatter

    head = (
        f"<header><h1>Sweep report: {esc(doc.get('path', ''))}</h1>"
        f'<p class="meta">{esc(doc.get("cases"))} cases · generated {esc(_stamp())}</p></header>'
    )
    labels = {
        "cases": "cases",
        "succeeded": "solver succeeded",
        "verified": "verified designs",
        "failed": "without a verified design",
        "median_solve_s": "median solve time [s]",
        "median_verify_s": "median verification time [s]",
        "ran": "run now",
        "skipped": "skipped (already in the file)",
        "wall_s": "wall time [s]",
        "workers": "workers",
        "designs_per_s": "throughput [designs/s]",
    }
    counts = {label: doc[k] for k, label in labels.items() if k in doc}
    parts = [head, section("Summary", value_table(counts, css_id="summary-table"), "summary")]
    parts.append(
        section(
            "Cases by status",
            table(
                ["status", "cases"], list(doc.get("by_status", {}).items()), css_id="status-table"
            ),
            "status",
        )
    )
    best = list(doc.get("best", []))
    if best:
        parts.append(_best_section(best, top_by, doc.get("units") or {}))
    parts.append(section("Failures by status", _failures(df), "failures"))
    heat = _grid_section(df, doc.get("units") or {})
    if heat:
        parts.append(heat)
    fig = plot_sweep_scatter(df)
    if fig is not None:
        parts.append(
            section(
                "Scatter plots",
                f'<figure id="fig-scatter">{svg_of(fig)}<figcaption>Each case of the sweep: '
                "verified designs filled, the others as crosses.</figcaption></figure>",
                "scatter",
            )
        )
    return page("templatedesign sweep report", "".join(parts))


def _column_label(column: str, units: Mapping[str, str] | None = None) -> str:
    if column.startswith("metric."):
        label = metric_label(column.removeprefix("metric."))
        if label.endswith("]"):
            return label
    else:
        label = column.removeprefix("input.")
    unit = (units or {}).get(column)
    return f"{label} [{unit}]" if unit else label


#: Value columns of one table of best designs; more continue in a further table.
_BEST_COLUMNS = 8


def _best_section(best, top_by: str, units: Mapping[str, str]) -> str:
    """The best designs, grouped by comparable objectives (equal weights); a table of many
    columns continues in a further table (each repeats the case), so none is wider than the
    page."""
    from .html import num_cell

    cols = [c for c in best[0] if c not in ("case_id", "objective_group")]
    groups: dict[str, list] = {}
    for r in best:
        groups.setdefault(str(r.get("objective_group") or ""), []).append(r)
    body = []
    if len(groups) > 1:
        body.append(
            "<p>Objective values of cases with different weights are not comparable: the best "
            "designs of each group of equal weights (rank all cases by a metric with "
            "<code>--by metric.NAME</code>).</p>"
        )
    blocks = [cols[i : i + _BEST_COLUMNS] for i in range(0, len(cols), _BEST_COLUMNS)]
    for b, block in enumerate(blocks):
        ident = "best-table" if b == 0 else f"best-table-{b + 1}"
        head = "".join(f"<th>{esc(_column_label(c, units))}</th>" for c in block)
        out = [f'<div class="scroll"><table id="{ident}" class="wide">']
        out.append(f"<thead><tr><th>case</th>{head}</tr></thead><tbody>")
        for label, rows in groups.items():
            if len(groups) > 1:
                out.append(
                    f'<tr class="group"><th colspan="{len(block) + 1}">{esc(label)}</th></tr>'
                )
            for r in rows:
                cells = "".join(num_cell(r.get(c)) for c in block)
                out.append(f"<tr><td>{esc(str(r.get('case_id', ''))[:10])}</td>{cells}</tr>")
        out.append("</tbody></table></div>")
        body.append("".join(out))
    return section(f"Best designs by {top_by}", "".join(body), "best")


def _grid_section(df, units: Mapping[str, str]) -> str:
    """Heat maps of the objective and a metric, for a sweep over a 2-D grid."""
    from .sweep_plots import grid_keys, plot_grid

    keys = grid_keys(df)
    if keys is None:
        return ""
    fig = plot_grid(df, *keys, units=units)
    x, y = (k.removeprefix("input.") for k in keys)
    return section(
        "Grid",
        f'<figure id="fig-grid">{svg_of(fig)}<figcaption>The objective and a metric over the '
        f"grid of {esc(x)} (across) and {esc(y)} (up); a cross marks a case without a "
        "verified design.</figcaption></figure>",
        "grid",
    )


def _failures(df) -> str:
    if df is None or not len(df) or "ok" not in df:
        return "<p>none</p>"
    bad = df[~df["ok"].fillna(False).astype(bool)]
    if not len(bad):
        return "<p>none: every case gave a verified design.</p>"
    rows = []
    for status, group in bad.groupby("status", sort=True):
        msgs = group["message"].dropna().astype(str) if "message" in group else []
        example = next(iter(msgs), "")
        rows.append((str(status), int(len(group)), example[:300]))
    out = [
        '<div class="scroll"><table id="failures-table"><thead><tr><th>status</th><th>cases</th>'
        "<th>first message</th></tr></thead><tbody>"
    ]
    for status, n, example in rows:
        out.append(
            f'<tr><td>{esc(status)}</td><td class="num" data-value="{n}">{n}</td>'
            f"<td>{esc(example)}</td></tr>"
        )
    out.append("</tbody></table></div>")
    return "".join(out)


# ---------------------------------------------------------------------- reproduce
def reproduce_report(
    doc: Mapping[str, Any],
    outputs: Sequence[Any] = (),
    *,
    command: str | None = None,
) -> str:
    """The HTML report of reproduced figures and tables.

    Parameters
    ----------
    doc : mapping
        The document ``reproduce --json`` prints (``figure`` and ``summary``).
    outputs : sequence of FigureOutput
        The reproduced figures (their SVG files are inlined, their notes shown).
    command : str, optional
        The command line.

    Returns
    -------
    str
    """
    from .._version import versions
    from .html import clean_svg

    summaries = doc.get("summary", {})
    if doc.get("figure") != "all":
        summaries = {doc.get("figure"): summaries}
    by_name = {o.figure: o for o in outputs}
    parts = [
        f"<header><h1>Reproduced: {esc(', '.join(map(str, summaries)))}</h1>"
        f'<p class="meta">generated {esc(_stamp())}</p>'
        + (f"<p>Command: <code>{esc(command)}</code></p>" if command else "")
        + "</header>"
    ]
    for i, (name, summary) in enumerate(summaries.items()):
        out = by_name.get(name)
        body = []
        if out is not None:
            svgs = [p for p in out.files if Path(p).suffix == ".svg"]
            for j, path in enumerate(svgs):
                svg = clean_svg(Path(path).read_text(encoding="utf-8"), prefix=f"r{i}-{j}-")
                body.append(
                    f'<figure class="repro">{svg}<figcaption>{esc(Path(path).name)}'
                    "</figcaption></figure>"
                )
            for note in out.notes:
                body.append(f"<p class='muted'>{esc(note)}</p>")
            data = [Path(p).name for p in out.files if Path(p).suffix in (".csv", ".md")]
            if data:
                body.append(f"<p class='muted'>Data beside this report: {esc(', '.join(data))}</p>")
        body.append("<h3>Summary numbers</h3>")
        body.append(value_table(_flat(summary), css_id=f"summary-{name}"))
        parts.append(section(str(name), "".join(body), f"figure-{name}"))
    parts.append(section("Versions", value_table(versions(), key_header="package"), "run"))
    return page("templatedesign reproduce report", "".join(parts))


def _flat(summary: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in summary.items():
        if isinstance(v, Mapping):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out
