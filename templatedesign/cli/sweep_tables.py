"""The best designs of a sweep as terminal tables that fit the terminal.

Every column is headed by its name and unit; a number is never cut. Columns that do not fit the
terminal's width are left out and named (the default), or, for the columns the user chose with
``--columns``, continued in a further table below (each table repeats the rank ``#``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd

__all__ = ["best_tables", "choose_columns", "cell_text", "column_heading"]

#: Short names of the key columns.
SHORT = {
    "objective": "objective",
    "metric.frequency_hz": "f",
    "metric.mean_lift_mg": "lift",
    "metric.peak_actuator_force_mN": "F_peak",
    "metric.mean_mech_power_mW": "P",
    "metric.specific_lift": "lift/F",
}


def cell_text(v: Any) -> str:
    """A table cell: 4 significant digits, ``-`` for a missing value; never shortened."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def column_heading(column: str, unit: str, shown: Sequence[str] = ()) -> tuple[str, str]:
    """(name, ``[unit]``) of a column: the last part of an input's key when that is unique."""
    if column in SHORT:
        name = SHORT[column]
    elif column.startswith("input."):
        key = column.removeprefix("input.")
        last = key.rsplit(".", 1)[-1]
        others = [c for c in shown if c != column and c.rsplit(".", 1)[-1] == last]
        name = key if others else last
    else:
        name = column.removeprefix("metric.")
    return name, f"[{unit or '?'}]"


def choose_columns(available: Sequence[str], spec: str | None) -> list[str]:
    """The columns ``--columns`` names (comma separated; bare input keys and metric names do),
    in the order given; ``all`` or None: every available column."""
    from ..errors import ConfigError

    if spec is None or spec.strip() == "all":
        return list(available)
    chosen = []
    for raw in spec.split(","):
        name = raw.strip()
        if not name:
            continue
        hits = [c for c in (name, f"input.{name}", f"metric.{name}") if c in available]
        if not hits:
            hits = [c for c in available if c.rsplit(".", 1)[-1] == name]
        if len(hits) != 1:
            what = "is ambiguous" if hits else "is not a column of the best designs"
            raise ConfigError(
                f"--columns {name}: {what}",
                where="--columns",
                fix="use one of: all, " + ", ".join(c.removeprefix("metric.") for c in available),
            )
        if hits[0] not in chosen:
            chosen.append(hits[0])
    return chosen


def _widths(best: pd.DataFrame, cols: Sequence[str], units: Mapping[str, str]):
    out = {}
    for c in cols:
        name, unit = column_heading(c, units.get(c, ""), cols)
        cells = max((len(cell_text(v)) for v in best[c]), default=1)
        # the name may fold over lines, the unit and every number stay whole
        out[c] = max(cells, len(unit), min(len(name), max(cells, 12)))
    return out


def best_tables(
    best: pd.DataFrame,
    units: Mapping[str, str],
    *,
    width: int,
    title: str,
    columns: str | None = None,
) -> tuple[list[Any], list[str]]:
    """The best designs as rich tables no wider than ``width`` characters.

    Parameters
    ----------
    best : pandas.DataFrame
        :func:`~templatedesign.sweep.best_designs` (without ``case_id``).
    units : mapping
        Column -> unit.
    width : int
        The terminal's width [characters].
    title : str
        Title of the (first) table.
    columns : str, optional
        ``--columns``: names (comma separated) or ``all``. Without it the columns that do not
        fit are left out.

    Returns
    -------
    (list of rich.table.Table, list of str)
        The tables, and the columns left out.
    """
    from rich.table import Table
    from rich.text import Text

    available = [c for c in best.columns if not best[c].isna().all()]
    cols = choose_columns(available, columns)
    w = _widths(best, cols, units)
    rank_w = len(str(len(best)))
    blocks: list[list[str]] = [[]]
    used = 1 + rank_w + 3  # left edge, the rank column and its padding and border
    for c in cols:
        need = w[c] + 3
        if blocks[-1] and used + need > width:
            blocks.append([])
            used = 1 + rank_w + 3
        blocks[-1].append(c)
        used += need
    dropped: list[str] = []
    if columns is None and len(blocks) > 1:
        dropped = [c for b in blocks[1:] for c in b]
        blocks = blocks[:1]
    tables = []
    for i, block in enumerate(blocks):
        t = Table(title=title if i == 0 else f"{title} (continued)", title_justify="left")
        t.add_column("#", justify="right", no_wrap=True, width=rank_w)
        for c in block:
            name, unit = column_heading(c, units.get(c, ""), cols)
            head = Text(f"{name}\n{unit}", overflow="fold", no_wrap=False)
            t.add_column(head, justify="right", width=w[c], no_wrap=True)
        for r, (_, row) in enumerate(best.iterrows(), start=1):
            t.add_row(str(r), *(Text(cell_text(row[c]), no_wrap=True) for c in block))
        tables.append(t)
    return tables, dropped
