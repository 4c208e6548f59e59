"""Shared pieces of the subcommands: config options, JSON output, tables."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..config import PRESET_NAMES, apply_overrides, build, load_config, set_dotted, validate

__all__ = ["add_config_options", "config_from_args", "print_json", "jsonable", "stderr_console"]


def add_config_options(p) -> None:
    """--preset, --config, --set."""
    p.add_argument("--preset", choices=list(PRESET_NAMES), help="model preset")
    p.add_argument("--config", metavar="FILE.toml", help="TOML configuration file")
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config entry, e.g. --set constraints.min_lift_mg=200 (repeatable)",
    )


def config_from_args(args, extra: dict[str, Any] | None = None):
    """Load, override and validate the config of a command; returns :class:`Built`."""
    raw = load_config(args.config)
    if args.preset:
        raw["preset"] = args.preset
    for key, value in (extra or {}).items():
        set_dotted(raw, key, value)
    raw = apply_overrides(raw, args.sets)
    source = args.config or "command line"
    cfg = validate(raw, source=source)
    return build(cfg, source=source)


def jsonable(obj: Any) -> Any:
    """Convert NumPy scalars/arrays and non-finite floats into JSON-ready values."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def print_json(doc: dict[str, Any]) -> None:
    """One JSON document on stdout."""
    json.dump(jsonable(doc), sys.stdout, indent=2)
    sys.stdout.write("\n")
    sys.stdout.flush()


def stderr_console():
    """A rich console on stderr."""
    from rich.console import Console

    return Console(stderr=True)
