"""The optima of the presets, examples and the guide's runs under two solver backends.

Usage::

    python benchmarks/same_optima.py [--a ipopt] [--b auto] [--json] [--only NAME,...]

Each case (a preset, an example config, a run the guide shows; the notebooks' designs and
``examples/arm2link.py`` run their own code with the backend set) is built as the CLI builds it and
solved (verified, one start unless the case asks for more) with ``solver.backend = A`` and
``= B`` in one process. Printed per case: the backend that ran under B (and whether the reduced
path fell back to IPOPT), the relative objective difference, the largest relative difference of
a design parameter (over max(|value|, the parameter's scale)), and both success flags.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: name -> (config file or None, preset or None, formulation or None, --set overrides)
CASES: dict[str, tuple] = {
    "sdab": (None, "sdab", None, []),
    "bigbee": (None, "bigbee", None, []),
    "resonator": (None, "resonator", None, []),
    "sdab_authors": (None, "sdab", "authors", []),
    "bigbee_authors": (None, "bigbee", "authors", []),
    "fishtail": ("examples/fishtail.toml", None, None, []),
    "fishtail_thrust20": ("examples/fishtail.toml", None, None, ["outputs.thrust.min_mean=20"]),
    "swimmer": ("examples/swimmer.toml", None, None, []),
    "swimmer2": ("examples/swimmer.toml", None, None, ["model.actuators=2"]),
    "sdab_N40": (None, "sdab", None, ["template.knots=40"]),
    "sdab_N60": (None, "sdab", None, ["template.knots=60"]),
    "sdab_linear_tau2": (None, "sdab", None, ["constraints.tau2_max_ratio=0"]),
    "sdab_lift250_5starts": (
        None,
        "sdab",
        None,
        ["constraints.min_lift_mg=250", "solver.starts=5"],
    ),
    "sdab_beta": (None, "sdab", None, ["model.planform=beta"]),
    "sdab_beta_fixed": (None, "sdab", None, ["model.planform=beta", "fixed.rhat1=0.49"]),
    "sdab_rectangle": (None, "sdab", None, ["model.planform=rectangle"]),
    "sdab_blade_element": (None, "sdab", None, ["model.aero=blade-element"]),
    "sdab_dickinson": (None, "sdab", None, ["model.aero=dickinson1999"]),
    "sdab_limited_memory": (None, "sdab", None, ["solver.hessian=limited-memory"]),
    "sdab_perturb_all": (None, "sdab", None, ["solver.perturb=all"]),
}


def _notebook_cells(name: str, upto: str) -> str:
    """The code cells of ``notebooks/NAME.ipynb`` up to the first that contains ``upto``."""
    nb = json.loads((ROOT / "notebooks" / f"{name}.ipynb").read_text(encoding="utf-8"))
    out = []
    for cell in nb["cells"]:
        if cell["cell_type"] == "code":
            out.append("".join(cell["source"]))
            if upto in out[-1]:
                break
    return "\n".join(out)


def _python_case(name: str, backend: str):
    """(model, result) of a case written in Python: the notebooks' designs, examples/arm2link."""
    if name.startswith("notebook_"):
        code = _notebook_cells(name.removeprefix("notebook_"), "problem.solve(")
        code = code.replace("Structure(", f"Structure(backend={backend!r}, ", 1)
        env: dict = {}
        with contextlib.redirect_stdout(io.StringIO()):  # the cells print the design table
            exec(compile(code, name, "exec"), env)  # the notebook's own cells, as it runs them
        return env["model"], env["result"]
    import importlib.util

    from templatedesign.design.settings import Structure
    from templatedesign.design.solve import DesignProblem

    spec = importlib.util.spec_from_file_location("arm2link", ROOT / "examples" / "arm2link.py")
    arm = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(arm)
    model, tpl = arm.arm_model(), arm.swing_template()
    problem = DesignProblem(model, Structure(knots=tpl.knots, backend=backend))
    return model, arm.design(model, tpl, problem=problem)


#: cases written in Python (not configs)
PYTHON_CASES = ("notebook_sdab", "notebook_own_robot", "arm2link")


def build_case(name: str, backend: str):
    """The :class:`~templatedesign.config.files.Built` of case ``name`` with ``backend``."""
    from templatedesign.config.files import apply_overrides, build, load_config, validate

    config, preset, formulation, sets = CASES[name]
    raw = load_config(ROOT / config if config else None)
    if preset:
        raw["preset"] = preset
    if formulation:
        raw["formulation"] = formulation
    raw = apply_overrides(raw, [*sets, f"solver.backend={backend}"])
    return build(validate(raw, source=name), source=name)


def _solve(built):
    if built.points or built.scenarios:
        return built.solve_points()
    return built.solve()


def _params(result) -> dict:
    return dict(result.params) if hasattr(result, "params") else dict(result.hardware)


def compare(name: str, a: str, b: str) -> dict:
    """Solve case ``name`` with backends ``a`` and ``b``; the differences of their optima."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if name in PYTHON_CASES:
            (model, ra), (_m, rb) = _python_case(name, a), _python_case(name, b)
        else:
            ba, bb = build_case(name, a), build_case(name, b)
            ra, rb = _solve(ba), _solve(bb)
            model = ba.model
    pa, pb = _params(ra), _params(rb)
    dp = 0.0
    for k, v in pa.items():
        scale = max(abs(v), model.parameter(k).scale)
        dp = max(dp, abs(pb[k] - v) / scale)
    sa, sb = ra.solver, rb.solver
    oa, ob = sa["objective"], sb["objective"]
    return {
        "case": name,
        "ran": sb.get("backend"),
        "fallback": sb.get("fallback", ""),
        "objective_a": oa,
        "objective_b": ob,
        "objective_rel": abs(ob - oa) / max(abs(oa), 1e-300),
        "param_rel": dp,
        "success": [bool(ra.success), bool(rb.success)],
        "time_s": [sa["time_s"], sb["time_s"]],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--a", default="ipopt")
    ap.add_argument("--b", default="auto")
    ap.add_argument("--only", default="")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    names = [n for n in args.only.split(",") if n] or [*CASES, *PYTHON_CASES]
    rows = []
    for n in names:
        try:
            rows.append(compare(n, args.a, args.b))
        except Exception as exc:  # a case that cannot run is reported, not hidden
            rows.append({"case": n, "error": f"{type(exc).__name__}: {exc}"})
        if not args.json:
            r = rows[-1]
            if "error" in r:
                print(f"{n:22s} ERROR {r['error']}", flush=True)
            else:
                print(
                    f"{n:22s} {r['ran']:8s} fallback={r['fallback'] or '-':28s} "
                    f"obj_rel={r['objective_rel']:.1e} param_rel={r['param_rel']:.1e} "
                    f"ok={r['success']} t={r['time_s'][0]:.3f}/{r['time_s'][1]:.3f}s",
                    flush=True,
                )
    if args.json:
        print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
