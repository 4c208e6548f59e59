"""``templatedesign calibrate DATA... [--preset NAME | --config FILE] [--fit NAME,...] [--out FILE]
[--json]``: fit model constants to measured stroke-vs-frequency tables and tracked kinematics.

See :mod:`templatedesign.reproduce.calibration` for the method. ``--json`` prints the DESIGN §8
document (``estimates``, ``identifiable``, ``correlation``, ``residuals``, ``resonance_hz``,
``peak_normalised_stroke_deg_per_V``); ``--out`` writes the calibration file that ``optimize``,
``sweep`` and ``reproduce --calibration FILE`` read.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .common import check_output_file, print_json, stdout_to_stderr

__all__ = ["register", "run"]

_EXAMPLES = """\
examples:
  templatedesign calibrate "normstroke/Param opt manuf 2 - sdab1.csv"
  templatedesign calibrate "normstroke/Param opt manuf 2 - sdab1.csv" --fit k_phi,force_per_volt
  templatedesign calibrate normstroke/mod4_b_h2.csv --fit k_phi,force_per_volt,k_psi_per_width \\
      --out mod4.toml --json
  templatedesign calibrate normstroke/sdab1.csv kinematics/mod1_static_155hz_180v.csv \\
      --config my.toml --fit k_phi,rho_air
  templatedesign optimize --preset sdab --calibration mod4.toml

Fittable names: the model's constants (k_phi, k_psi_per_width, b_psi_per_width, r_cp, r1, r2,
r_m, rho_air -- the aerodynamic force scale --, m_act, k_act) and force_per_volt [mN/V].
"""


def register(sub) -> None:
    """Add the ``calibrate`` subcommand."""
    p = sub.add_parser(
        "calibrate",
        help="fit model constants to measured stroke-vs-frequency tables and kinematics",
        description=(
            "Fit named model constants by least squares on the periodic steady state, with the "
            "exact derivatives of the orbit (through the periodic solve). Reports estimates with "
            "95 % intervals, identifiability, correlations, residuals per file, and the "
            "resonance and peak normalised stroke measured / model before / model after."
        ),
        epilog=_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "data", nargs="+", metavar="DATA", help="stroke-vs-frequency tables, tracked kinematics"
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument("--preset", help="flapping-wing preset (default: that of the data)")
    src.add_argument(
        "--config",
        metavar="FILE.toml",
        help="config whose preset and [model] table build the model",
    )
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="model.KEY=VALUE",
        help="override a model entry, e.g. --set model.r_cp=0.3 (repeatable)",
    )
    p.add_argument(
        "--fit",
        default="k_phi,force_per_volt,k_psi_per_width",
        metavar="NAME,...",
        help="constants to fit (default k_phi,force_per_volt,k_psi_per_width)",
    )
    p.add_argument(
        "--calibration",
        metavar="FILE.toml",
        help="start from the constants of a calibration file (with --max-iterations 0: predict "
        "the data with them, e.g. for cross-validation)",
    )
    p.add_argument(
        "--branch",
        choices=["nearest", "up"],
        default="nearest",
        help="compare each table point with, of the orbits of the sweeps up and down, the one "
        "nearer the measurement (default), or with the sweep up's",
    )
    p.add_argument(
        "--no-scan",
        action="store_true",
        help="iterate from the start as given (default: try each fitted constant's start at "
        "0.1, 0.3, 3, 10 times its value first and keep the best)",
    )
    p.add_argument(
        "--voltage",
        type=float,
        action="append",
        metavar="V",
        help="use only the table rows at this drive voltage [V] (repeatable; default: all)",
    )
    p.add_argument("--manifest", metavar="FILE.toml", help="data manifest (default: shipped)")
    p.add_argument("--out", metavar="FILE.toml", help="write the calibration file")
    p.add_argument(
        "--max-iterations",
        type=int,
        default=30,
        help="most iterations (default 30; 0: no fit, the residuals of the start)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.set_defaults(func=run)


def _model_entries(args) -> tuple[str | None, dict]:
    from ..config.files import apply_overrides, load_config
    from ..errors import ConfigError

    raw = load_config(args.config) if args.config else {}
    bad = [s for s in args.sets if not s.startswith("model.")]
    if bad:
        raise ConfigError(f"--set {bad[0]!r}: calibrate takes model.* entries only", where="--set")
    raw = apply_overrides(raw, args.sets)
    preset = args.preset or raw.get("preset")
    if preset is not None:
        from ..models.robobee.wing import PRESETS

        if preset not in PRESETS:
            raise ConfigError(
                f"unknown flapping-wing preset {preset!r}",
                where="--preset" if args.preset else f"{args.config}: preset",
                fix=f"use one of {sorted(PRESETS)}",
            )
    if args.calibration:
        from ..config.calibration_file import apply_calibration

        raw = apply_calibration(raw, args.calibration, source=args.config or "command line")
    model = raw.get("model", {})
    if not isinstance(model, dict):
        raise ConfigError("[model] is not a table", where=f"{args.config}: model")
    return preset, dict(model)


def run(args) -> int:
    """Run the subcommand; returns the exit code."""
    from ..errors import ConfigError
    from ..reproduce.calibration import calibrate

    fit = [s.strip() for s in args.fit.split(",") if s.strip()]
    if not fit:
        raise ConfigError("--fit names nothing", where="--fit", fix="e.g. --fit k_phi")
    if args.max_iterations < 0:
        raise ConfigError("--max-iterations must be 0 or more", where="--max-iterations")
    if args.out:
        check_output_file(args.out, "--out")
    preset, model = _model_entries(args)
    with stdout_to_stderr(args.json):
        res = calibrate(
            args.data, preset=preset, fit=fit, model_overrides=model, manifest=args.manifest,
            max_iterations=args.max_iterations, branch=args.branch,
            scan_starts=not args.no_scan, voltages=args.voltage,
        )  # fmt: skip
    if args.out:
        Path(args.out).write_text(res.to_toml(), encoding="utf-8")
    doc = res.to_json()
    if args.out:
        doc["calibration_file"] = str(args.out)
    if args.json:
        print_json(doc)
    else:
        _print(doc)
    return 0


def _fmt(x) -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.4g}"


def _ranges(freqs: list[float]) -> str:
    """``[129, 131, 133, 160]`` -> ``"129-133, 160 Hz"`` (runs of the grid)."""
    if not freqs:
        return ""
    steps = [b - a for a, b in zip(freqs, freqs[1:], strict=False)]
    step = min(steps) if steps else 0.0
    runs, start = [], freqs[0]
    for a, b in zip(freqs, [*freqs[1:], None], strict=True):
        if b is None or b - a > step * 1.01:
            runs.append(f"{start:g}" if start == a else f"{start:g}-{a:g}")
            start = b
    return ", ".join(runs) + " Hz"


def _print(doc: dict) -> None:
    print(f"calibration of {doc['preset']} ({doc['message']}, {doc['iterations']} iterations)")
    for n, e in doc["estimates"].items():
        lo, hi = e["ci95"]
        flag = (
            ""
            if doc["identifiable"][n]
            else f"  NOT IDENTIFIABLE: {doc['not_identifiable_because'][n]}"
        )
        print(f"  {n} = {_fmt(e['value'])} {e['unit']}  95 % [{_fmt(lo)}, {_fmt(hi)}]"
              f"  (start {_fmt(e['initial'])}){flag}")  # fmt: skip
    rr = doc["residual_rms_deg"]
    print(f"  residual RMS {_fmt(rr['before'])} -> {_fmt(rr['after'])} deg"
          f" (iterations from a start at {_fmt(rr['start'])} deg)")  # fmt: skip
    for k, r in doc["residuals"].items():
        print(f"    {k}: {_fmt(r['rms_before_deg'])} -> {_fmt(r['rms_after_deg'])} deg ({r['n']})")
    for t, d in doc["resonance_hz"]["by_table"].items():
        pk = doc["peak_normalised_stroke_deg_per_V"]["by_table"][t]
        print(
            f"  {t}: resonance {_fmt(d['measured'])} Hz measured, model {_fmt(d['model_before'])}"
            f" -> {_fmt(d['model_after'])} Hz; peak {_fmt(pk['measured'])} deg/V measured, model "
            f"{_fmt(pk['model_before'])} -> {_fmt(pk['model_after'])} deg/V (at the table's "
            "frequencies)"
        )
        lo, hi = d["fine_grid_hz"]
        print(
            f"    on {lo:g}-{hi:g} Hz: model {_fmt(d['model_before_fine_grid'])} -> "
            f"{_fmt(d['model_after_fine_grid'])} Hz, {_fmt(pk['model_before_fine_grid'])} -> "
            f"{_fmt(pk['model_after_fine_grid'])} deg/V"
        )
        h = doc["hysteresis_hz"].get(t, {})
        if h.get("after"):
            print(f"    after: the sweeps up and down differ (hysteresis) at {_ranges(h['after'])}")
    names = list(doc["estimates"])
    if len(names) > 1:
        print("  correlation:")
        for a in names:
            row = " ".join(f"{doc['correlation'][a][b]:+.3f}" for b in names)
            print(f"    {a:>18} {row}")
    if doc.get("calibration_file"):
        print(f"  calibration file: {doc['calibration_file']}")
