"""Candidates for the structure-exploiting solve path, measured side by side.

Usage::

    python benchmarks/candidates.py [--json]

1. ``rootfinder``: the reduced-space NLP written in CasADi itself: the perturbation is the
   output of ``casadi.rootfinder("newton")`` on the underactuation rows, so IPOPT sees the design
   and the peak slack only (8 variables) and CasADi differentiates through the implicit function
   (exact Hessian). Cold SDAB solve: time, iterations, objective against the full-space IPOPT
   solve, and IPOPT's per-function time split.
2. ``barrier``: the reduced-space interior-point method of ``solver.backend = "reduced"`` with
   its barrier strategies (monotone; adaptive with several smallest centring factors) over seven
   SDAB/BigBee problems (the presets, 160 knots, the Fig. 4C corner, prescribed tau2/tau1):
   iterations and function evaluations (designs at which the perturbation was solved).
3. ``warm``: warm starts of the reduced path over a sequence of 20 SDAB designs (requested lift
   150-210 mg x k_phi 24-36 mN mm/rad, each warm-started from the one before, as a sweep's
   worker does), with several settings, against the IPOPT path's warm starts: total iterations.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

PROBLEMS = [
    {"preset": "sdab"},
    {"preset": "bigbee"},
    {"preset": "sdab", "template": {"knots": 160}},
    {"preset": "sdab", "model": {"k_phi": 160.0}, "constraints": {"tau2_max_ratio": 0.0}},
    {
        "preset": "sdab",
        "model": {"k_phi": 20.0},
        "constraints": {
            "min_lift_mg": 300.0,
            "density_min": 0.01,
            "tau2_max_ratio": 3.0,
            "tau2_min_ratio": 3.0,
        },
    },
    {
        "preset": "sdab",
        "model": {"k_phi": 90.0},
        "constraints": {"tau2_max_ratio": 1.5, "tau2_min_ratio": 1.5},
    },
    {
        "preset": "sdab",
        "model": {"k_phi": 160.0},
        "constraints": {"density_min": 0.01, "tau2_max_ratio": 1 / 3, "tau2_min_ratio": 1 / 3},
    },
]


def rootfinder_candidate(repeats: int = 3) -> dict:
    import casadi as ca

    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem

    built = build(validate({"preset": "sdab"}))
    problem = DesignProblem(built.model, replace(built.structure, backend="ipopt"))
    ref = problem.solve(built.spec, verify=False, evaluate_initial=False)
    st = problem.default_start(built.spec)
    nlp = st["nlp"]
    n_p, n_dy, n_s = nlp.n_p, nlp.n_dy, nlp.n_s
    x, th, G, J = nlp.nlp_sx["x"], nlp.nlp_sx["p"], nlp.nlp_sx["g"], nlp.nlp_sx["f"]
    ua = nlp.g_rows["underactuation"]
    rest = np.setdiff1d(np.arange(G.numel()), ua)
    dy, pz, s = x[n_p : n_p + n_dy], x[:n_p], x[n_p + n_dy :]
    res = ca.Function("res", [dy, ca.vertcat(pz, s, th)], [G[ua.tolist()]])
    rf = ca.rootfinder("rf", "newton", res, {"error_on_fail": True, "abstol": 1e-12})
    X, TH, D0 = ca.MX.sym("X", n_p + n_s), ca.MX.sym("TH", nlp.n_theta), ca.MX.sym("D0", n_dy)
    Dy = rf(D0, ca.vertcat(X[:n_p], X[n_p:], TH))
    f_rest = ca.Function("f_rest", [x, th], [J, G[rest.tolist()]])
    Jr, Gr = f_rest(ca.vertcat(X[:n_p], Dy, X[n_p:]), TH)
    lbx, ubx = st["lbx"], st["ubx"]
    t = time.perf_counter()
    solver = ca.nlpsol(
        "reduced_rootfinder",
        "ipopt",
        {"x": X, "p": ca.vertcat(TH, D0), "f": Jr, "g": ca.vertcat(Gr, Dy)},
        {**{k: v for k, v in nlp.ipopt_options.items()}, "print_time": False},
    )
    build_s = time.perf_counter() - t
    args = {
        "x0": np.concatenate([st["x0"][:n_p], st["x0"][n_p + n_dy :]]),
        "p": np.concatenate([st["theta"], np.zeros(n_dy)]),
        "lbx": np.concatenate([lbx[:n_p], lbx[n_p + n_dy :]]),
        "ubx": np.concatenate([ubx[:n_p], ubx[n_p + n_dy :]]),
        "lbg": np.concatenate([st["lbg"][rest], lbx[n_p : n_p + n_dy]]),
        "ubg": np.concatenate([st["ubg"][rest], ubx[n_p : n_p + n_dy]]),
    }
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        sol = solver(**args)
        times.append(time.perf_counter() - t)
    stats = solver.stats()
    walls = {k[len("t_wall_") :]: v for k, v in stats.items() if k.startswith("t_wall_nlp") and v}
    return {
        "build_s": build_s,
        "solve_s": float(np.median(times)),
        "iterations": int(stats["iter_count"]),
        "status": str(stats["return_status"]),
        "objective_rel_diff": abs(float(sol["f"]) / ref.solver["objective"] - 1),
        "function_time_s": walls,
        "ipopt_own_s": float(times[-1]) - sum(walls.values()),
        "full_space_ipopt_iterations": int(ref.solver["iterations"]),
    }


def barrier_candidates() -> dict:
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem
    from templatedesign.solvers.ipm import IPMOptions
    from templatedesign.solvers.reduced import ReducedSpace, solve_reduced

    variants = {"monotone": IPMOptions(mu_strategy="monotone")}
    for v in (0.0, 1e-3, 1e-2, 0.1):
        variants[f"adaptive, sigma_min {v:g}"] = IPMOptions(sigma_min=v)
    out: dict = {k: {"iterations": [], "evaluations": [], "success": 0} for k in variants}
    for cfg in PROBLEMS:
        built = build(validate(cfg))
        problem = DesignProblem(built.model, built.structure)
        st = problem.default_start(built.spec)
        space = ReducedSpace(st["nlp"])
        for name, opts in variants.items():
            r = solve_reduced(
                st["nlp"],
                st["x0"],
                st["theta"],
                st["lbx"],
                st["ubx"],
                st["lbg"],
                st["ubg"],
                options=opts,
                space=space,
            )
            out[name]["iterations"].append(r.iterations)
            out[name]["evaluations"].append(r.details["evaluations"])
            out[name]["success"] += int(r.success)
    for v in out.values():
        v["iterations_total"] = int(sum(v["iterations"]))
        v["evaluations_total"] = int(sum(v["evaluations"]))
    return out


def warm_candidates() -> dict:
    from dataclasses import replace

    import templatedesign.solvers.reduced as reduced
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem
    from templatedesign.solvers.ipm import IPMOptions

    b0 = build(validate({"preset": "sdab"}))
    seq = [(lift, k) for lift in np.linspace(150, 210, 4) for k in np.linspace(24, 36, 5)]
    specs = [
        replace(
            b0.spec,
            data={**dict(b0.spec.data), "min_lift_mg": float(lift)},
            constants={**dict(b0.spec.constants), "k_phi": float(k)},
        )
        for lift, k in seq
    ]

    def total(problem):
        its = [problem.solve(s, verify=False, evaluate_initial=False, warm=True) for s in specs]
        return int(sum(r.solver["iterations"] for r in its[1:])), [
            r.solver["backend"] for r in its
        ].count("reduced")

    out = {"ipopt": total(DesignProblem(b0.model, replace(b0.structure, backend="ipopt")))[0]}
    settings = {
        "default pushes (1e-2)": IPMOptions(),
        "IPOPT path's warm pushes (mu_init 1e-4, bound_push 1e-5)": IPMOptions(
            mu_init=1e-4, bound_push=1e-5
        ),
        "bound_push 1e-3": IPMOptions(bound_push=1e-3),
        "monotone, mu_init 1e-3": IPMOptions(mu_strategy="monotone", mu_init=1e-3),
    }
    for name, opts in settings.items():
        problem = DesignProblem(b0.model, replace(b0.structure, backend="reduced"))
        problem.backend = reduced.ReducedBackend(warm_options=opts)
        its, own = total(problem)
        out[name] = {"iterations": its, "solved_by_the_reduced_path": own}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        doc = {
            "rootfinder": rootfinder_candidate(),
            "barrier": barrier_candidates(),
            "warm": warm_candidates(),
        }
    text = json.dumps(doc, indent=2, default=float)
    print(text, file=sys.stderr)
    if args.json:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
