"""What a solve is given: constraint data, output bounds, bounds and the solver parameters.

:class:`SpecInputs` turns a :class:`~.results.DesignSpec` into a :class:`~.results.PreparedSolve`
(the NLP with the rows its output bounds need, its parameter vector and constraint bounds); it is
a part of :class:`~templatedesign.design.solve.DesignProblem`.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from ..cycle.template import Template
from ..errors import ConfigError, UserInputError, did_you_mean
from ..model.declarations import ConstraintData
from ..model.family import OutputBounds
from ..model.model import Model
from .problem import DesignNLP
from .results import DesignSpec, PreparedSolve
from .settings import Structure, data_declarations, family_options

__all__ = [
    "SpecInputs",
    "EXTRA_DATA",
    "TAU2_EPSILON_DEFAULT",
    "check_data",
    "check_ratios",
    "known_data",
]

#: Default limit of the transmission's relative stiffening tau2 x^2 / tau1 at full actuator stroke
#: (dimensionless), used unless a model or spec gives ``tau2_max_ratio`` [1/mm^2] itself; the
#: paper's wing limit tau2 <= 2 tau1 at 0.3 mm stroke is 0.18.
TAU2_EPSILON_DEFAULT = 0.2

EXTRA_DATA = (
    ConstraintData("frequency_min_hz", 0.0, "Hz", positive=True, description="min cycle frequency"),
    ConstraintData("frequency_max_hz", 0.0, "Hz", positive=True, description="max cycle frequency"),
)
#: Row groups of the dynamics that are not reported as constraints.


class SpecInputs:
    """The inputs half of :class:`~templatedesign.design.solve.DesignProblem` (a mixin)."""

    model: Model
    structure: Structure
    _nlps: dict
    build_time_s: float

    def known_data(self) -> set[str]:
        """Constraint data names a solve of this problem accepts."""
        return known_data(self.model, self.structure)

    def _data(self, spec: DesignSpec) -> dict[str, float]:
        # checked once per distinct data (a solve asks three times, a sweep's cases share data)
        try:
            key = tuple((k, type(v), v) for k, v in spec.data.items())
            hash(key)
        except TypeError:
            key = None
        checked = self.__dict__.setdefault("_data_checked", set())
        if key is None or key not in checked:
            check_data(self.model, self.structure, spec.data)
            if key is not None:
                if len(checked) >= 256:
                    checked.clear()
                checked.add(key)
        data = dict(self.model.constraint_defaults)
        data.update(spec.data)
        return data

    def _tau2_ratio(self, data: dict[str, float], spec: DesignSpec) -> None:
        """Choose the spelling of the transmission nonlinearity limit of this solve; warn when a
        dimensional ratio allows a strongly stiffening transmission.

        epsilon = tau2 x^2 / tau1 is the relative rise of the transmission ratio
        D tau = tau1 + tau2 x^2 at the actuator stroke x; the truncated series of the model
        (:mod:`templatedesign.model.transmission`) holds for small epsilon (its stroke is 1.4 % off at
        epsilon = 0.2, 46 % at 1). The row bounds it at the stroke the template asks of the
        actuator, x = q_a,max / tau1, for every design. A model or spec that gives the
        dimensional ``tau2_max_ratio`` [1/mm^2] (the wing's tau2 <= 2 tau1) keeps that instead;
        otherwise ``constraints.tau2_max_epsilon`` holds, by default :data:`TAU2_EPSILON_DEFAULT`,
        so that no default lets the series leave its range.
        """
        m = self.model
        nonlinear = [
            i
            for i in m.actuated_indices
            if isinstance(m.actuator_of(i).transmission.tau2, str)
            and m.actuator_of(i).transmission.tau2 in m.param_names
        ]
        xmax = [m.actuator_of(i).max_displacement for i in nonlinear]
        if not xmax:
            data.pop("tau2_max_epsilon", None)
            return
        data["tau2_row_scale"] = 1.0
        eps = spec.data.get("tau2_max_epsilon")
        if eps is not None:
            if "tau2_max_ratio" in spec.data:
                raise ConfigError(
                    "tau2_max_ratio and tau2_max_epsilon are two spellings of one limit, and both "
                    "are given",
                    where="constraints.tau2_max_epsilon",
                    fix="give one: the dimensionless tau2_max_epsilon (tau2 x^2 / tau1 at the "
                    "actuator's stroke) or the dimensional tau2_max_ratio [1/mm^2]",
                )
            if not eps >= 0:
                raise ConfigError(
                    f"tau2_max_epsilon = {eps} is negative",
                    where="constraints.tau2_max_epsilon",
                    fix="give a dimensionless limit >= 0 (0 makes the transmission linear)",
                )
            data["tau2_max_ratio"], data["tau2_max_epsilon"] = 0.0, float(eps)
        elif "tau2_max_ratio" in data:
            data["tau2_max_epsilon"] = 0.0
        else:
            data["tau2_max_ratio"], data["tau2_max_epsilon"] = 0.0, TAU2_EPSILON_DEFAULT
        if data["tau2_max_epsilon"] > 0:  # the row O(epsilon) at the initial design
            tpl = np.asarray(self._template_q(spec.template), float)
            ref = []
            for i in nonlinear:
                tau1 = m.actuator_of(i).transmission.tau1
                t1 = (
                    float(tau1)
                    if not isinstance(tau1, str)
                    else spec.initial.get(
                        tau1, m.parameter(tau1).initial if tau1 in m.param_names else 1.0
                    )
                )
                ref.append(float(np.abs(tpl[:, i]).max()) ** 2 / max(abs(t1), 1e-12) ** 3)
            scale = max(ref)
            data["tau2_row_scale"] = scale if math.isfinite(scale) and scale > 0 else 1.0
        finite = [x for x in xmax if math.isfinite(x)]
        if "tau2_max_ratio" in spec.data and finite:
            implied = float(spec.data["tau2_max_ratio"]) * max(finite) ** 2
            if implied > 1.0:
                warnings.warn(
                    f"tau2_max_ratio = {spec.data['tau2_max_ratio']} [1/mm^2] lets the "
                    f"transmission ratio rise by {implied:.0%} at full actuator stroke "
                    f"({max(finite):g} mm): a strongly stiffening transmission, outside the range "
                    "where the truncated series of the model holds; consider "
                    "constraints.tau2_max_epsilon (dimensionless, e.g. 0.2) instead",
                    UserWarning,
                    stacklevel=3,
                )

    def requested(self, spec: DesignSpec) -> dict[str, Any]:
        """The constraint data and output bounds a solve of ``spec`` uses (for reports).

        Parameters
        ----------
        spec : DesignSpec
            The specification of a solve.

        Returns
        -------
        dict
            Constraint data by name, ``outputs`` (name -> bounds) and ``ratios`` (name ->
            numerator, denominator, bounds) when any are set.
        """
        return self._requested_of(self.prepare(spec, with_theta=False))

    def _requested_of(self, prep) -> dict[str, Any]:
        """:meth:`requested` of a prepared solve."""
        # the data as the user spells them (before the family translates them), then the bounds
        out: dict[str, Any] = self._data(prep.spec)
        if prep.outputs:
            out["outputs"] = {
                n: {k: v for k, v in vars(b).items() if v is not None}
                for n, b in prep.outputs.items()
            }
        if prep.spec.ratios:
            out["ratios"] = {
                n: {k: v for k, v in vars(r).items() if v is not None}
                for n, r in prep.spec.ratios.items()
            }
        return out

    def _nlp_for(
        self,
        outputs: Mapping[str, OutputBounds],
        extra=frozenset(),
        weighted=frozenset(),
        ratios=frozenset(),
        ratio_weighted=frozenset(),
    ) -> DesignNLP:
        """The NLP with rows for ``outputs``, ``extra`` and ``ratios`` and objective terms for
        ``weighted`` and ``ratio_weighted`` (built once per set)."""
        rows = {(n, k) for n, b in outputs.items() for k in b.rows} | set(extra)
        st = self.structure
        if (
            not rows <= set(st.outputs)
            or not set(weighted) <= set(st.weighted)
            or not set(ratios) <= set(st.ratios)
            or not set(ratio_weighted) <= set(st.ratio_weighted)
        ):
            st = st.with_outputs(rows, weighted, ratios, ratio_weighted)
        if st not in self._nlps:
            t0 = time.perf_counter()
            self._nlps[st] = DesignNLP(self.model, st)
            self.build_time_s += time.perf_counter() - t0
        return self._nlps[st]

    def prepare(
        self,
        spec: DesignSpec,
        *,
        with_theta: bool = True,
        rows=frozenset(),
        weighted_rows=frozenset(),
        ratio_rows=frozenset(),
        ratio_weighted_rows=frozenset(),
    ) -> PreparedSolve:
        """Data, output bounds, the NLP with their rows, and the solver parameters of ``spec``.

        Parameters
        ----------
        spec : DesignSpec
            The specification of a solve.
        with_theta : bool
            Also compute the solver parameters and constraint bounds (else only the data,
            output bounds and NLP).
        rows : set of (str, str)
            Output rows to build besides those the spec's bounds need (several specs solved
            together share one NLP; a row without a bound is inactive).
        weighted_rows : set of str
            Outputs to give objective terms besides those the spec weights (a zero weight
            leaves the term at zero).
        ratio_rows : set of (str, str, str)
            Ratios (name, numerator, denominator) to build rows for besides the spec's.
        ratio_weighted_rows : set of str
            Ratios to give objective terms besides those the spec weights.

        Returns
        -------
        PreparedSolve
            With the bounds of the design and of the decision vector and the start design
            (and, on first use, the cold start ``x0``).
        """
        m = self.model
        if spec.template.knots != self.structure.knots:
            spec = replace(spec, template=spec.template.resampled(self.structure.knots))
        data = self._data(spec)
        self._tau2_ratio(data, spec)
        opts = family_options(m, self.structure)
        for name in spec.outputs:
            if name not in m.output_exprs:
                raise ConfigError(
                    f"model {m.name!r} has no output {name!r}",
                    where=f"outputs.{name}",
                    fix=f"use one of {list(m.output_exprs) or 'none: declare one with builder.output'}",
                )
        data, outputs = m.family.translate(m, data, dict(spec.outputs), opts)
        unknown_w = sorted(set(spec.weights.outputs) - set(m.output_exprs))
        if unknown_w:
            raise ConfigError(
                f"weight on unknown output {unknown_w[0]!r}",
                where=f"weights.outputs.{unknown_w[0]}",
                fix=f"use one of {list(m.output_exprs)}",
            )
        weighted = {k for k, w in spec.weights.outputs.items() if w}
        ratio_defs, ratio_w = self._ratios(spec)
        nlp = self._nlp_for(
            outputs,
            rows,
            weighted | set(weighted_rows),
            ratio_defs | set(ratio_rows),
            ratio_w | set(ratio_weighted_rows),
        )
        if not with_theta:
            return PreparedSolve(spec, nlp, data, outputs, None, None, None, None)
        unknown = set(spec.constants) - set(m.runtime_constant_names)
        if unknown:
            raise ConfigError(
                f"unknown runtime constant(s) {sorted(unknown)}",
                fix=f"use one of {list(m.runtime_constant_names)}",
            )
        consts = m.constant_vector(spec.constants)
        th = nlp.theta(
            self._template_q(spec.template),
            constants=consts,
            weights=spec.weights,
            data=data,
            template_velocity=self._template_v(spec.template),
        )
        p0 = self._initial(spec)
        nlp.set_lse_shift(th, p0)
        memo: dict[str, np.ndarray] = {}
        ts = nlp.theta_slices
        # the outputs at the initial design depend on it, the template and the constants only: a
        # sweep that keeps them evaluates them once
        key = (p0.tobytes(), th[ts["template"]].tobytes(), th[ts["constants"]].tobytes())
        key += (nlp.structure,)
        cache = self.__dict__.setdefault("_initial_outputs", {})

        def initial_means() -> dict[str, float]:
            if "outs" not in memo:
                if key not in cache:
                    if len(cache) >= 32:
                        cache.pop(next(iter(cache)))
                    cache[key] = np.array(nlp.evaluate(nlp.x_from(p0), th)[4])
                memo["outs"] = cache[key]
            return dict(zip(m.output_exprs, memo["outs"].mean(axis=1), strict=True))

        initial = dict(zip(m.param_names, p0, strict=True))
        extra = m.family.prepare(
            m, data, initial=initial, initial_output_means=initial_means, options=opts
        )
        if extra:
            data = {**data, **extra}
            ds = nlp.theta_slices["data"]
            th[ds] = [float(data.get(k, th[ds][i])) for i, k in enumerate(nlp.data_names)]
        # output scales: objective (declared, else the mean magnitude at the initial design) and
        # rows (the bounds' magnitude, so that a row is O(1) at its bound: IPOPT's complementarity
        # then leaves the solution on the bound to its tolerance, not the bound's share of it)
        names = list(m.output_exprs)
        weighted = {k for k, w in spec.weights.outputs.items() if w}
        n = len(names)
        obj_scale = np.ones(n)
        row_scale = np.ones(2 * n)  # mean rows, then per-knot (peak, value) rows
        for j, name in enumerate(names):
            if name not in weighted and name not in outputs:
                continue
            sc = m.outputs[name].scale
            if sc is None:
                means = initial_means()
                sc = abs(means[name]) or float(np.abs(memo["outs"][j]).max()) or 1.0
            obj_scale[j] = sc
            b = outputs.get(name)
            means_b = [] if b is None else [abs(v) for v in (b.min_mean, b.max_mean) if v]
            row_scale[j] = max(means_b) if means_b else sc
            # per-knot rows (peak and signed value) share one divisor: the peak bound, else the
            # magnitude of the signed bounds
            knot_b = [] if b is None else [abs(v) for v in (b.min_value, b.max_value) if v]
            if b is not None and b.max_peak:
                row_scale[n + j] = b.max_peak
            else:
                row_scale[n + j] = max(knot_b) if knot_b else sc
        th[nlp.theta_slices["output_scale"]] = row_scale
        th[nlp.theta_slices["output_weight"]] /= obj_scale
        if nlp.structure.ratios:  # rows divided by the numerator's magnitude at the start
            means = initial_means()
            r_scales = {}
            for name, num, den in nlp.structure.ratios:
                a = m.outputs[num].scale or abs(means[num]) or 1.0
                r0 = abs(means[num] / means[den]) if means[den] else 0.0
                r_scales[name] = (a, r0 if r0 > 0 and np.isfinite(r0) else 1.0)
            nlp.set_ratios(th, spec.ratios, r_scales, spec.weights.ratios)
        lbg, ubg = nlp.row_bounds(outputs, row_scale, spec.ratios)
        lo, hi = self._bounds(spec, data)
        lbx, ubx = nlp.bounds(lo, hi)
        return PreparedSolve(
            spec, nlp, data, outputs, th, lbg, ubg, obj_scale, lo, hi, lbx, ubx, np.clip(p0, lo, hi)
        )

    def _ratios(self, spec: DesignSpec) -> tuple[set, set]:
        """The (name, numerator, denominator) of the spec's ratios and the weighted ones."""
        check_ratios(self.model, spec.ratios, spec.weights.ratios)
        defs = {(n, r.numerator, r.denominator) for n, r in spec.ratios.items()}
        return defs, {k for k, w in spec.weights.ratios.items() if w}

    def _bounds(self, spec: DesignSpec, data: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        m = self.model
        lo = np.array([p.lower for p in m.parameters])
        hi = np.array([p.upper for p in m.parameters])
        for name, pair in spec.bounds.items():
            j = self._index(name, "bounds")
            if isinstance(pair, (str, bytes)) or not hasattr(pair, "__len__") or len(pair) != 2:
                raise ConfigError(
                    f"bounds of {name!r} must be a pair (lower, upper), got {pair!r}",
                    where=f"bounds.{name}",
                    fix="write (lower, upper); None keeps the model's bound on that side",
                )
            a, b = pair
            lo[j] = lo[j] if a is None else float(a)
            hi[j] = hi[j] if b is None else float(b)
            if not (math.isfinite(lo[j]) or lo[j] == -math.inf) or math.isnan(hi[j]):
                raise ConfigError(
                    f"bounds of {name!r} are not numbers: {pair!r}", where=f"bounds.{name}"
                )
        j = m.param_names.index(m.time_scale)
        N = self.structure.knots
        if data.get("frequency_max_hz"):
            lo[j] = max(lo[j], 1000.0 / (N * float(data["frequency_max_hz"])))
        if data.get("frequency_min_hz"):
            hi[j] = min(hi[j], 1000.0 / (N * float(data["frequency_min_hz"])))
        for name, v in spec.fixed.items():
            j = self._index(name, "fixed")
            if not lo[j] <= float(v) <= hi[j]:
                raise ConfigError(
                    f"{name} = {v} is outside its bounds [{lo[j]:.6g}, {hi[j]:.6g}]",
                    where=f"fixed.{name}",
                    fix="give a value inside the bounds, or widen the bounds too",
                )
            lo[j] = hi[j] = float(v)
        return lo, hi

    def _index(self, name: str, where: str) -> int:
        if name not in self.model.param_names:
            raise ConfigError(
                f"unknown design parameter {name!r}",
                where=f"{where}.{name}",
                fix=f"use one of {list(self.model.param_names)}",
            )
        return self.model.param_names.index(name)

    def _initial(self, spec: DesignSpec) -> np.ndarray:
        p0 = self.model.param_vector({})
        for name, v in spec.initial.items():
            p0[self._index(name, "initial")] = float(v)
        return p0

    def theta(self, spec: DesignSpec) -> np.ndarray:
        """Solver parameters for ``spec`` (with the family's per-solve data, e.g. calibrations).

        Parameters
        ----------
        spec : DesignSpec
            Template, weights, constraint data and runtime constants of a solve.

        Returns
        -------
        numpy.ndarray
            The parameter vector of the compiled solver (layout: ``nlp.theta_slices`` of the NLP
            the spec's output bounds select).
        """
        return self.prepare(spec).theta

    def _template_v(self, template: Template) -> np.ndarray | None:
        """The template's velocities (if it has them) in the model's coordinate order."""
        if template.velocities is None:
            return None
        names = list(template.coordinate_names)
        return template.velocities[:, [names.index(n) for n in self.model.coordinate_names]]

    def _template_q(self, template: Template) -> np.ndarray:
        """The template's samples in the model's coordinate order (matched by name)."""
        names, want = tuple(template.coordinate_names), tuple(self.model.coordinate_names)
        for j, c in enumerate(template.coordinate_names):
            coord = self.model.coordinates[want.index(c)] if c in want else None
            amp = float(np.ptp(template.q[:, j])) / 2
            if coord is not None and coord.unit == "rad" and amp > 2 * math.pi:
                raise ConfigError(
                    f"the template's {c} swings {amp:.4g} rad (amplitude): more than a full turn, "
                    "which looks like degrees given as radians",
                    where="template",
                    fix=f"give {c} in radians (degrees x pi / 180)",
                )
        if names == want:
            return template.q
        if sorted(names) != sorted(want):
            raise ConfigError(
                f"the template's coordinates {list(names)} are not the model's {list(want)}",
                where="template",
                fix="name the template's columns after the model's coordinates",
            )
        return template.q[:, [names.index(n) for n in want]]

    # ------------------------------------------------------------------ solve


def known_data(model: Model, structure: Structure) -> dict[str, ConstraintData]:
    """Constraint data a solve accepts, by name (data the family computes are not given)."""
    decl = [*data_declarations(model, family_options(model, structure)), *EXTRA_DATA]
    return {d.name: d for d in decl if not d.computed}


def check_ratios(
    model: Model,
    ratios: Mapping[str, Any],
    weights: Mapping[str, float],
    *,
    where: str = "",
) -> None:
    """Raise :class:`ConfigError` for a ratio of an output the model does not have, or a weight on
    a ratio that is not defined.

    Parameters
    ----------
    model : Model
        The model.
    ratios : mapping
        Ratio name -> object with ``numerator`` and ``denominator`` (output names).
    weights : mapping
        Ratio name -> objective weight.
    where : str
        Prefix of the locations in messages (e.g. the config file).
    """
    pre = f"{where}: " if where else ""
    for name, r in ratios.items():
        for side in ("numerator", "denominator"):
            if getattr(r, side) not in model.output_exprs:
                raise ConfigError(
                    f"ratio {name!r}: model {model.name!r} has no output {getattr(r, side)!r}",
                    where=f"{pre}ratios.{name}.{side}",
                    fix=f"use one of {list(model.output_exprs) or 'none'}",
                )
    unknown = sorted(set(weights) - set(ratios))
    if unknown:
        raise ConfigError(
            f"weight on ratio {unknown[0]!r}, which is not defined",
            where=f"{pre}weights.ratios.{unknown[0]}",
            fix="define it under [ratios] (numerator, denominator)"
            + (f"; defined: {sorted(ratios)}" if ratios else ""),
        )


def check_data(
    model: Model, structure: Structure, data: Mapping[str, float], *, where: str = "constraints"
) -> None:
    """Raise :class:`ConfigError` for an unknown or inadmissible constraint data entry."""
    known = known_data(model, structure)
    for k, v in data.items():
        if k not in known:
            raise ConfigError(
                f"unknown key (constraint data) for model {model.name!r}",
                where=f"{where}.{k}",
                fix=f"{did_you_mean(k, known)}use one of {sorted(known)}",
            )
        try:
            known[k].check(v, where=f"{where}.{k}")
        except UserInputError as exc:
            raise ConfigError(exc.what, where=exc.where, fix=exc.fix) from None
    # lower and upper limits of one quantity (names that differ by min <-> max), with the model's
    # defaults for the side that is not given
    merged = {**model.constraint_defaults, **dict(data)}
    for lo_key, lo in merged.items():
        parts = lo_key.split("_")
        if "min" not in parts:
            continue
        hi_key = "_".join("max" if p == "min" else p for p in parts)
        if hi_key in merged and lo > merged[hi_key]:
            raise ConfigError(
                f"{lo_key} = {lo} is above {hi_key} = {merged[hi_key]}",
                where=f"{where}.{lo_key if lo_key in data else hi_key}",
                fix="swap or correct the limits",
            )
