"""The numeric side of the design NLP: its solver parameters, bounds and decision vectors.

A mixin of :class:`~templatedesign.design.problem.DesignNLP` (which builds the layout these
methods fill: ``theta_slices``, ``n_x``, ``dy_shape``, ...).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError
from .settings import LSE_PEAKS, WEIGHT_NAMES, Weights, data_declarations

__all__ = ["NLPVectors"]


class NLPVectors:
    """Solver parameters, constraint and variable bounds, decision vectors of a design NLP."""

    def theta(
        self,
        template_q: np.ndarray,
        *,
        constants: Sequence[float],
        weights: Weights,
        data: Mapping[str, float],
        output_scale: Sequence[float] | None = None,
        template_velocity: np.ndarray | None = None,
    ) -> np.ndarray:
        """Assemble the solver parameter vector.

        ``template_velocity`` (N + 1, n) [unit per knot]: the state perturbation's template
        velocities (default :meth:`template_velocity`'s)."""
        m = self.model
        th = np.zeros(self.n_theta)
        ts = self.theta_slices
        if template_q.shape != (self.structure.knots, m.n):
            raise ConfigError(
                f"template has shape {template_q.shape}, the problem expects "
                f"({self.structure.knots}, {m.n})"
            )
        th[ts["template"]] = np.asarray(template_q, float).ravel()
        if self.state:
            th[ts["template_velocity"]] = self.template_velocity(template_q, template_velocity)
        th[ts["constants"]] = np.asarray(constants, float)
        th[ts["weights"]] = [float(getattr(weights, k)) for k in WEIGHT_NAMES]
        tgt = np.array([p.initial if p.initial != 0 else p.scale for p in m.parameters])
        pw, pw0 = np.zeros(len(m.param_names)), np.zeros(len(m.param_names))
        for name, (target, weight) in weights.pulls.items():
            if name not in m.param_names:
                raise ConfigError(f"pull on unknown parameter {name!r}", where="weights.pull")
            j = m.param_names.index(name)
            if target == 0:  # towards 0: weight p^2, p in its unit
                pw0[j] = float(weight)
            else:
                tgt[j], pw[j] = float(target), float(weight)
        th[ts["pull_target"]] = tgt
        th[ts["pull_weight"]] = pw
        th[ts["pull_zero_weight"]] = pw0
        th[ts["knot_flags"]] = [0.0, 1.0]
        defaults = {d.name: d.default for d in data_declarations(m, self.options)}
        th[ts["data"]] = [float(data.get(k, defaults.get(k, 0.0))) for k in self.data_names]
        names = list(m.output_exprs)
        sc = np.ones(2 * len(names)) if output_scale is None else np.asarray(output_scale, float)
        th[ts["output_scale"]] = np.tile(sc, 2) if sc.size == len(names) else sc
        ow = np.zeros(len(names))
        for name, w in weights.outputs.items():
            if name not in names:
                raise ConfigError(
                    f"weight on unknown output {name!r}",
                    where=f"weights.outputs.{name}",
                    fix=f"use one of {names}",
                )
            ow[names.index(name)] = float(w)
        th[ts["output_weight"]] = ow
        # ratios: no bound, unit divisor, no weight (set per solve by DesignProblem.prepare)
        th[ts["ratios"]] = np.tile([0.0, 0.0, 1.0, 0.0], len(self.structure.ratios))
        return th

    def set_ratios(
        self,
        th: np.ndarray,
        ratios: Mapping[str, Any],
        scales: Mapping[str, tuple[float, float]],
        weights: Mapping[str, float],
    ) -> None:
        """Write the ratios' bounds, row divisors and objective weights into ``th`` (in place).

        Parameters
        ----------
        th : ndarray
            Solver parameters.
        ratios : mapping
            Ratio name -> :class:`~templatedesign.model.family.RatioBounds`.
        scales : mapping
            Ratio name -> (row divisor [unit of the numerator], objective scale [-]).
        weights : mapping
            Ratio name -> objective weight.
        """
        sl = th[self.theta_slices["ratios"]]
        for r, (name, _num, _den) in enumerate(self.structure.ratios):
            b = ratios.get(name)
            row, obj = scales.get(name, (1.0, 1.0))
            lo = 0.0 if b is None or b.min is None else float(b.min)
            hi = 0.0 if b is None or b.max is None else float(b.max)
            sl[4 * r : 4 * r + 4] = [lo, hi, row, float(weights.get(name, 0.0)) / obj]
        th[self.theta_slices["ratios"]] = sl

    def row_bounds(
        self,
        outputs: Mapping[str, Any],
        output_scale: Sequence[float],
        ratios: Mapping[str, Any] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Constraint bounds (lbg, ubg) with the output and ratio bounds of a solve filled in.

        Parameters
        ----------
        outputs : mapping
            Output name -> :class:`~templatedesign.model.family.OutputBounds` [unit of the output].
        output_scale : sequence of float
            Scale of each output's mean row, then of its per-knot rows [unit].
        ratios : mapping, optional
            Ratio name -> :class:`~templatedesign.model.family.RatioBounds`.
        """
        lbg, ubg = self.lbg.copy(), self.ubg.copy()
        for row, (name, side) in self.ratio_rows.items():
            b = (ratios or {}).get(name)
            given = b is not None and getattr(b, side) is not None
            lbg[self.g_rows[row]] = 0.0 if given else -np.inf
        names = list(self.model.output_exprs)
        for row, (name, kind) in self.output_rows.items():
            b = outputs.get(name)
            j = names.index(name)
            sc = float(output_scale[j] if kind == "mean" else output_scale[len(names) + j])
            rows = self.g_rows[row]
            if kind == "mean":
                lo = -np.inf if b is None or b.min_mean is None else b.min_mean / sc
                hi = np.inf if b is None or b.max_mean is None else b.max_mean / sc
            elif kind == "value":
                lo = -np.inf if b is None or b.min_value is None else b.min_value / sc
                hi = np.inf if b is None or b.max_value is None else b.max_value / sc
            else:
                hi = np.inf if b is None or b.max_peak is None else b.max_peak / sc
                lo = -hi
            lbg[rows], ubg[rows] = lo, hi
        return lbg, ubg

    def template_velocity(
        self, template_q: np.ndarray, given: np.ndarray | None = None
    ) -> np.ndarray:
        """The state perturbation's template velocities, flattened as the solver parameters
        hold them: ``given`` (N + 1, n) [unit per knot], else the positions' periodic central
        differences (knot N repeating knot 0)."""
        if given is None:
            Y = np.asarray(template_q, float)
            v = (np.roll(Y, -1, axis=0) - np.roll(Y, 1, axis=0)) / 2
            given = np.vstack([v, v[:1]])
        return np.asarray(given, float).ravel(order="F")

    def set_lse_shift(self, th: np.ndarray, params: np.ndarray) -> None:
        """Write the log-sum-exp peak's shift into ``th`` (in place): c = beta max_k |u_k| of
        the design ``params`` (its force on the template), per actuator.

        The log-sum-exp (1/beta) log sum_k exp(beta u_k) is computed as (1/beta) (c + log sum_k
        exp(beta u_k - c)), which is the same number for every c; with c near beta max|u| no
        exponential overflows (at beta = 75 the unshifted sum is inf for a force of 10 u_ref).
        """
        if self.structure.peak not in LSE_PEAKS:
            return
        th[self.theta_slices["lse_shift"]] = 0.0
        U = np.array(self.evaluate(self.x_from(params), th)[2])
        scale = 1.0 if self.structure.objective == "raw" else self.u_ref[:, None]
        top = np.abs(U / scale).max(axis=1) * self.structure.lse_sharpness
        th[self.theta_slices["lse_shift"]] = np.where(np.isfinite(top), top, 0.0)

    def x_from(self, params: np.ndarray, dy: np.ndarray | None = None, s: np.ndarray | None = None):
        """Pack a physical design (and optional perturbation, slack) into a decision vector.

        ``dy`` has shape :attr:`dy_shape` (knots x perturbed components) [unit].
        """
        x = np.zeros(self.n_x)
        x[: self.n_p] = np.asarray(params, float) / self.p_scale
        if dy is not None:
            x[self.n_p : self.n_p + self.n_dy] = (
                np.asarray(dy, float).ravel(order="F") / self.dy_scale
            )
        if s is not None and self.n_s:
            x[self.n_p + self.n_dy :] = s
        return x

    def start(self, params: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The decision vector of a design with no perturbation and the peak slacks just above
        its peak forces (the cold start of a solve).

        Parameters
        ----------
        params : ndarray
            Physical design [unit].
        theta : ndarray
            Solver parameters.
        """
        x = self.x_from(params)
        if self.n_s:
            U = np.array(self.evaluate(x, theta)[2])
            x[-self.n_s :] = np.abs(U / self.u_ref[:, None]).max(axis=1) * 1.01
        return x

    def bounds(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Decision-vector bounds from physical parameter bounds."""
        st = self.structure
        lbx = np.full(self.n_x, -np.inf)
        ubx = np.full(self.n_x, np.inf)
        lbx[: self.n_p] = lower / self.p_scale
        ubx[: self.n_p] = upper / self.p_scale
        lbx[self.n_p : self.n_p + self.n_dy] = -st.dy_max / self.dy_scale
        ubx[self.n_p : self.n_p + self.n_dy] = st.dy_max / self.dy_scale
        lbx[self.n_p + self.n_dy :] = 0.0
        return lbx, ubx
