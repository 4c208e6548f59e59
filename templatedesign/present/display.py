"""How results show themselves: short reprs, notebook HTML (table and a small figure), plots.

The result classes (:class:`~templatedesign.design.solve.DesignResult`,
:class:`~templatedesign.design.solve.Verification`, :class:`~templatedesign.sweep.SweepResult`) call
these functions from thin methods (``__repr__``, ``_repr_html_``, ``plot``, ``animate``). The
HTML is self-contained (inline CSS and SVG) and stays small: a notebook cell of a design result
is a few tens of kilobytes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..cycle.metrics import actuator_rows, flat_metrics
from .html import esc, fmt, metric_label, num_cell, svg_of

__all__ = [
    "design_repr",
    "design_html",
    "verification_repr",
    "verification_html",
    "sweep_repr",
    "sweep_html",
    "plot_coordinates",
    "animate_result",
    "KEY_METRICS",
    "multiplier_text",
]

#: Metrics shown in a design's notebook table (those present), in this order.
KEY_METRICS = (
    "frequency_hz",
    "mean_lift_mg",
    "peak_actuator_force_mN",
    "peak_actuator_displacement_mm",
    "mean_mech_power_mW",
    "specific_lift",
)

_STYLE = (
    "<style>.td-res table{border-collapse:collapse;font-size:12px;margin:2px 0 6px}"
    ".td-res th,.td-res td{padding:1px 8px;border-bottom:1px solid #ddd;text-align:left}"
    ".td-res td.num{text-align:right;font-variant-numeric:tabular-nums}"
    ".td-res .ok{color:#1e7b34;font-weight:600}.td-res .bad{color:#b42318;font-weight:600}"
    ".td-res svg{max-width:420px;height:auto;display:block}"
    ".td-res .cols{display:flex;flex-wrap:wrap;gap:12px;align-items:flex-start}</style>"
)


def multiplier_text(entry: dict) -> str:
    """A constraint's multiplier with its unit, e.g. ``"0.098 per (bound / 4.9 mN) = 0.02 per
    mN"`` (the objective's change per unit the bound moves; ``""`` without a multiplier).

    Parameters
    ----------
    entry : dict
        One entry of ``result.constraints`` (``multiplier``; ``scale``, ``multiplier_per_unit``,
        ``multiplier_unit`` and ``unit`` where the bound's unit is known).
    """
    mu = entry.get("multiplier")
    if mu is None:
        return ""
    if entry.get("multiplier_per_unit") is None:
        return f"{mu:.3g} per unit of the scaled row"
    per = entry.get("multiplier_unit", "per unit")
    unit = per[4:] if per.startswith("per ") else ""
    return f"{mu:.3g} per (bound / {entry['scale']:.3g} {unit}) = {entry['multiplier_per_unit']:.3g} {per}"


def _short(v: Any) -> str:
    return fmt(v) if isinstance(v, (int, float)) else str(v)


def _model_of(result) -> Any:
    return getattr(result, "model", None)


def _coordinate_names(result, n: int) -> list[str]:
    model = _model_of(result)
    if model is not None:
        return list(model.coordinate_names)
    names = getattr(result, "record", {}).get("coordinates")  # a result read from JSON
    if isinstance(names, list) and len(names) == n:
        return [str(c) for c in names]
    return [f"q[{j}]" for j in range(n)]


# ---------------------------------------------------------------------- design results
def design_repr(result) -> str:
    """One line: status, verification, objective and the design."""
    v = result.verification
    ver = "not verified" if v is None else ("verified" if v.ok else "VERIFICATION FAILED")
    params = ", ".join(f"{k}={_short(x)}" for k, x in result.params.items())
    if len(params) > 200:
        params = params[:197] + "..."
    model = _model_of(result)
    name = f"{model.name}, " if model is not None else ""
    obj = result.solver.get("objective")
    found = getattr(result, "warnings", ())
    warned = f", {len(found)} WARNING{'S' if len(found) > 1 else ''}" if found else ""
    return (
        f"DesignResult({name}{result.status}, {ver}{warned}, objective={_short(obj)}, "
        f"active={len(result.active_constraints)}, params={{{params}}})"
    )


def design_html(result) -> str:
    """Notebook HTML of a design result: status, design and key metrics, a small figure."""
    model = _model_of(result)
    v = result.verification
    ok = result.success and (v is None or v.ok)
    head = (
        f"<b>DesignResult</b>{' · ' + esc(model.name) if model is not None else ''} · "
        f"<span class='{'ok' if ok else 'bad'}'>{esc(result.status)}</span>"
        + ("" if v is None else f" · verification {'OK' if v.ok else 'FAILED'}")
        + f"<br><small>{esc(result.message)}</small>"
        + "".join(
            f"<br><span class='bad'>warning: {esc(w.message)} [{esc(w.code)}]</span>"
            for w in getattr(result, "warnings", ())
        )
    )
    rows = ["<table><tr><th>parameter</th><th>original</th><th>optimised</th></tr>"]
    for k, x in result.params.items():
        unit = ""
        if model is not None and k in model.param_names:
            unit = model.parameter(k).unit
        label = f"{k} [{unit}]" if unit else k
        rows.append(
            f"<tr><td>{esc(label)}</td>{num_cell(result.initial_params.get(k))}{num_cell(x)}</tr>"
        )
    met, init = flat_metrics(result.metrics), flat_metrics(result.initial_metrics)
    keys = [k for k in KEY_METRICS if k in met] or sorted(met)[:8]
    if model is not None and len(model.actuated_indices) > 1:
        keys += [k for k, _ in actuator_rows(model) if k in met]
    for k in keys:
        rows.append(
            f"<tr><td>{esc(metric_label(k, model))}</td>"
            f"{num_cell(init.get(k))}{num_cell(met[k])}</tr>"
        )
    rows.append("</table>")
    active = ", ".join(result.active_constraints) or "none"
    foot = f"<small>active: {esc(active)}</small>"
    fig = _small_figure(lambda ax: plot_coordinates(result, ax=ax))
    return (
        f"{_STYLE}<div class='td-res'>{head}<div class='cols'><div>{''.join(rows)}{foot}</div>"
        f"<div>{fig}</div></div></div>"
    )


def _small_figure(draw) -> str:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.2, 2.4), layout="constrained")
    draw(ax)
    ax.tick_params(labelsize=7)
    return svg_of(fig)


def _traces(q, names, units) -> dict[str, np.ndarray]:
    q = np.asarray(q, float)
    out = {}
    for j, name in enumerate(names):
        out[name] = np.degrees(q[:, j]) if units[j] == "rad" else q[:, j]
    return out


def plot_coordinates(result, *, ax=None):
    """The coordinates over one cycle: original (dashed), optimised, simulation (dotted).

    Parameters
    ----------
    result : DesignResult
        A solved design.
    ax : matplotlib.axes.Axes, optional
        Axes to draw on; created when omitted.

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6.0, 3.0), layout="constrained")
    q = np.asarray(result.trajectory["q"])
    names = _coordinate_names(result, q.shape[1])
    model = _model_of(result)
    units = [c.unit for c in model.coordinates] if model is not None else [""] * len(names)
    runs = [("optimised", result.trajectory, "-")]
    if result.initial_trajectory:
        runs.insert(0, ("original", result.initial_trajectory, "--"))
    v = result.verification
    if v is not None and v.trajectory:
        runs.append(("simulated", dict(v.trajectory), ":"))
    for label, traj, style in runs:
        values = _traces(traj["q"], names, units)
        for j, (name, y) in enumerate(values.items()):
            ax.plot(np.arange(len(y)) / len(y), y, style, color=f"C{j}", label=f"{name}, {label}")
    shown = sorted({("deg" if u == "rad" else u) for u in units} - {""})
    ax.set_xlabel("phase of the cycle [-]", fontsize=8)
    ax.set_ylabel(f"coordinates [{', '.join(shown) or '-'}]", fontsize=8)
    ax.legend(fontsize=6, ncol=len(runs), loc="lower center", bbox_to_anchor=(0.5, 1.0))
    ax.grid(alpha=0.3)
    return ax


def animate_result(result, *, frames: int = 40):
    """The animation of :func:`~templatedesign.present.animate.animate_design` for a result.

    Raises
    ------
    ValueError
        If the result does not know its model.
    """
    from .animate import animate_design

    return animate_design(_model_for_animation(result), result, frames=frames)


def notebook_animation_result(result, *, frames: int = 40, fps: float = 20.0, dpi: float = 80.0):
    """The :class:`~templatedesign.present.animate.MotionAnimation` of a result (a notebook
    plays it).

    Raises
    ------
    ValueError
        If the result does not know its model.
    """
    from .animate import notebook_animation

    model = _model_for_animation(result)
    return notebook_animation(model, result, frames=frames, fps=fps, dpi=dpi)


def _model_for_animation(result):
    model = _model_of(result)
    if model is None:
        raise ValueError(
            "this result does not know its model (a result read from JSON has none): call "
            "templatedesign.present.animate.notebook_animation(model, result) (or "
            "animate_design(model, result))"
        )
    return model


# ---------------------------------------------------------------------- verification
def verification_repr(v) -> str:
    """One line: ok, the largest relative error, the Floquet multiplier."""
    errs = v.relative_errors
    worst = max(errs, key=errs.get) if errs else None
    worst_s = f", worst {worst} {errs[worst]:.2%}" if worst else ""
    return (
        f"Verification(ok={v.ok}, converged={v.converged}{worst_s}, "
        f"floquet_multiplier={_short(v.floquet_multiplier)})"
    )


def draw_verification(v, ax) -> None:
    """The simulated cycle (dotted) beside the predicted one (solid), each coordinate by name.

    Parameters
    ----------
    v : Verification
        Its ``trajectory`` (simulated), ``predicted_trajectory``, ``coordinates`` and
        ``coordinate_units``; ``rad`` coordinates are drawn in degrees.
    ax : matplotlib.axes.Axes
        Axes to draw on (x: phase of the cycle [-]).
    """
    q_sim = np.asarray(v.trajectory["q"], float)
    n = q_sim.shape[1]
    names = list(v.coordinates) if len(v.coordinates) == n else [f"q[{j}]" for j in range(n)]
    units = list(v.coordinate_units) if len(v.coordinate_units) == n else [""] * n
    runs = [("simulated", q_sim, ":")]
    if "q" in v.predicted_trajectory:
        runs.insert(0, ("predicted", np.asarray(v.predicted_trajectory["q"], float), "-"))
    for label, q, style in runs:
        for j, (name, y) in enumerate(_traces(q, names, units).items()):
            ax.plot(np.arange(len(y)) / len(y), y, style, color=f"C{j}", label=f"{name}, {label}")
    shown = sorted({("deg" if u == "rad" else u) for u in units} - {""})
    ax.set_xlabel("phase of the cycle [-]", fontsize=8)
    ax.set_ylabel(f"coordinates [{', '.join(shown) or '-'}]", fontsize=8)
    ax.legend(fontsize=6)
    ax.grid(alpha=0.3)


def verification_html(v) -> str:
    """Notebook HTML of a verification: compared metrics, stability, a small figure."""
    rows = ["<table><tr><th>metric</th><th>predicted</th><th>simulated</th><th>error</th></tr>"]
    for k in v.predicted:
        rows.append(
            f"<tr><td>{esc(metric_label(k))}</td>{num_cell(v.predicted[k])}"
            f"{num_cell(v.simulated.get(k))}{num_cell(v.relative_errors.get(k))}</tr>"
        )
    rows.append("</table>")
    head = (
        f"<b>Verification</b> · <span class='{'ok' if v.ok else 'bad'}'>"
        f"{'OK' if v.ok else 'FAILED'}</span> · Floquet multiplier {esc(fmt(v.floquet_multiplier))}"
        f"<br><small>{esc(v.message)}</small>"
    )
    fig = ""
    if v.trajectory and "q" in v.trajectory:

        def draw(ax):
            draw_verification(v, ax)

        fig = _small_figure(draw)
    return f"{_STYLE}<div class='td-res'>{head}<div class='cols'><div>{''.join(rows)}</div><div>{fig}</div></div></div>"


# ---------------------------------------------------------------------- sweeps
def sweep_repr(res) -> str:
    """One line: cases run, skipped, failed, time and file."""
    return (
        f"SweepResult(rows={len(res.table)}, ran={res.ran}, skipped={res.skipped}, "
        f"failed={res.failed}, wall_s={res.wall_s:.3g}, workers={res.workers}, "
        f"path={str(res.path) if res.path else None!r})"
    )


def sweep_html(res, summary: dict, best) -> str:
    """Notebook HTML of a sweep: counts by status, the best designs, a small scatter plot.

    Parameters
    ----------
    res : SweepResult
        The sweep (its ``table``, counts and wall time).
    summary : dict
        :func:`~templatedesign.sweep.summarise` of its table.
    best : pandas.DataFrame
        :func:`~templatedesign.sweep.best_designs` of its table.
    """
    from .plots import plot_sweep_scatter

    df = res.table
    s = summary
    rows = ["<table><tr><th>status</th><th>cases</th></tr>"]
    rows += [f"<tr><td>{esc(k)}</td>{num_cell(n)}</tr>" for k, n in s["by_status"].items()]
    rows.append("</table>")
    if len(best):
        shown = best.drop(columns=["case_id"]).dropna(axis=1, how="all")
        rows.append("<table><tr>")
        rows += [
            f"<th>{esc(c.removeprefix('metric.').removeprefix('input.'))}</th>"
            for c in shown.columns
        ]
        rows.append("</tr>")
        for rec in shown.to_dict("records"):
            rows.append("<tr>" + "".join(num_cell(_plain(x)) for x in rec.values()) + "</tr>")
        rows.append("</table>")
    head = (
        f"<b>SweepResult</b> · {s['cases']} cases, {s['verified']} verified, "
        f"{res.ran} run now in {res.wall_s:.3g} s on {res.workers} worker(s)"
    )
    fig = ""
    scatter = plot_sweep_scatter(df, max_inputs=1)
    if scatter is not None:
        scatter.set_size_inches(6.0, 2.4)
        fig = svg_of(scatter)
    return f"{_STYLE}<div class='td-res'>{head}<div class='cols'><div>{''.join(rows)}</div><div>{fig}</div></div></div>"


def _plain(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    return x
