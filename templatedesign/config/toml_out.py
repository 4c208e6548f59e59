"""A small TOML writer for configurations (the standard library reads TOML but does not write it).

Covers what a configuration holds: tables, strings, booleans, integers, floats (``inf`` and
``nan`` included), and arrays of those. ``None`` values are left out (TOML has no null), which
for a configuration means "use the default", as when the key is absent.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["dumps"]

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def dumps(doc: Mapping[str, Any]) -> str:
    """TOML text of a nested mapping.

    Parameters
    ----------
    doc : mapping
        Keys are strings; values are mappings (tables), scalars or sequences of scalars.

    Returns
    -------
    str
        TOML that :func:`tomllib.loads` reads back to ``doc`` (without its ``None`` values).

    Raises
    ------
    TypeError
        For a value TOML cannot hold (e.g. an object that is not a number, string or sequence).
    """
    lines: list[str] = []
    _table(doc, (), lines)
    return "\n".join(lines).strip() + "\n"


def _table(doc: Mapping[str, Any], path: tuple[str, ...], lines: list[str]) -> None:
    scalars = [(k, v) for k, v in doc.items() if v is not None and not isinstance(v, Mapping)]
    tables = [(k, v) for k, v in doc.items() if isinstance(v, Mapping)]
    if path and (scalars or not tables):
        lines.append("")
        lines.append("[" + ".".join(_key(p) for p in path) + "]")
    for k, v in scalars:
        lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in tables:
        _table(v, (*path, str(k)), lines)


def _key(k: str) -> str:
    k = str(k)
    return k if _BARE.match(k) else _string(k)


def _string(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"')
    out = out.replace("\n", "\\n").replace("\t", "\\t").replace("\r", "\\r")
    return f'"{out}"'


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, Mapping):  # inside an array: an inline table
        items = (f"{_key(k)} = {_value(x)}" for k, x in v.items() if x is not None)
        return "{" + ", ".join(items) + "}"
    if isinstance(v, Sequence):
        return "[" + ", ".join(_value(x) for x in v if x is not None) + "]"
    if hasattr(v, "item"):  # a NumPy scalar
        return _value(v.item())
    raise TypeError(f"TOML cannot hold a value of type {type(v).__name__}: {v!r}")
