"""Calibration files: the ``model.*`` values a calibration found, for ``--calibration FILE``.

Written by ``templatedesign calibrate --out FILE``; read by ``optimize``, ``sweep`` and
``reproduce --calibration FILE``. Layout::

    # templatedesign calibration
    [calibration]
    preset = "sdab"
    data = ["sdab1.csv"]
    fit = ["k_phi", "force_per_volt"]
    residual_rms_deg = { before = 9.1, after = 1.8 }

    [model]                 # what --calibration applies, as model.NAME overrides
    k_phi = 52.1
    force_amplitude = 86.0  # the force per volt x 180 V

    [estimates.k_phi]       # the fit's record (not applied)
    value = 52.1
    unit = "mN mm/rad"
    ci95 = [48.0, 56.6]
    identifiable = true

**Precedence.** The calibration's ``[model]`` values are overrides like ``--set model.NAME=...``;
a key that the config file's ``[model]`` table or a ``--set model.NAME=...`` also gives with a
different value is refused (exit 2) rather than silently resolved: remove one of the two.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .toml_out import dumps as toml_dumps

__all__ = ["calibration_toml", "load_calibration", "calibration_sets", "apply_calibration"]


def calibration_toml(result: Any) -> str:
    """The TOML text of a calibration result (:class:`~templatedesign.reproduce.calibration.
    CalibrationResult`)."""
    f = result.fit
    doc: dict[str, Any] = {
        "calibration": {
            "preset": result.preset,
            "data": [str(d) for d in result.data],
            "fit": list(f.names),
            "residual_rms_deg": {
                "before": _num(result.rms_before_deg),
                "after": _num(_rms(f.residuals)),
            },
            "model_overrides": {k: v for k, v in result.model_overrides.items()},
        },
        "model": {k: float(v) for k, v in result.model_values().items()},
        "estimates": {
            n: {
                "value": float(f.values[n]),
                "unit": result.units.get(n, ""),
                "ci95": [_num(x) for x in f.ci95[n]],
                "identifiable": bool(f.identifiable[n]),
            }
            for n in f.names
        },
    }
    return "# templatedesign calibration (templatedesign calibrate --out)\n" + toml_dumps(doc)


def _rms(r) -> float:
    r = list(r)
    return math.sqrt(sum(x * x for x in r) / len(r)) if r else math.nan


def _num(x: float) -> float:
    return float(x)


def load_calibration(path: str | Path) -> dict[str, float]:
    """The ``[model]`` values of a calibration file, name -> value.

    Raises
    ------
    ConfigError
        A missing or malformed file, or one without a ``[model]`` table of numbers.
    """
    p = Path(path)
    where = f"--calibration {p}"
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("calibration file not found", where=where, fix="check the path") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read the file ({exc})", where=where) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(
            f"malformed TOML: {exc}", where=where, fix="give a file written by calibrate --out"
        ) from None
    model = raw.get("model")
    if not isinstance(model, dict) or not model:
        raise ConfigError(
            "no [model] table: not a calibration file",
            where=where,
            fix="give a file written by templatedesign calibrate --out",
        )
    out = {}
    for k, v in model.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ConfigError(f"model.{k} = {v!r} is not a number", where=f"{where}: model.{k}")
        out[str(k)] = float(v)
    return out


def calibration_sets(path: str | Path, sets: Sequence[str] = ()) -> list[str]:
    """``model.NAME=value`` overrides of a calibration file, checked against ``--set`` entries.

    Raises
    ------
    ConfigError
        A ``--set model.NAME=...`` that gives a calibrated constant another value.
    """
    from .files import apply_overrides

    values = load_calibration(path)
    given = apply_overrides({}, list(sets)).get("model", {})
    _conflicts(values, given, path, "--set")
    return [f"model.{k}={v!r}" for k, v in values.items()]


def apply_calibration(
    raw: Mapping[str, Any], path: str | Path, *, sets: Sequence[str] = (), source: str = "config"
) -> dict[str, Any]:
    """A raw config with a calibration file's ``[model]`` values added.

    Parameters
    ----------
    raw : mapping
        The raw config (before ``--set``).
    path : str or Path
        Calibration file.
    sets : sequence of str
        The command's ``--set`` entries (checked for conflicts).
    source : str
        Name of the config in messages.

    Raises
    ------
    ConfigError
        A constant the config's ``[model]`` table or ``--set`` gives another value.
    """
    from .files import apply_overrides, copy_tables

    values = load_calibration(path)
    out = copy_tables(raw)
    model = out.setdefault("model", {})
    if not isinstance(model, dict):
        raise ConfigError("[model] is not a table", where=f"{source}: model")
    _conflicts(values, model, path, source)
    _conflicts(values, apply_overrides({}, list(sets)).get("model", {}), path, "--set")
    model.update(values)
    return out


def _conflicts(values: Mapping[str, float], given: Mapping[str, Any], path, where: str) -> None:
    for k, v in given.items():
        if k in values and not (isinstance(v, (int, float)) and math.isclose(float(v), values[k])):
            raise ConfigError(
                f"model.{k} is set both by the calibration file {path} ({values[k]:g}) and by "
                f"{where} ({v!r})",
                where=f"{where}: model.{k}",
                fix=f"remove model.{k} from one of them (the calibration file or {where})",
            )
