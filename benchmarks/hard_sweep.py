"""Exact against limited-memory Hessian over a sweep with hard cases (the Fig. 4C grid).

Usage::

    python benchmarks/hard_sweep.py            # table on stdout
    python benchmarks/hard_sweep.py --json     # one JSON document on stdout (table on stderr)
    python benchmarks/hard_sweep.py --quick    # Fig. 4C's quick grid (18 designs)

The grid is Fig. 4C's (:func:`templatedesign.reproduce.fig4c.grid` and its prescribed
tau2 / tau1 cases; 1600 SDAB designs at full scale), including the high-k_phi, low-lift corner
where IPOPT can reach its iteration limit. It is run twice through the sweep engine
(``templatedesign.sweep.run_sweep``), once with the exact Hessian (the default) and once with
``solver.hessian = "limited-memory"``, on the same worker count, every case verified by
simulation as a sweep does and started cold as Fig. 4C's cases are. Before the timed sweeps, a
two-design sweep of each setting fills the on-disk cache of compiled functions, so that
compilation is excluded; worker start-up and the solvers' construction (from that cache) are
included, as in ``benchmarks/run.py``'s sweep. Results go to a temporary folder.

Keys of the JSON document:

``exact_vs_limited_memory_sweep``
    Wall time of the limited-memory sweep over that of the exact one.
``hard_sweep_designs``
    Designs per sweep.
``hard_sweep_exact_s``, ``hard_sweep_limited_memory_s``
    Wall time of each sweep [s].
``hard_sweep_exact_success``, ``hard_sweep_limited_memory_success``
    Cases IPOPT solved (``success`` column: solved, or solved to its acceptable tolerance).
``hard_sweep_exact_verified``, ``hard_sweep_limited_memory_verified``
    Cases solved and verified by simulation (the sweep's ``ok`` column).
``hard_sweep_exact_iterations_median``, ``hard_sweep_limited_memory_iterations_median``
    Median IPOPT iterations over all cases.
``hard_sweep_exact_iteration_limit``, ``hard_sweep_limited_memory_iteration_limit``
    Cases that ended at IPOPT's iteration limit (``status`` column).
``hard_sweep_objective_agreement_max_rel``
    Largest |f_lm - f_exact| / |f_exact| over the cases both settings solved.
``hard_sweep_regions``
    Per region (``corner``: k_phi >= 120 mN mm/rad and requested lift <= 240 mg; ``rest``) and
    per setting: designs, summed per-case time [s] (build, solve and verification in the worker),
    summed IPOPT time [s], successes, verified designs, iteration-limit cases, median and total
    iterations, IPOPT time per iteration [ms].
``hard_sweep_totals``, ``hard_sweep_both_solved``
    The same over all cases, and over the cases both settings solved.
``hard_sweep_failures``
    The cases either setting did not solve: inputs, and each setting's status and iterations.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The hard corner of the grid: k_phi at or above this [mN mm/rad] ...
CORNER_K_PHI = 120.0
#: ... and requested lift at or below this [mg].
CORNER_LIFT = 240.0

SETTINGS = {"exact": "exact", "limited_memory": "limited-memory"}

_LIFT = "input.constraints.min_lift_mg"
_K_PHI = "input.model.k_phi"


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _base(solver: str | dict) -> dict:
    solver = {"hessian": solver} if isinstance(solver, str) else solver
    return {"preset": "sdab", "solver": dict(solver)}


def _sweep(solver: str | dict, grid: dict, cases: list, out: Path, workers: int, batch: int = 1):
    """One sweep of ``grid`` x ``cases`` with the given Hessian (or ``[solver]`` table), cold
    starts, ``batch`` cases solved together; (table, wall time [s])."""
    from templatedesign.sweep import expand_cases, run_sweep

    todo = expand_cases(_base(solver), grid=grid, cases=cases, source="hard_sweep")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = time.perf_counter()
        res = run_sweep(cases=todo, out=out, workers=workers, warm=False, batch=batch)
        wall = time.perf_counter() - t
    return res.table.sort_values("case_index").reset_index(drop=True), wall


def _iteration_limit(tab: pd.DataFrame) -> pd.Series:
    from templatedesign.design.results import SolveStatus

    return tab["status"].map(
        lambda s: SolveStatus.from_ipopt(str(s)) is SolveStatus.ITERATION_LIMIT
    )


def _col(tab: pd.DataFrame, name: str, default=np.nan) -> pd.Series:
    return tab[name] if name in tab else pd.Series(default, index=tab.index)


def _summary(tab: pd.DataFrame) -> dict:
    it = _col(tab, "iterations")
    it = it[it >= 0]
    return {
        "designs": int(len(tab)),
        "case_time_s": float(_col(tab, "time.total_s", 0.0).fillna(0.0).sum()),
        "solve_time_s": float(_col(tab, "time.solve_s", 0.0).fillna(0.0).sum()),
        "success": int(tab["success"].astype(bool).sum()),
        "verified": int(tab["ok"].astype(bool).sum()),
        "iteration_limit": int(_iteration_limit(tab).sum()),
        "iterations_median": float(it.median()) if len(it) else float("nan"),
        "iterations_total": int(it.sum()),
        "solve_ms_per_iteration": float(
            1e3 * _col(tab, "time.solve_s", 0.0).fillna(0.0).sum() / max(int(it.sum()), 1)
        ),
    }


def _regions(tabs: dict[str, pd.DataFrame]) -> dict:
    out: dict = {}
    for region in ("corner", "rest"):
        out[region] = {}
        for name, tab in tabs.items():
            corner = (tab[_K_PHI] >= CORNER_K_PHI) & (tab[_LIFT] <= CORNER_LIFT)
            out[region][name] = _summary(tab[corner if region == "corner" else ~corner])
    out["corner"]["definition"] = (
        f"k_phi >= {CORNER_K_PHI:g} mN mm/rad and requested lift <= {CORNER_LIFT:g} mg"
    )
    return out


def case_inputs(row: pd.Series) -> dict:
    """The Fig. 4C inputs of one table row."""
    return {
        "min_lift_mg": float(row[_LIFT]),
        "k_phi": float(row[_K_PHI]),
        "density_min": float(row["input.constraints.density_min"]),
        "tau2_ratio": float(row["input.constraints.tau2_min_ratio"]),
    }


def _failures(ex: pd.DataFrame, lm: pd.DataFrame) -> list[dict]:
    """The cases that either setting did not solve: inputs, statuses and iterations."""
    bad = ~(ex["success"].astype(bool) & lm["success"].astype(bool))
    rows = []
    for i in np.flatnonzero(bad.to_numpy()):
        e, m = ex.iloc[i], lm.iloc[i]
        rows.append(
            {
                **case_inputs(e),
                "exact": f"{e['status']} ({int(e['iterations'])} it.)",
                "limited_memory": f"{m['status']} ({int(m['iterations'])} it.)",
            }
        )
    return rows


def _agreement(ex: pd.DataFrame, lm: pd.DataFrame) -> tuple[float, int, int]:
    """Max relative objective difference, cases compared, cases above 1e-6."""
    both = ex["success"].astype(bool).to_numpy() & lm["success"].astype(bool).to_numpy()
    if not both.any():
        return float("nan"), 0, 0
    fe = ex["objective"].to_numpy(dtype=float)[both]
    fl = lm["objective"].to_numpy(dtype=float)[both]
    rel = np.abs(fl - fe) / np.maximum(np.abs(fe), 1e-12)
    return float(rel.max()), int(both.sum()), int((rel > 1e-6).sum())


def fig4c_sweeps(
    settings: dict, quick: bool, workers: int, batches: dict | None = None
) -> tuple[dict, dict]:
    """Fig. 4C's grid once per setting (name -> Hessian or ``[solver]`` table; ``batches``: name
    -> cases solved together, default 1), after a two-design warm-up sweep of each that fills the
    compiled-function cache; (tables by name, wall times [s] by name)."""
    batches = batches or {}
    from templatedesign.reproduce.fig4c import _cases, grid

    g, cases = grid(quick), _cases(quick)
    tiny = {"constraints.min_lift_mg": [180.0, 200.0]}
    tabs: dict[str, pd.DataFrame] = {}
    walls: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="templatedesign-fig4c-sweeps-") as tmp:
        for name, solver in settings.items():
            _log(f"warm-up sweep ({name}) ...")
            _sweep(solver, tiny, [{}], Path(tmp) / f"warmup_{name}.parquet", workers)
        for name, solver in settings.items():
            _log(f"Fig. 4C sweep ({name}) ...")
            tabs[name], walls[name] = _sweep(
                solver, g, cases, Path(tmp) / f"{name}.parquet", workers, batches.get(name, 1)
            )
    return tabs, walls


def bench_hard_sweep(quick: bool = False, workers: int = 2) -> dict:
    """Run the Fig. 4C grid with the exact and the limited-memory Hessian; compare.

    Parameters
    ----------
    quick : bool
        Fig. 4C's quick grid (18 designs) instead of the full one (1600).
    workers : int
        Local worker processes of each sweep.

    Returns
    -------
    dict
        The keys listed in the module docstring.
    """

    tabs, walls = fig4c_sweeps(SETTINGS, quick, workers)
    ex, lm = tabs["exact"], tabs["limited_memory"]
    keys = [_LIFT, _K_PHI, "input.constraints.density_min", "input.constraints.tau2_min_ratio"]
    if len(ex) != len(lm) or not np.allclose(ex[keys].to_numpy(float), lm[keys].to_numpy(float)):
        raise RuntimeError("the two sweeps' tables do not list the same cases in the same order")
    s = {name: _summary(tab) for name, tab in tabs.items()}
    agree, compared, disagree = _agreement(ex, lm)
    doc: dict = {
        "exact_vs_limited_memory_sweep": walls["limited_memory"] / walls["exact"],
        "hard_sweep_designs": int(len(ex)),
        "hard_sweep_workers": int(workers),
        "hard_sweep_quick": bool(quick),
    }
    for name in SETTINGS:
        doc[f"hard_sweep_{name}_s"] = walls[name]
        doc[f"hard_sweep_{name}_success"] = s[name]["success"]
        doc[f"hard_sweep_{name}_verified"] = s[name]["verified"]
        doc[f"hard_sweep_{name}_iterations_median"] = s[name]["iterations_median"]
        doc[f"hard_sweep_{name}_iteration_limit"] = s[name]["iteration_limit"]
    doc["hard_sweep_objective_agreement_max_rel"] = agree
    doc["hard_sweep_objective_compared"] = compared
    doc["hard_sweep_objective_above_1e-6"] = disagree
    doc["hard_sweep_regions"] = _regions(tabs)
    doc["hard_sweep_totals"] = s
    both = (ex["success"].astype(bool) & lm["success"].astype(bool)).to_numpy()
    doc["hard_sweep_both_solved"] = {name: _summary(tab[both]) for name, tab in tabs.items()}
    doc["hard_sweep_failures"] = _failures(ex, lm)
    return doc


def table(doc: dict) -> str:
    """The figures of :func:`bench_hard_sweep` as a text table."""
    lines = [
        f"{doc['hard_sweep_designs']} designs, {doc['hard_sweep_workers']} workers; "
        f"limited-memory / exact wall time {doc['exact_vs_limited_memory_sweep']:.3g}; "
        f"objective agreement (both solved) {doc['hard_sweep_objective_agreement_max_rel']:.2g}",
        f"{'region':8s} {'setting':15s} {'designs':>7s} {'case s':>8s} {'success':>7s} "
        f"{'verified':>8s} {'it.limit':>8s} {'it.med':>6s} {'it.sum':>6s} {'ms/it':>5s}",
    ]
    regions = {
        "all": doc["hard_sweep_totals"],
        **{k: v for k, v in doc["hard_sweep_regions"].items()},
        "both ok": doc["hard_sweep_both_solved"],
    }
    for region, per in regions.items():
        for name in SETTINGS:
            r = per[name]
            lines.append(
                f"{region:8s} {name:15s} {r['designs']:7d} {r['case_time_s']:8.2f} "
                f"{r['success']:7d} {r['verified']:8d} {r['iteration_limit']:8d} "
                f"{r['iterations_median']:6.0f} {r['iterations_total']:6d} "
                f"{r['solve_ms_per_iteration']:5.2f}"
            )
    for f in doc["hard_sweep_failures"]:
        lines.append(
            f"not solved: lift {f['min_lift_mg']:.0f} mg, k_phi {f['k_phi']:.1f}, density "
            f"{f['density_min']:g}, tau2/tau1 {f['tau2_ratio']:.2f}: exact {f['exact']}, "
            f"limited-memory {f['limited_memory']}"
        )
    lines.append(
        f"wall time [s]: exact {doc['hard_sweep_exact_s']:.1f}, "
        f"limited-memory {doc['hard_sweep_limited_memory_s']:.1f}"
    )
    return "\n".join(lines)


def _finite(v):
    """``v`` with non-finite floats as None (strict JSON)."""
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    ap.add_argument("--quick", action="store_true", help="Fig. 4C's quick grid (18 designs)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    args = ap.parse_args(argv)
    doc = bench_hard_sweep(quick=args.quick, workers=args.workers)
    _log(table(doc))
    if args.json:
        print(json.dumps(_finite(doc), indent=2, default=float))
    else:
        print(table(doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
