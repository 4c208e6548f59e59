"""How often the reduced path needs its passive start, and how often it still falls back to IPOPT.

Usage::

    python benchmarks/reduced_starts.py [--json]

Cold solves of the SDAB and the BigBee presets at several knot counts, each from the reference
design and from 4 random designs in the bounds (``DesignProblem.solve(starts=5)``'s starts), on
``solver.backend = "reduced"``. Per preset and N: starts, those at which Newton found no periodic
passive motion at the start design (``passive_start``: the reduced path moved the design first),
those that still fell back to IPOPT (with the reduced solve's status), and the relative
objective gap of the best start to IPOPT's best.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections import Counter
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

KNOTS = (16, 24, 32, 40, 48, 60, 80, 120, 160)


def measure(preset: str, knots: int, starts: int = 5) -> dict:
    """Counts of one preset at ``knots`` over ``starts`` starts."""
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem, run_starts

    built = build(validate({"preset": preset, "template": {"knots": knots}}))
    red = DesignProblem(built.model, replace(built.structure, backend="reduced"))
    ipo = DesignProblem(built.model, replace(built.structure, backend="ipopt"))
    prep = red.prepare(built.spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        best_r, runs, _ = run_starts(red.backend, prep, starts=starts)
        best_i, _runs_i, _ = run_starts(ipo.backend, ipo.prepare(built.spec), starts=starts)
    moved = sum(bool(r.details.get("passive_start")) for r in runs)
    fell = Counter(r.fallback for r in runs if r.fallback)
    return {
        "preset": preset,
        "knots": knots,
        "starts": len(runs),
        "passive_start": moved,
        "reference_passive_start": bool(runs[0].details.get("passive_start")),
        "reference_fallback": runs[0].fallback,
        "fallback": sum(fell.values()),
        "fallback_statuses": dict(fell),
        "objective_rel": abs(best_r.objective / best_i.objective - 1),
        "success": [best_r.success, best_i.success],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--knots", default=",".join(map(str, KNOTS)))
    ap.add_argument("--tol", type=float, help="the reduced interior point's tolerance")
    a = ap.parse_args(argv)
    if a.tol:
        from templatedesign.solvers import reduced

        reduced.OPTIONS = replace(reduced.OPTIONS, tol=a.tol)
    rows = []
    for preset in ("sdab", "bigbee"):
        for n in map(int, a.knots.split(",")):
            rows.append(measure(preset, n))
            if not a.json:
                r = rows[-1]
                print(
                    f"{preset:7s} N={n:4d} reference: moved {r['reference_passive_start']!s:5s} "
                    f"fallback {r['reference_fallback'] or '-':28s} "
                    f"all starts {r['starts']}: passive_start {r['passive_start']}"
                    f"  fallback {r['fallback']} {r['fallback_statuses'] or ''}"
                    f"  obj_rel {r['objective_rel']:.1e}  ok {r['success']}",
                    flush=True,
                )
    if a.json:
        print(json.dumps(rows, indent=1))
    else:
        print(
            f"reference starts: {len(rows)}, {sum(r['reference_passive_start'] for r in rows)} "
            f"moved first, {sum(bool(r['reference_fallback']) for r in rows)} fell back; "
            f"all: {sum(r['starts'] for r in rows)} starts, "
            f"{sum(r['passive_start'] for r in rows)} moved first, "
            f"{sum(r['fallback'] for r in rows)} fell back"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
