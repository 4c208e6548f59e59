"""Dotted keys of nested config tables: ``a.b.c`` for ``raw["a"]["b"]["c"]``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError

__all__ = ["copy_tables", "flatten_dotted", "set_dotted"]


def set_dotted(raw: dict[str, Any], key: str, value: Any, *, where: str = "--set") -> None:
    """Set ``raw[a][b][c] = value`` for ``key = "a.b.c"``, creating tables on the way."""
    parts = key.strip().split(".")
    if not all(parts):
        raise ConfigError(
            f"{key!r}: empty key part", where=where, fix="write e.g. constraints.min_lift_mg"
        )
    node = raw
    for part in parts[:-1]:
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{key!r}: {part!r} is not a table", where=where)
        node = nxt
    node[parts[-1]] = value


def copy_tables(d: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of nested tables (the tables copied, the values shared)."""
    return {k: copy_tables(v) if isinstance(v, Mapping) else v for k, v in d.items()}


def flatten_dotted(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables -> dotted keys (TOML writes ``{a.b = 1}`` as nested tables).

    Parameters
    ----------
    d : mapping
        Nested tables.
    prefix : str
        Prefix of every key.
    """
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten_dotted(v, key + "."))
        else:
            out[key] = v
    return out
