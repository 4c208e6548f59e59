"""The reduced path of another checkout against this one's, in one process.

Usage::

    git archive <rev> | tar -x -C /tmp/old      # the other checkout's files
    python benchmarks/compare_checkouts.py /tmp/old [--json]

The other checkout's ``templatedesign`` is loaded as a second package (``oldtd``) beside this
one's, and both solve the same problems with the same compiled NLPs: the SDAB and BigBee
presets and the 128 quick Fig. 4C designs (``benchmarks/batched.py --quick``) on the unbatched
reduced path (:func:`~templatedesign.solvers.reduced.solve_reduced`, design by design, the two
alternated) and batched (:func:`~templatedesign.solvers.reduced_batch.solve_reduced_batch`,
B = 64, three rounds, the order alternated), so load from other processes affects both alike.
Keys: ``*_per_design_ms`` (old, new), ``*_ratio_old_over_new``, and the largest differences of
the optima between the two checkouts (objective relative, design vector absolute) and of this
checkout's batched against its unbatched results.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
import types
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for p in (ROOT, ROOT / "benchmarks"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))


def _diff(a, b) -> tuple[float, float]:
    df = max(abs(x.objective - y.objective) / max(abs(x.objective), 1e-12) for x, y in zip(a, b))
    dx = max(float(np.abs(x.x - y.x).max()) for x, y in zip(a, b))
    return df, dx


def compare(old_root: Path) -> dict:
    from batched import fig4c_preps

    from templatedesign.config.files import build
    from templatedesign.config.schema import validate

    pkg = types.ModuleType("oldtd")
    pkg.__path__ = [str(old_root / "templatedesign")]
    sys.modules["oldtd"] = pkg
    mods = {
        "old": tuple(
            importlib.import_module(f"oldtd.solvers.{m}") for m in ("reduced", "reduced_batch")
        ),
        "new": tuple(
            importlib.import_module(f"templatedesign.solvers.{m}")
            for m in ("reduced", "reduced_batch")
        ),
    }
    out: dict = {}
    for preset in ("sdab", "bigbee"):
        b = build(validate({"preset": preset}), cache={})
        p = b.problem({}).prepare(b.spec)
        r = {
            k: m[0].solve_reduced(p.nlp, p.x0, p.theta, p.lbx, p.ubx, p.lbg, p.ubg)
            for k, m in mods.items()
        }
        df, dx = _diff([r["old"]], [r["new"]])
        same = r["old"].status == r["new"].status and r["old"].iterations == r["new"].iterations
        out[f"{preset}_optimum"] = {
            "rel_objective": df,
            "max_dx": dx,
            "same_status_iterations": same,
        }
    preps = fig4c_preps(True)
    nlp = preps[0].nlp
    space = {k: m[0].ReducedSpace(nlp) for k, m in mods.items()}
    bspace = {k: m[1].ReducedSpaceBatch(nlp) for k, m in mods.items()}
    fallback = {k: m[0].ReducedBackend() for k, m in mods.items()}
    chunks = (preps[:64], preps[64:])

    def single(tag, p):
        t = time.perf_counter()
        r = mods[tag][0].solve_reduced(
            p.nlp, p.x0, p.theta, p.lbx, p.ubx, p.lbg, p.ubg, space=space[tag]
        )
        return r, time.perf_counter() - t

    def batch(tag, c):
        t = time.perf_counter()
        r = mods[tag][1].solve_reduced_batch(
            c, [p.x0 for p in c], space=bspace[tag], fallback=fallback[tag], batch_size=64
        )
        return r, time.perf_counter() - t

    for tag in mods:  # first calls, the maps of the batch sizes
        single(tag, preps[0])
        for c in chunks:
            batch(tag, c)
    t_single = {"old": 0.0, "new": 0.0}
    runs: dict = {"old": [], "new": []}
    for rep in range(2):
        for i, p in enumerate(preps):
            for tag in ("old", "new") if (i + rep) % 2 == 0 else ("new", "old"):
                r, dt = single(tag, p)
                t_single[tag] += dt
                if rep == 0:
                    runs[tag].append(r)
    t_batch: dict = {"old": [], "new": []}
    bruns: dict = {"old": [], "new": []}
    for rep in range(3):
        for tag in ("old", "new") if rep % 2 == 0 else ("new", "old"):
            total = 0.0
            for c in chunks:
                r, dt = batch(tag, c)
                total += dt
                if rep == 0:
                    bruns[tag].extend(r)
            t_batch[tag].append(total)
    n = len(preps)
    unb = {k: v / (2 * n) * 1e3 for k, v in t_single.items()}
    bat = {k: float(np.median(v)) / n * 1e3 for k, v in t_batch.items()}
    out.update(
        {
            "designs": n,
            "unbatched_per_design_ms": unb,
            "unbatched_ratio_old_over_new": unb["old"] / unb["new"],
            "batched64_per_design_ms": bat,
            "batched64_ratio_old_over_new": bat["old"] / bat["new"],
            "fig4c_unbatched_old_vs_new": dict(
                zip(("rel_objective", "max_dx"), _diff(runs["old"], runs["new"]))
            ),
            "fig4c_batched_old_vs_new": dict(
                zip(("rel_objective", "max_dx"), _diff(bruns["old"], bruns["new"]))
            ),
            "fig4c_new_batched_vs_unbatched": dict(
                zip(("rel_objective", "max_dx"), _diff(runs["new"], bruns["new"]))
            ),
            "status_or_iterations_differ": int(
                sum(
                    a.status != b.status or a.iterations != b.iterations
                    for a, b in zip(runs["old"], runs["new"])
                )
            ),
        }
    )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="root of the other checkout (holding templatedesign/)")
    ap.add_argument("--json", action="store_true", help="one JSON document on stdout")
    args = ap.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = compare(args.old.resolve())
    print(json.dumps(out, indent=None if args.json else 2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
