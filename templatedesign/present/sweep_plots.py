"""Heat maps of a 2-D sweep grid: the objective and a metric over the two swept keys.

Plot functions take a results table and never compute physics.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["grid_keys", "plot_grid", "DEFAULT_GRID_METRICS"]

#: The metric a heat map shows beside the objective, the first one present is used.
DEFAULT_GRID_METRICS = (
    "metric.mean_lift_mg",
    "metric.specific_lift",
    "metric.mean_mech_power_mW",
    "metric.peak_actuator_force_mN",
)


def _column(df, name: str, prefix: str) -> str:
    if name in df.columns:
        return name
    if f"{prefix}{name}" in df.columns:
        return f"{prefix}{name}"
    raise ValueError(
        f"{name!r} is not a column of the results; columns: "
        + ", ".join(c for c in df.columns if c.startswith(prefix))
    )


def _varying(df) -> list[str]:
    """The inputs that take more than one value."""
    return [
        c
        for c in df.columns
        if c.startswith("input.") and df[c].astype(str).nunique(dropna=False) > 1
    ]


def grid_keys(df) -> tuple[str, str] | None:
    """The two swept keys of a 2-D grid (numeric inputs; no other input varies), else None.

    Parameters
    ----------
    df : pandas.DataFrame
        A sweep's results table.

    Returns
    -------
    (str, str) or None
        The columns (``input.KEY``) for the horizontal and the vertical axis.
    """
    import pandas as pd

    if df is None or not len(df):
        return None
    keys = _varying(df)
    if len(keys) != 2 or not all(pd.api.types.is_numeric_dtype(df[k]) for k in keys):
        return None
    return keys[1], keys[0]  # the grid's last key (fastest) across


def _label(column: str, units: Mapping[str, str]) -> str:
    from .html import metric_label

    name = column.removeprefix("input.")
    if column.startswith("metric."):
        label = metric_label(column.removeprefix("metric."))
        if label.endswith("]"):
            return label
        name = label
    unit = units.get(column)
    return f"{name} [{unit}]" if unit else name


def plot_grid(
    df,
    x: str | None = None,
    y: str | None = None,
    metric: str | None = None,
    *,
    where: Mapping[str, Any] | None = None,
    units: Mapping[str, str] | None = None,
    annotate: bool | None = None,
    axes: Sequence[Any] | None = None,
):
    """Heat maps of the objective and a metric over two swept keys.

    Each cell is one case of the grid; a case without a verified design is crossed out and
    left blank.

    Parameters
    ----------
    df : pandas.DataFrame
        A sweep's results table (``input.*``, ``objective``, ``metric.*``, ``ok``).
    x, y : str, optional
        The swept keys across and up (``constraints.min_lift_mg`` or ``input.constraints...``);
        default: the two keys of a 2-D grid (:func:`grid_keys`).
    metric : str, optional
        The metric beside the objective (``mean_lift_mg`` or ``metric.mean_lift_mg``); default
        the first of :data:`DEFAULT_GRID_METRICS` in the table.
    where : mapping, optional
        Values of the other inputs that vary (key -> value): the cases drawn.
    units : mapping, optional
        Column -> unit, for the labels.
    annotate : bool, optional
        Write each cell's value (default: for grids of at most 12 x 12).
    axes : sequence of two matplotlib Axes, optional

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ValueError
        No 2-D grid (give ``x`` and ``y``), an unknown column, or other inputs that vary and are
        not fixed by ``where``, so that a cell would hold several cases.
    """
    import matplotlib.pyplot as plt
    import pandas as pd

    units = dict(units or {})
    sel = df
    for key, value in (where or {}).items():
        sel = sel[sel[_column(df, key, "input.")] == value]
    if x is None or y is None:
        keys = grid_keys(sel)
        if keys is None:
            raise ValueError(
                "the results are not a 2-D grid of numbers: give x and y (two swept keys of "
                + ", ".join(c.removeprefix("input.") for c in _varying(sel))
                + ") and fix the others with where={key: value}"
            )
        x = x or keys[0]
        y = y or keys[1]
    xc, yc = _column(df, x, "input."), _column(df, y, "input.")
    others = [c for c in _varying(sel) if c not in (xc, yc)]
    if others:
        raise ValueError(
            "other inputs vary too, so a cell would hold several cases: fix "
            + ", ".join(c.removeprefix("input.") for c in others)
            + " with where={key: value}"
        )
    if metric is None:
        metric = next((c for c in DEFAULT_GRID_METRICS if c in df.columns), None)
    panels = ["objective"] + ([_column(df, metric, "metric.")] if metric else [])
    xs = np.sort(pd.unique(sel[xc].dropna()))
    ys = np.sort(pd.unique(sel[yc].dropna()))
    ok = sel["ok"].fillna(False).astype(bool) if "ok" in sel else pd.Series(True, sel.index)
    ix = {v: i for i, v in enumerate(xs)}
    iy = {v: i for i, v in enumerate(ys)}
    if annotate is None:
        annotate = len(xs) <= 12 and len(ys) <= 12
    if axes is None:
        fig, axes = plt.subplots(
            1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False, layout="constrained"
        )
        axes = axes[0]
    fig = axes[0].figure
    for ax, col in zip(axes, panels, strict=False):
        z = np.full((len(ys), len(xs)), np.nan)
        bad = []
        for (_, row), good in zip(sel.iterrows(), ok, strict=True):
            if pd.isna(row[xc]) or pd.isna(row[yc]):
                continue
            i, j = iy[row[yc]], ix[row[xc]]
            if good and col in row and pd.notna(row[col]):
                z[i, j] = float(row[col])
            else:
                bad.append((j, i))
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
        fig.colorbar(im, ax=ax, label=_label(col, units) if col != "objective" else "objective")
        for j, i in bad:
            ax.plot(j, i, marker="x", color="C3", ms=9, mew=1.5, ls="none")
        if annotate:
            finite = z[np.isfinite(z)]
            mid = (finite.min() + finite.max()) / 2 if finite.size else 0.0
            for i in range(len(ys)):
                for j in range(len(xs)):
                    if np.isfinite(z[i, j]):
                        ax.text(
                            j, i, f"{z[i, j]:.4g}", ha="center", va="center", fontsize=7,
                            color="black" if z[i, j] > mid else "white",
                        )  # fmt: skip
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs], fontsize=7)
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys], fontsize=7)
        ax.set_xlabel(_label(xc, units), fontsize=8)
        ax.set_ylabel(_label(yc, units), fontsize=8)
        title = "objective [-]" if col == "objective" else _label(col, units)
        ax.set_title(title, fontsize=9)
    return fig
