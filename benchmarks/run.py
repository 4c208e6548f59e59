"""Speed benchmarks of the SDAB design problem against the alternatives.

Usage::

    python benchmarks/run.py            # table on stdout
    python benchmarks/run.py --json     # one JSON document on stdout (table on stderr)
    python benchmarks/run.py --quick    # fewer repetitions and a smaller sweep

Everything is measured in this process (except the build times, which need fresh interpreters,
and the sweep, which uses worker processes), alternating between our solve and the baselines so
that load from other processes on the machine affects both alike. Reported figures are medians.

Keys of the JSON document:

``solve_median_s``
    Median wall time of warm solves, ``DesignProblem.solve(spec, verify=False,
    evaluate_initial=False, warm=True)``, of the SDAB design (N = 80, exact Hessian) after the
    solver is built: each starts from the solution (and multipliers) of a neighbouring design
    (175 mg requested instead of 180 mg), as every case of a sweep does.
``solve_cold_median_s``
    The same from the default start (the reference design), as the baselines below start.
``build_cold_s``, ``build_cached_s``
    Model derivation + solver construction in a fresh interpreter, with an empty and with a
    populated on-disk cache (imports excluded; ``import_s`` reports them). The cold build
    includes compiling the NLP's derivative functions to C (once per model and structure);
    ``compiled_nlp`` says whether the cached build loaded them.
``vs_limited_memory``, ``objective_gap_limited_memory``
    Median time of IPOPT with a limited-memory Hessian (the authors' setting, same code path
    otherwise) over ours, and its relative objective gap (positive: ours is lower).
``vs_slsqp``, ``objective_gap_slsqp`` (and ``vs_trust_constr``, ``objective_gap_trust_constr``)
    The same for ``scipy.optimize.minimize`` on the same NLP (same scaled variables, bounds,
    constraints, objective and start) with CasADi-computed gradients and Jacobians (and, for
    trust-constr, exact Hessians).
``sweep_designs_per_s``
    Throughput of a 200-design sweep (min lift x k_phi) on 2 worker processes, each design
    verified by simulation, worker start-up and solver construction included (with the on-disk
    cache of compiled functions as the solve benchmarks above leave it, i.e. as on any run after
    a model's first).
``sweep_designs_per_s_batched`` (and the other ``sweep_*_batched`` keys)
    The same sweep started cold, in batches of 128 cases (``run_sweep(warm=False, batch=128)``;
    ``benchmarks/sweep_overhead.py`` measures the sweep's overhead per part).
``batched_agreement_max_rel``, ``batched_speedup`` and the other ``batched_*`` keys
    Batched reduced-space solves of the Fig. 4C designs against the unbatched reduced path in
    the same process: agreement, time per design at B = 16, 64, 128, where the time goes
    (``benchmarks/batched.py``, whose docstring defines them).
``fig4c_wall_s``, ``fig4c_today_s``, ``fig4c_speedup``, ``sweep_success_batched``, ``fig4c_*``
    The Fig. 4C reproduction's sweep (1600 designs, cold starts, verified, 2 workers) batched
    on the reduced path against today's path (IPOPT, one case at a time) in the same run
    (``benchmarks/fig4c_batched.py``, whose docstring defines them).
``simulate_cycle_s``
    Median time of one verification (periodic steady state + metrics) of the SDAB design.
``verify_batched_per_design_s``, ``verify_batch_speedup`` and the other ``verify_batch_*`` keys
    Batched verification (``verify_designs``, batches of 16, 64 and 128 Fig. 4C designs) against
    ``verify_design`` one design at a time over the same designs, its time split and agreement
    (``benchmarks/verify_batch.py``, whose docstring defines them; its ``simulate_cycle_s``, over
    those designs, is ``verify_batch_serial_per_design_s`` here).
    ``verify_batch_vs_simulate_cycle`` is ``simulate_cycle_s`` (the SDAB design) over
    ``verify_batched_per_design_s``.
``sweep_designs_per_s_fast`` (and the other ``sweep_*_fast`` keys)
    The same sweep with ``solver.backend = "reduced"``.
``speedup_vs_ipopt``, ``fast_vs_limited_memory``, ``speedup_warm_vs_ipopt``, ``fast_*``
    The reduced-space path against the IPOPT paths, cold and warm, and where its time goes
    (``benchmarks/fast_path.py``, whose docstring defines them).
``sweep_agreement_max_rel``, ``sweep_success_fast``, ``sweep_success_ipopt``, ...
    Fig. 4C's sweep on both paths: largest relative objective difference, successes
    (``benchmarks/backend_sweep.py``).
``scaling``, ``slope_ipopt``, ``slope_reduced``
    Cold solve time against knots N = 40 ... 640 for both paths, and the log-log slope
    (``benchmarks/scaling.py``).
``exact_vs_limited_memory_sweep`` and the other ``hard_sweep_*`` keys
    Fig. 4C's sweep (1600 designs; 18 with ``--quick``) with the exact and with the
    limited-memory Hessian, 2 workers, cold starts, each verified: wall time limited-memory /
    exact, successes, verified designs, iterations, iteration-limit cases, objective agreement
    and a per-region breakdown (``benchmarks/hard_sweep.py``, whose docstring defines them).
``notebook_animation_s``, ``jshtml_animation_s``, ``jshtml_vs_notebook_animation``, ...
    The SDAB motion as a notebook plays it: ``result.animation()`` against matplotlib's
    ``result.animate().to_jshtml()`` in the same run, time and size of the HTML
    (``benchmarks/animation.py``, whose docstring defines them).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

TARGETS = {
    "solve_median_s": ("<=", 0.020),
    "build_cached_s": ("<=", 0.5),
    "vs_limited_memory": (">=", 3.0),
    "vs_slsqp": (">=", 20.0),
    "objective_gap_limited_memory": ("gap", 1e-6),
    "objective_gap_slsqp": ("gap", 1e-6),
    "sweep_designs_per_s": (">=", 150.0),
    "speedup_vs_ipopt": (">=", 4.0),
    "fast_vs_limited_memory": (">=", 3.0),
    "sweep_agreement_max_rel": ("<=", 1e-6),
    "sweep_success_fast": (">=key", "sweep_success_ipopt"),
    "simulate_cycle_s": ("<=", 0.05),
    "verify_batch_speedup": (">=", 4.0),
    "verify_batch_vs_simulate_cycle": (">=", 4.0),
    "sweep_designs_per_s_batched": (">=", 150.0),
    "batched_agreement_max_rel": ("<=", 1e-9),
    "fig4c_wall_s": ("<=", 12.0),
    "fig4c_speedup": (">=", 3.0),
    "sweep_success_batched": (">=key", "fig4c_success_today"),
    "multipoint_4_vs_1_solve": ("<=", 5.0),
    "multipoint_4_vs_1_build": ("<=", 2.0),
    "exact_vs_limited_memory_sweep": (">=", 2.0),
    "notebook_animation_s": ("<=", 10.0),
}

_BUILD_SNIPPET = r"""
import json, sys, time
t0 = time.perf_counter()
from templatedesign.config import build, validate
from templatedesign.models import flapping_wing
from templatedesign.design.solve import DesignProblem
t1 = time.perf_counter()
structure = build(validate({"preset": "sdab"})).structure
t2 = time.perf_counter()
model = flapping_wing("sdab")
problem = DesignProblem(model, structure)
t3 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "build_s": t3 - t2,
                  "compiled": getattr(problem.nlp, "compiled", None)}))
"""


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _median(xs) -> float:
    return float(statistics.median(xs))


def _rel_gap(f: float, ours: float) -> float:
    """(f - ours) / |ours|: positive when ours is lower."""
    return float((f - ours) / max(abs(ours), 1e-12))


# ---------------------------------------------------------------------------------------- build
def bench_build(repeats: int) -> dict:
    """Cold and cached build in fresh interpreters (own cache directory)."""
    env = dict(os.environ)
    with tempfile.TemporaryDirectory(prefix="templatedesign-bench-") as tmp:
        env["TEMPLATEDESIGN_CACHE"] = tmp
        env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")

        def once() -> dict:
            out = subprocess.run(
                [sys.executable, "-c", _BUILD_SNIPPET],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            return json.loads(out.stdout.strip().splitlines()[-1])

        cold = once()
        cached = [once() for _ in range(repeats)]
    return {
        "build_cold_s": cold["build_s"],
        "build_cached_s": _median(c["build_s"] for c in cached),
        "import_s": _median(c["import_s"] for c in cached),
        "compiled_nlp": cached[-1]["compiled"],
    }


# ---------------------------------------------------------------------------------------- scipy
class ScipyNLP:
    """The design NLP as scipy callables (CasADi gradients, Jacobians and Hessians)."""

    def __init__(self, nlp, th, lbx, ubx, lbg, ubg):
        import casadi as ca

        d = nlp.nlp_sx
        x, p, f, g = d["x"], d["p"], d["f"], d["g"]
        lam_f = ca.SX.sym("lam_f")
        lam_g = ca.SX.sym("lam_g", g.numel())
        self._fg = ca.Function("fg", [x, p], [f, ca.gradient(f, x)])
        self._g = ca.Function("g", [x, p], [g])
        self._jg = ca.Function("jg", [x, p], [ca.jacobian(g, x)])
        self._hf = ca.Function("hf", [x, p], [ca.hessian(f, x)[0]])
        self._hg = ca.Function("hg", [x, p, lam_g], [ca.hessian(ca.dot(lam_g, g), x)[0]])
        del lam_f
        self.th = th
        self.eq = np.flatnonzero(lbg == ubg)
        self.lo = np.flatnonzero((lbg != ubg) & np.isfinite(lbg))
        self.up = np.flatnonzero((lbg != ubg) & np.isfinite(ubg))
        self.lbg, self.ubg = lbg, ubg
        self.bounds = [
            (None if not np.isfinite(a) else a, None if not np.isfinite(b) else b)
            for a, b in zip(lbx, ubx, strict=True)
        ]
        self.lbx, self.ubx = lbx, ubx

    def fun(self, x):
        f, gr = self._fg(x, self.th)
        return float(f), np.array(gr).ravel()

    def g(self, x):
        return np.array(self._g(x, self.th)).ravel()

    def jac(self, x):
        return np.array(self._jg(x, self.th))

    def slsqp_constraints(self):
        def eq(x):
            return self.g(x)[self.eq] - self.lbg[self.eq]

        def eq_jac(x):
            return self.jac(x)[self.eq]

        def ineq(x):
            gx = self.g(x)
            return np.concatenate(
                [gx[self.lo] - self.lbg[self.lo], self.ubg[self.up] - gx[self.up]]
            )

        def ineq_jac(x):
            J = self.jac(x)
            return np.vstack([J[self.lo], -J[self.up]])

        return [
            {"type": "eq", "fun": eq, "jac": eq_jac},
            {"type": "ineq", "fun": ineq, "jac": ineq_jac},
        ]

    def violation(self, x) -> float:
        gx = self.g(x)
        v = np.maximum(self.lbg - gx, 0) + np.maximum(gx - self.ubg, 0)
        vx = np.maximum(self.lbx - x, 0) + np.maximum(x - self.ubx, 0)
        return float(max(np.max(v), np.max(vx)))

    def slsqp(self, x0):
        from scipy.optimize import minimize

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return minimize(
                self.fun,
                x0,
                jac=True,
                method="SLSQP",
                bounds=self.bounds,
                constraints=self.slsqp_constraints(),
                options={"maxiter": 2000, "ftol": 1e-12},
            )

    def trust_constr(self, x0, maxiter: int):
        from scipy.optimize import Bounds, NonlinearConstraint, minimize

        lbg = np.where(np.isfinite(self.lbg), self.lbg, -np.inf)
        ubg = np.where(np.isfinite(self.ubg), self.ubg, np.inf)
        con = NonlinearConstraint(
            self.g,
            lbg,
            ubg,
            jac=self.jac,
            hess=lambda x, v: np.array(self._hg(x, self.th, v)),
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return minimize(
                self.fun,
                x0,
                jac=True,
                hess=lambda x: np.array(self._hf(x, self.th)),
                method="trust-constr",
                bounds=Bounds(self.lbx, self.ubx),
                constraints=[con],
                options={"maxiter": maxiter, "gtol": 1e-8, "xtol": 1e-12},
            )


# ---------------------------------------------------------------------------------------- solve
def _setup():
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem

    built = build(validate({"preset": "sdab"}))
    return built, DesignProblem


def _default_start(problem, spec):
    """NLP, decision vector, theta and bounds of the default start (what solve() uses, cold)."""
    s = problem.default_start(spec)
    return s["nlp"], s["x0"], s["theta"], s["lbx"], s["ubx"], s["lbg"], s["ubg"]


def bench_solve(repeats: int, scipy_repeats: int, trust_constr: bool) -> tuple[dict, object]:
    built, DesignProblem = _setup()
    model, structure, spec = built.model, built.structure, built.spec
    ours = DesignProblem(model, structure)
    lm = DesignProblem(model, replace(structure, hessian="limited-memory"))

    def solve(problem, s=spec, warm=False):
        t = time.perf_counter()
        r = problem.solve(s, verify=False, evaluate_initial=False, warm=warm)
        return time.perf_counter() - t, r

    for p in (ours, lm):  # first calls (lazy loading)
        solve(p)
    nlp, x0, th, lbx, ubx, lbg, ubg = _default_start(ours, spec)
    sp = ScipyNLP(nlp, th, lbx, ubx, lbg, ubg)

    t_ours, t_lm, t_slsqp, t_ipopt = [], [], [], []
    r_ours = r_lm = slsqp = None
    scipy_every = max(1, repeats // max(scipy_repeats, 1))
    for i in range(repeats):
        dt, r_ours = solve(ours)
        t_ours.append(dt)
        t_ipopt.append(r_ours.solver["time_s"])
        dt, r_lm = solve(lm)
        t_lm.append(dt)
        if i % scipy_every == 0 and len(t_slsqp) < scipy_repeats:
            t = time.perf_counter()
            slsqp = sp.slsqp(x0)
            t_slsqp.append(time.perf_counter() - t)
    f_ours = r_ours.solver["objective"]
    out = {
        "solve_cold_median_s": _median(t_ours),
        "solve_ipopt_median_s": _median(t_ipopt),
        "solve_iterations": r_ours.solver["iterations"],
        "objective": f_ours,
        "limited_memory_median_s": _median(t_lm),
        "limited_memory_iterations": r_lm.solver["iterations"],
        "vs_limited_memory": _median(t_lm) / _median(t_ours),
        "objective_gap_limited_memory": _rel_gap(r_lm.solver["objective"], f_ours),
        "slsqp_median_s": _median(t_slsqp),
        "slsqp_success": bool(slsqp.success),
        "slsqp_iterations": int(slsqp.nit),
        "slsqp_max_violation": sp.violation(slsqp.x),
        "vs_slsqp": _median(t_slsqp) / _median(t_ours),
        "objective_gap_slsqp": _rel_gap(float(slsqp.fun), f_ours),
    }
    if trust_constr:
        t = time.perf_counter()
        tc = sp.trust_constr(x0, maxiter=3000)
        dt = time.perf_counter() - t
        viol = sp.violation(tc.x)
        conv = bool(tc.status in (1, 2) and viol <= 1e-6)
        out.update(
            trust_constr_s=dt,
            trust_constr_converged=conv,
            trust_constr_status=int(tc.status),
            trust_constr_iterations=int(tc.nit),
            trust_constr_max_violation=viol,
            vs_trust_constr=dt / _median(t_ours),
            objective_gap_trust_constr=_rel_gap(float(tc.fun), f_ours),
        )

    # warm solves: a neighbouring design first, then this one warm-started from it
    nearby = replace(spec, data={**dict(spec.data), "min_lift_mg": 175.0})
    t_warm = []
    for _ in range(repeats):
        solve(ours, nearby)
        dt, r = solve(ours, spec, warm=True)
        t_warm.append(dt)
    out["solve_median_s"] = _median(t_warm)
    out["solve_warm_iterations"] = r.solver["iterations"]
    out["objective_gap_warm"] = _rel_gap(r.solver["objective"], f_ours)
    out["profile"] = profile_solve(ours, spec)
    return out, (model, r_ours)


def profile_solve(problem, spec) -> dict:
    """Where one solve's time goes: NLP function evaluations, IPOPT itself, Python (a solve on
    IPOPT; the reduced path's own profile is ``fast_profile``, ``benchmarks/fast_path.py``)."""
    t = time.perf_counter()
    r = problem.solve(spec, verify=False, evaluate_initial=False)
    total = time.perf_counter() - t
    if r.solver["backend"] != "ipopt":
        return {
            "total_s": total,
            "backend": r.solver["backend"],
            "iterations": r.solver["iterations"],
        }
    st = problem.prepare(spec).nlp.solver.stats()  # the NLP the spec was solved with
    evals = {k[len("t_wall_") :]: v for k, v in st.items() if k.startswith("t_wall_nlp") and v}
    calls = {k[len("n_call_") :]: v for k, v in st.items() if k.startswith("n_call_nlp") and v}
    t_solver = float(st.get("t_wall_total", r.solver["time_s"]))
    t_evals = float(sum(evals.values()))
    return {
        "total_s": total,
        "solver_s": t_solver,
        "function_evaluations_s": t_evals,
        "ipopt_internal_s": t_solver - t_evals,
        "python_s": total - t_solver,
        "evaluations_s": evals,
        "calls": calls,
        "iterations": r.solver["iterations"],
    }


# ---------------------------------------------------------------------------------------- simulate
def bench_simulate(model, result, repeats: int) -> dict:
    from templatedesign.verify.verification import verify_design

    verify_design(model, result)  # first call builds the period map
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        v = verify_design(model, result)
        ts.append(time.perf_counter() - t)
    return {
        "simulate_cycle_s": _median(ts),
        "verification_ok": bool(v.ok),
        "verification_errors": v.relative_errors,
    }


# ---------------------------------------------------------------------------------------- sweep
def _sweep_grid(n: int) -> dict:
    n_k = 10 if n >= 100 else 5
    n_l = max(1, n // n_k)
    return {
        "constraints.min_lift_mg": [float(v) for v in np.linspace(150.0, 210.0, n_l)],
        "model.k_phi": [float(v) for v in np.linspace(24.0, 36.0, n_k)],
    }


def bench_sweep(
    n: int, workers: int, solver: dict | None = None, *, warm: bool = True, batch: int = 1
) -> dict:
    grid = _sweep_grid(n)
    total = len(grid["constraints.min_lift_mg"]) * len(grid["model.k_phi"])
    try:
        from templatedesign.sweep import run_sweep
    except ImportError:
        run_sweep = None
    if run_sweep is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t = time.perf_counter()
            base = {"preset": "sdab", **({"solver": solver} if solver else {})}
            extra = {"warm": False, "batch": batch} if batch > 1 or not warm else {}
            res = run_sweep(base, grid=grid, workers=workers, **extra)
            wall = time.perf_counter() - t
        tab = res.table
        ok = int(tab["ok"].sum()) if "ok" in tab else -1

        def med(col):
            return float(tab[col].median()) if col in tab else float("nan")

        return {
            "sweep_designs_per_s": total / wall,
            "sweep_designs": total,
            "sweep_workers": res.workers,
            "sweep_wall_s": wall,
            "sweep_ok": ok,
            "sweep_engine": "templatedesign.sweep.run_sweep",
            "sweep_median_solve_s": med("time.solve_s"),
            "sweep_median_verify_s": med("time.verify_s"),
            "sweep_median_case_s": med("time.total_s"),
            "sweep_median_iterations": med("iterations"),
        }
    return _own_sweep(grid, workers)


def _own_case_chunk(cases):
    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.solve import DesignProblem

    built = build(validate({"preset": "sdab"}))
    problem = DesignProblem(built.model, built.structure)
    ok = 0
    for lift, k_phi in cases:
        spec = replace(
            built.spec,
            data={**dict(built.spec.data), "min_lift_mg": lift},
            constants={**dict(built.spec.constants), "k_phi": k_phi},
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = problem.solve(spec, warm=True, verify=True, evaluate_initial=False)
        ok += int(r.ok)
    return ok


def _own_sweep(grid, workers):
    from concurrent.futures import ProcessPoolExecutor

    cases = [(a, b) for a in grid["constraints.min_lift_mg"] for b in grid["model.k_phi"]]
    chunks = [cases[i::workers] for i in range(workers)]
    t = time.perf_counter()
    with ProcessPoolExecutor(workers) as ex:
        ok = sum(ex.map(_own_case_chunk, chunks))
    wall = time.perf_counter() - t
    return {
        "sweep_designs_per_s": len(cases) / wall,
        "sweep_designs": len(cases),
        "sweep_workers": workers,
        "sweep_wall_s": wall,
        "sweep_ok": ok,
        "sweep_engine": "benchmarks loop over DesignProblem.solve",
    }


# ---------------------------------------------------------------------------------------- report
def machine() -> dict:
    from templatedesign.design.results import versions

    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }
    try:
        import scipy

        v = dict(versions())
        v["scipy"] = scipy.__version__
    except ImportError:
        v = dict(versions())
    return {"versions": v, "machine": info}


def bench_multipoint(repeats: int) -> dict:
    """Four SDAB operating points against one: solve time and build time (same process)."""
    from dataclasses import replace

    from templatedesign.config.files import build
    from templatedesign.config.schema import validate
    from templatedesign.design.multipoint import MultiPointProblem, OperatingPoint

    built = build(validate({"preset": "sdab"}))
    problem = built.problem()
    specs = [
        replace(built.spec, data={**built.spec.data, "min_lift_mg": lift})
        for lift in (180.0, 200.0, 220.0, 240.0)
    ]
    out = {}
    times: dict[int, list[float]] = {1: [], 4: []}
    builds = {}
    for n in (1, 4):
        mp = MultiPointProblem(problem)
        pts = [OperatingPoint(f"p{i}", specs[i]) for i in range(n)]
        t = time.perf_counter()
        r = mp.solve(pts, verify=False, evaluate_initial=False)  # first call: builds the solver
        builds[n] = time.perf_counter() - t - r.solver["time_s"]
        for _ in range(repeats):
            r = mp.solve(pts, verify=False, evaluate_initial=False)
            times[n].append(r.solver["time_s"])
        out[f"multipoint_{n}_iterations"] = r.solver["iterations"]
        out[f"multipoint_{n}_solve_s"] = _median(times[n])
        out[f"multipoint_{n}_build_s"] = builds[n]
        out[f"multipoint_{n}_success"] = bool(r.success)
    out["multipoint_4_vs_1_solve"] = out["multipoint_4_solve_s"] / out["multipoint_1_solve_s"]
    out["multipoint_4_vs_1_build"] = out["multipoint_4_build_s"] / out["multipoint_1_build_s"]
    # a case as the CLI and a sweep's worker solve it, again and again on one problem
    # (``Built.solve_points``, its composed solver kept with the problem) against the baseline
    # of a MultiPointProblem made afresh per call (the composed solver built every time)
    hover_climb = {
        "preset": "sdab",
        "operating_points": [
            {"name": "hover", "constraints.min_lift_mg": 180.0},
            {"name": "climb", "constraints.min_lift_mg": 240.0},
        ],
    }
    two = build(validate(hover_climb))
    kept = two.problem()
    fresh = two.problem()
    fresh.multipoint = lambda: MultiPointProblem(fresh)  # the baseline
    walls: dict[str, list[float]] = {"now": [], "baseline": []}
    for _ in range(repeats + 1):
        for key, pb in (("now", kept), ("baseline", fresh)):
            t = time.perf_counter()
            two.solve_points(pb, verify=False, evaluate_initial=False)
            walls[key].append(time.perf_counter() - t)
    now, before = _median(walls["now"][1:]), _median(walls["baseline"][1:])
    out["multipoint_case_s"], out["multipoint_case_baseline_s"] = now, before
    out["multipoint_case_speedup"] = before / now
    return out


def check_targets(doc: dict) -> dict:
    out = {}
    for key, (op, lim) in TARGETS.items():
        v = doc.get(key)
        if v is None or (isinstance(v, float) and not np.isfinite(v)):
            out[key] = False
        elif op == "<=":
            out[key] = v <= lim
        elif op == ">=":
            out[key] = v >= lim
        elif op == ">=key":
            out[key] = doc.get(lim) is not None and v >= doc[lim]
        else:  # objective gap: within lim or ours better
            out[key] = v >= -lim
    return out


def table(doc: dict) -> str:
    rows = [
        ("solve_median_s", "SDAB solve, warm start [s]", "<= 0.020"),
        ("solve_cold_median_s", "SDAB solve, default start [s]", ""),
        ("build_cold_s", "build, empty cache [s]", ""),
        ("build_cached_s", "build, cached [s]", "<= 0.5"),
        ("vs_limited_memory", "limited-memory IPOPT / ours", ">= 3"),
        ("objective_gap_limited_memory", "  objective gap", "<= 1e-6"),
        ("vs_slsqp", "scipy SLSQP / ours", ">= 20"),
        ("objective_gap_slsqp", "  objective gap", "<= 1e-6"),
        ("vs_trust_constr", "scipy trust-constr / ours", ""),
        ("objective_gap_trust_constr", "  objective gap", ""),
        ("sweep_designs_per_s", "sweep, verified designs/s", ">= 150"),
        ("sweep_designs_per_s_batched", "  cold, in batches of 64", ">= 150"),
        ("fig4c_wall_s", "Fig. 4C sweep, batched [s]", "<= 12"),
        ("fig4c_today_s", "  today's path (IPOPT, one by one) [s]", ""),
        ("fig4c_speedup", "  today's / batched", ">= 3"),
        ("sweep_success_batched", "  solved, batched", ">= today"),
        ("fig4c_success_today", "  solved, today's path", ""),
        ("batched_agreement_max_rel", "batched vs unbatched reduced, max rel", "<= 1e-9"),
        ("unbatched_per_design_s", "  unbatched reduced solve, per design [s]", ""),
        ("speedup_vs_ipopt", "IPOPT path / reduced path, cold", ">= 4"),
        ("fast_vs_limited_memory", "limited-memory IPOPT / reduced", ">= 3"),
        ("speedup_warm_vs_ipopt", "IPOPT path / reduced path, warm", ""),
        ("sweep_agreement_max_rel", "Fig. 4C, reduced vs IPOPT optima", "<= 1e-6"),
        ("sweep_success_fast", "Fig. 4C, solved by the reduced path", ">= IPOPT"),
        ("sweep_success_ipopt", "Fig. 4C, solved by IPOPT", ""),
        ("slope_reduced", "time ~ N^k, reduced path: k", ""),
        ("slope_ipopt", "time ~ N^k, IPOPT path: k", ""),
        ("multipoint_4_vs_1_solve", "4 operating points / 1, solve", "<= 5"),
        ("multipoint_4_vs_1_build", "4 operating points / 1, build", "<= 2"),
        ("multipoint_case_speedup", "2 operating points again, before / now", ""),
        ("simulate_cycle_s", "verification (steady state) [s]", "<= 0.05"),
        ("verify_batched_per_design_s", "  batched, per design (128) [s]", ""),
        ("verify_batch_speedup", "  verify_design / batched", ">= 4"),
        ("verify_batch_vs_simulate_cycle", "  simulate_cycle_s / batched", ">= 4"),
        ("verify_batch_agreement_max_rel", "  agreement, max rel", ""),
        ("exact_vs_limited_memory_sweep", "hard sweep, limited-memory / ours", ">= 2"),
        ("notebook_animation_s", "notebook animation, SDAB [s]", "<= 10"),
        ("jshtml_animation_s", "  to_jshtml of the same [s]", ""),
        ("notebook_animation_bytes", "  its HTML [bytes]", ""),
        ("jshtml_animation_bytes", "  to_jshtml's HTML [bytes]", ""),
    ]
    ok = doc.get("targets_met", {})
    lines = [f"{'figure':36s} {'value':>12s}  {'target':10s} met"]
    for key, label, target in rows:
        if key not in doc:
            continue
        v = doc[key]
        mark = {True: "yes", False: "NO"}.get(ok.get(key), "")
        lines.append(f"{label:36s} {v:12.4g}  {target:10s} {mark}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, smaller sweep")
    ap.add_argument(
        "--skip",
        default="",
        help="comma-separated parts to skip: "
        "fast,verifybatch,batched,fig4c,build,multipoint,sweep,hardsweep,backendsweep,scaling,"
        "animation",
    )
    args = ap.parse_args(argv)
    skip = set(filter(None, args.skip.split(",")))
    repeats = 8 if args.quick else 25
    doc: dict = {"quick": bool(args.quick)}
    doc.update(machine())
    t0 = time.perf_counter()
    _log("solve benchmarks ...")
    solve_doc, (model, result) = bench_solve(
        repeats, scipy_repeats=1 if args.quick else 3, trust_constr=not args.quick
    )
    doc.update(solve_doc)
    if "fast" not in skip:
        from fast_path import bench_fast_solve

        _log("reduced-space path against IPOPT ...")
        doc.update(bench_fast_solve(repeats))
    _log("verification benchmark ...")
    doc.update(bench_simulate(model, result, 5 if args.quick else 15))
    if "verifybatch" not in skip:
        from verify_batch import bench as bench_verify_batch

        _log("batched verification against verify_design ...")
        batch = bench_verify_batch(quick=args.quick)
        # verify_design over the same Fig. 4C designs (``simulate_cycle_s`` is the SDAB design's)
        batch["verify_batch_serial_per_design_s"] = batch.pop("simulate_cycle_s")
        doc.update(batch)
        doc["verify_batch_vs_simulate_cycle"] = (
            doc["simulate_cycle_s"] / batch["verify_batched_per_design_s"]
        )
    if "batched" not in skip:
        from batched import bench_batched

        _log("batched reduced-space solves against the unbatched ones ...")
        doc.update(bench_batched(quick=args.quick))
    if "build" not in skip:
        _log("build benchmarks ...")
        doc.update(bench_build(2 if args.quick else 3))
    if "multipoint" not in skip:
        _log("multi-point benchmark ...")
        doc.update(bench_multipoint(3 if args.quick else 10))
    if "sweep" not in skip:
        _log("sweep benchmark ...")
        doc.update(bench_sweep(40 if args.quick else 200, 2))
        if "fast" not in skip:
            fast = bench_sweep(40 if args.quick else 200, 2, {"backend": "reduced"})
            doc.update({f"{k}_fast": v for k, v in fast.items()})
        batched = bench_sweep(40 if args.quick else 200, 2, warm=False, batch=128)
        doc.update({f"{k}_batched": v for k, v in batched.items()})
    if "hardsweep" not in skip:
        from hard_sweep import bench_hard_sweep

        _log("hard sweep benchmark (exact and limited-memory Hessian) ...")
        doc.update(bench_hard_sweep(quick=args.quick, workers=2))
    if "backendsweep" not in skip:
        from backend_sweep import bench_backend_sweep

        _log("Fig. 4C sweep, reduced-space path against IPOPT ...")
        doc.update(bench_backend_sweep(quick=args.quick, workers=2))
    if "fig4c" not in skip:
        from fig4c_batched import bench as bench_fig4c

        _log("Fig. 4C sweep, batched against today's path ...")
        fig = bench_fig4c(quick=args.quick, workers=2)
        fig["fig4c_success_today"] = fig.pop("sweep_success_ipopt")
        doc.update(fig)
    if "scaling" not in skip:
        from scaling import measure, slope

        _log("solve time against knots ...")
        knots = (40, 80, 160) if args.quick else (40, 80, 160, 320, 640)
        rows = [measure(k, 3 if args.quick else 5) for k in knots]
        doc["scaling"] = rows
        doc["slope_ipopt"] = slope(rows, "ipopt_s")
        doc["slope_reduced"] = slope(rows, "reduced_s")
    if "animation" not in skip:
        from animation import bench_animation, sdab_result

        _log("notebook animation against to_jshtml ...")
        doc.update(bench_animation(sdab_result(), 1 if args.quick else 3))
    doc["benchmark_wall_s"] = time.perf_counter() - t0
    doc["targets_met"] = check_targets(doc)
    _log(table(doc))
    if args.json:
        print(json.dumps(doc, indent=2, default=float))
    else:
        print(table(doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
