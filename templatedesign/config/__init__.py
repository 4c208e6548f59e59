"""Configuration files (TOML): their schema, validation, ``--set`` overrides and building a
solvable problem from them (:func:`load`, :func:`build`)."""

from .files import (
    PRESET_NAMES,
    PRESETS,
    Built,
    Config,
    apply_overrides,
    build,
    check,
    flatten_dotted,
    load,
    load_config,
    set_dotted,
    validate,
)

__all__ = [
    "PRESETS",
    "PRESET_NAMES",
    "Built",
    "Config",
    "apply_overrides",
    "build",
    "check",
    "flatten_dotted",
    "load",
    "load_config",
    "set_dotted",
    "validate",
]
