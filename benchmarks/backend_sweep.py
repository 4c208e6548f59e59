"""The reduced-space path against IPOPT over the Fig. 4C sweep: same optima, successes, time.

Usage::

    python benchmarks/backend_sweep.py [--quick] [--json] [--workers N]

The grid is Fig. 4C's (1600 SDAB designs at full scale, as in ``benchmarks/hard_sweep.py``),
run through the sweep engine once with ``solver.backend = "ipopt"`` and once
with ``solver.backend = "reduced"``, cold starts, every case verified, the compiled-function
cache warm (a two-design sweep of each first).

Keys of the JSON document:

``sweep_agreement_max_rel``
    Largest |f_reduced - f_ipopt| / |f_ipopt| over the cases both paths solved themselves.
``sweep_agreement_compared``, ``sweep_agreement_above_1e-6``
    Cases compared, and those differing by more than 1e-6.
``sweep_success_fast``
    Cases the reduced path solved itself (``backend`` column ``"reduced"``).
``sweep_success_fast_with_fallback``
    Cases solved by the reduced backend including its fallback to IPOPT.
``sweep_success_ipopt``
    Cases IPOPT solved.
``sweep_verified_fast``, ``sweep_verified_ipopt``
    Cases solved and verified by simulation.
``sweep_fast_s``, ``sweep_ipopt_s``, ``sweep_fast_vs_ipopt``
    Wall time of each sweep [s] and their ratio (IPOPT / reduced).
``sweep_fast_iterations_median``, ``sweep_ipopt_iterations_median``
    Median iterations.
``sweep_backend_failures``
    Cases either path did not solve: inputs, statuses, iterations, backend used.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hard_sweep import _log, _summary, case_inputs, fig4c_sweeps  # noqa: E402

SETTINGS = {"ipopt": {"backend": "ipopt"}, "fast": {"backend": "reduced"}}


def bench_backend_sweep(quick: bool = False, workers: int = 2) -> dict:
    """Run the Fig. 4C grid on both backends; compare optima, successes and time."""
    tabs, walls = fig4c_sweeps(SETTINGS, quick, workers)
    ip, fa = tabs["ipopt"], tabs["fast"]
    own = fa["success"].astype(bool) & (fa["backend"] == "reduced")
    ok_ip = ip["success"].astype(bool)
    both = (own & ok_ip).to_numpy()
    f_i = ip["objective"].to_numpy(float)[both]
    f_r = fa["objective"].to_numpy(float)[both]
    rel = np.abs(f_r - f_i) / np.maximum(np.abs(f_i), 1e-12)
    failures = []
    for i in np.flatnonzero(~(own & ok_ip).to_numpy()):
        a, b = ip.iloc[i], fa.iloc[i]
        failures.append(
            {
                **case_inputs(a),
                "ipopt": f"{a['status']} ({int(a['iterations'])} it.)",
                "fast": f"{b['status']} ({int(b['iterations'])} it., {b['backend']})",
                "objective_ipopt": float(a["objective"]),
                "objective_fast": float(b["objective"]),
            }
        )
    s = {name: _summary(tab) for name, tab in tabs.items()}
    return {
        "sweep_designs": int(len(ip)),
        "sweep_agreement_max_rel": float(rel.max()) if rel.size else float("nan"),
        "sweep_agreement_compared": int(both.sum()),
        "sweep_agreement_above_1e-6": int((rel > 1e-6).sum()),
        "sweep_success_fast": int(own.sum()),
        "sweep_success_fast_with_fallback": int(fa["success"].astype(bool).sum()),
        "sweep_success_ipopt": int(ok_ip.sum()),
        "sweep_verified_fast": s["fast"]["verified"],
        "sweep_verified_ipopt": s["ipopt"]["verified"],
        "sweep_fast_s": walls["fast"],
        "sweep_ipopt_s": walls["ipopt"],
        "sweep_fast_vs_ipopt": walls["ipopt"] / walls["fast"],
        "sweep_fast_iterations_median": s["fast"]["iterations_median"],
        "sweep_ipopt_iterations_median": s["ipopt"]["iterations_median"],
        "sweep_backend_totals": s,
        "sweep_backend_failures": failures,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="Fig. 4C's quick grid (18 designs)")
    ap.add_argument("--json", action="store_true", help="one JSON document on stdout")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    doc = bench_backend_sweep(args.quick, args.workers)
    brief = {k: v for k, v in doc.items() if not isinstance(v, (dict, list))}
    _log(json.dumps(brief, indent=1))
    if args.json:
        print(json.dumps(doc, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
