"""``templatedesign transmission FILE... [--json]``: tau1, tau2 of the cubic from poke recordings.

Fits ``angle = offset_file + tau1 x + tau2 x^3 / 3`` to quasi-static poke recordings (actuator tip
and two spar points, :func:`templatedesign.models.robobee.data.load_poke`) pooled with one offset per file, and
gives 95 % intervals from a bootstrap over the files (whole recordings resampled; with a single
file, blocks of consecutive frames), so that they reflect how much the recordings disagree.
Each file is also fitted on its own. A recording that is not a slow poke (the actuator reverses
more than twice: a dynamic, cycling recording) is flagged ``quasi_static: false`` and left out;
if no file is a slow poke the command fails with exit code 2.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .common import add_yes_option, print_json, record_warning, stderr_console

__all__ = ["register", "run"]


def register(sub) -> None:
    """Add the ``transmission`` subcommand."""
    p = sub.add_parser(
        "transmission",
        help="fit the cubic transmission tau1, tau2 to quasi-static poke recordings",
        description=(
            "Fit tau(x) = tau1 x + tau2 x^3 / 3 to poke recordings (tracker CSV: actuator tip, two "
            "spar points). 95 % intervals from a bootstrap over the files; per-file fits; "
            "recordings that are not slow pokes are flagged and left out."
        ),
    )
    p.add_argument("files", nargs="*", metavar="FILE", help="poke recordings (CSV)")
    p.add_argument(
        "--example",
        action="store_true",
        help="fit the three poke recordings shipped with the package (their paths: "
        "templatedesign.models.robobee.data.SAMPLE_POKES)",
    )
    p.add_argument(
        "--x-limit",
        type=float,
        default=0.2,
        metavar="MM",
        help="keep frames with |actuator displacement| below this [mm] (default 0.2)",
    )
    p.add_argument(
        "--boot",
        type=_count,
        default=2000,
        help="bootstrap resamples (default 2000; 1e4 is read as 10000; above 100000 needs --yes)",
    )
    p.add_argument("--seed", type=int, default=0, help="bootstrap random seed (default 0)")
    add_yes_option(p)
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.set_defaults(func=run)


def _count(text: str) -> int:
    """A whole number, also written ``1e4``."""
    import argparse

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value == value and abs(value) < 1e18 and value == int(value)):
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")
    return int(value)


def run(args) -> int:
    """Run the subcommand; returns the exit code."""
    from ..errors import ConfigError, DataFormatError
    from ..models.robobee.data import SAMPLE_POKES, load_poke
    from ..models.robobee.transmission_data import check_boot_count, fit_transmission

    if args.example:
        args.files = [*args.files, *map(str, SAMPLE_POKES)]
    if not args.files:
        raise ConfigError(
            "no poke recordings given",
            where="FILE",
            fix="name one or more CSV files, or --example for the shipped ones",
        )

    if not args.x_limit > 0:
        raise ConfigError(f"--x-limit {args.x_limit}: need a positive value", where="--x-limit")
    if args.boot < 10:
        raise ConfigError(f"--boot {args.boot}: need at least 10", where="--boot")
    check_boot_count(args.boot)
    for f in args.files:
        if not Path(f).is_file():
            raise DataFormatError(
                f"{f}: file not found",
                where=f,
                fix="check the path; --example fits the recordings shipped with the package",
            )
    _check_seed_and_duplicates(args.seed, args.files)
    tracks = [load_poke(f) for f in args.files]
    try:
        fit = fit_transmission(tracks, x_limit_mm=args.x_limit, n_boot=args.boot, seed=args.seed)
    except ValueError as exc:
        raise DataFormatError(
            str(exc),
            where=", ".join(Path(f).name for f in args.files),
            fix="give slow (quasi-static) poke recordings of the actuator tip and two spar points",
        ) from None
    for f in fit.per_file:
        if not f["quasi_static"]:
            msg = f"{f['path']} left out of the fit: {f['reason']}"
            print(f"templatedesign transmission: warning: {msg} [recording_left_out]",
                  file=sys.stderr, flush=True)  # fmt: skip
            record_warning("recording_left_out", msg)
    m = fit.measurement
    doc = {
        "tau1": fit.tau1,
        "tau2": fit.tau2,
        "tau1_ci": list(fit.tau1_ci),
        "tau2_ci": list(fit.tau2_ci),
        "ci_level": 0.95,
        "bootstrap": fit.bootstrap,
        "n_boot": fit.n_boot,
        "tau1_se_frames": fit.tau1_se_frames,
        "tau2_se_frames": fit.tau2_se_frames,
        "units": {"tau1": "rad/mm", "tau2": "rad/mm^3"},
        "n_points": m.n_points,
        "x_limit_mm": m.x_limit_mm,
        "residual_rms_rad": m.residual_rms_rad,
        "sign": m.sign,
        "files": fit.per_file,
        "excluded": list(fit.excluded),
        "report": list(m.report),
    }
    if args.json:
        print_json(doc)
    else:
        _print(doc)
    sys.stdout.flush()
    return 0


def _check_seed_and_duplicates(seed: int, files: list[str]) -> None:
    """Refuse a negative seed, and a recording given twice (by path or by content): the bootstrap
    over files would take the copies for independent recordings and report an interval as narrow
    as they agree, zero for copies of one file."""
    import hashlib

    from ..errors import ConfigError

    if seed < 0:
        raise ConfigError(
            f"--seed {seed}: the bootstrap's random seed must be 0 or more",
            where="--seed",
            fix="give --seed 0 (the default) or another non-negative integer",
        )
    seen: dict[str, str] = {}
    for f in files:
        digest = hashlib.sha256(Path(f).read_bytes()).hexdigest()
        if digest in seen:
            same = "given twice" if Path(f).resolve() == Path(seen[digest]).resolve() else (
                f"a copy of {seen[digest]}"
            )  # fmt: skip
            raise ConfigError(
                f"this recording is {same}: a recording given twice would count as two independent pokes "
                "(the 95 % interval would be as narrow as a file agrees with itself)",
                where=f,
                fix="give each recording once",
            )
        seen[digest] = f


def _print(doc: dict) -> None:
    con = stderr_console()
    print(
        f"tau1 = {doc['tau1']:.3f} rad/mm   95 % [{doc['tau1_ci'][0]:.3f}, {doc['tau1_ci'][1]:.3f}]\n"
        f"tau2 = {doc['tau2']:.2f} rad/mm^3 95 % [{doc['tau2_ci'][0]:.2f}, {doc['tau2_ci'][1]:.2f}]"
        f"  ({doc['bootstrap']} bootstrap, {doc['n_boot']} resamples; {doc['n_points']} frames)"
    )
    for f in doc["files"]:
        name = Path(f["path"]).name
        fitted = (
            f"tau1 {f['tau1']:.3f}, tau2 {f['tau2']:.2f}" if "tau1" in f else f.get("fit_error", "")
        )
        flag = "" if f["quasi_static"] else f"  NOT QUASI-STATIC: {f['reason']}"
        print(f"  {name}: {fitted} (reversals: {f['reversals']}){flag}")
    for r in doc["report"]:
        con.print(f"  {r}", style="dim", markup=False)
