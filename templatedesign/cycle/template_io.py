"""Reading a template cycle from a CSV file of measured (or computed) samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DataFormatError
from .template import Template, measured_template

__all__ = ["load_template_file"]


def load_template_file(
    path: str | Path, model, *, knots: int = 80, frequency_hz: float | None = None
) -> Template:
    """Load ``t, <coordinate>...`` columns (header row with the coordinate names) as a template.

    Parameters
    ----------
    path : str or Path
        CSV file; first row names the columns: ``t`` [ms] then one column per coordinate of the
        model, by name [unit].
    model : Model
        The model whose coordinates the columns must name.
    knots : int
        Template knots N.
    frequency_hz : float, optional
        Cycle frequency [Hz]; default: the span of ``t`` is one period.

    Returns
    -------
    Template
    """
    p = Path(path)
    if p.is_dir():
        raise DataFormatError(
            "is a folder, not a CSV file", where=str(p), fix="check template.file"
        )
    if not p.is_file():
        raise DataFormatError(f"template file not found: {p}", fix="check template.file")
    try:
        lines = p.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise DataFormatError(
            f"not a text (UTF-8) CSV file: byte {exc.start} cannot be read",
            where=str(p),
            fix="give a CSV file with a header row t,<coordinates>",
        ) from None
    except OSError as exc:
        raise DataFormatError(
            f"cannot read the file ({exc.strerror or exc})", where=str(p), fix="check it"
        ) from None
    if not lines:
        raise DataFormatError("empty file", where=str(p))
    header = [h.strip() for h in lines[0].split(",")]
    need = ["t", *model.coordinate_names]
    missing = [c for c in need if c not in header]
    if missing:
        raise DataFormatError(
            f"missing column(s) {missing}; header is {header}",
            where=f"{p}:1",
            fix=f"name the columns {need}",
        )
    rows = []
    for ln, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        row = []
        for name in need:
            col = header.index(name)
            try:
                value = float(cells[col])
            except (IndexError, ValueError):
                raise DataFormatError(
                    f"column {name!r} is not a number", where=f"{p}:{ln}:{col + 1}"
                ) from None
            if not np.isfinite(value):
                raise DataFormatError(
                    f"column {name!r} is {cells[col].strip()}: need a finite number",
                    where=f"{p}:{ln}:{col + 1}",
                    fix="remove or fill in the sample",
                )
            row.append(value)
        if rows and row[0] <= rows[-1][0]:
            raise DataFormatError(
                f"time goes backwards or repeats (t = {row[0]:g} after {rows[-1][0]:g})",
                where=f"{p}:{ln}:{header.index('t') + 1}",
                fix="sort the samples by time and drop repeated times",
            )
        rows.append(row)
    a = np.array(rows)
    if len(a) < 8:
        raise DataFormatError(f"only {len(a)} samples; need at least 8", where=str(p))
    period = 1000.0 / frequency_hz if frequency_hz else None
    return measured_template(a[:, 0], a[:, 1:], model.coordinate_names, knots=knots, period=period)
