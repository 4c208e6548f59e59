"""Table I: SDAB and BigBee, original and optimised designs, next to the paper's values.

"Original" is the preset's design evaluated on its template at the template's own drive frequency
(the time scale delta = 1 / (knots f_drive): 160 Hz for the SDAB, whose preset start
delta = 0.0758 ms would be 164.9 Hz; 80 Hz for the BigBee); "optimised" is
``templatedesign optimize --preset sdab|bigbee`` (180 mg and 250 mg requested). The paper's
"modified" columns are hardware built after the optimisation (a rounded nonlinear transmission
and tested wings), so they are listed for reference, not as the optimum of this model.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .base import FigureOutput, write_table
from .common import original_design, solve_config

__all__ = ["run", "PAPER"]

#: The paper's Table I (L_w [mm], A_w [mm^2], tau1 [rad/mm], tau2 [rad/mm^3]).
PAPER = {
    ("sdab", "original"): {"L_w_mm": "17", "A_w_mm2": "54.4", "tau1": "2.666", "tau2": "0"},
    ("sdab", "modified"): {"L_w_mm": "17, 18.4", "A_w_mm2": "54.4", "tau1": "1.8", "tau2": "3.6"},
    ("bigbee", "original"): {"L_w_mm": "25.5", "A_w_mm2": "179", "tau1": "3.28", "tau2": "0"},
    ("bigbee", "modified"): {
        "L_w_mm": "16.9, 24.2",
        "A_w_mm2": "64.4, 107.3",
        "tau1": "-",
        "tau2": "-",
    },
}

_METRICS = [
    ("frequency_hz", "f [Hz]"),
    ("mean_lift_mg", "lift [mg]"),
    ("peak_actuator_force_mN", "peak force [mN]"),
    ("peak_actuator_displacement_mm", "peak disp. [mm]"),
    ("mean_mech_power_mW", "power [mW]"),
    ("specific_lift", "lift/force [mg/mN]"),
    ("aspect_ratio", "AR"),
]


def run(out_dir, *, quick: bool = False, workers: int | None = None) -> FigureOutput:
    """Compute and write Table I (the same at ``quick`` and full scale: two solves)."""
    out_dir = Path(out_dir)
    rows = []
    summary: dict = {}
    for preset in ("sdab", "bigbee"):
        _, orig = solve_config(
            {"preset": preset}, initial=original_design(preset), evaluate_initial=True,
            verify=False,
        )  # fmt: skip
        _, res = solve_config({"preset": preset})
        for kind, params, metrics in (
            ("original", orig.initial_params, orig.initial_metrics),
            ("optimised", res.params, res.metrics),
        ):
            L_w = params["Aw"] / np.sqrt(params["cbar2"])
            row = {
                "vehicle": preset,
                "design": kind,
                "L_w_mm": float(L_w),
                "A_w_mm2": float(params["Aw"]),
                "tau1": float(params["tau1"]),
                "tau2": float(params["tau2"]),
                **{k: float(metrics[k]) for k, _ in _METRICS if k in metrics},
                "verified": bool(res.verification.ok)
                if kind == "optimised" and res.verification
                else None,
            }
            paper = PAPER[(preset, "original" if kind == "original" else "modified")]
            row.update({f"paper_{k}": v for k, v in paper.items()})
            rows.append(row)
        summary[preset] = {
            "original": {k: rows[-2][k] for k in ("L_w_mm", "A_w_mm2", "tau1", "tau2")},
            "optimised": {k: rows[-1][k] for k in ("L_w_mm", "A_w_mm2", "tau1", "tau2")},
            "lift_mg": [rows[-2]["mean_lift_mg"], rows[-1]["mean_lift_mg"]],
            "peak_force_mN": [
                rows[-2]["peak_actuator_force_mN"],
                rows[-1]["peak_actuator_force_mN"],
            ],
            "verified": rows[-1]["verified"],
            "original_frequency_hz": rows[-2]["frequency_hz"],
        }
    df = pd.DataFrame(rows)
    md = out_dir / "table1.md"
    out_dir.mkdir(parents=True, exist_ok=True)
    md.write_text(_markdown(df), encoding="utf-8")
    files = [write_table(df, out_dir, "table1"), md]
    notes = [
        "paper columns: Table I (the 'modified' designs are built hardware, not this model's optimum)"
    ]
    return FigureOutput("table1", summary, files, notes)


def _markdown(df: pd.DataFrame) -> str:
    head = ["vehicle", "design", "L_w [mm]", "A_w [mm^2]", "tau1 [rad/mm]", "tau2 [rad/mm^3]"]
    head += [label for _, label in _METRICS] + [
        "paper L_w",
        "paper A_w",
        "paper tau1",
        "paper tau2",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in df.iterrows():
        cells = [
            r["vehicle"],
            r["design"],
            f"{r['L_w_mm']:.2f}",
            f"{r['A_w_mm2']:.1f}",
            f"{r['tau1']:.3f}",
            f"{r['tau2']:.3f}",
        ]
        cells += [f"{r[k]:.4g}" if k in r and pd.notna(r[k]) else "" for k, _ in _METRICS]
        cells += [r["paper_L_w_mm"], r["paper_A_w_mm2"], r["paper_tau1"], r["paper_tau2"]]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"
