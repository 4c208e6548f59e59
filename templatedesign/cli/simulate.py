"""``templatedesign simulate``: periodic steady state of a design under a sinusoidal drive."""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from ..cycle.metrics import nested_metrics
from ..errors import ConfigError
from ..verify.simulate import simulate
from .common import add_config_options, config_from_args, print_json, stdout_to_stderr

__all__ = ["register", "run"]


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``simulate`` subcommand."""
    p = subparsers.add_parser(
        "simulate",
        help="steady state of a design under a sinusoidal actuator force",
        description="Drive a design with u(t) = A sin(2 pi f t) and report its periodic steady "
        "state: amplitudes, mean lift, power, actuator displacement.",
    )
    add_config_options(p)
    p.add_argument("--frequency-hz", type=float, help="drive frequency [Hz] (preset's default)")
    p.add_argument("--amplitude", type=float, help="force amplitude [mN] (preset's default)")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="design parameter value (repeatable), e.g. --param tau2=3.6",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.set_defaults(func=run)
    return p


def _check_bounds(model, params: dict[str, float], given: set[str]) -> None:
    """Refuse a design value outside the bounds the model declares for it."""
    for par in model.parameters:
        v = params.get(par.name)
        if v is None or par.lower <= v <= par.upper:
            continue
        unit = f" {par.unit}" if par.unit else ""
        where = f"--param {par.name}" if par.name in given else f"initial.{par.name}"
        raise ConfigError(
            f"{par.name} = {v:g}{unit} is outside the model's bounds [{par.lower:g}, "
            f"{par.upper:g}]{unit}" + (f" ({par.description})" if par.description else ""),
            where=where,
            fix=f"give {par.name} a value in [{par.lower:g}, {par.upper:g}]{unit}",
        )


def run(args) -> int:
    """Run ``simulate``."""
    built = config_from_args(args)
    model = built.model
    params = model.initial_params()
    params.update(built.config.initial)
    params.update(built.spec.constants)
    for item in args.param:
        name, _, text = item.partition("=")
        name = name.strip()
        if name not in model.param_names:
            raise ConfigError(
                f"unknown design parameter {name!r}",
                where="--param",
                fix=f"use one of {list(model.param_names)}",
            )
        try:
            value = float(text)
        except ValueError:
            raise ConfigError(f"{text!r} is not a number", where=f"--param {name}") from None
        if not math.isfinite(value):
            raise ConfigError(f"{name} = {value} is not finite", where="--param")
        params[name] = value
    _check_bounds(model, params, {i.partition("=")[0].strip() for i in args.param})
    drive = model.template_defaults
    for label, v in (("--frequency-hz", args.frequency_hz), ("--amplitude", args.amplitude)):
        if v is not None and not (math.isfinite(v) and v > 0):  # 0 is not "the default"
            raise ConfigError(
                f"must be a positive number (got {v})",
                where=label,
                fix=f"give a positive {label}, or leave it out for the model's default",
            )
    f = args.frequency_hz
    if f is None:
        f = drive.get("drive_frequency_hz")
    a = args.amplitude
    if a is None:
        a = drive.get("force_amplitude_mN") or 1.0
    if f is None:
        raise ConfigError(
            f"model {model.name!r} has no default drive frequency",
            where="--frequency-hz",
            fix="give --frequency-hz F (and --amplitude A [mN])",
        )
    for label, v in (("--frequency-hz", f), ("--amplitude", a)):
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"must be a positive number (got {v})", where=label)
    try:
        with stdout_to_stderr(args.json):  # nothing but the JSON document on stdout
            ss, metrics = simulate(model, params, frequency_hz=f, amplitude=a)
    except np.linalg.LinAlgError as exc:
        raise ConfigError(
            f"the dynamics of {model.name!r} are singular for this design ({exc})",
            where="--param" if args.param else (args.config or "command line"),
            fix="give design values inside the model's bounds that a physical design can have",
        ) from None
    doc = {
        "model": model.name,
        "drive": {"frequency_hz": f, "amplitude_mN": a},
        "params": {k: params[k] for k in model.param_names},
        "converged": ss.converged,
        "periodicity_residual": ss.residual,
        "metrics": nested_metrics(metrics),
    }
    if args.json:
        print_json(doc)
    else:
        from rich.console import Console

        from .tables import quantity_table

        title = f"{model.name}: steady state under {a:g} mN at {f:g} Hz"
        console = Console(highlight=False)
        console.print(quantity_table(model, doc["params"], metrics, title=title))
        console.print(
            f"periodic steady state: {'converged' if ss.converged else 'NOT CONVERGED'} "
            f"(residual {ss.residual:.1e})",
            markup=False,
        )
    return 0 if ss.converged else 1
