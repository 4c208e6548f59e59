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
5. ``joint``: ``sdab1`` and the tracked 155 Hz video in one fit, ``calibrate TABLE VIDEO --fit
   k_phi,force_per_volt,k_psi_per_width,b_psi_per_width --no-scan --out DIR/sdab1_video.toml``
   (from the model's own constants: the video keeps the hinge physical), with its lift at 170 Hz.
6. ``optimum``: ``optimize --preset sdab [--calibration DIR/ID.toml] --json``, with tau2 free and
   with ``--set fixed.tau2=0`` (the linear transmission), for the default model and each
   calibration file of the SDAB found in DIR.

``--only SECTION,...`` runs some of them (``tables,lift,video,cross,joint,optimum``; the lift,
video and cross sections read the calibration files the tables section wrote).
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
SECTIONS = ("tables", "lift", "video", "cross", "joint", "optimum")
JOINT_FIT = "k_phi,force_per_volt,k_psi_per_width,b_psi_per_width"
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
    ap.add_argument("--tables", default=",".join(CALIBRATED), help="tables to calibrate")
    ap.add_argument("--only", default=",".join(SECTIONS), help="sections to run (comma-separated)")
    a = ap.parse_args()
    only = set(a.only.split(","))
    if only - set(SECTIONS):
        raise SystemExit(f"unknown sections {sorted(only - set(SECTIONS))}; use {SECTIONS}")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    extra = [f"--set=model.aero={a.aero}"] if a.aero else []
    fit = ["--fit", a.fit, "--branch", a.branch]

    if "tables" in only:
        docs = _tables(a, out, fit, extra)
    else:
        docs = {}
    if "lift" in only:
        _lift(out, extra)
    if "video" in only:
        _video(out, fit, extra)
    if "cross" in only:
        _cross(out, fit, extra, docs)
    if "joint" in only:
        _joint(out, extra)
    if "optimum" in only:
        _optimum(out, extra)


def _tables(a, out: Path, fit: list[str], extra: list[str]) -> dict:
    print(
        f"\n### Calibrated on each table (`--fit {a.fit}`{', aero ' + a.aero if a.aero else ''})\n"
    )
    print("| table (V) | residual RMS [deg] before -> after | resonance [Hz] measured / before / after "
          "| peak [deg/V] measured / before / after | estimates (95 %) |")  # fmt: skip
    print("|---|---|---|---|---|")
    docs = {}
    for tid in a.tables.split(","):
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
    return docs


def _lift(out: Path, extra: list[str]) -> None:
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


def _video(out: Path, fit: list[str], extra: list[str]) -> None:
    print("\n### The tracked 155 Hz video (modified SDAB, wing 1A1, 180 V)\n")
    print("| model | stroke pp [deg] | hinge pp [deg] | hinge phase from stroke [deg] |")
    print("|---|---|---|---|")
    cal = out / "mod1_a1_redo.toml"
    for label, c in (
        ("default", []),
        ("calibrated on `mod1_a1_redo`", ["--calibration", str(cal)]),
    ):
        if c and not cal.is_file():
            continue  # not calibrated (--tables)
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


def _cross(out: Path, fit: list[str], extra: list[str], docs: dict) -> None:
    print("\n### Cross-validation: calibrated on one table, predicting others (no fit)\n")
    print("| calibrated on | predicted | residual RMS [deg]: default model | calibrated | "
          "own calibration |")  # fmt: skip
    print("|---|---|---|---|---|")
    for train, tests in CROSS:
        if not (out / f"{train}.toml").is_file():
            continue  # not calibrated (--tables)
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


def _sim170(cal: list[str], extra: list[str]) -> dict:
    return _run(["simulate", "--preset", "sdab", *cal, "--frequency-hz", "170", "--json", *extra])[
        "metrics"
    ]


def _joint(out: Path, extra: list[str]) -> None:
    print("\n### `sdab1` and the tracked 155 Hz video in one fit\n")
    print("| residual RMS [deg] `sdab1` / video | resonance [Hz] measured / after | peak [deg/V] "
          "measured / after | video stroke, hinge pp [deg], hinge phase [deg] (measured 65.8, "
          "91.2, -114) | lift at 170 Hz [mg] (135) | estimates (95 %) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    d = _run(["calibrate", str(DATA / TABLES["sdab1"]), str(DATA / VIDEO), "--fit", JOINT_FIT,
              "--voltage", "180", "--no-scan", "--out", str(out / "sdab1_video.toml"), "--json",
              *extra])  # fmt: skip
    rs = d["residuals"]
    vid = next(r for r in rs.values() if r["kind"] == "kinematics")
    rz = d["resonance_hz"]["by_table"]["sdab1"]
    pk = d["peak_normalised_stroke_deg_per_V"]["by_table"]["sdab1"]
    m = vid["model_after"]
    est = "; ".join(
        f"{n} {_f(e['value'])} [{_f(e['ci95'][0])}, {_f(e['ci95'][1])}]"
        + ("" if d["identifiable"][n] else " (not identifiable)")
        for n, e in d["estimates"].items()
    )
    lift = _sim170(["--calibration", str(out / "sdab1_video.toml")], extra)["mean_lift_mg"]
    print(f"| {_f(rs['sdab1']['rms_after_deg'])} / {_f(vid['rms_after_deg'])} | "
          f"{_f(rz['measured'])} / {_f(rz['model_after'])} | {_f(pk['measured'])} / "
          f"{_f(pk['model_after'])} ({_f(pk['model_after'] / pk['measured'] - 1, '+.1%')}) | "
          f"{_f(m['stroke_pp_deg'], '.1f')}, {_f(m['hinge_pp_deg'], '.1f')}, "
          f"{_f(m['hinge_phase_deg'], '.0f')} | {_f(lift, '.1f')} | {est} |")  # fmt: skip


def _optimum(out: Path, extra: list[str]) -> None:
    print("\n### The SDAB optimum (180 mg) under each calibration: tau2 free and tau2 = 0\n")
    print("| calibration | tau2 | verified | objective | tau1 [rad/mm] | tau2 [rad/mm^3] | power [mW] | "
          "peak force [mN] | A_w [mm^2] | f [Hz] |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    cals = [("default", [])] + [
        (f"`{p.stem}`", ["--calibration", str(p)])
        for p in (out / "sdab1.toml", out / "sdab1_up.toml", out / "sdab1_video.toml")
        if p.is_file()
    ]
    for label, cal in cals:
        for free, fix in (("free", []), ("0", ["--set", "fixed.tau2=0"])):
            d = _run(["optimize", "--preset", "sdab", *cal, *fix, "--json", *extra])
            p, m = d["params"], d["metrics"]
            ok = d["success"] and (d.get("verification") or {}).get("ok", False)
            print(f"| {label} | {free} | {'yes' if ok else 'no'} | "
                  f"{_f(d['solver']['objective'], '.4f')} | {_f(p['tau1'], '.3f')} | "
                  f"{_f(p['tau2'], '.3f')} | {_f(m['mean_mech_power_mW'], '.2f')} | "
                  f"{_f(m['peak_actuator_force_mN'], '.1f')} | {_f(p['Aw'], '.1f')} | "
                  f"{_f(m['frequency_hz'], '.1f')} |")  # fmt: skip


if __name__ == "__main__":
    main()
