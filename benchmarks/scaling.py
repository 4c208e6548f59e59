"""Solve time against template knots, for the IPOPT and the reduced-space paths.

Usage::

    python benchmarks/scaling.py [--knots 40,80,160,320,640] [--repeats 5] [--json] [--plot FILE]

For each knot count the SDAB problem (default config, ``template.knots = N``) is built for both
backends (compilation excluded: each is solved once first), then solved cold from the default
start ``--repeats`` times, alternating the two. Reported per N: median wall time of
``DesignProblem.solve(spec, verify=False, evaluate_initial=False)``, iterations, and the relative
objective difference; and the log-log slope of time against N over the whole range (1 is
linear growth). ``--plot`` writes the figure used in docs/performance.md.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from dataclasses import replace

import numpy as np


def measure(knots: int, repeats: int) -> dict:
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem

    built = build(validate({"preset": "sdab", "template": {"knots": knots}}))
    problems = {
        b: DesignProblem(built.model, replace(built.structure, backend=b))
        for b in ("ipopt", "reduced")
    }
    times: dict[str, list[float]] = {b: [] for b in problems}
    last = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for p in problems.values():  # first solves: lazy loading and compilation
            p.solve(built.spec, verify=False, evaluate_initial=False)
        for _ in range(repeats):
            for b, p in problems.items():
                t = time.perf_counter()
                last[b] = p.solve(built.spec, verify=False, evaluate_initial=False)
                times[b].append(time.perf_counter() - t)
    out: dict = {"knots": knots}
    for b in problems:
        out[f"{b}_s"] = statistics.median(times[b])
        out[f"{b}_iterations"] = int(last[b].solver["iterations"])
        out[f"{b}_success"] = bool(last[b].success)
        out[f"{b}_backend_used"] = last[b].solver["backend"]
    f_i, f_r = last["ipopt"].solver["objective"], last["reduced"].solver["objective"]
    out["objective_rel_diff"] = abs(f_r - f_i) / abs(f_i)
    out["speedup"] = out["ipopt_s"] / out["reduced_s"]
    return out


def slope(rows: list[dict], key: str) -> float:
    n = np.log([r["knots"] for r in rows])
    t = np.log([r[key] for r in rows])
    return float(np.polyfit(n, t, 1)[0])


def plot(rows: list[dict], path: str) -> None:
    """Solve time and time per iteration against knots, both paths (log-log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    n = np.array([r["knots"] for r in rows], float)
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.6), constrained_layout=True)
    for key, label, marker in (
        ("ipopt", "IPOPT, full NLP", "o"),
        ("reduced", "reduced space", "s"),
    ):
        t = np.array([1e3 * r[f"{key}_s"] for r in rows])
        it = np.array([r[f"{key}_iterations"] for r in rows], float)
        own = np.array([r[f"{key}_backend_used"] == key for r in rows])
        for ax, y in zip(axes, (t, t / it), strict=True):
            (line,) = ax.loglog(n[own], y[own], marker=marker, label=label)
            if (~own).any():  # solved by the fallback
                ax.loglog(
                    n[~own], y[~own], marker=marker, ls="none", mfc="none", c=line.get_color()
                )
    for ax, y0, what in (
        (axes[0], rows[0]["ipopt_s"] * 1e3, "cold SDAB solve [ms]"),
        (
            axes[1],
            rows[0]["ipopt_s"] * 1e3 / rows[0]["ipopt_iterations"],
            "time per iteration [ms]",
        ),
    ):
        ax.loglog(n, y0 * n / n[0], "k:", lw=0.8, label="linear in N")
        ax.set_xlabel("knots N")
        ax.set_ylabel(what)
        ax.set_xticks(n, [f"{k:g}" for k in n])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.yaxis.set_minor_formatter(NullFormatter())
    axes[0].legend(frameon=False)
    if any(r["reduced_backend_used"] != "reduced" for r in rows):
        axes[0].text(
            0.02,
            0.02,
            "open marker: solved by the fallback to IPOPT",
            transform=axes[0].transAxes,
            fontsize=8,
        )
    fig.savefig(path, dpi=120)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knots", default="40,80,160,320,640")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--plot", metavar="FILE")
    args = ap.parse_args(argv)
    rows = []
    for k in (int(v) for v in args.knots.split(",")):
        rows.append(measure(k, args.repeats))
        r = rows[-1]
        print(
            f"N={k:4d}  ipopt {1e3 * r['ipopt_s']:8.1f} ms ({r['ipopt_iterations']} it.)  "
            f"reduced {1e3 * r['reduced_s']:8.1f} ms ({r['reduced_iterations']} it.)  "
            f"x{r['speedup']:.2f}  rel. objective diff {r['objective_rel_diff']:.1e}",
            file=sys.stderr,
        )
    doc = {"rows": rows}
    if len(rows) > 1:
        doc["slope_ipopt"] = slope(rows, "ipopt_s")
        doc["slope_reduced"] = slope(rows, "reduced_s")
    if args.plot:
        plot(rows, args.plot)
    if args.json:
        print(json.dumps(doc, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
