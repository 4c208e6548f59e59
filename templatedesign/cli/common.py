"""Shared pieces of the subcommands: config options, JSON output, tables."""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..config.files import apply_overrides, build, load_config, set_dotted
from ..config.schema import PRESET_NAMES, validate
from ..design.result_warnings import warnings_from_dicts

__all__ = [
    "add_calibration_option",
    "add_config_options",
    "add_yes_option",
    "config_from_args",
    "print_json",
    "print_warnings",
    "with_recorded_warnings",
    "jsonable",
    "stderr_console",
    "check_output_folder",
    "check_output_file",
    "stdout_to_stderr",
    "positive_finite",
]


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
    add_calibration_option(p)
    p.add_argument(
        "--verbose",
        action="store_true",
        help="print the whole of long items that error messages shorten (a model's term)",
    )
    add_formulation_option(p)
    add_yes_option(p)


def add_yes_option(p) -> None:
    """``--yes``: run work above its size limit (scenarios, cases, resamples, simulation steps)."""
    p.add_argument(
        "--yes",
        action="store_true",
        help="run work whose size is above its limit (a [robust] product of over 256 scenarios, "
        "a sweep of over 100000 cases, over 100000 bootstrap resamples, over 262144 simulation "
        "steps per drive period); without it such work is refused (exit 2) with its size",
    )


def add_calibration_option(p) -> None:
    """``--calibration FILE``: the ``[model]`` values of a ``calibrate --out`` file."""
    p.add_argument(
        "--calibration",
        metavar="FILE.toml",
        help="design with the constants of a calibration file (templatedesign calibrate --out): "
        "its [model] values become model.* overrides; one the config or --set also gives "
        "another value is an error",
    )


def add_formulation_option(
    p,
    *,
    default: str | None = None,
    help: str = (  # noqa: A002
        "problem formulation: ours (default) or the authors' code's, point by point "
        "(paper is an alias of authors; docs/reproduce.md)"
    ),
    choices: tuple[str, ...] | None = None,
) -> None:
    """``--formulation ours|authors`` (``paper`` an alias; DESIGN §8)."""
    from ..design.formulation import FORMULATION_CHOICES

    p.add_argument(
        "--formulation", choices=list(choices or FORMULATION_CHOICES), default=default, help=help
    )


def config_from_args(args, extra: dict[str, Any] | None = None):
    """Load, override and validate the config of a command; returns :class:`Built`."""
    raw = load_config(args.config)
    if args.preset:
        raw["preset"] = args.preset
    if getattr(args, "formulation", None):
        raw["formulation"] = args.formulation
    for key, value in (extra or {}).items():
        set_dotted(raw, key, value)
    source = args.config or "command line"
    if getattr(args, "calibration", None):
        from ..config.calibration_file import apply_calibration

        raw = apply_calibration(raw, args.calibration, sets=args.sets, source=source)
    raw = apply_overrides(raw, args.sets)
    cfg = validate(raw, source=source)
    # a user's model may print when imported or built: never onto the JSON document's stdout
    with stdout_to_stderr(bool(getattr(args, "json", False))):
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


#: Warnings shown during this command (``{"code", "message"}``), carried by its JSON document.
WARNINGS: list[dict[str, str]] = []


def record_warning(code: str, message: str) -> None:
    """Keep a warning shown on stderr for the ``warnings`` list of the JSON document.

    Parameters
    ----------
    code : str
        Short kind of the warning (its class name, or the code it carries).
    message : str
        The text shown on stderr.
    """
    entry = {"code": code, "message": message}
    if entry not in WARNINGS:
        WARNINGS.append(entry)


def print_warnings(command: str, warnings, *, banner: bool = False) -> None:
    """Print a result's warnings on stderr, as a model's warnings are printed (code last).

    Parameters
    ----------
    command : str
        The subcommand (``optimize``).
    warnings : sequence
        :class:`~templatedesign.design.result_warnings.ResultWarning` values (``code``,
        ``message``); they are in the result's JSON document already.
    banner : bool
        Frame them with lines of ``!`` (the human output, where they follow the tables).
    """
    if not warnings:
        return
    sys.stdout.flush()
    if banner:
        print("!" * 72, file=sys.stderr)
    for w in warnings:
        print(f"templatedesign {command}: warning: {w.message} [{w.code}]", file=sys.stderr)
    if banner:
        print("!" * 72, file=sys.stderr)
    sys.stderr.flush()


def with_recorded_warnings(doc: dict[str, Any]) -> dict[str, Any]:
    """``doc`` with the warnings shown so far added to its ``warnings`` list (each once).

    Parameters
    ----------
    doc : dict
        A JSON document (its own ``warnings``, e.g. a result's, come first).
    """
    merged: list[dict[str, str]] = []
    for entry in [*doc.get("warnings", []), *WARNINGS]:
        if entry not in merged:
            merged.append(entry)
    return {**doc, "warnings": merged}


def print_json(doc: dict[str, Any]) -> None:
    """One JSON document on stdout, with the ``warnings`` shown while it was made (each once)."""
    if isinstance(doc, dict):
        doc = with_recorded_warnings(doc)
    json.dump(jsonable(doc), sys.stdout, indent=2)
    sys.stdout.write("\n")
    sys.stdout.flush()


def with_record(result, record: dict[str, Any]):
    """``result`` (a design or multi-point result) with the document keys ``record`` and the
    warnings shown so far (:data:`WARNINGS`) joined to its own.

    Parameters
    ----------
    result : DesignResult or MultiPointResult
    record : dict
        The keys the command adds to the JSON document.
    """
    extra = tuple(w for w in warnings_from_dicts(WARNINGS) if w not in result.warnings)
    if hasattr(result, "notes"):  # a multi-point result: its warnings are its points'
        return replace(result, record=record, notes=(*result.notes, *extra))
    return replace(result, record=record, warnings=(*result.warnings, *extra))


def print_result_json(result) -> None:
    """A result's JSON document (``result.to_json()``) on stdout, with the warnings shown."""
    sys.stdout.write(with_record(result, result.record).to_json(indent=2) + "\n")
    sys.stdout.flush()


def stdout_console():
    """A rich console on stdout (a command's tables and summary)."""
    from rich.console import Console

    return Console()


def stderr_console():
    """A rich console on stderr."""
    from rich.console import Console

    return Console(stderr=True)


def _writable_folder(folder: Path, where: str, what: str, fix: str | None = None) -> None:
    """Create ``folder`` (and parents) and prove it writable with a probe file."""
    from ..errors import ConfigError

    fix = fix or f"give {where} a folder you can write"
    for parent in (folder, *folder.parents):
        if parent.exists():
            if not parent.is_dir():
                msg = "is a file" if parent == folder else f"is under a file ({parent})"
                raise ConfigError(f"{what} {folder} {msg}", where=where, fix=fix)
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-check-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(
            f"cannot write to {what} {folder} ({exc.strerror or exc})", where=where, fix=fix
        ) from None


def check_output_folder(path: str | Path, where: str = "--out") -> Path:
    """Refuse, before any work, an output folder that is a file, under a file or not writable.

    Parameters
    ----------
    path : str or Path
        The folder (created if missing).
    where : str
        The option that named it (for the message).

    Returns
    -------
    Path

    Raises
    ------
    ConfigError
        The folder cannot be used.
    """
    folder = Path(path)
    _writable_folder(folder, where, "output folder")
    return folder


def check_output_file(path: str | Path, where: str = "--out") -> Path:
    """Refuse, before any work, an output file that is a folder or whose folder is not writable.

    Parameters
    ----------
    path : str or Path
        The file (its folder is created if missing).
    where : str
        The option that named it (for the message).

    Returns
    -------
    Path

    Raises
    ------
    ConfigError
        The file cannot be written.
    """
    from ..errors import ConfigError

    file = Path(path)
    fix = f"give {where} a file name in a folder you can write, e.g. results{file.suffix}"
    if file.is_dir():
        raise ConfigError(f"output file {file} is a folder", where=where, fix=fix)
    _writable_folder(file.parent, where, f"the folder of {file.name},", fix)
    if file.exists() and not os.access(file, os.W_OK):
        raise ConfigError(f"cannot write {file}", where=where, fix="check its permissions")
    return file


@contextlib.contextmanager
def stdout_to_stderr(enabled: bool = True) -> Iterator[None]:
    """Send everything written to stdout (``sys.stdout`` and file descriptor 1, C libraries
    included) to stderr meanwhile.

    With ``--json`` the solver's own log (IPOPT prints with C ``printf``) must not reach stdout,
    which carries the one JSON document.
    """
    if not enabled:
        yield
        return
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no usable file descriptor 1 (e.g. captured by a test harness)
        yield
        return
    try:
        os.dup2(2, 1)
        with contextlib.redirect_stdout(sys.stderr):  # CasADi prints through sys.stdout too
            yield
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        _flush_c_stdout()
        os.dup2(saved, 1)
        os.close(saved)


def _flush_c_stdout() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except Exception:  # pragma: no cover - no C library to ask
        pass


def positive_finite(value: float | None, where: str, fix: str) -> float | None:
    """``value`` itself if ``None`` or a finite positive number, else a :class:`ConfigError`."""
    from ..errors import ConfigError

    if value is not None and not (math.isfinite(value) and value > 0):
        raise ConfigError(f"{where} {value:g}: need a finite positive number", where=where, fix=fix)
    return value
