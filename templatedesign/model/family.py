"""What a family of models adds to the general core: the one extension point.

The core (problem, solver, constraints, metrics, config, simulation) knows coordinates, design
parameters, constants, outputs, actuators and the constraints a model declares with
:meth:`~templatedesign.model.ModelBuilder.constraint`. Anything a family of robots adds on top —
friendlier names for its constraint data (the wing's ``min_lift_mg``), alternative constraint forms
chosen by a structural option (the paper's linear lift form), derived metrics (aspect ratio, wing
length), the quantities its verification compares, a default template recipe, a drawing of its
geometry, its part of a named formulation (``--formulation paper``), its named models (presets) —
is a method of a :class:`ModelFamily` attached with :meth:`~templatedesign.model.ModelBuilder.family`.
Every method has a default that is right for a model without a family, so a family overrides only
what it adds. What differs between the models of one family (a preset's default constraint data,
its template settings) are declared fields of the model
(:meth:`~templatedesign.model.ModelBuilder.constraint_defaults`,
:meth:`~templatedesign.model.ModelBuilder.template_defaults`), never keys of its free-form
``metadata``.

Example
-------
A family that spells a floor on the mean of an output ``thrust`` in grams::

    class Fish(ModelFamily):
        name = "fish"

        def data(self, options):
            return (ConstraintData("min_thrust_g", 0.0, "g", lower=0.0),)

        def translate(self, model, data, outputs, options):
            data = dict(data)
            g = data.pop("min_thrust_g", None)
            if g is not None:
                outputs = {**outputs, "thrust": OutputBounds(min_mean=g * 9.81)}
            return data, outputs
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .declarations import ConstraintData

if TYPE_CHECKING:  # pragma: no cover
    from ..cycle.template import Template
    from ..design.constraints import Constraint
    from .model import Model

__all__ = [
    "ModelFamily",
    "Outline",
    "OutputBounds",
    "OUTPUT_BOUND_KINDS",
    "RatioBounds",
    "TEMPLATE_DEFAULT_KEYS",
    "MetricBound",
]


@dataclass(frozen=True)
class Outline:
    """A closed polygon of a design's shape (:meth:`ModelFamily.outline`), values only.

    Parameters
    ----------
    x, y : tuple of float
        Vertices [unit of ``xlabel`` / ``ylabel``], the last joined to the first.
    xlabel, ylabel : str
        Axis labels with units.
    note : str
        One line on what the outline shows (for the figure's caption).
    """

    x: tuple[float, ...]
    y: tuple[float, ...]
    xlabel: str = ""
    ylabel: str = ""
    note: str = ""


OUTPUT_BOUND_KINDS = ("min_mean", "max_mean", "max_peak", "min_value", "max_value")

#: Template settings any model may declare defaults of
#: (:meth:`~templatedesign.model.ModelBuilder.template_defaults`), besides its family's
#: :attr:`ModelFamily.template_keys`: a sinusoid's ``amplitudes`` [unit of each coordinate] and
#: ``phases_deg`` [deg], and the open-loop drive (``drive_frequency_hz`` [Hz],
#: ``force_amplitude_mN`` [mN]) of ``templatedesign simulate`` and of a family's recipe.
TEMPLATE_DEFAULT_KEYS = ("amplitudes", "phases_deg", "drive_frequency_hz", "force_amplitude_mN")


@dataclass(frozen=True)
class OutputBounds:
    """Bounds on a model output over the cycle, in the output's own unit.

    Parameters
    ----------
    min_mean, max_mean : float, optional
        Lower and upper bound on the cycle mean [unit of the output].
    max_peak : float, optional
        Upper bound on max |value| over the cycle [unit of the output].
    min_value, max_value : float, optional
        Signed lower and upper bound on the value at every knot of the cycle [unit of the
        output] (e.g. a thrust that never drops below -1 mN).
    """

    min_mean: float | None = None
    max_mean: float | None = None
    max_peak: float | None = None
    min_value: float | None = None
    max_value: float | None = None

    def __post_init__(self) -> None:
        import math

        from ..errors import ConfigError

        for k in OUTPUT_BOUND_KINDS:
            v = getattr(self, k)
            if v is not None and not math.isfinite(float(v)):
                raise ConfigError(f"{k} = {v} is not a finite number", where=f"outputs.{k}")
        if self.max_peak is not None and self.max_peak <= 0:
            raise ConfigError(
                f"max_peak = {self.max_peak} must be positive (it bounds max |value|)",
                where="outputs.max_peak",
            )
        for lo, hi in (("min_mean", "max_mean"), ("min_value", "max_value")):
            a, b = getattr(self, lo), getattr(self, hi)
            if a is not None and b is not None and a > b:
                raise ConfigError(
                    f"{lo} = {a} is above {hi} = {b}",
                    where="outputs",
                    fix="swap or correct the bounds",
                )

    @property
    def rows(self) -> tuple[str, ...]:
        """Row kinds these bounds need: ``"mean"``, ``"peak"`` and/or ``"value"``."""
        out = []
        if self.min_mean is not None or self.max_mean is not None:
            out.append("mean")
        if self.max_peak is not None:
            out.append("peak")
        if self.min_value is not None or self.max_value is not None:
            out.append("value")
        return tuple(out)

    def merged(self, other: OutputBounds) -> OutputBounds:
        """These bounds with the values set in ``other`` taking precedence.

        Parameters
        ----------
        other : OutputBounds
        """
        vals = {k: getattr(self, k) for k in OUTPUT_BOUND_KINDS}
        vals.update(
            {k: getattr(other, k) for k in OUTPUT_BOUND_KINDS if getattr(other, k) is not None}
        )
        return OutputBounds(**vals)


@dataclass(frozen=True)
class MetricBound:
    """A bound a user asked for, on one metric of the design's cycle, as the user spelt it.

    The result's warnings (:mod:`~templatedesign.design.result_warnings`) hold the predicted and
    the simulated metric to it.

    Parameters
    ----------
    label : str
        What is bounded, for messages (``"lift"``).
    key : str
        The metric (``mean_lift_mg``, ``mean_thrust``, ``peak_thrust``).
    kind : str
        ``"min"`` (the metric must not fall below ``value``) or ``"max"``.
    value : float
        The bound [unit].
    unit : str
        Unit of the metric and the bound.
    source : str
        The config key that set it (``constraints.min_lift_mg``, ``outputs.thrust.min_mean``).
    """

    label: str
    key: str
    kind: str
    value: float
    unit: str = ""
    source: str = ""

    def shortfall(self, x: float) -> float:
        """How far ``x`` is on the wrong side of the bound (negative: it holds) [unit]."""
        return self.value - x if self.kind == "min" else x - self.value


@dataclass(frozen=True)
class RatioBounds:
    """A ratio of two outputs' cycle means, mean(numerator) / mean(denominator), and its bounds.

    The NLP writes the bounds without a division: mean(num) - min mean(den) >= 0 and
    max mean(den) - mean(num) >= 0, which are the ratio's bounds while the denominator's mean
    is positive (a power, a dissipation). A ratio can also be weighted in the objective
    (``Weights.ratios``).

    Parameters
    ----------
    numerator, denominator : str
        Names of two model outputs.
    min, max : float, optional
        Bounds on the ratio [unit of numerator / unit of denominator].
    """

    numerator: str
    denominator: str
    min: float | None = None
    max: float | None = None

    def __post_init__(self) -> None:
        import math

        from ..errors import ConfigError

        for k in ("min", "max"):
            v = getattr(self, k)
            if v is not None and not math.isfinite(float(v)):
                raise ConfigError(f"{k} = {v} is not a finite number", where=f"ratios.{k}")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ConfigError(
                f"min = {self.min} is above max = {self.max}",
                where="ratios",
                fix="swap or correct the bounds",
            )
        if self.numerator == self.denominator:
            raise ConfigError(
                f"numerator and denominator are both {self.numerator!r}", where="ratios"
            )


class ModelFamily:
    """Base class of model families; the defaults describe a model without a family.

    Subclasses set :attr:`name` and override the methods that apply. A family must be stateless
    apart from what :meth:`fingerprint` reports: the fingerprint is part of the model's content
    hash, the key of every cache of derived and compiled functions.
    """

    #: Family name (recorded in results; part of the model's content hash).
    name: str = "generic"
    #: Structural options the family offers: name -> allowed values, the first the default.
    #: They change which rows the NLP has (a new option value builds a new solver).
    options: Mapping[str, tuple[str, ...]] = {}
    #: Template keys (``[template]`` of a config) the family's recipe understands.
    template_keys: tuple[str, ...] = ()

    def fingerprint(self) -> str:
        """Everything about this family that changes what the core builds (for the hash)."""
        return f"{type(self).__module__}.{type(self).__qualname__}:{self.name}"

    def data(self, options: Mapping[str, str]) -> tuple[ConstraintData, ...]:
        """The constraint data this family understands.

        Parameters
        ----------
        options : mapping
            The structural options of the solve.
        """
        return ()

    def translate(
        self,
        model: Model,
        data: Mapping[str, float],
        outputs: Mapping[str, OutputBounds],
        options: Mapping[str, str],
    ) -> tuple[dict[str, float], dict[str, OutputBounds]]:
        """Turn the family's spelling of constraint data into core quantities.

        Parameters
        ----------
        model : Model
        data : mapping
            Constraint data of the solve, by name.
        outputs : mapping
            Output bounds given by the user, by output name.
        options : mapping
            The structural options.

        Returns
        -------
        (dict, dict)
            The data left for the NLP and the output bounds (e.g. the wing turns
            ``min_lift_mg`` into a ``min_mean`` on its ``lift`` output).
        """
        return dict(data), dict(outputs)

    def constraints(self, model: Model, options: Mapping[str, str]) -> list[Constraint]:
        """Extra named constraints (see :class:`~.constraints.Constraint`).

        Parameters
        ----------
        model : Model
        options : mapping
            The structural options.
        """
        return []

    def prepare(
        self,
        model: Model,
        data: Mapping[str, float],
        *,
        initial: Mapping[str, float],
        initial_output_means: Callable[[], Mapping[str, float]],
        options: Mapping[str, str],
    ) -> dict[str, float]:
        """Constraint data computed per solve (e.g. a calibration at the initial design).

        Parameters
        ----------
        model : Model
        data : mapping
            The constraint data of the solve.
        initial : mapping
            The initial design, name -> value.
        initial_output_means : callable
            Returns the cycle means of the outputs at the initial design on the template.
        options : mapping
            The structural options.

        Returns
        -------
        dict
            Data values to set (names from :meth:`data_names`).
        """
        return {}

    def metrics(self, model: Model, params: Mapping[str, float], base: Mapping[str, float]) -> dict:
        """Derived metrics.

        Parameters
        ----------
        model : Model
        params : mapping
            Design (and runtime constant) values by name.
        base : mapping
            The generic cycle metrics (:func:`~.metrics.cycle_metrics`).
        """
        return {}

    def trajectory_metrics(
        self,
        model: Model,
        params: Mapping[str, float],
        *,
        q: Any,
        dq: Any,
        u: Any,
        outputs: Mapping[str, Any],
    ) -> dict:
        """Derived metrics that need the cycle itself, not only its summary numbers.

        Called by :func:`~templatedesign.cycle.metrics.cycle_metrics` on the same samples as the
        generic metrics (a prediction's knots, a simulation's cycle); default: none.

        Parameters
        ----------
        model : Model
        params : mapping
            Design (and runtime constant) values by name.
        q, dq : ndarray, shape (M, n)
            Positions [unit] and physical velocities [unit/ms].
        u : ndarray, shape (M, n_actuated)
            Actuator forces [mN].
        outputs : mapping
            Model outputs along the cycle.
        """
        return {}

    def metric_rows(self, model: Model) -> list[tuple[str, str]]:
        """(metric key, label with unit) rows for tables, in order; default: generic ones.

        Parameters
        ----------
        model : Model
        """
        rows = [
            ("frequency_hz", "frequency [Hz]"),
            ("peak_actuator_force_mN", "peak actuator force [mN]"),
            ("peak_actuator_displacement_mm", "peak actuator displacement [mm]"),
            ("mean_mech_power_mW", "mean mech. power [mW]"),
        ]
        for c in model.coordinates:
            rows.append((f"amplitude_{c.name}", f"{c.name} amplitude [{c.unit}]"))
        return rows

    def requested_lines(
        self, model: Model, requested: Mapping[str, Any], metrics: Mapping[str, float]
    ) -> list[str]:
        """Lines for the human output: what was requested and what the design attains.

        Parameters
        ----------
        model : Model
        requested : mapping
            :meth:`~templatedesign.design.solve.DesignProblem.requested` of the solve.
        metrics : mapping
            The design's metrics.
        """
        out = []
        for name, bounds in requested.get("outputs", {}).items():
            unit = model.output_unit(name)
            asked = ", ".join(f"{k} {v:.4g}" for k, v in bounds.items())
            out.append(
                f"{name}: requested {asked} {unit}; attained mean {metrics[f'mean_{name}']:.4g}, "
                f"peak {metrics[f'peak_{name}']:.4g} {unit}"
            )
        for name, r in requested.get("ratios", {}).items():
            asked = ", ".join(f"{k} {r[k]:.4g}" for k in ("min", "max") if k in r)
            value = metrics.get(f"ratio_{name}", float("nan"))
            out.append(
                f"ratio {name} = mean {r['numerator']} / mean {r['denominator']}: "
                + (f"requested {asked}; " if asked else "")
                + f"attained {value:.4g}"
            )
        return out

    def metric_bounds(self, model: Model, requested: Mapping[str, Any]) -> list[MetricBound]:
        """The requested bounds on cycle metrics, as the user spelt them (for the warnings).

        The default: each output's ``min_mean``, ``max_mean`` (on ``mean_NAME``) and ``max_peak``
        (on ``peak_NAME``), in the output's unit.

        Parameters
        ----------
        model : Model
        requested : mapping
            :meth:`~templatedesign.design.solve.DesignProblem.requested` of the solve.
        """
        out = []
        kinds = (
            ("min_mean", "mean", "min"),
            ("max_mean", "mean", "max"),
            ("max_peak", "peak", "max"),
        )
        for name, bounds in requested.get("outputs", {}).items():
            for field, stat, kind in kinds:
                if bounds.get(field) is not None:
                    out.append(
                        MetricBound(
                            name,
                            f"{stat}_{name}",
                            kind,
                            float(bounds[field]),
                            model.output_unit(name),
                            f"outputs.{name}.{field}",
                        )
                    )
        return out

    #: Pairs of spellings of one bound: (a constraint data key, ``"output.field"`` of an output
    #: bound), e.g. the wing's ``("min_lift_mg", "lift.min_mean")``. A config that gives both of a
    #: pair is refused (which one would hold is not what either spelling says).
    bound_spellings: tuple[tuple[str, str], ...] = ()

    def spelling_conflicts(
        self,
        model: Model,
        data: Mapping[str, float],
        outputs: Mapping[str, OutputBounds],
        options: Mapping[str, str],
    ) -> list[str]:
        """Messages for quantities given in two spellings at once, each saying which one holds.

        Parameters
        ----------
        model : Model
        data : mapping
            Constraint data in effect, the model's defaults with the user's on top (before
            :meth:`translate`).
        outputs : mapping
            Output bounds as given.
        options : mapping
            The structural options.
        """
        return []

    def verification_keys(self, model: Model) -> tuple[str, ...]:
        """Metrics compared between prediction and simulation.

        Parameters
        ----------
        model : Model
        """
        keys = [f"amplitude_{c}" for c in model.coordinate_names]
        keys += [f"mean_{o}" for o in model.output_exprs]
        return tuple(keys)

    def template(self, model: Model, settings: Mapping[str, Any], *, knots: int) -> Template | None:
        """The family's default template (``None``: the core's sinusoid of unit amplitudes).

        Parameters
        ----------
        model : Model
        settings : mapping
            The ``[template]`` entries that were set (keys in :attr:`template_keys` and the
            core's ``drive_frequency_hz``, ``force_amplitude_mN``).
        knots : int
            Template knots.
        """
        return None

    def formulation(self, name: str, model: Model) -> dict[str, Any]:
        """This family's part of a named problem formulation (``--formulation NAME``).

        Parameters
        ----------
        name : str
            The formulation (one of :data:`templatedesign.design.formulation.FORMULATIONS`).
        model : Model
            The model solved.

        Returns
        -------
        dict
            Dotted config keys and values (e.g. ``{"solver.lift": "linear"}``), applied under the
            config where it sets nothing and over the formulation's generic part
            (:func:`templatedesign.design.formulation.formulation_overrides`). Default: none.
        """
        return {}

    def presets(self) -> dict[str, Callable[..., Model]]:
        """Named model factories of this family (``preset = "NAME"`` of a config).

        Returns
        -------
        dict
            Preset name -> a function returning a :class:`~templatedesign.model.Model` of this
            family (called like a config's ``model_factory``, with the ``[model]`` entries as
            keyword arguments). The built-in families' presets are collected in
            :data:`templatedesign.models.PRESET_FACTORIES`. Default: none.
        """
        return {}

    def outline(self, model: Model, params: Mapping[str, float]) -> Outline | None:
        """The outline of a design's shape, for the report's original-over-optimised figure.

        Parameters
        ----------
        model : Model
        params : mapping
            A design [unit] (the result's original or optimised parameters).

        Returns
        -------
        Outline or None
            ``None`` (the default): the report has no outline figure.
        """
        return None

    def geometry_artist(self, model: Model) -> Callable[..., Any] | None:
        """What draws a design of this family in animations and reports, or ``None``.

        Parameters
        ----------
        model : Model
            The model to draw.

        Returns
        -------
        callable or None
            A :class:`~templatedesign.present.animate.GeometryArtist` subclass (or any callable
            ``(model, params, trajectory) -> GeometryArtist``); ``None`` (the default) draws
            each coordinate on its own scale.
        """
        return None

    def sinusoid_defaults(
        self, model: Model, settings: Mapping[str, Any]
    ) -> tuple[list[float], list[float]] | None:
        """Default (amplitudes [unit], phases [rad]) of a sinusoidal template, or ``None``.

        The default reads ``amplitudes`` (and ``phases_deg`` [deg]) of the model's
        :attr:`~templatedesign.model.Model.template_defaults` when it declares them.

        Parameters
        ----------
        model : Model
        settings : mapping
            The family's ``[template]`` entries that were set.
        """
        import math

        rec = model.template_defaults
        if "amplitudes" not in rec:
            return None
        amps = [float(a) for a in rec["amplitudes"]]
        phases = [math.radians(p) for p in rec.get("phases_deg", [0.0] * len(amps))]
        return amps, phases


GENERIC = ModelFamily()
