"""Settings of a design problem: objective :class:`Weights` and the NLP's :class:`Structure`.

Also the family's structural options and the constraint data of a model (names and
declarations): what decides which rows and parameters a compiled NLP has.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError, did_you_mean
from ..model.model import Model
from ..solvers.backends import BACKEND_NAMES, HESSIANS
from .constraints import CORE_DATA_DECL

__all__ = [
    "LSE_PEAKS",
    "OBJECTIVES",
    "OUTPUT_ROW_KINDS",
    "PEAKS",
    "PERTURBATIONS",
    "Structure",
    "WEIGHT_NAMES",
    "Weights",
    "data_declarations",
    "data_names",
    "family_options",
    "output_row_name",
    "ratio_row_name",
]

#: Kinds of output rows: the cycle mean (one row), the peak |value| and the signed value (one row
#: per knot each).
OUTPUT_ROW_KINDS = ("mean", "peak", "value")

WEIGHT_NAMES = ("power", "force", "rms", "peak", "dy")

#: Peak-force formulations, and those of them that are a log-sum-exp.
PEAKS = ("epigraph", "logsumexp", "logsumexp-signed")
LSE_PEAKS = ("logsumexp", "logsumexp-signed")
#: What the perturbation moves (:attr:`Structure.perturb`).
PERTURBATIONS = ("passive", "all", "state")
#: Objective scalings (:attr:`Structure.objective`).
OBJECTIVES = ("normalised", "raw")


@dataclass(frozen=True)
class Weights:
    """Objective weights (dimensionless; each term is normalised by a nominal value).

    Parameters
    ----------
    power : float
        Mean positive mechanical power / P_ref.
    force : float
        Mean |actuator force| / u_ref.
    rms : float
        Mean squared actuator force / u_ref^2.
    peak : float
        Peak actuator force / u_ref.
    dy : float
        Sum of squared perturbations [rad^2] / N.
    pulls : mapping
        Parameter name -> (target [unit], weight): adds weight (p / target - 1)^2.
    outputs : mapping
        Output name -> weight w: adds w mean(output) / scale (negative w maximises).
    ratios : mapping
        Ratio name (of ``DesignSpec.ratios``) -> weight w: adds w ratio / scale, scale the
        ratio's magnitude at the initial design (negative w maximises).
    """

    power: float = 1.0
    force: float = 0.0
    rms: float = 0.0
    peak: float = 1.0
    dy: float = 10.0
    pulls: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    outputs: Mapping[str, float] = field(default_factory=dict)
    ratios: Mapping[str, float] = field(default_factory=dict)


#: solve paths of :attr:`Structure.backend` (the registry's names,
#: :data:`templatedesign.solvers.backends.BACKEND_NAMES`)
BACKENDS = BACKEND_NAMES


@dataclass(frozen=True)
class Structure:
    """Choices that change the NLP's structure (a new structure means a new compiled solver).

    Parameters
    ----------
    knots : int
        Template knots N.
    hessian : {"exact", "limited-memory"}
        Exact second derivatives or IPOPT's L-BFGS approximation.
    peak : {"epigraph", "logsumexp", "logsumexp-signed"}
        Peak-force formulation: a slack above |u_k| (epigraph), the log-sum-exp of +-u_k, or
        the log-sum-exp of the signed u_k (the authors' code: it approximates max u_k).
    displacement : {"linearized", "series"}
        Actuator displacement constraint: paper eq. (25), or per knot with the series inverse.
    perturb : {"passive", "all", "state"}
        What Delta perturbs: the passive coordinates' positions, every coordinate's position
        (both at N periodic knots; velocities and accelerations follow by central differences),
        or the whole state, positions and velocities independently, at N + 1 non-periodic knots
        (the authors' code; :meth:`DesignNLP._state_kinematics`).
    outputs : tuple of (str, str)
        Output rows the NLP has: (output name, ``"mean"``, ``"peak"`` or ``"value"``). Their
        bounds are given
        per solve; :class:`~templatedesign.design.solve.DesignProblem` adds the rows a solve's output
        bounds need.
    weighted : tuple of str
        Outputs whose cycle mean the objective weights (``Weights.outputs``; added by
        :class:`~templatedesign.design.solve.DesignProblem` when a solve weights them).
    ratios : tuple of (str, str, str)
        Ratios of cycle means the NLP has rows for: (name, numerator output, denominator
        output); their bounds are solver parameters (added by
        :class:`~templatedesign.design.solve.DesignProblem` for a solve's ``DesignSpec.ratios``).
    ratio_weighted : tuple of str
        Ratios the objective weights (``Weights.ratios``).
    options : tuple of (str, str)
        The model family's structural options (e.g. the wing's ``("lift", "linear")``); see
        :attr:`templatedesign.model.family.ModelFamily.options`.
    dy_step_max : float
        Bound on |Delta_{k+1} - Delta_k| [unit per knot].
    dy_max : float
        Bound on |Delta_k| [unit].
    lse_sharpness : float
        beta of the log-sum-exp peak, in units of 1/u_ref.
    ipopt : tuple of (str, value)
        Extra IPOPT options.
    objective : {"normalised", "raw"}
        Each objective term divided by its nominal value (power by P_ref, force by u_ref), or
        in the model's own units ([mW], [mN]; the authors' code, with its smooth ramp
        x/2 (1 + x / sqrt(x^2 + eps^2)) of the power).
    power_smoothing : float
        eps of the smooth ramp of the power [unit of power]; 0: 1e-3 P_ref.
    underactuation_tol : float
        The passive rows hold within +-this [unit of the passive generalised force, e.g.
        mN mm]; 0: exactly (the authors' code relaxes them by 1).
    backend : {"ipopt", "reduced", "auto"}
        How the NLP is solved (:data:`templatedesign.solvers.backends.BACKENDS`): IPOPT on the
        full NLP; the reduced-space interior-point method (:mod:`templatedesign.solvers.reduced`:
        the underactuation rows solved for the perturbation per design by a periodic banded
        Newton solve, exact derivatives through the implicit function; needs
        ``perturb = "passive"``, the exact Hessian and ``underactuation_tol = 0``; a reduced
        solve that fails falls back to IPOPT from the same start); or ``"auto"``, the reduced
        path where it serves and IPOPT elsewhere
        (:func:`templatedesign.solvers.backends.reduced_serves`; the default).
    """

    knots: int = 80
    hessian: str = "exact"
    peak: str = "epigraph"
    displacement: str = "linearized"
    perturb: str = "passive"
    outputs: tuple[tuple[str, str], ...] = ()
    weighted: tuple[str, ...] = ()
    ratios: tuple[tuple[str, str, str], ...] = ()
    ratio_weighted: tuple[str, ...] = ()
    options: tuple[tuple[str, str], ...] = ()
    dy_step_max: float = 0.05
    dy_max: float = 1.5
    lse_sharpness: float = 20.0
    ipopt: tuple[tuple[str, Any], ...] = ()
    objective: str = "normalised"
    power_smoothing: float = 0.0
    underactuation_tol: float = 0.0
    backend: str = "auto"

    def __post_init__(self) -> None:
        choices = {
            "hessian": HESSIANS,
            "peak": PEAKS,
            "displacement": ("linearized", "series"),
            "perturb": PERTURBATIONS,
            "objective": OBJECTIVES,
            "backend": BACKENDS,
        }
        for key, allowed in choices.items():
            if getattr(self, key) not in allowed:
                raise ConfigError(
                    f"{key} = {getattr(self, key)!r} is not one of {list(allowed)}",
                    where=f"solver.{key}",
                )
        if self.knots < 8:
            raise ConfigError(f"knots = {self.knots}: need at least 8", where="template.knots")
        if self.backend == "reduced" and self.hessian != "exact":
            raise ConfigError(
                "solver.backend = 'reduced' uses exact second derivatives; "
                f"solver.hessian = {self.hessian!r} is only available with IPOPT",
                where="solver.hessian",
                fix='use solver.hessian = "exact" or solver.backend = "ipopt"',
            )
        for key in ("power_smoothing", "underactuation_tol"):
            if not getattr(self, key) >= 0:
                raise ConfigError(
                    f"{key} = {getattr(self, key)!r}: give a value >= 0", where=f"solver.{key}"
                )
        if self.backend == "reduced" and self.underactuation_tol:
            raise ConfigError(
                "solver.backend = 'reduced' solves the passive rows exactly; "
                f"solver.underactuation_tol = {self.underactuation_tol} relaxes them",
                where="solver.underactuation_tol",
                fix='use solver.underactuation_tol = 0 or solver.backend = "ipopt"',
            )
        if self.backend == "reduced" and self.perturb != "passive":
            raise ConfigError(
                "solver.backend = 'reduced' solves the underactuation rows for the passive "
                "coordinates' perturbation, so it needs solver.perturb = 'passive'",
                where="solver.perturb",
                fix='use solver.perturb = "passive" or solver.backend = "ipopt"',
            )
        for name, kind in self.outputs:
            if kind not in OUTPUT_ROW_KINDS:
                raise ConfigError(
                    f"output row kind {kind!r} of {name!r} is not one of {list(OUTPUT_ROW_KINDS)}",
                    where="structure.outputs",
                )
        # canonical order, so that equal structures compare (and hash) equal
        object.__setattr__(self, "outputs", tuple(sorted(set(map(tuple, self.outputs)))))
        object.__setattr__(self, "options", tuple(sorted(dict(self.options).items())))
        object.__setattr__(self, "weighted", tuple(sorted(set(self.weighted))))
        object.__setattr__(self, "ratios", tuple(sorted(set(map(tuple, self.ratios)))))
        object.__setattr__(self, "ratio_weighted", tuple(sorted(set(self.ratio_weighted))))
        names = [r[0] for r in self.ratios]
        if len(set(names)) != len(names) or not set(self.ratio_weighted) <= set(names):
            raise ConfigError(
                f"ratios {list(self.ratios)} (weighted {list(self.ratio_weighted)}): each name "
                "once, every weighted ratio defined",
                where="ratios",
            )

    def with_outputs(self, rows, weighted=(), ratios=(), ratio_weighted=()) -> Structure:
        """This structure with the output rows ``rows`` and objective terms ``weighted`` added.

        Parameters
        ----------
        rows : iterable of (str, str)
            (output name, ``"mean"``, ``"peak"`` or ``"value"``) pairs.
        weighted : iterable of str
            Outputs whose mean the objective weights.
        ratios : iterable of (str, str, str)
            (ratio name, numerator, denominator) of ratio rows.
        ratio_weighted : iterable of str
            Ratios the objective weights.
        """
        from dataclasses import replace

        return replace(
            self,
            outputs=tuple(set(self.outputs) | set(rows)),
            weighted=tuple(set(self.weighted) | set(weighted)),
            ratios=tuple(set(self.ratios) | set(map(tuple, ratios))),
            ratio_weighted=tuple(set(self.ratio_weighted) | set(ratio_weighted)),
        )


def ratio_row_name(name: str, side: str) -> str:
    """Name of the row of a ratio bound: ``ratio:NAME:min`` or ``ratio:NAME:max``."""
    return f"ratio:{name}:{side}"


def data_declarations(model: Model, options: Mapping[str, str]) -> list:
    """Every :class:`~.declarations.ConstraintData` of a model: the core's, its own, its family's."""
    return [*CORE_DATA_DECL, *model.constraint_data, *model.family.data(options)]


def data_names(model: Model, options: Mapping[str, str]) -> tuple[str, ...]:
    """Constraint data in the NLP's parameter vector: the core's, the model's, the family's."""
    return tuple(dict.fromkeys(d.name for d in data_declarations(model, options)))


def output_row_name(name: str, kind: str) -> str:
    """Name of the row group of an output bound: ``output:NAME:mean``, ``output:NAME:max_peak``
    or ``output:NAME:value`` (the mean and value rows are reported by side: ``min_mean``,
    ``max_value``, ...)."""
    return f"output:{name}:{'max_peak' if kind == 'peak' else kind}"


def family_options(model: Model, structure: Structure) -> dict[str, str]:
    """The family's structural options: its defaults updated with ``structure.options``."""
    fam = model.family
    opts = {k: v[0] for k, v in fam.options.items()}
    for k, v in structure.options:
        if k not in fam.options:
            raise ConfigError(
                f"option {k!r} does not apply to model {model.name!r} (family {fam.name!r})",
                where=f"solver.{k}",
                fix=did_you_mean(
                    k, [*fam.options, *(f.name for f in dataclasses.fields(Structure))]
                )
                + f"the family offers {sorted(fam.options) or 'no options'}",
            )
        if v not in fam.options[k]:
            raise ConfigError(
                f"{k} = {v!r} is not one of {list(fam.options[k])}", where=f"solver.{k}"
            )
        opts[k] = v
    return opts
