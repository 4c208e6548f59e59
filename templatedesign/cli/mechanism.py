"""``templatedesign mechanism``: link lengths of the linkage realising a cubic transmission."""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path
from typing import Any

from ..errors import ConfigError, ModelError
from .common import check_output_folder, jsonable, print_json, stderr_console

__all__ = ["register", "run"]

HELP = "link lengths of the transmission linkage for a cubic tau(x) = tau1 x + tau2 x^3/3"


def register(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``mechanism`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers()``.

    Returns
    -------
    argparse.ArgumentParser
        The subcommand's parser (``func=run`` is set).
    """
    p = subparsers.add_parser(
        "mechanism",
        help=HELP,
        description=(
            "Synthesise the link lengths (l1 offset of the actuator line, l2 coupler, l3 crank) "
            "whose transmission ratio dtau/dx best matches tau1 + tau2 x^2 over the stroke, or "
            "analyse given links with --links. Prints the links, their Taylor and fitted "
            "coefficients and the largest relative EMA error over the stroke."
        ),
    )
    p.add_argument("--tau1", type=float, help="target linear coefficient [rad/mm]")
    p.add_argument("--tau2", type=float, help="target cubic coefficient [rad/mm^3]")
    p.add_argument("--qact-max", type=float, default=0.3, help="stroke half-width [mm] (0.3)")
    p.add_argument("--links", help="analyse these link lengths instead: L1,L2,L3 [mm]")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.add_argument("--out", type=Path, help="folder for the figure (mechanism.png) and JSON")
    p.set_defaults(func=run)
    return p


#: Link lengths [mm] the analysis accepts (the RoboBee's are about 0.5 mm; far outside, the
#: closure's squares overflow or the mechanism is not a flapping-wing transmission).
LINK_RANGE_MM = (1e-3, 1e3)


def _parse_links(text: str) -> tuple[float, float, float]:
    parts = [s.strip() for s in text.split(",")]
    try:
        values = tuple(float(s) for s in parts)
    except ValueError:
        raise ConfigError(
            f"cannot read {text!r} as three numbers",
            where="--links",
            fix="give the link lengths in mm as L1,L2,L3, e.g. --links 0.5,0.8,0.55",
        ) from None
    if len(values) != 3 or not all(v > 0 for v in values):
        raise ConfigError(
            f"expected three positive lengths, got {text!r}",
            where="--links",
            fix="give the link lengths in mm as L1,L2,L3, e.g. --links 0.5,0.8,0.55",
        )
    lo, hi = LINK_RANGE_MM
    if not all(math.isfinite(v) and lo <= v <= hi for v in values):
        raise ConfigError(
            f"link lengths {text!r} are not plausible for a flapping-wing transmission: need each "
            f"in [{lo:g}, {hi:g}] mm",
            where="--links",
            fix="give the link lengths in mm as L1,L2,L3, e.g. --links 0.5,0.8,0.55",
        )
    return values  # type: ignore[return-value]


def _human(d: dict[str, Any]) -> str:
    links, t, f, tgt = d["links_mm"], d["taylor"], d["fit"], d["target"]
    lines = [
        f"{d['method']}: {d['message']}",
        f"  links [mm]        l1 = {links['l1']:.4f}  l2 = {links['l2']:.4f}  "
        f"l3 = {links['l3']:.4f}",
        f"  target            tau1 = {tgt['tau1']:.4g} rad/mm  tau2 = {tgt['tau2']:.4g} rad/mm^3",
        f"  Taylor at x = 0   tau1 = {t['tau1']:.4f}  tau2 = {t['tau2']:.4f}  "
        f"c2 = {t['c2']:+.4f}  c4 = {t['c4']:+.4f}",
        f"  fit over stroke   tau1 = {f['tau1']:.4f}  tau2 = {f['tau2']:.4f}  c2 = {f['c2']:+.4f}",
        f"  max EMA error     {100 * d['max_rel_ema_error']:.2f} % over |x| <= "
        f"{d['qact_max_mm']:g} mm",
        f"  min transmission angle {d['min_transmission_angle_deg']:.1f} deg",
    ]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``templatedesign mechanism``.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed options (see :func:`register`).

    Returns
    -------
    int
        0 on success, 1 if no linkage met the EMA tolerance (the result is still printed).

    Raises
    ------
    ConfigError
        For missing or invalid options.
    ModelError
        For links that do not assemble over the stroke.
    """
    from ..models.robobee import mechanism

    if args.out is not None:
        check_output_folder(args.out, "--out")  # before the work, not after it
    if not (args.qact_max is not None and args.qact_max > 0):
        raise ConfigError(
            f"--qact-max must be positive, got {args.qact_max}", where="--qact-max",
            fix="give the actuator's displacement limit in mm, e.g. --qact-max 0.3",
        )  # fmt: skip
    if (args.tau1 is None) != (args.tau2 is None):
        raise ConfigError(
            "give both --tau1 and --tau2 (or neither, with --links)",
            where="--tau1/--tau2",
            fix="e.g. --tau1 1.8 --tau2 3.6",
        )
    if args.tau1 is not None and not args.tau1 > 0:
        raise ConfigError(
            f"--tau1 must be positive, got {args.tau1}", where="--tau1", fix="e.g. --tau1 1.8"
        )
    captured: list[warnings.WarningMessage] = []
    if args.links is not None:
        try:
            links = mechanism.Linkage(*_parse_links(args.links))
            result = mechanism.analyse_linkage(
                links, tau1=args.tau1, tau2=args.tau2, qact_max_mm=args.qact_max
            )
        except ValueError as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ModelError(
                str(exc), where="--links", fix="check the lengths (L1,L2,L3 in mm) and --qact-max"
            ) from None
    else:
        if args.tau1 is None:
            raise ConfigError(
                "nothing to do: give a target cubic or links to analyse",
                where="--tau1/--tau2",
                fix="e.g. --tau1 1.8 --tau2 3.6, or --links 0.5,0.8,0.55",
            )
        try:
            with warnings.catch_warnings(record=True) as captured:
                warnings.simplefilter("always")
                result = mechanism.synthesize_linkage(
                    args.tau1, args.tau2, qact_max_mm=args.qact_max
                )
        except ValueError as exc:
            raise ConfigError(
                str(exc), where="--tau1/--tau2/--qact-max", fix="choose a realisable target"
            ) from None
    if captured:
        console = stderr_console()
        for w in captured:
            console.print(f"warning: {w.message}", markup=False, highlight=False)
    doc = result.to_dict()
    if args.out is not None:
        doc["files"] = _write_outputs(result, doc, Path(args.out))
    if args.json:
        print_json(doc)
    else:
        print(_human(doc))
        for name in doc.get("files", []):
            print(f"  wrote {name}")
    return 0 if result.success else 1


def _write_outputs(result: Any, doc: dict[str, Any], out: Path) -> list[str]:
    from matplotlib.figure import Figure

    from ..models.robobee.plots import plot_mechanism

    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the folder: {exc}", where=str(out)) from None
    fig = Figure(figsize=(11, 4.5), layout="constrained")
    plot_mechanism(result, axes=fig.subplots(1, 2))
    png = out / "mechanism.png"
    fig.savefig(png, dpi=150)
    js = out / "mechanism.json"
    js.write_text(json.dumps(jsonable(doc), indent=2) + "\n")
    return [str(png), str(js)]
