"""What every reproduced figure or table returns, and how its files are written."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pandas is imported by the figures that write tables, not at start-up
    import pandas as pd

__all__ = ["FigureOutput", "write_table", "Reproducer"]


@dataclass(frozen=True)
class FigureOutput:
    """The result of reproducing one figure or table.

    Attributes
    ----------
    figure : str
        Name (``fig2``, ``table1``, ...).
    summary : mapping
        The summary numbers printed by ``reproduce`` (JSON-ready values).
    files : list of Path
        Files written (figures as PNG and SVG, data as CSV).
    notes : list of str
        Human-readable remarks (e.g. how the numbers compare with the paper).
    """

    figure: str
    summary: Mapping[str, Any]
    files: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def write_table(df: pd.DataFrame, out_dir: str | Path, name: str) -> Path:
    """Write ``df`` as ``out_dir/name.csv`` and return the path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.csv"
    df.to_csv(path, index=False)
    return path


#: Signature of a figure module's ``run``: ``run(out_dir, *, quick, workers) -> FigureOutput``.
Reproducer = Callable[..., FigureOutput]
