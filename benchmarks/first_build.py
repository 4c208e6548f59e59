"""First build and solve of a user's three-coordinate, two-actuator model against the SDAB's.

Usage::

    python benchmarks/first_build.py [--json] [--no-stages]

Each case runs the command line as a user does (``templatedesign optimize ... --json
--no-plots``) in a fresh process with a fresh, empty ``TEMPLATEDESIGN_CACHE``, then once more
with the cache it left (which must be a cache hit: no derivation, no compilation). The cases are
the SDAB wing (``--preset sdab``) and the swimmer of examples/swimmer.py with two actuators
(``--config examples/swimmer.toml --set model.actuators=2``). Keys:

``sdab``, ``swimmer``
    Per case: ``first_wall_s`` and ``first_cpu_s`` (the process and everything it ran: the
    compilers) of the first run, the same for the second run, ``second_is_cache_hit`` (no file of
    the cache was added or rewritten), ``success`` and ``verified`` of the solve, and
    ``libraries``: per compiled function, its C source [kB], flags and compile time [s] (from
    the cache's records).
``ratio_wall``, ``ratio_cpu``
    Swimmer's first run over the SDAB's (target <= 8).
``swimmer_stages``
    Where the swimmer's first build goes, measured in one more fresh process without compiling:
    model declaration, Lagrange equations (sympy), the lumped factorisation and its CasADi
    functions, the design NLP's graph and derivatives, and the C code generation per function
    (time and size).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CASES = {
    "sdab": ["--preset", "sdab"],
    "swimmer": ["--config", "examples/swimmer.toml", "--set", "model.actuators=2"],
}

_STAGES = r"""
import json, os, sys, time
os.environ["TEMPLATEDESIGN_COMPILE"] = "0"
sys.path.insert(0, "examples")
out = {}
t = time.perf_counter()
import casadi as ca
from swimmer import swimmer
from templatedesign import Structure
from templatedesign.lumped import lumped_form
from templatedesign.design.problem import DesignNLP
out["import_s"] = time.perf_counter() - t
t = time.perf_counter(); m = swimmer(actuators=2); out["model_s"] = time.perf_counter() - t
t = time.perf_counter(); m.effort; m.output_exprs; out["lagrange_s"] = time.perf_counter() - t
t = time.perf_counter(); lumped_form(m); out["lumped_s"] = time.perf_counter() - t
t = time.perf_counter(); nlp = DesignNLP(m, Structure(knots=80))
out["nlp_graph_s"] = time.perf_counter() - t
kw = nlp.knotwise
out["knot_instructions"] = {f.name(): f.n_instructions() for f in (kw.k_grad, kw.k_jac, kw.k_hess)}
out["codegen"] = {}
for name, f in nlp.derivatives.items():
    t = time.perf_counter()
    cg = ca.CodeGenerator("g.c", {"with_header": False}); cg.add(f); src = cg.dump()
    out["codegen"][name] = {"s": time.perf_counter() - t, "kB": len(src) / 1e3}
print(json.dumps(out))
"""


def _snapshot(cache: Path) -> dict[str, float]:
    return {str(p): p.stat().st_mtime for p in cache.rglob("*") if p.is_file()}


def _run(args: list[str], cache: Path, script: str | None = None) -> tuple[dict, float, float]:
    env = {**os.environ, "TEMPLATEDESIGN_CACHE": str(cache), "PYTHONPATH": str(ROOT)}
    env.pop("TEMPLATEDESIGN_COMPILE", None)
    cmd = (
        [sys.executable, "-c", script]
        if script
        else [sys.executable, "-m", "templatedesign.cli", "optimize", *args, "--json", "--no-plots"]
    )
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=3600)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    try:
        doc = json.loads(proc.stdout)
    except ValueError:
        doc = {"error": proc.stderr[-2000:]}
    return doc, wall, cpu


def _libraries(cache: Path) -> dict[str, dict]:
    out = {}
    for meta in sorted((cache / "compiled").glob("*.meta.json")):
        rec = json.loads(meta.read_text())
        out[meta.name.removesuffix(".meta.json")] = {
            "function": rec["functions"][0],
            "source_kB": round(rec.get("source_bytes", 0) / 1e3, 1),
            "flags": " ".join(rec.get("flags", [])),
            "compile_s": round(rec.get("compile_s", float("nan")), 2),
        }
    return out


def first_build(name: str) -> dict:
    """First and second run of one case, each in a fresh process (the first on an empty cache)."""
    with tempfile.TemporaryDirectory(prefix=f"first-build-{name}-") as tmp:
        cache = Path(tmp)
        doc, wall, cpu = _run(CASES[name], cache)
        snap = _snapshot(cache)
        doc2, wall2, cpu2 = _run(CASES[name], cache)
        verification = doc.get("verification") or {}
        return {
            "first_wall_s": round(wall, 2),
            "first_cpu_s": round(cpu, 2),
            "second_wall_s": round(wall2, 2),
            "second_cpu_s": round(cpu2, 2),
            "second_is_cache_hit": _snapshot(cache) == snap,
            "success": bool(doc.get("success")),
            "verified": bool(verification.get("ok")),
            "same_design_second_run": doc.get("params") == doc2.get("params"),
            "libraries": _libraries(cache),
            **({"error": doc["error"]} if "error" in doc else {}),
        }


def swimmer_stages() -> dict:
    """Time split of the swimmer's build without compiling (fresh process, fresh cache)."""
    with tempfile.TemporaryDirectory(prefix="first-build-stages-") as tmp:
        doc, wall, _cpu = _run([], Path(tmp), script=_STAGES)
        doc["total_wall_s"] = round(wall, 2)
        return doc


def main(argv: list[str] | None = None) -> int:
    """Run the cases (alternating nothing: one after the other) and print the result."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="one JSON document on stdout")
    parser.add_argument("--no-stages", action="store_true", help="skip the stage split")
    args = parser.parse_args(argv)
    out = {name: first_build(name) for name in CASES}
    out["ratio_wall"] = round(out["swimmer"]["first_wall_s"] / out["sdab"]["first_wall_s"], 2)
    out["ratio_cpu"] = round(out["swimmer"]["first_cpu_s"] / out["sdab"]["first_cpu_s"], 2)
    if not args.no_stages:
        out["swimmer_stages"] = swimmer_stages()
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for name in CASES:
            r = out[name]
            print(
                f"{name:8} first {r['first_wall_s']:7.1f} s wall {r['first_cpu_s']:7.1f} s cpu, "
                f"second {r['second_wall_s']:6.1f} s (cache hit: {r['second_is_cache_hit']}), "
                f"solved {r['success']}, verified {r['verified']}"
            )
            for tag, lib in r["libraries"].items():
                print(
                    f"    {lib['function']:12} {lib['source_kB']:8.1f} kB  {lib['flags']:22}"
                    f" {lib['compile_s']:6.2f} s  {tag}"
                )
        print(f"ratio swimmer / sdab: {out['ratio_wall']} (wall), {out['ratio_cpu']} (cpu)")
        if "swimmer_stages" in out:
            print("swimmer stages: " + json.dumps(out["swimmer_stages"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
