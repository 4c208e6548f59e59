"""``templatedesign kinematics``: stroke, hinge, predicted lift and power from tracked markers."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from ..errors import ConfigError, DataFormatError
from .common import check_output_folder, jsonable, print_json

__all__ = ["register", "run"]

HELP = "stroke and hinge angle, predicted lift and power from tracked wing markers"


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``kinematics`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers()``.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser (``func=run`` is set).
    """
    from ..models.robobee.kinematics.presets import WING_PRESETS

    p = subparsers.add_parser(
        "kinematics",
        help=HELP,
        description=(
            "Read a tracked-marker CSV covering one flapping period (two spar points, then "
            "membrane points), compute the stroke and hinge angle over the cycle (Fourier "
            "smoothed), and the quasi-steady lift and eq. (28) power they imply for the preset's "
            "wing and transmission."
        ),
    )
    p.add_argument("file", type=Path, help="tracked-marker CSV (t,x,y,... layouts)")
    p.add_argument(
        "--frequency-hz", type=float, required=True, help="drive frequency [Hz]; the file is 1/f"
    )
    p.add_argument(
        "--spar-distances-mm",
        help="perpendicular distances of the membrane points from the spar, DC,DD [mm] "
        "(default: the preset's, 5.345,4.047 for the SDAB wing)",
    )
    p.add_argument(
        "--preset",
        default="sdab",
        choices=sorted(WING_PRESETS),
        help="wing geometry, transmission and actuator force (default sdab)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.add_argument(
        "--out", type=Path, help="folder for kinematics.png, kinematics_knots.csv, kinematics.json"
    )
    p.set_defaults(func=run)
    return p


def _distances(text: str | None, preset: Any) -> tuple[float, ...]:
    fix = "give the distances in mm as DC,DD, e.g. --spar-distances-mm 5.345,4.047"
    if text is None:
        if preset.spar_distances_mm is None:
            raise ConfigError(
                f"preset {preset.name!r} has no membrane-point distances",
                where="--spar-distances-mm",
                fix=fix,
            )
        return tuple(preset.spar_distances_mm)
    try:
        values = tuple(float(s) for s in text.split(","))
    except ValueError:
        raise ConfigError(
            f"cannot read {text!r} as numbers", where="--spar-distances-mm", fix=fix
        ) from None
    from ..models.robobee.kinematics.presets import SPAR_DISTANCE_RANGE_MM

    lo, hi = SPAR_DISTANCE_RANGE_MM
    if not values or not all(lo <= v <= hi for v in values):
        raise ConfigError(
            f"distances {text!r} are not plausible for a membrane point's distance from the "
            f"spar: need each in [{lo:g}, {hi:g}] mm (outside, the hinge angle read is clipped "
            "or near zero)",
            where="--spar-distances-mm",
            fix=fix,
        )
    return values


def analyse(
    path: Path, *, frequency_hz: float, preset_name: str, spar_distances_mm: str | None = None
) -> tuple[Any, Any, dict[str, Any]]:
    """Kinematics, lift/power estimate and the JSON document for one file.

    Parameters
    ----------
    path : Path
        Tracked-marker CSV.
    frequency_hz : float
        Drive frequency [Hz].
    preset_name : str
        Key of :data:`templatedesign.models.robobee.kinematics.WING_PRESETS`.
    spar_distances_mm : str, optional
        ``"DC,DD"`` [mm]; default the preset's.

    Returns
    -------
    tuple
        ``(WingKinematics, LiftPowerEstimate, dict)``.
    """
    from ..models.robobee import kinematics as kin

    if not (math.isfinite(frequency_hz) and frequency_hz > 0):
        raise ConfigError(
            f"--frequency-hz must be a finite positive number, got {frequency_hz}",
            where="--frequency-hz",
            fix="give the drive frequency of the recording, e.g. --frequency-hz 155",
        )
    preset = kin.WING_PRESETS[preset_name]
    distances = _distances(spar_distances_mm, preset)
    try:
        k = kin.load_wing_kinematics(path, frequency_hz=frequency_hz, spar_distances_mm=distances)
    except ValueError as exc:
        if isinstance(exc, DataFormatError):
            raise
        raise DataFormatError(str(exc), where=str(path), fix="check the file's points") from None
    knots = k.resample(400)
    est = kin.predict_lift_power(
        knots.q[:, 0], knots.dq_dt[:, 0], knots.q[:, 1], frequency_hz=frequency_hz,
        wing_area_mm2=preset.wing_area_mm2, wing_length_mm=preset.wing_length_mm,
        tau1=preset.tau1, tau2=preset.tau2,
        actuator_force_amplitude_mN=preset.actuator_force_amplitude_mN,
    )  # fmt: skip
    names = k.point_names
    doc = {
        "file": str(path),
        "frequency_hz": frequency_hz,
        "preset": preset.name,
        "stroke_pp_deg": k.stroke_pp_deg,
        "hinge_pp_deg": k.hinge_pp_deg,
        "predicted_lift_mg": est.predicted_lift_mg,
        "predicted_power_mW": est.predicted_power_mW,
        "peak_power_sinusoid_mW": est.peak_power_sinusoid_mW,
        "actuator_amplitude_mm": est.actuator_amplitude_mm,
        "period_ms": k.period_ms,
        "n_frames": int(len(k.t_ms)),
        "n_harmonics": k.n_harmonics,
        "fit_rms_deg": {"phi": k.fit_rms_deg[0], "psi": k.fit_rms_deg[1]},
        "centre_mm": [float(v) for v in k.centre_mm],
        "centre_rms_mm": k.centre_rms_mm,
        "spar_points": [names[i] for i in k.spar_points],
        "membrane_points": {names[i]: d for i, d in zip(k.membrane_points, k.spar_distances_mm)},
        "clipped_frames": k.n_clipped,
        "report": list(k.report),
        "assumptions": list(est.assumptions) + [preset.source],
    }
    return k, est, doc


def run(args: argparse.Namespace) -> int:
    """Run ``templatedesign kinematics``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (see :func:`register`).

    Returns
    -------
    int
        0.

    Raises
    ------
    ConfigError
        For invalid options.
    DataFormatError
        For a missing or malformed file, or markers that cannot be read as a wing.
    """
    if args.out is not None:
        check_output_folder(args.out, "--out")  # before the work, not after it
    k, _, doc = analyse(
        args.file, frequency_hz=args.frequency_hz, preset_name=args.preset,
        spar_distances_mm=args.spar_distances_mm,
    )  # fmt: skip
    if args.out is not None:
        doc["files"] = _write_outputs(k, doc, Path(args.out))
    if args.json:
        print_json(doc)
        return 0
    power = doc["predicted_power_mW"]
    print(f"{doc['file']} at {doc['frequency_hz']:g} Hz ({doc['preset']}):")
    print(f"  stroke_pp_deg       {doc['stroke_pp_deg']:.1f}")
    print(f"  hinge_pp_deg        {doc['hinge_pp_deg']:.1f}")
    print(f"  predicted_lift_mg   {doc['predicted_lift_mg']:.1f}")
    print(f"  predicted_power_mW  {'n/a' if power is None else format(power, '.2f')}")
    print(f"  actuator amplitude  {doc['actuator_amplitude_mm']:.3f} mm")
    print(f"  spar {', '.join(doc['spar_points'])}; membrane {doc['membrane_points']}")
    for line in doc["report"]:
        print(f"  note: {line}")
    for name in doc.get("files", []):
        print(f"  wrote {name}")
    return 0


def _write_outputs(k: Any, doc: dict[str, Any], out: Path) -> list[str]:
    import numpy as np
    from matplotlib.figure import Figure

    from ..models.robobee.plots import plot_wing_kinematics

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the folder: {exc}", where=str(out)) from None
    fig = Figure(figsize=(7, 4), layout="constrained")
    plot_wing_kinematics(k, ax=fig.subplots())
    png = out / "kinematics.png"
    fig.savefig(png, dpi=150)
    knots = k.resample(80)
    table = np.column_stack([knots.t_ms, knots.q, knots.dq_dt])
    csv = out / "kinematics_knots.csv"
    np.savetxt(csv, table, delimiter=",", header="t_ms,phi_rad,psi_rad,dphi_rad_per_ms,"
               "dpsi_rad_per_ms", comments="", fmt="%.8g")  # fmt: skip
    js = out / "kinematics.json"
    js.write_text(json.dumps(jsonable(doc), indent=2) + "\n")
    return [str(png), str(csv), str(js)]
