"""Rows of a sweep's results: JSON-ready values, column kinds, Arrow batches, old journals."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ..errors import DataFormatError

__all__ = ["jsonable", "read_journal", "kind", "merge_kind", "arrow_batch"]


def jsonable(v: Any) -> Any:
    """``v`` as JSON takes it (a NumPy scalar as a Python one, NaN as ``None``)."""
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):  # NumPy scalars
        v = v.item()
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def read_journal(path: Path) -> list[dict[str, Any]]:
    """Rows of an old-style journal; only its last line may be cut off (a kill mid-write)."""
    rows: list[dict[str, Any]] = []
    if not path.exists():
        return rows
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DataFormatError(
            f"cannot read the sweep journal ({exc.strerror})", where=str(path), fix="check it"
        ) from None
    lines = data.split(b"\n")
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        last = n == len(lines) or (n == len(lines) - 1 and not lines[-1])
        try:
            row = json.loads(line.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError):
            if last:  # the line being written when the sweep was killed
                continue
            raise DataFormatError(
                "damaged sweep journal: this line is not a JSON row",
                where=f"{path}:{n}",
                fix="delete the line (its case is then run again) or the journal",
            ) from None
        cid = row.get("case_id") if isinstance(row, dict) else None
        idx = row.get("case_index") if isinstance(row, dict) else None
        if not isinstance(cid, str) or not isinstance(idx, int) or isinstance(idx, bool):
            raise DataFormatError(
                "damaged sweep journal: a row needs a string case_id and an integer case_index",
                where=f"{path}:{n}",
                fix="delete the line (its case is then run again) or the journal",
            )
        rows.append(row)
    return rows


def kind(v: Any) -> str | None:
    """The column kind of a value: ``"bool"``, ``"int"``, ``"float"``, ``"str"`` or ``None``."""
    if v is None:
        return None
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, int):
        return "int"
    if isinstance(v, float):
        return "float"
    return "str"


def merge_kind(old: str | None, new: str | None) -> str | None:
    """The kind of a column holding values of kinds ``old`` and ``new`` (int and float: float;
    any other mix: str)."""
    if old is None or old == new:
        return new if old is None else old
    if new is None:
        return old
    if {old, new} == {"int", "float"}:
        return "float"
    return "str"


def arrow_batch(batch: list[dict[str, Any]], schema):
    """Rows -> a pyarrow table of ``schema`` (values of a text column made text)."""
    import pyarrow as pa

    try:
        return pa.Table.from_pylist(batch, schema=schema)
    except (pa.ArrowInvalid, pa.ArrowTypeError, TypeError, OverflowError):
        pass
    cols = {}
    for field in schema:
        vals = [r.get(field.name) for r in batch]
        if pa.types.is_string(field.type):
            vals = [None if v is None else v if isinstance(v, str) else json.dumps(v) for v in vals]
        elif pa.types.is_floating(field.type):
            vals = [None if v is None else float(v) for v in vals]
        cols[field.name] = pa.array(vals, type=field.type)
    return pa.table(cols, schema=schema)
