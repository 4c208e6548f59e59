"""The schema of a config file (pydantic models) and its validation with precise messages.

Keys of ``[template]`` and string keys of ``[solver]`` that the core does not know belong to the
model's family; they are collected here and checked against the family once the model is built
(:func:`templatedesign.config.check`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PositiveFloat,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from ..design.dotted import has_dotted, set_dotted
from ..design.formulation import FORMULATION_CHOICES, FORMULATIONS, canonical_formulation
from ..design.results import PHASE_TOLERANCE_DEG, VERIFY_TOLERANCE
from ..design.settings import OBJECTIVES, PEAKS, PERTURBATIONS, Structure, Weights
from ..errors import ConfigError, did_you_mean, shorten
from ..models import PRESET_FACTORIES
from ..solvers.backends import BACKEND_NAMES, HESSIANS

# the config's defaults are the library's: one place for each
_W, _S = Weights(), Structure()

__all__ = [
    "Config",
    "OutputConfig",
    "PRESETS",
    "PRESET_NAMES",
    "RatioConfig",
    "SolverConfig",
    "TEMPLATE_KEYS",
    "TemplateConfig",
    "VerifyConfig",
    "WeightsConfig",
    "validate",
    "with_defaults",
]

#: Preset name -> model factory: the named models of the built-in families
#: (:data:`templatedesign.models.PRESET_FACTORIES`), built like a config's ``model_factory``.
PRESETS: dict[str, Callable[..., Any]] = dict(PRESET_FACTORIES)
PRESET_NAMES = tuple(PRESETS)


def _types(annotation: Any) -> set[Any]:
    """The plain types an annotation admits (unions, ``Optional``, ``Annotated``, containers'
    items, recursively)."""
    import typing

    args = typing.get_args(annotation)
    origin = typing.get_origin(annotation)
    if origin is Literal:
        return set()
    if origin is dict:
        args = args[1:]  # the values' type, not the keys'
    if not args:
        return {annotation}
    return set().union(*(_types(a) for a in args))


def _boolean_in(value: Any, path: tuple[str, ...] = ()) -> tuple[tuple[str, ...], bool] | None:
    """The first boolean in ``value`` (itself, or in its lists and tables) and the keys (list
    positions) leading to it, else None."""
    if isinstance(value, bool):
        return path, value
    items = (
        value.items() if isinstance(value, dict)
        else enumerate(value) if isinstance(value, list) else ()
    )  # fmt: skip
    for k, v in items:
        if (found := _boolean_in(v, (*path, str(k)))) is not None:
            return found
    return None


_BOOLEAN = "is a boolean, not a number"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)

    @field_validator("*", mode="before")
    @classmethod
    def _no_booleans_for_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        """Refuse ``true``/``false`` where only numbers go (pydantic would read true as 1); a key
        that also takes text or booleans (``[model]``, ``solver.ipopt``) is left to its own
        check."""
        field = cls.model_fields.get(info.field_name or "")
        if field is None:
            return value
        kinds = _types(field.annotation)
        if not kinds & {int, float} or kinds & {bool, str}:
            return value
        found = _boolean_in(value)
        if found is not None:
            path, flag = found
            raise ValueError(f"{'.'.join(path)}|{str(flag).lower()} {_BOOLEAN}")
        return value


class Pull(_Strict):
    """Quadratic pull of a parameter towards a target: weight (p / target - 1)^2, or weight p^2
    [p in its unit] for target 0."""

    target: float
    weight: float = Field(ge=0)


class WeightsConfig(_Strict):
    """Objective weights (dimensionless; see :class:`templatedesign.design.problem.Weights`)."""

    power: float = Field(_W.power, ge=0)
    force: float = Field(_W.force, ge=0)
    rms: float = Field(_W.rms, ge=0)
    peak: float = Field(_W.peak, ge=0)
    dy: float = Field(_W.dy, ge=0)
    frequency_target_hz: PositiveFloat | None = None
    frequency_weight: float = Field(0.0, ge=0)
    pull: dict[str, Pull] = Field(default_factory=dict)
    outputs: dict[str, float] = Field(default_factory=dict)
    #: ratio name (of ``[ratios]``) -> weight on the ratio / its magnitude at the start
    ratios: dict[str, float] = Field(default_factory=dict)


class OutputConfig(_Strict):
    """Bounds on one model output over the cycle, in the output's own unit."""

    min_mean: float | None = None
    max_mean: float | None = None
    max_peak: PositiveFloat | None = None
    #: signed bounds on the value at every knot of the cycle
    min_value: float | None = None
    max_value: float | None = None

    @model_validator(mode="after")
    def _ordered(self) -> OutputConfig:
        for lo, hi in (("min_mean", "max_mean"), ("min_value", "max_value")):
            a, b = getattr(self, lo), getattr(self, hi)
            if a is not None and b is not None and a > b:
                raise ValueError(f"{lo} = {a} is above {hi} = {b}")
        return self


class RatioConfig(_Strict):
    """A ratio of two outputs' cycle means (e.g. thrust per hydrodynamic power) and its bounds."""

    numerator: str
    denominator: str
    min: float | None = None
    max: float | None = None

    @model_validator(mode="after")
    def _ordered(self) -> RatioConfig:
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"min = {self.min} is above max = {self.max}")
        if self.numerator == self.denominator:
            raise ValueError(f"numerator and denominator are both {self.numerator!r}")
        return self


#: The most coordinates a sinusoid's ``amplitudes`` and ``phases_deg`` may list.
MAX_COORDINATES = 1000


class TemplateConfig(_Strict):
    """The template: the model family's recipe, a sinusoid, or a measured cycle.

    Keys other than these are the family's (the flapping wing's ``stroke_pp_deg``,
    ``hinge_pp_deg``, ``drive_frequency_hz``, ``force_amplitude_mN``); they are collected in
    ``family`` and checked against what the model's family understands.
    """

    kind: Literal["simulated", "sinusoid", "measured"] = "simulated"
    knots: int = Field(_S.knots, ge=8, le=2000)
    #: one per coordinate (at most :data:`MAX_COORDINATES`: a longer list is refused unread)
    amplitudes: list[float] | None = Field(None, max_length=MAX_COORDINATES)
    phases_deg: list[float] | None = Field(None, max_length=MAX_COORDINATES)
    file: str | None = None
    frequency_hz: PositiveFloat | None = None
    #: first fit the template to the start design's dynamics (the authors' start;
    #: :attr:`templatedesign.design.results.DesignSpec.prefit`)
    prefit: bool = False
    family: dict[str, PositiveFloat] = Field(default_factory=dict)


class SolverConfig(_Strict):
    """Solver options (structural choices rebuild the solver)."""

    hessian: Literal[HESSIANS] = _S.hessian  # type: ignore[valid-type]
    peak: Literal[PEAKS] = _S.peak  # type: ignore[valid-type]
    displacement: Literal["linearized", "series"] = _S.displacement
    perturb: Literal[PERTURBATIONS] = _S.perturb  # type: ignore[valid-type]
    #: "normalised" (each term over its nominal value) or "raw" (the model's units)
    objective: Literal[OBJECTIVES] = _S.objective  # type: ignore[valid-type]
    #: eps of the power's smooth ramp [unit of power]; 0: 1e-3 of the nominal power
    power_smoothing: float = Field(_S.power_smoothing, ge=0)
    #: the passive rows hold within +- this [their unit, e.g. mN mm]; 0: exactly
    underactuation_tol: float = Field(_S.underactuation_tol, ge=0)
    #: beta of the log-sum-exp peak [1 / nominal force, or 1/mN with objective = "raw"]
    lse_sharpness: PositiveFloat = _S.lse_sharpness
    backend: Literal[BACKEND_NAMES] = _S.backend  # type: ignore[valid-type]
    #: the model family's structural options (the flapping wing's ``lift``); any other
    #: string-valued key of ``[solver]`` is collected here and checked against the family
    options: dict[str, str] = Field(default_factory=dict)
    dy_step_max: PositiveFloat = _S.dy_step_max
    dy_max: PositiveFloat = _S.dy_max
    starts: int = Field(1, ge=1, le=1000)
    #: booleans kept as written, so that the option check refuses them (true is not 1)
    ipopt: dict[str, bool | float | int | str] = Field(default_factory=dict)


class VerifyConfig(_Strict):
    """Verification by simulation."""

    enabled: bool = True
    tolerance: PositiveFloat = VERIFY_TOLERANCE
    phase_tolerance_deg: PositiveFloat = PHASE_TOLERANCE_DEG


class Config(_Strict):
    """A whole design run.

    ``model_factory`` (``"package.module:function"`` or ``"path/to/file.py:function"``) names a
    function returning your own :class:`~templatedesign.model.Model`; it is called with the
    ``[model]`` entries as keyword arguments (and ``knots`` if it takes one), and ``preset`` is
    then ignored. Such a model takes a sinusoidal template (``template.amplitudes``, one per
    coordinate [unit], and ``template.phases_deg``) or a measured one (``template.kind =
    "measured"``).
    """

    preset: Literal[PRESET_NAMES] = "sdab"  # type: ignore[valid-type]
    #: ``ours`` or ``authors`` (``paper`` is read as ``authors``)
    formulation: Literal[FORMULATION_CHOICES] = FORMULATIONS[0]  # type: ignore[valid-type]
    model_factory: str | None = None
    #: the model's constants and options by name: numbers, and the wing's ``aero`` (a name of
    #: :data:`~templatedesign.models.robobee.aero_choice.AERO_MODELS`) and ``planform``
    model: dict[str, float | str] = Field(default_factory=dict)
    template: TemplateConfig = Field(default_factory=TemplateConfig)
    constraints: dict[str, float] = Field(default_factory=dict)
    outputs: dict[str, OutputConfig] = Field(default_factory=dict)
    #: ratios of two outputs' cycle means: ``numerator``, ``denominator``, ``min``, ``max``
    ratios: dict[str, RatioConfig] = Field(default_factory=dict)
    weights: WeightsConfig = Field(default_factory=WeightsConfig)
    bounds: dict[str, tuple[float, float]] = Field(default_factory=dict)
    fixed: dict[str, float] = Field(default_factory=dict)
    initial: dict[str, float] = Field(default_factory=dict)
    solver: SolverConfig = Field(default_factory=SolverConfig)
    verify: VerifyConfig = Field(default_factory=VerifyConfig)
    #: several operating points of one hardware design: each a table with ``name``, optional
    #: ``weight`` and dotted overrides of ``template.*``, ``constraints.*``, ``outputs.*``
    operating_points: list[dict[str, Any]] | None = None
    #: robust design: dotted model-constant keys -> lists of values (their combinations are the
    #: scenarios, besides the nominal model), ``objective`` ("nominal", "worst", "mean") and
    #: ``share`` (operational parameters shared by the scenarios, e.g. ["frequency"])
    robust: dict[str, Any] | None = None

    @model_validator(mode="after")
    def _check(self) -> Config:
        object.__setattr__(self, "formulation", canonical_formulation(self.formulation))
        for name, (lo, hi) in self.bounds.items():
            if lo > hi:
                raise ValueError(f"bounds.{name}: lower bound {lo} is above upper bound {hi}")
        return self


def _where(source: str, loc: Sequence[Any]) -> str:
    key = ".".join(str(x) for x in loc)
    return f"{source}: {key}" if key else source


TEMPLATE_KEYS = set(TemplateConfig.model_fields) - {"family"}
_SOLVER_KEYS = set(SolverConfig.model_fields) - {"options"}


def _family_keys(raw: Mapping[str, Any]) -> dict[str, Any]:
    """Move keys of ``[template]`` and string keys of ``[solver]`` the core does not know into
    their ``family`` / ``options`` tables (checked against the model's family in :func:`build`)."""
    raw = dict(raw)
    t = raw.get("template")
    if isinstance(t, Mapping) and set(t) - TEMPLATE_KEYS - {"family"}:
        t = dict(t)
        fam = dict(t.get("family", {}))
        for k in set(t) - TEMPLATE_KEYS - {"family"}:
            fam[k] = t.pop(k)
        t["family"] = fam
        raw["template"] = t
    so = raw.get("solver")
    if isinstance(so, Mapping):
        extra = {
            k: v
            for k, v in so.items()
            if k not in _SOLVER_KEYS and k != "options" and isinstance(v, str)
        }  # each string key on its own: a mistyped number still reads "unknown key"
        if extra:
            so = {k: v for k, v in so.items() if k not in extra}
            so["options"] = {**dict(so.get("options", {})), **extra}
            raw["solver"] = so
    return raw


def with_defaults(cfg: Config, overrides: Mapping[str, Any], source: str = "config") -> Config:
    """The config with dotted ``overrides`` filled in where it sets nothing explicitly.

    How a formulation's overrides (:func:`templatedesign.design.formulation.formulation_overrides`)
    apply: a key the config (or ``--set``) gives keeps its value, also when the config spells a
    family's key in its own table (``solver.lift`` is ``solver.options.lift``).

    Parameters
    ----------
    cfg : Config
    overrides : mapping
        Dotted key -> value.
    source : str
        Where the config came from (for messages).
    """
    import copy

    raw = cfg.model_dump(exclude_unset=True)
    extra: dict[str, Any] = {}
    for dotted, value in overrides.items():
        set_dotted(extra, dotted, copy.deepcopy(value), where=source)
    changed = False
    for dotted, value in _leaves(_family_keys(extra)):
        if not has_dotted(raw, dotted):
            set_dotted(raw, dotted, value, where=source)
            changed = True
    return validate(raw, source=source) if changed else cfg


def _leaves(d: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for k, v in d.items():
        if isinstance(v, Mapping) and v:
            out += _leaves(v, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def _keys_at(loc: list[Any]) -> list[str]:
    """The keys a config table at ``loc`` takes (its model's fields and aliases; [] if unknown)."""
    import typing

    from pydantic import BaseModel

    cls: Any = Config
    for seg in loc:
        info = getattr(cls, "model_fields", {}).get(seg)
        if info is None:
            return []
        ann = info.annotation
        found = [a for a in (ann, *typing.get_args(ann)) if isinstance(a, type)]
        found = [a for a in found if issubclass(a, BaseModel)]
        if not found:
            return []
        cls = found[0]
    fields = getattr(cls, "model_fields", {})
    return [*fields, *(f.alias for f in fields.values() if f.alias)]


def validate(raw: Mapping[str, Any], source: str = "config") -> Config:
    """Validate a raw mapping into a :class:`Config`, raising :class:`ConfigError`.

    The formulation named by ``formulation`` is applied when the config is built (its overrides
    depend on the model's family; :func:`with_defaults`).
    """
    try:
        return Config.model_validate(_family_keys(raw))
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = list(err.get("loc", ()))
        if loc[:2] in (["template", "family"], ["solver", "options"]):
            loc = [loc[0], *loc[2:]]  # the family's keys are written where the user wrote them
        msg = err.get("msg", "invalid value")
        if err.get("type") == "extra_forbidden":
            msg = "unknown key"
            near = did_you_mean(str(loc[-1]), _keys_at(loc[:-1])) if loc else ""
            fix = near + "remove it or check its spelling (see the README's configuration section)"
        elif err.get("type") in ("finite_number",):
            fix = "give a finite number"
        elif _BOOLEAN in msg:  # "KEYS|true is a boolean...": the keys inside the field
            inner, _, msg = msg.removeprefix("Value error, ").partition("|")
            loc += [k for k in inner.split(".") if k]
            fix = "give a number (true and false are not read as 1 and 0)"
        else:
            fix = "correct the value"
        value = err.get("input")
        detail = (
            f"{msg} (got {shorten(repr(value), 120)})"
            if err.get("type") != "extra_forbidden" and _BOOLEAN not in msg
            else msg
        )
        more = f" [and {len(exc.errors()) - 1} more problem(s)]" if len(exc.errors()) > 1 else ""
        raise ConfigError(detail + more, where=_where(source, loc), fix=fix) from None
