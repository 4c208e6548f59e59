"""Print the table of docs/reproduce.md "The authors' formulation, point by point".

Each row solves the SDAB problem of Fig. 2 under ``--formulation authors`` with one of its
settings reverted to ours (or, for the rows marked so, with one more of the authors' choices),
through the command line, and prints the design, the lift predicted and simulated, and the
active set::

    python docs/formulation_table.py [--workers 2] [--preset sdab]

A row's command is ``templatedesign optimize --preset sdab --formulation authors --json
--no-plots`` followed by its ``--set`` entries.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

BOUNDS_OURS = [
    "bounds.cbar2=[1.0,150.0]",
    "bounds.tau1=[0.3,15.0]",
    "bounds.mw=[0.05,10.0]",
    "bounds.w_hinge=[0.1,30.0]",
    "bounds.Aw=[5.0,600.0]",
]

#: (item, what the authors' code does, the --set entries that revert it to ours)
ROWS: list[tuple[str, str, list[str]]] = [
    ("all adopted", "`--formulation authors`", []),
    (
        "(1) perturbation",
        "whole state, N + 1 knots, not periodic -> positions of all, periodic",
        ["solver.perturb=all"],
    ),
    ("(1) perturbation", "-> the hinge's position only (ours)", ["solver.perturb=passive"]),
    ("(2) Delta y bounds", "abs(Delta y) <= 1e3 -> 1.5", ["solver.dy_max=1.5"]),
    ("(3) passive rows", "within +-1 mN mm -> exact", ["solver.underactuation_tol=0"]),
    (
        "(4) objective",
        "raw units and their weights -> ours (normalised, 1/1/10)",
        [
            "solver.objective=normalised",
            "weights.power=1",
            "weights.peak=1",
            "weights.dy=10",
            "solver.power_smoothing=0",
        ],
    ),
    (
        "(4) delta pull",
        "1/2 3e4 delta^2 -> none",
        ["weights.pull.delta.target=0.0758", "weights.pull.delta.weight=0"],
    ),
    ("(4) Delta y weight", "1e4 / N -> 178 / N", ["weights.dy=178"]),
    ("(5) peak force", "0.75 LSE(u), signed -> 0.75 max abs(u) (epigraph)", ["solver.peak=epigraph"]),
    (
        "(6) moment arms",
        "frozen at the initial design -> the design's",
        ["model.frozen_aero_arms=0"],
    ),
    ("(7) chordwise cp", "0.4 -> 0.25", ["model.r_cp=0.25"]),
    ("(8) density floor", "0.009 -> 0.01 (their Fig. 4C)", ["constraints.density_min=0.01"]),
    ("(9) bounds", "theirs -> ours", BOUNDS_OURS),
    (
        "(10) IPOPT",
        "limited-memory, tol 1e-3, monotone -> exact, 1e-8, adaptive, 500 it.",
        [
            "solver.hessian=exact",
            "solver.ipopt.tol=1e-8",
            "solver.ipopt.mu_strategy=adaptive",
            "solver.ipopt.max_iter=500",
        ],
    ),
    (
        "(11) start",
        "template prefitted to the start design -> the template itself",
        ["template.prefit=false"],
    ),
    (
        "(12) alpha",
        "160 Hz lift with the 164.9 Hz delta -> one cycle",
        ["constraints.min_lift_calibration_delta=0"],
    ),
    ("lift form", "linear A_w >= alpha delta -> the exact mean lift", ["solver.lift=exact"]),
]

SHORT = {
    "actuator_displacement": "disp",
    "transmission_nonlinearity": "nonlin",
    "wing_density_min": "dens min",
    "wing_density_max": "dens max",
    "aspect_ratio_min": "AR min",
    "aspect_ratio_max": "AR max",
    "min_lift": "min lift",
    "output:lift:min_mean": "min lift",
    "dy_step": "dy step",
}


def run(preset: str, sets: list[str]) -> dict:
    argv = [
        sys.executable,
        "-m",
        "templatedesign",
        "optimize",
        "--preset",
        preset,
        "--formulation",
        "authors",
        "--json",
        "--no-plots",
    ]
    for s in sets:
        argv += ["--set", s]
    out = subprocess.run(argv, capture_output=True, text=True, check=False)
    try:
        return json.loads(out.stdout)
    except json.JSONDecodeError:
        return {"error": out.stderr.strip().splitlines()[-1:] or ["no output"]}


def row(item: str, what: str, sets: list[str], doc: dict) -> str:
    cmd = " ".join(f"`--set {s}`" for s in sets) or "(none)"
    if "error" in doc:
        return f"| {item} | {what} | {cmd} | error: {doc['error'][0]} | | | | | | |"
    p, v = doc["params"], doc["verification"]
    active = ", ".join(
        dict.fromkeys(SHORT.get(a, a.replace("bound:", "")) for a in doc["active_constraints"])
    )
    sim = v.get("simulated", {}).get("mean_lift_mg")
    f = 1000.0 / (80 * p["delta"])
    ok = "yes" if v.get("ok") else "no"
    return (
        f"| {item} | {what} | {cmd} | {doc['status']} | {p['tau1']:.3f} | {p['tau2']:.3f} | "
        f"{p['Aw']:.1f} | {f:.0f} | {doc['metrics']['mean_lift_mg']:.1f} / "
        f"{'-' if sim is None else f'{sim:.1f}'} ({ok}) | {active} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--preset", default="sdab")
    args = ap.parse_args()
    with ThreadPoolExecutor(args.workers) as ex:
        docs = list(ex.map(lambda r: run(args.preset, r[2]), ROWS))
    print(
        "| item | the authors' code (-> reverted to) | one change | status | tau1 | tau2 | "
        "A_w [mm^2] | f [Hz] | lift predicted / simulated [mg] (verified) | active |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (item, what, sets), doc in zip(ROWS, docs, strict=True):
        print(row(item, what, sets, doc))


if __name__ == "__main__":
    main()
