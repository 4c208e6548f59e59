"""Batched verification against today's per-design verification, on Fig. 4C designs.

Usage::

    python benchmarks/verify_batch.py [--quick] [--json]

Fig. 4C designs (SDAB, requested lift x k_phi x prescribed tau2/tau1, cold solves, not timed)
are verified two ways in this process, alternating so that load from other processes affects
both alike: ``verify_design`` one design at a time (today's verification, what
``benchmarks/run.py`` reports as ``simulate_cycle_s``) and ``verify_designs`` on batches of 16,
64 and 128 designs (with ``--quick`` fewer distinct designs, cycled to fill the batches).
Reported figures are medians over the repetitions.

Keys of the JSON document:

``simulate_cycle_s``
    Median time of one ``verify_design`` [s] over the designs measured.
``verify_batched_per_design_s``
    Time of ``verify_designs`` on the largest batch divided by its size [s].
``verify_batch_speedup``
    ``simulate_cycle_s / verify_batched_per_design_s`` (target >= 4).
``verify_batch_sizes``
    Per batch size: ``per_design_s``, ``speedup``, and the split of the batched time
    (``steady_state_s``: the periodic steady states, ``compare_s``: the metrics and comparison,
    per design).
``serial_steady_state_s``, ``serial_compare_s``
    The same split of ``verify_design`` (the periodic steady state; the rest).
``verify_batch_agreement_max_rel``
    Largest relative difference, batched against per design, of the compared metrics
    (amplitudes, mean lift, ...), every simulated metric and the Floquet multiplier, over the
    distinct designs; ``verify_batch_verdicts_equal`` counts equal verdicts (``ok``,
    ``converged``), ``verify_batch_designs`` the distinct designs.
``verify_batch_serial_fallbacks``
    Designs whose steady state the batch handed to the serial path.
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

SIZES = (16, 64, 128)


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def fig4c_designs(quick: bool):
    """Solved Fig. 4C designs of the SDAB model: (model, results)."""
    from templatedesign.reproduce.common import solve_config

    lifts = np.linspace(180, 400, 4 if quick else 8)
    kphis = np.linspace(20, 160, 4 if quick else 8)
    ratios = (0.0, 3.0) if quick else (0.0, 1.5, 3.0)
    problems, cache, results, model = {}, {}, [], None
    for lift, k_phi, r in itertools.product(lifts, kphis, ratios):
        raw = {
            "preset": "sdab",
            "model": {"k_phi": float(k_phi)},
            "constraints": {
                "min_lift_mg": float(lift),
                "density_min": 0.01,
                "tau2_min_ratio": r,
                "tau2_max_ratio": r,
            },
        }
        built, res = solve_config(raw, problems=problems, cache=cache, verify=False)
        if res.success:
            model = built.model
            results.append(res)
    return model, results


def _rel(a: float, b: float) -> float:
    if a == b or (np.isnan(a) and np.isnan(b)):
        return 0.0
    return abs(a - b) / max(abs(b), 1e-12)


def agreement(batched, serial) -> dict:
    worst = 0.0
    equal = 0
    for a, b in zip(batched, serial, strict=True):
        equal += a.ok == b.ok and a.converged == b.converged
        for k, v in b.simulated_metrics.items():
            if k.startswith("phase_"):
                worst = max(worst, abs(a.simulated_metrics[k] - v) / 180.0)
            else:
                worst = max(worst, _rel(a.simulated_metrics[k], v))
        worst = max(worst, _rel(a.floquet_multiplier, b.floquet_multiplier))
    return {"verify_batch_agreement_max_rel": worst, "verify_batch_verdicts_equal": equal}


def bench(quick: bool = False) -> dict:
    from templatedesign.verify.batch import periodic_steady_states, verify_designs
    from templatedesign.verify.simulate import PeriodicDrive, periodic_steady_state
    from templatedesign.verify.verification import _with_constants, verify_design

    _log("solving Fig. 4C designs (not timed) ...")
    model, designs = fig4c_designs(quick)
    n = len(designs)
    repeats = 3 if quick else 7

    def batch(size):
        return [designs[i % n] for i in range(size)]

    def inputs(results):
        params = [_with_constants(model, r) for r in results]
        drives = [
            PeriodicDrive.from_samples(r.trajectory["u"], r.trajectory["period"]) for r in results
        ]
        x0 = [np.concatenate([r.trajectory["q"][0], r.trajectory["dq"][0]]) for r in results]
        return params, drives, x0

    # first calls: compiled functions and mapped functions of every size used below
    serial = [verify_design(model, r) for r in designs]
    for size in SIZES:
        verify_designs(model, batch(size))
    batched = verify_designs(model, designs)
    states = periodic_steady_states(model, *inputs(designs))
    doc = {"verify_batch_designs": n, **agreement(batched, serial)}
    doc["verify_batch_serial_fallbacks"] = sum(not s.info.get("batched") for s in states)

    t_serial, t_serial_ss = [], []
    t_batch = {s: [] for s in SIZES}
    t_batch_ss = {s: [] for s in SIZES}
    params, drives, x0 = inputs(designs)
    for _ in range(repeats):
        for i, r in enumerate(designs):
            t = time.perf_counter()
            verify_design(model, r)
            t_serial.append(time.perf_counter() - t)
            t = time.perf_counter()
            periodic_steady_state(model, params[i], drives[i], x0=x0[i])
            t_serial_ss.append(time.perf_counter() - t)
        for size in SIZES:
            group = batch(size)
            t = time.perf_counter()
            verify_designs(model, group)
            t_batch[size].append((time.perf_counter() - t) / size)
            args = inputs(group)
            t = time.perf_counter()
            periodic_steady_states(model, *args)
            t_batch_ss[size].append((time.perf_counter() - t) / size)
    med = statistics.median
    serial_s = med(t_serial)
    doc["simulate_cycle_s"] = serial_s
    doc["serial_steady_state_s"] = med(t_serial_ss)
    doc["serial_compare_s"] = serial_s - med(t_serial_ss)
    doc["verify_batch_sizes"] = {
        str(s): {
            "per_design_s": med(t_batch[s]),
            "speedup": serial_s / med(t_batch[s]),
            "steady_state_s": med(t_batch_ss[s]),
            "compare_s": med(t_batch[s]) - med(t_batch_ss[s]),
        }
        for s in SIZES
    }
    doc["verify_batched_per_design_s"] = med(t_batch[SIZES[-1]])
    doc["verify_batch_speedup"] = serial_s / doc["verify_batched_per_design_s"]
    return doc


def table(doc: dict) -> str:
    lines = [
        f"designs {doc['verify_batch_designs']} (serial fallbacks "
        f"{doc['verify_batch_serial_fallbacks']}), verdicts equal "
        f"{doc['verify_batch_verdicts_equal']}, agreement max rel "
        f"{doc['verify_batch_agreement_max_rel']:.2e}",
        f"verify_design per design      {1e3 * doc['simulate_cycle_s']:8.3f} ms "
        f"(steady state {1e3 * doc['serial_steady_state_s']:.3f}, "
        f"rest {1e3 * doc['serial_compare_s']:.3f})",
    ]
    for s, row in doc["verify_batch_sizes"].items():
        lines.append(
            f"verify_designs, batch {s:>4s}     {1e3 * row['per_design_s']:8.3f} ms "
            f"(steady state {1e3 * row['steady_state_s']:.3f}, rest "
            f"{1e3 * row['compare_s']:.3f})  x{row['speedup']:.2f}"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    ap.add_argument("--quick", action="store_true", help="fewer designs and repetitions")
    args = ap.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        doc = bench(args.quick)
    doc["quick"] = bool(args.quick)
    _log(table(doc))
    if args.json:
        print(json.dumps(doc, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
