"""Figures of design results. Plot functions take results and never compute physics."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_cycle", "save_figure"]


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
