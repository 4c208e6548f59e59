"""Print the sensitivity table of docs/reproduce.md: the headlines under one-change sweeps.

For each formulation (``ours``, ``authors``) and each one change (the Delta y weight, the density
floor, the perturbed set) it solves the SDAB problem of Fig. 2 and the BigBee problem of Table I
(``templatedesign optimize --preset P --formulation F --json --no-plots --set ...``) and runs
Fig. 4D (``templatedesign reproduce fig4d --formulation F --json --set ...``), and prints per row:
the SDAB optimum's tau2 / tau1 (F1, Table I), whether the density floor is active (Fig. 2), the
predicted and simulated lift (F2), Fig. 4D's largest specific-lift gain, and the BigBee's
tau2 / tau1 and wing area::

    python docs/sensitivity_table.py [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

#: (label, --set entries); the Delta y weight of ours is 10, of the authors' 1e4
CHANGES: list[tuple[str, list[str]]] = [
    ("(as is)", []),
    ("weights.dy=1", ["weights.dy=1"]),
    ("weights.dy=10", ["weights.dy=10"]),
    ("weights.dy=100", ["weights.dy=100"]),
    ("weights.dy=1000", ["weights.dy=1000"]),
    ("density_min=0.009", ["constraints.density_min=0.009"]),
    ("density_min=0.01", ["constraints.density_min=0.01"]),
    ("perturb=passive", ["solver.perturb=passive"]),
    ("perturb=all", ["solver.perturb=all"]),
    ("perturb=state", ["solver.perturb=state"]),
]


def _cli(argv: list[str]) -> dict:
    out = subprocess.run(
        [sys.executable, "-m", "templatedesign", *argv], capture_output=True, text=True
    )
    try:
        return json.loads(out.stdout)
    except json.JSONDecodeError:
        return {"error": (out.stderr.strip().splitlines() or ["no output"])[-1]}


def _sets(sets: list[str]) -> list[str]:
    return [a for s in sets for a in ("--set", s)]


def case(form: str, sets: list[str], out: Path) -> dict:
    base = ["--formulation", form, "--json", "--no-plots", *_sets(sets)]
    sdab = _cli(["optimize", "--preset", "sdab", *base])
    big = _cli(["optimize", "--preset", "bigbee", *base])
    tag = f"{form}-{'-'.join(s.replace('=', '_') for s in sets) or 'base'}"
    f4 = _cli(
        [
            "reproduce",
            "fig4d",
            "--out",
            str(out / tag),
            "--formulation",
            form,
            "--json",
            *_sets(sets),
        ]
    )
    return {"sdab": sdab, "bigbee": big, "fig4d": f4}


def _ratio(doc: dict) -> str:
    if "error" in doc:
        return "error"
    p = doc["params"]
    mark = "" if doc.get("status") == "Solve_Succeeded" else "*"
    return f"{p['tau2'] / p['tau1']:.2f}{mark}"


def line(form: str, label: str, r: dict) -> str:
    s, b, f4 = r["sdab"], r["bigbee"], r["fig4d"]
    if "error" in s:
        return f"| {form} | {label} | error: {s['error']} | | | | |"
    dens = "yes" if "wing_density_min" in s["active_constraints"] else "no"
    sim = s["verification"].get("simulated", {}).get("mean_lift_mg")
    lift = f"{s['metrics']['mean_lift_mg']:.0f} / {'-' if sim is None else f'{sim:.0f}'}"
    gains = f4.get("summary", {}).get("gains") if "error" not in f4 else None
    g = "error" if gains is None else f"{100 * max(gains):+.1f}"
    bb = "error" if "error" in b else f"{_ratio(b)}, {b['params']['Aw']:.0f}"
    return f"| {form} | {label} | {_ratio(s)} | {dens} | {lift} | {g} | {bb} |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="folder of the Fig. 4D runs (default: temporary)")
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="sensitivity-"))
    jobs = [(f, lab, sets) for f in ("ours", "authors") for lab, sets in CHANGES]
    with ThreadPoolExecutor(args.workers) as ex:
        res = list(ex.map(lambda j: case(j[0], j[2], out), jobs))
    print(
        "| formulation | one change | SDAB tau2 / tau1 | density floor active | SDAB lift "
        "predicted / simulated [mg] | Fig. 4D largest gain [%] | BigBee tau2 / tau1, A_w [mm^2] |"
    )
    print("|---|---|---|---|---|---|---|")
    for (form, label, _), r in zip(jobs, res, strict=True):
        print(line(form, label, r))
    print("\n(* the solve did not succeed; the value is its last iterate)")


if __name__ == "__main__":
    main()
