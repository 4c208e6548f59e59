"""Number formatting of the command-line tables."""

from __future__ import annotations

from typing import Any

__all__ = ["fmt_number"]


def fmt_number(v: Any) -> str:
    """A table cell: ``-`` for None, 4 significant digits, fixed point in the usual range."""
    if v is None:
        return "-"
    v = float(v)
    if v == 0:
        return "0"
    if abs(v) >= 1000 or abs(v) < 0.01:
        return f"{v:.4g}"
    return f"{v:.4f}" if abs(v) < 10 else f"{v:.2f}"
