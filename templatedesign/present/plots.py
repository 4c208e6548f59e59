"""Figures of design results. Plot functions take results and never compute physics."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_cycle", "plot_outlines", "plot_sweep_scatter", "save_figure"]


def save_figure(fig, out_dir: str | Path, name: str) -> list[Path]:
    """Save ``fig`` as PNG and SVG in ``out_dir``; returns the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{name}.png", out / f"{name}.svg"]
    for p in paths:
        fig.savefig(p, dpi=150, bbox_inches="tight")
    return paths


def _force_keys(model) -> list[str]:
    """Key suffix of each actuator's panels: none for one actuator, ``:coordinate`` for more."""
    act = list(model.actuated_indices)
    if len(act) == 1:
        return [""]
    return [f":{model.coordinate_names[i]}" for i in act]


def _series(model, traj: dict[str, Any]) -> dict[str, np.ndarray]:
    """The plotted quantities of one cycle, from stored trajectory arrays."""
    t = np.asarray(traj["t"])
    period = traj.get("period", t[-1] + (t[1] - t[0]))
    out = {"phase": t / period}
    q = np.asarray(traj["q"])
    for j, name in enumerate(model.coordinate_names):
        unit = model.coordinates[j].unit
        out[name] = np.degrees(q[:, j]) if unit == "rad" else q[:, j]
    u = np.asarray(traj["u"]).reshape(len(t), -1)
    v = np.asarray(traj["v"]).reshape(len(t), -1) if "v" in traj else None
    for a, key in enumerate(_force_keys(model)):  # one force (and power) per actuator
        out[f"u{key}"] = u[:, a]
        if v is not None:
            out[f"power{key}"] = u[:, a] * v[:, a]
    for name, v in traj.get("outputs", {}).items():
        out[name] = np.asarray(v)
    return out


def plot_cycle(model, result, *, axes=None):
    """One cycle of the original and the optimised design: coordinates, force, outputs, power.

    Parameters
    ----------
    model : Model
        The model (for coordinate names and units).
    result : DesignResult
        A solved design (uses its predicted trajectories and, if present, the verification run).
    axes : sequence of matplotlib Axes, optional
        Axes to draw on (one per panel); created when omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    opt = _series(model, result.trajectory)
    init = _series(model, result.initial_trajectory) if result.initial_trajectory else None
    sim = None
    if result.verification is not None and result.verification.trajectory:
        vt = dict(result.verification.trajectory)
        vt["period"] = result.trajectory["period"]
        sim = _series(model, vt)
    forces = [f"u{k}" for k in _force_keys(model)]
    powers = [f"power{k}" for k in _force_keys(model)]
    outputs = [k for k in opt if k in model.output_exprs]
    panels = [p for p in [*model.coordinate_names, *forces, *outputs, *powers] if p in opt]
    if axes is None:
        fig, axes = plt.subplots(len(panels), 1, figsize=(6.5, 2.0 * len(panels)), sharex=True)
    else:
        fig = axes[0].figure
    labels = {"u": "actuator force [mN]", "power": "actuator power [mW]"}
    for name in outputs:  # every output with its declared unit
        unit = model.output_unit(name)
        labels[name] = f"{name} [{unit}]" if unit else name
    template = result.trajectory.get("template")
    for ax, key in zip(np.atleast_1d(axes), panels, strict=False):
        if init is not None and key in init:
            ax.plot(init["phase"], init[key], "--", color="0.5", label="original")
        if template is not None and key in model.coordinate_names:
            j = model.coordinate_names.index(key)
            y = np.asarray(template)[:, j]
            y = np.degrees(y) if model.coordinates[j].unit == "rad" else y
            ax.plot(opt["phase"], y, "-", color="0.75", lw=3, alpha=0.6, label="template")
        ax.plot(opt["phase"], opt[key], "-", color="C0", label="optimised (prediction)")
        if sim is not None and key in sim:
            ax.plot(sim["phase"], sim[key], ":", color="C3", label="optimised (simulation)")
        if key in model.coordinate_names:
            j = model.coordinate_names.index(key)
            unit = "deg" if model.coordinates[j].unit == "rad" else model.coordinates[j].unit
            ax.set_ylabel(f"{key} [{unit}]")
        elif ":" in key:  # several actuators: name the actuated coordinate
            kind, coord = key.split(":", 1)
            ax.set_ylabel(labels[kind].replace(" [", f", {coord} ["))
        else:
            ax.set_ylabel(labels.get(key, key))
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=7, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("phase of the cycle [-]")
    fig.tight_layout()
    return fig


#: Metrics the sweep scatter plots show against the inputs, the first one present is used.
_SWEEP_Y = ("metric.specific_lift", "objective", "metric.mean_mech_power_mW")


def plot_sweep_scatter(df, *, y: str | None = None, max_inputs: int = 4, axes=None):
    """Scatter plots of a sweep: each numeric input against a metric, and lift against force.

    Parameters
    ----------
    df : pandas.DataFrame
        A sweep's results table (``input.*``, ``metric.*``, ``objective``, ``ok`` columns).
    y : str, optional
        Column on the vertical axes (default: ``metric.specific_lift``, else ``objective``).
    max_inputs : int
        Numeric inputs shown at most (one panel each).
    axes : sequence of matplotlib Axes, optional
        Axes to draw on (one per panel); created when omitted.

    Returns
    -------
    matplotlib.figure.Figure or None
        None when the table has nothing to plot.
    """
    import matplotlib.pyplot as plt
    import pandas as pd

    if df is None or not len(df):
        return None
    y = y or next((c for c in _SWEEP_Y if c in df.columns and df[c].notna().any()), None)
    inputs = [
        c
        for c in df.columns
        if c.startswith("input.")
        and pd.api.types.is_numeric_dtype(df[c])
        and df[c].nunique(dropna=True) > 1
    ][:max_inputs]
    pairs = [(x, y) for x in inputs] if y else []
    lift, force = "metric.mean_lift_mg", "metric.peak_actuator_force_mN"
    if lift in df.columns and force in df.columns and df[lift].notna().any():
        pairs.append((force, lift))
    if not pairs:
        return None
    ok = df["ok"].fillna(False).astype(bool).to_numpy() if "ok" in df else np.ones(len(df), bool)
    if axes is None:
        cols = min(3, len(pairs))
        rows = -(-len(pairs) // cols)
        fig, axes = plt.subplots(
            rows, cols, figsize=(3.4 * cols, 2.8 * rows), squeeze=False, layout="constrained"
        )
        for ax in axes.ravel()[len(pairs) :]:
            ax.set_visible(False)
    else:
        fig = np.atleast_1d(axes)[0].figure
    for ax, (xc, yc) in zip(np.ravel(axes), pairs, strict=False):
        xv = pd.to_numeric(df[xc], errors="coerce").to_numpy(float)
        yv = pd.to_numeric(df[yc], errors="coerce").to_numpy(float)
        ax.scatter(xv[ok], yv[ok], s=14, color="C0", label="verified")
        if (~ok).any():
            ax.scatter(xv[~ok], yv[~ok], s=18, marker="x", color="C3", label="not verified")
        ax.set_xlabel(_sweep_label(xc), fontsize=8)
        ax.set_ylabel(_sweep_label(yc), fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    np.ravel(axes)[0].legend(fontsize=7)
    return fig


def _sweep_label(column: str) -> str:
    from .html import metric_label

    name = column.removeprefix("metric.").removeprefix("input.")
    return metric_label(name) if column.startswith("metric.") else name


def plot_outlines(outlines: Any, *, ax=None):
    """The optimised design's outline over the original's (values of the model's family).

    Parameters
    ----------
    outlines : mapping
        ``{"original": Outline, "optimised": Outline}``
        (:class:`~templatedesign.model.family.Outline`: polygon vertices and axis labels).
    ax : matplotlib.axes.Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, ax = plt.subplots(figsize=(6.4, 2.8))
    else:
        fig = ax.figure
    styles = {
        "original": {"color": "0.45", "ls": "--", "lw": 1.4},
        "optimised": {"color": "C0", "ls": "-", "lw": 2.0},
    }
    first = None
    for name, o in outlines.items():
        x, y = np.append(o.x, o.x[0]), np.append(o.y, o.y[0])
        ax.plot(x, y, label=name, **styles.get(name, {}))
        if name == "optimised":
            ax.fill(x, y, color="C0", alpha=0.12, lw=0)
        first = first or o
    ax.set_aspect("equal")
    if first is not None:
        ax.set_xlabel(first.xlabel)
        ax.set_ylabel(first.ylabel)
    ax.legend(loc="lower right", fontsize="small", frameon=False)
    fig.tight_layout()
    return fig
