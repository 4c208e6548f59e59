"""Configuration files (TOML), ``--set`` overrides and their validation.

A config is validated at the boundary with pydantic: unknown keys, wrong types, NaN, non-positive
values where positivity is physical and inverted bounds are reported with the file and the dotted
key, and what to do. :func:`build` turns a validated config into a model, a solver structure and a
design specification.

Example::

    preset = "sdab"
    [constraints]
    min_lift_mg = 180
    tau2_max_ratio = 2.0
    [template]
    stroke_pp_deg = 90
    hinge_pp_deg = 140
    [weights]
    power = 1.0
    peak = 1.0
    [model]
    k_phi = 30
"""

from __future__ import annotations

import hashlib
import math
import sys
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, ValidationError, model_validator

from .errors import ConfigError

__all__ = [
    "Config",
    "load_config",
    "apply_overrides",
    "set_dotted",
    "build",
    "Built",
    "PRESET_NAMES",
]

PRESET_NAMES = ("sdab", "bigbee", "resonator")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class Pull(_Strict):
    """Quadratic pull of a parameter towards a target: weight (p / target - 1)^2."""

    target: float
    weight: float = Field(ge=0)


class WeightsConfig(_Strict):
    """Objective weights (dimensionless; see :class:`templatedesign.problem.Weights`)."""

    power: float = Field(1.0, ge=0)
    force: float = Field(0.0, ge=0)
    rms: float = Field(0.0, ge=0)
    peak: float = Field(1.0, ge=0)
    dy: float = Field(10.0, ge=0)
    frequency_target_hz: PositiveFloat | None = None
    frequency_weight: float = Field(0.0, ge=0)
    pull: dict[str, Pull] = Field(default_factory=dict)


class ConstraintsConfig(_Strict):
    """Constraint data; unset values take the preset's."""

    min_lift_mg: float | None = Field(None, ge=0)
    tau2_max_ratio: float | None = Field(None, ge=0)
    tau2_min_ratio: float | None = Field(None, ge=0)
    density_min: float | None = Field(None, ge=0)
    density_max: PositiveFloat | None = None
    ar_min: float | None = Field(None, ge=0)
    ar_max: PositiveFloat | None = None
    frequency_min_hz: PositiveFloat | None = None
    frequency_max_hz: PositiveFloat | None = None
    max_force_mN: PositiveFloat | None = None

    @model_validator(mode="after")
    def _ordered(self) -> ConstraintsConfig:
        for lo, hi in (
            ("tau2_min_ratio", "tau2_max_ratio"),
            ("density_min", "density_max"),
            ("ar_min", "ar_max"),
            ("frequency_min_hz", "frequency_max_hz"),
        ):
            a, b = getattr(self, lo), getattr(self, hi)
            if a is not None and b is not None and a > b:
                raise ValueError(f"{lo} = {a} is above {hi} = {b}")
        return self


class TemplateConfig(_Strict):
    """The template: the preset's open-loop recipe, a sinusoid, or a measured cycle."""

    kind: Literal["simulated", "sinusoid", "measured"] = "simulated"
    knots: int = Field(80, ge=8, le=2000)
    stroke_pp_deg: PositiveFloat | None = None
    hinge_pp_deg: PositiveFloat | None = None
    drive_frequency_hz: PositiveFloat | None = None
    force_amplitude_mN: PositiveFloat | None = None
    amplitudes: list[float] | None = None
    phases_deg: list[float] | None = None
    file: str | None = None
    frequency_hz: PositiveFloat | None = None


class SolverConfig(_Strict):
    """Solver options (structural choices rebuild the solver)."""

    hessian: Literal["exact", "limited-memory"] = "exact"
    peak: Literal["epigraph", "logsumexp"] = "epigraph"
    displacement: Literal["linearized", "series"] = "linearized"
    lift: Literal["exact", "linear", "off"] = "exact"
    perturb: Literal["passive", "all"] = "passive"
    dy_step_max: PositiveFloat = 0.05
    dy_max: PositiveFloat = 1.5
    starts: int = Field(1, ge=1, le=1000)
    ipopt: dict[str, float | int | str] = Field(default_factory=dict)


class VerifyConfig(_Strict):
    """Verification by simulation."""

    enabled: bool = True
    tolerance: PositiveFloat = 0.05


class Config(_Strict):
    """A whole design run.

    ``model_factory`` (``"package.module:function"`` or ``"path/to/file.py:function"``) names a
    function returning your own :class:`~templatedesign.model.Model`; it is called with the
    ``[model]`` entries as keyword arguments (and ``knots`` if it takes one), and ``preset`` is
    then ignored. Such a model takes a sinusoidal template (``template.amplitudes``, one per
    coordinate [unit], and ``template.phases_deg``) or a measured one (``template.kind =
    "measured"``).
    """

    preset: Literal["sdab", "bigbee", "resonator"] = "sdab"
    model_factory: str | None = None
    model: dict[str, float] = Field(default_factory=dict)
    template: TemplateConfig = Field(default_factory=TemplateConfig)
    constraints: ConstraintsConfig = Field(default_factory=ConstraintsConfig)
    weights: WeightsConfig = Field(default_factory=WeightsConfig)
    bounds: dict[str, tuple[float, float]] = Field(default_factory=dict)
    fixed: dict[str, float] = Field(default_factory=dict)
    initial: dict[str, float] = Field(default_factory=dict)
    solver: SolverConfig = Field(default_factory=SolverConfig)
    verify: VerifyConfig = Field(default_factory=VerifyConfig)

    @model_validator(mode="after")
    def _check(self) -> Config:
        for name, (lo, hi) in self.bounds.items():
            if lo > hi:
                raise ValueError(f"bounds.{name}: lower bound {lo} is above upper bound {hi}")
        return self


def _where(source: str, loc: Sequence[Any]) -> str:
    key = ".".join(str(x) for x in loc)
    return f"{source}: {key}" if key else source


def validate(raw: Mapping[str, Any], source: str = "config") -> Config:
    """Validate a raw mapping into a :class:`Config`, raising :class:`ConfigError`."""
    try:
        return Config.model_validate(dict(raw))
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = list(err.get("loc", ()))
        msg = err.get("msg", "invalid value")
        if err.get("type") == "extra_forbidden":
            msg = "unknown key"
            fix = "remove it or check its spelling (see the README's configuration section)"
        elif err.get("type") in ("finite_number",):
            fix = "give a finite number"
        else:
            fix = "correct the value"
        value = err.get("input")
        detail = f"{msg} (got {value!r})" if err.get("type") != "extra_forbidden" else msg
        more = f" [and {len(exc.errors()) - 1} more problem(s)]" if len(exc.errors()) > 1 else ""
        raise ConfigError(detail + more, where=_where(source, loc), fix=fix) from None


def load_config(path: str | Path | None) -> dict[str, Any]:
    """Read a TOML file into a raw mapping (an empty mapping when ``path`` is None)."""
    if path is None:
        return {}
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file not found: {p}", fix="check the path given to --config")
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(
            f"malformed TOML: {exc}",
            where=str(p),
            fix="fix the syntax at the line and column shown",
        ) from None
    except UnicodeDecodeError:
        raise ConfigError("not a UTF-8 text file", where=str(p)) from None


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def set_dotted(raw: dict[str, Any], key: str, value: Any, *, where: str = "--set") -> None:
    """Set ``raw[a][b][c] = value`` for ``key = "a.b.c"``, creating tables on the way."""
    parts = key.strip().split(".")
    if not all(parts):
        raise ConfigError(
            f"{key!r}: empty key part", where=where, fix="write e.g. constraints.min_lift_mg"
        )
    node = raw
    for part in parts[:-1]:
        nxt = node.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{key!r}: {part!r} is not a table", where=where)
        node = nxt
    node[parts[-1]] = value


def apply_overrides(raw: Mapping[str, Any], sets: Sequence[str]) -> dict[str, Any]:
    """Apply ``--set dotted.key=value`` overrides (values parsed as TOML, else strings)."""
    out: dict[str, Any] = _deepcopy(raw)
    for item in sets:
        if "=" not in item:
            raise ConfigError(
                f"--set {item!r} is not of the form dotted.key=value",
                where="--set",
                fix="write e.g. --set constraints.min_lift_mg=200",
            )
        key, text = item.split("=", 1)
        set_dotted(out, key, _parse_value(text.strip()), where=f"--set {item}")
    return out


def _deepcopy(d: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _deepcopy(v) if isinstance(v, Mapping) else v for k, v in d.items()}


@dataclass(frozen=True)
class Built:
    """What a validated config turns into."""

    config: Config
    model: Any
    structure: Any
    spec: Any


def build(cfg: Config, *, source: str = "config", cache: dict | None = None) -> Built:
    """Build the model, solver structure and design specification of a config.

    Parameters
    ----------
    cfg : Config
        A validated config.
    source : str
        Where the config came from (for messages).
    cache : dict, optional
        Memo of models and templates shared by calls (a sweep worker passes one dict for all its
        cases, so a model is derived and a template simulated once).

    Returns
    -------
    Built

    Notes
    -----
    Runtime constants (``k_phi`` of the flapping wing) given under ``[model]`` go to the
    specification only: the model, its compiled solver and the template (the target behaviour,
    from the preset's original design) do not depend on them.
    """
    from .problem import Structure, Weights
    from .solve import DesignSpec

    cache = {} if cache is None else cache
    t = cfg.template
    for name, v in cfg.model.items():
        if (
            name in ("k_phi", "m_act", "k_act", "qact_max", "force_amplitude", "m", "k", "b")
            and v <= 0
        ):
            raise ConfigError(
                f"must be positive (got {v})",
                where=f"{source}: model.{name}",
                fix="give a value > 0",
            )
    if cfg.constraints.max_force_mN is not None and cfg.solver.peak != "epigraph":
        raise ConfigError(
            "constraints.max_force_mN needs the epigraph peak form",
            where=f"{source}: solver.peak",
            fix='set solver.peak = "epigraph" (the default) or drop max_force_mN',
        )
    model = _model(cfg, source, cache)
    runtime = set(model.runtime_constant_names)
    structure = Structure(
        knots=t.knots,
        hessian=cfg.solver.hessian,
        peak=cfg.solver.peak,
        displacement=cfg.solver.displacement,
        perturb=cfg.solver.perturb,
        lift=cfg.solver.lift,
        dy_step_max=cfg.solver.dy_step_max,
        dy_max=cfg.solver.dy_max,
        ipopt=tuple(sorted(cfg.solver.ipopt.items())),
    )
    key = ("template", model.content_hash, t.model_dump_json())
    if key not in cache:
        cache[key] = _template(cfg, model, source)
    template = cache[key]
    w = cfg.weights
    pulls = {k: (v.target, v.weight) for k, v in w.pull.items()}
    if w.frequency_target_hz is not None and w.frequency_weight > 0:
        pulls[model.time_scale] = (1000.0 / (t.knots * w.frequency_target_hz), w.frequency_weight)
    for name in list(pulls) + list(cfg.bounds) + list(cfg.fixed) + list(cfg.initial):
        if name not in model.param_names:
            raise ConfigError(
                f"unknown design parameter {name!r}",
                where=source,
                fix=f"use one of {list(model.param_names)}",
            )
    weights = Weights(power=w.power, force=w.force, rms=w.rms, peak=w.peak, dy=w.dy, pulls=pulls)
    data = {k: v for k, v in cfg.constraints.model_dump().items() if v is not None}
    constants = {k: v for k, v in cfg.model.items() if k in runtime}
    spec = DesignSpec(
        template=template,
        weights=weights,
        data=data,
        bounds=dict(cfg.bounds),
        fixed=dict(cfg.fixed),
        constants=constants,
        initial=dict(cfg.initial),
    )
    return Built(cfg, model, structure, spec)


def _load_factory(spec: str, source: str):
    """The function named by ``model_factory`` (``module:function`` or ``file.py:function``)."""
    import importlib
    import importlib.util

    where = f"{source}: model_factory"
    fix = 'write "package.module:function" or "path/to/file.py:function"'
    if ":" not in spec:
        raise ConfigError(f"{spec!r} has no ':function' part", where=where, fix=fix)
    target, name = spec.rsplit(":", 1)
    try:
        if target.endswith(".py"):
            path = Path(target).expanduser().resolve()
            if not path.is_file():
                raise ConfigError(f"model file not found: {path}", where=where, fix=fix)
            mod_name = "templatedesign_user_" + hashlib.sha256(str(path).encode()).hexdigest()[:12]
            module = sys.modules.get(mod_name)
            if module is None:
                loader_spec = importlib.util.spec_from_file_location(mod_name, path)
                module = importlib.util.module_from_spec(loader_spec)
                sys.modules[mod_name] = module
                loader_spec.loader.exec_module(module)
        else:
            module = importlib.import_module(target)
    except ConfigError:
        raise
    except Exception as exc:
        raise ConfigError(
            f"cannot import {target!r} ({type(exc).__name__}: {exc})", where=where, fix=fix
        ) from None
    fn = getattr(module, name, None)
    if not callable(fn):
        raise ConfigError(f"{target!r} has no function {name!r}", where=where, fix=fix)
    return fn


def _call_factory(cfg: Config, source: str, overrides: Mapping[str, float]):
    import inspect

    from .model import Model

    fn = _load_factory(cfg.model_factory, source)
    kwargs = dict(overrides)
    try:
        if "knots" in inspect.signature(fn).parameters and "knots" not in kwargs:
            kwargs["knots"] = cfg.template.knots
    except (TypeError, ValueError):
        pass
    try:
        model = fn(**kwargs)
    except TypeError as exc:
        raise ConfigError(f"bad model key: {exc}", where=f"{source}: model") from None
    if not isinstance(model, Model):
        raise ConfigError(
            f"{cfg.model_factory} returned {type(model).__name__}, not a Model",
            where=f"{source}: model_factory",
            fix="return builder.build() of a ModelBuilder",
        )
    return model


def _model(cfg: Config, source: str, cache: dict):
    """The model of a config (runtime constants left at their defaults), memoised in ``cache``."""
    from .models import flapping_wing, resonator

    kind = cfg.model_factory or cfg.preset
    runtime = cache.get(("runtime", kind))
    if runtime is None:
        if cfg.model_factory:
            base = _call_factory(cfg, source, {})
        elif cfg.preset == "resonator":
            base = resonator(knots=cfg.template.knots)
        else:
            base = flapping_wing(cfg.preset)
        runtime = cache[("runtime", kind)] = frozenset(base.runtime_constant_names)
    overrides = {k: v for k, v in cfg.model.items() if k not in runtime}
    key = ("model", kind, cfg.template.knots, tuple(sorted(overrides.items())))
    if key in cache:
        return cache[key]
    if cfg.model_factory:
        model = _call_factory(cfg, source, overrides)
    elif cfg.preset == "resonator":
        try:
            model = resonator(**overrides, knots=cfg.template.knots)
        except TypeError as exc:
            raise ConfigError(f"bad model key: {exc}", where=f"{source}: model") from None
    else:
        try:
            model = flapping_wing(cfg.preset, **overrides)
        except ConfigError:
            raise
        except Exception as exc:  # ModelError for unknown overrides
            raise ConfigError(str(exc), where=f"{source}: model") from None
    cache[key] = model
    return model


def _template(cfg: Config, model, source: str):
    from .template import simulated_template, sinusoid_template

    t = cfg.template
    meta = model.metadata
    if t.kind != "measured" and cfg.model_factory and t.amplitudes is None:
        raise ConfigError(
            "a model from model_factory needs template.amplitudes (one per coordinate)",
            where=f"{source}: template",
            fix=f"give template.amplitudes = [...] for {list(model.coordinate_names)}",
        )
    own = bool(cfg.model_factory) and t.kind != "measured"
    if t.kind == "sinusoid" or (cfg.preset == "resonator" and not cfg.model_factory) or own:
        amps = t.amplitudes
        if amps is None:
            if meta.get("kind") == "flapping_wing":
                pp = [
                    t.stroke_pp_deg or meta["template"]["stroke_pp_deg"],
                    t.hinge_pp_deg or meta["template"]["hinge_pp_deg"],
                ]
                amps = [math.radians(v) / 2 for v in pp]
            else:
                amps = [1.0] * model.n
        if len(amps) != model.n:
            raise ConfigError(
                f"{len(amps)} amplitudes for {model.n} coordinates",
                where=f"{source}: template.amplitudes",
            )
        phases = [math.radians(x) for x in (t.phases_deg or [0.0] * model.n)]
        if meta.get("kind") == "flapping_wing" and t.phases_deg is None:
            phases = [0.0, math.pi / 2]  # hinge leads the stroke by a quarter cycle
        return sinusoid_template(model.coordinate_names, amps, phases, knots=t.knots)
    if t.kind == "measured":
        if not t.file:
            raise ConfigError(
                "template.kind = 'measured' needs template.file", where=f"{source}: template"
            )
        from .template_io import load_template_file

        return load_template_file(t.file, model, knots=t.knots, frequency_hz=t.frequency_hz)
    rec = meta["template"]
    pp = {
        "phi": math.radians(t.stroke_pp_deg or rec["stroke_pp_deg"]),
        "psi": math.radians(t.hinge_pp_deg or rec["hinge_pp_deg"]),
    }
    return simulated_template(
        model,
        model.initial_params(),
        frequency_hz=t.drive_frequency_hz or meta["drive_frequency_hz"],
        force_amplitude=t.force_amplitude_mN or meta["force_amplitude"],
        knots=t.knots,
        peak_to_peak=pp,
    )
