"""What a solve gives back: trajectories, metrics, active and violated constraints.

:class:`ResultAssembly` turns a prepared solve and a backend's run into a
:class:`~.results.DesignResult` (:meth:`ResultAssembly.assemble`); it is a part of
:class:`~templatedesign.design.solve.DesignProblem`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..cycle.departure import departure_note, departure_parts
from ..cycle.energy import energy_balance, series_departure
from ..cycle.metrics import actuator_metrics, cycle_metrics
from ..cycle.template import central_difference
from ..solvers.ipopt import IpoptBackend
from ..solvers.run import SolverRun
from .constraints import (
    ACTUATOR_DISPLACEMENT,
    DY_STEP,
    DYNAMICS_ROWS,
    PEAK_FORCE,
    TRANSMISSION_NONLINEARITY_MIN,
    UNDERACTUATION,
)
from .problem import DesignNLP
from .results import (
    ENERGY_STATUS,
    TEMPLATE_DEVIATION_NOTE,
    DesignResult,
    PreparedSolve,
    SolverStats,
    SolveStatus,
    versions,
)
from .settings import family_options

__all__ = ["ResultAssembly", "evaluate_fixed_design", "th_output_scale"]

#: The rows that hold when a fixed design is evaluated on the template (the initial design's
#: table): the dynamics and the perturbation's smoothness.
_EVALUATION_ROWS = (UNDERACTUATION, PEAK_FORCE, DY_STEP)


class ResultAssembly:
    """The results half of :class:`~templatedesign.design.solve.DesignProblem` (a mixin)."""

    def _trajectory(
        self, nlp: DesignNLP, x: np.ndarray, th: np.ndarray
    ) -> tuple[dict, np.ndarray, float]:
        m, N = self.model, self.structure.knots
        p, Q, U, V, outs, J, G = (np.array(v) for v in nlp.evaluate(x, th))
        p = p.ravel()
        delta = p[m.param_names.index(m.time_scale)]
        Qp = central_difference(Q)
        traj = {
            "t": np.arange(N) * delta,
            "q": Q,
            "dq": Qp / delta,
            "u": U.T,
            "v": V.T,
            "outputs": {name: outs[i] for i, name in enumerate(m.output_exprs)},
            "period": N * delta,
        }
        return traj, G.ravel(), float(J.ravel()[0])

    def _metrics(self, params: dict[str, float], traj: dict) -> dict[str, float]:
        return cycle_metrics(
            self.model,
            params,
            q=traj["q"],
            dq=traj["dq"],
            u=traj["u"],
            outputs=traj["outputs"],
            period=traj["period"],
        )

    def assemble(
        self,
        prep: PreparedSolve,
        best: SolverRun,
        runs: list[SolverRun] | None = None,
        wall_time_s: float | None = None,
        *,
        evaluate_initial: bool = True,
    ) -> DesignResult:
        """The result of a solve: the kept run's design, cycle, metrics and constraints.

        Parameters
        ----------
        prep : PreparedSolve
            The prepared solve (its NLP, solver parameters and bounds).
        best : SolverRun
            The run kept.
        runs : list of SolverRun, optional
            Every run of the solve (default: ``[best]``).
        wall_time_s : float, optional
            Time of all runs [s] (default: ``best.time_s``).
        evaluate_initial : bool
            Also evaluate the reference design on the template (for tables).

        Returns
        -------
        DesignResult
            Without verification.
        """
        runs = [best] if runs is None else runs
        wall = best.time_s if wall_time_s is None else wall_time_s
        m, nlp = self.model, prep.nlp
        spec, th, data = prep.spec, prep.theta, prep.data
        lbx, ubx = prep.lbx, prep.ubx
        traj, G, J = self._trajectory(nlp, best.x, th)
        traj["template"] = self._template_q(spec.template)
        xp = np.clip(best.x[: nlp.n_p], lbx[: nlp.n_p], ubx[: nlp.n_p])  # IPOPT relaxes bounds
        params = dict(zip(m.param_names, (xp * nlp.p_scale).tolist(), strict=True))
        consts = th[nlp.theta_slices["constants"]]
        constants = {k: float(v) for k, v in zip(m.runtime_constant_names, consts, strict=True)}
        design = dict(params)
        params.update(constants)
        metrics = self._metrics(params, traj)
        for name, r in prep.spec.ratios.items():  # ratios of cycle means
            den = metrics[f"mean_{r.denominator}"]
            metrics[f"ratio_{name}"] = metrics[f"mean_{r.numerator}"] / den if den else float("nan")
        constraints, active = self._active(best, G, lbx, ubx, metrics, prep)
        balance = energy_balance(
            m, params, traj["q"], traj["dq"], np.sum(traj["u"] * traj["v"], axis=1)
        )
        warm_start = best.warm_start(nlp.structure) if best.success else None
        energy_note = ""
        if nlp.state:
            # positions and velocities perturbed independently: the predicted cycle is not a
            # motion, so its energy need not balance; the simulation judges the design
            if not balance.ok:
                energy_note = (
                    f"; note: the predicted cycle's energy does not balance ({balance.describe()})"
                    ": under the whole-state perturbation (solver.perturb = 'state') its "
                    "positions and velocities are independent, so the prediction is not a "
                    "motion; the verification by simulation judges the design"
                )
            energy_message = ""
        else:
            best, energy_message = _energy_checked(best, balance, metrics)
        if not data.get("tau2_min_ratio"):  # with ratio 0 it is the bound tau2 >= 0, shown as such
            constraints.pop(TRANSMISSION_NONLINEARITY_MIN, None)
            active = [a for a in active if a != TRANSMISSION_NONLINEARITY_MIN]
        p0 = self._initial(spec)
        init_params = dict(zip(m.param_names, p0.tolist(), strict=True))
        init_traj: dict[str, Any] = {}
        init_metrics: dict[str, float] = {}
        if evaluate_initial:
            r0 = evaluate_fixed_design(prep, prep.start(p0))
            init_traj, _, _ = self._trajectory(nlp, r0.x, th)
            ip = dict(init_params)
            ip.update({k: params[k] for k in m.runtime_constant_names})
            init_metrics = self._metrics(ip, init_traj)
            init_metrics["feasible_template_fit"] = float(r0.success)
        ok = [r for r in runs if r.success]
        extra: dict[str, Any] = {}
        if len(runs) > 1 and ok:
            objs = np.array([r.objective for r in ok])
            extra["start_objectives"] = objs.tolist()
            extra["agreeing_starts"] = int(
                np.sum(objs <= objs.min() + 1e-6 * max(1, abs(objs.min())))
            )
        Y = self._template_q(spec.template)
        deviation = {}
        for j in nlp.perturbed:
            amp = float(np.ptp(Y[:, j])) / 2
            deviation[m.coordinate_names[j]] = float(
                np.abs(np.asarray(traj["q"])[:, j] - Y[:, j]).max() / max(amp, 1e-12)
            )
        if "backend_choice" in best.details:
            extra["backend_choice"] = best.details["backend_choice"]
        extra["energy_balance"] = {
            "actuator_mW": balance.actuator_mW,
            "lost_mW": balance.lost_mW,
            "relative_error": balance.relative_error,
            "ok": balance.ok,
        }
        solver = SolverStats(
            iterations=best.iterations,
            time_s=best.time_s,
            wall_time_s=wall,
            objective=J,
            hessian=self.structure.hessian,
            return_status=best.return_status or best.status,
            starts=len(runs),
            succeeded_starts=len(ok),
            build_time_s=self.build_time_s,
            peak_formulation=self.structure.peak,
            displacement_constraint=self.structure.displacement,
            knots=self.structure.knots,
            backend=best.backend,
            backend_requested=self.structure.backend,
            fallback=best.fallback,
            options=family_options(m, self.structure),
            output_scales=dict(zip(m.output_exprs, prep.output_scale.tolist(), strict=True)),
            constants=constants,
            ipopt_options=dict(nlp.ipopt_options),
            versions=versions(),
            template_deviation=deviation,
            extra=extra,  # (filled further below too: the template departure)
        )
        if best.success:
            msg = f"optimal design found ({best.status}, {best.iterations} iterations)"
            msg += energy_note
            for name, r in prep.spec.ratios.items():  # the rows bound the ratio for mean(den) > 0
                if (r.min is not None or r.max is not None) and not (
                    metrics[f"mean_{r.denominator}"] > 0
                ):
                    msg += (
                        f"; note: the mean of {r.denominator} (the denominator of ratio {name}) "
                        "is not positive, so its rows do not bound the ratio: write the ratio "
                        "with a positive denominator"
                    )
            far = {k: v for k, v in deviation.items() if v > TEMPLATE_DEVIATION_NOTE}
            if far:
                name, dev = max(far.items(), key=lambda kv: kv[1])
                j = m.coordinate_names.index(name)
                parts = departure_parts(np.asarray(traj["q"])[:, j], Y[:, j])
                extra["template_departure"] = {name: parts}  # (solver.extra is this dict)
                held = [
                    a
                    for a in active
                    if a != DY_STEP and constraints.get(a, {}).get("multiplier", 0.0) > 1e-6
                ]
                msg += "; " + departure_note(
                    name, dev, parts, held=held, dy_step_active=DY_STEP in active
                )
        elif energy_message:
            msg = energy_message
        else:
            hints = [a for a in active if not a.startswith("bound:")][:4]
            violated = self._violated(G, prep, metrics)
            msg = (
                f"IPOPT did not converge: {best.status}. "
                + (f"Violated at the last iterate: {'; '.join(violated)}. " if violated else "")
                + "Try more starts (starts=5, --starts 5)"
                + (
                    f", relaxing the constraints active at the last iterate ({', '.join(hints)})"
                    if hints
                    else ""
                )
                + (
                    ", a larger knot-to-knot perturbation bound (solver.dy_step_max)"
                    if DY_STEP in active
                    else ""
                )
                + ", or the limited-memory Hessian"
                + _unrestored_hint(m)
            )
        return DesignResult(
            success=best.success,
            status=best.status,
            message=msg,
            params=design,
            metrics=metrics,
            initial_params=init_params,
            initial_metrics=init_metrics,
            active_constraints=active,
            constraints=constraints,
            solver=solver,
            verification=None,
            trajectory=traj,
            initial_trajectory=init_traj,
            x=best.x,
            model=m,
            warm_start=warm_start,
        )

    def _violated(self, G, prep, metrics) -> list[str]:
        """Named constraints the last iterate violates (output bounds with their values)."""
        nlp, m = prep.nlp, self.model
        tol = 1e-6
        with np.errstate(invalid="ignore"):
            below = np.isfinite(prep.lbg) & (G < prep.lbg - tol * (1 + np.abs(prep.lbg)))
            above = np.isfinite(prep.ubg) & (G > prep.ubg + tol * (1 + np.abs(prep.ubg)))
        out = []
        for name, rows in nlp.g_rows.items():
            lo, hi = bool(below[rows].any()), bool(above[rows].any())
            if not (lo or hi) or name == PEAK_FORCE:
                continue
            if name in nlp.output_rows:
                oname, kind = nlp.output_rows[name]
                unit = m.output_unit(oname)
                b = prep.outputs[oname]
                if kind == "mean":
                    side, bound = ("min_mean", b.min_mean) if lo else ("max_mean", b.max_mean)
                    value = metrics[f"mean_{oname}"]
                    out.append(
                        f"output:{oname}:{side} (mean {oname} {value:.4g} {unit}, bound "
                        f"{bound:.4g} {unit})"
                    )
                elif kind == "value":
                    j = list(m.output_exprs).index(oname)
                    sc = float(th_output_scale(nlp, prep.theta)[len(m.output_exprs) + j])
                    vals = G[rows] * sc
                    side, bound, value, what = (
                        ("min_value", b.min_value, float(vals.min()), "lowest")
                        if lo
                        else ("max_value", b.max_value, float(vals.max()), "highest")
                    )
                    out.append(
                        f"output:{oname}:{side} ({what} {oname} {value:.4g} {unit}, bound "
                        f"{bound:.4g} {unit})"
                    )
                else:
                    out.append(
                        f"output:{oname}:max_peak (peak {metrics[f'peak_{oname}']:.4g} {unit}, "
                        f"bound {b.max_peak:.4g} {unit})"
                    )
                continue
            if name in nlp.ratio_rows:
                rname, side = nlp.ratio_rows[name]
                bound = getattr(prep.spec.ratios[rname], side)
                out.append(f"{name} (ratio {metrics[f'ratio_{rname}']:.4g}, bound {bound:.4g})")
                continue
            out.append(name)
        return out

    def _active(self, best, G, lbx, ubx, metrics, prep) -> tuple[dict, list[str]]:
        m, nlp = self.model, prep.nlp
        lam = best.lam_g
        lbg, ubg = prep.lbg, prep.ubg
        out: dict[str, dict[str, Any]] = {}
        with np.errstate(invalid="ignore"):
            gap_lo = np.where(np.isfinite(lbg), np.abs(G - lbg), np.inf)
            gap_hi = np.where(np.isfinite(ubg), np.abs(ubg - G), np.inf)
        gap = np.minimum(gap_lo, gap_hi)
        names = list(m.output_exprs)
        for name, rows in nlp.g_rows.items():
            if name in DYNAMICS_ROWS:
                continue
            slack = float(gap[rows].min())
            if not np.isfinite(slack):  # an output row without bounds in this solve
                continue
            mult = float(np.max(np.abs(lam[rows])))
            scale = 1.0 + float(np.abs(G[rows]).max())
            entry = {
                "active": bool(slack <= 1e-6 * scale or (mult > 1e-6 and slack <= 1e-4 * scale)),
                "slack": float(slack),
                "multiplier": mult,
            }
            if name in nlp.ratio_rows:
                rname, side = nlp.ratio_rows[name]
                entry.update(
                    value=metrics[f"ratio_{rname}"], bound=getattr(prep.spec.ratios[rname], side)
                )
            if name in nlp.output_rows:  # reported by side, in the output's unit
                oname, kind = nlp.output_rows[name]
                scales = th_output_scale(nlp, prep.theta)
                j = names.index(oname)
                sc = float(scales[j] if kind == "mean" else scales[len(names) + j])
                unit = m.output_unit(oname)
                if kind in ("mean", "value"):  # reported by side: min_mean, max_value, ...
                    b = prep.outputs[oname]
                    lam_rows = lam[rows]
                    vals = G[rows] * sc
                    if kind == "mean":
                        lo_v = hi_v = metrics[f"mean_{oname}"]
                    else:  # the lowest and the highest value over the cycle
                        lo_v, hi_v = float(vals.min()), float(vals.max())
                    # signed: negative when violated; CasADi's multiplier is < 0 on a lower bound
                    lo_s, hi_s = f"min_{kind}", f"max_{kind}"
                    lam_lo, lam_hi = np.maximum(-lam_rows, 0), np.maximum(lam_rows, 0)
                    sides = (
                        (lo_s, getattr(b, lo_s), lo_v, G[rows] - lbg[rows], lam_lo),
                        (hi_s, getattr(b, hi_s), hi_v, ubg[rows] - G[rows], lam_hi),
                    )
                    for side, bound, value, gap_s, lam_s in sides:
                        if bound is None:
                            continue
                        sl, mu = float(gap_s.min()), float(lam_s.max())
                        out[f"output:{oname}:{side}"] = {
                            "active": bool(
                                abs(sl) <= 1e-6 * scale or (mu > 1e-6 and abs(sl) <= 1e-4 * scale)
                            ),
                            "slack": sl * sc,
                            "multiplier": mu,
                            "value": value,
                            "bound": bound,
                            "unit": unit,
                            **_per_unit(mu, sc, unit),
                        }
                    continue
                entry.update(
                    slack=slack * sc,
                    value=metrics[f"peak_{oname}"],
                    bound=prep.outputs[oname].max_peak,
                    unit=unit,
                    **_per_unit(mult, sc, unit),
                )
            out[name] = entry
        x = best.x[: nlp.n_p]
        lamx = best.lam_x[: nlp.n_p]
        for j, name in enumerate(m.param_names):
            if lbx[j] == ubx[j]:
                continue
            for side, b in (("min", lbx[j]), ("max", ubx[j])):
                if np.isfinite(b) and abs(x[j] - b) <= 1e-6 * (1 + abs(b)):
                    out[f"bound:{name}_{side}"] = {
                        "active": True,
                        "slack": float(abs(x[j] - b)),
                        "multiplier": float(abs(lamx[j])),
                        **_per_unit(
                            float(abs(lamx[j])), float(nlp.p_scale[j]), m.parameters[j].unit
                        ),
                    }
        if ACTUATOR_DISPLACEMENT in out:
            rows = nlp.g_rows[ACTUATOR_DISPLACEMENT]
            out[ACTUATOR_DISPLACEMENT].update(
                self._displacement_entries(metrics, G, gap, lam, rows)
            )
        active = [k for k, v in out.items() if v["active"]]
        return out, active

    def _displacement_entries(self, metrics, G, gap, lam, rows) -> dict[str, Any]:
        """Each actuator's stroke with its own limit, and the one nearest its limit on top.

        Each actuator has the same number of ``actuator_displacement`` rows (one per knot in the
        series form, one in the linearised form), in the order of the actuated coordinates
        within each knot: actuator ``j`` has every ``n``-th row from row ``j``.
        """
        m = self.model
        names = [m.coordinate_names[i] for i in m.actuated_indices]
        per_act = actuator_metrics(metrics)
        entries: dict[str, dict[str, Any]] = {}
        for j, name in enumerate(names):
            r = rows[j :: len(names)]
            a = per_act[name]
            slack = float(gap[r].min()) if len(r) else float("inf")
            mult = float(np.max(np.abs(lam[r]))) if len(r) else 0.0
            scale = 1.0 + (float(np.abs(G[r]).max()) if len(r) else 0.0)
            entries[name] = {
                "exact_mm": a["peak_displacement_mm"],
                "series_mm": a["peak_displacement_series_mm"],
                "limit_mm": a["displacement_limit_mm"],
                "active": bool(slack <= 1e-6 * scale or (mult > 1e-6 and slack <= 1e-4 * scale)),
                "slack": slack,
                "multiplier": mult,
            }
        if len(names) == 1:
            e = entries[names[0]]
            return {
                "exact_mm": metrics["peak_actuator_displacement_mm"],
                "series_mm": metrics["peak_actuator_displacement_series_mm"],
                "limit_mm": e["limit_mm"],
                "form": self.structure.displacement,
            }
        # the top-level numbers pair one actuator's stroke with its own limit
        nearest = max(names, key=lambda n: entries[n]["exact_mm"] / entries[n]["limit_mm"])
        e = entries[nearest]
        return {
            "exact_mm": e["exact_mm"],
            "series_mm": e["series_mm"],
            "limit_mm": e["limit_mm"],
            "actuator": nearest,
            "form": self.structure.displacement,
            "actuators": entries,
        }


def evaluate_fixed_design(prep: PreparedSolve, x0: np.ndarray) -> SolverRun:
    """IPOPT on the fixed design of ``x0``: only the dynamics and the perturbation's rows hold
    (how closely that design can follow the template)."""
    nlp = prep.nlp
    lbx, ubx = prep.lbx.copy(), prep.ubx.copy()
    lbx[: nlp.n_p] = ubx[: nlp.n_p] = x0[: nlp.n_p]
    keep = np.isin(np.asarray(nlp.g_names, dtype=object), _EVALUATION_ROWS)
    lbg = np.where(keep, prep.lbg, -np.inf)
    ubg = np.where(keep, prep.ubg, np.inf)
    return IpoptBackend().solve(replace(prep, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg), x0)


def _energy_checked(best: SolverRun, balance, metrics: dict) -> tuple[SolverRun, str]:
    """``best`` unchanged (and no message) when the predicted cycle balances its energy; else a
    copy marked failed (:data:`~.results.ENERGY_STATUS`) and a message that names the cause and
    the fix."""
    if not best.success or balance.ok:
        return best, ""
    cause = (
        series_departure(metrics)
        or "the transmission series or a model term does not conserve energy here"
    )
    message = (
        f"{best.status} but the predicted cycle gets energy from nowhere: "
        f"{balance.describe()}. Cause: {cause}. Not a usable design; "
        f"{SolveStatus.ENERGY.fix}."
    )
    return replace(best, success=False, status=ENERGY_STATUS, return_status=best.status), message


def _unrestored_hint(model) -> str:
    """The failure message's note on passive coordinates that nothing restores at rest."""
    from ..model.checks import unrestored

    loose = unrestored(model)
    if not loose:
        return ""
    return (
        f". Passive coordinate(s) {', '.join(loose)} have no restoring force at rest (no spring, "
        "nothing in the potential energy curves in them): add a spring; without one nothing "
        "holds their mean position"
    )


def _per_unit(multiplier: float, scale: float, unit: str) -> dict[str, Any]:
    """The multiplier of a row ``value / scale`` per unit of the value itself.

    ``multiplier`` is the objective's sensitivity to the bound in the row's scaled form (the
    bound divided by ``scale``); per unit of the bound it is ``multiplier / scale`` (the objective
    is dimensionless, so its unit is 1/``unit``).
    """
    return {
        "scale": float(scale),
        "multiplier_per_unit": float(multiplier) / float(scale),
        "multiplier_unit": f"per {unit}" if unit and unit not in ("-", "1") else "per unit",
    }


def th_output_scale(nlp: DesignNLP, th: np.ndarray) -> np.ndarray:
    """The output row scales in a solver parameter vector."""
    return th[nlp.theta_slices["output_scale"]]
