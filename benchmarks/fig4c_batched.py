"""The Fig. 4C reproduction's sweep on today's path and on the batched one: wall time, successes.

Usage::

    python benchmarks/fig4c_batched.py [--quick] [--json] [--workers N] [--batch B]

Fig. 4C's grid (1600 SDAB designs at full scale; 18 with ``--quick``), cold starts, every design
verified by simulation, 2 worker processes, the compiled-function cache warm (a two-design sweep
of each setting first), run through the sweep engine twice in this process:

- ``today``: IPOPT (``solver.backend = "ipopt"``), one case at a time (``batch = 1``), each
  design verified on its own (``TEMPLATEDESIGN_WARM_VERIFY_BATCH=1`` for its workers): the path
  the figure took before the batched solves;
- ``batched``: the reduced path (``solver.backend = "reduced"``), ``batch = B`` cases of a task
  solved by the batched interior point and verified together
  (:meth:`~templatedesign.design.solve.DesignProblem.solve_batch`,
  :func:`~templatedesign.verify.batch.verify_designs`).

Keys of the JSON document:

``fig4c_wall_s``, ``fig4c_today_s``, ``fig4c_speedup``
    Wall time of the batched sweep and of today's [s], and today's / batched.
``fig4c_designs``, ``fig4c_batch``, ``fig4c_workers``
    Designs of the grid, cases solved together, worker processes.
``sweep_success_batched``, ``sweep_success_ipopt``
    Designs each sweep solved (the batched one counting the designs its fallback solved, as a
    user's sweep does), and ``sweep_success_batched_own``: those the batched path solved itself.
``fig4c_verified_batched``, ``fig4c_verified_today``
    Designs solved and verified.
``fig4c_verified_per_s``
    Verified designs per second of the batched sweep.
``fig4c_objective_max_rel``, ``fig4c_objective_above_1e-6``
    Largest relative objective difference between the two sweeps over the designs both solved,
    and the designs differing by more than 1e-6 (two solvers' optima, each to its tolerance).
``fig4c_median_solve_s``, ``fig4c_median_verify_s`` (``_today`` and ``_batched``)
    Median per-case solve and verification times as the sweep's rows record them (a batch's
    time shared by its cases).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from hard_sweep import _log, _summary, fig4c_sweeps  # noqa: E402

SETTINGS = {"today": {"backend": "ipopt"}, "batched": {"backend": "reduced"}}


def bench(quick: bool = False, workers: int = 2, batch: int = 128) -> dict:
    """Fig. 4C's sweep on today's path and batched (the keys of the module docstring)."""
    # today's path verifies each case alone, as before the batched work
    old = os.environ.get("TEMPLATEDESIGN_WARM_VERIFY_BATCH")
    os.environ["TEMPLATEDESIGN_WARM_VERIFY_BATCH"] = "1"
    try:
        tabs, walls = fig4c_sweeps({"today": SETTINGS["today"]}, quick, workers)
    finally:
        if old is None:
            os.environ.pop("TEMPLATEDESIGN_WARM_VERIFY_BATCH")
        else:
            os.environ["TEMPLATEDESIGN_WARM_VERIFY_BATCH"] = old
    tb, wb = fig4c_sweeps({"batched": SETTINGS["batched"]}, quick, workers, {"batched": batch})
    tabs.update(tb)
    walls.update(wb)
    today, bat = tabs["today"], tabs["batched"]
    ok_t = today["success"].astype(bool).to_numpy()
    ok_b = bat["success"].astype(bool).to_numpy()
    own = ok_b & (bat["backend"] == "reduced").to_numpy()
    both = ok_t & ok_b
    f_t = today["objective"].to_numpy(float)[both]
    f_b = bat["objective"].to_numpy(float)[both]
    rel = np.abs(f_b - f_t) / np.maximum(np.abs(f_t), 1e-12)
    s = {name: _summary(tab) for name, tab in tabs.items()}

    def med(tab, col):
        return float(tab[col].median()) if col in tab else float("nan")

    return {
        "fig4c_designs": int(len(today)),
        "fig4c_batch": int(batch),
        "fig4c_workers": int(workers),
        "fig4c_wall_s": walls["batched"],
        "fig4c_today_s": walls["today"],
        "fig4c_speedup": walls["today"] / walls["batched"],
        "sweep_success_batched": int(ok_b.sum()),
        "sweep_success_batched_own": int(own.sum()),
        "sweep_success_ipopt": int(ok_t.sum()),
        "fig4c_verified_batched": s["batched"]["verified"],
        "fig4c_verified_today": s["today"]["verified"],
        "fig4c_verified_per_s": s["batched"]["verified"] / walls["batched"],
        "fig4c_objective_max_rel": float(rel.max()) if rel.size else float("nan"),
        "fig4c_objective_above_1e-6": int((rel > 1e-6).sum()),
        "fig4c_median_solve_s_today": med(today, "time.solve_s"),
        "fig4c_median_solve_s_batched": med(bat, "time.solve_s"),
        "fig4c_median_verify_s_today": med(today, "time.verify_s"),
        "fig4c_median_verify_s_batched": med(bat, "time.verify_s"),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="Fig. 4C's quick grid (18 designs)")
    ap.add_argument("--json", action="store_true", help="one JSON document on stdout")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch", type=int, default=128)
    args = ap.parse_args(argv)
    doc = bench(args.quick, args.workers, args.batch)
    _log(json.dumps(doc, indent=1))
    if args.json:
        print(json.dumps(doc, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
