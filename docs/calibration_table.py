"""Print the tables of docs/data.md "Calibration: which constants fit the bench".

Every number comes from a ``templatedesign`` command (printed with it), run one after another::

    python docs/calibration_table.py [--aero NAME] [--fit k_phi,force_per_volt,...] [--out DIR]

``--aero NAME`` adds ``--set model.aero=NAME`` to every command (the aerodynamic model of the wing
family, once it has that choice), so each aerodynamic model's rows come from the same script.

1. Per table: ``calibrate TABLE --fit FIT --out DIR/ID.toml --json``: residual RMS before and
   after, the resonance and peak normalised stroke measured / model before / model after, the
   estimates with their 95 % intervals and which are not identifiable.
2. Lift per wing: ``simulate --preset sdab [--calibration DIR/sdab1.toml] --frequency-hz 170
   --json`` (180 V: the calibrated force per volt x 180 V) against the 135 mg of footnote 12.
3. Hinge against the tracked 155 Hz video: ``calibrate VIDEO [--calibration DIR/mod1_a1_redo.toml]
   --max-iterations 0 --json`` (no fit: the model's stroke, hinge and hinge phase there).
4. Cross-validation: ``calibrate TESTS... --calibration DIR/TRAIN.toml --max-iterations 0 --json``
   (no fit: the residuals of the constants calibrated on other tables), against the default
   model's (the same without ``--calibration``).
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "templatedesign/models/robobee/datasets/robobee"
TABLES = {
    "sdab1": "normstroke/Param opt manuf 2 - sdab1.csv",
    "beckysdab": "normstroke/Param opt manuf 2 - beckysdab.csv",
    "halfbee1_a1": "normstroke/halfbee1_a1.csv",
    "mod1_a1_redo": "normstroke/mod1_a1_redo.csv",
    "mod4_b_h2": "normstroke/mod4_b_h2.csv",
    "bigbee_orig": "normstroke/bigbee_orig.csv",
    "bbx_bborig": "normstroke/bbx_bborig.csv",
    "bigbee_originalA": "normstroke/bigbee_originalA.csv",
}
VIDEO = "kinematics/mod1_static_155hz_180v.csv"
CALIBRATED = ("sdab1", "mod4_b_h2", "bigbee_orig", "bbx_bborig", "mod1_a1_redo")
#: Each table's rows used: its best voltage (the one of its largest normalised stroke) [V], so
#: that each calibration takes a minute on a shared machine; sdab1's 180 V are both wings.
VOLTAGE = {
    "sdab1": 180.0, "beckysdab": 180.0, "halfbee1_a1": 200.0, "mod1_a1_redo": 190.0,
    "mod4_b_h2": 200.0, "bigbee_orig": 150.0, "bbx_bborig": 180.0, "bigbee_originalA": 150.0,
}  # fmt: skip
CROSS = (  # train on, predict
    ("sdab1", ("beckysdab", "halfbee1_a1", "mod1_a1_redo")),
    ("mod1_a1_redo", ("sdab1", "mod4_b_h2")),
    ("bigbee_orig", ("bbx_bborig", "bigbee_originalA")),
)


def _run(args: list[str]) -> dict:
    cmd = ["templatedesign", *args]
    print("$", " ".join(shlex.quote(c) for c in cmd), file=sys.stderr, flush=True)
    out = subprocess.run(
        [sys.executable, "-m", "templatedesign", *args], capture_output=True, text=True
    )
    if out.returncode not in (0, 1):
        raise SystemExit(f"failed ({out.returncode}): {out.stderr}")
    return json.loads(out.stdout)


def _f(x, fmt=".3g") -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aero", help="aerodynamic model (model.aero) of every command")
    ap.add_argument("--fit", default="k_phi,force_per_volt,k_psi_per_width")
    ap.add_argument("--branch", default="nearest", choices=["nearest", "up"])
    ap.add_argument("--out", default="calibration-docs", help="folder of the calibration files")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    extra = [f"--set=model.aero={a.aero}"] if a.aero else []
    fit = ["--fit", a.fit, "--branch", a.branch]

    print(
        f"\n### Calibrated on each table (`--fit {a.fit}`{', aero ' + a.aero if a.aero else ''})\n"
    )
    print("| table (V) | residual RMS [deg] before -> after | resonance [Hz] measured / before / after "
          "| peak [deg/V] measured / before / after | estimates (95 %) |")  # fmt: skip
    print("|---|---|---|---|---|")
    docs = {}
    for tid in CALIBRATED:
        d = docs[tid] = _run(
            ["calibrate", str(DATA / TABLES[tid]), *fit, "--voltage", f"{VOLTAGE[tid]:g}",
             "--out", str(out / f"{tid}.toml"), "--json", *extra]
        )  # fmt: skip
        r = d["residuals"][tid]
        rz, pk = d["resonance_hz"], d["peak_normalised_stroke_deg_per_V"]
        est = "; ".join(
            f"{n} {_f(e['value'])} [{_f(e['ci95'][0])}, {_f(e['ci95'][1])}]"
            + ("" if d["identifiable"][n] else " (not identifiable)")
            for n, e in d["estimates"].items()
        )
        print(f"| `{tid}` ({VOLTAGE[tid]:g} V) | {_f(r['rms_before_deg'])} -> {_f(r['rms_after_deg'])} | "
              f"{_f(rz['measured'])} / {_f(rz['model_before'])} / {_f(rz['model_after'])} | "
              f"{_f(pk['measured'])} / {_f(pk['model_before'])} / {_f(pk['model_after'])} | "
              f"{est} |")  # fmt: skip

    # sdab1 once more with each point compared with the sweep up's orbit only
    d = _run(["calibrate", str(DATA / TABLES["sdab1"]), "--fit", a.fit, "--branch", "up",
              "--out", str(out / "sdab1_up.toml"), "--json", *extra])  # fmt: skip
    r, rz, pk = d["residuals"]["sdab1"], d["resonance_hz"], d["peak_normalised_stroke_deg_per_V"]
    est = "; ".join(
        f"{n} {_f(e['value'])} [{_f(e['ci95'][0])}, {_f(e['ci95'][1])}]"
        + ("" if d["identifiable"][n] else " (not identifiable)")
        for n, e in d["estimates"].items()
    )
    print(f"| `sdab1` (180 V), `--branch up` | {_f(r['rms_before_deg'])} -> "
          f"{_f(r['rms_after_deg'])} | {_f(rz['measured'])} / {_f(rz['model_before'])} / "
          f"{_f(rz['model_after'])} | {_f(pk['measured'])} / {_f(pk['model_before'])} / "
          f"{_f(pk['model_after'])} | {est} |")  # fmt: skip
    print(
        "\nOn the fine grid (25 % beyond each table, both sweeps), resonance [Hz] and peak "
        "[deg/V] after calibration:"
    )
    for tid, dd in [*docs.items(), ("sdab1, --branch up", d)]:
        z, p = dd["resonance_hz"], dd["peak_normalised_stroke_deg_per_V"]
        print(
            f"`{tid}` {_f(z['model_after_fine_grid'])} Hz, {_f(p['model_after_fine_grid'])};",
            end=" ",
        )
    print()

    print("\n### Lift per wing at 170 Hz, 180 V against the measured 135 mg (footnote 12)\n")
    print("| model | mean lift [mg] | against 135 mg |")
    print("|---|---|---|")
    for label, cal in (
        ("default", []),
        ("calibrated on `sdab1`", ["--calibration", str(out / "sdab1.toml")]),
        ("calibrated on `sdab1`, `--branch up`", ["--calibration", str(out / "sdab1_up.toml")]),
    ):
        d = _run(["simulate", "--preset", "sdab", *cal, "--frequency-hz", "170", "--json", *extra])
        lift = d["metrics"].get("mean_lift_mg")
        if lift is None:
            lift = d["metrics"].get("wing", {}).get("mean_lift_mg")
        print(f"| {label} | {_f(lift, '.1f')} | {_f(lift / 135.0 - 1, '+.0%')} |")

    print("\n### The tracked 155 Hz video (modified SDAB, wing 1A1, 180 V)\n")
    print("| model | stroke pp [deg] | hinge pp [deg] | hinge phase from stroke [deg] |")
    print("|---|---|---|---|")
    cal = out / "mod1_a1_redo.toml"
    for label, c in (
        ("default", []),
        ("calibrated on `mod1_a1_redo`", ["--calibration", str(cal)]),
    ):
        d = _run(["calibrate", str(DATA / VIDEO), *fit, *c, "--max-iterations", "0", "--json",
                  *extra])  # fmt: skip
        r = next(iter(d["residuals"].values()))
        if label == "default":
            m = r["measured"]
            print(f"| measured (tracked) | {_f(m['stroke_pp_deg'], '.1f')} | "
                  f"{_f(m['hinge_pp_deg'], '.1f')} | {_f(m['hinge_phase_deg'], '.0f')} |")  # fmt: skip
        m = r["model_before"]
        print(f"| {label} | {_f(m['stroke_pp_deg'], '.1f')} | {_f(m['hinge_pp_deg'], '.1f')} | "
              f"{_f(m['hinge_phase_deg'], '.0f')} |")  # fmt: skip

    print("\n### Cross-validation: calibrated on one table, predicting others (no fit)\n")
    print("| calibrated on | predicted | residual RMS [deg]: default model | calibrated | "
          "own calibration |")  # fmt: skip
    print("|---|---|---|---|---|")
    for train, tests in CROSS:
        files = [str(DATA / TABLES[t]) for t in tests]
        volts = [x for t in tests for x in ("--voltage", f"{VOLTAGE[t]:g}")]
        base = _run(["calibrate", *files, *fit, *volts, "--max-iterations", "0", "--json",
                     *extra])  # fmt: skip
        pred = _run(["calibrate", *files, *fit, *volts, "--calibration",
                     str(out / f"{train}.toml"), "--max-iterations", "0", "--json", *extra])  # fmt: skip
        for t in tests:
            own = docs.get(t, {}).get("residuals", {}).get(t, {}).get("rms_after_deg")
            print(
                f"| `{train}` | `{t}` | {_f(base['residuals'][t]['rms_before_deg'])} | "
                f"{_f(pred['residuals'][t]['rms_before_deg'])} | {_f(own)} |"
            )


if __name__ == "__main__":
    main()
