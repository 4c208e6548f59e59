"""The reduced Hessian from projected directions against today's, on the reduced path.

Usage::

    python benchmarks/projected_hessian.py [--case sdab] [--repeats 15] [--json]

The reduced path needs ``[I; Z]' H [I; Z]`` (H the Hessian of the Lagrangian, ``Z = dDelta/dr``,
n_r = 8 directions for the SDAB). Three ways, each compiled to C:

``full``
    Today's: ``hess_lag`` (the knotwise Hessian of the Lagrangian, upper triangle), gathered
    into SciPy sparse matrices and multiplied by ``[I; Z]`` (``ReducedSpace.hessian``).
``forward_over_reverse``
    ``KnotSeparable.projected_hessian``: per knot the reverse gradient of the Lagrangian
    differentiated forward along the knot's rows of ``[I; Z]``; H never formed.
``direct``
    The projection written after ``hess_lag``'s own graph in one compiled function (no SciPy).

Keys (per way): ``max_abs_diff`` against ``full`` over a few points (with ``scale``, the largest
entry), ``eval_us`` (median time of one reduced Hessian, the adjoint solve included),
``solve_median_s`` (median cold solve, verify off), ``objective_rel`` (against ``full``'s) and
``derive_compile_s``.
"""

from __future__ import annotations

import argparse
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


def _functions(nlp, n_r: int) -> dict:
    import casadi as ca

    from templatedesign.lumped.cache import compiled_external

    K = nlp.knotwise
    out = {}
    t = time.perf_counter()
    F = K.projected_hessian(n_r)
    c = compiled_external(f"projhess-for-{nlp.model.name}", [F])
    out["forward_over_reverse"] = (c[F.name()] if c else F, time.perf_counter() - t)
    t = time.perf_counter()
    x, p = ca.MX.sym("x", nlp.n_x), ca.MX.sym("p", nlp.n_theta)
    s, L, V = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", K.n_g), ca.MX.sym("V", nlp.n_x, n_r)
    Ht = K.functions(hessian=True)["hess_lag"](x, p, s, L)
    H = Ht + Ht.T - ca.diag(ca.diag(Ht))
    D = ca.Function("nlp_projected_hess_direct", [x, p, s, L, V], [V.T @ (H @ V)])
    c = compiled_external(f"projhess-direct-{nlp.model.name}", [D])
    out["direct"] = (c[D.name()] if c else D, time.perf_counter() - t)
    return out


def _projected(space, F):
    """A ``ReducedSpace.hessian`` that evaluates the projection ``F`` instead."""
    from templatedesign.solvers.reduced import _Buffered

    B = _Buffered(F)
    n_r = space.n_r

    def hessian(lam_c):
        n_rest = space.rest.size
        mu_rest, mu_box = lam_c[:n_rest], lam_c[n_rest:]
        rhs = space._gradx[space.i_dy] + space._Jd.rmatvec(mu_rest) + mu_box
        space.lam_ua = -space._lu.solve(rhs, trans="T")[space._km_to_cm]
        lam_g = np.zeros(space.rest.size + space.ua.size)
        lam_g[space.rest], lam_g[space.ua] = mu_rest, space.lam_ua
        Zf = space._Zf
        Zf[space.i_dy] = space._Z
        (R,) = B(space.x, space.theta, 1.0, lam_g, Zf.ravel(order="F"))
        return R.reshape(n_r, n_r, order="F").copy()

    return hessian


def _median_us(f, n: int = 300) -> float:
    f()
    ts = []
    for _ in range(5):
        t = time.perf_counter()
        for _ in range(n):
            f()
        ts.append((time.perf_counter() - t) / n * 1e6)
    return statistics.median(ts)


def measure(case: str = "sdab", repeats: int = 15) -> dict:
    """The three ways on ``case`` (a name of ``benchmarks/same_optima.py``)."""
    from same_optima import build_case

    from templatedesign.solvers.reduced import ReducedSpace, solve_reduced

    warnings.simplefilter("ignore")
    built = build_case(case, "reduced")
    prep = built.problem().prepare(built.spec)
    nlp = prep.nlp
    space = ReducedSpace(nlp)
    args = (nlp, prep.x0, prep.theta, prep.lbx, prep.ubx, prep.lbg, prep.ubg)
    ref = solve_reduced(*args, space=space)
    fns = _functions(nlp, space.n_r)
    ways = {"full": space.hessian, **{k: _projected(space, F) for k, (F, _t) in fns.items()}}
    rng = np.random.default_rng(1)
    r_opt = ref.x[space.i_r]
    points = [r_opt * (1 + 0.02 * rng.standard_normal(r_opt.size)) for _ in range(3)] + [r_opt]
    out: dict = {"case": case, "n_x": nlp.n_x, "n_r": space.n_r, "knots": nlp.structure.knots}
    diffs = {k: 0.0 for k in ways}
    scale = 0.0
    for r in points:
        assert space.point(r)
        lam = rng.normal(size=space.n_c) * 0.1
        H0 = ways["full"](lam)
        scale = max(scale, float(np.abs(H0).max()))
        for k, h in ways.items():
            diffs[k] = max(diffs[k], float(np.abs(h(lam) - H0).max()))
    lam = rng.normal(size=space.n_c) * 0.1
    space.point(r_opt)
    times = {k: [] for k in ways}
    evals = {k: _median_us(lambda h=h: h(lam)) for k, h in ways.items()}
    objs = {}
    for _ in range(repeats):  # alternated, so that load from other processes affects all alike
        for k, h in ways.items():
            space.hessian = h
            t = time.perf_counter()
            run = solve_reduced(*args, space=space)
            times[k].append(time.perf_counter() - t)
            objs[k] = run.objective
    del space.hessian
    for k in ways:
        out[k] = {
            "max_abs_diff": diffs[k],
            "scale": scale,
            "eval_us": evals[k],
            "solve_median_s": statistics.median(times[k]),
            "objective_rel": abs(objs[k] / objs["full"] - 1),
            "derive_compile_s": fns[k][1] if k in fns else 0.0,
        }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="sdab")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    out = measure(a.case, a.repeats)
    if a.json:
        print(json.dumps(out, indent=1))
    else:
        for k in ("full", "forward_over_reverse", "direct"):
            v = out[k]
            print(
                f"{k:22s} |dH| {v['max_abs_diff']:.1e} (scale {v['scale']:.2g})  "
                f"{v['eval_us']:8.1f} us/Hessian  {v['solve_median_s'] * 1e3:7.2f} ms/solve  "
                f"obj_rel {v['objective_rel']:.1e}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
