"""Terminal tables (rich) and progress of the commands.

Progress goes to stderr only, and only when stderr is a terminal: logs and ``--json`` runs stay
clean.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from ..cycle.metrics import flat_metrics, metric_rows
from ..present.html import METRIC_LABELS, metric_label
from .formatting import fmt_number as _fmt

__all__ = ["design_table", "print_design_table", "progress_bar", "quantity_table"]


def design_table(model, result):
    """Original vs optimised design and metrics as a :class:`rich.table.Table` (Table I style).

    Parameters
    ----------
    model : Model
        The model (parameter units).
    result : DesignResult
        The solved design.

    Returns
    -------
    rich.table.Table
    """
    from rich.markup import escape
    from rich.table import Table

    t = Table(title=escape(f"{model.name}: original and optimised"), title_justify="left")
    t.add_column("parameter / metric")
    t.add_column("unit", style="dim")
    t.add_column("original", justify="right")
    t.add_column("optimised", justify="right", style="bold")
    for p in model.parameters:
        t.add_row(
            escape(p.name),
            escape(p.unit or "-"),
            _fmt(result.initial_params.get(p.name)),
            _fmt(result.params[p.name]),
        )
    t.add_section()
    peaks = {f"peak_{o}" for o in model.output_exprs}  # the table shows the means
    rows = [(k, v) for k, v in metric_rows(model) if k not in peaks]
    met, init = flat_metrics(result.metrics), flat_metrics(result.initial_metrics)
    keys = [k for k, _ in rows if k in met]
    keys = keys or [k for k in _DESIGN_METRICS if k in met] or sorted(met)
    for k in keys:
        name, _, unit = metric_label(k, model).partition(" [")
        t.add_row(escape(name), escape(unit.rstrip("]") or "-"), _fmt(init.get(k)), _fmt(met[k]))
    return t


def quantity_table(model, params, metrics, *, title: str):
    """A design's parameters and metrics with their units, as a :class:`rich.table.Table`.

    Parameters
    ----------
    model : Model
        The model (parameter and output units, metric labels).
    params : mapping
        Design parameter values by name [their units].
    metrics : mapping
        Flat metrics (``simulate``'s), by key.
    title : str

    Returns
    -------
    rich.table.Table
    """
    from rich.markup import escape
    from rich.table import Table

    from ..sweep.units import column_unit, model_units

    known = model_units(model)
    t = Table(title=escape(title), title_justify="left")
    t.add_column("parameter / metric")
    t.add_column("unit", style="dim")
    t.add_column("value", justify="right")
    for p in model.parameters:
        t.add_row(escape(p.name), escape(p.unit or "-"), _fmt(params.get(p.name)))
    t.add_section()
    for k, v in metrics.items():
        label = metric_label(k, model)
        name = label.partition(" [")[0] if label != k else k
        unit = column_unit(f"metric.{k}", known) or "-"
        t.add_row(escape(name), escape(unit), _fmt(v))
    return t


#: The DESIGN §5 metrics, shown when the result has them (otherwise every metric is shown).
_DESIGN_METRICS = [k for k in METRIC_LABELS if "series" not in k and k != "net_mech_power_mW"]


def print_design_table(model, result) -> None:
    """Print :func:`design_table` on stdout."""
    from rich.console import Console

    Console(highlight=False).print(design_table(model, result))


@contextmanager
def progress_bar(total: int, label: str, *, enabled: bool = True) -> Iterator[Any]:
    """A progress bar on stderr; yields ``advance(n=1)``.

    Shown only when ``enabled`` and stderr is a terminal; otherwise ``advance`` does nothing.
    """
    from rich.console import Console

    console = Console(stderr=True)
    if not enabled or total < 1 or not console.is_terminal:
        yield lambda n=1: None
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn(f"[bold]{label}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task(label, total=total)
        yield lambda n=1: bar.update(task, advance=n)
