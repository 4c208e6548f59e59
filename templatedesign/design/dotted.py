"""Dotted keys of nested tables: ``"a.b.c"`` names ``raw["a"]["b"]["c"]``.

The one spelling of the config's dotted keys, used by the formulations' overrides (here, in the
design layer), ``--set`` and the config's points (:mod:`templatedesign.config`) and the sweeps'
grids and cases (:mod:`templatedesign.sweep`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError

__all__ = ["copy_tables", "flatten_dotted", "has_dotted", "set_dotted"]


def set_dotted(raw: dict[str, Any], key: str, value: Any, *, where: str = "--set") -> None:
    """Set ``raw[a][b][c] = value`` for ``key = "a.b.c"``, creating tables on the way.

    Parameters
    ----------
    raw : dict
        Nested tables, changed in place.
    key : str
        Dotted key.
    value
        The value set.
    where : str
        Where the key came from (for messages).

    Raises
    ------
    ConfigError
        An empty key part, or a part that names a value rather than a table.
    """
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


def has_dotted(raw: Mapping[str, Any], key: str) -> bool:
    """Whether the nested tables ``raw`` hold an entry at the dotted ``key``."""
    node: Any = raw
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False
        node = node[part]
    return True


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


def copy_tables(d: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of nested tables (the tables copied, the values shared)."""
    return {k: copy_tables(v) if isinstance(v, Mapping) else v for k, v in d.items()}
